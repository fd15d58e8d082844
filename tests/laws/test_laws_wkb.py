"""The WKB theory of every shot-noise law: the noise term from the law's K, its limits, the
weak-asymmetry formula, the third-cumulant truncation and the exponential law's pole."""

import math

import numpy as np
import pytest

from escape import wkb
from escape.hamiltonian import Hamiltonian, NoiseTerm
from escape.noise import LAWS, Groups
from escape.potential import Cubic

SHAPES = {"poisson": 0.0, "bipoisson": 0.4, "exponential": 0.0, "binomial": 0.3}


def _poisson_reference(g, ell, cur, s, p):
    """The Poisson noise term as written before the other laws (DESIGN section 3)."""
    z = -s * ell * p
    K = 0.5 * g * p**2 + (cur / ell) * (np.exp(z) - 1.0 - z)
    dK = g * p - s * cur * np.expm1(z)
    d2K = g + cur * ell * np.exp(z)
    return K, dK, d2K


@pytest.mark.parametrize("s", [1, -1])
def test_poisson_noise_term_is_todays(s):
    rng = np.random.default_rng(7)
    for _ in range(20):
        g, ell, cur = rng.uniform(0, 1), rng.uniform(0.5, 50), rng.uniform(1e-3, 0.1)
        nt = NoiseTerm(g, ell, cur, s)
        p = rng.uniform(-3, 3, 50) / ell
        p = p[np.abs(ell * p) > 1e-3]  # the reference cancels near 0 (the series there is exact)
        for a, b in zip((nt.K(p), nt.dK(p), nt.d2K(p)), _poisson_reference(g, ell, cur, s, p), strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-10, atol=0)


@pytest.mark.parametrize("name", list(LAWS))
@pytest.mark.parametrize("s", [1, -1])
def test_noise_term_is_the_laws_K_in_theta_units(name, s):
    """``K(p) = (g/2) p^2 + theta [K_z(-s p/theta) - kappa_1 (-s p/theta)]`` with the raw law's
    generating function (its own route, ``cgf``), at two thetas of one scan (theta drops out)."""
    rng = np.random.default_rng(11)
    cls = LAWS[name]
    for theta in (1e-3, 0.37):
        sh = SHAPES[name] if cls.shape_option else None
        law = cls.from_groups(Groups(theta, 0.6, 0.03), alpha=0.5, shape=sh)
        wg = law.wkb_groups(0.5)
        nt = NoiseTerm(wg["gauss_share"], wg["lam_over_theta"], wg["current"], s, None, name, law.shape)
        lo, hi = nt.p_domain()
        p = rng.uniform(-2, 2, 200) / nt.ell
        p = p[(p > 0.9 * lo) & (p < 0.9 * hi)]
        v = -s * p / theta
        K = 0.5 * nt.g * p**2 + theta * (law.cgf(v) - law.kappa(1) * v)
        dK = nt.g * p - s * (law.cgf(v, 1) - law.kappa(1))
        d2K = nt.g + law.cgf(v, 2) / theta
        mask = np.abs(nt.ell * p) > 1e-2  # the raw form cancels near 0
        np.testing.assert_allclose(nt.K(p)[mask], K[mask], rtol=1e-10)
        np.testing.assert_allclose(nt.dK(p), dK, rtol=1e-9, atol=1e-14 * law.kappa(1))
        np.testing.assert_allclose(nt.d2K(p), d2K, rtol=1e-10)
        assert nt.q == pytest.approx(1.0, rel=1e-13)
        # the third-cumulant truncation from kappa_1..kappa_3 of the raw law
        n3 = NoiseTerm(nt.g, nt.ell, nt.current, s, 3, name, law.shape)
        k3 = s**3 * law.kappa(3) / theta**2
        np.testing.assert_allclose(n3.K(p), 0.5 * (nt.g + law.kappa(2) / theta) * p**2 - k3 * p**3 / 6,
                                   rtol=1e-11, atol=1e-300)
        assert nt.kappa_scaled(3) == pytest.approx(k3, rel=1e-13)


