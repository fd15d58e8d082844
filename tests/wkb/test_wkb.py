"""WKB theory: Hamiltonian, the two solvers, limits and the paper's claims.

Tolerances: both solvers reach |S error| ~ 1e-9 relative (BVP: O(delta^3) tails with
delta = 1e-4 of the well width and collocation tol 1e-8; shooting: closest approach ~1e-3 of
the width with cubic tails), measured against S = 2 alpha DeltaU in the Gaussian limit; the
tests ask for 1e-6 (Gaussian) and 1e-5 (agreement), a margin of >= 100.
"""

import json
import math

import numpy as np
import pytest
import sympy as sp

from escape import wkb
from escape.cli import main
from escape.hamiltonian import Hamiltonian, NoiseTerm, parse_cumulants
from escape.potential import Cubic, Washboard
from escape.problem import Problem

PAPER = {"theta": 0.00042, "ratio": 0.3, "current": 0.015}  # the paper's Fig. 2 parameters


def paper(sign, **kw):
    return wkb.WKBParams.from_groups(PAPER["theta"], PAPER["ratio"], PAPER["current"], sign=sign, **kw)


# ---------------------------------------------------------------------------- Hamiltonian
@pytest.mark.parametrize("pot", [Cubic(), Washboard()])
@pytest.mark.parametrize("order", [None, 3, 4])
@pytest.mark.parametrize("sign", [1, -1])
def test_hamilton_equations_are_those_of_H(pot, order, sign):
    noise = NoiseTerm(0.4, 20.0, 0.03, sign, order)
    ham = Hamiltonian(pot, 0.5, noise)
    rng = np.random.default_rng(3)
    z = rng.normal(scale=[0.1, 0.05, 0.02, 0.02], size=(7, 4)).T  # (4, 7) points
    h = 1e-6
    fd = np.array([(ham.H(z + h * e[:, None]) - ham.H(z - h * e[:, None])) / (2 * h) for e in np.eye(4)])
    # Central differences: error ~ h^2 |H'''| ~ 1e-12 against gradients ~ 1e-2.
    np.testing.assert_allclose(ham.grad(z), fd, rtol=0, atol=1e-9)
    f = ham.rhs(z)
    np.testing.assert_allclose(f, [fd[2], fd[3], -fd[0], -fd[1]], rtol=0, atol=1e-9)
    fdj = np.array([(ham.rhs(z + h * e[:, None]) - ham.rhs(z - h * e[:, None])) / (2 * h)
                    for e in np.eye(4)])  # (4 in, 4 out, m)
    np.testing.assert_allclose(ham.jac(z), np.transpose(fdj, (1, 0, 2)), rtol=0, atol=1e-7)


def test_hamiltonian_matches_sympy_derivation():
    """H from the WKB substitution into the FPE, derived symbolically, and its equations."""
    x, y, px, py = sp.symbols("x y p_x p_y", real=True)
    al, g, ell, cur, a, b = sp.symbols("alpha g ell I a b", positive=True)
    s = -1
    U = a * x - b * x**3 / 3
    # FPE operator acting on exp(phi/theta) at leading order: d_y -> p_y/theta etc.;
    # theta * Lambda = I/ell, alpha D/theta = g, lambda/theta = ell.
    H = (y * px - (al * y + sp.diff(U, x)) * py - g / 2 * py**2
         - cur / ell * (sp.exp(-s * ell * py) - 1 + s * ell * py))
    vals = {al: 0.5, g: 0.3, ell: 15.0, cur: 0.04, a: 0.0093101, b: 0.4965}
    ham = Hamiltonian(Cubic(), 0.5, NoiseTerm(0.3, 15.0, 0.04, s))
    eqs = [sp.diff(H, px), sp.diff(H, py), -sp.diff(H, x), -sp.diff(H, y)]
    # Paper's y' equation (Eq. Ham_sys), lower sign: s = -1.
    paper_ydot = -al * y - sp.diff(U, x) - g * py + s * cur * (sp.exp(-s * ell * py) - 1)
    assert sp.simplify(eqs[1] - paper_ydot) == 0
    # The paper's px' = px U'' is not Hamilton's equation; px' = py U'' is.
    assert sp.simplify(eqs[2] - py * sp.diff(U, x, 2)) == 0
    assert sp.simplify(eqs[2] - px * sp.diff(U, x, 2)) != 0
    fH = sp.lambdify((x, y, px, py), H.subs(vals), "numpy")
    feq = sp.lambdify((x, y, px, py), [e.subs(vals) for e in eqs], "numpy")
    z = np.array([0.05, -0.02, 0.01, -0.03])
    assert ham.H(z) == pytest.approx(float(fH(*z)), rel=1e-12)
    np.testing.assert_allclose(ham.rhs(z), np.array(feq(*z), dtype=float), rtol=1e-12)


