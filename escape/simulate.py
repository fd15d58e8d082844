"""Run the Warp escape kernel: ``simulate(problem, events=...)`` and its small driver class.

The driver follows Warp's examples: ``EscapeSimulation`` allocates everything in ``__init__``
(per-particle state, event buffers) and advances all particles by one launch in ``step()``;
the device comes from ``wp.ScopedDevice``. ``simulate`` runs launches until the escape target
is met and every particle has run at least ``min_time`` (start-up transient, below), or the
particle-step budget is spent, or Ctrl-C stops it (``escape._stopping``), and returns a
``SimulationResult`` (``_result``). Without a particle count it runs the device's default,
lowered where the start-up rule would multiply the escape target's work
(``escape.sweep._cost.default_particles``).

Kernel parameters
-----------------
The kernels take the state arrays, the step parameters (a ``kernels.params.STEP_PARAMS[T]``
struct, filled by ``step_params`` from the ``Problem``, the one place where the host computes
them) and the event buffer (``kernels.params.EventBuffer``, from ``event_buffer``).

Start-up transient
------------------
Every particle (re)starts at ``(x_min, 0)``; its escape hazard settles only after a lag
``t_lag`` (relaxation in the well plus the run from the barrier to ``x_exit``). For a renewal
process with delayed-exponential intervals (mean ``mu = T``, lag ``t_lag << T``) the expected
number of renewals in a run of length ``L`` is ``L/mu + (sigma^2 - mu^2)/(2 mu^2) ~ L/mu -
t_lag/mu``, so ``T_hat = L / N`` is biased high by about ``t_lag / L``. The default
``min_time`` is ``TRANSIENT_FACTOR * transient_time(problem)`` with ``TRANSIENT_FACTOR = 1000``:
a bias below 0.1 % (``t_lag / min_time`` with ``t_lag < transient_time``; the measured residual
is in docs/results.md, "Systematics"). ``transient_time`` is a deliberately generous estimate
(see its docstring). Only points with few escapes per particle pay for the rule; where
``events * T / particles`` exceeds ``min_time`` it costs nothing.

CPU parallelism
---------------
Warp's CPU device runs one launch on one thread. Warp releases the GIL during a CPU launch
(docs/performance.md), so on CPU the particles are split into ``chunks`` (default: the number
of available cores) launched from a thread pool. A particle's random numbers depend only on
``(seed, particle id, step)``, so the results do not depend on the chunking, the launch shape
or ``steps_per_launch``.
"""

from __future__ import annotations

import functools
import math
import os
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ._chunk import CUDA_ALONE_BATCHED, _AloneRun, _Chunk, alone_batched, alone_kernel, event_buffer
from ._stopping import Run, SimulationInterrupted, run_to_target
from .fit import censored_exponential_mle
from .kernels.cpu_lanes import LANES, LANES_LIBM, LANES_OFF, LANES_POLY, LANES_REGIMES
from .kernels.params import LAWS, SCHEMES, STEP_PARAMS, kernel_params, step_params_fields
from .kernels.potentials import KIND_CUBIC, KIND_HARMONIC, KIND_WASHBOARD_RAMP
from .laws import LAWS as NOISE_LAWS
from .laws import uses_ptrs
from .laws.binomial import binomial_mode_pmfs, clock_regime  # noqa: F401 - re-exported
from .laws.bipoisson import (  # noqa: F401 - re-exported
    SKELLAM_WIDE_TAIL,
    bipoisson_regime,
    skellam_pmf,
    skellam_table,
    skellam_wide_table,
)
from .laws.exponential import (  # noqa: F401 - re-exported
    EXPONENTIAL_MIN_WIDTH,
    GAMMA2_INVERSION_COST,
    exponential_constants,
    exponential_regime,
    exponential_word_bound,
    gamma2_inversion_pays,
)
from .laws.poisson import poisson_thresholds
from .problem import Problem
from .result import SimulationResult
from .timescales import DEFAULT_PARTICLES, TRANSIENT_FACTOR, default_min_time, transient_time

