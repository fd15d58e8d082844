"""The Gaussian escape path and the first-order perturbation integral along it."""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from ..potential import Cubic, Potential
from ..timescales import barrier_rate


def gaussian_orbit(potential: Potential | None = None, alpha: float = 0.5, *, q: float = 1.0,
                   delta: float = 1e-7, rtol: float = 1e-11):
    """The Gaussian escape path: time-reversed deterministic relaxation from the barrier top.

    ``x' = y``, ``y' = alpha y - U'(x)``, ``p = -(2 alpha/q) (U'(x), y)``; it leaves the
    well bottom at ``t -> -inf`` and reaches the barrier top at ``t -> +inf``.

    Parameters
    ----------
    potential : Potential, default Cubic()
    alpha : float
    q : float
        ``K''(0) = g + I l`` (1 with the package's ``theta``).
    delta : float
        Start/end distance from the fixed points, relative to ``x_max - x_min``.
    rtol : float
        Integrator tolerance.

    Returns
    -------
    t : ndarray, shape (m,)
        Times, increasing, ``t[0] = 0``.
    z : ndarray, shape (4, m)
        ``(x, y, px, py)``.
    """
    potential = Cubic() if potential is None else potential
    L = potential.x_max - potential.x_min
    mu_s = -barrier_rate(potential, alpha)  # stable rate of the reversed flow at x_max
    e = np.array([1.0, mu_s])
    e = -e / np.linalg.norm(e)  # into the well
    start = np.array([potential.x_max, 0.0]) + delta * L * e
    w02 = float(potential.d2U(potential.x_min))

    def f(t, u):
        return [u[1], alpha * u[1] - float(potential.dU(u[0]))]

    def near_min(t, u):
        return math.hypot((u[0] - potential.x_min) * math.sqrt(w02), u[1]) - delta * L * math.sqrt(w02)

    near_min.terminal = True
    near_min.direction = -1
    # Backward in time the reversed flow is the damped one: it relaxes into the well.
    t_end = -40.0 / alpha - 40.0 * math.log(1.0 / delta) / alpha
    sol = solve_ivp(f, (0.0, t_end), start, method="DOP853", rtol=rtol, atol=1e-14 * L,
                    events=near_min, dense_output=True)
    t1 = sol.t_events[0][0] if sol.t_events[0].size else sol.t[-1]
    n = 4001
    tt = np.linspace(t1, 0.0, n)
    u = sol.sol(tt)
    x, y = u
    p = -(2.0 * alpha / q) * np.array([potential.dU(x), y])
    return tt - t1, np.array([x, y, p[0], p[1]])


def perturbation_J(potential: Potential | None = None, alpha: float = 0.5) -> float:
    """``J = integral y^3 dt`` along the Gaussian escape path (signed: ``y`` changes sign).

    First-order perturbation theory in the third cumulant gives
    ``S_s = 2 alpha DeltaU - s (4 alpha^3/3) (kappa_3/theta^2) J`` with ``kappa_3 = lam^3 Lambda``
    (``kappa_3/theta^2 = I l^2``) and ``q = 1``; every law: :func:`perturbation_action`.
    """
    potential = Cubic() if potential is None else potential
    L = potential.x_max - potential.x_min
    mu_u = barrier_rate(potential, alpha)  # unstable rate of the flow at x_max (lambda_+)
    e = -np.array([1.0, mu_u]) / math.hypot(1.0, mu_u)
    start = np.array([potential.x_max, 0.0]) + 1e-8 * L * e

    # Deterministic relaxation X(t) from the barrier top into the well; y_escape(t) = -X'(-t),
    # so J = -integral X'^3 dt. The third component accumulates it.
    def f(t, u):
        return [u[1], -alpha * u[1] - float(potential.dU(u[0])), -u[1] ** 3]

    t_end = 60.0 * math.log(1e8) / alpha
    sol = solve_ivp(f, (0.0, t_end), [start[0], start[1], 0.0], method="DOP853", rtol=1e-12,
                    atol=1e-16)
    return float(sol.y[2, -1])



def perturbation_action(params, J: float | None = None) -> float:
    """First-order action in the third cumulant for any law: ``S = 2 alpha DeltaU / q - (4
    alpha^3/3) (s^3 kappa_3/theta^2) J / q^3``.

    Parameters
    ----------
    params : WKBParams
        ``s^3 kappa_3 / theta^2`` is :meth:`WKBParams.kappa_scaled` ``(3)`` (Poisson ``s I l^2``,
        binomial ``s I l^2 (1 - tau)(1 - 2 tau)``, ...), ``q`` its :attr:`~WKBParams.q`.
    J : float, optional
        :func:`perturbation_J` of the potential and ``alpha`` (computed if not given).

    Notes
    -----
    Along the Gaussian path of ``K = q p^2/2`` the momenta are ``p = -(2 alpha/q)(U', y)``; the
    cubic term ``-(k3/6) p^3`` of ``K`` (``k3 = s^3 kappa_3/theta^2``) changes ``S`` at first order
    by ``-integral (k3/6) p_y^3 dt = (k3/6)(2 alpha/q)^3 integral y^3 dt``, with ``y`` of the
    escape path; with ``J`` the integral over the relaxation path (``y -> -y``) this is ``-(4
    alpha^3/3) k3 J / q^3``.
    """
    J = perturbation_J(params.potential, params.alpha) if J is None else J
    q = params.q
    return (2.0 * params.alpha * params.delta_U / q
            - (4.0 * params.alpha**3 / 3.0) * params.kappa_scaled(3) * J / q**3)
