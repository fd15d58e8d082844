"""Stochastic Heun step with Gaussian and shot noise, checked on the linear oscillator.

``x'' + alpha x' + w^2 x = sqrt(alpha D) xi + s (zeta - I)`` has stationary cumulants given
by Campbell's theorem, ``kappa_n = s^n Lambda lam^n int_0^inf h(t)^n dt`` (``h``: impulse
response of x or y; the Gaussian part adds ``alpha D int h^2`` to n = 2):

    var x = theta / (2 alpha w^2)           var y = theta / (2 alpha)        <x y> = 0
    kappa3(x) = s lam^3 Lambda 2 / (3 w^2 (w^2 + 2 alpha^2))
    kappa3(y) = s lam^3 Lambda 2 alpha / (3 (w^2 + 2 alpha^2))
    kappa4(x) = 3 lam^4 Lambda / (4 alpha w^2 (3 alpha^2 + 4 w^2))
    kappa4(y) = 3 lam^4 Lambda (alpha^2 + w^2) / (4 alpha (3 alpha^2 + 4 w^2))

``test_campbell_closed_forms`` derives them with sympy. The simulations run the escape
kernels' own step functions (harmonic test potential, kind 2) for an ensemble of independent
particles, each averaging power sums over a long stationary window on the time grid (never
"just after a pulse"). Error bars: jackknife over 64 groups of particles (independent by
construction), so time correlation along a trajectory is accounted for. A check passes when
``|estimate - exact| < Z * stderr`` with ``Z = 4.5`` (about 40 checks per device: a false
alarm rate of ~3e-4 for the fixed seeds used; a real defect, e.g. a wrong sign or a lost
factor of a cumulant, is tens of standard errors).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
import warp as wp
from escape.kernels import escape_kernel as ek

from escape import Cubic, Washboard
from escape.campbell import closed_forms, cumulants_with_errors
from escape.moments import stationary_moments

Z = 4.5


# ----------------------------------------------------------------------------- closed forms


def test_campbell_closed_forms():
    """Campbell integrals of h_x^n, h_y^n (n = 2, 3, 4) equal the closed forms above.

    ``h_x = (e^{r1 t} - e^{r2 t}) / (r1 - r2)``, ``h_y = h_x'``, with ``r1, r2`` the roots of
    ``r^2 + alpha r + w^2``; ``int_0^inf e^{(k r1 + (n-k) r2) t} dt = -1 / (k r1 + (n-k) r2)``.
    """
    a, w = sp.symbols("alpha omega", positive=True)
    r1, r2 = sp.symbols("r1 r2")

    def campbell(n, deriv):
        c1, c2 = (r1, r2) if deriv else (1, 1)
        tot = 0
        for k in range(n + 1):
            tot += sp.binomial(n, k) * c1**k * (-c2) ** (n - k) * (-1) / (k * r1 + (n - k) * r2)
        return tot / (r1 - r2) ** n

    q = sp.sqrt(a**2 / 4 - w**2)
    roots = {r1: -a / 2 + q, r2: -a / 2 - q}
    expected = {
        ("x", 2): 1 / (2 * a * w**2),
        ("y", 2): 1 / (2 * a),
        ("x", 3): 2 / (3 * w**2 * (w**2 + 2 * a**2)),
        ("y", 3): 2 * a / (3 * (w**2 + 2 * a**2)),
        ("x", 4): 3 / (4 * a * w**2 * (3 * a**2 + 4 * w**2)),
        ("y", 4): 3 * (a**2 + w**2) / (4 * a * (3 * a**2 + 4 * w**2)),
    }
    for (var, n), form in expected.items():
        got = sp.simplify(sp.radsimp(campbell(n, var == "y").subs(roots)))
        assert sp.simplify(got - form) == 0, (var, n, got)


# ----------------------------------------------------------------------------- twin test


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_device_dU_matches_host(device, precision):  # noqa: N802
    """kernels/potentials.py's U' is the twin of escape.potential's dU for every kind."""
    T = {"float32": wp.float32, "float64": wp.float64}[precision]
    npT = np.float32 if precision == "float32" else np.float64
    rtol = 1e-6 if precision == "float32" else 1e-13
    cases = [(Cubic(), np.linspace(-0.5, 0.5, 101)), (Cubic(1.0, 1.0), np.linspace(-3, 3, 101)),
             (Washboard(), np.linspace(-4, 4, 101)), (Washboard(0.3), np.linspace(-4, 4, 101))]
    for pot, xs in cases:
        p0, p1 = pot.params
        out = wp.zeros(len(xs), dtype=T, device=device)
        wp.launch(ek.OVERLOADS[T]["dU"], len(xs), device=device,
                  inputs=[pot.kind, T(p0), T(p1), wp.array(xs.astype(npT), dtype=T, device=device), out])
        ref = pot.dU(xs.astype(npT).astype(np.float64))
        scale = np.max(np.abs(ref)) + max(abs(p0), abs(p1))
        np.testing.assert_allclose(out.numpy(), ref, rtol=0, atol=rtol * scale * 10)
    # kind 2 (harmonic, test only): U' = p0 x
    xs = np.linspace(-2, 2, 11)
    out = wp.zeros(len(xs), dtype=T, device=device)
    wp.launch(ek.OVERLOADS[T]["dU"], len(xs), device=device,
              inputs=[2, T(2.5), T(0.0), wp.array(xs.astype(npT), dtype=T, device=device), out])
    np.testing.assert_allclose(out.numpy(), 2.5 * xs, rtol=rtol * 10)


