"""The stopping rule of a run, as a per-run state object: how many steps the next launch takes,
and when the run is done.

``escape.simulate._run_to_target`` (one run alone) and ``escape.batch`` (many runs advanced by
the same launches) both drive their launches through a ``StopRule``, so that a run's launch
schedule, and with it every escape time, is the same whether it ran alone or in a batch.

The rule (``simulate``'s docstring): launch until ``events`` escapes are recorded and every
particle has run at least ``min_steps`` steps (status ``"complete"``), or until ``max_steps``
particle-steps are spent (``"budget"``). With ``relax`` (the default start-up rule), once the
target is met ``min_steps`` is lowered to ``TRANSIENT_FACTOR * T_hat / 2`` where that is
smaller: the bias of ``T_hat`` is ``c / L`` with ``c = (mu^2 - sigma^2) / (2 mu) <= mu / 2`` for
any interval law, so where ``T`` is shorter than twice the lag that length per particle bounds
it as well (and a run of tiny ``T`` does not record millions of escapes per particle to reach
``min_time``).
"""

from __future__ import annotations

import math

from .timescales import TRANSIENT_FACTOR

__all__ = ["StopRule"]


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
        self.status: str | None = None  # "complete" or "budget" once done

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
            self.status = "complete"
            return None
        if self.max_steps is not None and particle_steps >= self.max_steps:
            self.status = "budget"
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
