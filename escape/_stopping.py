"""The stopping rule of a simulation run, and what Ctrl-C does to it.

``run_to_target`` launches an ``escape.simulate.EscapeSimulation`` until the escape target is
met and every particle has run ``min_steps`` (the start-up-transient rule), or until the
particle-step budget is spent, or until SIGINT (Ctrl-C) arrives.

Ctrl-C
------
While ``run_to_target`` runs in the main thread (and nothing else has replaced Python's own
SIGINT handler), the first SIGINT only sets a flag: the loop stops at the end of the launch in
progress, with every escape of the finished launches drained and every particle's clock
consistent with them (no particle parked past ``x_exit`` with its time counted but its escape
not recorded), and ``escape.simulate.simulate`` raises ``SimulationInterrupted`` holding the
result so far (status ``"interrupted"``). Its censored time counts, so ``T = total time /
escapes`` stays the censoring-aware estimate; the particles have run less than ``min_time``,
so the start-up bias (about ``t_lag / L`` for runs of length ``L`` per particle) is larger
than a complete run's. A second SIGINT raises ``KeyboardInterrupt`` at once (nothing kept).
``SimulationInterrupted`` is a ``KeyboardInterrupt``: code that catches Ctrl-C (a sweep keeps
its finished points and reruns this one on ``--resume``) behaves as before.
"""

from __future__ import annotations

import contextlib
import math
import signal
import threading
from dataclasses import dataclass

import numpy as np

from ._status import Status
from .timescales import TRANSIENT_FACTOR

__all__ = ["SimulationInterrupted", "StopRule", "deferred_sigint", "run_to_target", "Run"]


class SimulationInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped ``simulate``; ``result`` is the run up to the last finished launch
    (``status = "interrupted"``), which ``escape.archive.append_run`` can archive."""

    def __init__(self, result):
        super().__init__(f"simulation interrupted after {result.events} escapes")
        self.result = result

    def __reduce__(self):  # picklable (process-pool workers send their exceptions back)
        return (type(self), (self.result,))


class _Flag:
    hit = False


@contextlib.contextmanager
def deferred_sigint():
    """Within: the first SIGINT sets ``flag.hit`` (yielded) instead of raising; a second raises
    ``KeyboardInterrupt``. Outside the main thread, or where SIGINT has a handler other than
    Python's default, nothing changes (``flag.hit`` stays False)."""
    flag = _Flag()
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        yield flag
        return

    def handler(signum, frame):
        if flag.hit:
            raise KeyboardInterrupt
        flag.hit = True

    old = signal.signal(signal.SIGINT, handler)
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, old)


@dataclass
class Run:
    """What the stopping-rule loop leaves for the result builder."""

    pids: np.ndarray  # int32 (escapes,): the particle of each escape, in drain order
    steps: np.ndarray  # int64 (escapes,): steps from its restart to its crossing
    events: int
    particle_steps: int  # total over all particles
    status: Status  # COMPLETE, BUDGET or INTERRUPTED
    min_steps: int  # the start-up-transient rule's steps per particle, as finally applied
    censored: int  # particles in flight at the end
    step_counts: np.ndarray  # int64 (particles,): steps each particle ran