# ----------------------------------------------------------------------------- Campbell


# alpha = 1, w = 1: relaxation rate alpha/2 = 0.5, so t_burn = 20 leaves e^-10 of the start.
# lam = 0.5, Lambda = 4 (I = 2), alpha D = 0.5: theta = 1.5, shot share 2/3, skewness of
# x ~ 0.17 (well resolved: stderr ~ 1.5 % of kappa3). dt = 0.02: the measured dt errors of
# both schemes are below 1 stderr there (docs/dt_study.md).
OSC = {"w2": 1.0, "alpha": 1.0, "D": 0.5, "lam": 0.5, "rate": 4.0}


@pytest.mark.parametrize("scheme", ["count", pytest.param("exact", marks=pytest.mark.slow)])  # exact: 4 s
@pytest.mark.parametrize("sign", [1, -1])
def test_linear_oscillator_cumulants(device, scheme, sign):
    m = stationary_moments(omega2=OSC["w2"], alpha=OSC["alpha"], D=OSC["D"], lam=OSC["lam"],
                           rate=OSC["rate"], sign=sign, dt=0.02, scheme=scheme, precision="float32",
                           particles=8192, t_burn=20.0, t_sample=200.0, stride=25, seed=17 + sign,
                           device=device)
    est, se = cumulants_with_errors(m)
    exact = closed_forms(OSC["w2"], OSC["alpha"], OSC["D"], OSC["lam"], OSC["rate"], sign)
    for key, value in exact.items():
        assert abs(est[key] - value) < Z * se[key], (key, est[key], value, se[key])
    # the asymmetry is really there and has the sign s
    assert est["k3_x"] * sign > 10 * se["k3_x"] and est["k3_y"] * sign > 10 * se["k3_y"]


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_linear_oscillator_gaussian_only(device, precision):
    """Pure Gaussian noise: variances as above, kappa3 = kappa4 = 0 (both precisions)."""
    m = stationary_moments(omega2=2.0, alpha=0.8, D=1.0, lam=0.0, rate=0.0, sign=1, dt=0.02,
                           scheme="count", precision=precision, particles=4096, t_burn=30.0,
                           t_sample=150.0, stride=25, seed=5, device=device)
    est, se = cumulants_with_errors(m)
    exact = closed_forms(2.0, 0.8, 1.0, 0.0, 0.0, 1)
    for key, value in exact.items():
        assert abs(est[key] - value) < Z * se[key], (key, est[key], value, se[key])


@pytest.mark.parametrize("scheme", ["count", "exact"])
@pytest.mark.slow  # 20 s: three dt of many particles
def test_weak_convergence_in_dt(device, scheme):
    """The dt error of both schemes shrinks as dt does (dt = 0.4, 0.2, 0.1 at w = 1).

    Measured (32768 particles, sign +1): relative error of var y count -6.65 %, -1.90 %,
    -0.40 %; exact -2.58 %, -1.06 %, -0.43 %; stderr 0.05-0.06 %. (With 8192 particles the
    exact scheme's step from 0.2 to 0.1, ~0.6 %, was only ~3.5 of its standard errors: too
    close to the 3-sigma bar for a reliable test.) We assert that
    the error is resolved at the largest dt, falls monotonically by more than the combined
    error bars, and that the observed order ``log2(e(0.2)/e(0.1))`` is at least 0.8
    (weak order 1 or better).
    """
    errs = {}
    for dt in (0.4, 0.2, 0.1):
        m = stationary_moments(omega2=OSC["w2"], alpha=OSC["alpha"], D=OSC["D"], lam=OSC["lam"],
                               rate=OSC["rate"], sign=1, dt=dt, scheme=scheme, precision="float32",
                               particles=32768, t_burn=20.0, t_sample=200.0, stride=max(1, round(0.4 / dt)),
                               seed=3, device=device)
        est, se = cumulants_with_errors(m)
        exact = closed_forms(OSC["w2"], OSC["alpha"], OSC["D"], OSC["lam"], OSC["rate"], 1)
        errs[dt] = (est["var_y"] - exact["var_y"], se["var_y"])
    e4, e2, e1 = (errs[d][0] for d in (0.4, 0.2, 0.1))
    s4, s2, s1 = (errs[d][1] for d in (0.4, 0.2, 0.1))
    assert abs(e4) > 10 * s4
    assert abs(e4) - abs(e2) > 3 * math.hypot(s4, s2)
    assert abs(e2) - abs(e1) > 3 * math.hypot(s2, s1)
    assert math.log2(abs(e2) / abs(e1)) > 0.8


