"""GMAM (geometric minimum action method): an action independent of shooting and solve_bvp.

Tolerances: with N = 200 segments the Richardson-extrapolated action is within 2e-7 of
S = 2 alpha DeltaU (Gaussian) and within 1e-6 of solve_bvp at the Fig. 2/3 point (measured
1.6e-7 and 2e-8 .. 1e-7); the un-extrapolated S_N has a relative error ~2e-5 (order 2 in
1/N). The tests ask for 2e-6 (Gaussian), 1e-5 (agreement with solve_bvp and the table), a
margin of ~10 over the measured error and 10x tighter than the issue's 1e-4.

Default suite (under a minute on the shared 2-core CPU, measured in docs/wkb.md): the inner
problem and the continued Lagrangian (no minimisation), Gaussian exact, the Fig. 3 r = 0.3 point
(both signs), the stopping rules, the command line. Everything else is ``-m slow``.
"""

import json

import numpy as np
import pytest

from escape import wkb
from escape.cli import main
from escape.hamiltonian import NoiseTerm
from escape.wkb import _gmam

FIG3 = {"theta": 0.00042, "ratio": 0.3, "current": 0.015}  # Fig. 3 at r = 0.3 (lam/theta = 20)
TABLE = {1: 0.970951, -1: 1.028234}  # docs/wkb_table.md (a), r = 0.30, all cumulants


def fig3(sign):
    return wkb.WKBParams.from_groups(FIG3["theta"], FIG3["ratio"], FIG3["current"], sign=sign)


@pytest.mark.parametrize("noise", [NoiseTerm(0.0, 50.0, 0.02, -1), NoiseTerm(0.0, 50.0, 0.02, 1),
                                   NoiseTerm(0.3, 20.0, 0.035, -1), NoiseTerm(0.3, 20.0, 0.035, 1, 3),
                                   NoiseTerm(0.3, 20.0, 0.035, -1, 3)])
def test_dK_inverse_solves_the_inner_problem(noise):  # noqa: N802
    lo, hi = noise.dK_range()
    t = np.linspace(max(lo, -0.5) * 0.999, min(hi, 0.5) * 0.999, 41)
    p = noise.dK_inverse(t)
    # Newton / closed form to rounding: |K'(p) - t| ~ 1e-16 against |t| ~ 1e-2.
    np.testing.assert_allclose(noise.dK(p), t, rtol=1e-10, atol=1e-15)
    assert np.all(noise.d2K(p) > 0)  # on the convex branch through p = 0
    if np.isfinite(lo):
        assert np.isnan(noise.dK_inverse(np.array([lo - 1e-3]))).all()  # no such force
    if np.isfinite(hi):
        assert np.isnan(noise.dK_inverse(np.array([hi + 1e-3]))).all()


@pytest.mark.slow  # 13 s: gMAM at two resolutions
def test_gaussian_exact_and_second_order():
    p = wkb.WKBParams()
    ham = p.hamiltonian()
    path = wkb.gaussian_orbit(p.potential, p.alpha)[1][:2]
    S = [wkb.gmam_path(ham, path, n_nodes=n)["S"] / p.delta_U for n in (50, 100, 200)]
    # Second order: S_N - S_2N shrinks by 4 (measured 3.74, 3.96).
    ratio = (S[0] - S[1]) / (S[1] - S[2])
    assert 3.5 < ratio < 4.5
    assert S[2] - 1.0 == pytest.approx(1.38e-5, rel=0.1)  # the error of S_200 itself
    r = wkb.action(p, method="gmam")
    assert r.exists and r.method == "gmam" and r.status == 0
    assert r.S == pytest.approx(2 * p.alpha * p.delta_U, rel=2e-6)
    # The reported error covers the true one (ladder 50, 100, 200: Richardson's change).
    assert r.info["levels"] == [50, 100, 200] and len(r.info["S_levels"]) == 3
    assert abs(r.S - 2 * p.alpha * p.delta_U) <= r.info["err"] < 1e-4 * r.S


