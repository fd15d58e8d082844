"""The switching mode: a washboard whose tilt ramps in time, each particle run until its first escape.

A junction's switching-current histogram is measured by ramping the bias from below the
switching region and recording, for each ramp, the bias at which the junction switches to the
running state. In the package's dimensionless washboard units (``U = sin x - s x``, time in
``1/omega_p0``; ``escape.junction`` maps a junction's amperes per second to this):

- the tilt is ``s(t) = s0 + r t`` with ``s0 = problem.potential.tilt`` (the ramp's start) and
  the rate ``r = ds/dt >= 0``; ``r = 0`` is a bias pulse of fixed height (``pulse``);
- each particle starts at rest at the well bottom of ``s0``, ``(x_min(s0), 0)``, at ``t = 0``
  (the ramp's start; the particle's step index is its time in steps), and runs until its
  first crossing of ``x_exit`` (``problem.x_exit``, by default ``x_max + (x_max - x_min)`` of
  ``s0``). The barrier top ``arccos s`` moves towards the well as the tilt rises, so an
  ``x_exit`` past the barrier of ``s0`` stays past the barrier of every later tilt: the exit
  is a fixed point, and the switching time is the end of the step in which the particle first
  reached it (``t = k dt`` for the step index ``k`` at the crossing), its switching tilt
  ``s0 + r k dt``;
- there is no renewal: a particle that has switched stops (on the CPU it costs nothing more;
  on a GPU its thread idles until its warp's other threads finish the launch);
- the ramp ends after ``steps`` steps (``t_end = steps dt``, from ``tilt_end`` or ``t_end``);
  particles that have not switched by then are censored (counted, no time).

The kernels (``kernels.potentials.KIND_WASHBOARD_RAMP``) evaluate the tilt from the integer
step index at both stages of every Heun step (and at every sub-step of the 'exact' scheme), so
a run is the same whatever its launch shape, and the same seed gives the same switching steps
(the fixed-bias kernels' Philox streams: particle ``i`` draws from key ``(i, seed)``).

Theory: the Fulton-Dunkleberger relation turns the fixed-bias escape rates ``Gamma(s)`` into
the switching distribution of a slow ramp, ``P(s) = Gamma(s)/r exp(-int_{s0}^s Gamma ds'/r)``
(``fd_cdf``, ``fd_density``; the quasi-stationary rates and the detection lag from renewal runs:
``fixed_bias_rates``), and a pulse of length ``t_p`` switches with probability ``1 -
exp(-Gamma t_p)`` (``pulse_probability``).

Archive: ``SwitchingResult.to_simulation_result`` gives the ``SimulationResult`` that
``escape.archive.append_run`` stores (the switching times as ``escape_time``, the ramp in the
run's attributes ``ramp.*``, docs/archive.md); ``read_switching`` reads it back.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ._status import Status
from .potential import Washboard
from .problem import Problem
from .result import SimulationResult

__all__ = ["SwitchingResult", "switching", "pulse", "ramp_steps", "kernel_tilt", "fd_cdf", "fd_density",
           "pulse_probability", "piece_hazard", "fixed_bias_rates", "read_switching", "MAX_TILT_END",
           "MAX_RAMP_STEPS"]

#: The largest ramp end: past ``s = 1`` the washboard has no barrier and every particle runs
#: away within a few time units, so a ramp need not go further.
MAX_TILT_END = 1.5

#: The longest ramp, in steps (the kernels' step index is int64; the bound keeps ``k dt`` exact
#: in float64 and a run finite).
MAX_RAMP_STEPS = 2**40

#: Steps per launch (every particle) of ``switching`` by default: a launch is short enough that
#: a run whose particles have all switched stops soon after.
_DEFAULT_STEPS_PER_LAUNCH = {"cpu": 2000, "cuda": 20000}


def _check_problem(problem) -> None:
    if not isinstance(problem, Problem):
        raise ValueError(f"problem must be a Problem, got {type(problem).__name__}")
    if not isinstance(problem.potential, Washboard):
        raise ValueError("the switching mode ramps a washboard's tilt: problem.potential must be a "
                         f"Washboard, got {problem.potential.name}")


def ramp_steps(problem: Problem, rate: float, *, tilt_end: float | None = None,
               t_end: float | None = None) -> int:
    """Steps of a ramp from ``problem.potential.tilt`` at ``rate`` (``ds/dt``, >= 0) that ends at
    the tilt ``tilt_end`` or at the time ``t_end`` (exactly one of them; ``rate = 0``: ``t_end``):
    ``ceil(t_end / dt)``, ``t_end = (tilt_end - s0) / rate``. Raises ``ValueError`` (one line) on
    bad input."""
    _check_problem(problem)
    r = float(rate) if not isinstance(rate, bool) else math.nan
    if not (math.isfinite(r) and r >= 0.0):
        raise ValueError(f"ramp rate must be finite and >= 0 (the tilt rises; dtilt/dt), got {rate!r}")
    if (tilt_end is None) == (t_end is None):
        raise ValueError("give the ramp's end as exactly one of tilt_end and t_end")
    s0 = problem.potential.tilt
    if tilt_end is not None:
        se = float(tilt_end)
        if r == 0.0:
            raise ValueError("a ramp of rate 0 (a pulse) ends at a time: give t_end")
        if not (math.isfinite(se) and s0 < se <= MAX_TILT_END):
            raise ValueError(f"tilt_end must lie in (tilt0 = {s0:g}, {MAX_TILT_END:g}], got {tilt_end!r}")
        t_end = (se - s0) / r
    te = float(t_end)
    if not (math.isfinite(te) and te > 0.0):
        raise ValueError(f"t_end must be finite and > 0, got {t_end!r}")
    if s0 + r * te > MAX_TILT_END * (1.0 + 1e-12):
        raise ValueError(f"the ramp reaches tilt {s0 + r * te:.6g} > {MAX_TILT_END:g} by t_end = {te:g}")
    n = math.ceil(te / problem.dt - 1e-9)
    if n > MAX_RAMP_STEPS:
        raise ValueError(f"the ramp takes {n} steps, more than {MAX_RAMP_STEPS}: raise the rate or dt")
    return max(int(n), 1)


def kernel_tilt(params, k, t0=0.0) -> np.ndarray:
    """The tilt the kernel uses ``t0`` into step ``k`` (int array): the host twin of
    ``kernels.integrator.tilt_at``, ``p0 + p1 (k dt + t0)`` in float64 from the step parameters'
    fields (``params``: the ``STEP_PARAMS`` struct of ``escape.simulate.step_params(problem,
    rate)``), rounded to the state's float type. Both products are fused multiply-adds, as the
    kernels' compilers (clang on the CPU, nvcc) contract them: each rounded once to float64 (here
    exactly, in rationals)."""
    from fractions import Fraction

    import warp as wp

    from .kernels.params import STEP_PARAMS

    dtype = np.float32 if isinstance(params, STEP_PARAMS[wp.float32].cls) else np.float64
    # the struct's fields read back as the Python floats given; the kernel has them rounded
    p0, p1, dt = (Fraction(float(dtype(v))) for v in (params.p0, params.p1, params.dt))
    k = np.asarray(k, dtype=np.int64)
    t0 = np.broadcast_to(np.asarray(t0, dtype=np.float64), k.shape)
    out = [float(p0 + p1 * Fraction(float(Fraction(int(ki)) * dt + Fraction(float(ti)))))
           for ki, ti in zip(k.ravel(), t0.ravel(), strict=True)]
    return np.array(out, dtype=np.float64).reshape(k.shape).astype(dtype)


@dataclass(frozen=True, eq=False)
class SwitchingResult:
    """The outcome of a switching run.

    ``switch_steps``: int64 per particle (id order), the step index at its first crossing of
    ``x_exit``, ``-1`` where the ramp ended first (censored). ``times = switch_steps dt`` and
    ``tilts = tilt0 + rate times`` of the switched particles (float64, id order).
    """

    problem: Problem
    rate: float
    steps: int
    switch_steps: np.ndarray
    particles: int
    seed: int
    device: str
    particle_steps: int
    wall_s: float
    info: dict = field(default_factory=dict)

    @property
    def tilt0(self) -> float:
        return self.problem.potential.tilt

    @property
    def t_end(self) -> float:
        return self.steps * self.problem.dt

    @property
    def tilt_end(self) -> float:
        return self.tilt0 + self.rate * self.t_end

    @property
    def switched(self) -> np.ndarray:
        return self.switch_steps >= 0

    @property
    def censored(self) -> int:
        return int(np.count_nonzero(~self.switched))

    @property
    def times(self) -> np.ndarray:
        return self.switch_steps[self.switched].astype(np.float64) * self.problem.dt

    @property
    def tilts(self) -> np.ndarray:
        return self.tilt0 + self.rate * self.times

    @property
    def probability(self) -> float:
        """Fraction of the particles that switched before the ramp's end."""
        return float(np.count_nonzero(self.switched)) / self.particles

    def summary(self) -> dict:
        s = self.tilts
        return {"tilt0": self.tilt0, "rate": self.rate, "t_end": self.t_end, "tilt_end": self.tilt_end,
                "particles": self.particles, "switched": int(s.size), "censored": self.censored,
                "probability": self.probability,
                "mean_tilt": float(s.mean()) if s.size else math.nan,
                "std_tilt": float(s.std(ddof=1)) if s.size > 1 else math.nan,
                "particle_steps": self.particle_steps, "wall_s": self.wall_s, "device": self.device,
                "seed": self.seed}

    def ramp_attrs(self) -> dict:
        """The run attributes that mark an archived run as a switching run (docs/archive.md)."""
        return {"mode": "switching", "ramp.tilt0": self.tilt0, "ramp.rate": self.rate,
                "ramp.steps": np.int64(self.steps), "ramp.t_end": self.t_end, "ramp.tilt_end": self.tilt_end}

    def to_simulation_result(self) -> SimulationResult:
        """The run as a ``SimulationResult`` for ``escape.archive.append_run`` (pass
        ``extra_attrs=self.ramp_attrs()``): ``escape_times`` the switching times (id order, one
        per switched particle), ``censored`` the particles that never switched, ``mean_time =
        particle_steps dt / switched`` (for a pulse, ``rate = 0``, the censored exponential MLE of
        the escape time; under a ramp only a number), ``info`` the ramp and the censoring."""
        t = self.times
        ev = int(t.size)
        total = self.particle_steps * self.problem.dt
        mean = total / ev if ev else math.inf
        info = {**self.info, "mode": "switching", "ramp_rate": self.rate, "ramp_steps": self.steps}
        return SimulationResult(problem=self.problem, escape_times=t, mean_time=mean,
                                stderr=mean / math.sqrt(ev) if ev else math.inf,
                                naive_mean=float(t.mean()) if ev else math.nan, events=ev,
                                censored=self.censored, particle_steps=self.particle_steps,
                                wall_s=self.wall_s,
                                device=self.device, seed=self.seed, particles=self.particles,
                                status=Status.COMPLETE, info=info)