def test_noise_term_series_and_truncation():
    p = np.linspace(-0.05, 0.05, 11)
    full = NoiseTerm(0.2, 10.0, 0.08, 1)
    # A 12th-order truncation matches the full exponential to (l p)^13/13! ~ 1e-10 relative.
    np.testing.assert_allclose(full.K(p), NoiseTerm(0.2, 10.0, 0.08, 1, 12).K(p), rtol=1e-10, atol=0)
    np.testing.assert_allclose(full.dK(p), NoiseTerm(0.2, 10.0, 0.08, 1, 12).dK(p), rtol=1e-9, atol=1e-18)
    # Second order: the Gaussian K = q p^2/2 with q = g + I l.
    np.testing.assert_allclose(NoiseTerm(0.2, 10.0, 0.08, 1, 2).K(p), 0.5 * full.q * p**2, rtol=1e-14)
    # Tiny l: the series branch of (e^z - 1 - z)/z^2 (no cancellation).
    tiny = NoiseTerm(0.0, 1e-9, 1e3, -1)
    np.testing.assert_allclose(tiny.K(p), 0.5 * 1e-6 * p**2 * (1 + 1e-9 * p / 3), rtol=1e-12)
    assert parse_cumulants("all") is None and parse_cumulants("3") == 3
    with pytest.raises(ValueError):
        parse_cumulants("2.5")


# ---------------------------------------------------------------------------- parameters
def test_params_constructors():
    prob = Problem.from_groups(0.00042, 0.3, 0.015, sign=-1)
    a, b = wkb.WKBParams.from_problem(prob), paper(-1)
    for k in ("alpha", "gauss_share", "lam_over_theta", "current", "sign"):
        assert getattr(a, k) == pytest.approx(getattr(b, k), rel=1e-12)
    assert b.ratio == pytest.approx(0.3) and b.q == pytest.approx(1.0)
    g = wkb.WKBParams.from_groups(0.00042, 0.0, None, sign=1)
    assert g.lam_over_theta == 0.0 and g.current == 0.0 and g.gauss_share == 1.0
    pp = wkb.WKBParams.pure_poisson(0.05, sign=1)
    assert pp.gauss_share == 0.0 and pp.lam_over_theta == pytest.approx(20.0)
    with pytest.raises(ValueError):
        wkb.WKBParams(alpha=0.0)
    with pytest.raises(ValueError):
        wkb.WKBParams.from_groups(0.00042, 0.3, None, sign=1)


# ---------------------------------------------------------------------------- limits
@pytest.mark.parametrize("alpha", [0.2, 0.5, 1.0])
@pytest.mark.parametrize("pot", [Cubic(), Washboard()])
def test_gaussian_limit(alpha, pot):
    r = wkb.action(wkb.WKBParams(potential=pot, alpha=alpha))
    assert r.exists and r.status == 0
    assert r.S == pytest.approx(2 * alpha * pot.delta_U, rel=1e-6)
    # H = 0 on the orbit: terms of H are ~ 1e-4 (DeltaU-scale momenta times forces).
    assert r.H_max < 1e-9 * r.S


