"""The ``"shoot"`` method: shooting on the 2-D unstable manifold of the well bottom."""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from ..hamiltonian import Hamiltonian
from ._linear import _linearise, _tails
from ._params import SHOOT_MIN_DAMPING, WKBParams
from ._result import POLE_MARGIN


def _shoot_setup(ham: Hamiltonian, params: WKBParams, eps: float):
    smin, smax = _linearise(ham, "min"), _linearise(ham, "max")
    L = params.length
    rates = smax.eigvals.real
    kappa = rates[3] / abs(rates[1])  # fast unstable over slow stable
    Cmax = smax.C
    x_exit = params.potential.x_max + 0.5 * L
    ell = max(params.lam_over_theta, 1e-300)

    def f(t, w):  # Hamilton's equations and the action integrand p . q'
        z = w[:4]
        dz = ham.rhs(z)
        return np.concatenate([dz, [ham.lagrangian(z, dz)]])

    def closest(t, w):
        a = Cmax @ (w[:4] - smax.z0)
        return float(a @ (Cmax @ ham.rhs(w[:4])))

    closest.direction = 1.0

    def escaped(t, w):
        return w[0] - x_exit

    escaped.terminal = True
    escaped.direction = 1.0

    def blown(t, w):  # momenta far beyond the escape scale (or exp(l p) about to overflow)
        return 50.0 - max(abs(w[3]) * ell, abs(w[3]) / (10.0 * L), abs(w[2]) / (10.0 * L))

    blown.terminal = True

    def turn(t, w):  # a right turning point (y from + to -)
        return w[1]

    turn.direction = -1.0

    p_lo, p_hi = ham.noise.p_domain()
    p_end = p_lo if math.isfinite(p_lo) else p_hi

    def pole(t, w):  # p_y at the pole of K (exponential amplitudes): the orbit cannot go on
        return 1.0 - POLE_MARGIN - w[3] / p_end if math.isfinite(p_end) else 1.0

    pole.terminal = True

    def start(phi):
        z = smin.z0 + eps * L * (math.cos(phi) * smin.V[:, 2] + math.sin(phi) * smin.V[:, 3])
        for _ in range(3):  # put the start on H = 0 (moves it by O(eps^2))
            g = ham.grad(z)
            z = z - ham.H(z) * g / float(g @ g)
        return z

    return smin, smax, kappa, f, (closest, escaped, blown, turn, pole), start


def _shoot_once(phi, setup, t_max, rtol):
    """Integrate one orbit of the unstable manifold from angle ``phi``.

    Returns ``(d, m, hit, sol, label)``: closest distance ``d`` to the barrier top (in its
    eigen-coordinates), the miss invariant ``m`` there, ``(t, w)`` at that point, the
    ``solve_ivp`` solution, and a discrete label of the orbit's fate (how it ends, and how
    many close approaches to the barrier top it makes) that changes across a connection.
    """
    smin, smax, kappa, f, events, start = setup
    z0 = start(phi)
    w0 = np.concatenate([z0, [0.0]])
    with np.errstate(all="ignore"):
        sol = solve_ivp(f, (0.0, t_max), w0, method="DOP853", rtol=rtol, atol=rtol * 1e-3,
                        events=events, dense_output=True)
    te, we = sol.t_events[0], sol.y_events[0]
    if te.size == 0:
        return math.inf, 0.0, None, sol, float(np.sign(sol.y[0, -1] - smax.z0[0]))
    a = smax.C @ (we[:, :4].T - smax.z0[:, None])
    d = np.linalg.norm(a, axis=0)
    k = int(np.argmin(d))
    m = a[3, k] * abs(a[1, k]) ** kappa
    # Side of the miss: where the orbit is when it has left the closest approach behind
    # (distance 2 d + 0.05 L): beyond the barrier top (+1) or not (-1).
    L = abs(smax.z0[0] - smin.z0[0])
    tt = np.linspace(te[k], sol.t[-1], 400)
    zz = sol.sol(tt)[:4]
    dd = np.linalg.norm(smax.C @ (zz - smax.z0[:, None]), axis=0)
    out = np.nonzero(dd > 2.0 * d[k] + 0.05 * L)[0]
    j = int(out[0]) if out.size else tt.size - 1
    side = 1.0 if zz[0, j] > smax.z0[0] else -1.0
    return float(d[k]), float(m), (te[k], we[k]), sol, side


