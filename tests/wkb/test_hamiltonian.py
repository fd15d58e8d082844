"""escape.hamiltonian: Jacobian, Lagrangian and Hessian, and the WKB solvers' use of them."""

import numpy as np
import pytest

from escape import wkb
from escape.potential import Cubic, Washboard
from escape.wkb._bvp import _bvp_functions
from escape.wkb._linear import _linearise


def _points(ham, m=7, seed=3):
    """States near the escape path: x across the well, momenta of the path's scale."""
    rng = np.random.default_rng(seed)
    pot = ham.potential
    x = np.linspace(pot.x_min, pot.x_max, m)
    return np.array([x, 0.02 * rng.standard_normal(m), 0.05 * rng.standard_normal(m),
                     0.5 * rng.standard_normal(m)])


HAMS = [wkb.WKBParams.from_groups(0.00042, 0.3, 0.015, sign=-1).hamiltonian(),
        wkb.WKBParams.pure_poisson(1 / 32, sign=1).hamiltonian("3"),
        wkb.WKBParams(potential=Washboard(), gauss_share=0.4, lam_over_theta=20.0,
                      current=0.03).hamiltonian()]


@pytest.mark.parametrize("ham", HAMS)
def test_jacobian_and_hessian_match_finite_differences(ham):
    z = _points(ham)
    h = 1e-6
    J, Hs = ham.jac(z), ham.hess(z)
    for k in range(4):
        dz = np.zeros_like(z)
        dz[k] = h
        # central differences: error ~h^2 U''' ~ 1e-12 against entries of order 1
        np.testing.assert_allclose(J[:, k], (ham.rhs(z + dz) - ham.rhs(z - dz)) / (2 * h), atol=1e-7)
        np.testing.assert_allclose(Hs[:, k], (ham.grad(z + dz) - ham.grad(z - dz)) / (2 * h), atol=1e-7)


@pytest.mark.parametrize("ham", HAMS)
def test_lagrangian_of_a_velocity(ham):
    z = _points(ham)
    f = ham.rhs(z)
    assert np.array_equal(ham.lagrangian(z), z[2] * f[0] + z[3] * f[1])
    assert np.array_equal(ham.lagrangian(z, f), ham.lagrangian(z))
    # a Jacobian broadcasts: row k is p . d q'/d z_k
    J = ham.jac(z)
    assert np.array_equal(ham.lagrangian(z, J), z[2] * J[0] + z[3] * J[1])


def _inline_reference(ham, Z, T, mu):
    """The BVP right-hand side and Jacobian as they were written out inside ``wkb.py`` before it
    used the Hamiltonian's ``jac`` and ``lagrangian`` (kept here to show they are the same)."""
    z = Z[:4]
    m = z.shape[1]
    f, g, hs = ham.rhs(z), ham.grad(z), ham.hess(z)
    F = f + mu * g
    A = z[2] * F[0] + z[3] * F[1]
    Df = np.array([hs[2], hs[3], -hs[0], -hs[1]])
    DF = Df + mu * hs
    dA = z[2] * DF[0] + z[3] * DF[1]
    dA[2] += F[0]
    dA[3] += F[1]
    dfdy = np.zeros((5, 5, m))
    dfdy[:4, :4] = T * DF
    dfdy[4, :4] = T * dA
    Fp = np.vstack([F, (z[2] * F[0] + z[3] * F[1])[None, :]])
    Gp = np.vstack([g, (z[2] * g[0] + z[3] * g[1])[None, :]])
    return T * np.vstack([F, A[None, :]]), dfdy, np.stack([Fp, T * Gp], axis=1)


@pytest.mark.parametrize("ham", HAMS)
def test_bvp_functions_use_the_hamiltonian_bit_for_bit(ham):
    smin, smax = _linearise(ham, "min"), _linearise(ham, "max")
    fun, fun_jac, _, _ = _bvp_functions(ham, smin, smax, 1e-5, 1e-5)
    Z = np.vstack([_points(ham), np.zeros(7)])
    T, mu = 37.5, 1e-3
    ref_f, ref_dy, ref_dp = _inline_reference(ham, Z, T, mu)
    dy, dp = fun_jac(None, Z, (T, mu))
    assert np.array_equal(fun(None, Z, (T, mu)), ref_f)
    assert np.array_equal(dy, ref_dy) and np.array_equal(dp, ref_dp)
    # and the Jacobian is the derivative of fun (central differences, error ~1e-9 relative)
    h = 1e-6
    for k in range(5):
        dZ = np.zeros_like(Z)
        dZ[k] = h
        fd = (fun(None, Z + dZ, (T, mu)) - fun(None, Z - dZ, (T, mu))) / (2 * h)
        np.testing.assert_allclose(dy[:, k], fd, atol=1e-6 * T)


def test_saddle_eigenvalues_straddle_zero():
    ham = wkb.WKBParams(potential=Cubic()).hamiltonian()
    for which in ("min", "max"):
        s = _linearise(ham, which)
        ev = s.eigvals.real
        assert np.all(np.diff(ev) >= 0) and ev[1] < 0 < ev[2]  # two stable, two unstable
        # eigenvalues of a Hamiltonian system come in pairs +-mu
        np.testing.assert_allclose(np.sort(ev), np.sort(-ev), atol=1e-12)
