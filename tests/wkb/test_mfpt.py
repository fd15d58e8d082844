"""The backward-equation escape time (escape.mfpt): its discretization against a manufactured
solution, its Gaussian limit against Kramers' rate, and the simulator against it."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from escape.mfpt import ORDER_BAND, backward_matrix, make_grid, mfpt, mfpt_grid
from escape.problem import Problem
from escape.timescales import kramers_prefactor

DATA = Path(__file__).resolve().parents[2] / "docs" / "data"
THETA3 = Problem(D=1.0).delta_U / 3.0  # DeltaU/theta = 3 for the paper's cubic


def _gauss(dU_over_theta: float, **kw) -> Problem:  # noqa: N803
    p = Problem(D=1.0)
    theta = p.delta_U / dU_over_theta
    return Problem(D=theta / p.alpha, **kw)


def _manufactured(problem, n):
    """``(grid, A, rhs, L T_e, T_e)`` for a smooth T_e with the boundary conditions of the problem
    (T_e = 0 at x_exit, T_x = 0 at the left wall, T_v = 0 at the v edges, flat near them so that
    pulses beyond the edges see its value), ``L`` the exact backward operator."""
    g = make_grid(problem, n)
    x0, x1, v0, v1 = g.x[0], g.x[-1], g.v[0], g.v[-1]
    k = math.pi / (2.0 * (x1 - x0))
    vc, w = 0.5 * (v0 + v1), (v1 - v0) / 8.0

    def c(x):
        return np.cos(k * (x - x0))

    def dc(x):
        return -k * np.sin(k * (x - x0))

    def gv(v):
        return 1.0 + np.exp(-((v - vc) / w) ** 2)

    def dg(v):
        return -2.0 * (v - vc) / w**2 * np.exp(-((v - vc) / w) ** 2)

    def d2g(v):
        u = (v - vc) / w
        return (4.0 * u * u - 2.0) / w**2 * np.exp(-u * u)

    X, V = np.meshgrid(g.x, g.v, indexing="ij")  # noqa: N806
    s = problem.sign
    drift = -problem.alpha * V - problem.potential.dU(X) - s * problem.current
    L = (V * dc(X) * gv(V) + drift * c(X) * dg(V) + problem.alpha * problem.D / 2.0 * c(X) * d2g(V)  # noqa: N806
         + problem.rate * c(X) * (gv(V + s * problem.lam) - gv(V))
         + problem.rate_back * c(X) * (gv(V - s * problem.lam) - gv(V)))  # bipoisson's backward pulses
    A, rhs = backward_matrix(problem, g)  # noqa: N806
    return g, A, rhs, L, c(X) * gv(V)


def _manufactured_error(problem, n):
    """Max error of the discrete solution of L T = L T_e (``_manufactured``)."""
    import scipy.sparse.linalg as spl

    g, A, rhs, L, Te = _manufactured(problem, n)  # noqa: N806
    b = np.where(rhs != 0.0, L.ravel(), 0.0)
    T = spl.spsolve(A, b).reshape(g.shape)  # noqa: N806
    return float(np.max(np.abs(T - Te)))


def _residual(problem, n):
    """Max |A T_e - L T_e| over the nodes 4 pulses and 4 cells away from every edge (no solve)."""
    g, A, _, L, Te = _manufactured(problem, n)  # noqa: N806
    r = np.abs(A @ Te.ravel() - L.ravel()).reshape(g.shape)
    hv = g.v[1] - g.v[0]
    pad = int(math.ceil(4 * problem.lam / hv)) + 4
    return float(np.max(r[4:-4, pad:-pad]))


@pytest.mark.parametrize("problem", [
    _gauss(3.0),
    # shot noise and diffusion; pure shot noise (upwinded v): 20 s each, in the slow set
    pytest.param(Problem.from_groups(THETA3, 0.5, 0.025, sign=-1), marks=pytest.mark.slow),
    pytest.param(Problem.from_groups(THETA3, 1.0, 0.05, sign=1), marks=pytest.mark.slow),
    pytest.param(Problem.from_groups(THETA3, 0.5, 0.025, sign=-1, law="bipoisson", back_ratio=0.5),
                 marks=pytest.mark.slow),
    pytest.param(Problem.from_groups(THETA3, 1.0, 0.05, sign=1, law="bipoisson", back_ratio=0.3),
                 marks=pytest.mark.slow),
], ids=["gauss", "r0.5-minus", "r1-plus", "bipoisson-r0.5-minus", "bipoisson-r1-plus"])
@pytest.mark.slow  # 6 s for the Gaussian case
def test_discretization_is_second_order_on_a_manufactured_solution(problem):
    e1, e2 = _manufactured_error(problem, 12), _manufactured_error(problem, 24)
    assert 3.0 < e1 / e2 < 4.7  # 4 for second order (a first-order term would give 2)


@pytest.mark.data
@pytest.mark.slow  # 27-41 s (exact T on a fine grid)
def test_gaussian_point_matches_the_committed_simulation():
    """The 2-core CPU runs of docs/results.md at DeltaU/theta = 3 (precision.toml, dt = 0.05,
    float32, about 640,000 escapes each) and 4 (the dt ladder's four runs, 240,000 escapes
    each): the simulated T agrees with the exact one within 3 standard errors; and no single
    run is more than 0.7% off (the dt = 0.05 bias bound of docs/results.md)."""
    runs = {**json.load(open(DATA / "precision_cpu_summaries.json"))["runs"],
            **json.load(open(DATA / "precision_dt_cpu_summaries.json"))["runs"]}
    exact = {}
    checked = 0
    for r in runs.values():
        p = Problem.from_dict(r["problem"])
        if p.rate != 0 or abs(r["delta_U_over_theta"] - round(r["delta_U_over_theta"])) > 1e-6 \
                or round(r["delta_U_over_theta"]) not in (3, 4):
            continue
        key = round(r["delta_U_over_theta"])
        if key not in exact:
            exact[key] = mfpt(p, n=(16, 24, 32))
        m = exact[key]
        assert m.T_err < 2e-4 * m.T
        dev = r["mean_time"] / m.T - 1.0
        assert abs(dev) < 3.0 * r["stderr"] / m.T + 2e-4, (r["problem"], dev)
        assert abs(dev) < 7e-3
        checked += 1
    assert checked >= 6


@pytest.mark.data
@pytest.mark.slow  # 27-41 s (exact T on a fine grid)
def test_gaussian_point_at_s10_matches_the_committed_exact_time():
    """The CPU run at DeltaU/theta = 10 (precision_dt.toml's dt = 0.05 point, 60,000 escapes,
    docs/results.md) against the committed exact T of the same problem (mfpt_gauss.json, n = 24,
    32, 48): within 3 standard errors, and no more than 1.3% long (the bound docs/results.md
    states). And today's solver on coarser grids (n = 16, 24, 32, each 1.2-4.9% above the limit
    here) extrapolates to the committed T within the errors (measured: -0.035 +- 0.12%)."""
    (r,) = json.load(open(DATA / "precision_dt10_cpu_summaries.json"))["runs"].values()
    (ex,) = (q for q in json.load(open(DATA / "mfpt_gauss.json"))["points"] if q["id"] == "ratio-r0.000-p07")
    p = Problem.from_dict(r["problem"])
    assert p.rate == 0 and p.dt == 0.05 and p.theta == ex["theta"] and r["events"] >= 60000
    dev = r["mean_time"] / ex["T"] - 1.0
    err = math.hypot(r["stderr"] / r["mean_time"], ex["T_err"] / ex["T"])
    assert abs(dev) < 3.0 * err and dev < 0.013, (dev, err)
    coarse = mfpt(p, n=(16, 24, 32))
    assert abs(coarse.T / ex["T"] - 1.0) < 3.0 * coarse.T_err / coarse.T + 3.0 * ex["T_err"] / ex["T"]


def test_reach_and_validation():
    p = _gauss(3.0)
    default, _ = mfpt_grid(p, 8)
    far, _ = mfpt_grid(p, 8, K=30.0)
    assert far == pytest.approx(default, rel=3e-5)  # the grid reaches far enough
    with pytest.raises(ValueError, match=r"laws poisson, bipoisson only \(got law 'binomial': .*clock"):
        mfpt(Problem.from_groups(p.theta, 0.5, 0.025, law="binomial", transmission=0.3))
    with pytest.raises(ValueError, match="got law 'exponential': its pulse term integrates"):
        mfpt(Problem.from_groups(p.theta, 0.5, 0.025, law="exponential"))
    with pytest.raises(ValueError, match="three increasing integers"):
        mfpt(p, n=(8, 8, 16))
    with pytest.raises(ValueError, match="n must be an integer >= 4"):
        make_grid(p, 2)


@pytest.mark.slow
def test_gaussian_limit_is_kramers():
    """Kramers' moderate-damping rate is exact as theta -> 0: T_exact / T_Kramers - 1 is a
    series c1 theta/DeltaU + c2 (theta/DeltaU)^2 + ... (finite-barrier corrections), whose
    constant term, from three barriers, vanishes."""
    p0 = _gauss(1.0)
    z = kramers_prefactor(p0.potential, p0.alpha)
    s_list = (6.0, 9.0, 12.0)
    dev = []
    for s in s_list:
        p = _gauss(s)
        m = mfpt(p, n=(24, 32, 48))
        assert m.T_err < 1e-3 * m.T
        kT = p.theta / (2.0 * p.alpha)  # noqa: N806
        dev.append(m.T / (z * math.exp(p.delta_U / kT)) - 1.0)
    c2, c1, c0 = np.polyfit([1.0 / s for s in s_list], dev, 2)
    assert abs(c0) < 2e-3  # measured 1e-4
    assert 0.1 < c1 < 0.3  # measured 0.175: a correction of the size of theta/DeltaU


@pytest.mark.data
@pytest.mark.slow
@pytest.mark.parametrize("rid", ["ratio-r1.000-p00", "ratio-r1.000-m00"])
def test_pure_poisson_point_matches_the_committed_simulation(rid):
    """Pure shot noise (r = 1, no diffusion: the pulse term and the upwinded v drift), both signs:
    the CPU runs of precision.toml's ratio-r1.000 group at S/theta ~ 3 (650,000 escapes), and
    second-order convergence (with the pulse interpolated between nodes instead of spanning
    whole cells, s = +1 converged non-monotonically: 698.6, 711.3, 721.7, 720.8 at n = 12..32)."""
    r = json.load(open(DATA / "precision_cpu_summaries.json"))["runs"][rid]
    m = mfpt(Problem.from_dict(r["problem"]), n=(16, 24, 32))
    assert ORDER_BAND[0] <= m.order <= ORDER_BAND[1]
    assert m.T_err < 2e-4 * m.T
    dev = r["mean_time"] / m.T - 1.0
    assert abs(dev) < 3.0 * math.hypot(r["stderr"], m.T_err) / m.T, dev


def test_pulse_spans_whole_cells():
    p = Problem.from_groups(THETA3, 0.6, 0.03, sign=1)
    for n in (8, 13, 24):
        g = make_grid(p, n)
        cells = p.lam / (g.v[1] - g.v[0])
        assert cells == pytest.approx(round(cells), abs=1e-9) and abs(g.n_eff / n - 1) < 0.1
        # one mesh scaled by h: hx = hv / omega_0 on every grid (with hx from the n asked for,
        # hx/hv changed between grids and Richardson failed for mixed noise), x_exit a node
        hx, hv = np.diff(g.x), g.v[1] - g.v[0]
        assert np.allclose(hx * p.potential.omega0, hv, rtol=1e-9) and g.x[-1] == p.x_exit
    with pytest.raises(ValueError, match="choose n further apart"):
        mfpt(p, n=(8, 9, 10))


def _mfpt_check():
    import importlib.util

    path = Path(__file__).resolve().parents[2] / "scripts" / "mfpt_check.py"
    spec = importlib.util.spec_from_file_location("mfpt_check", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _on_grid(rows, sign, hi):
    """The rows of one sign at the integer S/theta = 4..hi (theta_ref points, off the integers,
    left out)."""
    return [r for r in rows if r["sign"] == sign and 3.99 < r["S_over_theta"] < hi + 0.01
            and abs(r["S_over_theta"] - round(r["S_over_theta"])) < 0.01]


def test_mfpt_check_models_on_exact_curves(tmp_path, capsys):
    """scripts/mfpt_check.py's analysis on a known T(theta) = Z exp(S/theta + c1 theta/dU):
    the theta model returns S exactly, the line is biased low (with the slope error of its T
    errors), the local slopes rise to S, and T_sim/T_exact is averaged with its weights."""
    mod = _mfpt_check()
    dU, S, Z, c1 = 1.7e-3, 1.7e-3 * 1.1, 30.0, 0.5  # noqa: N806
    rows = []
    for k, s in enumerate(range(3, 14)):
        th = S / s
        T = Z * math.exp(S / th + c1 * th / dU)  # noqa: N806
        rows.append({"group": "g", "sign": "+", "theta": th, "delta_U": dU, "S_wkb": S, "S_wkb3": 1.01 * S,
                     "S_over_theta": float(s), "T": T, "T_err": 1e-6 * T})
        if k < 2:
            rows[-1].update(T_sim=T * (1.0 + 0.01 * (-1) ** k), T_sim_err=0.01 * T,
                            sim_over_exact=0.01 * (-1) ** k, sim_over_exact_err=0.01)
    (e,) = mod.analyse(rows, mod.parse_windows("4-13,3-8"))
    assert e["S_wkb3_over_S_wkb"] == pytest.approx(1.01)
    theta_fit = e["fits"]["4-13"]["theta"]["S_over_S_wkb"]
    assert theta_fit == pytest.approx(1.0, abs=1e-8)
    assert e["fits"]["3-8"]["line"]["S_over_S_wkb"] < 0.98
    # the line's slope error from log T errors of 1e-6 at S/theta = 3..8: 1e-6 / sqrt(sum (s - 5.5)^2)
    assert e["fits"]["3-8"]["line"]["S_err_over_S_wkb"] == pytest.approx(1e-6 / math.sqrt(17.5), rel=1e-6)
    slopes = [q["slope_over_S_wkb"] for q in e["local"]]
    assert slopes == sorted(slopes) and 0.99 < slopes[-1] < 1.0
    # unit steps in S/theta and log T errors of 1e-6: each slope's error is sqrt(2) 1e-6 of S
    errs = [q["slope_err_over_S_wkb"] for q in e["local"]]
    assert errs == pytest.approx([math.sqrt(2) * 1e-6] * 10, rel=1e-6)
    assert e["sim_over_exact_mean"] == pytest.approx(0.0, abs=1e-12)
    assert e["sim_over_exact_mean_err"] == pytest.approx(0.01 / math.sqrt(2))
    # one solved point (a per-point run, combined later): no fit, no slope, and no error
    (one,) = mod.analyse(rows[5:6], mod.parse_windows("4-13"))
    assert one["fits"] == {} and one["local"] == []
    # --rows of another file's points (the transition probe's): one line and exit 1
    bad = tmp_path / "probe.json"
    bad.write_text(json.dumps({"points": [{k: v for k, v in rows[0].items() if k != "sign"}]}))
    assert mod.main(["spec", "--groups", "g", "--rows", str(bad)]) == 1
    assert capsys.readouterr().err.count("\n") == 1
    with pytest.raises(ValueError, match="not LOW-HIGH"):
        mod.parse_windows("3:8")
    with pytest.raises(ValueError, match="0 < LOW < HIGH"):
        mod.parse_windows("8-3")


def test_bipoisson_operator_is_consistent(monkeypatch):
    """The discrete operator applied to the smooth T_e of the manufactured solution approaches the
    exact L T_e (both pulse trains included) at least at second order, away from the edges
    (measured: 11 times smaller from n = 12 to 24); without the backward train the difference
    would not shrink (Lb |T_e(v - s lam) - T_e(v)| stays). And with Lb = 0 the bipoisson matrix
    is the Poisson law's, bit for bit."""
    bi = Problem.from_groups(THETA3, 0.6, 0.03, sign=1, law="bipoisson", back_ratio=0.4)
    r1, r2 = _residual(bi, 12), _residual(bi, 24)
    assert r1 / r2 > 3.5
    import escape.mfpt

    forward_only = escape.mfpt._pulses(bi)[:1]
    monkeypatch.setattr(escape.mfpt, "_pulses", lambda problem: forward_only)
    assert _residual(bi, 24) > 10.0 * r2
    monkeypatch.undo()
    q0 = Problem.from_groups(THETA3, 0.6, 0.03, sign=1, law="bipoisson", back_ratio=0.0)
    poisson = Problem.from_groups(THETA3, 0.6, 0.03, sign=1)
    assert q0.rate == poisson.rate and q0.current == poisson.current
    Aq, rq = backward_matrix(q0, make_grid(q0, 8))  # noqa: N806
    Ap, rp = backward_matrix(poisson, make_grid(poisson, 8))  # noqa: N806
    assert (Aq != Ap).nnz == 0 and np.array_equal(rq, rp)


