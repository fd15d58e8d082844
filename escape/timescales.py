"""Time scales of the escape problem, in one light module (no Warp, no SciPy).

Used by the simulator (start-up rule), the sweep generator and cost model, and the CLI's
feasibility check, so that writing or validating a spec imports nothing heavy.

- ``barrier_rate``: ``lambda_+ = sqrt(alpha^2/4 + w_b^2) - alpha/2``, the unstable growth rate
  at the barrier top (Kramers' moderate-damping factor).
- ``well_decay_rate``: ``gamma_slow = alpha/2 - Re sqrt(alpha^2/4 - w_0^2)``, the slowest
  linear relaxation (amplitude) in the well.
- ``kramers_prefactor``: ``Z = (2 pi / w_0)(w_b / lambda_+)`` of ``T = Z exp(DeltaU/kT)``.
- ``transient_time``: a generous estimate of the start-up lag of the escape hazard, and
  ``default_min_time`` = ``TRANSIENT_FACTOR`` of it, the simulator's minimum run per particle.
- ``DEFAULT_PARTICLES``: the simulator's default particle count per device type.

Times are in model time units.
"""

from __future__ import annotations

import math

__all__ = ["barrier_rate", "well_decay_rate", "kramers_prefactor", "transient_time", "default_min_time",
           "TRANSIENT_FACTOR", "DEFAULT_PARTICLES"]

#: ``min_time = TRANSIENT_FACTOR * transient_time(problem)`` by default: the renewal estimator's
#: bias ``c / min_time`` (``c`` the lag, measured 18.8 for the paper's cubic) stays below 0.1 %
#: (docs/results.md, "Start-up transient").
TRANSIENT_FACTOR = 1000.0
#: Default number of particles per device type.
DEFAULT_PARTICLES = {"cpu": 1024, "cuda": 1 << 20}


def barrier_rate(potential, alpha: float) -> float:
    """``lambda_+ = sqrt(alpha^2/4 + w_b^2) - alpha/2`` (1/time)."""
    wb = potential.omega_b
    return math.sqrt(alpha * alpha / 4.0 + wb * wb) - alpha / 2.0


def well_decay_rate(potential, alpha: float) -> float:
    """``gamma_slow = alpha/2 - Re sqrt(alpha^2/4 - w_0^2)`` (1/time; ``alpha/2`` for a focus)."""
    w0 = potential.omega0
    disc = alpha * alpha / 4.0 - w0 * w0
    return alpha / 2.0 - (math.sqrt(disc) if disc > 0.0 else 0.0)


def kramers_prefactor(potential, alpha: float) -> float:
    """``Z`` of Kramers' moderate-damping rate: ``T = (2 pi / w0) (w_b / lambda_+) exp(dU/kT)``.

    Used to estimate costs (about 32 for the paper's cubic at ``alpha = 0.5``).
    """
    return 2.0 * math.pi / potential.omega0 * potential.omega_b / barrier_rate(potential, alpha)


def transient_time(problem) -> float:
    """Generous estimate of the start-up lag ``t_lag`` of the escape hazard (time units).

    ``3 / gamma_slow + 3 / lambda_plus``: three e-foldings of the slowest linear relaxation in
    the well plus three e-foldings of the unstable growth at the barrier for the run from the
    barrier to ``x_exit``. Paper's cubic, ``alpha = 0.5``: 12 + 15.4 = 27 (the lag measured from
    escape-time distributions: 18.8 +- 1.0, docs/results.md).
    """
    a = problem.alpha
    return 3.0 / well_decay_rate(problem.potential, a) + 3.0 / barrier_rate(problem.potential, a)


def default_min_time(problem) -> float:
    """Default minimum run time per particle: ``TRANSIENT_FACTOR * transient_time(problem)``."""
    return TRANSIENT_FACTOR * transient_time(problem)
