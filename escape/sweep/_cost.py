"""The cost model of runs and sweeps: estimated mean escape times, particle-steps, wall times,
and the particle counts that the start-up rule allows.

Costs are estimates (for step budgets, GPU particle counts, ``escape sweep --cost`` and the
refusal of runs that cannot finish), not physics: the mean escape time is taken as Kramers'
prefactor times ``exp(S/theta)`` plus the start-up lag ``escape.timescales.transient_time``
(the relaxation in the well and the run from the barrier to ``x_exit``, which do not grow as
``exp(S/theta)``), and every particle runs at least the simulator's minimum time
(``escape.timescales.default_min_time``, a multiple of the same lag).

The start-up rule multiplies the work of a run with few escapes per particle: ``particles *
min_time`` can exceed ``events * T`` by orders of magnitude (``size_run``). Where it would
exceed it more than ``STARTUP_EXCESS_MAX`` times and cost more than ``NOTICE_SECONDS``, the
default particle count is lowered (``default_particles``) and an explicit one is refused
(``RunSize.refusal``, unless forced); the rule itself (DESIGN.md section 2) is never weakened.

This module imports neither the simulator nor Warp (the WKB solver only where an action is
needed and not given).
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Callable
from dataclasses import dataclass

from ..problem import Problem
from ..timescales import (
    DEFAULT_PARTICLES,
    TRANSIENT_FACTOR,
    default_min_time,
    kramers_prefactor,
    transient_time,
)
from ._spec import Sweep

#: Particle-steps per second assumed by ``check_feasible`` (the lanes kernel on a 2-core CPU,
#: one H100 or H200: docs/performance.md): optimistic, so that only runs that cannot finish
#: are refused.
THROUGHPUT = {"cpu": 4.5e8, "cuda": 3e11}
#: A run (a point, or a whole sweep) estimated to take longer than this (s) is refused unless
#: forced.
MAX_RUN_SECONDS = 86400.0


#: The start-up rule (``particles * min_time``) may exceed the work of the escape target
#: (``events * T``) by at most this factor before the particle count is lowered or refused.
STARTUP_EXCESS_MAX = 4.0
#: Seconds (estimated, ``size_run``) below which a run is never resized nor refused by the
#: start-up rule, and above which ``escape simulate`` and ``escape sweep`` print the estimate.
NOTICE_SECONDS = 10.0
#: The fewest particles a lowered default runs: a few lane groups of the CPU kernel; on a GPU
#: the lower bound of ``gpu_particles``.
MIN_PARTICLES = {"cpu": 64, "cuda": 1 << 14}
#: Particle-steps per second of one CPU core (the 2-core development machine, idle,
#: 2026-12-13, docs/performance.md "CPU": lanes kernel 4.53e8 on both cores; scalar kernel
#: 1.06e8, count float64 8.57e7, exact float32 9.37e7, exact float64 7.80e7), for the wall-time
#: estimate. The lanes kernel covers the count scheme in float32 of the Poisson law
#: (``escape.simulate.cpu_lanes_mode``); the other laws run the scalar kernel.
CPU_CORE_RATE = {"lanes": 2.27e8, ("count", "float32"): 5.3e7, ("count", "float64"): 4.3e7,
                 ("exact", "float32"): 4.7e7, ("exact", "float64"): 3.9e7}
#: Particle-steps per second of one H100 with at least ``CUDA_FULL`` particles (2026-12-21,
#: Poisson law, docs/performance.md; the other laws run up to 3x slower).
CUDA_RATE = {("count", "float32"): 3.44e11, ("count", "float64"): 1.43e11,
             ("exact", "float32"): 7.2e10, ("exact", "float64"): 4.2e10}
#: CPU threads of the rule's cost (``RunSize.excessive``): the 2-core reference machine, so that
#: a default particle count (and with it a seed's escape times) does not depend on the cores.
RULE_THREADS = 2
#: Particles an H100 runs at once (132 SMs x 4 blocks of 256 threads): fewer fill it in
#: proportion (measured: 1e4 particles 5e10 particle-steps/s, 1e5 2.6e11).
CUDA_FULL = 1.35e5


@functools.lru_cache(maxsize=256)
def wkb_action(problem: Problem) -> float | None:
    """All-cumulant WKB action ``S`` of a problem (energy units), or None where there is no
    connection (``escape.wkb.action``). Cached per problem (a run's checks and its simulation
    ask for the same one)."""
    from .. import wkb

    res = wkb.action(wkb.WKBParams.from_problem(problem), cumulants="all")
    return float(res.S) if res.exists else None


@functools.lru_cache(maxsize=64)
def _perturbation_J(potential, alpha: float) -> float:
    from ..wkb import perturbation_J

    return perturbation_J(potential, alpha)


def estimate_action(problem: Problem) -> float | None:
    """The action (energy units) for the cost estimate of one run, or None for ``2 alpha dU``.

    Gaussian noise: None (exact). Otherwise the first-order action in the third cumulant
    (``escape.wkb.perturbation_action``: one ODE solve per potential and damping, cached)
    where it moves the Gaussian action by at most 20 % (there within 0.1 % of the WKB action
    for the paper's cases: ``r = 0.3, I = 0.015``, ``S/dU`` 0.9713 against 0.9710); beyond,
    where first order is not enough (``r = 1, 1/I = 92``, ``s = -``: 1.44 against 2.6), the
    WKB action (``wkb_action``: seconds), or None where it has no connection.
    """
    if problem.ratio == 0.0:
        return None
    from .. import wkb

    try:
        params = wkb.WKBParams.from_problem(problem)
        s_pert = wkb.perturbation_action(params, _perturbation_J(problem.potential, problem.alpha))
    except (ValueError, ArithmeticError):
        return None
    s_gauss = 2.0 * problem.alpha * problem.delta_U
    if abs(s_pert / s_gauss - 1.0) <= 0.2:
        return float(s_pert)
    try:
        return wkb_action(problem)
    except (ValueError, ArithmeticError, RuntimeError):
        return None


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


def cpu_threads() -> int:
    """Threads a CPU run uses: the available cores, at most 16 (``escape.simulate`` splits the
    particles into that many chunks)."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - non-Linux
        n = os.cpu_count() or 1
    return max(1, min(n, 16))


def run_rate(problem: Problem, particles: int, kind: str, *, lanes: bool | None = None,
             threads: int | None = None) -> float:
    """Estimated particle-steps per second of a run (``CPU_CORE_RATE``, ``CUDA_RATE``).

    CPU: the rate of a core times the threads kept busy (``threads``, default ``cpu_threads()``;
    at most one per 16 particles in the lanes kernel, one per particle in the scalar one);
    ``lanes``: whether the lanes kernel runs (default: for the count scheme in float32 of the
    Poisson law). CUDA: one H100's rate, in proportion below ``CUDA_FULL`` particles.
    """
    key = (problem.scheme, problem.precision)
    if kind == "cuda":
        return CUDA_RATE[key] * min(1.0, particles / CUDA_FULL)
    if lanes is None:
        lanes = key == ("count", "float32") and problem.law == "poisson"
    threads = cpu_threads() if threads is None else threads
    if lanes:
        return CPU_CORE_RATE["lanes"] * min(threads, max(1.0, particles / 16.0))
    return CPU_CORE_RATE[key] * min(threads, particles)


def log10_T(problem: Problem, S: float | None = None) -> float:
    """``log10`` of ``estimate_T`` (finite where ``estimate_T`` overflows to ``inf``)."""
    if S is None:
        S = 2 * problem.alpha * problem.delta_U
    x = S / problem.theta
    if x <= 700.0:
        return math.log10(estimate_T(problem, S))
    return math.log10(kramers_prefactor(problem.potential, problem.alpha)) + x / math.log(10.0)


def _round_particles(want: float, kind: str, default: int) -> int:
    """The particle count of a lowered default: on CUDA the power of two nearest ``want``, on
    the CPU ``want`` rounded up to a multiple of 16 (a lane group); within ``MIN_PARTICLES``
    and ``default``."""
    if kind == "cuda":
        n = 2 ** round(math.log2(max(want, 1.0)))
    else:
        n = 16 * math.ceil(max(want, 1.0) / 16.0)
    return int(min(default, max(MIN_PARTICLES[kind], n)))


@dataclass(frozen=True, kw_only=True)
class RunSize:
    """The estimated size of one run (``size_run``): what it costs and what the start-up rule
    makes of its particle count. Fields: what the run asks for, then what is estimated of it,
    then the particle counts (their meanings at each field)."""

    #: The device kind, ``"cpu"`` or ``"cuda"``.
    kind: str
    problem: Problem
    #: The escape target.
    events: int
    #: The run's step budget (None: none).
    max_steps: int | None = None
    #: ``run_rate``'s ``lanes`` and ``threads`` for the CPU (None: its defaults).
    lanes: bool | None = None
    threads: int | None = None
    #: Estimated mean escape time (``estimate_T``; ``inf`` far beyond any run) and its log10
    #: (``log10_T``: finite where ``T`` overflows).
    T: float
    log10_T: float
    #: Time per particle of the start-up rule as the simulator applies it (the default rule
    #: relaxes to ``TRANSIENT_FACTOR * T / 2`` where ``T`` is short).
    min_time: float
    #: The count asked for (None: the device kind's default ``default``).
    requested: int | None
    default: int
    #: The count at which ``particles * min_time`` is about the target's work (``_round_particles``).
    fitted: int
    #: The count to run: ``requested``, or the default (lowered where the rule says so).
    particles: int

    @property
    def target_work(self) -> float:
        """``events * T`` (time units)."""
        return self.events * self.T

    def startup_work(self, particles: int | None = None) -> float:
        """``particles * min_time`` (time units)."""
        return (self.particles if particles is None else particles) * self.min_time

    def steps(self, particles: int | None = None) -> float:
        """Estimated particle-steps: ``max(target, start-up work) / dt``, capped by the budget."""
        st = max(self.target_work, self.startup_work(particles)) / self.problem.dt
        return min(st, float(self.max_steps)) if self.max_steps is not None else st

    def rate(self, particles: int | None = None) -> float:
        return run_rate(self.problem, self.particles if particles is None else particles, self.kind,
                        lanes=self.lanes, threads=self.threads)

    def seconds(self, particles: int | None = None) -> float:
        """Estimated wall time (s) on this device."""
        return self.steps(particles) / self.rate(particles)

    def excessive(self, particles: int | None = None) -> bool:
        """Whether the start-up rule would cost more than ``STARTUP_EXCESS_MAX`` times the
        target's work and more than ``NOTICE_SECONDS`` (on the CPU: with ``RULE_THREADS``
        threads, whatever this machine has)."""
        n = self.particles if particles is None else particles
        work = self.startup_work(n)
        if not work > STARTUP_EXCESS_MAX * self.target_work:
            return False
        st = work / self.problem.dt
        if self.max_steps is not None:
            st = min(st, float(self.max_steps))
        rate = run_rate(self.problem, n, self.kind, lanes=self.lanes, threads=RULE_THREADS)
        return st / rate > NOTICE_SECONDS

    @property
    def lowered(self) -> bool:
        return self.requested is None and self.particles < self.default

    def _numbers(self, n: int) -> str:
        return (f"{n} particles x min_time {self.min_time:.4g} = {self.startup_work(n):.3g} time units is "
                f"{self.startup_work(n) / self.target_work:.3g}x the {self.target_work:.3g} that the escape "
                f"target needs ({self.events} escapes x T~{self.T:.4g}, estimated)")

    def refusal(self, *, particles_opt: str = "--particles", min_time_opt: str | None = "--min-time",
                force_opt: str = "--force") -> str:
        """The one-line reason to refuse an explicit particle count that is ``excessive``."""
        shorter = (f", or a shorter start-up rule with {min_time_opt} (T is then biased high by about "
                   f"t_lag/min_time, t_lag ~ {transient_time(self.problem):.3g})") if min_time_opt else ""
        return (f"{self._numbers(self.particles)}: ~{self.seconds():.3g} s on {self.kind} instead of "
                f"~{self.seconds(self.fitted):.3g} s; use {particles_opt} {self.fitted} (or fewer){shorter}, "
                f"or {force_opt} to run it anyway")

    def lowered_note(self) -> str:
        """One line saying that (and why) the default count was lowered."""
        return (f"running {self.particles} particles instead of the default {self.default}: "
                f"{self._numbers(self.default)} (every particle runs min_time, the start-up rule)")

    def estimate_note(self) -> str:
        """One line with the estimated wall time."""
        secs = self.seconds()
        human = f" ({_duration(secs)})" if secs >= 60 else ""
        return (f"estimated wall time ~{secs:.3g} s{human} on {self.kind} "
                f"({self.steps():.3g} particle-steps at ~{self.rate():.2g}/s; T~{self.T:.4g} estimated, "
                f"{self.particles} particles)")

    def record(self) -> dict:
        """What ``info["particles_sizing"]`` of a result (and so the archive) keeps."""
        return {"rule": "start-up", "default": self.default, "particles": self.particles,
                "T_estimate": self.T, "min_time": self.min_time, "events": self.events,
                "excess_max": STARTUP_EXCESS_MAX}


def size_run(problem: Problem, events: int, particles: int | None, kind: str, *,
             min_time: float | None = None, S: float | None = None, max_steps: int | None = None,
             lanes: bool | None = None, threads: int | None = None, action: bool = True) -> RunSize:
    """Estimate one run and apply the start-up rule to its particle count.

    Parameters
    ----------
    problem, events : the run.
    particles : int or None
        The count asked for; None: the default of ``kind``, lowered (``_round_particles``)
        where it is ``RunSize.excessive``.
    kind : {"cpu", "cuda"}
    min_time : float, optional
        The simulator's ``min_time`` (default: ``default_min_time``, relaxed where ``T`` is
        short).
    S : float, optional
        Action; default ``estimate_action(problem)`` if ``action``, else ``2 alpha dU``.
    max_steps : int, optional
        The run's budget (caps the estimate).
    lanes, threads : see ``run_rate``.
    """
    default = DEFAULT_PARTICLES[kind]
    if S is None and action:
        S = estimate_action(problem)
    T = estimate_T(problem, S)
    if min_time is None:
        mt = min(default_min_time(problem), TRANSIENT_FACTOR * 0.5 * T)
    else:
        mt = float(min_time)
    fitted = _round_particles(events * T / mt, kind, default) if mt > 0 and math.isfinite(T) else default
    size = RunSize(kind=kind, problem=problem, events=int(events), particles=particles or default,
                   requested=particles, default=default, T=T, log10_T=log10_T(problem, S), min_time=mt,
                   fitted=fitted, max_steps=max_steps, lanes=lanes, threads=threads)
    if particles is None and fitted < default and size.excessive():
        size = RunSize(**{**size.__dict__, "particles": fitted})
    return size


def default_particles(problem: Problem, events: int, kind: str, *, min_time: float | None = None,
                      max_steps: int | None = None, lanes: bool | None = None) -> tuple[int, RunSize | None]:
    """The particle count of a run that gives none, and its ``RunSize`` where it was lowered.

    Costs nothing where the default count's start-up work alone is estimated below
    ``NOTICE_SECONDS`` (no action is computed then). The result depends on the problem, the
    escape target and the device kind only (not on this machine's cores: ``RULE_THREADS``).
    """
    n = DEFAULT_PARTICLES[kind]
    mt = default_min_time(problem) if min_time is None else float(min_time)
    st = n * mt / problem.dt
    if max_steps is not None:
        st = min(st, float(max_steps))
    if st / run_rate(problem, n, kind, lanes=lanes, threads=RULE_THREADS) <= NOTICE_SECONDS:
        return n, None
    size = size_run(problem, events, None, kind, min_time=min_time, max_steps=max_steps, lanes=lanes)
    return (size.particles, size) if size.lowered else (n, None)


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
                  default_particles: int | None = None, kind: str | None = None) -> dict:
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
        Particles of points that give none (default: the simulator's default of ``kind``),
        before the start-up rule lowers them (``size_run``).
    kind : {"cpu", "cuda"}, optional
        Where the points run (default: ``"cuda"`` if ``default_particles`` is the CUDA
        default, else ``"cpu"``).

    Returns
    -------
    dict
        ``{"points": {id: steps}, "groups": {group: steps}, "total": steps, "fallback_points":
        [id, ...]}``, the last the points whose group recorded a fallback action
        (``meta.S_grid_plus/minus_source = "fallback"``: where the WKB action was not found, the
        generator placed the grid with an over-estimate, ``escape.sweep._plans``), whose cost is
        then over-estimated too.
    """
    return _estimate(sweep, action, default_particles, kind)[0]


def _estimate(sweep: Sweep, action, default_particles, kind) -> tuple[dict, dict, dict]:
    """``estimate_cost``'s dict, and per point its ``RunSize`` and estimated wall time (s)."""
    cache: dict = {}
    fallback: set = set()  # (group, sign) whose recorded action is a generator's over-estimate
    if action is None:
        # The generators record the action they built each grid from (meta.S_grid_plus/minus).
        for gid, g in sweep.groups.items():
            for s, k in ((1, "S_grid_plus"), (-1, "S_grid_minus")):
                v = g.meta.get(k)
                if isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0:
                    cache[(gid, s)] = float(v)
                    if g.meta.get(f"{k}_source") == "fallback":
                        fallback.add((gid, s))
    action = action or wkb_action
    if kind is None:
        kind = "cuda" if default_particles == DEFAULT_PARTICLES["cuda"] else "cpu"
    default_particles = default_particles or DEFAULT_PARTICLES[kind]
    out: dict = {"points": {}, "groups": {}, "total": 0.0, "fallback_points": []}
    sizes: dict = {}
    seconds: dict = {}
    for p in sweep.points:
        key = (p.group, p.problem.sign) if p.group is not None else (p.id,)
        if key not in cache:
            cache[key] = action(p.problem)
        size = size_run(p.problem, p.events, p.particles, kind, S=cache[key], max_steps=p.max_steps,
                        action=False)
        n = p.particles or (size.particles if size.lowered else default_particles)
        steps = run_cost(p.problem, p.events, n, cache[key])
        out["points"][p.id] = steps
        out["groups"][p.group] = out["groups"].get(p.group, 0.0) + steps
        out["total"] += steps
        if key in fallback:
            out["fallback_points"].append(p.id)
        sizes[p.id] = size
        seconds[p.id] = steps / size.rate(n)
    return out, sizes, seconds


def check_sweep(sweep: Sweep, kind: str, *, force: bool = False,
                default_particles: int | None = None) -> list[str]:
    """Refuse a sweep that cannot finish or whose points pay the start-up rule many times over
    (``ValueError`` naming the point, unless ``force``); return the lines to print before it
    runs: the points whose default particle count is lowered, and the estimated wall time
    where it exceeds ``NOTICE_SECONDS``."""
    cost, sizes, seconds = _estimate(sweep, None, default_particles, kind)
    notes, lowered, secs = [], [], 0.0
    for pid, steps in cost["points"].items():
        size = sizes[pid]
        if size.requested is not None and size.excessive() and not force:
            raise ValueError(f"point {pid}: {size.refusal(particles_opt='particles =', min_time_opt=None)}")
        check_feasible(steps, kind, f"point {pid}", force=force, size=size)
        if size.lowered:
            lowered.append(f"{pid} ({size.particles})")
        secs += seconds[pid]
    check_feasible(cost["total"], kind, f"sweep {sweep.name} ({len(sweep)} points)", force=force)
    if lowered:
        notes.append(f"{len(lowered)} point(s) without a particle count run fewer than the default "
                     f"{DEFAULT_PARTICLES[kind]} (start-up rule: every particle runs min_time): "
                     f"{', '.join(lowered[:5])}{', ...' if len(lowered) > 5 else ''}")
    if secs > NOTICE_SECONDS:
        fb = cost["fallback_points"]
        fb_secs = sum(seconds[pid] for pid in fb)
        over = ""
        if fb and fb_secs > 0.1 * secs:
            groups = sorted({sweep.point(pid).group for pid in fb})
            over = (f"; ~{fb_secs:.3g} s of it from {len(fb)} point(s) of {', '.join(groups)}, whose grid "
                    "action is a fallback over-estimate (no WKB action found), so likely much less")
        notes.append(f"estimated wall time ~{secs:.3g} s on {kind} ({cost['total']:.3g} particle-steps, "
                     f"{len(sweep)} points){over}")
    return notes


def cost_lines(sweep: Sweep, kind: str = "cpu") -> list[str]:
    """``escape sweep --cost``: particle-steps and estimated seconds on ``kind`` per group and
    in all (the seconds at ``run_rate``: CPU cores of this machine, or one H100)."""
    cost, _, seconds = _estimate(sweep, None, None, kind)
    secs: dict = {}
    for p in sweep.points:
        secs[p.group] = secs.get(p.group, 0.0) + seconds[p.id]
    lines = [f"{gid or '(no group)':<24} {steps:.3e} particle-steps  ~{secs[gid]:.3g} s on {kind}"
             for gid, steps in cost["groups"].items()]
    lines.append(f"{'total':<24} {cost['total']:.3e} particle-steps ({len(sweep)} points)  "
                 f"~{sum(secs.values()):.3g} s on {kind}")
    return lines


def _duration(seconds: float) -> str:
    for unit, size in (("years", 3.15e7), ("days", 86400.0), ("hours", 3600.0), ("minutes", 60.0)):
        if seconds >= size:
            return f"{seconds / size:.3g} {unit}"
    return f"{seconds:.3g} s"


def check_feasible(steps: float, device_kind: str, what: str, *, force: bool = False,
                   size: RunSize | None = None) -> float:
    """Estimated seconds of a run of ``steps`` particle-steps on ``device_kind``.

    Parameters
    ----------
    steps : float
        Particle-steps (``run_cost``, ``estimate_cost``, ``RunSize.steps``).
    device_kind : {"cpu", "cuda"}
        Selects the throughput (``THROUGHPUT``).
    what : str
        Named in the error message.
    force : bool
        Never refuse.
    size : RunSize, optional
        The run's estimate: where no escape is expected within a day, the message says so with
        its estimated mean escape time.

    Raises
    ------
    ValueError
        Naming ``what`` and the estimate, when that exceeds ``MAX_RUN_SECONDS`` (one day) and
        not ``force``.
    """
    rate = THROUGHPUT[device_kind]
    secs = float(steps) / rate
    if force or secs <= MAX_RUN_SECONDS:
        return secs
    day_time = MAX_RUN_SECONDS * rate * (size.problem.dt if size is not None else 0.0)
    if size is not None and not size.T < day_time:
        # fewer than one escape expected in all the time a day simulates
        raise ValueError(f"{what}: no escape expected within a day on {device_kind}: the estimated mean "
                         f"escape time is ~10^{size.log10_T:.0f} time units (DeltaU/theta = "
                         f"{size.problem.delta_U / size.problem.theta:.4g}), and a day simulates "
                         f"~{day_time:.2g} time units (all particles together, at {rate:.2g} "
                         "particle-steps/s): not started (check theta; --force runs it anyway)")
    if not math.isfinite(secs):
        raise ValueError(f"{what}: no escape expected within any run on {device_kind} (an estimated mean "
                         "escape time beyond 1e300 time units): not started (check theta and the "
                         "escape count; --force runs it anyway)")
    raise ValueError(f"{what}: estimated {steps:.3g} particle-steps, ~{secs:.3g} s ({_duration(secs)}) on "
                     f"{device_kind} at {rate:.2g} particle-steps/s, more than a day: not started "
                     "(check theta and the escape count; --force runs it anyway)")
