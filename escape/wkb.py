"""WKB action of the escape: the heteroclinic orbit of the 4-D Hamiltonian system.

The Hamiltonian and Hamilton's equations live in :mod:`escape.hamiltonian` (each formula
once). This module finds the connection from the well bottom ``(x_min, 0, 0, 0)``
(``t -> -inf``) to the barrier top ``(x_max, 0, 0, 0)`` (``t -> +inf``) and its action
``S = -integral p . dq > 0``, the barrier in ``T = Z exp(S/theta)`` (Gaussian limit:
``S = 2 alpha DeltaU``).

Two independent methods:

``"bvp"``
    ``scipy.integrate.solve_bvp`` on ``[0, T]`` with ``T`` free: projection boundary
    conditions onto the unstable subspace of the well bottom and the stable subspace of the
    barrier top, fixed distances ``delta`` from both (phase conditions), and an unfolding
    parameter ``mu`` (``z' = J grad H + mu grad H``; ``mu = 0`` at a connection) that makes
    the count of conditions right for a conserved ``H``. Started from the Gaussian escape
    path, or a given orbit (continuation); if that fails, continued from the Gaussian limit
    along ``lam/theta -> t lam/theta``, ``I -> I/t`` (fixed shot share ``I lam/theta``).
``"shoot"``
    Shooting on the 2-D unstable manifold of the well bottom: start points on a small
    circle (angle ``phi``) in its linear approximation, integrate with ``solve_ivp`` (DOP853),
    and find with ``brentq`` the angle whose orbit hits the barrier top; the miss is measured
    at closest approach by ``a_fu |a_ss|^(lambda_fu/|lambda_ss|)``, an invariant of the
    linearised flow there (``a_ss``, ``a_fu``: slow-stable and fast-unstable coordinates).

A third, ``"gmam"`` (:mod:`escape.gmam`), minimises the geometric action over paths in the
``(x, y)`` plane (no shooting, no BVP, no continuation); its discretisation error is second
order in the number of nodes and is Richardson-extrapolated.

The first two add the quadratic tails ``+-(1/2) p . (q - q_fixed)`` beyond their end points, so the
error of ``S`` is third order in the end distances.

Sign conventions and the paper's misprints are listed in :mod:`escape.hamiltonian` and
``docs/wkb.md``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.integrate import solve_bvp, solve_ivp
from scipy.optimize import brentq

from . import gmam as _gmam
from .hamiltonian import Hamiltonian, NoiseTerm, parse_cumulants
from .potential import Cubic, Potential
from .noise import Groups, Poisson
from .problem import parse_sign

__all__ = [
    "WKBParams",
    "ActionResult",
    "MESSAGES",
    "action",
    "action_scan",
    "ActionChain",
    "gaussian_orbit",
    "gmam_action",
    "perturbation_J",
]

#: Status codes of :class:`ActionResult` (as ``scipy.integrate.solve_bvp`` has its table).
MESSAGES = {
    0: "connection found",
    1: "no connection: no orbit of the unstable manifold of the well bottom reaches the barrier top",
    2: "solver failed: solve_bvp did not converge and shooting did not confirm a connection",
    3: "solver failed: the orbit found does not pass the checks (H, end points)",
    4: "solver failed: shooting bracketed a connection but could not refine it",
    5: "solver failed: the geometric minimum action method did not converge to a feasible path",
}
(STATUS_OK, STATUS_NO_CONNECTION, STATUS_BVP_FAILED, STATUS_CHECKS, STATUS_SHOOT_FAILED,
 STATUS_GMAM_FAILED) = range(6)

#: Shooting is attempted only for ``alpha >= SHOOT_MIN_DAMPING * omega_0`` (weaker damping: the
#: orbits wind ~omega_0/alpha times and a scan costs minutes); solve_bvp is tried at any alpha.
SHOOT_MIN_DAMPING = 0.07
#: The WKB problem is accepted for ``alpha >= WKB_MIN_DAMPING * omega_0``: below, the escape
#: path winds more than ~100 times round the well (the energy-diffusion regime), the Gaussian
#: start path alone takes minutes to integrate and memory grows without bound (alpha = 1e-8).
WKB_MIN_DAMPING = 0.01


# ====================================================================== parameters
@dataclass(frozen=True)
class WKBParams:
    """The groups the action depends on.

    Parameters
    ----------
    potential : Potential
        ``Cubic()`` (default) or ``Washboard()``.
    alpha : float
        Damping (> 0).
    gauss_share : float
        ``g = alpha D / theta`` (>= 0).
    lam_over_theta : float
        ``l = lam / theta`` (>= 0).
    current : float
        ``I = lam Lambda`` (>= 0); ``theta Lambda = I / l``, shot share ``I l``.
    sign : int
        +1: pulses towards the barrier; -1: away from it.

    Notes
    -----
    With ``theta = alpha D + lam^2 Lambda`` (the package's definition) ``g + I l = 1``. Other
    values are allowed (``theta`` is then only a scale) and give ``S = 2 alpha DeltaU/(g + I l)``
    in the Gaussian limit.
    """

    potential: Potential = field(default_factory=Cubic)
    alpha: float = 0.5
    gauss_share: float = 1.0
    lam_over_theta: float = 0.0
    current: float = 0.0
    sign: int = 1

    def __post_init__(self):
        s = object.__setattr__
        for name in ("alpha", "gauss_share", "lam_over_theta", "current"):
            v = float(getattr(self, name))
            if not math.isfinite(v) or v < 0.0 or (name == "alpha" and v == 0.0):
                raise ValueError(f"{name} must be finite and {'> 0' if name == 'alpha' else '>= 0'}, "
                                 f"got {getattr(self, name)!r}")
            s(self, name, v)
        s(self, "sign", parse_sign(self.sign))
        if not isinstance(self.potential, Potential):
            raise ValueError(f"potential must be a Potential, got {self.potential!r}")
        if self.q <= 0.0:
            raise ValueError("gauss_share + current * lam_over_theta must be > 0 (no noise)")
        w0 = self.potential.omega0
        if self.alpha < WKB_MIN_DAMPING * w0:
            raise ValueError(f"alpha = {self.alpha:g} is below {WKB_MIN_DAMPING:g} omega_0 = "
                             f"{WKB_MIN_DAMPING * w0:.3g}: the WKB solvers do not cover such weak damping "
                             "(the escape path winds ~omega_0/alpha times round the well)")

    @property
    def ratio(self) -> float:
        """Shot share ``lam^2 Lambda / theta = I l``."""
        return self.current * self.lam_over_theta

    @property
    def q(self) -> float:
        """Second cumulant over ``theta``: ``g + I l``."""
        return self.gauss_share + self.current * self.lam_over_theta

    @property
    def delta_U(self) -> float:  # noqa: N802
        return self.potential.delta_U

    @classmethod
    def from_problem(cls, problem) -> WKBParams:
        """From an :class:`escape.problem.Problem` (its ``wkb_groups``)."""
        return cls(potential=problem.potential, **problem.wkb_groups)

    @classmethod
    def from_groups(cls, theta: float, ratio: float, current: float | None = None, *, sign,
                    alpha: float = 0.5, potential: Potential | None = None) -> WKBParams:
        """From ``(theta, ratio = lam^2 Lambda/theta, I)``: ``g = 1 - r``, ``l = r/I``
        (:meth:`escape.noise.Poisson.wkb_groups_from`).

        ``theta`` drops out of ``S`` (it is checked only); ``ratio = 0`` is Gaussian noise and
        sets the shot parameters to zero (``current`` is then ignored).
        """
        groups = Poisson.wkb_groups_from(Groups(theta, ratio, current))
        return cls(Cubic() if potential is None else potential, alpha, sign=sign, **groups)

    @classmethod
    def pure_poisson(cls, current: float, *, sign, alpha: float = 0.5,
                     potential: Potential | None = None) -> WKBParams:
        """Pure shot noise (``D = 0``): ``g = 0``, ``l = 1/I``."""
        return cls.from_groups(1.0, 1.0, current, sign=sign, alpha=alpha, potential=potential)

    def replace(self, **changes) -> WKBParams:
        return replace(self, **changes)

    def hamiltonian(self, cumulants="all") -> Hamiltonian:
        """The :class:`~escape.hamiltonian.Hamiltonian` for these groups."""
        noise = NoiseTerm(self.gauss_share, self.lam_over_theta, self.current, self.sign,
                          parse_cumulants(cumulants))
        return Hamiltonian(self.potential, self.alpha, noise)

    def to_dict(self) -> dict:
        return {"potential": self.potential.to_dict(), "alpha": self.alpha,
                "gauss_share": self.gauss_share, "lam_over_theta": self.lam_over_theta,
                "current": self.current, "sign": self.sign}


# ====================================================================== result
@dataclass(frozen=True)
class ActionResult:
    """Outcome of :func:`action`.

    Attributes
    ----------
    S : float
        Action (positive barrier in ``T = Z exp(S/theta)``); ``nan`` unless ``exists``.
    S_over_dU : float
        ``S / DeltaU``; ``nan`` unless ``exists``.
    exists : bool
        A connection was found and passed the checks.
    status : int
        Key of :data:`MESSAGES` (0: success).
    message : str
    H_max : float
        ``max |H|`` on the orbit (``nan`` if none).
    t, x, y, px, py : ndarray, shape (m,)
        The orbit (empty if none); ``t`` in the model's time units.
    method : str
        ``"bvp"``, ``"shoot"`` or ``"gmam"``.
    cumulants : str
        ``"all"`` or the truncation order.
    params : WKBParams
    info : dict
        Solver details: end distances, ``mu``, duration, iterations.
    """

    S: float
    S_over_dU: float  # noqa: N815
    exists: bool
    status: int
    message: str
    H_max: float  # noqa: N815
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    px: np.ndarray
    py: np.ndarray
    method: str
    cumulants: str
    params: WKBParams
    info: dict = field(default_factory=dict)

    @property
    def z(self) -> np.ndarray:
        """Orbit as one array, shape ``(4, m)``."""
        return np.array([self.x, self.y, self.px, self.py])

    def to_dict(self, orbit: bool = False) -> dict:
        """JSON-friendly dict (``orbit=True`` adds the orbit arrays as lists)."""
        d = {"S": self.S, "S_over_dU": self.S_over_dU, "delta_U": self.params.delta_U,
             "exists": self.exists, "status": self.status, "message": self.message,
             "H_max": self.H_max, "method": self.method, "cumulants": self.cumulants,
             "params": self.params.to_dict(),
             "info": {k: v for k, v in self.info.items() if np.isscalar(v)}}
        if orbit:
            d.update(t=self.t.tolist(), x=self.x.tolist(), y=self.y.tolist(),
                     px=self.px.tolist(), py=self.py.tolist())
        return d


def _failure(params, cumulants, status, method, info=None, detail="") -> ActionResult:
    e = np.empty(0)
    msg = MESSAGES[status] + (f" ({detail})" if detail else "")
    return ActionResult(math.nan, math.nan, False, status, msg, math.nan, e, e, e, e, e, method,
                        str(cumulants), params, dict(info or {}))


# ====================================================================== linearisation
@dataclass(frozen=True)
class _Saddle:
    """Linearisation of Hamilton's equations at a fixed point."""

    z0: np.ndarray          # (4,)
    lam: np.ndarray         # (4,) eigenvalues, real parts ascending
    V: np.ndarray           # (4, 4) real basis: columns [stable..., unstable...]
    C: np.ndarray           # (4, 4) inverse of V: coordinates a = C (z - z0)
    complex_pair: bool

    def coords(self, z):
        return self.C @ (np.asarray(z, dtype=float).reshape(4, -1) - self.z0[:, None])


def _linearise(ham: Hamiltonian, which: str) -> _Saddle:
    z0 = ham.fixed_point(which)
    A = ham.jac(z0)
    lam, vec = np.linalg.eig(A)
    order = np.argsort(lam.real)
    lam, vec = lam[order], vec[:, order]
    cols = []
    complex_pair = False
    for k in (0, 2):  # stable pair, unstable pair
        if abs(lam[k].imag) > 1e-12 * abs(lam[k]):
            v = vec[:, k]
            v = v / np.linalg.norm(v)
            cols += [v.real, v.imag]
            complex_pair = True
        else:
            cols += [vec[:, k].real, vec[:, k + 1].real]
    V = np.array(cols).T
    V = V / np.linalg.norm(V, axis=0)
    if which == "max":
        # Orient the slow stable direction (column 1) so that it points into the well (dx < 0).
        if V[0, 1] > 0:
            V[:, 1] = -V[:, 1]
    return _Saddle(z0, lam, V, np.linalg.inv(V), complex_pair)


def _length(params: WKBParams) -> float:
    return params.potential.x_max - params.potential.x_min


# ====================================================================== Gaussian orbit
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
    wb2 = -float(potential.d2U(potential.x_max))
    mu_s = alpha / 2 - math.sqrt(alpha**2 / 4 + wb2)  # stable rate of the reversed flow at x_max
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
    (``kappa_3/theta^2 = I l^2``) and ``q = 1``.
    """
    potential = Cubic() if potential is None else potential
    L = potential.x_max - potential.x_min
    wb2 = -float(potential.d2U(potential.x_max))
    mu_u = -alpha / 2 + math.sqrt(alpha**2 / 4 + wb2)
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


# ====================================================================== BVP method
_NB = 5  # state + action component


def _bvp_functions(ham: Hamiltonian, smin: _Saddle, smax: _Saddle, dl: float, dr: float):
    a = ham.alpha

    def fun(tau, Z, p):
        T, mu = p
        z = Z[:4]
        f = ham.rhs(z)
        g = ham.grad(z)
        F = f + mu * g
        A = z[2] * F[0] + z[3] * F[1]
        return T * np.vstack([F, A[None, :]])

    def fun_jac(tau, Z, p):
        T, mu = p
        z = Z[:4]
        m = z.shape[1]
        f = ham.rhs(z)
        g = ham.grad(z)
        hs = ham.hess(z)
        Df = np.array([hs[2], hs[3], -hs[0], -hs[1]])
        DF = Df + mu * hs
        F = f + mu * g
        dA = z[2] * DF[0] + z[3] * DF[1]
        dA[2] += F[0]
        dA[3] += F[1]
        dfdy = np.zeros((_NB, _NB, m))
        dfdy[:4, :4] = T * DF
        dfdy[4, :4] = T * dA
        Fp = np.vstack([F, (z[2] * F[0] + z[3] * F[1])[None, :]])
        Gp = np.vstack([g, (z[2] * g[0] + z[3] * g[1])[None, :]])
        dfdp = np.stack([Fp, T * Gp], axis=1)
        return dfdy, dfdp

    Cs = smin.C[0:2]      # stable coordinates at the well bottom: must vanish
    Cu = smin.C[2:4]      # unstable coordinates: |.| = dl
    Du = smax.C[2:4]      # unstable coordinates at the barrier top: must vanish
    Dss = smax.C[1]       # slow stable coordinate: = dr
    _ = a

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


def _tails(z_start, z_end, smin: _Saddle, smax: _Saddle) -> float:
    """``integral p.dq`` from the well bottom to ``z_start`` plus from ``z_end`` to the top."""
    dq0 = z_start[:2] - smin.z0[:2]
    dq1 = z_end[:2] - smax.z0[:2]
    return 0.5 * float(z_start[2:4] @ dq0) - 0.5 * float(z_end[2:4] @ dq1)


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
    L = _length(params)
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


# ====================================================================== shooting method
def _shoot_setup(ham: Hamiltonian, params: WKBParams, eps: float):
    smin, smax = _linearise(ham, "min"), _linearise(ham, "max")
    L = _length(params)
    lam = smax.lam.real
    kappa = lam[3] / abs(lam[1])  # fast unstable over slow stable
    Cmax = smax.C
    x_exit = params.potential.x_max + 0.5 * L
    ell = max(params.lam_over_theta, 1e-300)

    def f(t, w):
        z = w[:4]
        dz = ham.rhs(z)
        return np.concatenate([dz, [z[2] * dz[0] + z[3] * dz[1]]])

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

    def start(phi):
        z = smin.z0 + eps * L * (math.cos(phi) * smin.V[:, 2] + math.sin(phi) * smin.V[:, 3])
        for _ in range(3):  # put the start on H = 0 (moves it by O(eps^2))
            g = ham.grad(z)
            z = z - ham.H(z) * g / float(g @ g)
        return z

    return smin, smax, kappa, f, (closest, escaped, blown, turn), start


def _shoot_once(phi, setup, t_max, rtol, dense=False):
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
    L = _length(params)
    info = {"n_scan": n_scan, "eps": eps}
    if not smin.complex_pair:
        # A node at the well bottom (alpha >= 2 omega_0): the orbits of a circle of start
        # points all leave along the fast direction to double precision; use the BVP.
        info["shoot_note"] = "well bottom is a node (alpha >= 2 omega_0): shooting not applicable"
        return False, info
    w0 = params.potential.omega0
    if params.alpha < SHOOT_MIN_DAMPING * w0:
        # Weak damping: each orbit winds ~omega_0/alpha times round the well before it climbs
        # out, and a scan of 48 such orbits at rtol 1e-8 takes minutes (alpha = 0.02: > 100 s on
        # a 2-core CPU, memory growing with the dense output) and more below.
        info["shoot_note"] = (f"weak damping alpha/omega_0 = {params.alpha / w0:.3g} < "
                              f"{SHOOT_MIN_DAMPING:g}: shooting not attempted (each orbit winds "
                              "~omega_0/alpha times)")
        return False, info
    rate = min(abs(smin.lam[2].real), abs(smax.lam[1].real))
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
        dmin, _, hit, sol, _ = _shoot_once(phi, setup, t_max, rtol, dense=True)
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


# ====================================================================== checks and driver
def _check(params, ham, out) -> str:
    """Empty string if the orbit passes, else the reason."""
    z = out["z"]
    L = _length(params)
    if not np.isfinite(out["S"]) or out["S"] <= 0:
        return f"S = {out['S']!r} is not a positive barrier"
    if out["H_max"] > 1e-6 * ham.scale():
        return f"max|H| = {out['H_max']:.2e} too large"
    if np.linalg.norm(z[:, 0] - ham.fixed_point("min")) > 0.01 * L:
        return "orbit does not start at the well bottom"
    if np.linalg.norm(z[:, -1] - ham.fixed_point("max")) > 0.05 * L:
        return "orbit does not end at the barrier top"
    mu = out["info"].get("mu", 0.0)
    if abs(mu) > 1e-6:
        return f"unfolding parameter mu = {mu:.2e} is not ~0"
    return ""


def _result(params, cumulants, ham, out, method) -> ActionResult:
    why = _check(params, ham, out)
    if why:
        return _failure(params, cumulants, STATUS_CHECKS, method, out["info"], why)
    z = out["z"]
    S = float(out["S"])
    return ActionResult(S, S / params.delta_U, True, STATUS_OK, MESSAGES[STATUS_OK],
                        float(out["H_max"]), out["t"], z[0], z[1], z[2], z[3], method,
                        str(cumulants), params, out["info"])


def _homotopy_params(params: WKBParams, t: float) -> WKBParams:
    """Same shot share, ``lam/theta -> t lam/theta``: Gaussian at ``t -> 0``, target at 1."""
    if params.lam_over_theta == 0.0 or params.current == 0.0:
        return params
    return params.replace(lam_over_theta=params.lam_over_theta * t, current=params.current / t)


def action(params: WKBParams, *, cumulants="all", guess=None, method: str = "auto",
           delta: float = 1e-4, tol: float = 1e-8, max_nodes: int = 20000,
           gmam_nodes: int = 200) -> ActionResult:
    """WKB action of the escape for the given groups.

    Parameters
    ----------
    params : WKBParams
    cumulants : {"all", "3"} or int
        All cumulants of the shot noise, or the truncation after the ``N``-th.
    guess : ActionResult or (t, z) or None
        A nearby orbit (continuation): ``t`` shape (m,), ``z`` shape (4, m). Default: the
        Gaussian escape path.
    method : {"auto", "bvp", "shoot", "gmam"}
        ``"gmam"``: geometric minimum action method (:func:`gmam_action`).
        ``"bvp"``: solve_bvp, with continuation from the Gaussian limit if the first attempt
        fails. ``"shoot"``: shooting only (needs a focus at the well bottom,
        ``alpha < 2 omega_0``). ``"auto"``: solve_bvp from the guess; if that fails, shooting
        decides whether a connection exists (and its orbit seeds a final solve_bvp); if
        shooting cannot decide, continuation with solve_bvp.
    delta : float
        End distances of the BVP orbit from the fixed points, relative to ``x_max - x_min``
        (the tails beyond make the error ``O(delta^3)``).
    tol : float
        ``solve_bvp`` tolerance (relative residual of the collocation).
    max_nodes : int
    gmam_nodes : int
        ``"gmam"`` only: number of path segments ``N`` (even, >= 20).

    Returns
    -------
    ActionResult
        Never raises for a missing connection: ``exists=False``, ``S = nan`` and ``status``.
    """
    if method == "gmam":
        return gmam_action(params, cumulants=cumulants, guess=guess, n_nodes=gmam_nodes)
    ham = params.hamiltonian(cumulants)
    n = parse_cumulants(cumulants)
    label = "all" if n is None else str(n)
    if method not in ("auto", "bvp", "shoot"):
        raise ValueError(f"method must be 'auto', 'bvp', 'shoot' or 'gmam', got {method!r}")
    kw = {"delta": delta, "tol": tol, "max_nodes": max_nodes}

    def bvp_from(orbit):
        ok, out = _solve_bvp(params, ham, orbit, **kw)
        if ok and not _check(params, ham, out):
            return out
        return None

    if method != "shoot":
        g = _as_orbit(guess)
        if g is None:
            g = gaussian_orbit(params.potential, params.alpha, q=params.q)
        out = bvp_from(g)
        if out is not None:
            return _result(params, label, ham, out, "bvp")
        if method == "bvp":
            out = _bvp_continuation(params, label, **kw)
            if out is not None:
                return _result(params, label, ham, out, "bvp")
            return _failure(params, label, STATUS_BVP_FAILED, "bvp")
    out, info = _shoot(params, ham)
    if isinstance(out, dict):
        if method == "auto":
            polished = bvp_from((out["t"], out["z"]))
            if polished is not None:
                polished["info"]["shoot_S"] = out["S"]
                return _result(params, label, ham, polished, "bvp")
        return _result(params, label, ham, out, "shoot")
    if out is None:
        return _failure(params, label, STATUS_NO_CONNECTION, "shoot", info)
    if method == "auto":
        cont = _bvp_continuation(params, label, **kw)
        if cont is not None:
            return _result(params, label, ham, cont, "bvp")
        return _failure(params, label, STATUS_BVP_FAILED, "bvp", info)
    return _failure(params, label, STATUS_SHOOT_FAILED, "shoot", info,
                    info.get("shoot_note", ""))


#: ``max |H| / Hamiltonian.scale()`` allowed on a GMAM path (its ``H`` is a discretisation
#: residual, O(1/N^2): measured 2e-5 at N = 200 at the Fig. 2 point).
GMAM_H_TOL = 1e-2


def gmam_action(params: WKBParams, *, cumulants="all", guess=None, n_nodes: int = 200,
                tol: float = 1e-11) -> ActionResult:
    """The action by the geometric minimum action method (:mod:`escape.gmam`).

    Minimises the discretised geometric action with ``N/2`` and then ``N`` segments (the
    coarse path seeds the fine one) and Richardson-extrapolates the second-order error:
    ``S = S_N + (S_N - S_{N/2})/3``.

    Parameters
    ----------
    params : WKBParams
    cumulants : {"all", "3"} or int
    guess : ActionResult or (t, z) or (X, Y) or None
        Initial path: an orbit (``z`` shape (4, m), its ``x, y`` rows are used), a path ``(X,
        Y)`` of shape (m,) each, or ``None``: the Gaussian escape path (its force ``2 alpha y``
        may exceed the bound ``I`` of pure shot noise at ``s = -1``: the continued action of
        :meth:`escape.gmam.GMAMPath.segments` applies there), or where that fails the slow
        arc :func:`escape.gmam.initial_arc`.
    n_nodes : int
        ``N`` (even, >= 20).
    tol : float
        Relative change of ``S`` at which the minimisation stops.

    Returns
    -------
    ActionResult
        ``method="gmam"``; ``t, x, y, px, py`` at the interior nodes of the ``N`` path
        (``p_y`` from the inner Legendre problem, ``p_x`` from Hamilton's ``p_y'`` equation),
        ``H_max`` on them; ``info``: ``S_N``, ``S_N2`` (un-extrapolated), ``err_N`` (the
        estimated error of ``S_N``, ``|S_N - S_{N/2}|/3``), ``T`` (duration of the path),
        ``dt_max_interior`` (longest segment time away from the ends: a path that lingers at
        another fixed point is a chain of connections), ``outer``, ``stop``/``stop_coarse``
        (which stopping rule of :func:`escape.gmam.gmam_path` ended the ``N``/``N/2`` stage:
        ``"nodes"`` or ``"action"``), ``spread``/``spread_coarse`` (relative spread of ``S``
        over the last rounds), ``bound_segments`` (segments beyond the force cut, both stages;
        non-zero is a failure) and ``force_margin`` (smallest relative distance of the ``N``
        path's noise force to the bound), ``S_lower`` (only where ``bound_segments > 0``, with
        ``exists = False``: the extrapolated continued action, a lower bound of the local minimum
        of the true action near the path).
    """
    n = parse_cumulants(cumulants)
    label = "all" if n is None else str(n)
    if isinstance(n_nodes, bool) or int(n_nodes) != n_nodes or n_nodes < 20 or n_nodes % 2:
        raise ValueError(f"gmam_nodes must be an even integer >= 20, got {n_nodes!r}")
    ham = params.hamiltonian(cumulants)
    if guess is None:
        path = gaussian_orbit(params.potential, params.alpha, q=params.q)[1][:2]
    elif isinstance(guess, ActionResult):
        if not guess.exists:
            return _failure(params, label, STATUS_GMAM_FAILED, "gmam", detail="guess has no orbit")
        path = (guess.x, guess.y)
    else:
        a, b = (np.asarray(v, float) for v in guess)
        path = (b[0], b[1]) if b.ndim == 2 else (a, b)
    coarse = _gmam.gmam_path(ham, path, n_nodes=n_nodes // 2, tol=tol)
    info = {"n_nodes": int(n_nodes), "outer_coarse": coarse["outer"], "start": "guess"}
    if guess is None:
        info["start"] = "gaussian"
        # Should the Gaussian start fail (a path that runs backwards in time after the
        # minimisation), try slow arcs (f ~ U'(x)).
        for height in (0.05, 0.01):
            if coarse["ok"]:
                break
            coarse = _gmam.gmam_path(ham, _gmam.initial_arc(ham, height=height),
                                     n_nodes=n_nodes // 2, tol=tol)
            info["start"] = f"arc {height}"
    if not coarse["ok"]:
        return _failure(params, label, STATUS_GMAM_FAILED, "gmam", info,
                        f"N = {n_nodes // 2}: {coarse['why']}")
    fine = _gmam.gmam_path(ham, (coarse["X"], coarse["Y"]), n_nodes=n_nodes, tol=tol)
    if not fine["ok"] and "infeasible" in fine["why"]:
        # Interpolating the coarse path at turning points can make a segment run backwards.
        fine = _gmam.gmam_path(ham, coarse["start"], n_nodes=n_nodes, tol=tol)
        info["fine_from_start"] = True
    info["outer"] = fine["outer"]
    info.update(stop_coarse=coarse["stop"], stop=fine["stop"], spread_coarse=coarse["spread"],
                spread=fine["spread"])
    if not fine["ok"]:
        return _failure(params, label, STATUS_GMAM_FAILED, "gmam", info, f"N = {n_nodes}: {fine['why']}")
    S_N, S_N2 = float(fine["S"]), float(coarse["S"])
    S = S_N + (S_N - S_N2) / (2**_gmam.ORDER - 1)
    t, z = fine["path"].orbit()
    dt = fine["path"].segments()[0]
    k = max(2, n_nodes // 10)
    info.update(S_N=S_N, S_N2=S_N2, err_N=abs(S_N - S_N2) / (2**_gmam.ORDER - 1), T=float(np.sum(dt)),
                dt_max_interior=float(np.max(dt[k:-k])), r0=fine["r0"],
                bound_segments=fine["path"].bound_segments() + coarse["path"].bound_segments(),
                force_margin=fine["path"].force_margin())
    Hmax = float(np.max(np.abs(ham.H(z))))
    if info["bound_segments"]:
        # The minimiser of the continued action presses on the force bound (no pulses): it is
        # not a minimiser of the true action (see escape.gmam.GMAMPath.segments). Its action
        # is a lower bound: the continued L lies below the true one (infinite past the bound),
        # so no path near it has a smaller true action (up to the discretisation error).
        info["S_lower"] = S
        return _failure(params, label, STATUS_GMAM_FAILED, "gmam", info,
                        f"{info['bound_segments']} segments at the noise-force bound "
                        f"(within {_gmam.BOUND_EPS:g} of the end of the range of K'); the continued "
                        f"action, a lower bound, is S/DeltaU = {S / params.delta_U:.6f}")
    if not (S > 0 and math.isfinite(S)):
        return _failure(params, label, STATUS_CHECKS, "gmam", info, f"S = {S!r} is not a positive barrier")
    if Hmax > GMAM_H_TOL * ham.scale():
        return _failure(params, label, STATUS_CHECKS, "gmam", info,
                        f"max|H| = {Hmax:.2e} on the path, more than {GMAM_H_TOL} of the scale")
    return ActionResult(S, S / params.delta_U, True, STATUS_OK, MESSAGES[STATUS_OK], Hmax, t, z[0],
                        z[1], z[2], z[3], "gmam", label, params, info)


def _as_orbit(guess):
    if guess is None:
        return None
    if isinstance(guess, ActionResult):
        return (guess.t, guess.z) if guess.exists else None
    t, z = guess
    return np.asarray(t, float), np.asarray(z, float)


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
        if ok and not _check(p_try, h_try, out):
            cur, sv = (out["t"], out["z"]), s_try
            if sv >= 0.0:
                return out
            ds = min(ds * 1.5, 2.0)
        else:
            ds *= 0.5
            if ds < 1e-3:
                break
    return None


def _interpolate(p0: WKBParams, p1: WKBParams, w: float) -> WKBParams:
    """Groups between two parameter sets (same potential, alpha, sign), weight ``w`` on ``p1``."""
    return p1.replace(gauss_share=(1 - w) * p0.gauss_share + w * p1.gauss_share,
                      lam_over_theta=(1 - w) * p0.lam_over_theta + w * p1.lam_over_theta,
                      current=(1 - w) * p0.current + w * p1.current)


def action_scan(params_list, *, cumulants="all", max_substeps: int = 4, **kwargs) -> list[ActionResult]:
    """Actions along a sequence of nearby parameters (continuation).

    Each solve starts from the previous orbit. If that fails, the step is split (up to
    ``max_substeps`` halvings, parameters interpolated between the last good point and the
    target) before :func:`action` falls back to its own strategy; a failed point does not
    break the chain (the last good orbit is used for the next one).

    Parameters
    ----------
    params_list : sequence of WKBParams
        Same potential, ``alpha`` and sign along the sequence for the sub-steps to apply.
    cumulants : {"all", "3"} or int
    max_substeps : int
    **kwargs
        Passed to :func:`action`.

    Returns
    -------
    list of ActionResult, one per entry.
    """
    out = []
    last = None
    for p in params_list:
        r = None
        if last is not None:
            r = action(p, cumulants=cumulants, guess=last, method="bvp", **kwargs)
            same = (last.params.potential == p.potential and last.params.alpha == p.alpha
                    and last.params.sign == p.sign)
            if not r.exists and same and max_substeps > 0:
                r = _substeps(last, p, cumulants, max_substeps, kwargs)
        if r is None or not r.exists:
            r = action(p, cumulants=cumulants, guess=last, **kwargs)
        out.append(r)
        if r.exists:
            last = r
    return out


class ActionChain:
    """Actions along a scan of nearby parameters taken one at a time, in scan order.

    Each point is solved alone first (:func:`action`); where that finds no connection, the
    last orbit found with the same sign is continued to it (solve_bvp from that orbit, then
    :func:`action_scan`'s step halving). At ``s = -1`` (pure Poisson) the single-point solve
    fails from ``1/I = 100``, while continuation from ``1/I = 90`` reaches ``S/dU = 3.822``
    (docs/wkb_table.md); at
    120 both fail. Used by the sweep generator and the analysis along the Poisson scan.

    With ``end_at_failure``, a sign's branch ends at its first point without a connection
    (after the solve and the continuation both failed): later points of that sign are not
    solved (a failing continuation costs minutes) and come back without a connection, method
    ``"skipped"``. The analysis and the figures' theory curves use this, so that they end the
    third-cumulant ``s = -1`` branch (at ``1/I = 40.28``) the same way.
    """

    def __init__(self, cumulants="all", *, end_at_failure: bool = False):
        self.cumulants = cumulants
        self.end_at_failure = end_at_failure
        self.last: dict = {}  # sign -> the last ActionResult that exists
        self.ended: dict = {}  # sign -> the params of the first point without a connection

    def action(self, params: WKBParams) -> tuple[ActionResult, bool]:
        """``(result, continued)``: the action at ``params``, and whether continuation found it."""
        if self.end_at_failure and params.sign in self.ended:
            n = parse_cumulants(self.cumulants)
            return _failure(params, "all" if n is None else str(n), STATUS_NO_CONNECTION, "skipped",
                            detail="past the end of the branch"), False
        res = action(params, cumulants=self.cumulants)
        continued = False
        prev = self.last.get(params.sign)
        if not res.exists and prev is not None:
            # from the last orbit itself (not a fresh solve of its parameters, which fails where
            # that orbit was itself found by continuation, e.g. s = -1 past 1/I = 95), with
            # action_scan's step halving
            c = action(params, cumulants=self.cumulants, guess=prev, method="bvp")
            if not c.exists:
                c = _substeps(prev, params, self.cumulants, 4, {}) or c
            if c.exists:
                res, continued = c, True
        if res.exists:
            self.last[params.sign] = res
        elif prev is not None:
            self.ended.setdefault(params.sign, params)
        return res, continued


def _substeps(last: ActionResult, target: WKBParams, cumulants, depth: int, kwargs):
    """Halve the continuation step from ``last`` to ``target`` until solve_bvp follows."""
    w_done, w_step, cur = 0.0, 0.5, last
    n_fail = 0
    while w_done < 1.0:
        w = min(1.0, w_done + w_step)
        p = target if w == 1.0 else _interpolate(last.params, target, w)
        r = action(p, cumulants=cumulants, guess=cur, method="bvp", **kwargs)
        if r.exists:
            cur, w_done = r, w
            w_step = min(2.0 * w_step, 1.0 - w_done) if w_done < 1.0 else w_step
        else:
            n_fail += 1
            w_step *= 0.5
            if n_fail > 3 * depth:
                return None
    return cur