def test_gaussian_orbit_relation():
    t, z = wkb.gaussian_orbit(Cubic(), 0.5)
    ham = wkb.WKBParams().hamiltonian()
    assert np.max(np.abs(ham.H(z))) < 1e-12
    # p . q' integrates to -2 alpha DeltaU (trapezoid on 4001 points: error ~1e-5 relative).
    A = np.trapezoid(ham.lagrangian(z), t)
    assert -A == pytest.approx(Cubic().delta_U, rel=1e-4)


@pytest.mark.parametrize("params,cum", [
    (paper(1), "all"),
    pytest.param(wkb.WKBParams(), "all", marks=pytest.mark.slow),
    pytest.param(paper(-1), "3", marks=pytest.mark.slow),
    pytest.param(wkb.WKBParams.pure_poisson(1 / 50, sign=1), "all", marks=pytest.mark.slow),
    pytest.param(wkb.WKBParams.pure_poisson(1 / 10, sign=-1), "all", marks=pytest.mark.slow),
])
@pytest.mark.slow  # 20 s for the default case
def test_two_methods_agree(params, cum):
    rb = wkb.action(params, cumulants=cum, method="bvp")
    rs = wkb.action(params, cumulants=cum, method="shoot")
    assert rb.exists and rs.exists and rb.method == "bvp" and rs.method == "shoot"
    assert rb.S == pytest.approx(rs.S, rel=1e-5)
    # H is conserved along both orbits (relative to the size of its terms, ham.scale()).
    scale = params.hamiltonian(cum).scale()
    assert rb.H_max < 1e-8 * scale and rs.H_max < 1e-8 * scale


def test_orbit_ends_and_arrays():
    r = wkb.action(paper(1))
    assert r.t.shape == r.x.shape == r.py.shape and r.z.shape == (4, r.t.size)
    L = Cubic().x_max - Cubic().x_min
    assert np.hypot(r.x[0] - Cubic().x_min, r.y[0]) < 1e-3 * L
    assert np.hypot(r.x[-1] - Cubic().x_max, r.y[-1]) < 1e-3 * L
    assert np.all(np.diff(r.t) > 0)
    d = r.to_dict()
    assert {"S", "S_over_dU", "exists", "status", "H_max", "message"} <= set(d)


def test_sign_asymmetry_and_shot_share():
    sp_, sm = wkb.action(paper(1)), wkb.action(paper(-1))
    assert sp_.S < Cubic().delta_U < sm.S
    g = wkb.action(wkb.WKBParams.from_groups(0.00042, 0.0, None, sign=-1))
    assert g.S == pytest.approx(Cubic().delta_U, rel=1e-6)


def test_perturbation_theory_third_cumulant():
    """(S_- - S_+)/2 = (4 alpha^3/3) (kappa3/theta^2) J + O(l^3), J = int y^3 dt (signed).

    At fixed shot share r, kappa3/theta^2 = I l^2 = r l; the next odd terms (fifth cumulant
    and the product of the third and fourth) are O(l^3), so the ratio below tends to 1
    with an O(l^2) error; at l = 1 and r = 0.3 it is ~1e-4.
    """
    J = wkb.perturbation_J(Cubic(), 0.5)
    r, ell = 0.3, 1.0
    ps = [wkb.WKBParams.from_groups(1.0, r, r / ell, sign=s) for s in (1, -1)]
    Sp, Sm = (wkb.action(p).S for p in ps)
    pred = 4 * 0.5**3 / 3 * r * ell * J
    assert (Sm - Sp) / 2 == pytest.approx(pred, rel=1e-3)
    # With |y|^3 (as first stated) J is larger, but only by ~4.5e-5: y < 0 only on the
    # first small loops of the path (trapezoid error on 4001 points ~1e-6).
    t, z = wkb.gaussian_orbit(Cubic(), 0.5)
    Jabs = np.trapezoid(np.abs(z[1]) ** 3, t)
    assert 1e-5 < Jabs / J - 1 < 1e-4