def _shoot(params: WKBParams, ham: Hamiltonian, *, eps: float = 1e-4, n_scan: int = 48,
           rtol: float = 1e-12, max_brackets: int = 6):
    """Shooting on the unstable manifold of the well bottom.

    Returns ``(out, info)``: ``out`` is a dict (connection found), ``None`` (no connection:
    no sign change of the miss, or every sign change is a jump between orbit classes whose
    closest approach to the barrier top stays finite) or ``False`` (the method does not apply
    or a refinement failed).
    """
    setup = _shoot_setup(ham, params, eps)
    smin, smax = setup[0], setup[1]
    L = params.length
    info = {"n_scan": n_scan, "eps": eps}
    if not smin.complex_pair:
        # A node at the well bottom (alpha >= 2 omega_0): the orbits of a circle of start
        # points all leave along the fast direction to double precision; use the BVP.
        info["shoot_note"] = "well bottom is a node (alpha >= 2 omega_0): shooting not applicable"
        return False, info
    w0 = params.potential.omega0
    if params.alpha < SHOOT_MIN_DAMPING * w0:
        # Weak damping: each orbit winds ~omega_0/alpha times round the well before it climbs
        # out; the cost of the scan, and the memory of its dense output, grow like 1/alpha.
        info["shoot_note"] = (f"weak damping alpha/omega_0 = {params.alpha / w0:.3g} < "
                              f"{SHOOT_MIN_DAMPING:g}: shooting not attempted (each orbit winds "
                              "~omega_0/alpha times)")
        return False, info
    rate = min(abs(smin.eigvals[2].real), abs(smax.eigvals[1].real))
    t_max = 60.0 / rate + 4.0 * math.log(1.0 / eps) / rate
    phis = np.linspace(0.0, 2.0 * np.pi, n_scan, endpoint=False)
    scan = [_shoot_once(ph, setup, t_max, 1e-8) for ph in phis]
    d = np.array([s[0] for s in scan])
    side = np.array([s[4] for s in scan])
    cands = []
    for k in range(n_scan):
        k2 = (k + 1) % n_scan
        if side[k] != side[k2]:
            cands.append((min(d[k], d[k2]), k))
    info["d_scan_min"] = float(np.min(d)) / L
    info["pole_orbits"] = int(sum(s[3].t_events[4].size > 0 for s in scan))  # ended at the pole of K
    if not cands:
        return None, info
    jumps = 0
    cands = sorted(cands)[:max_brackets]
    for _, k in cands:
        a, b = phis[k], phis[k] + 2 * np.pi / n_scan

        def F(ph, tol):
            return _shoot_once(ph, setup, t_max, tol)[1]

        try:
            # Stage 1 (cheap tolerance): bisect on the side of the miss. A connection is a
            # boundary where the closest distance goes to 0; elsewhere the side jumps.
            a1, b1 = a, b
            sa = _shoot_once(a1, setup, t_max, 1e-10)[4]
            dc = math.inf
            for _ in range(32):  # width 2pi/n_scan/2^32 ~ 3e-11
                c = 0.5 * (a1 + b1)
                dc, _, _, _, sc = _shoot_once(c, setup, t_max, 1e-10)
                if sc == sa:
                    a1 = c
                else:
                    b1 = c
            if not dc < 0.05 * L:
                jumps += 1
                continue
            # Stage 2: the tight integration moves the root by about the stage-1 error;
            # widen the bracket until the signs differ again.
            w = b1 - a1
            for _ in range(8):
                if F(a1, rtol) * F(b1, rtol) < 0:
                    break
                a1, b1 = a1 - w, b1 + w
                w *= 2
            phi = brentq(F, a1, b1, args=(rtol,), xtol=1e-16, rtol=1e-15, maxiter=200)
        except (ValueError, RuntimeError) as exc:
            info["refine_error"] = str(exc)
            continue
        dmin, _, hit, sol, _ = _shoot_once(phi, setup, t_max, rtol)
        if hit is None or dmin > 0.02 * L:
            info["refine_error"] = f"closest approach {dmin / L:.2e} L after refinement"
            continue
        tc, wc = hit
        tt = np.linspace(0.0, tc, 4001)
        W = sol.sol(tt)
        W[:, -1] = wc
        z = W[:4]
        S = -(float(wc[4]) + _tails(W[:4, 0], wc[:4], smin, smax))
        info.update(phi=float(phi), d_end=float(dmin) / L, T=float(tc))
        return {"S": S, "t": tt, "z": z, "H_max": float(np.max(np.abs(ham.H(z)))), "info": info}, info
    info["jumps"] = jumps
    if jumps == len(cands):
        return None, info
    info["bracket_failed"] = True
    return False, info