def switching(problem: Problem, *, rate: float, particles: int, tilt_end: float | None = None,
              t_end: float | None = None, seed: int = 0, device: str = "auto",
              steps_per_launch: int | None = None, chunks: int | None = None) -> SwitchingResult:
    """Run ``particles`` ramps of ``problem`` (a washboard; the ramp starts at its tilt) at
    ``rate`` (``ds/dt``) until ``tilt_end`` or ``t_end`` (``ramp_steps``); every particle runs
    until it switches or the ramp ends. The result is a function of ``(problem, rate, end,
    particles, seed)`` alone: the launch shape (``steps_per_launch``, ``chunks``) changes only
    the wall time. Stops early once every particle has switched."""
    import warp as wp

    from .simulate import EscapeSimulation, check_run_size, resolve_device

    n_end = ramp_steps(problem, rate, tilt_end=tilt_end, t_end=t_end)
    dev = resolve_device(device)
    check_run_size(particles, 1, dev)  # the particle count's bounds and the device's memory
    spl = steps_per_launch or _DEFAULT_STEPS_PER_LAUNCH["cpu" if dev == "cpu" else "cuda"]
    t0 = time.perf_counter()
    sim = EscapeSimulation(problem, particles=int(particles), device=dev, seed=int(seed),
                           steps_per_launch=int(spl), chunks=chunks, ramp=float(rate))
    x_exit = np.dtype(problem.precision).type(sim.params.x_exit)  # the kernel's (rounded) exit point
    done = 0
    try:
        while done < n_end:
            n = min(int(spl), n_end - done)
            sim.step(n)
            done += n
            if all(bool(np.all(ch.x.numpy() >= x_exit)) for ch in sim.chunks):
                break  # every particle has switched: the rest of the ramp changes nothing
        wp.synchronize_device(dev)
        st = sim.state()
    finally:
        sim.close()
    steps = st["step"]
    switched = st["x"] >= x_exit
    out = np.where(switched, steps, -1).astype(np.int64)
    return SwitchingResult(problem=problem, rate=float(rate), steps=n_end, switch_steps=out,
                           particles=int(particles), seed=int(seed), device=dev,
                           particle_steps=int(steps.sum()), wall_s=time.perf_counter() - t0,
                           info={"steps_per_launch": int(spl), "launches": sim.launches, "steps_run": done})