@pytest.mark.slow  # 3.5 s
def test_truncation_error_scaling():
    """Full vs third cumulant at fixed shot share r as l = lam/theta -> 0.

    The first neglected term is the fourth cumulant, ~ r l^2, even in s: it shifts S_+ and
    S_- alike, so |S_all - S_3| ~ l^2 for each sign. In S_- - S_+ it cancels; the next odd
    terms give ~ l^3. The fitted exponents must be 2 and 3 within 0.1 (the next corrections
    are O(l) relative, l <= 2 here).
    """
    r = 0.3
    ells = np.array([0.5, 1.0, 2.0])
    d_each, d_asym = [], []
    for ell in ells:
        S = {}
        for cum in ("all", "3"):
            for s in (1, -1):
                S[(cum, s)] = wkb.action(wkb.WKBParams.from_groups(1.0, r, r / ell, sign=s), cumulants=cum).S
        d_each.append(abs(S[("all", 1)] - S[("3", 1)]))
        d_asym.append(abs((S[("all", -1)] - S[("all", 1)]) - (S[("3", -1)] - S[("3", 1)])))
    k_each = np.polyfit(np.log(ells), np.log(d_each), 1)[0]
    k_asym = np.polyfit(np.log(ells), np.log(d_asym), 1)[0]
    assert k_each == pytest.approx(2.0, abs=0.1)
    assert k_asym == pytest.approx(3.0, abs=0.1)


def test_cubic_vs_washboard_at_paper_parameters():
    """The paper: actions of the two potentials differ by < 0.01 %. What we find at its Fig. 2
    parameters: S differs by 0.33-0.35 % (the barriers themselves differ by 0.338 %), S/DeltaU
    by 1.0-1.2e-4, i.e. about the paper's bound for the normalised action only."""
    for s in (1, -1):
        c, w = wkb.action(paper(s)), wkb.action(paper(s, potential=Washboard()))
        assert 3.0e-3 < w.S / c.S - 1 < 3.6e-3
        assert 0.8e-4 < abs(w.S_over_dU / c.S_over_dU - 1) < 1.4e-4


@pytest.mark.slow  # 20 s
def test_third_cumulant_minus_connection_ends():
    """Pure Poisson, s = -1, third cumulant: the connection exists at 1/I = 40 and not at
    1/I = 42 (the paper: ends near 1/I = 32; we find 40.3, see docs/wkb.md). A missing
    connection is reported, not raised, with S = nan."""
    ok = wkb.action(wkb.WKBParams.pure_poisson(1 / 40, sign=-1), cumulants="3")
    assert ok.exists and ok.S_over_dU == pytest.approx(1.443, abs=2e-3)
    no = wkb.action(wkb.WKBParams.pure_poisson(1 / 42, sign=-1), cumulants="3")
    assert not no.exists and no.status == wkb.STATUS_NO_CONNECTION and math.isnan(no.S)
    assert math.isnan(no.S_over_dU) and no.message.startswith("no connection")
    # The full theory has the connection there.
    assert wkb.action(wkb.WKBParams.pure_poisson(1 / 42, sign=-1)).exists


def test_full_S_minus_rises_with_inverse_current():
    """The paper predicts a bell-shaped S_-(1/I) (pure Poisson, all cumulants). We find it
    increasing on 1..100 (docs/wkb_table.md); check a few points with continuation."""
    inv = [1.0, 20.0, 40.0, 60.0, 80.0]
    res = wkb.action_scan([wkb.WKBParams.pure_poisson(1 / v, sign=-1) for v in inv])
    S = np.array([r.S_over_dU for r in res])
    assert all(r.exists for r in res)
    assert np.all(np.diff(S) > 0)


