"""The exact mean escape time of a problem, from its backward (Pontryagin) equation.

A third way to the escape time, next to the simulation (which has a time step, float32 and
sampling noise) and the WKB theory (which has only the exponent and a fitted prefactor): the
mean first-passage time ``T(x, v)`` from ``(x, v)`` to ``x_exit`` of

    x'' + alpha x' + U'(x) = sqrt(alpha D) xi(t) + s (zeta(t) - I)

(pulses ``s lam`` at rate ``Lambda``, ``I = lam Lambda``) solves the backward equation

    v T_x + (-alpha v - U'(x) - s I) T_v + (alpha D / 2) T_vv
        + Lambda [T(x, v + s lam) - T(x, v)] = -1,

and for the ``bipoisson`` law (pulses ``-s lam`` at ``Lambda_b`` too, ``I = lam (Lambda -
Lambda_b)``) the same with ``+ Lambda_b [T(x, v - s lam) - T(x, v)]``,

with ``T = 0`` where the particle leaves (``x = x_exit``, ``v > 0``). It is solved here on a
phase-space grid: second-order one-sided differences along ``v T_x`` (upwind in the direction of
motion), central differences in ``v`` where the diffusion dominates the drift over a cell and
second-order upwind ones where it does not (pure shot noise), the pulse term exactly (the
``v`` spacing is moved so that a pulse spans a whole number of cells: with linear
interpolation the error's coefficient jumps with the fraction of a cell, and Richardson
extrapolation fails), reflecting edges far out in the well (``U - U_min`` and ``v^2/2`` beyond
``K`` times ``theta / (2 alpha)``, the temperature of the noise's second cumulant), one sparse
LU solve (SciPy's SuperLU). The scheme is second order in the grid spacing: ``mfpt`` solves on
three grids of ``n`` points per thermal width and extrapolates ``T(h) = T + c h^2`` (Richardson),
and quotes as its error the difference between that and the extrapolation of the two coarser
grids with the same ``c``, widened where the three grids do not show second order. Renewal
runs restart each particle at ``(x_min, 0)``, so the simulator's ``T`` is this ``T(x_min, 0)``
at ``dt -> 0`` (less the start-up bias of its finite runs, docs/results.md).

The ``poisson`` and ``bipoisson`` laws (``LAWS``). Not the others: the ``exponential`` law's
pulse term is an integral over all pulse sizes (a dense band in ``v``, tens of cells wide per
pulse mean, which the sparse LU cannot afford), and the ``binomial`` law's attempts come on a
clock, so its ``T`` depends on the clock's phase too (a third dimension).
The grids' sizes grow like ``n^2`` times the well's width in thermal widths, and the LU's fill
faster; measured costs and every result are in docs/results.md ("Exact escape times of the
Gaussian control") and docs/laws.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .laws import LAWS as _ALL_LAWS

__all__ = ["MFPTResult", "mfpt", "mfpt_grid", "Grid", "DEFAULT_N", "DEFAULT_K", "LAWS"]

#: The laws whose backward equation is solved here: those whose pulses are trains of fixed
#: amplitudes (``escape.laws.Law.pulse_trains``; the module docstring and each law's
#: ``no_pulse_trains``: why not the others).
LAWS = tuple(name for name, cls in _ALL_LAWS.items() if cls.no_pulse_trains is None)

#: Grid points per thermal width of the three grids ``mfpt`` extrapolates from.
DEFAULT_N = (24, 32, 48)
#: How far out the grid reaches, in units of the temperature ``theta / (2 alpha)``.
DEFAULT_K = 20.0
#: The convergence orders taken as the scheme's second order (the observed orders of
#: docs/results.md lie inside); outside, ``T_err`` is widened.
ORDER_BAND = (1.8, 2.7)
#: How many pulses the grid reaches beyond that on the side the pulses push.
DEFAULT_PULSES = 4.0
#: A cell Peclet number ``|drift| h_v / (alpha D / 2)`` above which the ``v`` drift is upwinded.
PECLET_MAX = 1.0


@dataclass(frozen=True)
class Grid:
    """The phase-space grid of one solve: ``x`` (to ``x_exit``) and ``v``, uniform."""

    x: np.ndarray
    v: np.ndarray
    #: Points per thermal width in ``v`` (``n``, moved so that a pulse spans whole cells).
    n_eff: float = math.nan

    @property
    def shape(self) -> tuple[int, int]:
        return (self.x.size, self.v.size)


@dataclass(frozen=True)
class MFPTResult:
    """``T(x_min, 0)`` of a problem, extrapolated to zero grid spacing.

    Attributes
    ----------
    T, T_err : float
        The extrapolated mean first-passage time and its error (the extrapolation's spread).
    n : tuple of float
        Points per thermal width of the grids solved (``Grid.n_eff``: the ``n`` asked for, moved
        with shot noise so that a pulse spans whole cells).
    T_grid : tuple of float
        ``T`` on each grid.
    unknowns : tuple of int
        Grid sizes.
    order : float
        The convergence order the three grids show (2 where the scheme's order holds; outside
        ``ORDER_BAND`` the error is widened to the difference from extrapolating with this order).
    """

    T: float
    T_err: float
    n: tuple
    T_grid: tuple
    unknowns: tuple
    order: float = math.nan

    def to_dict(self) -> dict:
        return {"T": self.T, "T_err": self.T_err, "n": list(self.n), "T_grid": list(self.T_grid),
                "unknowns": list(self.unknowns), "order": self.order}


def _check_problem(problem) -> None:
    if problem.law not in LAWS:
        why = problem.noise.no_pulse_trains
        raise ValueError(f"mfpt solves the laws {', '.join(LAWS)} only (got law {problem.law!r}"
                         + (f": {why})" if why else ")"))


def _pulses(problem) -> list[tuple[float, float]]:
    """``(rate, jump in v)`` of each pulse train (the law's ``pulse_trains``): ``s lam`` at
    ``rate``, and for ``bipoisson`` ``-s lam`` at ``rate_back``."""
    return problem.noise.pulse_trains(problem.sign)


def _temperature(problem) -> float:
    """``theta / (2 alpha)``: the well's temperature under noise of the same second cumulant."""
    return problem.theta / (2.0 * problem.alpha)


def make_grid(problem, n: int, K: float = DEFAULT_K, pulses: float = DEFAULT_PULSES) -> Grid:  # noqa: N803
    """The grid of ``n`` points per thermal width (``sqrt(kT)`` in ``v``, ``sqrt(kT)/omega_0``
    in ``x``), reaching ``U - U_min = K kT`` on the left, ``x_exit`` on the right, and in ``v``
    ``K kT`` of kinetic energy beyond the fall from the barrier to ``x_exit``, plus ``pulses``
    pulses on the side the pulses push."""
    from scipy.optimize import brentq

    if not (isinstance(n, (int, np.integer)) and n >= 4):
        raise ValueError(f"n must be an integer >= 4 points per thermal width, got {n!r}")
    if not (math.isfinite(K) and K > 0):
        raise ValueError(f"K must be finite and > 0, got {K!r}")
    pot = problem.potential
    kT = _temperature(problem)
    xm, xb, xe = problem.x_min, problem.x_max, problem.x_exit
    w0 = pot.omega0
    u_min = float(pot.U(xm))
    step = math.sqrt(2.0 * K * kT) / w0
    lo = xm - step
    while float(pot.U(lo)) - u_min < K * kT:  # the left wall (cubic: rising; washboard: to the next top)
        lo -= step
        if lo < xm - 2.0 * math.pi - 10.0 * step:
            raise ValueError("the potential does not rise K kT to the left of its minimum")
    x_left = brentq(lambda x: float(pot.U(x)) - u_min - K * kT, lo, xm)
    vk = math.sqrt(2.0 * K * kT)
    fall = math.sqrt(max(0.0, 2.0 * (float(pot.U(xb)) - float(pot.U(xe)))))
    jumps = [j for _, j in _pulses(problem)]
    v_lo = -(vk + (pulses * problem.lam if any(j < 0 for j in jumps) else 0.0))
    v_hi = math.sqrt(fall * fall + vk * vk) + (pulses * problem.lam if any(j > 0 for j in jumps) else 0.0)
    hv = math.sqrt(kT) / n
    if jumps:  # a whole number of cells per pulse: the pulse term is exact
        hv = problem.lam / max(1, round(problem.lam / hv))
    # hx = hv / omega_0 exactly (x_exit a node, the left wall moved out to a whole cell), so that
    # the grids of one problem are one mesh scaled by h and Richardson's T + c h^2 holds. (With
    # hx from the n asked for and hv moved to whole pulses, hx/hv changed from grid to grid, and
    # the mixed-noise T converged irregularly: docs/results.md.)
    hx = hv / w0
    nx = int(math.ceil((xe - x_left) / hx)) + 1
    x = xe - hx * np.arange(nx)[::-1]
    nv = int(math.ceil((v_hi - v_lo) / hv)) + 1
    return Grid(x=x, v=v_lo + hv * np.arange(nv), n_eff=math.sqrt(kT) / hv)


def backward_matrix(problem, grid: Grid):
    """The discretized backward operator ``L`` (``L T = -1`` inside, ``T = 0`` on the exit
    nodes ``x = x_exit, v > 0``, whose rows are the identity) and the right-hand side."""
    import scipy.sparse as sp

    x, v = grid.x, grid.v
    nx, nv = grid.shape
    hx, hv = x[1] - x[0], v[1] - v[0]
    X, V = np.meshgrid(x, v, indexing="ij")  # noqa: N806
    idx = np.arange(nx * nv).reshape(nx, nv)
    ii = np.broadcast_to(np.arange(nx)[:, None], (nx, nv))
    jj = np.broadcast_to(np.arange(nv)[None, :], (nx, nv))
    rows, cols, vals = [], [], []

    def add(mask, di, dj, coef):
        i, j = np.nonzero(mask)
        c = coef[i, j] if np.ndim(coef) else np.full(i.size, float(coef))
        ti, tj = i + di, np.clip(j + dj, 0, nv - 1)  # v beyond the grid: its edge value
        keep = ti < nx  # ti == nx: beyond x_exit with v > 0, where T = 0
        rows.append(idx[i[keep], j[keep]])
        cols.append(idx[ti[keep], tj[keep]])
        vals.append(c[keep])

    exit_ = (ii == nx - 1) & (V > 0)
    inner = ~exit_
    # v T_x, one-sided along the motion (second order; first order on the node next to x_exit
    # and on the left wall, where v < 0 is reflected: T_x = 0)
    pos, neg = inner & (V > 0), inner & (V <= 0)
    p2, p1 = pos & (ii <= nx - 3), pos & (ii == nx - 2)
    add(p2, 0, 0, -1.5 * V / hx), add(p2, 1, 0, 2.0 * V / hx), add(p2, 2, 0, -0.5 * V / hx)
    add(p1, 0, 0, -V / hx), add(p1, 1, 0, V / hx)
    n2, n1 = neg & (ii >= 2), neg & (ii == 1)
    add(n2, 0, 0, 1.5 * V / hx), add(n2, -1, 0, -2.0 * V / hx), add(n2, -2, 0, 0.5 * V / hx)
    add(n1, 0, 0, V / hx), add(n1, -1, 0, -V / hx)
    # drift and diffusion in v; the v edges reflect (mirror ghost nodes)
    s = problem.sign
    drift = -problem.alpha * V - problem.potential.dU(X) - s * problem.current
    dv = problem.alpha * problem.D / 2.0
    central = inner & (np.abs(drift) * hv <= PECLET_MAX * dv)
    up = inner & ~central & (drift > 0)
    dn = inner & ~central & (drift <= 0)
    add(central, 0, 1, drift / (2.0 * hv)), add(central, 0, -1, -drift / (2.0 * hv))
    add(up, 0, 0, -1.5 * drift / hv), add(up, 0, 1, 2.0 * drift / hv), add(up, 0, 2, -0.5 * drift / hv)
    add(dn, 0, 0, 1.5 * drift / hv), add(dn, 0, -1, -2.0 * drift / hv), add(dn, 0, -2, 0.5 * drift / hv)
    if dv > 0:
        add(inner, 0, 0, -2.0 * dv / hv**2)
        lo_edge, hi_edge = jj == 0, jj == nv - 1
        add(inner & ~lo_edge, 0, -1, dv / hv**2), add(inner & lo_edge, 0, 1, dv / hv**2)
        add(inner & ~hi_edge, 0, 1, dv / hv**2), add(inner & hi_edge, 0, -1, dv / hv**2)
    # pulses: rate [T(v + jump) - T(v)] for each train, T between nodes linearly
    for rate, jump in _pulses(problem):
        shift = jump / hv
        if abs(shift - round(shift)) < 1e-9:  # the grid of make_grid: whole cells
            shift = float(round(shift))
        m = math.floor(shift)
        f = shift - m
        add(inner, 0, 0, -rate)
        add(inner, 0, m, rate * (1.0 - f))
        if f > 0:
            add(inner, 0, m + 1, rate * f)
    i, j = np.nonzero(exit_)
    rows.append(idx[i, j]), cols.append(idx[i, j]), vals.append(np.ones(i.size))
    A = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),  # noqa: N806
                      shape=(nx * nv, nx * nv))
    return A, np.where(inner, -1.0, 0.0).ravel()


