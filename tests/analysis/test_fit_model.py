"""Finite-barrier fits (``escape.fit.fit_model``, ``fit_finite_barrier``, ``local_slopes``) on
synthetic ``T(theta)`` with a known action, curvature and additive time.

The grid is the committed full run's: ``S/theta`` = 3, 4, ..., 8 plus 4.05 (7 points), with
relative errors of ``T`` of 0.5 % (about 40,000 escapes per point).
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from escape.fit import (
    MODELS,
    P_ACCEPT,
    fit_finite_barrier,
    fit_model,
    fit_scaling,
    local_slopes,
    pooled_model_weights,
)

DU = 0.0017
S_TRUE = 1.0 * DU
U = np.array([3.0, 4.0, 4.05, 5.0, 6.0, 7.0, 8.0])  # S/theta
THETA = S_TRUE / U
REL = 0.005


def _T(theta, *, c0=3.5, c1=0.0, c2=0.0, b=0.0, t0=0.0, S=S_TRUE):  # noqa: N802
    t = theta / DU
    return t0 + np.exp(c0 + S / theta + c1 * t + c2 * t * t + b * np.log(t))


@pytest.mark.parametrize("model, kw, names", [
    ("line", {}, ()),
    ("theta", {"c1": 0.3}, ("c1",)),
    ("theta2", {"c1": 0.6, "c2": -0.6}, ("c1", "c2")),
    ("log", {"b": 0.4}, ("b",)),
    ("t0", {"t0": 20.0}, ("t0",)),
])
def test_noise_free_recovery(model, kw, names):
    # Exact data of the model: the fit must return S and the correction terms to rounding.
    # 1e-8 relative: the normal equations of 7 points with condition ~1e6 (columns 1/theta ~ 1e3,
    # theta/DeltaU ~ 0.1) lose at most ~1e-10; the non-linear t0 fit converges to ~1e-12 (lm, ftol).
    T = _T(THETA, **kw)  # noqa: N806
    f = fit_model(THETA, T, REL * T, model, theta_unit=DU)
    assert f.S == pytest.approx(S_TRUE, rel=1e-8)
    assert f.param("c0")[0] == pytest.approx(3.5, rel=1e-8)
    for n in names:
        assert f.param(n)[0] == pytest.approx(kw[n], rel=1e-8)
    assert f.chi2 < 1e-12
    assert f.dof == U.size - 2 - len(MODELS[model])
    # The model's local slope tends to S as theta -> 0 (its definition): at theta = S/1e7 the
    # slowest term (log: -b theta) leaves 0.4e-7 relative.
    assert f.slope(S_TRUE / 1e7) == pytest.approx(S_TRUE, rel=1e-6)


def test_line_model_is_fit_scaling():
    rng = np.random.default_rng(7)
    T = _T(THETA, c1=0.3) * (1 + REL * rng.standard_normal(U.size))  # noqa: N806
    a, b = fit_scaling(THETA, T, REL * T), fit_model(THETA, T, REL * T, "line")
    assert a.S == b.S and a.S_err == b.S_err and a.chi2 == b.chi2  # one code path


def test_slope_curve_is_the_derivative():
    # slope(theta) = d log T / d(1/theta): compare with a central difference (step 1e-4 relative,
    # truncation error ~1e-8 relative of the curvature term).
    T = _T(THETA, c1=0.3, c2=-0.2)  # noqa: N806
    f = fit_model(THETA, T, REL * T, "theta2", theta_unit=DU)
    for th in THETA[::2]:
        h = 1e-4 / th
        num = (f.log_T(1 / (1 / th + h)) - f.log_T(1 / (1 / th - h))) / (2 * h)
        assert f.slope(th) == pytest.approx(num, rel=1e-7)


def test_local_slopes_extrapolation_equals_model_fit():
    # The slopes' generalised least squares with their tridiagonal covariance is the model fit with
    # c0 eliminated: the same S to rounding (1e-8), on noisy data (where a wrong covariance shows).
    rng = np.random.default_rng(3)
    T = _T(THETA, c1=0.3) * np.exp(REL * rng.standard_normal(U.size))  # noqa: N806
    ls = local_slopes(THETA, T, REL * T)
    assert ls.slope.size == U.size - 1
    for model in ("line", "theta", "log"):
        f = fit_model(THETA, T, REL * T, model, theta_unit=DU)
        S, S_err, chi2 = ls.extrapolate(model, theta_unit=DU)  # noqa: N806
        assert S == pytest.approx(f.S, rel=1e-8)
        assert S_err == pytest.approx(f.S_err, rel=1e-8)
        assert chi2 == pytest.approx(f.chi2, rel=1e-6, abs=1e-9)
    # Neighbouring slopes share a point: negative covariance.
    assert np.all(np.diag(ls.cov, 1) < 0)


@pytest.mark.parametrize("model, kw", [("theta", {"c1": 0.3}), ("t0", {"t0": 20.0})])
def test_error_bars_are_calibrated(model, kw):
    """Pulls (S - S_true)/S_err over 200 noisy replicas: mean 0, standard deviation 1.

    200 pulls: the standard deviation of their std is 1/sqrt(400) = 0.05, so 0.85-1.15 is three of
    those; the mean's standard error is 1/sqrt(200) = 0.071, tolerance 3 of those (0.21). The t0
    model uses S/theta from 2 (T of 200-3000 there, so t0 = 20 matters) and 0.2 % errors.
    """
    rng = np.random.default_rng(11)
    u = np.array([2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]) if model == "t0" else U
    th = S_TRUE / u
    rel = 0.002 if model == "t0" else REL
    T0 = _T(th, **kw)  # noqa: N806
    pulls, pulls_c = [], []
    name = "c1" if model == "theta" else "t0"
    for _ in range(200):
        T = T0 * np.exp(rel * rng.standard_normal(u.size))  # noqa: N806
        f = fit_model(th, T, rel * T, model, theta_unit=DU)
        pulls.append((f.S - S_TRUE) / f.S_err)
        v, e = f.param(name)
        pulls_c.append((v - kw[name]) / e)
    for p in (np.array(pulls), np.array(pulls_c)):
        assert abs(p.mean()) < 0.21
        assert 0.85 < p.std() < 1.15
        assert np.mean(np.abs(p) < 3) > 0.98  # 3-sigma coverage 99.7 %: at most 2 % outside


#: The selection tests weigh the line and log too (the default set, ``DEFAULT_MODELS``, has neither:
#: see test_default_fit_recovers_the_exact_gaussian_action).
SELECTION_MODELS = ("line", "theta", "theta2", "log")


def test_selection_straight_data_chooses_the_line():
    # No curvature: AICc charges theta 7 more than the line at n = 7 (2 + 2*3*4/3 - 2*2*3/4), so the
    # line loses only when chi2 drops by > 7 (P = 0.8 % for chi2_1): over 50 seeds >= 45 choose it.
    rng = np.random.default_rng(5)
    chosen = []
    for _ in range(50):
        T = _T(THETA) * np.exp(REL * rng.standard_normal(U.size))  # noqa: N806
        fb = fit_finite_barrier(THETA, T, REL * T, s_min=3.0, theta_unit=DU, models=SELECTION_MODELS)
        chosen.append(fb.model)
        assert fb.n_window == U.size
    assert chosen.count("line") >= 45


def test_selection_curved_data_chooses_the_curved_model():
    # c1 = 0.3 biases the line by ~1 %; with 0.1 % errors its chi2 is ~1e3: theta gets the largest
    # weight, the line none (p < P_ACCEPT), theta2 (exact too, but AICc 14 higher at n = 7)
    # exp(-7) = 1e-3 of theta's. (log bends almost like theta over S/theta = 3-8: it keeps ~0.3.)
    T = _T(THETA, c1=0.3)  # noqa: N806
    fb = fit_finite_barrier(THETA, T, 0.001 * T, s_min=3.0, theta_unit=DU, models=SELECTION_MODELS)
    assert fb.model == "theta"
    assert fb.weights["line"] == 0.0 and fb.fits["line"].p_value < P_ACCEPT
    assert fb.S == pytest.approx(S_TRUE, rel=1e-8)
    assert fb.weights["theta"] > 0.5
    assert fb.weights["theta2"] < 2e-3 * fb.weights["theta"]


def test_pooled_weights_find_curvature_no_single_scan_can():
    # 30 scans, each with c1 = 0.25: the c1 term's Delta chi2 is ~(0.25/0.083)^2 = 9 per scan on
    # average against AICc's 7, so alone many scans choose the line (13 of 30 with this seed); pooled,
    # the gap is ~30 x 2 and the line's weight vanishes. (log is left out: over S/theta = 3-8 it
    # bends almost like theta, and would share the weight, as it does on this data.)
    rng = np.random.default_rng(9)
    fbs = []
    for _ in range(30):
        T = _T(THETA, c1=0.25) * np.exp(REL * rng.standard_normal(U.size))  # noqa: N806
        fbs.append(fit_finite_barrier(THETA, T, REL * T, s_min=3.0, theta_unit=DU,
                                      models=("line", "theta", "theta2")))
    alone = [f.model for f in fbs]
    assert alone.count("line") > 10
    w = pooled_model_weights(fbs)
    assert max(w, key=w.get) == "theta" and w["line"] < 1e-6
    re = [f.reweighted(w, "pooled") for f in fbs]
    assert all(f.model == "theta" for f in re)
    S = np.array([f.S for f in re])  # noqa: N806
    err = np.array([f.S_err_stat for f in re])
    assert abs(S.mean() - S_TRUE) < 3 * err.mean() / math.sqrt(len(S))
    # The line alone is biased: its pooled mean lies many standard errors below S.
    line = np.array([f.fits["line"].S for f in fbs])
    assert (S_TRUE - line.mean()) / (line.std() / math.sqrt(len(line))) > 5


def test_systematic_is_the_weighted_model_spread():
    # Equal given weights of two acceptable models: S_err_sys = sqrt(0.5) |S_line - S_theta| exactly.
    rng = np.random.default_rng(2)
    T = _T(THETA, c1=0.1) * np.exp(REL * rng.standard_normal(U.size))  # noqa: N806
    fb = fit_finite_barrier(THETA, T, REL * T, s_min=3.0, models=("line", "theta"), theta_unit=DU)
    assert min(f.p_value for f in fb.fits.values()) >= P_ACCEPT  # both acceptable here
    re = fb.reweighted({"line": 0.5, "theta": 0.5}, "given")
    d = abs(fb.fits["line"].S - fb.fits["theta"].S)
    assert re.S_err_sys == pytest.approx(math.sqrt(0.5) * d, rel=1e-12)
    assert re.S_err == pytest.approx(math.hypot(re.S_err_sys, re.chosen.S_err), rel=1e-12)


def test_window_and_bad_input():
    T = _T(THETA, c1=0.3)  # noqa: N806
    # s_min = 5 keeps S/theta = 5, 6, 7, 8 (S_ref given exactly); theta2 (4 parameters) is skipped.
    fb = fit_finite_barrier(THETA, T, REL * T, s_min=5.0, S_ref=S_TRUE, theta_unit=DU,
                            models=SELECTION_MODELS)
    assert fb.n_window == 4 and "theta2" not in fb.fits
    # 4 points cannot rank the default models (theta: n - k - 1 = 0), 5 can (S/theta = 4..8)
    with pytest.raises(ValueError, match="4 points with S/theta >= 5: .*theta/theta2 needs 5"):
        fit_finite_barrier(THETA, T, REL * T, s_min=5.0, S_ref=S_TRUE, theta_unit=DU)
    fb = fit_finite_barrier(THETA, T, REL * T, S_ref=S_TRUE, theta_unit=DU)
    assert fb.n_window == 6 and fb.model == "theta" and fb.S == pytest.approx(S_TRUE, rel=1e-8)
    with pytest.raises(ValueError, match="needs 4"):
        fit_finite_barrier(THETA, T, REL * T, s_min=7.5, S_ref=S_TRUE, models=SELECTION_MODELS)
    # 3 points (S/theta = 6, 7, 8): AICc ranks no model (n - k - 1 = 0), so no corrected fit
    # (this crashed 'escape analyze' on the quick sweep: every weight was 0)
    with pytest.raises(ValueError, match="needs 4"):
        fit_finite_barrier(THETA, T, REL * T, s_min=6.0, S_ref=S_TRUE, models=SELECTION_MODELS)
    with pytest.raises(ValueError, match="unknown model"):
        fit_finite_barrier(THETA, T, REL * T, models=("theta", "cubic"))
    with pytest.raises(ValueError, match="unknown model"):
        fit_model(THETA, T, REL * T, "cubic")
    with pytest.raises(ValueError, match="at least 4"):
        fit_model(THETA[:3], T[:3], REL * T[:3], "theta2")
    with pytest.raises(ValueError, match="share a theta"):
        local_slopes([DU, DU, DU / 2], [1.0, 2.0, 3.0], [0.1, 0.1, 0.1])


def curved_gauss_scan(wall_s: float = 0.0):
    """A Gaussian scan at S/theta = 3 ... 12, both signs, the paper spec's fit window S/theta
    4..8, and run summaries ``T = Z exp(S/theta) (1 + c1 theta/dU)`` (``c1 = 0.3``, exactly
    ``S = dU``) with 0.3 % errors: ``(sweep, runs)`` for ``analyze_runs``."""
    from types import SimpleNamespace

    from escape.sweep import build_spec, gauss_scan, spec_from_dict

    g, pts = gauss_scan(events=100000, exponents=tuple(float(e) for e in range(3, 13)), theta_ref=None,
                        action=lambda p: p.delta_U, signs=(1, -1))
    for p in pts:  # the paper spec's fit window: S/theta 4..8
        e = g["gauss"]["meta"]["S_grid_plus"] / p["theta"]
        if not 4 - 1e-9 <= e <= 8 + 1e-9:
            p["fit"] = False
    sweep = spec_from_dict(build_spec("t", 1, [(g, pts)]))
    runs = {}
    for p in sweep.points:
        th, du = p.problem.theta, p.problem.delta_U
        T = 32.0 * math.exp(du / th) * (1.0 + 0.3 * th / du)  # noqa: N806
        runs[p.id] = SimpleNamespace(mean_time=T, stderr=0.003 * T, naive_mean=T, events=100000, censored=0,
                                     particle_steps=1, wall_s=wall_s)
    return sweep, runs


def test_precision_json_from_a_sweep_with_known_curvature(tmp_path):
    """The pipeline of issue 12, item 5, end to end without a GPU: a Gaussian scan at
    S/theta = 3 ... 12 with times that carry a known finite-barrier curvature
    (T = Z exp(S/theta) (1 + c1 theta/dU), c1 = 0.3, exactly S = dU) and 0.3 % errors goes through
    ``analyze_runs`` and ``write_precision_json``. The corrected action must recover S = dU within
    its error; the straight line on the spec's fit window (S/theta 4..8, as the paper spec marks
    it) must be biased low by the curvature (the -0.9 % of the full run), by more than its error."""
    import json

    from escape.analysis import analyze_runs, write_precision_json

    sweep, runs = curved_gauss_scan()
    result = analyze_runs(sweep, runs, theory=False)
    path = tmp_path / "precision_analysis.json"
    write_precision_json(result, path)
    doc = json.loads(path.read_text())
    rows = {r["sign"]: r for r in doc["groups"]}
    assert set(rows) == {"+", "-"}
    for r in rows.values():
        for key in ("group", "sign", "ratio", "current", "S_over_dU", "S_over_dU_err", "S_over_dU_line",
                    "S_over_theta_max", "model", "chi2", "dof", "escapes_min"):
            assert key in r, key
        assert abs(r["S_over_dU"] - 1.0) < 2.0 * r["S_over_dU_err"] + 1e-9, r
        assert r["S_over_dU_err"] < 0.01  # 10 points of 0.3 %: a fit that resolves 1 %
        assert 1.0 - r["S_over_dU_line"] > 3.0 * r["S_over_dU_line_err"], r  # the line is biased low
        assert r["S_over_theta_max"] == pytest.approx(12.0, rel=1e-3) and r["escapes_min"] == 100000
        assert r["model"] != "line"


def _exact_gaussian_curve():
    """The exact ``T(theta)`` of the Gaussian control (``escape.mfpt``, docs/data/mfpt_gauss.json)."""
    doc = json.loads((Path(__file__).resolve().parents[2] / "docs" / "data" / "mfpt_gauss.json").read_text())
    pts = [p for p in doc["points"] if p["sign"] == "+"]
    th = np.array([p["theta"] for p in pts])
    return th, np.array([p["T"] for p in pts]), pts[0]["delta_U"]


@pytest.mark.parametrize("s_max", [8.0, 13.0])
def test_default_fit_recovers_the_exact_gaussian_action(s_max):
    # On the exact escape times of the Gaussian control (S = DeltaU exactly) with the errors of
    # a million escapes per point (0.1%), the default fit (theta, theta2 from S/theta = 4) is
    # within 0.1% of DeltaU on the paper's window 4..8 and on 4..13, while the line there is
    # 0.9-0.5% low and the former default (line, theta, theta2, log from 3) 0.6% high (it picks log).
    th, T, dU = _exact_gaussian_curve()  # noqa: N806
    sel = dU / th <= s_max * 1.001
    th, T = th[sel], T[sel]  # noqa: N806
    fb = fit_finite_barrier(th, T, 1e-3 * T, S_ref=dU, theta_unit=dU)
    assert fb.s_min == 4.0 and set(fb.fits) == {"theta", "theta2"}
    assert fb.S / dU == pytest.approx(1.0, abs=1e-3)
    assert abs(fb.S / dU - 1.0) < 2 * fb.S_err / dU  # the model's own bias is within two quoted errors
    line = fit_model(th[dU / th >= 3.99], T[dU / th >= 3.99], 1e-3 * T[dU / th >= 3.99], "line")
    assert line.S / dU < 0.995
    old = fit_finite_barrier(th, T, 1e-3 * T, s_min=3.0, S_ref=dU, theta_unit=dU, models=SELECTION_MODELS)
    assert old.model == "log" and 0.004 < old.S / dU - 1.0 < 0.008