__all__ = [
    "simulate",
    "SimulationInterrupted",
    "EscapeSimulation",
    "resolve_device",
    "transient_time",
    "default_min_time",
    "check_run_size",
    "MAX_PARTICLES",
    "MAX_EVENTS",
    "step_params",
    "make_step_params",
    "law_step_params",
    "event_buffer", "CUDA_ALONE_BATCHED",
    "poisson_thresholds",
    "skellam_pmf",
    "skellam_table",
    "skellam_wide_table",
    "bipoisson_regime",
    "exponential_regime",
    "exponential_constants",
    "clock_regime",
    "binomial_mode_pmfs",
    "uses_ptrs",
    "TRANSIENT_FACTOR",
    "DEFAULT_PARTICLES",
]

#: Target particle-steps per launch (all chunks; about a second or less per launch on the CPU and
#: on one GPU); with the particle count it sets the default steps per launch (one per device type).
_STEPS_PER_LAUNCH_TARGET = {"cpu": 1 << 24, "cuda": 1 << 34}

#: CPU lanes kernel (``kernels/cpu_lanes.py``: 16 particles per thread, vectorised) for the
#: cases it covers ('count', float32, cubic or harmonic potential, the Poisson count's integer
#: thresholds below 2 pulses per step or its wide table above, ``cpu_lanes.LANES_REGIMES``):
#: ``ESCAPE_CPU_LANES=0`` turns it off (the scalar kernel, as on CUDA), ``2`` selects its libm
#: Box-Muller (bit for bit the scalar kernel; for tests and A/B benchmarks).
CPU_LANES = int(os.environ.get("ESCAPE_CPU_LANES", "1"))


def cpu_lanes_mode(problem: Problem, device: str, mode: int | None = None) -> int:
    """The lanes mode (``cpu_lanes.LANES_*``; ``LANES_OFF``: the scalar kernel) the simulator
    uses for ``problem`` on ``device``."""
    mode = CPU_LANES if mode is None else int(mode)
    ok = (device == "cpu" and problem.scheme == "count" and problem.precision == "float32"
          and problem.law == "poisson"
          and problem.potential.kind in (KIND_CUBIC, KIND_HARMONIC)
          and problem.noise.regime(problem.dt) in LANES_REGIMES)
    return mode if ok else LANES_OFF


#: Most steps per launch by default (CUDA 2^14: equal for all runs of a batch up to 2^20 particles)
_MAX_STEPS_PER_LAUNCH = {"cpu": 100_000, "cuda": 1 << 14}

# ----------------------------------------------------------------------------- helpers


def resolve_device(device: str = "auto") -> str:
    """Map ``"auto" | "cpu" | "cuda" | "cuda:N"`` to a Warp device name.

    ``"auto"`` is ``"cuda:0"`` when a CUDA device is available, else ``"cpu"``. Asking for
    CUDA without one raises ``ValueError`` naming ``device``.
    """
    import warp as wp

    wp.init()
    if not isinstance(device, str):
        raise ValueError(f"device must be 'auto', 'cpu', 'cuda' or 'cuda:N', got {device!r}")
    name = device.strip().lower()
    if name == "auto":
        return "cuda:0" if wp.is_cuda_available() else "cpu"
    if name == "cpu":
        return "cpu"
    if name == "cuda" or name.startswith("cuda:"):
        if not wp.is_cuda_available():
            raise ValueError(f"device {device!r} requested but no CUDA device is available "
                             "(use device='cpu' or 'auto')")
        name = "cuda:0" if name == "cuda" else name
        try:
            wp.get_device(name)
        except Exception as exc:  # noqa: BLE001 - report any lookup failure as bad input
            raise ValueError(f"device {device!r} is not available: {exc}") from None
        return name
    raise ValueError(f"device must be 'auto', 'cpu', 'cuda' or 'cuda:N', got {device!r}")


#: Largest particle count and escape target: Warp indexes arrays with 32-bit integers.
MAX_PARTICLES = 2**31 - 1
MAX_EVENTS = 2**31 - 1
#: Bytes per particle (state, counters, event buffers on the device and the host): memory check.
_BYTES_PER_PARTICLE = 96