@pytest.mark.data
@pytest.mark.slow
@pytest.mark.parametrize("rid", ["lawscpu-bipoisson-q0.5-r1.0-p00", "lawscpu-bipoisson-q0.5-r1.0-m00"])
def test_bipoisson_point_matches_the_committed_simulation(rid):
    """Pure bidirectional shot noise (q = 0.5, r = 1) at S/theta = 3, both signs: the CPU runs of
    scripts/laws_cpu.toml (about 40,000 escapes, docs/laws.md) against the exact T."""
    r = json.load(open(DATA / "laws_cpu_summaries.json"))["runs"][rid]
    p = Problem.from_dict(r["problem"])
    assert p.law == "bipoisson" and p.rate_back == pytest.approx(0.5 * p.rate)
    m = mfpt(p, n=(16, 24, 32))
    assert ORDER_BAND[0] <= m.order <= ORDER_BAND[1]
    assert m.T_err < 5e-4 * m.T
    dev = r["mean_time"] / m.T - 1.0
    assert abs(dev) < 3.0 * math.hypot(r["stderr"], m.T_err) / m.T, dev


@pytest.mark.data
def test_committed_r03_exact_times_to_s12_have_the_all_cumulant_exponent():
    """docs/results.md, "r = 0.3": on the committed exact T at S/theta = 4..12, both signs, the
    theta model on the window 4-12 returns the fraction of S_all that it returns of DeltaU on the
    Gaussian control's exact T at the same points to 1.5e-4 (measured: 4e-5), the local slopes
    agree to 1.5e-4 (measured: 9e-5), and the third-cumulant truncation lies more than ten
    times the theta model's difference above S_all."""
    mod = _mfpt_check()
    rows = json.loads((DATA / "mfpt_r03.json").read_text())["points"]
    gauss = json.loads((DATA / "mfpt_gauss.json").read_text())["points"]
    for sign in "+-":
        mine, ref = _on_grid(rows, sign, 12), _on_grid(gauss, sign, 12)
        assert sorted(round(r["S_over_theta"]) for r in mine) == list(range(4, 13))
        assert len(ref) == len(mine)
        (e,), (g,) = mod.analyse(mine, [(4.0, 12.0)]), mod.analyse(ref, [(4.0, 12.0)])
        fe, fg = e["fits"]["4-12"]["theta"], g["fits"]["4-12"]["theta"]
        diff = fe["S_over_S_wkb"] - fg["S_over_S_wkb"]
        assert abs(diff) < 1.5e-4, diff
        assert fe["S_err_over_S_wkb"] < 1e-4
        slopes = [(a["slope_over_S_wkb"], b["slope_over_S_wkb"])
                  for a, b in zip(e["local"], g["local"], strict=True)]
        assert len(slopes) == 8
        assert max(abs(a - b) for a, b in slopes) < 1.5e-4
        assert e["S_wkb3_over_S_wkb"] - 1.0 > 10.0 * max(abs(diff), 1e-4)