def mfpt_grid(problem, n: int, K: float = DEFAULT_K) -> tuple[float, int]:  # noqa: N803
    """``T(x_min, 0)`` on the grid of ``n`` points per thermal width, and the grid's size."""
    _check_problem(problem)
    return _solve(problem, make_grid(problem, n, K))


def _solve(problem, grid: Grid) -> tuple[float, int]:
    """``T(x_min, 0)`` on ``grid``, and the grid's size."""
    import scipy.sparse.linalg as spl
    from scipy.interpolate import RegularGridInterpolator

    A, rhs = backward_matrix(problem, grid)  # noqa: N806
    T = spl.spsolve(A, rhs).reshape(grid.shape)  # noqa: N806
    if not np.all(np.isfinite(T)):
        raise ArithmeticError("the backward equation's solve returned non-finite values")
    value = float(RegularGridInterpolator((grid.x, grid.v), T, method="cubic")((problem.x_min, 0.0)))
    return value, int(T.size)


def mfpt(problem, n=DEFAULT_N, K: float = DEFAULT_K) -> MFPTResult:  # noqa: N803
    """The mean first-passage time ``T(x_min, 0)`` of ``problem`` (``escape.problem.Problem``,
    law ``poisson`` or ``bipoisson``), extrapolated from three grids.

    Parameters
    ----------
    problem : Problem
        Its potential, ``alpha``, noise, sign and ``x_exit`` (``dt``, scheme and precision are
        the simulator's and do not enter).
    n : three increasing ints
        Points per thermal width of the grids.
    K : float
        The grid's reach, in ``theta/(2 alpha)``.

    Returns
    -------
    MFPTResult

    Raises
    ------
    ValueError
        A law not in ``LAWS``, or ``n`` not three increasing integers >= 4.
    """
    _check_problem(problem)
    n = tuple(n)
    if len(n) != 3 or not all(isinstance(k, (int, np.integer)) for k in n) or not (4 <= n[0] < n[1] < n[2]):
        raise ValueError(f"n must be three increasing integers >= 4, got {n!r}")
    grids = [make_grid(problem, k, K) for k in n]
    n_eff = tuple(g.n_eff for g in grids)
    if not (n_eff[0] < n_eff[1] < n_eff[2]):
        raise ValueError(f"n = {n!r} give grids of {n_eff!r} points per thermal width once a pulse spans "
                         "whole cells: choose n further apart")
    solved = [_solve(problem, g) for g in grids]
    t = [s[0] for s in solved]
    n = n_eff
    fine, coarse = _richardson(n, t, 2.0), _richardson(n[:2], t[:2], 2.0)
    order = observed_order(n, t)
    err = abs(fine - coarse)
    if not (math.isfinite(order) and ORDER_BAND[0] <= order <= ORDER_BAND[1]):  # not h^2: widen
        other = _richardson(n, t, order) if math.isfinite(order) and order > 0.5 else t[2]
        err = max(err, abs(other - fine))
    return MFPTResult(T=float(fine), T_err=float(err), n=n, T_grid=tuple(t),
                      unknowns=tuple(s[1] for s in solved), order=float(order))


def _richardson(n, t, p):
    """``T`` of ``T(h) = T + c h^p`` through the last two of the grids ``n`` (``h = 1/n``)."""
    hp = [1.0 / k**p for k in n[-2:]]
    c = (t[-1] - t[-2]) / (hp[1] - hp[0])
    return t[-1] - c * hp[1]


def observed_order(n, t) -> float:
    """The order ``p`` of ``T(h) = T + c h^p`` through three grids (``h = 1/n``), or NaN where
    the differences change sign or ``p`` is outside ``(0.25, 8)``."""
    from scipy.optimize import brentq

    d1, d2 = t[1] - t[0], t[2] - t[1]
    if d1 == 0.0 or d2 == 0.0 or (d1 > 0) != (d2 > 0):
        return math.nan
    q = d1 / d2

    def f(p):
        return (n[0] ** -p - n[1] ** -p) / (n[1] ** -p - n[2] ** -p) - q

    try:
        return float(brentq(f, 0.25, 8.0))
    except ValueError:
        return math.nan
