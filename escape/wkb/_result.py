"""The outcome of an action solve (:class:`ActionResult`, its status table) and the checks an
orbit must pass."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ._params import WKBParams

#: Status codes of :class:`ActionResult` (as ``scipy.integrate.solve_bvp`` has its table).
MESSAGES = {
    0: "connection found",
    1: "no connection: no orbit of the unstable manifold of the well bottom reaches the barrier top",
    2: "solver failed: solve_bvp did not converge and shooting did not confirm a connection",
    3: "solver failed: the orbit found does not pass the checks (H, end points)",
    4: "solver failed: shooting bracketed a connection but could not refine it",
    5: "solver failed: the geometric minimum action method did not converge to a feasible path",
    6: "no connection found: orbits of the unstable manifold run into the pole of the law's "
       "generating function (exponential amplitudes: -s lam p_y/theta = 1), where they end",
}
(STATUS_OK, STATUS_NO_CONNECTION, STATUS_BVP_FAILED, STATUS_CHECKS, STATUS_SHOOT_FAILED,
 STATUS_GMAM_FAILED, STATUS_POLE) = range(7)

#: An orbit has reached the pole of ``K`` once ``p_y`` is within this fraction of
#: ``NoiseTerm.p_domain``'s finite end (measured from ``p_y = 0``).
POLE_MARGIN = 1e-3


def near_pole(ham, py) -> bool:
    """Whether momenta ``py`` reach the pole of the noise term (within :data:`POLE_MARGIN`)."""
    lo, hi = ham.noise.p_domain()
    py = np.asarray(py, dtype=float)
    if math.isfinite(lo) and np.any(py <= lo * (1.0 - POLE_MARGIN)):
        return True
    return bool(math.isfinite(hi) and np.any(py >= hi * (1.0 - POLE_MARGIN)))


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

    @classmethod
    def failure(cls, params: WKBParams, cumulants, status: int, method: str, info: dict | None = None,
                detail: str = "") -> ActionResult:
        """No connection (``status`` a key of :data:`MESSAGES` other than 0): ``S = nan``, no orbit;
        ``detail`` is appended to the message."""
        e = np.empty(0)
        msg = MESSAGES[status] + (f" ({detail})" if detail else "")
        return cls(math.nan, math.nan, False, status, msg, math.nan, e, e, e, e, e, method,
                   str(cumulants), params, dict(info or {}))



def check_orbit(params, ham, out) -> str:
    """Empty string if the orbit passes, else the reason."""
    z = out["z"]
    L = params.length
    if near_pole(ham, z[3]):
        return "the orbit reaches the pole of K"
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


def result_from(params, cumulants, ham, out, method) -> ActionResult:
    why = check_orbit(params, ham, out)
    if why:
        return ActionResult.failure(params, cumulants, STATUS_CHECKS, method, out["info"], why)
    z = out["z"]
    S = float(out["S"])
    return ActionResult(S, S / params.delta_U, True, STATUS_OK, MESSAGES[STATUS_OK],
                        float(out["H_max"]), out["t"], z[0], z[1], z[2], z[3], method,
                        str(cumulants), params, out["info"])

