"""The ``"bvp"`` method: ``solve_bvp`` on the heteroclinic connection, and its continuation
from the Gaussian limit."""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy.integrate import solve_bvp

from ..hamiltonian import Hamiltonian
from ._linear import _linearise, _Saddle, _tails
from ._orbits import gaussian_orbit
from ._params import WKBParams
from ._result import check_orbit

_NB = 5  # state + action component


def _bvp_functions(ham: Hamiltonian, smin: _Saddle, smax: _Saddle, dl: float, dr: float):
    """``solve_bvp``'s functions for ``Z = (x, y, px, py, A)`` on ``tau in [0, 1]``, parameters
    ``(T, mu)``: the unfolded flow ``F = J grad H + mu grad H`` and the action
    ``A' = p . F_q`` (:meth:`~escape.hamiltonian.Hamiltonian.lagrangian` of ``F``), both times
    ``T``; the boundary conditions of the module docstring."""

    def fun(tau, Z, p):
        T, mu = p
        z = Z[:4]
        F = ham.rhs(z) + mu * ham.grad(z)
        return T * np.vstack([F, ham.lagrangian(z, F)[None, :]])

    def fun_jac(tau, Z, p):
        T, mu = p
        z = Z[:4]
        m = z.shape[1]
        g = ham.grad(z)
        F = ham.rhs(z) + mu * g
        DF = ham.jac(z) + mu * ham.hess(z)
        # d(p . F_q)/dz = p . dF_q/dz + (0, 0, F_x, F_y)
        dA = ham.lagrangian(z, DF)
        dA[2] += F[0]
        dA[3] += F[1]
        dfdy = np.zeros((_NB, _NB, m))
        dfdy[:4, :4] = T * DF
        dfdy[4, :4] = T * dA
        Fp = np.vstack([F, ham.lagrangian(z, F)[None, :]])
        Gp = np.vstack([g, ham.lagrangian(z, g)[None, :]])
        dfdp = np.stack([Fp, T * Gp], axis=1)
        return dfdy, dfdp

    Cs = smin.C[0:2]      # stable coordinates at the well bottom: must vanish
    Cu = smin.C[2:4]      # unstable coordinates: |.| = dl
    Du = smax.C[2:4]      # unstable coordinates at the barrier top: must vanish
    Dss = smax.C[1]       # slow stable coordinate: = dr

    def bc(Za, Zb, p):
        da = Za[:4] - smin.z0
        db = Zb[:4] - smax.z0
        au = Cu @ da
        return np.concatenate([[Za[4]], Cs @ da, [au @ au - dl**2], Du @ db, [Dss @ db - dr]])

    def bc_jac(Za, Zb, p):
        da = Za[:4] - smin.z0
        au = Cu @ da
        ja = np.zeros((7, _NB))
        jb = np.zeros((7, _NB))
        ja[0, 4] = 1.0
        ja[1:3, :4] = Cs
        ja[3, :4] = 2.0 * au @ Cu
        jb[4:6, :4] = Du
        jb[6, :4] = Dss
        return ja, jb, np.zeros((7, 2))

    return fun, fun_jac, bc, bc_jac


def _guess_from_orbit(t, z, smin: _Saddle, smax: _Saddle, dl, dr):
    """Cut an orbit ``(t, z)`` to the part between the distance ``dl`` from the well bottom and
    ``dr`` from the barrier top (as the boundary conditions count them)."""
    au = smin.coords(z)[2:4]
    ru = np.hypot(au[0], au[1])
    ass = smax.coords(z)[1]
    i0 = int(np.argmax(ru >= dl)) if np.any(ru >= dl) else 0
    # Last point still farther than dr along the slow stable direction (the coordinates of
    # the barrier top mean something only near it, so count from the end).
    far = np.nonzero(ass > dr)[0]
    i1 = min(int(far[-1]) + 1, t.size - 1) if far.size else t.size - 1
    if i1 - i0 < 10:
        i0, i1 = 0, t.size - 1
    return t[i0:i1 + 1] - t[i0], z[:, i0:i1 + 1]