def test_linear_flow_and_the_join_to_the_well_bottom():
    # Gaussian: the escape path near the well bottom is the time-reversed relaxation,
    # x'' = alpha x' - omega0^2 (x - x_min): eigenvalues alpha/2 +- i sqrt(omega0^2 - alpha^2/4).
    p = wkb.WKBParams()
    ham = p.hamiltonian()
    M = wkb.linear_flow(ham)
    w2 = float(p.potential.d2U(p.potential.x_min))
    lam = np.sort_complex(np.linalg.eigvals(M))
    ref = p.alpha / 2 + np.array([-1j, 1j]) * np.sqrt(w2 - p.alpha**2 / 4)
    np.testing.assert_allclose(lam, ref, rtol=1e-10)  # rounding of the 4x4 eigenproblem
    np.testing.assert_allclose(M[0], [0.0, 1.0], atol=1e-14)  # x' = y
    # A coarse path whose first node lies left of the well bottom with y > 0 (as at pure shot
    # noise, s = -1, 1/I = 92): a straight join to the well bottom runs backwards in time, the
    # join along the linearised escape path forward.
    ys, x0 = np.sqrt(w2), p.potential.x_min
    X = x0 + np.array([-0.005, -0.003, 0.0, 0.004, 0.01])
    Y = np.array([0.0005, 0.0024, 0.0043, 0.006, 0.0075])
    r = 0.002
    Xs, Ys = _gmam._start_on_circle(X, Y, x0, ys, r)
    assert not _gmam._feasible(Xs, Ys)
    Xs, Ys = _gmam._start_on_circle(X, Y, x0, ys, r, M)
    assert _gmam._feasible(Xs, Ys)
    # Node 0 on its circle, to the chord error of the linear cut between the join's points
    # (time steps 0.05/|lambda|: relative ~ 0.05^2/8 = 3e-4 at most; measured 2e-5).
    assert np.hypot(Xs[0] - x0, Ys[0] / ys) == pytest.approx(r, rel=3e-4)


@pytest.mark.parametrize("sign", [1, -1])
@pytest.mark.slow  # 25 s: gMAM of two points
def test_fig3_point_matches_bvp_and_table(sign):
    p = fig3(sign)
    g = wkb.action(p, method="gmam")
    b = wkb.action(p, method="bvp")
    assert g.exists and b.exists
    assert g.S == pytest.approx(b.S, rel=1e-5)
    assert g.S_over_dU == pytest.approx(TABLE[sign], abs=1e-5)  # table rounded to 5e-7
    # H = 0 along the GMAM path's (q, p): p_y from the inner problem, p_x from Hamilton's
    # p_y' equation, so H is a discretisation residual (measured 2.3e-5 of the scale at N=200).
    ham = p.hamiltonian()
    assert g.H_max < 1e-4 * ham.scale()
    # ... and the GMAM path is the BVP orbit: compare p_y at the same (x, y) points (nearest
    # orbit point); the momenta agree to the path's O(1/N^2) error.
    zb = b.z
    d = np.hypot(zb[0][:, None] - g.x[None, :], (zb[1][:, None] - g.y[None, :]) / 0.37)
    k = np.argmin(d, axis=0)
    far = np.hypot(g.x - p.potential.x_min, g.y / 0.37) > 0.05 * (p.potential.x_max - p.potential.x_min)
    assert np.max(d[k, np.arange(g.x.size)][far]) < 2e-3 * (p.potential.x_max - p.potential.x_min)
    assert np.max(np.abs(zb[3][k] - g.py)[far]) < 0.02 * np.max(np.abs(zb[3]))


@pytest.mark.slow
def test_third_cumulant_truncation():
    p = fig3(-1)
    g = wkb.action(p, method="gmam", cumulants="3")
    b = wkb.action(p, method="bvp", cumulants="3")
    assert g.cumulants == "3" and b.exists
    assert g.S == pytest.approx(b.S, rel=1e-5)
    assert g.S_over_dU == pytest.approx(1.030664, abs=1e-5)  # docs/wkb_table.md (a), r = 0.3


def test_bad_nodes():
    with pytest.raises(ValueError):
        wkb.action(fig3(1), method="gmam", gmam_nodes=31)


@pytest.mark.slow
def test_gmam_start_from_a_given_path():
    p = fig3(1)
    b = wkb.action(p, method="bvp")
    g = wkb.action(p, method="gmam", guess=b)
    assert g.info["start"] == "guess"
    assert g.S == pytest.approx(b.S, rel=1e-5)


