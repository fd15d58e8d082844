"""Geometric minimum action method (GMAM) for the escape action, on paths in the (x, y) plane.

A third, independent method for :func:`escape.wkb.action` (``method="gmam"``, driven by
:func:`escape.wkb.gmam_action`): no shooting,
no boundary-value solve, no continuation. It minimises the geometric action (Heymann and
Vanden-Eijnden, Comm. Pure Appl. Math. 61 (2008) 1052) over paths ``phi(s) = (X(s), Y(s))``,
``s in [0, 1]``, from the well bottom ``(x_min, 0)`` to the barrier top ``(x_max, 0)``,

    S[phi] = - integral <p, phi'> ds,   H(phi, p) = 0,   H_p(phi, p) = lambda phi',  lambda >= 0,

with ``H`` the package's Hamiltonian (:class:`escape.hamiltonian.Hamiltonian`; ``p`` points
down the quasi-potential, hence the minus sign and ``S > 0``, ``S = 2 alpha DeltaU / q`` in
the Gaussian limit, as in the other methods).

The inner (Legendre) problem is degenerate here: the noise acts on ``y`` only, so
``H_px = y`` and the first component of ``H_p = lambda phi'`` fixes ``lambda = Y / X'``
(the time density ``dt/ds = X'/Y`` of the path: ``x' = y`` is built in). The second fixes
``p_y``: ``K'(p_y) = -f`` with the noise force ``f = dY/dt + alpha Y + U'(X)``, solved by
:meth:`~escape.hamiltonian.NoiseTerm.dK_inverse`; ``H = 0`` then fixes ``p_x``. On ``H = 0``
the integrand is ``-<p, phi'> = (dt/ds) L(f)`` with ``L(f) = -p_y f - K(p_y)``, so

    S = integral L(f) dt,   dt = dX / Y,

the action of the path's unique time parametrisation. ``lambda -> 0`` at both ends (fixed
points, infinite time) causes no difficulty in this form: ``dt/ds`` grows like ``1/|phi - phi_fix|``
while ``L`` vanishes like ``|phi - phi_fix|^2``. A path with ``X' Y < 0`` somewhere is infeasible
(it would run backwards in time). A force outside the range of ``-K'`` (pure shot noise:
``f < I`` at ``s = -1``, no pulses) is not available either; there ``L`` stays finite up to the
bound (``L -> I/l``, the cost of no pulse) with ``dL/df -> inf``. Within a relative
``BOUND_EPS`` of the bound and beyond it, ``L`` is continued by its quadratic Taylor polynomial
(a lower bound of the true ``L``, see :meth:`GMAMPath.segments`), so interpolated paths that
graze the bound stay admissible; a minimiser that ends inside the cut is a minimiser of the
true action, one that does not is reported (``GMAMPath.bound_segments``).

Discretisation: ``N`` segments between ``N + 1`` nodes equidistributed in arc length (in the
metric ``(x, y / omega_0)``), midpoint rule per segment (``dt_j = dX_j / Ybar_j``,
``f_j = dY_j / dt_j + alpha Ybar_j + U'(Xbar_j)``): second order in ``1/N`` (measured,
``docs/wkb.md``). The discrete action is minimised directly (scipy L-BFGS-B, analytic
gradient) over normal displacements of the interior nodes, alternated with arc-length
reparametrisation (cubic spline) until the action and the path stop changing. Momenta for
the checks: ``p_y`` from the inner problem per segment, ``p_x = alpha p_y - dp_y/dt``
(Hamilton's ``p_y'`` equation) at interior nodes, so ``H(q, p) = 0`` there is a genuine check.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.optimize import minimize

from ..hamiltonian import Hamiltonian

__all__ = ["GMAMPath", "gmam_path", "initial_arc", "quadratic_cap", "linear_flow", "ORDER",
           "BOUND_EPS", "continued_lagrangian", "S_TOL", "S_ROUNDS"]

#: Order of the discretisation error of ``S`` in ``1/N`` (midpoint rule; measured, docs/wkb.md).
ORDER = 2
_DEBUG = False
_WALL = 1e6  # objective (in units of DeltaU) returned for an infeasible path
#: Relative distance to an end of the range of ``K'`` at which ``L`` is continued quadratically.
BOUND_EPS = 1e-9
#: Action stopping rule of :func:`gmam_path`: the last ``S_ROUNDS`` rounds' actions agree to
#: ``S_TOL`` relative (the alternative to the node-move rule, for paths grazing the force bound).
S_TOL = 1e-7
S_ROUNDS = 3


class GMAMPath:
    """A discrete path and its geometric action (pure helper, no solver state).

    Parameters
    ----------
    ham : Hamiltonian
    X, Y : ndarray, shape (N + 1,)
        Nodes. ``(X[-1], Y[-1])`` is the barrier top; ``(X[0], Y[0])`` lies on a small circle
        about the well bottom (radius ~ one node spacing).
    cap : ndarray, shape (2, 2), optional
        ``A`` of the linearised quasi-potential at the well bottom, ``p = A (q - q_min)`` on
        its unstable Lagrangian plane: the action from the well bottom to node 0 is
        ``-(1/2) dq^T A dq`` (error cubic in the radius). ``None``: node 0 is the well bottom.
    """

    def __init__(self, ham: Hamiltonian, X: np.ndarray, Y: np.ndarray, cap: np.ndarray | None = None):
        self.ham = ham
        self.X = np.asarray(X, dtype=float)
        self.Y = np.asarray(Y, dtype=float)
        self.cap = cap

    def _dq0(self):
        return np.array([self.X[0] - self.ham.potential.x_min, self.Y[0]])

    def _bounds(self):
        """``(t_lo, t_hi)``: the range of ``t = -f = K'(p)`` in which ``L`` is evaluated exactly;
        outside it (within ``BOUND_EPS`` of an end of ``NoiseTerm.dK_range``, or beyond) ``L`` is
        continued by its second-order Taylor polynomial at the cut (see :meth:`segments`)."""
        lo, hi = self.ham.noise.dK_range()
        t_lo = lo + BOUND_EPS * abs(lo) if math.isfinite(lo) else -math.inf
        t_hi = hi - BOUND_EPS * abs(hi) if math.isfinite(hi) else math.inf
        return t_lo, t_hi

    def segments(self):
        """Per-segment quantities ``dt, f, p_y, L, dX, dY, Xbar, Ybar`` (shape (N,) each);
        ``nan`` where a segment runs backwards in time (``dX Ybar <= 0``).

        Force bound: where ``-f`` lies beyond ``t_lo``/``t_hi`` (:meth:`_bounds`: within a
        relative ``BOUND_EPS`` of the end of the range of ``K'``, e.g. ``f`` near ``I`` for pure
        shot noise at ``s = -1``, or past it), ``L`` is replaced by its quadratic Taylor
        polynomial at the cut and ``p_y = -dL/df`` by its derivative. ``L`` is convex with
        ``L'' = 1/K''`` growing towards the end, so this continuation lies below ``L`` (which is
        infinite past the end): the continued action is a lower bound of the true one, equal to
        it on paths that stay inside the cut. A minimiser that stays inside is therefore a local
        minimiser of the true action; :meth:`bound_segments` counts the segments that do not.
        """
        ham = self.ham
        X, Y = self.X, self.Y
        dX, dY = np.diff(X), np.diff(Y)
        Yb, Xb = 0.5 * (Y[1:] + Y[:-1]), 0.5 * (X[1:] + X[:-1])
        t_lo, t_hi = self._bounds()
        with np.errstate(divide="ignore", invalid="ignore"):
            dt = dX / Yb
            bad = ~(dt > 0.0) | ~np.isfinite(dt)
            dt = np.where(bad, np.nan, dt)
            f = dY / dt + ham.alpha * Yb + ham.potential.dU(Xb)
            p, L = continued_lagrangian(ham.noise, -f, t_lo, t_hi)
        return dt, f, p, L, dX, dY, Xb, Yb

    def bound_segments(self) -> int:
        """Number of segments whose noise force lies beyond the cut of :meth:`_bounds` (0: the
        discrete action is the true one)."""
        t_lo, t_hi = self._bounds()
        f = self.segments()[1]
        t = -f
        return int(np.sum((t < t_lo) | (t > t_hi)))

    def force_margin(self) -> float:
        """Smallest relative distance ``(t - lo)/|lo|`` or ``(hi - t)/|hi|`` of ``t = -f`` to a
        finite end of the range of ``K'`` over the segments (``inf`` if the range is unbounded);
        negative past the end."""
        lo, hi = self.ham.noise.dK_range()
        t = -self.segments()[1]
        m = math.inf
        if math.isfinite(lo):
            m = min(m, float(np.min((t - lo) / abs(lo))))
        if math.isfinite(hi):
            m = min(m, float(np.min((hi - t) / abs(hi))))
        return m

    def cap_action(self) -> float:
        """Action from the well bottom to node 0 (0 without a cap)."""
        if self.cap is None:
            return 0.0
        dq = self._dq0()
        return float(-0.5 * dq @ self.cap @ dq)

    def action_and_grad(self):
        """``S`` (positive barrier) and ``dS/dX``, ``dS/dY`` (shape (N + 1,) each).

        ``S = inf`` (gradients ``None``) if any segment is infeasible.
        """
        dt, f, p, L, dX, dY, Xb, Yb = self.segments()
        if not np.all(np.isfinite(L)):
            return math.inf, None, None
        S = float(np.sum(dt * L)) + self.cap_action()
        G = L + p * dY / dt            # dA/d(dt) at fixed dY, Xbar, Ybar
        a_dX = G / Yb
        a_Yb = -self.ham.alpha * p * dt - G * dt / Yb
        a_dY = -p
        a_Xb = -p * dt * self.ham.potential.d2U(Xb)
        gX = np.zeros_like(self.X)
        gY = np.zeros_like(self.Y)
        gX[1:] += a_dX + 0.5 * a_Xb
        gX[:-1] += -a_dX + 0.5 * a_Xb
        gY[1:] += a_dY + 0.5 * a_Yb
        gY[:-1] += -a_dY + 0.5 * a_Yb
        if self.cap is not None:
            gc = -self.cap @ self._dq0()
            gX[0] += gc[0]
            gY[0] += gc[1]
        return S, gX, gY

    def orbit(self):
        """Time and ``z = (x, y, px, py)`` at the interior nodes (shapes (N-1,), (4, N-1)).

        ``p_y``: mean of the two adjacent segments' inner solutions; ``p_x = alpha p_y -
        dp_y/dt`` (Hamilton's ``p_y'`` equation, central difference); ``t`` from the sum of
        the segments' ``dt``, ``t = 0`` at node 0.
        """
        dt, f, p, L, *_ = self.segments()
        tm = np.concatenate([[0.0], np.cumsum(dt)])  # node times
        tmid = 0.5 * (tm[1:] + tm[:-1])              # segment midpoints
        py = 0.5 * (p[1:] + p[:-1])
        px = self.ham.alpha * py - np.diff(p) / np.diff(tmid)
        z = np.array([self.X[1:-1], self.Y[1:-1], px, py])
        return tm[1:-1], z


def continued_lagrangian(noise, t, t_lo: float, t_hi: float):
    """``(p, L)`` for ``K'(p) = t`` (``t = -f``, any shape): ``L = p t - K(p)`` (the Legendre
    transform of ``K``) for ``t`` in ``[t_lo, t_hi]``; outside, its quadratic Taylor polynomial
    at the nearer cut, ``L_c + p_c d + d^2 / (2 K''(p_c))`` with ``d = t - t_c``, and
    ``p = dL/dt = p_c + d / K''(p_c)``. ``nan`` in, ``nan`` out."""
    t = np.asarray(t, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        tc = np.clip(t, t_lo, t_hi)
        pc = noise.dK_inverse(tc)
        Lc = pc * tc - noise.K(pc)
        out = (t < t_lo) | (t > t_hi)
        if not np.any(out):
            return pc, Lc
        k2 = noise.d2K(pc)
        d = np.where(out, t - tc, 0.0)
        return np.where(out, pc + d / k2, pc), np.where(out, Lc + pc * d + 0.5 * d * d / k2, Lc)


def _metric_scale(ham: Hamiltonian) -> float:
    """``omega_0``: arc length is measured in ``(x, y / omega_0)``."""
    return math.sqrt(float(ham.potential.d2U(ham.potential.x_min)))


def quadratic_cap(ham: Hamiltonian) -> np.ndarray:
    """``A`` (shape (2, 2), symmetric) with ``p = A (q - q_min)`` on the unstable eigenplane of
    Hamilton's equations linearised at the well bottom (``Hamiltonian.jac``): the quasi-potential
    there is ``S = -(1/2) dq^T A dq``."""
    lam, vec = np.linalg.eig(ham.jac(ham.fixed_point("min")))
    order = np.argsort(lam.real)
    v = vec[:, order[2:]]
    if abs(lam[order[2]].imag) > 1e-12 * abs(lam[order[2]]):
        v = np.array([v[:, 0].real, v[:, 0].imag]).T
    else:
        v = v.real
    A = v[2:] @ np.linalg.inv(v[:2])
    return 0.5 * (A + A.T)


def _reparametrise(X, Y, ys: float, n: int):
    """``n + 1`` nodes equidistributed in arc length along the cubic spline through ``(X, Y)``;
    the end nodes are kept."""
    ds = np.hypot(np.diff(X), np.diff(Y) / ys)
    keep = np.concatenate([[True], ds > 0])
    s = np.concatenate([[0.0], np.cumsum(ds)])[keep]
    sx, sy = CubicSpline(s, X[keep]), CubicSpline(s, Y[keep])
    # Arc length of the spline itself (fine quadrature), then equal steps in it.
    u = np.linspace(0.0, s[-1], 20 * n + 1)
    du = np.hypot(sx(u, 1), sy(u, 1) / ys)
    arc = np.concatenate([[0.0], np.cumsum(0.5 * (du[1:] + du[:-1]) * np.diff(u))])
    target = np.linspace(0.0, arc[-1], n + 1)
    uu = np.interp(target, arc, u)
    Xn, Yn = sx(uu), sy(uu)
    Xn[0], Yn[0], Xn[-1], Yn[-1] = X[0], Y[0], X[-1], Y[-1]
    return Xn, Yn


def _feasible(X, Y) -> bool:
    """Every segment runs forward in time: ``dX * Ybar > 0``."""
    return bool(np.all(np.diff(X) * (Y[1:] + Y[:-1]) > 0.0))


def _repair(X, Y):
    """Make turning-point segments run forward in time after an interpolation.

    Where ``y`` changes sign between two nodes, ``dX`` and ``Ybar`` are both small and an
    interpolation error can give them opposite signs. Such a segment ``j`` gets
    ``dX = Ybar dt`` with ``dt`` the mean of its neighbours' (moving one node by ~``|Ybar| dt``,
    far below the spacing). Returns new arrays (unchanged if nothing to repair).
    """
    X = X.copy()
    n = X.size - 1
    for _ in range(3):
        dX = np.diff(X)
        Yb = 0.5 * (Y[1:] + Y[:-1])
        with np.errstate(divide="ignore", invalid="ignore"):
            dt = np.where(dX * Yb > 0.0, dX / Yb, np.nan)
        bad = np.nonzero(~np.isfinite(dt))[0]
        if bad.size == 0:
            break
        for j in bad:
            nb = [dt[k] for k in (j - 1, j + 1) if 0 <= k < n and np.isfinite(dt[k])]
            if not nb:
                continue
            d = Yb[j] * float(np.mean(nb))
            if j + 1 < n:
                X[j + 1] = X[j] + d
            else:
                X[j] = X[j + 1] - d
    return X, Y


def linear_flow(ham: Hamiltonian) -> np.ndarray:
    """``M`` (shape (2, 2)) with ``q' = M (q - q_min)`` on the unstable plane
    ``p = A (q - q_min)`` of :func:`quadratic_cap`: the linearised escape path near the well
    bottom (its first row is ``x' = y``)."""
    J = ham.jac(ham.fixed_point("min"))
    return J[:2, :2] + J[:2, 2:] @ quadratic_cap(ham)


def _spiral_in(X, Y, x0: float, ys: float, r: float, flow: np.ndarray):
    """Prepend to a path that starts outside the circle of radius ``r`` about ``(x0, 0)`` the
    linearised escape path (:func:`linear_flow`) backwards in time from its first point, down
    to radius ``r/2``: the join runs forward in time (``x' = y`` holds on it), where a straight
    line to the well bottom need not (from a node left of ``x0`` with ``y > 0`` it runs
    backwards). Steps of ``0.05/|lambda|_max`` in time."""
    from scipy.linalg import expm
    q = np.array([X[0] - x0, Y[0]])
    dt = 0.05 / float(np.max(np.abs(np.linalg.eigvals(flow))))
    step = expm(-flow * dt)
    pts = []
    for _ in range(100000):
        q = step @ q
        pts.append(q)
        if math.hypot(q[0], q[1] / ys) < 0.5 * r:
            break
    pts = np.array(pts[::-1])
    return np.concatenate([x0 + pts[:, 0], X]), np.concatenate([pts[:, 1], Y])


def _start_on_circle(X, Y, x0: float, ys: float, r: float, flow: np.ndarray | None = None):
    """Cut the initial path where it leaves the circle of radius ``r`` (scaled metric) about
    ``(x0, 0)`` for the last time: the loops inside are replaced by the quadratic cap. A path
    that starts on a larger circle (a coarser solution) is first joined to the well bottom:
    along the linearised escape path (:func:`_spiral_in`) if ``flow`` is given, else by a
    straight line."""
    d = np.hypot(X - x0, Y / ys)
    if d[0] >= r and flow is not None:
        X, Y = _spiral_in(X, Y, x0, ys, r, flow)
        d = np.hypot(X - x0, Y / ys)
    elif d[0] >= r:
        X, Y, d = (np.concatenate([[x0], X]), np.concatenate([[0.0], Y]),
                   np.concatenate([[0.0], d]))
    inside = np.nonzero(d < r)[0]
    k = int(inside[-1])
    if k + 1 >= X.size:
        raise ValueError("the initial path does not leave the well bottom")
    w = (r - d[k]) / (d[k + 1] - d[k])
    xs, ysv = X[k] + w * (X[k + 1] - X[k]), Y[k] + w * (Y[k + 1] - Y[k])
    return np.concatenate([[xs], X[k + 1:]]), np.concatenate([[ysv], Y[k + 1:]])


def _normals(X, Y, x0: float, ys: float):
    """Unit normals (scaled metric) at nodes 0..N-1, shape (2, N): at node 0 the tangent of
    its circle about ``(x0, 0)``, elsewhere the normal of the path."""
    tx = X[2:] - X[:-2]
    ty = (Y[2:] - Y[:-2]) / ys
    nrm = np.hypot(tx, ty)
    inner = np.array([-ty / nrm, tx / nrm])
    rx, ry = X[0] - x0, Y[0] / ys
    r = math.hypot(rx, ry)
    first = np.array([[-ry / r], [rx / r]])
    return np.hstack([first, inner])


def initial_arc(ham: Hamiltonian, n: int = 2001, height: float = 0.5):
    """A feasible initial path without loops: ``y = c sqrt((x - x_min)(x_max - x))`` with
    ``c = height * omega_0`` (a straight line ``y = 0`` is infeasible: ``x' = y`` must hold).

    Returns ``(X, Y)``, shape (n,) each.
    """
    pot = ham.potential
    x = np.linspace(pot.x_min, pot.x_max, n)
    y = height * _metric_scale(ham) * np.sqrt(np.clip((x - pot.x_min) * (pot.x_max - x), 0.0, None))
    return x, y


def gmam_path(ham: Hamiltonian, path0, *, n_nodes: int = 200, tol: float = 1e-11,
              s_tol: float = S_TOL, s_rounds: int = S_ROUNDS, max_outer: int = 80,
              max_inner: int = 500) -> dict:
    """Minimise the discretised geometric action from an initial path.

    Parameters
    ----------
    ham : Hamiltonian
    path0 : (X, Y) of ndarrays, shape (m,) each
        Initial path from the well bottom ``(x_min, 0)`` to the barrier top ``(x_max, 0)``
        (its last point is replaced by the barrier top), or from a circle about the well bottom
        larger than this ``N``'s (a coarser solution): it is then joined to the well bottom along
        the linearised escape path (:func:`linear_flow`), which runs forward in time.
    n_nodes : int
        Number of segments ``N``; node 0 lies on the circle of radius
        ``r0 = (x_max - x_min)/N`` (metric ``(x, y/omega_0)``) about the well bottom, and the
        action inside it is the quadratic cap (error ``O(r0^3)``, below the ``O(1/N^2)`` of
        the segments).
    tol : float
        Node rule (``stop="nodes"``): stop when an outer iteration changes ``S`` by less than
        ``tol * S`` and the largest node displacement is below ``sqrt(tol)`` of the node spacing.
    s_tol, s_rounds : float, int
        Action rule (``stop="action"``), the alternative: stop when the last ``s_rounds``
        rounds' actions lie within ``s_tol * S`` of each other (``max - min``) on a feasible
        path (every segment forward in time, finite action; a path that is not is never
        returned). Needed for paths that graze the force bound (pure shot noise, ``s = -1``,
        ``1/I >= 100``): there ``L''`` is large, each round's L-BFGS-B runs into ``max_inner``
        and the reparametrisation moves nodes by more than ``sqrt(tol)`` of the spacing, while
        ``S`` only fluctuates far below ``s_tol`` (``docs/wkb.md``). Either rule
        applies to the continued action: whether the path stays inside the force cut (then
        ``S`` is the true discrete action) is the caller's check
        (:meth:`GMAMPath.bound_segments`).
    max_outer, max_inner : int
        Reparametrisations, and L-BFGS-B iterations between two of them.

    Returns
    -------
    dict
        ``ok`` (bool), ``S``, ``X``, ``Y`` (shape (N + 1,)), ``path`` (:class:`GMAMPath`),
        ``outer`` (iterations), ``why`` (reason when not ok), ``r0``, ``stop`` (``"nodes"``,
        ``"action"`` or ``""``), ``history`` (``S`` after each round), ``spread`` (relative
        ``max - min`` of the last ``s_rounds`` actions).
    """
    pot = ham.potential
    ys = _metric_scale(ham)
    start = (np.asarray(path0[0], dtype=float), np.asarray(path0[1], dtype=float))
    X0 = np.asarray(path0[0], dtype=float).copy()
    Y0 = np.asarray(path0[1], dtype=float).copy()
    X0[-1], Y0[-1] = pot.x_max, 0.0
    r0 = (pot.x_max - pot.x_min) / n_nodes
    X0, Y0 = _start_on_circle(X0, Y0, pot.x_min, ys, r0, linear_flow(ham))
    X, Y = _repair(*_reparametrise(X0, Y0, ys, n_nodes))
    cap = quadratic_cap(ham)
    S_scale = pot.delta_U
    S_old = math.inf
    S = math.nan
    why = ""
    n_kept = 0
    outer = 0
    history: list[float] = []
    dS = spread = math.inf
    for outer in range(1, max_outer + 1):
        if outer > 1:
            Xr, Yr = _repair(*_reparametrise(X, Y, ys, n_nodes))
            if _feasible(Xr, Yr):
                X, Y = Xr, Yr
            else:  # keep the nodes (normal moves are small): the next step may fix it
                n_kept += 1
        if not math.isfinite(GMAMPath(ham, X, Y, cap).action_and_grad()[0]):
            why = "the path is infeasible (runs backwards in time)"
            break
        nrm = _normals(X, Y, pot.x_min, ys)
        h = float(np.mean(np.hypot(np.diff(X), np.diff(Y) / ys)))

        def displaced(u, X=X, Y=Y, nrm=nrm, h=h):
            c = h * u
            Xc, Yc = X.copy(), Y.copy()
            Xc[:-1] += c * nrm[0]
            Yc[:-1] += c * ys * nrm[1]
            # Node 0 stays on its circle (the tangent step moves it off by O(c^2)).
            rx, ry = Xc[0] - pot.x_min, Yc[0] / ys
            k = r0 / math.hypot(rx, ry)
            Xc[0], Yc[0] = pot.x_min + k * rx, k * ry * ys
            return Xc, Yc

        def fun(u, nrm=nrm, h=h, displaced=displaced):
            S, gX, gY = GMAMPath(ham, *displaced(u), cap).action_and_grad()
            if not math.isfinite(S):
                # Outside the feasible set: a large finite value makes the line search back
                # off (an infinite one ends L-BFGS-B).
                return _WALL, np.zeros_like(u)
            g = gX[:-1] * nrm[0] + gY[:-1] * ys * nrm[1]
            return S / S_scale, g * (h / S_scale)

        # Displacements limited to half a node spacing per outer step (keeps the normals valid).
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            res = minimize(fun, np.zeros(n_nodes), jac=True, method="L-BFGS-B",
                           bounds=[(-0.5, 0.5)] * n_nodes,
                           options={"maxiter": max_inner, "ftol": 0.0, "gtol": 1e-13})
        if _DEBUG:
            print(outer, res.nit, res.message, res.fun)
        S = float(res.fun) * S_scale
        if not res.fun < _WALL:
            why = "the minimisation left the feasible set"
            break
        X, Y = displaced(res.x)
        shift = float(np.max(np.abs(res.x)))
        history.append(S)
        last = history[-s_rounds:]
        spread = (max(last) - min(last)) / S if len(last) == s_rounds else math.inf
        stop = ""
        if abs(S_old - S) <= tol * S and shift <= math.sqrt(tol):
            stop = "nodes"
        elif spread <= s_tol:
            stop = "action"
        if stop:
            return {"ok": True, "S": S, "X": X, "Y": Y, "path": GMAMPath(ham, X, Y, cap),
                    "outer": outer, "why": "", "shift": shift, "reparam_skipped": n_kept, "r0": r0,
                    "start": start, "stop": stop, "history": history, "spread": spread}
        dS = abs(S_old - S)
        S_old = S
    else:
        why = (f"not converged after {max_outer} reparametrisations (last change {dS:.1e}, "
               f"spread of the last {s_rounds} {spread:.1e} relative)")
    return {"ok": False, "S": S, "X": X, "Y": Y, "path": GMAMPath(ham, X, Y, cap), "outer": outer,
            "why": why, "r0": r0, "start": start, "stop": "", "history": history,
            "spread": spread if history else math.inf}