@pytest.mark.data
@pytest.mark.parametrize("name, tol", [("mfpt_r03.json", 3e-4), ("mfpt_r06.json", 3e-4),
                                       ("mfpt_r1.json", 5e-4), ("mfpt_invI60.json", 5e-4)])
@pytest.mark.slow  # 23 s: backward-equation solves of the committed files
def test_committed_exact_times_have_the_all_cumulant_exponent(name, tol):
    """docs/results.md, "Exact escape times with shot noise": on the committed exact T of mixed
    and pure shot noise (S/theta = 4..8, both signs) the theta model returns the fraction of
    S_all that it returns of DeltaU on the Gaussian control's exact T at the same points, to
    3e-4 (pure shot noise, whose T have larger errors: 5e-4), while the third-cumulant
    truncation lies 7 or more times that difference above S_all (where it has a connection:
    not at 1/I = 60, s = -1). The rows' S_all and S_3 are the theory's of today's code for the
    spec's points (the rows name them by id); theta_ref points (S/theta off the integers) are
    left out."""
    from escape.analysis import wkb_actions
    from escape.sweep import load_spec

    mod = _mfpt_check()
    rows = json.loads((DATA / name).read_text())["points"]
    gauss = json.loads((DATA / "mfpt_gauss.json").read_text())["points"]
    spec = Path(__file__).resolve().parents[2] / "scripts" / "precision.toml"
    points = {p.id: p.problem for p in load_spec(spec).points}
    for sign in "+-":
        mine, ref = _on_grid(rows, sign, 8), _on_grid(gauss, sign, 8)
        assert len(mine) == len(ref) == 5
        problem = points[mine[0]["id"]]
        assert problem.theta == pytest.approx(mine[0]["theta"], rel=1e-12)
        th = wkb_actions(problem)
        assert th["all"]["S"] == pytest.approx(mine[0]["S_wkb"], rel=1e-6)
        no_s3 = math.isnan(mine[0]["S_wkb3"])
        if no_s3:
            assert math.isnan(th["3"]["S"])
        else:
            assert th["3"]["S"] == pytest.approx(mine[0]["S_wkb3"], rel=1e-6)
        (e,), (g,) = mod.analyse(mine, [(4.0, 8.0)]), mod.analyse(ref, [(4.0, 8.0)])
        diff = e["fits"]["4-8"]["theta"]["S_over_S_wkb"] - g["fits"]["4-8"]["theta"]["S_over_S_wkb"]
        assert abs(diff) < tol
        if not no_s3:
            assert e["S_wkb3_over_S_wkb"] - 1.0 > 7.0 * max(abs(diff), 1e-4)