def run_to_target(sim, *, events: int, max_steps: int | None, min_steps: int, relax: bool, bar=None) -> Run:
    """Launch until ``events`` escapes are recorded and every particle has run ``min_steps``
    steps (status ``"complete"``), until ``max_steps`` particle-steps are spent (``"budget"``),
    or until Ctrl-C (``"interrupted"``, at the end of the launch in progress: module
    docstring); the schedule of launches is a ``StopRule``'s, as in a batch (``escape.batch``).
    ``relax``: ``min_steps`` is the default rule, which may relax where ``T`` is short
    (``StopRule``). ``bar``: a tqdm bar to update, or None."""
    dt = sim.problem.dt
    rule = StopRule(events=events, max_steps=max_steps, min_steps=min_steps, relax=relax,
                    particles=sim.particles, steps_per_launch=sim.steps_per_launch, dt=dt)
    all_pids: list[np.ndarray] = []
    all_steps: list[np.ndarray] = []
    status = None
    with deferred_sigint() as sigint:
        while True:
            counts = sim.step_counts()
            n = rule.next_steps(int(counts.sum()), int(counts.min()))
            if n is None:
                status = rule.status
                break
            if sigint.hit:
                status = Status.INTERRUPTED
                break
            got = sim.step(n)
            pids, steps = sim.drain()
            all_pids.append(pids)
            all_steps.append(steps)
            rule.add_events(got)
            if bar is not None:
                bar.update(min(got, max(0, events - bar.n)))
                t_est = (rule.particle_steps + sim.particles * n) * dt / max(rule.n_events, 1)
                bar.set_postfix_str(f"T~{t_est:.4g}" + ("" if rule.n_events < events else " (min_time)"),
                                    refresh=False)
    return Run(
        pids=np.concatenate(all_pids) if all_pids else np.zeros(0, np.int32),
        steps=np.concatenate(all_steps) if all_steps else np.zeros(0, np.int64),
        events=rule.n_events, particle_steps=rule.particle_steps, status=status, min_steps=rule.min_steps,
        censored=sim.in_flight(), step_counts=sim.step_counts(),
    )


class StopRule:
    """The stopping state of one run.

    Parameters
    ----------
    events : int
        Escape target.
    max_steps : int or None
        Particle-step budget (all particles together); None: unlimited.
    min_steps : int
        Steps every particle must run (the start-up-transient rule).
    relax : bool
        ``min_steps`` is the default rule and may relax where ``T`` is short (module docstring).
    particles : int
    steps_per_launch : int
    dt : float

    Use: ``n = rule.next_steps(particle_steps, min_run)`` with the run's particle-steps so far
    and the fewest steps any particle has run; ``None`` means the run is done (``status`` says
    how), else launch ``n`` steps and report the escapes with ``rule.add_events(got)``.
    """

    def __init__(self, *, events: int, max_steps: int | None, min_steps: int, relax: bool, particles: int,
                 steps_per_launch: int, dt: float):
        self.events = int(events)
        self.max_steps = max_steps
        self.min_steps = int(min_steps)
        self.relax = bool(relax)
        self.particles = int(particles)
        self.steps_per_launch = int(steps_per_launch)
        self.dt = float(dt)
        self.n_events = 0
        self.particle_steps = 0
        self.status: Status | None = None  # COMPLETE or BUDGET once done

    @property
    def done(self) -> bool:
        return self.status is not None

    def next_steps(self, particle_steps: int, min_run: int) -> int | None:
        """Steps of the next launch (>= 1), or None when the run is done (``status`` set)."""
        if self.status is not None:
            return None
        self.particle_steps = particle_steps = int(particle_steps)
        min_run = int(min_run)
        n_events, events = self.n_events, self.events
        if self.relax and n_events >= events:
            t_hat = particle_steps * self.dt / n_events
            relaxed = int(math.ceil(TRANSIENT_FACTOR * 0.5 * t_hat / self.dt))
            self.min_steps = min(self.min_steps, max(relaxed, 1))
        if n_events >= events and min_run >= self.min_steps:
            self.status = Status.COMPLETE
            return None
        if self.max_steps is not None and particle_steps >= self.max_steps:
            self.status = Status.BUDGET
            return None
        n = self.steps_per_launch
        if n_events >= events:
            n = min(n, self.min_steps - min_run)
        if self.max_steps is not None:
            n = min(n, -(-(self.max_steps - particle_steps) // self.particles))
        return max(int(n), 1)

    def add_events(self, got: int) -> None:
        """Escapes recorded by the last launch."""
        self.n_events += int(got)