@functools.cache
def _device_memory(device: str) -> float:
    """Memory of a Warp device in bytes (CPU: the host's physical memory), asked once per device and
    process: on one H200 (Warp 1.19) a CUDA query took ~0.2 s of system time while no array held
    the context, and a sweep asks for every point, thrice (docs/performance.md)."""
    import warp as wp

    if device == "cpu":
        try:
            return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
        except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
            return math.inf
    return float(wp.get_device(device).total_memory)


def check_run_size(particles: int, events: int, device: str) -> None:
    """``ValueError`` (one line) unless ``particles`` and ``events`` fit the code and the memory
    of ``device`` (a name from ``resolve_device``)."""
    if not (isinstance(particles, (int, np.integer)) and 1 <= particles <= MAX_PARTICLES):
        raise ValueError(f"particles must be an integer in [1, {MAX_PARTICLES}] (Warp arrays use 32-bit "
                         f"indices), got {particles!r}")
    if not (isinstance(events, (int, np.integer)) and 1 <= events <= MAX_EVENTS):
        raise ValueError(f"events must be an integer in [1, {MAX_EVENTS}], got {events!r}")
    need = particles * _BYTES_PER_PARTICLE
    have = _device_memory(device)
    if need > 0.8 * have:
        raise ValueError(f"{particles} particles need ~{need / 2**30:.3g} GiB on {device}, which has "
                         f"{have / 2**30:.3g} GiB: use fewer particles")


def _float_type(precision: str):
    import warp as wp

    return {"float32": wp.float32, "float64": wp.float64}[precision]


def make_step_params(precision: str, *, scheme: str, kind: int, p0: float, p1: float, alpha: float,
                     D: float, lam: float, rate: float, sign: int, dt: float, x_exit: float,  # noqa: N803
                     x_min: float, law: str = "poisson", rate_back: float = 0.0, transmission: float = 0.0):
    """The kernels' step parameters (a ``kernels.params.STEP_PARAMS[T]`` struct, ``T`` the
    float type of ``precision``) from the model's numbers: ``law_step_params`` of the law of
    ``law``, ``D``, ``lam``, ``rate``, ``rate_back``, ``transmission`` (as in ``Problem``: ``lam``
    the pulse amplitude, the mean one for ``exponential``; ``rate`` the pulse rate, the forward
    one ``Lf`` for ``bipoisson``, the attempt frequency ``f`` for ``binomial``; of ``rate_back``
    and ``transmission`` only the law's own field is read). ``kind`` and ``(p0, p1)``: the
    potential (``Potential.kind``, ``Potential.params``; ``KIND_HARMONIC`` for the test
    oscillator). Use ``step_params`` for a ``Problem``.
    """
    if law not in LAWS:
        raise ValueError(f"law must be one of {sorted(LAWS)}, got {law!r}")
    noise = NOISE_LAWS[law].from_raw(D, lam, rate, rate_back=rate_back, transmission=transmission)
    return law_step_params(precision, scheme=scheme, kind=kind, p0=p0, p1=p1, alpha=alpha, noise=noise,
                           sign=sign, dt=dt, x_exit=x_exit, x_min=x_min)


def law_step_params(precision: str, *, scheme: str, kind: int, p0: float, p1: float, alpha: float, noise,
                    sign: int, dt: float, x_exit: float, x_min: float):
    """The kernels' step parameters for a noise law ``noise`` (an ``escape.laws.Law``).

    Every derived constant is computed once, in float64, and rounded once to the field's type
    (the fields: ``kernels.params.step_params_fields``): here the potential's, the integrator's
    and the Gaussian part's (``g = sqrt(alpha D dt)``, ``alpha_D``), and the shot noise's from the
    law (``noise.kernel_fields(dt, sign)``: its regime ``ptrs``, ``kick``, ``drift``, the count
    thresholds, the law's own tables), whatever the law.
    """
    T = _float_type(precision)  # noqa: N806
    prm = STEP_PARAMS[T]()
    prm.scheme = SCHEMES[scheme]
    prm.kind = int(kind)
    prm.law = LAWS[noise.name]
    prm.p0, prm.p1, prm.alpha, prm.dt = p0, p1, alpha, dt
    prm.g = math.sqrt(alpha * noise.D * dt)  # Gaussian increment scale of a step
    prm.x_exit, prm.x_min = x_exit, x_min
    prm.alpha_D = alpha * noise.D
    types = step_params_fields(T)
    state = np.float32 if precision == "float32" else float
    for name, v in noise.kernel_fields(dt, sign, state=state).items():
        setattr(prm, name, types[name](*v) if isinstance(v, tuple) else v)
    return prm