def pulse(problem: Problem, *, t_p: float, particles: int, **kwargs) -> SwitchingResult:
    """A bias pulse: the tilt ``problem.potential.tilt`` held for ``t_p`` (a ramp of rate 0), each
    particle from rest at the well bottom, no renewal; ``.probability`` is the switching
    probability (theory: ``pulse_probability``)."""
    return switching(problem, rate=0.0, t_end=t_p, particles=particles, **kwargs)


def pulse_probability(gamma, t_p, lag=0.0):
    """Switching probability ``1 - exp(-Gamma t_p)`` of a pulse of length ``t_p`` at the rate
    ``Gamma``; with ``lag`` (a pulse from rest, counted at ``x_exit``: ``fixed_bias_rates``)
    ``1 - exp(-Gamma (t_p - lag))``, 0 for ``t_p <= lag``."""
    t = np.maximum(np.asarray(t_p, dtype=float) - np.asarray(lag, dtype=float), 0.0)
    return -np.expm1(-np.asarray(gamma, dtype=float) * t)


def _log_gamma_segments(tilts, gammas):
    s = np.asarray(tilts, dtype=float)
    g = np.asarray(gammas, dtype=float)
    if s.ndim != 1 or s.size < 2 or s.shape != g.shape:
        raise ValueError("give at least two tilts and as many rates")
    if not (np.all(np.diff(s) > 0) and np.all(np.isfinite(g)) and np.all(g > 0)):
        raise ValueError("tilts must increase and the rates be finite and > 0")
    return s, np.log(g)


