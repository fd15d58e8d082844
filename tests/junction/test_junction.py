"""escape.junction (the SI junction and its map to the dimensionless problem), escape.rates (the
Mel'nikov-Meshkov turnover), escape.junction_theory (rates in s^-1, Fulton-Dunkleberger), the
``escape junction`` command and the specs' ``junction`` table."""

from __future__ import annotations

import json
import math
import textwrap
from pathlib import Path

import numpy as np
import pytest

from escape.cli import build_parser, main
from escape.cli.common import problem_from_args
from escape.junction import Junction
from escape.junction_theory import _barrier, fulton_dunkleberger, prefactor, rate, switching_histogram
from escape.potential import Cubic, Washboard
from escape.problem import Problem
from escape.rates import (
    depopulation_factor,
    energy_diffusion_prefactor,
    separatrix_action,
    turnover_prefactor,
)
from escape.sweep import parse_spec
from escape.timescales import kramers_prefactor

# CODATA 2018 exact values, written out (independent of scipy.constants)
E, HBAR, KB = 1.602176634e-19, 1.054571817e-34, 1.380649e-23

LAB = {"Ic": 1e-6, "C": 1e-12, "R": 100.0, "T": 0.05, "bias": 0.95}


def lab(**kw) -> Junction:
    return Junction(**{**LAB, **kw})


# ----------------------------------------------------------------------------- the map
def test_josephson_energy_is_23_84_kelvin_per_microampere():
    j = lab()
    assert j.E_J_over_k == pytest.approx(23.837, abs=5e-4)  # hbar Ic / (2 e k_B) at 1 uA
    assert lab(Ic=3e-6).E_J_over_k == pytest.approx(3 * 23.837, abs=2e-3)
    assert j.omega_p0 == pytest.approx(math.sqrt(2 * E * 1e-6 / (HBAR * 1e-12)), rel=1e-9)


def test_dimensionless_problem_has_the_rcsj_coefficients():
    j = lab(noise_current=2e-7)
    p = j.problem()
    w = math.sqrt(2 * E * 1e-6 / (HBAR * 1e-12))
    e_j = HBAR * 1e-6 / (2 * E)
    assert isinstance(p.potential, Washboard) and p.potential.tilt == 0.95
    assert p.alpha == pytest.approx(1.0 / (w * 100.0 * 1e-12), rel=1e-9)  # 1/Q0
    assert p.D == pytest.approx(2 * KB * 0.05 / e_j, rel=1e-9)  # kT = D/2 in units of E_J
    assert p.lam == pytest.approx(E * w / 1e-6, rel=1e-9)  # a charge e kicks phi' by 2e/(hbar C)
    assert p.current == pytest.approx(0.2, rel=1e-12)  # I_N / Ic
    assert p.rate == pytest.approx(2e-7 / E / w, rel=1e-9)  # electrons per 1/omega_p0
    # well bottom phi = arcsin s, barrier top phi = pi - arcsin s (x = phi - pi/2)
    assert p.x_min + math.pi / 2 == pytest.approx(math.asin(0.95), abs=1e-12)
    assert p.x_max + math.pi / 2 == pytest.approx(math.pi - math.asin(0.95), abs=1e-12)
    # omega_p(s) and Q(s) are the potential's small-oscillation frequency in units of omega_p0
    # (omega0 = sqrt(sin arccos s) loses ~1e-10 relative to rounding near the well bottom)
    assert j.omega_p == pytest.approx(p.potential.omega0 * w, rel=1e-9)
    assert j.Q_bias == pytest.approx(p.potential.omega0 / p.alpha, rel=1e-9)
    # the shot noise's effective temperature is e I_N R / 2 (its kappa_2 over 2 alpha, in E_J)
    kappa2 = p.lam**2 * p.rate
    assert kappa2 / (2 * p.alpha) * e_j == pytest.approx(E * 2e-7 * 100.0 / 2, rel=1e-9)
    # the bias source beside the noise source delivers s Ic - sign I_N
    assert j.source_bias == pytest.approx(0.75e-6) and lab(noise_current=2e-7, sign=-1).source_bias == \
        pytest.approx(1.15e-6)


