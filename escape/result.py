"""The outcome of one simulation run (``escape.simulate``), also what ``escape.archive`` reads back."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._status import Status
from .problem import Problem

__all__ = ["SimulationResult"]


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Escape statistics of one run.

    Attributes
    ----------
    problem : Problem
        What was simulated.
    escape_times : ndarray of float64, shape (events,)
        Every completed first-passage time from ``(x_min, 0)`` to ``x_exit`` (time units),
        in a deterministic order (sorted by particle, then by time).
    mean_time, stderr : float
        Censoring-aware maximum-likelihood mean escape time
        ``total simulated time / events`` and its standard error ``mean_time / sqrt(events)``.
    naive_mean : float
        Plain mean of the completed times (biased low under censoring; for comparison).
    events : int
        Number of escapes recorded.
    censored : int
        Particles still in flight when the run stopped.
    particle_steps : int
        Total integration steps over all particles (total simulated time = steps * dt).
    wall_s : float
        Wall-clock seconds of the run (launches and draining).
    device : str
        Warp device it ran on (``"cpu"``, ``"cuda:0"``, ...).
    seed : int
        Seed of the counter-based generator.
    particles : int
        Number of parallel particles.
    status : Status
        ``Status.COMPLETE`` (event target met, transient condition met), ``Status.BUDGET`` (step
        budget spent first) or ``Status.INTERRUPTED`` (Ctrl-C: the run so far); given as a
        member or its text (``"complete"``, as archives store it).
    info : dict
        Extra facts: steps per launch, launches, versions, ... (archived as attributes).
    """

    problem: Problem
    escape_times: np.ndarray
    mean_time: float
    stderr: float
    naive_mean: float
    events: int
    censored: int
    particle_steps: int
    wall_s: float
    device: str
    seed: int
    particles: int
    status: Status = Status.COMPLETE
    info: dict = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "status", Status(self.status))  # a text outside the enum is an error

    @property
    def total_time(self) -> float:
        """Total simulated time of all particles, ``particle_steps * dt``."""
        return self.particle_steps * self.problem.dt

    def summary(self) -> dict:
        """JSON-friendly summary (what ``escape simulate --json`` prints)."""
        return {
            "mean_time": self.mean_time,
            "stderr": self.stderr,
            "naive_mean": self.naive_mean,
            "events": self.events,
            "censored": self.censored,
            "particle_steps": self.particle_steps,
            "wall_s": self.wall_s,
            "device": self.device,
            "seed": self.seed,
            "particles": self.particles,
            "status": self.status,
            "theta": self.problem.theta,
            "delta_U_over_theta": self.problem.delta_U / self.problem.theta,
        }
