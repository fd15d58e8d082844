"""The cost model of sweeps: estimated mean escape times, particle-steps and run durations.

Costs are estimates (for step budgets, GPU particle counts, ``escape sweep --cost`` and the
refusal of runs that cannot finish), not physics: the mean escape time is taken as Kramers'
prefactor times ``exp(S/theta)`` plus the start-up lag ``escape.timescales.transient_time``
(the relaxation in the well and the run from the barrier to ``x_exit``, which do not grow as
``exp(S/theta)``), and every particle runs at least the simulator's minimum time
(``escape.timescales.default_min_time``, a multiple of the same lag).

This module imports neither the simulator nor Warp (the WKB solver only where no action is
given).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from ..problem import Problem
from ..timescales import DEFAULT_PARTICLES, default_min_time, kramers_prefactor, transient_time
from ._spec import Sweep

#: Particle-steps per second assumed by ``check_feasible`` (the lanes kernel on a 2-core CPU,
#: one H100 or H200: docs/performance.md): optimistic, so that only runs that cannot finish
#: are refused.
THROUGHPUT = {"cpu": 4.5e8, "cuda": 3e11}
#: A run (a point, or a whole sweep) estimated to take longer than this (s) is refused unless
#: forced.
MAX_RUN_SECONDS = 86400.0


def wkb_action(problem: Problem) -> float | None:
    """All-cumulant WKB action ``S`` of a problem (energy units), or None where there is no
    connection (``escape.wkb.action``)."""
    from .. import wkb

    res = wkb.action(wkb.WKBParams.from_problem(problem), cumulants="all")
    return float(res.S) if res.exists else None


def estimate_T(problem: Problem, S: float | None = None) -> float:
    """Rough mean escape time ``Z_Kramers exp(S/theta) + t_lag`` (time units).

    ``Z_Kramers`` is ``escape.timescales.kramers_prefactor``, ``t_lag`` the start-up lag
    ``escape.timescales.transient_time``.

    Parameters
    ----------
    problem : Problem
    S : float, optional
        Action (energy units); default ``2 alpha dU`` (the Gaussian action).

    Returns
    -------
    float
        ``inf`` where ``S/theta > 700`` (far beyond any feasible run).
    """
    if S is None:
        S = 2 * problem.alpha * problem.delta_U
    x = S / problem.theta
    if x > 700.0:  # exp overflows: far beyond any feasible run
        return math.inf
    return kramers_prefactor(problem.potential, problem.alpha) * math.exp(x) + transient_time(problem)


def run_cost(problem: Problem, events: int, particles: int, S: float | None = None) -> float:
    """Estimated particle-steps of one run: ``max(events T_est, particles min_time) / dt``.

    ``T_est = estimate_T(problem, S)``; ``min_time`` is the simulator's start-up-transient rule
    (every particle runs at least that long, ``escape.timescales.default_min_time``).
    """
    return max(events * estimate_T(problem, S), particles * default_min_time(problem)) / problem.dt


def gpu_particles(problem: Problem, events: int, S: float | None = None, *, min_log2: int = 14,
                  max_log2: int = 20) -> int:
    """Particle count of a GPU run: the power of two nearest to ``events T_est / min_time``
    within ``[2^min_log2, 2^max_log2]``.

    So sized, the start-up-transient rule (``particles * min_time``) does not multiply the work
    of the escape target (``events * T_est``), while a GPU stays full.
    """
    want = events * estimate_T(problem, S) / default_min_time(problem)
    return int(2 ** min(max_log2, max(min_log2, round(math.log2(max(want, 1.0))))))


def estimate_cost(sweep: Sweep, *, action: Callable[[Problem], float | None] | None = None,
                  default_particles: int | None = None) -> dict:
    """Estimated particle-steps per point (``run_cost``), per group and in all.

    Parameters
    ----------
    sweep : Sweep
    action : callable, optional
        ``problem -> S``. Default: the action a generator recorded in the group's
        ``meta.S_grid_plus``/``S_grid_minus``, else the WKB action where it exists, else
        ``2 alpha dU``. Along a constrained scan ``S`` is the same for every point: it is
        computed once per group and sign.
    default_particles : int, optional
        Particles of points that give none (default: the simulator's CPU default).

    Returns
    -------
    dict
        ``{"points": {id: steps}, "groups": {group: steps}, "total": steps}``.
    """
    cache: dict = {}
    if action is None:
        # The generators record the action they built each grid from (meta.S_grid_plus/minus).
        for gid, g in sweep.groups.items():
            for s, k in ((1, "S_grid_plus"), (-1, "S_grid_minus")):
                v = g.meta.get(k)
                if isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0:
                    cache[(gid, s)] = float(v)
    action = action or wkb_action
    default_particles = default_particles or DEFAULT_PARTICLES["cpu"]
    out: dict = {"points": {}, "groups": {}, "total": 0.0}
    for p in sweep.points:
        key = (p.group, p.problem.sign) if p.group is not None else (p.id,)
        if key not in cache:
            cache[key] = action(p.problem)
        steps = run_cost(p.problem, p.events, p.particles or default_particles, cache[key])
        out["points"][p.id] = steps
        out["groups"][p.group] = out["groups"].get(p.group, 0.0) + steps
        out["total"] += steps
    return out


def _duration(seconds: float) -> str:
    for unit, size in (("years", 3.15e7), ("days", 86400.0), ("hours", 3600.0), ("minutes", 60.0)):
        if seconds >= size:
            return f"{seconds / size:.3g} {unit}"
    return f"{seconds:.3g} s"


def check_feasible(steps: float, device_kind: str, what: str, *, force: bool = False) -> float:
    """Estimated seconds of a run of ``steps`` particle-steps on ``device_kind``.

    Parameters
    ----------
    steps : float
        Particle-steps (``run_cost``, ``estimate_cost``).
    device_kind : {"cpu", "cuda"}
        Selects the throughput (``THROUGHPUT``).
    what : str
        Named in the error message.
    force : bool
        Never refuse.

    Raises
    ------
    ValueError
        Naming ``what`` and the estimate, when that exceeds ``MAX_RUN_SECONDS`` (one day) and
        not ``force``.
    """
    secs = float(steps) / THROUGHPUT[device_kind]
    if not force and not secs <= MAX_RUN_SECONDS:
        raise ValueError(f"{what}: estimated {steps:.3g} particle-steps, ~{_duration(secs)} on {device_kind} "
                         f"at {THROUGHPUT[device_kind]:.2g} particle-steps/s, more than a day: not started "
                         "(check theta and the escape count; --force runs it anyway)")
    return secs
