"""scripts/junction_signature.py: the third-cumulant signature in lab terms (issue 31 item 4)."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

_PATH = Path(__file__).resolve().parents[2] / "scripts" / "junction_signature.py"
_spec = importlib.util.spec_from_file_location("junction_signature", _PATH)
js = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(js)


def test_fd_of_rates_of_an_exponential_rate_is_gumbel():
    # Gamma = g0 exp(beta s) from far below: the switching tilt is Gumbel, mean mu - gamma_E/beta,
    # std pi/(beta sqrt 6), mu = ln(r beta/g0)/beta (exact; the quadratic fit of a linear log
    # Gamma is that line)
    g0, beta, r = 1e-30, 60.0, 1e-3
    mu = math.log(r * beta / g0) / beta
    s = mu + np.array([-0.05, 0.0, 0.05, 0.1])
    fine = np.linspace(mu - 0.5, mu + 0.3, 4001)
    mean, std, surv = js.fd_of_rates(s, g0 * np.exp(beta * s), np.full(4, 0.02), fine, r)
    assert surv < 1e-30
    # 4001 trapezoid points over 0.8 (ds = 2e-4 against a width of 0.021): error ~ (ds/width)^2
    assert mean == pytest.approx(mu - np.euler_gamma / beta, abs=1e-5)
    assert std == pytest.approx(math.pi / (beta * math.sqrt(6.0)), rel=1e-3)


def test_moments_errors_are_the_normal_ones():
    # for a normal sample: mean error sd/sqrt(n), std error sd/sqrt(2n); n = 1e5 makes the
    # delta-method estimate of m4 good to ~1%
    x = np.random.default_rng(3).normal(2.0, 0.5, 100_000)
    mo = js.moments(x)
    assert mo["mean_err"] == pytest.approx(0.5 / math.sqrt(1e5), rel=0.01)
    assert mo["std_err"] == pytest.approx(0.5 / math.sqrt(2e5), rel=0.03)


def test_prefactor_fit_is_the_weighted_mean():
    y = np.array([0.1, 0.3, 0.2])
    e = np.array([0.01, 0.02, 0.04])
    f = js.fit_prefactor(y, e)
    w = 1 / e**2
    assert f["log_c"] == pytest.approx(np.average(y, weights=w), rel=1e-12)
    assert f["log_c_err"] == pytest.approx(w.sum() ** -0.5, rel=1e-12)
    assert f["chi2"] == pytest.approx(float(np.sum(w * (y - f["log_c"]) ** 2)), rel=1e-12)
    # chi2/dof = 145 here: the Birge-scaled error is sqrt(chi2/dof) times the error
    assert f["log_c_err_scaled"] == pytest.approx(f["log_c_err"] * math.sqrt(f["chi2"] / 2), rel=1e-12)


@pytest.mark.parametrize("args", [["--ramp", "-1"], ["--particles", "2"], ["--noise-current", "0"],
                                  ["--device", "tpu"], ["--replot", "/nonexistent.json", "--figure", "x.png"],
                                  ["--json", "/nonexistent/dir/x.json"], ["--bogus"]])
def test_bad_input_is_one_line_and_nothing_written(args, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert js.main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("escape: error: ")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_small_run_fd_and_third_cumulant_sign(tmp_path):
    """The CPU size end to end (4-8 min on the shared 2 cores; 494 s measured): 300 ramps per sign
    at 1 A/s, 400 escapes at 4 biases per sign."""
    jp, fp = tmp_path / "s.json", tmp_path / "s.png"
    assert js.main(["--small", "--quiet", "--json", str(jp), "--figure", str(fp)]) == 0
    out = json.loads(jp.read_text())
    assert fp.stat().st_size > 10_000
    h, fd, th = out["histograms"], out["fd_of_simulated_rates"], out["theory"]
    for name in ("plus", "minus"):
        assert h[name]["censored"] == 0 and h[name]["n"] == 300
        # the simulated histogram's mean against Fulton-Dunkleberger of the simulated rates:
        # independent samples (ramps vs renewal runs), 3.5 combined standard errors (a two-sided
        # 5e-4 test; the detection lag shifts by r lag < 2e-4 Ic = 0.2 nA, a tenth of the error)
        err = math.hypot(h[name]["mean_A_err"], fd[name]["mean_A_err"])
        assert abs(h[name]["mean_A"] - fd[name]["mean_A"]) < 3.5 * err
        # and its width against FD's to 15% (the std of 300 samples is good to ~4%, and FD's std
        # moves by ~5% with the rates' errors)
        assert h[name]["std_A"] == pytest.approx(fd[name]["std_A"], rel=0.15)
        # the theory's histogram (WKB x the fitted prefactor) agrees with the simulated one
        err = math.hypot(h[name]["mean_A_err"], th[name]["mean_A_err"])
        assert abs(h[name]["mean_A"] - th[name]["mean_A"]) < 3.5 * err
    rows = out["rates"]
    # the third cumulant's sign: a noise current along the bias (+I_N, kappa_3 > 0 along the
    # escape) escapes faster, so Gamma(-)/Gamma(+) - 1 < 0 in WKB at every bias ...
    assert all(r["asymmetry_wkb"] < 0 for r in rows)
    # ... and in the simulation: the weighted mean of log(Gamma-/Gamma+) over the grid below
    # zero by more than 3 standard errors (WKB predicts ~ -0.2 against an error of ~0.05)
    y = np.array([math.log1p(r["asymmetry"]) for r in rows])
    w = np.array([1 / (r["rate_plus_rel_err"] ** 2 + r["rate_minus_rel_err"] ** 2) for r in rows])
    mean, err = float(np.sum(w * y) / w.sum()), float(w.sum() ** -0.5)
    assert mean < -3 * err
    # the WKB exponent carries the rates' bias dependence: a constant prefactor per sign fits
    # (chi2 below the 0.1% point of chi2 with 3 degrees of freedom, 16.3)
    for name in ("plus", "minus"):
        assert out["prefactor_fit"][name]["chi2"] < 16.3