@pytest.mark.parametrize("scheme", ["count", pytest.param("exact", marks=pytest.mark.slow)])  # exact: 12 s
def test_linear_oscillator_many_pulses_per_step(device, scheme):
    """Lambda dt = 12: the count scheme takes its large-mean Poisson branch (PTRS), the exact
    scheme splits each step at ~12 pulse times. Same closed forms, same tolerance."""
    w2, alpha, D, lam, rate = 1.0, 1.0, 0.2, 0.05, 600.0
    m = stationary_moments(omega2=w2, alpha=alpha, D=D, lam=lam, rate=rate, sign=1, dt=0.02, scheme=scheme,
                           precision="float64", particles=2048, t_burn=20.0, t_sample=100.0, stride=25,
                           seed=23, device=device)
    est, se = cumulants_with_errors(m)
    for key, value in closed_forms(w2, alpha, D, lam, rate, 1).items():
        assert abs(est[key] - value) < Z * se[key], (key, est[key], value, se[key])


# ----------------------------------------------------------------------------- kernel twins


@pytest.mark.parametrize("scheme", ["count", "exact"])
@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_escape_kernel_steps_like_moments_kernel(device, scheme, precision):
    """The escape kernel (specialised per case, two steps per Philox call, odd launches split
    off) and the moments kernel (runtime case, one step at a time) take the same steps: with
    no exit in reach (harmonic potential), 1001 + 999 + 1 escape-kernel steps end bit for bit
    where 2001 moments-kernel steps do. The Campbell tests above check the moments kernel's
    statistics, so this carries them over to the kernel the simulations use."""
    from escape.kernels.params import kernel_params
    from escape.kernels.potentials import KIND_HARMONIC

    from escape.simulate import event_buffer, make_step_params

    T = {"float32": wp.float32, "float64": wp.float64}[precision]
    n, seed, dt = 512, 77, 0.05
    # start at x = 0.3 (the restart point x_min); x_exit out of reach
    prm = make_step_params(precision, scheme=scheme, kind=KIND_HARMONIC, p0=OSC["w2"], p1=0.0,
                           alpha=OSC["alpha"], D=OSC["D"], lam=OSC["lam"], rate=OSC["rate"], sign=-1, dt=dt,
                           x_exit=1e30, x_min=0.3)
    assert prm.ptrs == 0 and prm.mu > 0.1  # pulses in most pairs of steps

    def fresh():
        arrs = [wp.empty(n, dtype=T, device=device), wp.empty(n, dtype=T, device=device),
                wp.zeros(n, dtype=wp.int64, device=device), wp.empty(n, dtype=wp.float64, device=device)]
        wp.launch(ek.OVERLOADS[T]["init"], n, device=device, inputs=[*arrs, prm, 0, wp.uint32(seed)])
        return arrs

    x, y, st, tau = fresh()
    s0 = wp.zeros(n, dtype=wp.int64, device=device)
    ev = event_buffer(16, device)
    kern = ek.escape_kernel(T, prm.scheme, KIND_HARMONIC, 0)
    for n_steps in (1001, 999, 1):
        wp.launch(kern, n, device=device,
                  inputs=[x, y, st, s0, tau, wp.int64(n_steps), 0, wp.uint32(seed), kernel_params(prm), ev])
    mx, my, mst, mtau = fresh()
    sums = wp.zeros((n, ek.N_SUMS), dtype=wp.float64, device=device)
    wp.launch(ek.OVERLOADS[T]["moments"], n, device=device, inputs=[
        mx, my, mst, mtau, wp.int64(2001), wp.int64(0), wp.int64(1), 0, wp.uint32(seed), prm, sums])
    assert int(ev.count.numpy()[0]) == 0
    np.testing.assert_array_equal(st.numpy(), np.full(n, 2001))
    np.testing.assert_array_equal(mst.numpy(), np.full(n, 2001))
    np.testing.assert_array_equal(x.numpy(), mx.numpy())
    np.testing.assert_array_equal(y.numpy(), my.numpy())
    np.testing.assert_array_equal(tau.numpy(), mtau.numpy())
    assert np.std(x.numpy()) > 0.1  # the particles really moved, each its own way
