"""WKB action of the escape: the heteroclinic orbit of the 4-D Hamiltonian system.

The Hamiltonian, Hamilton's equations, their Jacobian and the Lagrangian ``p . q'`` live in
:mod:`escape.hamiltonian`; the noise groups in :mod:`escape.laws`. This package finds the
connection from the well bottom ``(x_min, 0, 0, 0)`` (``t -> -inf``) to the barrier top
``(x_max, 0, 0, 0)`` (``t -> +inf``) and its action ``S = -integral p . dq > 0``, the barrier
in ``T = Z exp(S/theta)`` (Gaussian limit: ``S = 2 alpha DeltaU``).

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

A third, ``"gmam"`` (:func:`gmam_action`, the path minimisation in ``_gmam``), minimises the
geometric action over paths in the ``(x, y)`` plane (no shooting, no BVP, no continuation);
its discretisation error is second order in the number of nodes and is Richardson-extrapolated.

The first two add the quadratic tails ``+-(1/2) p . (q - q_fixed)`` beyond their end points, so the
error of ``S`` is third order in the end distances.

Sign conventions and the paper's misprints are listed in :mod:`escape.hamiltonian` and
``docs/wkb.md``.

Modules (private; the public names are re-exported here): ``_params`` (:class:`WKBParams`),
``_result`` (:class:`ActionResult`, :data:`MESSAGES`, the orbit checks), ``_linear`` (the
fixed points' eigen-subspaces), ``_orbits`` (the Gaussian escape path), ``_bvp``, ``_shoot``
and ``_gmam`` (the three methods), ``_action`` (:func:`action`, :func:`gmam_action`) and
``_continuation`` (:func:`action_scan`, :class:`ActionChain`, :func:`along`,
:func:`continue_by_halving`).
"""

from ._action import GMAM_H_TOL, action, gmam_action, gmam_levels
from ._continuation import ActionChain, action_scan, along, continue_by_halving
from ._gmam import (
    BOUND_EPS,
    ORDER,
    S_ROUNDS,
    S_TOL,
    GMAMPath,
    continued_lagrangian,
    gmam_path,
    initial_arc,
    linear_flow,
    quadratic_cap,
)
from ._orbits import gaussian_orbit, perturbation_action, perturbation_J
from ._params import SHOOT_MIN_DAMPING, WKB_MIN_DAMPING, WKBParams
from ._result import (
    MESSAGES,
    STATUS_BVP_FAILED,
    STATUS_CHECKS,
    STATUS_GMAM_FAILED,
    STATUS_NO_CONNECTION,
    STATUS_OK,
    STATUS_POLE,
    STATUS_SHOOT_FAILED,
    ActionResult,
)

__all__ = [
    "WKBParams",
    "ActionResult",
    "MESSAGES",
    "STATUS_OK",
    "STATUS_NO_CONNECTION",
    "STATUS_BVP_FAILED",
    "STATUS_CHECKS",
    "STATUS_SHOOT_FAILED",
    "STATUS_GMAM_FAILED",
    "STATUS_POLE",
    "SHOOT_MIN_DAMPING",
    "WKB_MIN_DAMPING",
    "GMAM_H_TOL",
    "action",
    "gmam_action",
    "gmam_levels",
    "action_scan",
    "ActionChain",
    "along",
    "continue_by_halving",
    "gaussian_orbit",
    "perturbation_J",
    "perturbation_action",
    "GMAMPath",
    "gmam_path",
    "linear_flow",
    "initial_arc",
    "quadratic_cap",
    "continued_lagrangian",
    "ORDER",
    "BOUND_EPS",
    "S_TOL",
    "S_ROUNDS",
]