@pytest.mark.parametrize("kw", [
    {"noise_current": 3e-7},
    {"noise_current": 3e-7, "sign": -1, "charge": 2.0},
    {"noise_current": 3e-7, "noise": "bipoisson", "back_ratio": 0.4},
    {"noise_current": 3e-7, "noise": "exponential", "charge": 0.5},
    {"noise_current": 3e-7, "noise": "binomial", "transmission": 0.3},
    {},
], ids=["poisson", "poisson-minus-2e", "bipoisson", "exponential", "binomial", "gauss"])
def test_round_trip(kw):
    j = lab(**kw)
    assert Junction.from_dict(json.loads(json.dumps(j.to_dict()))) == j  # exact
    p = j.problem(dt=0.02)
    back = Junction.from_problem(p, Ic=j.Ic, C=j.C)
    for k in ("T", "bias", "noise_current", "charge", "back_ratio", "transmission", "sign"):
        a, b = getattr(back, k), getattr(j, k)
        assert (a is None and b is None) or a == pytest.approx(b, rel=1e-12), k
    assert back.Q0 == pytest.approx(j.Q0, rel=1e-12) and back.resistance == pytest.approx(100.0, rel=1e-12)
    q = back.problem(dt=0.02)
    for k in ("alpha", "D", "lam", "rate", "rate_back", "transmission"):
        assert getattr(q, k) == pytest.approx(getattr(p, k), rel=1e-12)
    # the cubic maps back too, and R and Q describe the same junction
    assert Junction.from_problem(j.problem("cubic"), Ic=j.Ic, C=j.C).bias == pytest.approx(0.95, rel=1e-12)
    assert lab(R=None, Q=j.Q0, **kw).problem().alpha == pytest.approx(p.alpha, rel=1e-12)


def test_cubic_is_the_leading_order_of_the_washboard():
    """DeltaU_washboard / DeltaU_cubic = 1 + eps/20 + 9 eps^2/1120 + ... (eps = 1 - s, series of
    2[sqrt(1-s^2) - s arccos s] over (4 sqrt(2)/3) eps^(3/2)), and omega_0 = (2 eps)^(1/4) (1 -
    eps/8 + ...): the errors are first order in eps with these coefficients."""
    for eps in (1e-1, 1e-2, 1e-3):
        j = lab(bias=1 - eps)
        assert j.delta_U_cubic == pytest.approx(4 * math.sqrt(2) / 3 * j.E_J * eps**1.5, rel=1e-12)
        r = j.delta_U / j.delta_U_cubic
        assert (r - 1) / eps == pytest.approx(1 / 20 + 9 / 1120 * eps, abs=eps**2)  # third term O(eps^2)
        assert j.delta_U_over_kT / j.delta_U_cubic_over_kT == pytest.approx(r, rel=1e-12)
        w = j.washboard().omega0 / j.cubic().omega0
        assert (w - 1) / eps == pytest.approx(-1 / 8, abs=eps)
    assert float(_barrier(0.7)) == pytest.approx(Washboard(0.7).delta_U, rel=1e-14)


@pytest.mark.parametrize("kw, match", [
    ({"Ic": -1e-6}, r"Ic \(A\) must be finite and in \(0, inf\)"),
    ({"bias": 1.0}, r"bias = I_b/Ic must be finite and in \(0, 1\)"),
    ({"bias": 0.0}, r"bias"),
    ({"T": -0.1}, r"T \(K\) must be finite and in \[0, inf\)"),
    ({"Q": 5.0}, "give the damping as R"),
    ({"C": math.inf}, r"C \(F\)"),
    ({"T": 0.0}, "no noise"),
    ({"noise_current": -1e-7}, "noise_current"),
    ({"noise_current": 1e-7, "noise": "binomial"}, "needs transmission"),
    ({"transmission": 0.3}, "transmission belongs to noise binomial"),
    ({"noise": "gamma"}, "noise must be one of"),
    ({"sign": 0}, "sign must be"),
    ({"noise_current": 1e-7, "charge": 0.0}, r"charge \(e\)"),
])
def test_bad_junctions(kw, match):
    with pytest.raises(ValueError, match=match):
        lab(**kw)