def step_params(problem: Problem, ramp: float | None = None):
    """The kernels' step parameters for ``problem`` (``law_step_params`` of its law); ``ramp``: the
    switching mode's tilt rate ``dtilt/dt`` (a washboard's kernel ``KIND_WASHBOARD_RAMP``,
    ``escape.switching``)."""
    pot = problem.potential
    p0, p1 = pot.params
    kind = pot.kind
    if ramp is not None:
        kind, p1 = KIND_WASHBOARD_RAMP, float(ramp)
    return law_step_params(problem.precision, scheme=problem.scheme, kind=kind, p0=p0, p1=p1,
                           alpha=problem.alpha, noise=problem.noise, sign=problem.sign, dt=problem.dt,
                           x_exit=problem.x_exit, x_min=pot.x_min)


def _default_chunks(device: str) -> int:
    if device != "cpu":
        return 1
    from .sweep._cost import cpu_threads

    return cpu_threads()


# ----------------------------------------------------------------------------- driver


class EscapeSimulation:
    """Particles of one ``Problem`` on one Warp device, advanced launch by launch.

    Parameters
    ----------
    problem : Problem
    particles : int
        Number of parallel particles (global ids ``0 .. particles - 1``).
    device : str
        Warp device name (``"cpu"``, ``"cuda:0"``); see ``resolve_device``.
    seed : int
        Seed in ``[0, 2^32)`` of the Philox streams (key ``(seed, 0)``, the particle id in the
        counter).
    steps_per_launch : int
        Steps each particle advances per launch.
    chunks : int or None
        Particle groups launched concurrently from host threads (CPU); default: cores.
    capacity : int or None
        Initial event-buffer slots per chunk (default ``max(1024, 2 n)``); a full buffer parks
        the particles that escape until the next launch and the buffer is doubled.
    lanes : int or None
        CPU lanes kernel mode (``kernels.cpu_lanes.LANES_*``; default ``CPU_LANES``) where the
        lanes kernel applies (``cpu_lanes_mode``); ``LANES_OFF``: the scalar kernel.
    batched : bool or None
        A batch of one run (``_AloneRun``): default on CUDA (``CUDA_ALONE_BATCHED``); CPU tests.

    The step parameters of the kernels are in ``params`` (``step_params(problem)``). After
    ``step()``, ``drain()`` returns the escapes recorded since the last drain as
    ``(particle ids int32, steps since restart int64)``.
    """

    def __init__(self, problem: Problem, *, particles: int, device: str, seed: int = 0,
                 steps_per_launch: int = 1000, chunks: int | None = None,
                 capacity: int | None = None, lanes: int | None = None, ramp: float | None = None,
                 batched: bool | None = None):
        import warp as wp

        from .kernels import escape_kernel as ek

        if not (isinstance(particles, (int, np.integer)) and particles >= 1):
            raise ValueError(f"particles must be an integer >= 1, got {particles!r}")
        if not (isinstance(seed, (int, np.integer)) and 0 <= seed < 2**32):
            raise ValueError(f"seed must be an integer in [0, 2^32), got {seed!r}")
        if not (isinstance(steps_per_launch, (int, np.integer)) and 1 <= steps_per_launch):
            raise ValueError(f"steps_per_launch must be an integer >= 1, got {steps_per_launch!r}")
        self.wp = wp
        self.problem = problem
        self.particles = int(particles)
        self.device = device
        self.seed = int(seed)
        self.steps_per_launch = int(steps_per_launch)
        self.T = T = _float_type(problem.precision)
        self.params = prm = step_params(problem, ramp)  # ramp: the switching mode (escape.switching)
        nchunks = _default_chunks(device) if chunks is None else int(chunks)
        nchunks = max(1, min(nchunks, self.particles))
        bounds = np.linspace(0, self.particles, nchunks + 1).astype(np.int64)
        self.launches = 0
        self.overflows = 0
        self._batched = b = alone_batched(device, batched)  # a batch of one run (CUDA_ALONE_BATCHED)
        self.lanes = LANES_OFF if b else cpu_lanes_mode(problem, device, lanes)
        self._kernel_params = kernel_params(prm, device)  # the struct of the escape kernel's law
        self._escape_kernel = alone_kernel(T, prm.scheme, prm.kind, prm.ptrs, self.lanes, prm.law, batched=b)
        self._prms = _AloneRun.params(wp, T, prm, self._kernel_params, device) if b else None
        # load (compile) it here, not concurrently from the launch threads
        wp.load_module(self._escape_kernel.module, device=device)
        with wp.ScopedDevice(device):
            self.chunks = []
            for c in range(nchunks):
                n = int(bounds[c + 1] - bounds[c])
                cap = max(1024, 2 * n) if capacity is None else max(1, int(capacity))
                ch = _Chunk(wp, T, n, int(bounds[c]), device, cap)
                ch.alone = _AloneRun(wp, ch, self.seed) if self._batched else None
                wp.launch(ek.OVERLOADS[T]["init"], dim=n,
                          inputs=[ch.x, ch.y, ch.step, ch.tau, prm, ch.pid0, wp.uint32(self.seed)])
                self.chunks.append(ch)
            wp.synchronize_device(device)
        self._pool = ThreadPoolExecutor(max_workers=nchunks) if (nchunks > 1 and device == "cpu") else None

    # -- launching ----------------------------------------------------------------------
    def _launch(self, ch: _Chunk, n_steps: int) -> int:
        wp = self.wp
        with wp.ScopedDevice(self.device):
            if self._batched:
                wp.launch(self._escape_kernel, dim=ch.n, inputs=ch.alone.inputs(ch, n_steps, self._prms))
            else:
                dim = -(-ch.n // LANES) if self.lanes else ch.n
                wp.launch(self._escape_kernel, dim=dim, inputs=[
                    ch.x, ch.y, ch.step, ch.start, ch.tau, wp.int64(n_steps), ch.pid0, wp.uint32(self.seed),
                    self._kernel_params, ch.ev])
            recorded = ch.read_events(wp)
            ch.ev.count.zero_()
            kept = min(recorded, ch.ev.capacity)
            if recorded > ch.ev.capacity:
                # some particles are parked past x_exit; they record at the next launch
                self.overflows += 1
                ch.grow_events(2 * max(ch.ev.capacity, recorded))
        return kept

    def step(self, n_steps: int | None = None) -> int:
        """Advance every particle by ``n_steps`` (default ``steps_per_launch``); return escapes."""
        n = self.steps_per_launch if n_steps is None else int(n_steps)
        if n < 1:
            return 0
        before = self.overflows
        out = self._launch_all(n)
        self.launches += 1
        # Particles parked past x_exit by a full buffer have escaped but are not recorded yet.
        # Record them now with launches of zero steps (the buffer has grown): a run must never
        # stop with parked particles, whose time would count without their escape (T biased
        # high; seen on the GPU, where one launch covers many escapes per particle).
        while self.overflows > before:
            before = self.overflows
            out += self._launch_all(0)
        return out

    def _launch_all(self, n: int) -> int:
        if self._pool is not None:
            return sum(self._pool.map(lambda ch: self._launch(ch, n), self.chunks))
        return sum(self._launch(ch, n) for ch in self.chunks)

    def drain(self) -> tuple[np.ndarray, np.ndarray]:
        """Escapes recorded since the last drain: ``(particle ids, steps since restart)``, chunk
        by chunk (each particle's escapes in the order they happened)."""
        parts = [ch.take_events() for ch in self.chunks]
        pids = np.concatenate([p[0] for p in parts])
        steps = np.concatenate([p[1] for p in parts])
        return pids, steps

    # -- state --------------------------------------------------------------------------
    def step_counts(self) -> np.ndarray:
        """int64 array (particles,): steps each particle has run in total."""
        return np.concatenate([ch.step.numpy() for ch in self.chunks])

    def in_flight(self) -> int:
        """Particles with a running clock (run time since their last restart > 0)."""
        return int(sum(int(np.count_nonzero(ch.step.numpy() > ch.start.numpy())) for ch in self.chunks))

    def state(self) -> dict:
        """Host copies of the per-particle state (for tests and checkpoints)."""
        cat = np.concatenate
        return {
            "x": cat([ch.x.numpy() for ch in self.chunks]),
            "y": cat([ch.y.numpy() for ch in self.chunks]),
            "step": cat([ch.step.numpy() for ch in self.chunks]),
            "start": cat([ch.start.numpy() for ch in self.chunks]),
            "tau": cat([ch.tau.numpy() for ch in self.chunks]),
        }

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None


def _default_steps_per_launch(device: str, particles: int) -> int:
    kind = "cpu" if device == "cpu" else "cuda"
    spl = _STEPS_PER_LAUNCH_TARGET[kind] // max(1, particles)
    return int(min(max(spl, 100), _MAX_STEPS_PER_LAUNCH[kind]))


def simulate(
    problem: Problem,
    *,
    events: int,
    particles: int | None = None,
    max_steps: int | None = None,
    device: str = "auto",
    seed: int = 0,
    progress: bool = True,
    steps_per_launch: int | None = None,
    min_time: float | None = None,
    chunks: int | None = None,
) -> SimulationResult:
    """Simulate escapes of ``problem`` until ``events`` are recorded.

    Parameters
    ----------
    problem : Problem
        What to simulate (potential, noise, ``dt``, ``x_exit``, scheme, precision).
    events : int
        Escapes to record (>= 1).
    particles : int, optional
        Parallel particles; default ``DEFAULT_PARTICLES`` of the device type (CPU 1024,
        CUDA 2^20), lowered where every particle's ``min_time`` would cost more than
        ``STARTUP_EXCESS_MAX`` times the escape target's work and more than
        ``NOTICE_SECONDS`` (``escape.sweep._cost.default_particles``; then
        ``info["particles_sizing"]`` says so).
    max_steps : int, optional
        Budget of particle-steps (all particles together); when spent first the result has
        ``status = "budget"``. Default: unlimited.
    device : {"auto", "cpu", "cuda", "cuda:N"}
        ``"auto"``: CUDA if available, else CPU. ``"cuda"`` without a GPU: ``ValueError``.
    seed : int
        Seed in ``[0, 2^32)``; the same seed (and particles) gives identical escape times. One
        caveat on CUDA: when a launch overflows the event buffer (short ``T``, many escapes per
        launch; ``info["buffer_overflows"]``), which particles wait for the next launch depends
        on the order in which threads claim slots, so where the run stops can differ between
        runs. Each particle's escape times are the same sequence either way (the parked ones
        resume where they stopped), and the statistics are unaffected. On the CPU the order is
        fixed.
    progress : bool
        Show a tqdm bar (escapes recorded of target, rate, ETA).
    steps_per_launch : int, optional
        Steps per particle per launch; default ``2^24 / particles`` on CPU (``2^34 /
        particles`` on CUDA), clipped to [100, 10^5].
    min_time : float, optional
        Minimum simulated time per particle before stopping (start-up-transient rule);
        default ``default_min_time(problem)`` (bias of ``T_hat`` below 0.1 %), relaxed to
        ``TRANSIENT_FACTOR * T_hat / 2`` where ``T`` is that short (the bias is at most
        ``T / (2 L)`` for runs of length ``L``; ``info["min_time_effective"]``). 0 disables it.
    chunks : int, optional
        Concurrent particle groups (CPU threads); default: available cores on CPU, 1 on CUDA.

    Returns
    -------
    SimulationResult
        ``mean_time = particle_steps * dt / events`` (censoring-aware MLE) and its standard
        error, the plain mean of completed times, escape times (float64, sorted by particle,
        then chronologically), counts, wall time, device and ``info`` (launch facts).

    Raises
    ------
    SimulationInterrupted
        Ctrl-C in the main thread: its ``result`` is the run so far (``status =
        "interrupted"``; ``escape._stopping``). A ``KeyboardInterrupt``.
    """
    if not isinstance(problem, Problem):
        raise ValueError(f"problem must be a Problem, got {type(problem).__name__}")
    if max_steps is not None and not (isinstance(max_steps, (int, np.integer)) and max_steps >= 1):
        raise ValueError(f"max_steps must be an integer >= 1 or None, got {max_steps!r}")
    dev = resolve_device(device)
    kind = "cpu" if dev == "cpu" else "cuda"
    relax = min_time is None  # the default rule may relax where T itself is short (run_to_target)
    rule_time = default_min_time(problem) if min_time is None else float(min_time)
    if not (math.isfinite(rule_time) and rule_time >= 0.0):
        raise ValueError(f"min_time must be finite and >= 0, got {min_time!r}")
    check_run_size(particles or 1, events, dev)  # the escape target's bounds first
    sizing = None
    if particles is None:
        from .sweep._cost import default_particles

        particles, sizing = default_particles(problem, int(events), kind, min_time=min_time,
                                              max_steps=max_steps,
                                              lanes=cpu_lanes_mode(problem, dev) != LANES_OFF)
    check_run_size(particles, events, dev)  # both counts' bounds, and the device's memory
    nchunks = _default_chunks(dev) if chunks is None else int(chunks)
    if steps_per_launch is None:
        steps_per_launch = _default_steps_per_launch(dev, int(particles))
    min_time = rule_time
    min_steps = int(math.ceil(min_time / problem.dt - 1e-9)) if min_time > 0 else 0

    t0 = time.perf_counter()
    sim = EscapeSimulation(problem, particles=int(particles), device=dev, seed=int(seed),
                           steps_per_launch=int(steps_per_launch), chunks=nchunks)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=int(events), desc="escapes", unit="esc", dynamic_ncols=True, leave=False)
    try:
        run = run_to_target(sim, events=int(events), max_steps=max_steps, min_steps=min_steps, relax=relax,
                            bar=bar)
    finally:
        if bar is not None:
            bar.close()
        sim.close()
    result = _result(sim, run, min_time=min_time, wall=time.perf_counter() - t0, sizing=sizing)
    if run.status == "interrupted":
        raise SimulationInterrupted(result)
    return result