def _solve_bvp(params: WKBParams, ham: Hamiltonian, guess, *, delta: float, tol: float,
               max_nodes: int):
    """One solve_bvp attempt from a guess ``(t, z)``; returns (ok, dict)."""
    smin, smax = _linearise(ham, "min"), _linearise(ham, "max")
    L = params.length
    dl = dr = delta * L
    t, z = _guess_from_orbit(np.asarray(guess[0], float), np.asarray(guess[1], float), smin, smax,
                             dl, dr)
    T0 = float(t[-1] - t[0])
    # Thin the guess to a modest mesh: solve_bvp refines where needed.
    n0 = min(t.size, 600)
    idx = np.unique(np.linspace(0, t.size - 1, n0).round().astype(int))
    tau = (t[idx] - t[0]) / T0
    Z = np.vstack([z[:, idx], np.zeros((1, idx.size))])
    A = np.concatenate([[0.0], np.cumsum(np.diff(t[idx]) * 0.5 * (
        ham.lagrangian(z[:, idx])[1:] + ham.lagrangian(z[:, idx])[:-1]))])
    Z[4] = A
    fun, fun_jac, bc, bc_jac = _bvp_functions(ham, smin, smax, dl, dr)
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sol = solve_bvp(fun, bc, tau, Z, p=[T0, 0.0], fun_jac=fun_jac, bc_jac=bc_jac, tol=tol,
                        max_nodes=max_nodes, bc_tol=1e-10 * L)
    info = {"bvp_status": int(sol.status), "bvp_message": sol.message, "nodes": int(sol.x.size),
            "niter": int(sol.niter)}
    if not sol.success or not np.all(np.isfinite(sol.y)):
        return False, info
    T, mu = (float(v) for v in sol.p)
    tt = np.linspace(0.0, 1.0, max(2001, 2 * sol.x.size))
    Zf = sol.sol(tt)
    zf = Zf[:4]
    S = -(float(sol.y[4, -1]) + _tails(sol.y[:4, 0], sol.y[:4, -1], smin, smax))
    Hmax = float(np.max(np.abs(ham.H(zf))))
    info.update(T=T, mu=mu, delta=delta, S_raw=-float(sol.y[4, -1]))
    return True, {"S": S, "t": tt * T, "z": zf, "H_max": Hmax, "info": info}



def _homotopy_params(params: WKBParams, t: float) -> WKBParams:
    """Same shot share, ``lam/theta -> t lam/theta``: Gaussian at ``t -> 0``, target at 1."""
    if params.lam_over_theta == 0.0 or params.current == 0.0:
        return params
    return params.replace(lam_over_theta=params.lam_over_theta * t, current=params.current / t)



def _bvp_continuation(params, label, *, delta, tol, max_nodes, max_solves: int = 40):
    """solve_bvp continued from the Gaussian limit along ``t``: ``l -> t l``, ``I -> I/t``
    (fixed shot share), adaptive steps in ``log t`` from ``t = 1e-3`` to 1. ``None`` if it
    stalls."""
    if params.lam_over_theta == 0.0 or params.current == 0.0:
        return None
    kw = {"delta": delta, "tol": tol, "max_nodes": min(max_nodes, 10000)}
    cur = gaussian_orbit(params.potential, params.alpha, q=params.q)
    sv, ds = math.log(1e-3), 1.0
    for _ in range(max_solves):
        s_try = min(sv + ds, 0.0)
        p_try = _homotopy_params(params, math.exp(s_try))
        h_try = p_try.hamiltonian(label)
        ok, out = _solve_bvp(p_try, h_try, cur, **kw)
        if ok and not check_orbit(p_try, h_try, out):
            cur, sv = (out["t"], out["z"]), s_try
            if sv >= 0.0:
                return out
            ds = min(ds * 1.5, 2.0)
        else:
            ds *= 0.5
            if ds < 1e-3:
                break
    return None