@pytest.mark.parametrize("name", list(LAWS))
@pytest.mark.parametrize("g", [0.0, 0.3])
@pytest.mark.parametrize("s", [1, -1])
def test_dK_inverse_every_law(name, g, s):  # noqa: N802
    nt = NoiseTerm(g, 20.0, 0.03 * (1 - g), s, None, name, SHAPES[name])
    lo, hi = nt.dK_range()
    t = np.linspace(max(lo, -0.2), min(hi, 0.2), 41)[1:-1]
    p = nt.dK_inverse(t)
    np.testing.assert_allclose(nt.dK(p), t, rtol=1e-9, atol=1e-13)
    plo, phi = nt.p_domain()
    assert np.all((p > plo) & (p < phi))
    if math.isfinite(lo):
        assert np.isnan(nt.dK_inverse(np.array([lo - 1e-3]))).all()


def test_exponential_K_is_nan_past_the_pole():
    nt = NoiseTerm(0.2, 10.0, 0.04, 1, None, "exponential")
    lo, hi = nt.p_domain()
    assert (lo, hi) == (-0.1, math.inf)
    assert np.isnan(nt.K(np.array([-0.11, -0.2]))).all() and np.isfinite(nt.K(np.array([-0.099])))
    assert NoiseTerm(0.2, 10.0, 0.04, -1, None, "exponential").p_domain() == (-math.inf, 0.1)
    assert NoiseTerm(0.2, 10.0, 0.04, 1, 3, "exponential").p_domain() == (-math.inf, math.inf)


def _pair(law, shape, ratio=0.3, lot=20.0, **kw):
    cls = LAWS[law]
    out = []
    for s in (1, -1):
        sh = shape if cls.shape_option else None
        p = wkb.WKBParams.from_groups(1.0, ratio, cls.current_from(ratio, lot, sh), sign=s, law=law, shape=sh)
        r = wkb.action(p, **kw)
        assert r.exists, (law, shape, s, r.message)
        out.append(r)
    return out


@pytest.mark.parametrize("law, shape", [("bipoisson", 1e-8), ("binomial", 1e-8)])
def test_shape_to_zero_gives_the_poisson_action(law, shape):
    """q -> 0 and tau -> 0 change K by O(shape) at fixed lam/theta and I: the actions agree with
    Poisson's to 1e-6 (shape 1e-8; the solver's own tolerance is ~1e-9)."""
    ref = _pair("poisson", 0.0)
    got = _pair(law, shape)
    for a, b in zip(got, ref, strict=True):
        assert a.S == pytest.approx(b.S, rel=1e-6)


def test_binomial_half_is_symmetric():
    """At tau = 1/2 every odd cumulant vanishes: S+ = S- (to the solver's tolerance), while at
    tau = 0.3 they differ at first order in the asymmetry."""
    half = _pair("binomial", 0.5)
    d_half = abs(half[0].S - half[1].S)
    tau3 = _pair("binomial", 0.3)
    d_03 = abs(tau3[0].S - tau3[1].S)
    assert d_03 > 1e-2 * half[0].S
    assert d_half < 1e-6 * d_03
    # kappa_3 < 0 past tau = 1/2: the order of S+ and S- turns over
    over = _pair("binomial", 0.7)
    assert tau3[0].S < tau3[1].S and over[0].S > over[1].S


@pytest.mark.parametrize("name", list(LAWS))
def test_weak_asymmetry_formula_every_law(name):
    """(S+ - S-)/2 against -(4 alpha^3/3) (kappa_3/theta^2) J at small lam/theta: the relative
    error is of the order of the next odd term, O(l^2 kappa_5/kappa_3): it shrinks ~4x when l
    halves."""
    J = wkb.perturbation_J()
    errs = []
    for lot in (4.0, 2.0):
        rp, rm = _pair(name, SHAPES[name], ratio=0.3, lot=lot)
        pp, pm = (wkb.perturbation_action(r.params, J) for r in (rp, rm))
        errs.append(abs((rp.S - rm.S) / (pp - pm) - 1.0))
        assert (rp.S + rm.S) / 2 == pytest.approx(rp.params.delta_U, rel=2e-3)  # even part: second order
    assert errs[1] < 0.02 and errs[1] < 0.4 * errs[0], errs