def test_action_stopping_rule():
    # A loose action rule ends the minimisation after exactly s_rounds rounds (the node rule,
    # tol = 0, never can); the default rule leaves S within its discretisation error.
    p = wkb.WKBParams()
    ham = p.hamiltonian()
    path = wkb.gaussian_orbit(p.potential, p.alpha)[1][:2]
    r = wkb.gmam_path(ham, path, n_nodes=50, tol=0.0, s_tol=1e-3, s_rounds=3)
    assert r["ok"] and r["stop"] == "action" and r["outer"] == 3 and len(r["history"]) == 3
    assert r["spread"] <= 1e-3
    assert r["S"] / p.delta_U - 1.0 == pytest.approx(2.2e-4, rel=0.2)  # S_50 error: 4 x S_100's
    r = wkb.gmam_path(ham, path, n_nodes=50, tol=0.0, s_tol=0.0, max_outer=4)
    assert not r["ok"] and "not converged after 4" in r["why"] and "last change 0.0e" not in r["why"]


@pytest.mark.slow  # 11.5 s: gMAM in a subprocess
def test_cli_action_gmam_json(capsys):
    args = ["action", "--theta", "0.00042", "--ratio", "0.3", "--current", "0.015", "--sign", "+"]
    assert main(args + ["--json"]) == 0
    ref = json.loads(capsys.readouterr().out)
    assert main(args + ["--json", "--method", "gmam"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == set(ref) and out["method"] == "gmam"
    assert out["S_over_dU"] == pytest.approx(ref["S_over_dU"], rel=1e-5)
    assert main(args + ["--method", "gmam", "--nodes", "7"]) == 2
    assert "nodes" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize("row", [
    ("fig3", 0.6, 1, 0.945305), ("fig3", 0.6, -1, 1.060180), ("fig3", 1.0, 1, 0.915219),
    ("fig3", 1.0, -1, 1.110501), ("fig5", 10, 1, 0.955063), ("fig5", 10, -1, 1.051250),
    ("fig5", 50, 1, 0.818158), ("fig5", 50, -1, 1.367409), ("fig5", 85, -1, 2.158291),
])
def test_table_points(row):
    """More rows of docs/wkb_table.md (6 decimals) to 1e-5 absolute in S/DeltaU. s = -1 at
    1/I = 85 is started on the solve_bvp orbit: from its own start (slow arc) GMAM ends in
    another, higher local minimum (measured 2.159943, docs/wkb.md)."""
    scan, v, sign, ref = row
    if scan == "fig3":
        p = wkb.WKBParams.from_groups(0.00042, v, v * 0.00042 / 0.0084, sign=sign)
    else:
        p = wkb.WKBParams.pure_poisson(1.0 / v, sign=sign)
    guess = wkb.action(p, method="bvp") if (scan, v, sign) == ("fig5", 85, -1) else None
    g = wkb.action(p, method="gmam", guess=guess)
    assert g.exists, g.message
    assert g.S_over_dU == pytest.approx(ref, abs=1e-5 * max(1.0, ref))


def test_continued_lagrangian_below_the_true_one_at_the_force_bound():
    # Pure shot noise, s = -1: K' > -I (force f < I, no pulses); L -> I/l at the bound.
    noise = NoiseTerm(0.0, 95.0, 1.0 / 95.0, -1)
    lo, hi = noise.dK_range()
    assert lo == pytest.approx(-1.0 / 95.0) and hi == np.inf
    t_lo = lo + 1e-3 * abs(lo)  # a wide cut, so that the true L is available past it
    t = lo + abs(lo) * np.array([2e-3, 1.5e-3, 1e-3, 9e-4, 5e-4, 1e-4, 1e-6])
    p_true = noise.dK_inverse(t)
    L_true = p_true * t - noise.K(p_true)
    p, L = wkb.continued_lagrangian(noise, t, t_lo, np.inf)
    np.testing.assert_allclose(L[:3], L_true[:3], rtol=1e-12)  # exact inside the cut
    assert np.all(L[3:] < L_true[3:])  # a lower bound past it (L'' = 1/K'' grows)
    assert np.all(np.diff(p) < 0)  # t decreases, p = dL/dt = dL/dt with it: L stays convex
    # Finite past the bound itself (t < lo), where the true L is infinite.
    pb, Lb = wkb.continued_lagrangian(noise, np.array([lo - 1e-4]), t_lo, np.inf)
    assert np.isfinite(Lb).all() and np.isnan(noise.dK_inverse(np.array([lo - 1e-4]))).all()
    # C1 at the cut: the one-sided derivative of the continuation is p there.
    e = 1e-12
    _, Lm = wkb.continued_lagrangian(noise, np.array([t_lo - e]), t_lo, np.inf)
    _, Lp = wkb.continued_lagrangian(noise, np.array([t_lo + e]), t_lo, np.inf)
    pc = noise.dK_inverse(np.array([t_lo]))
    assert (Lp - Lm) / (2 * e) == pytest.approx(pc, rel=1e-3)


@pytest.mark.slow
def test_s_minus_pure_poisson_near_the_force_bound():
    """1/I = 95, s = -1: the orbit runs within 2e-4 of the force bound f = I for a long time
    (no pulses); GMAM started on the solve_bvp orbit stays inside the cut and agrees with it
    (measured 2.909815 at N = 100 vs 2.909819)."""
    p = wkb.WKBParams.pure_poisson(1.0 / 95.0, sign=-1)
    b = wkb.action(p, method="bvp")
    assert b.exists and b.S_over_dU == pytest.approx(2.909819, abs=2e-6)
    g = wkb.action(p, method="gmam", guess=b, gmam_nodes=100)
    assert g.exists, g.message
    assert g.info["bound_segments"] == 0
    assert 1e-4 < g.info["force_margin"] < 3e-4  # the path does graze the bound
    assert g.S_over_dU == pytest.approx(b.S_over_dU, abs=1e-5)


@pytest.mark.slow
def test_s_minus_at_1_over_I_100_action_rule():
    """1/I = 100, s = -1: the path grazes the bound (margin ~5e-7) and only the action rule
    stops; GMAM from the solve_bvp orbit (N = 100) confirms it (measured 3.821997 vs 3.822000)."""
    p = wkb.WKBParams.pure_poisson(1.0 / 100.0, sign=-1)
    b = wkb.action(p, method="bvp")
    assert b.exists and b.S_over_dU == pytest.approx(3.822000, abs=2e-6)
    g = wkb.action(p, method="gmam", guess=b, gmam_nodes=100)
    assert g.exists, g.message
    assert g.info["stop"] == "action" and g.info["bound_segments"] == 0
    assert 0 < g.info["force_margin"] < 1e-5
    assert g.S_over_dU == pytest.approx(b.S_over_dU, abs=1e-5)


@pytest.mark.slow
@pytest.mark.parametrize("row", [(2, 1, 0.990552), (2, -1, 1.009699), (8, 1, 0.963609), (8, -1, 1.040422),
                                 (65, 1, 0.778933), (65, -1, 1.583666)])
def test_fig5_points(row):
    """docs/wkb_table.md (b), all cumulants (scripts/gmam_fig5.py, docs/data/gmam_fig5.json:
    measured within 7e-7 relative). s = -1 at 1/I = 65: before the coarse-to-fine ladder the
    default start ended in another, higher local minimum (1.584602, +5.9e-4); now it is checked
    against the table like the others, and GMAM from the bvp orbit as well."""
    inv, sign, ref = row
    p = wkb.WKBParams.pure_poisson(1.0 / inv, sign=sign)
    if (inv, sign) == (65, -1):
        b = wkb.action(p, method="gmam", guess=wkb.action(p, method="bvp"))
        assert b.exists and b.S_over_dU == pytest.approx(ref, rel=5e-6)
    g = wkb.action(p, method="gmam")
    assert g.exists, g.message
    assert g.S_over_dU == pytest.approx(ref, rel=5e-6)  # table rounded to 5e-7; requirement 1e-4


@pytest.mark.slow
@pytest.mark.parametrize("inv, ref", [(92, 2.603263), (100, 3.822000)])
def test_s_minus_strong_asymmetry_from_the_default_start(inv, ref):
    """Issue 33: pure shot noise, s = -1, 1/I = 92 and 100 (the CLI's --ratio 1 --current 1/I
    --sign - --theta 0.00042 --alpha 0.5), from GMAM's own start. References: the continued
    solve_bvp chain (docs/wkb.md: 2.603263 at 92, 3.822000 at 100; GMAM from that orbit agrees).
    Before the coarse-to-fine ladder the default start ended at 2.6054137 (+8e-4) with err_N
    3.5e-7 in S against a true error of 3.7e-6. Now: within 1e-4 relative (the method's
    promise), and the reported error covers the true one."""
    p = wkb.WKBParams.pure_poisson(1.0 / inv, sign=-1)
    g = wkb.action(p, method="gmam")
    assert g.exists, g.message
    assert g.info["bound_segments"] == 0
    assert g.S_over_dU == pytest.approx(ref, rel=1e-4)
    assert abs(g.S_over_dU - ref) <= g.info["err"] / p.delta_U + 5e-7  # + the reference's rounding
    assert g.info["err"] < 1e-4 * g.S