def _log_gamma(s_grid, lg, s):
    """``log Gamma`` at ``s``: linear between the grid points, the end segments' lines beyond."""
    s = np.asarray(s, dtype=float)
    i = np.clip(np.searchsorted(s_grid, s, side="right") - 1, 0, s_grid.size - 2)
    b = (lg[i + 1] - lg[i]) / (s_grid[i + 1] - s_grid[i])
    return lg[i] + b * (s - s_grid[i]), b, i


def piece_hazard(log_gamma_lo, slope, width):
    """``int_0^width exp(log_gamma_lo + slope u) du``: the hazard of one piece of a rate whose
    ``log`` is linear across it (exact; ``width >= 0``). The one definition of the
    Fulton-Dunkleberger integral, here and in ``escape.junction_theory.fulton_dunkleberger``."""
    lg = np.asarray(log_gamma_lo, dtype=float)
    w = np.asarray(width, dtype=float)
    # g_lo w (exp(z) - 1)/z, z = slope w (1 at z = 0)
    z = np.asarray(slope, dtype=float) * w
    ratio = np.where(np.abs(z) > 1e-12, np.expm1(z) / np.where(z == 0, 1.0, z), 1.0)
    return np.where(w > 0, np.exp(lg) * w * ratio, 0.0)


def _integral(s_grid, lg, a, b):
    """``int_a^b Gamma ds`` for ``log Gamma`` piecewise linear (exact per piece), ``a <= b`` arrays."""
    knots = np.asarray(s_grid, dtype=float)
    a = np.atleast_1d(np.asarray(a, dtype=float))
    b = np.atleast_1d(np.asarray(b, dtype=float))
    out = np.zeros(np.broadcast(a, b).shape)
    a, b = np.broadcast_to(a, out.shape), np.broadcast_to(b, out.shape)
    edges = np.concatenate(([-np.inf], knots[1:-1], [np.inf]))  # piece j: [edges[j], edges[j+1]]
    for j in range(knots.size - 1):
        lo = np.clip(a, edges[j], edges[j + 1])
        hi = np.clip(b, edges[j], edges[j + 1])
        slope = (lg[j + 1] - lg[j]) / (knots[j + 1] - knots[j])
        out += piece_hazard(lg[j] + slope * (lo - knots[j]), slope, hi - lo)
    return out