@pytest.mark.slow  # ~110 s on two cores: the chain's continuation from 1/I = 90 to 120
def test_analysis_theory_continues_along_the_poisson_scan_but_invents_no_connection():
    # The analysis' chained theory (escape.analysis.wkb_actions): at 1/I = 100, s = -1, the
    # single-point solve finds no all-cumulant connection and continuation from 1/I = 90 does
    # (3.822, docs/wkb_table.md); at 120 continuation finds none either (none from 107.6 on).
    from escape.analysis import wkb_actions

    def prob(inv):
        return Problem.from_groups(0.00042, 1.0, 1.0 / inv, sign=-1)

    assert not wkb_actions(prob(100.0))["all"]["exists"]  # without the chain
    chain = wkb.ActionChain("all")
    a90, a100, a120 = (wkb_actions(prob(v), chain) for v in (90.0, 100.0, 120.0))
    assert a90["all"]["status"] != "continued" and a90["all"]["S_over_dU"] == pytest.approx(2.447, abs=2e-3)
    assert a100["all"]["exists"] and a100["all"]["status"] == "continued"
    assert a100["all"]["S_over_dU"] == pytest.approx(3.822, abs=2e-3)
    assert not a120["all"]["exists"] and math.isnan(a120["all"]["S"])
    assert not a100["3"]["exists"]  # the third cumulant ends at 40.28 (not continued)


def test_action_scan_continuation_matches_cold_start():
    ps = [wkb.WKBParams.from_groups(0.00042, r, r * 0.05, sign=-1) for r in (0.2, 0.4, 0.6)]
    scan = wkb.action_scan(ps)
    cold = wkb.action(ps[-1])
    assert scan[-1].S == pytest.approx(cold.S, rel=1e-7)


def test_action_chain_start_continues_from_the_given_orbit(monkeypatch):
    """``ActionChain(start=orbit)``: where the point's own solve fails, the chain continues from
    ``start`` (here the plain solve is made to fail) and finds the cold-start action."""
    from escape.wkb import _continuation

    p0, p1 = (wkb.WKBParams.from_groups(0.00042, r, r * 0.05, sign=-1) for r in (0.3, 0.35))
    start, cold = wkb.action(p0), wkb.action(p1)
    real = _continuation.action

    def no_cold_start(params, **kw):
        if kw.get("guess") is None:
            return wkb.ActionResult.failure(params, "all", wkb.STATUS_NO_CONNECTION, "bvp")
        return real(params, **kw)

    monkeypatch.setattr(_continuation, "action", no_cold_start)
    res, continued = wkb.ActionChain("all", start=start).action(p1)
    assert continued and res.exists
    assert res.S == pytest.approx(cold.S, rel=1e-7)
    assert not wkb.ActionChain("all").action(p1)[0].exists  # without start: nothing to continue
    with pytest.raises(ValueError, match="exists"):
        wkb.ActionChain("all", start=wkb.ActionResult.failure(p0, "all", wkb.STATUS_NO_CONNECTION, "bvp"))


# ---------------------------------------------------------------------------- CLI
def test_cli_action_json(capsys):
    rc = main(["action", "--theta", "0.00042", "--ratio", "0.3", "--current", "0.015", "--sign", "-",
               "--json"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    assert d["exists"] is True and d["status"] == 0
    assert d["S_over_dU"] == pytest.approx(wkb.action(paper(-1)).S_over_dU, rel=1e-8)
    assert d["S"] > 0 and d["H_max"] < 1e-10


@pytest.mark.slow  # 20 s
def test_cli_action_no_connection(capsys):
    rc = main(["action", "--D", "0", "--lam", str(1e-3 * 45), "--rate", str(1 / 45 / (1e-3 * 45)),
               "--sign", "-", "--cumulants", "3", "--json"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    assert d["exists"] is False and d["S"] is None and d["status"] == 1