#: ``info["kernel"]``: which escape kernel drew the noise.
_KERNEL_NAMES = {LANES_OFF: "scalar", LANES_POLY: "lanes", LANES_LIBM: "lanes-libm"}


def _result(sim: EscapeSimulation, run: Run, *, min_time: float, wall: float,
            sizing=None) -> SimulationResult:
    """The ``SimulationResult`` of a finished run: escape times per particle, the censoring-aware
    estimate of ``T`` and the launch facts."""
    import warp as wp

    problem = sim.problem
    order = np.argsort(run.pids, kind="stable")  # per particle, chronological (buffer order)
    escape_times = run.steps[order].astype(np.float64) * problem.dt
    total_time = run.particle_steps * problem.dt
    mean_time, stderr = censored_exponential_mle(total_time, run.events)
    naive = float(escape_times.mean()) if run.events else math.inf
    info = {
        "steps_per_launch": sim.steps_per_launch,
        "launches": sim.launches,
        "chunks": len(sim.chunks),
        "buffer_overflows": sim.overflows,
        # "lanes" (CPU, polynomial Box-Muller), "lanes-libm" or "scalar" (CUDA, and the CPU
        # cases the lanes kernel does not cover)
        "kernel": _KERNEL_NAMES.get(sim.lanes, f"lanes-{sim.lanes}"),
        "min_time": min_time,
        "min_time_effective": run.min_steps * problem.dt,
        "transient_time": transient_time(problem),
        "min_particle_time": float(run.step_counts.min() * problem.dt),
        "max_particle_time": float(run.step_counts.max() * problem.dt),
        "warp_version": wp.config.version,
        "numpy_version": np.__version__,
        "particle_steps_per_s": run.particle_steps / wall if wall > 0 else math.nan,
    }
    if sizing is not None:  # the default particle count, lowered by the start-up rule
        info["particles_sizing"] = sizing.record()
    return SimulationResult(
        problem=problem,
        escape_times=escape_times,
        mean_time=float(mean_time),
        stderr=float(stderr),
        naive_mean=naive,
        events=int(run.events),
        censored=int(run.censored),
        particle_steps=int(run.particle_steps),
        wall_s=float(wall),
        device=sim.device,
        seed=int(sim.seed),
        particles=int(sim.particles),
        status=run.status,
        info=info,
    )