def fd_cdf(tilts, gammas, *, rate: float, tilt0: float, lag: float = 0.0):
    """The Fulton-Dunkleberger switching distribution's CDF ``F(s) = 1 - exp(-int_{s0}^s Gamma
    ds'/r)`` for a ramp from ``tilt0`` at ``rate``, from rates ``gammas`` at ``tilts``
    (increasing), interpolated linearly in ``log Gamma`` (exact integrals per piece; the end
    pieces' lines extrapolate). ``lag``: a delay between the escape and its detection (a ramp's
    particle is counted at ``x_exit``, ``fixed_bias_rates``' lag after it left the well's
    quasi-stationary state), which moves the distribution up by ``rate * lag``. Returns a
    vectorised callable of ``s`` (0 below ``tilt0``)."""
    s_grid, lg = _log_gamma_segments(tilts, gammas)
    r = float(rate)
    if not (math.isfinite(r) and r > 0):
        raise ValueError(f"rate must be finite and > 0, got {rate!r}")
    shift = r * float(lag)

    def cdf(s):
        s = np.asarray(s, dtype=float) - shift
        lam = _integral(s_grid, lg, np.full(s.shape, float(tilt0)), np.maximum(s, tilt0)).reshape(s.shape) / r
        return -np.expm1(-lam)

    return cdf


def fd_density(tilts, gammas, *, rate: float, tilt0: float, lag: float = 0.0):
    """The Fulton-Dunkleberger density ``P(s) = Gamma(s)/r exp(-int_{s0}^s Gamma ds'/r)`` (the
    derivative of ``fd_cdf``, the same arguments), as a vectorised callable."""
    s_grid, lg = _log_gamma_segments(tilts, gammas)
    cdf = fd_cdf(tilts, gammas, rate=rate, tilt0=tilt0, lag=lag)
    shift = float(rate) * float(lag)

    def pdf(s):
        s = np.asarray(s, dtype=float)
        g = np.exp(_log_gamma(s_grid, lg, s - shift)[0])
        return np.where(s - shift >= tilt0, g / float(rate) * (1.0 - cdf(s)), 0.0)

    return pdf


def fixed_bias_rates(problem: Problem, tilts, *, events: int, **simulate_kwargs):
    """Escape rates and lags of ``problem`` with its washboard's tilt set to each of ``tilts``, from
    renewal runs (``escape.simulate``; the problem's ``x_exit`` is kept where it lies past the
    barrier, else re-derived at that tilt).

    A renewal restarts from rest at the well bottom, as a ramp's particle starts, and its first
    passage to ``x_exit`` is a delay (the well's relaxation, then the run from the barrier to
    ``x_exit``) and an exponential wait at the quasi-stationary rate ``Gamma``: the escape
    times' mean is ``1/Gamma + lag``, their standard deviation ``1/Gamma``. So ``Gamma = 1/std``
    and ``lag = mean - std`` (the renewal count's constant term; benchmarks/transient_bias.py).
    Returns ``(gamma, gamma_err, lag)`` arrays, ``gamma_err = gamma sqrt(2/n)`` (the standard
    error of an exponential sample's standard deviation)."""
    from .simulate import simulate

    _check_problem(problem)
    g, e, lags = [], [], []
    for s in tilts:
        pot = Washboard(float(s))
        xe = problem.x_exit if problem.x_exit > pot.x_max else None
        res = simulate(problem.replace(potential=pot, x_exit=xe), events=events, progress=False,
                       **simulate_kwargs)
        t = res.escape_times
        sd = float(t.std(ddof=1))
        g.append(1.0 / sd)
        e.append(math.sqrt(2.0 / t.size) / sd)
        lags.append(float(t.mean()) - sd)
    return np.array(g), np.array(e), np.array(lags)


def read_switching(path, run_id: str) -> SwitchingResult:
    """A switching run of an archive back as a ``SwitchingResult`` (``ValueError`` if the run is
    not one). The per-particle order is not archived: ``switch_steps`` holds the switched
    particles' steps (archived order) followed by ``-1`` for the censored."""
    from . import archive

    attrs = archive.run_attrs(path, run_id)
    if attrs.get("mode") != "switching":
        raise ValueError(f"run {run_id!r} of {path} is not a switching run (no mode = 'switching')")
    res = archive.read_run(path, run_id)
    dt = res.problem.dt
    k = np.rint(res.escape_times / dt).astype(np.int64)
    steps = np.concatenate([k, np.full(res.censored, -1, dtype=np.int64)])
    return SwitchingResult(problem=res.problem, rate=float(attrs["ramp.rate"]),
                           steps=int(attrs["ramp.steps"]), switch_steps=steps, particles=res.particles,
                           seed=res.seed, device=res.device,
                           particle_steps=res.particle_steps, wall_s=res.wall_s, info=res.info)