# ----------------------------------------------------------------------------- the turnover
def test_separatrix_actions_and_depopulation_limits():
    c = Cubic()
    assert separatrix_action(c) == pytest.approx(36 / 5 * c.delta_U / c.omega0, rel=1e-9)  # exact
    # the untilted washboard's separatrix is the pendulum's, run twice: 2 * 8
    assert separatrix_action(Washboard(1e-9)) == pytest.approx(16.0, rel=1e-6)
    # A(Delta) -> Delta (energy diffusion) and -> 1 - 2 exp(-Delta/4)/sqrt(pi Delta) (Kramers)
    assert depopulation_factor(1e-8) == pytest.approx(1e-8, rel=1e-3)
    for d in (40.0, 80.0):
        tail = 2 * math.exp(-d / 4) / math.sqrt(math.pi * d)
        assert 1 - depopulation_factor(d) == pytest.approx(tail, rel=0.1)  # next term O(1/Delta)
    a = depopulation_factor([0.1, 1.0, 10.0])
    assert np.all(np.diff(a) > 0) and np.all(a < 1)
    w = Washboard(0.9)
    kT = w.delta_U / 10  # noqa: N806
    # strong damping: Kramers; weak damping: energy diffusion (Kramers 1940, Buettiker-Harris-Landauer)
    assert turnover_prefactor(w, 5.0, kT) == pytest.approx(kramers_prefactor(w, 5.0), rel=1e-9)
    # (A/Delta = 1 - O(sqrt(Delta)): 0.27% at alpha = 1e-7, Delta = 8e-6; here Delta = 8e-8)
    ed = energy_diffusion_prefactor(w, 1e-9, kT)
    assert turnover_prefactor(w, 1e-9, kT) == pytest.approx(ed, rel=5e-4)


def test_gaussian_rate_is_the_turnover_rate_in_per_second():
    j = lab()
    r = rate(j)
    p = j.problem()
    kT = p.D / 2  # noqa: N806
    t = turnover_prefactor(p.potential, p.alpha, kT) * math.exp(p.delta_U / kT)
    assert r["rate"] == pytest.approx(j.omega_p0 / t, rel=1e-12)
    assert r["S_over_theta"] == pytest.approx(j.delta_U_over_kT, rel=1e-12)
    assert r["Z"] == pytest.approx(prefactor(p))


# ----------------------------------------------------------------------------- Fulton-Dunkleberger
def test_fulton_dunkleberger_of_an_exponential_rate_is_gumbel():
    """Gamma = G0 exp(beta s), ramp r: the switching bias is Gumbel-distributed, mean (ln(beta r/G0) -
    gamma_E)/beta, std pi/(beta sqrt 6). The grid starts at s = 0, which cuts off the Gumbel's
    left tail of mass c = G0/(beta r) (1.25e-9 here: a relative change of the std of ~c (beta
    mean)^2 = 5e-7); the trapezoids' error is (ds/std)^2 ~ 1e-6."""
    g0, beta, r = 1e-6, 400.0, 2.0
    s = np.linspace(0.0, 0.1, 20001)
    fd = fulton_dunkleberger(s, math.log(g0) + beta * s, r)
    assert fd["mean"] == pytest.approx((math.log(beta * r / g0) - np.euler_gamma) / beta, rel=1e-5)
    assert fd["std"] == pytest.approx(math.pi / (beta * math.sqrt(6)), rel=1e-5)
    assert fd["survival_end"] < 1e-30


def test_histogram_matches_the_rates_point_by_point():
    """The histogram's prefactor grid and window against Fulton-Dunkleberger on rate() at each
    bias (the prefactor computed exactly at every point)."""
    j = lab()
    h = switching_histogram(j, 1e-4)["plus"]
    s = np.linspace(h["mean_bias"] - 8 * h["std_bias"], h["mean_bias"] + 5 * h["std_bias"], 131)
    lg = [math.log(rate(j.replace(bias=float(b)))["rate"]) for b in s]
    fd = fulton_dunkleberger(s, lg, 1e-4 / j.Ic)
    assert h["mean_bias"] == pytest.approx(fd["mean"], abs=1e-3 * h["std_bias"])
    assert h["std_bias"] == pytest.approx(fd["std"], rel=2e-3)
    with pytest.raises(ValueError, match="reaches Ic before the junction switches"):
        switching_histogram(j, 1e9)
    with pytest.raises(ValueError, match="ramp must be finite and > 0"):
        switching_histogram(j, -1.0)


# ----------------------------------------------------------------------------- CLI
ARGS = ["junction", "--Ic", "1e-6", "--C", "1e-12", "--R", "100", "--T", "0.05", "--bias", "0.95"]