@pytest.mark.parametrize("name", list(LAWS))
def test_gaussian_limit_every_law(name):
    for r in _pair(name, SHAPES[name], ratio=1e-7):
        assert r.S_over_dU == pytest.approx(1.0, rel=1e-6)


@pytest.mark.parametrize("name", list(LAWS))
@pytest.mark.parametrize("cumulants", ["all", "3"])
def test_hamiltonian_conserved_on_orbits(name, cumulants):
    for r in _pair(name, SHAPES[name], ratio=0.6, lot=20.0, cumulants=cumulants):
        ham = r.params.hamiltonian(cumulants)
        H = ham.H(r.z)
        assert np.max(np.abs(H)) < 1e-7 * ham.scale(), (name, r.params.sign)
        assert r.H_max == pytest.approx(np.max(np.abs(H)), rel=1e-12)


@pytest.mark.parametrize("name", ["bipoisson", pytest.param("exponential", marks=pytest.mark.slow),
                                  pytest.param("binomial", marks=pytest.mark.slow)])  # gMAM: 17-22 s each
@pytest.mark.slow  # bipoisson 15 s
def test_three_methods_agree_every_law(name):
    p = wkb.WKBParams.from_groups(1.0, 0.3, LAWS[name].current_from(0.3, 20.0, SHAPES[name] or None),
                                  sign=-1, law=name, shape=SHAPES[name] or None)
    rb = wkb.action(p, method="bvp")
    rs = wkb.action(p, method="shoot")
    rg = wkb.action(p, method="gmam")
    assert rb.exists and rs.exists and rg.exists
    assert rs.S == pytest.approx(rb.S, rel=1e-7)
    assert rg.S == pytest.approx(rb.S, rel=max(3 * rg.info["err_N"] / rb.S, 1e-6))


@pytest.mark.slow  # 21 s: continuation to the pole
def test_exponential_pole_has_a_status():
    """Pure exponential-amplitude noise towards the barrier at lam/theta = 40: many orbits of the
    unstable manifold run into the pole of K (-s l p_y = 1) and end there. Shooting alone finds
    no connection and says why (a status, no nan action, no hang); "auto" and "bvp" find the
    connection by continuation, off the pole."""
    p = wkb.WKBParams.from_groups(1.0, 1.0, 1 / 80, sign=1, law="exponential")
    r = wkb.action(p, method="shoot")
    assert not r.exists and r.status == wkb.STATUS_POLE and math.isnan(r.S), r.message
    assert r.message.startswith(wkb.MESSAGES[wkb.STATUS_POLE]) and "orbits of the shooting scan" in r.message
    assert r.info["pole_orbits"] > 0
    for method in ("auto", "bvp"):
        c = wkb.action(p, method=method)
        assert c.exists and 0 < np.max(-c.params.lam_over_theta * c.py) < 0.5, c.message
        assert c.S_over_dU == pytest.approx(0.645579398, rel=1e-6)
    # an orbit on the pole does not pass the checks
    from escape.wkb._result import near_pole
    ham = p.hamiltonian()
    assert near_pole(ham, np.array([-0.0249999])) and not near_pole(ham, np.array([-0.02, 1e3]))


def test_wkb_params_record_the_law():
    p = wkb.WKBParams.from_groups(1.0, 0.3, 0.02, sign=1, law="binomial", shape=0.3)
    assert p.to_dict()["law"] == "binomial" and p.to_dict()["shape"] == 0.3
    assert p.ratio == pytest.approx(0.3, rel=1e-14) and p.q == pytest.approx(1.0, rel=1e-14)
    assert "law" not in wkb.WKBParams.from_groups(1.0, 0.3, 0.02, sign=1).to_dict()
    with pytest.raises(ValueError, match="^transmission must be finite"):
        wkb.WKBParams(Cubic(), 0.5, 0.7, 10.0, 0.03, 1, "binomial", 1.5)
    ham = p.hamiltonian()
    assert isinstance(ham, Hamiltonian) and ham.noise.law == "binomial" and ham.noise.shape == 0.3