def test_cli_json_and_problem_for_simulate(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(ARGS + ["--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    j = lab()
    for k in ("omega_p", "Q", "E_J_over_k", "delta_U_over_kT", "delta_U_cubic_over_kT", "problem",
              "rate_plus", "rate_minus", "histogram", "prefactor"):
        assert k in out, k
    assert out["omega_p"] == pytest.approx(j.omega_p) and out["Q"] == pytest.approx(j.Q_bias)
    assert out["delta_U_over_kT"] == pytest.approx(j.delta_U_over_kT)
    assert out["rate_plus"] == pytest.approx(rate(j)["rate"], rel=1e-9)
    # escape simulate takes the problem as printed
    args = build_parser().parse_args(["simulate", *out["simulate_args"], "--events", "10"])
    assert problem_from_args(args) == j.problem()
    # --Q instead of --R: the same problem
    q = ARGS[:5] + ["--Q", repr(j.Q0)] + ARGS[7:]
    assert main(q + ["--json", "--no-histogram"]) == 0
    assert json.loads(capsys.readouterr().out)["problem"] == pytest.approx(out["problem"])
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("kw", [{"noise": "bipoisson", "back_ratio": 0.4},
                                {"noise": "binomial", "transmission": 0.3},
                                {"noise": "exponential", "sign": -1}])
def test_simulate_takes_the_problem_of_every_law(kw):
    from escape.cli.junction import simulate_args, simulate_fields

    p = lab(noise_current=1e-7, **kw).problem()
    args = build_parser().parse_args(["simulate", *simulate_args(simulate_fields(p)), "--events", "10"])
    assert problem_from_args(args) == p


@pytest.mark.parametrize("extra, match", [
    (["--Ic=-1e-6"], "Ic"), (["--bias", "1.2"], "bias"), (["--T=-1"], "T"),
    (["--Q", "3"], "not allowed with"), (["--ramp", "1e9"], "reaches Ic"),
    (["--noise-current", "1e-7", "--noise", "binomial"], "needs transmission"),
    (["--noise-current", "1e-7", "--sign", "x"], "sign"),
])
def test_cli_bad_input_is_one_line_and_exit_2(extra, match, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    try:
        code = main(ARGS + extra)
    except SystemExit as exc:  # argparse's own errors (one line: the parser's error is replaced)
        code = exc.code
    assert code == 2
    err = capsys.readouterr()
    assert err.out == "" and len(err.err.strip().splitlines()) == 1 and match in err.err
    assert list(tmp_path.iterdir()) == []


def test_cli_plain_output(capsys):
    assert main(ARGS) == 0
    out = capsys.readouterr().out
    assert "DeltaU/kT = 10.08 (washboard)" in out and "E_J/k_B = 23.84 K" in out
    assert "escape simulate --potential washboard --tilt 0.95" in out
    assert "rate: Gamma = 1.754e+05 s^-1" in out and "mean switching current 942.8 nA" in out


# ----------------------------------------------------------------------------- specs
def _documented_example() -> str:
    """The example spec of docs/junction.md ("Sweep specs"): its indented block."""
    text = (Path(__file__).resolve().parents[2] / "docs" / "junction.md").read_text()
    block = text.split("\n## Sweep specs\n", 1)[1].split(":\n\n", 1)[1].split("\n\nA point with", 1)[0]
    return textwrap.dedent(block)


#: The documented example (bias 0.90), then a point that changes the sign, the law and the potential.
SPEC = '[sweep]\nname = "bias"\nseed = 1\n\n' + _documented_example() + """

[[points]]
id = "s0.92-minus"
sign = "-"
dt = 0.02
junction = {bias = 0.92, noise = "binomial", transmission = 0.3, potential = "cubic"}
"""


def test_spec_sweeps_the_bias_of_a_junction():
    sw = parse_spec(SPEC)
    a, b = sw.points
    assert a.problem == lab(bias=0.90, noise_current=1e-7).problem()
    jb = lab(bias=0.92, noise_current=1e-7, noise="binomial", transmission=0.3, sign=-1)
    assert b.problem == jb.problem("cubic", dt=0.02)


@pytest.mark.parametrize("edit, match", [
    (("junction.bias = 0.90", "junction.bias = 1.5"), r"point 's0.90' \(#1\): field 'junction': bias"),
    (("junction.bias = 0.90", "junction.bias = 0.9\nD = 0.1"),
     r"field\(s\) \['D'\] and 'junction' both given"),
    (("junction.bias = 0.90", "junction.Rn = 3.0"), r"unknown field\(s\) \['Rn'\]"),
    (('sign = "+"\n', ""), "field 'sign' is missing"),
    (("T = 0.05, ", ""), r"\['T'\] missing"),
    (("junction.bias = 0.90", 'junction.bias = "high"'), "'junction.bias' must be a number"),
])
def test_spec_junction_errors(edit, match):
    with pytest.raises(ValueError, match=match):
        parse_spec(SPEC.replace(*edit, 1))


# ----------------------------------------------------------------------------- slow physics checks
@pytest.mark.slow
def test_gaussian_limit_of_the_shot_noise_rates():
    """I_N -> 0: the WKB rates of both signs tend to the Gaussian rate at the same theta, the
    deviations linear in I_N (the third and fourth cumulants' first order at fixed lam), and so is
    the asymmetry log(Gamma-/Gamma+). Measured at 2 and 4 nA: log asymmetry -0.203 and -0.377
    (ratio 1.86: the second order is 7% there), so the check runs 8 times lower, where it is ~1%."""
    dev, asym = [], []
    for i_n in (0.25e-9, 0.5e-9):
        j = lab(bias=0.9, noise_current=i_n)
        p = j.problem()
        gauss = j.to_rate(1.0 / (prefactor(p) * math.exp(2 * p.alpha * p.delta_U / p.theta)))
        rp, rm = rate(j, sign=1)["rate"], rate(j, sign=-1)["rate"]
        assert rp > gauss > rm  # kappa_3 > 0 pushing towards the barrier helps
        dev.append((math.log(rp / gauss), math.log(gauss / rm)))
        asym.append(math.log(rm / rp))
    assert dev[1][0] / dev[0][0] == pytest.approx(2.0, rel=0.05)
    assert dev[1][1] / dev[0][1] == pytest.approx(2.0, rel=0.05)
    assert asym[1] / asym[0] == pytest.approx(2.0, rel=0.03)


@pytest.mark.slow
@pytest.mark.parametrize("Q, barrier", [(1.0, 5.0), (3.0, 8.0), (30.0, 8.0)])  # noqa: N803
def test_exact_escape_time_is_the_turnover_formula(Q, barrier):  # noqa: N803
    """The exact mean escape time (escape.mfpt) of the mapped Gaussian problem against
    Mel'nikov-Meshkov's turnover formula, which is the leading term in kT/DeltaU: its error must
    be of that order. Measured on the washboard at s = 0.95 (docs/junction.md's table, minutes
    each on the 2-core CPU): T_exact/T_MM - 1 = 0.046 (Q = 1, 5 kT), 0.021 (Q = 3, 8 kT), 0.065
    (Q = 30, 8 kT), 0.158 (Q = 30, 5 kT), 0.092 +- 0.042 (Q = 10, 8 kT): coefficients of kT/DeltaU
    0.17-0.79. The bound: a coefficient of 1. These three points: 160, 505, 152 s on the loaded
    2-core CPU (2026-12-23)."""
    from escape.mfpt import mfpt

    w = Washboard(0.95)
    j = Junction(Ic=1e-6, C=1e-12, Q=Q / w.omega0, bias=0.95,
                 T=w.delta_U / barrier * Junction(**LAB).E_J / KB)
    p = j.problem()
    assert j.Q_bias == pytest.approx(Q) and j.delta_U_over_kT == pytest.approx(barrier, rel=1e-6)
    m = mfpt(p, n=(16, 24, 32))
    t_mm = prefactor(p) * math.exp(barrier)
    assert abs(m.T / t_mm - 1) < 1.0 / barrier + 3 * m.T_err / m.T, (m, t_mm)


@pytest.mark.slow
def test_simulated_rate_of_the_mapped_problem_is_the_exact_one():
    """A small CPU simulation of the mapped Gaussian problem (Q(s) = 3, DeltaU/kT = 3) against the
    exact escape time: within 3 standard errors plus the dt = 0.05 bias bound (0.7%, docs/results.md)."""
    from escape.mfpt import mfpt
    from escape.simulate import simulate

    w = Washboard(0.95)
    j = Junction(Ic=1e-6, C=1e-12, Q=3.0 / w.omega0, bias=0.95, T=w.delta_U / 3.0 * lab().E_J / KB)
    p = j.problem()
    m = mfpt(p, n=(16, 24, 32))
    r = simulate(p, events=4000, particles=512, device="cpu", seed=3, progress=False)
    assert abs(r.mean_time / m.T - 1) < 3 * r.stderr / r.mean_time + 0.007 + 3 * m.T_err / m.T
    assert j.to_rate(1 / r.mean_time) == pytest.approx(j.omega_p0 / r.mean_time)


def test_problem_of_the_mapped_gaussian_is_a_plain_problem():
    p = lab().problem()
    assert Problem.from_dict(p.to_dict()) == p
