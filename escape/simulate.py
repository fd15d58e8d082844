"""Run the Warp escape kernel: ``simulate(problem, events=...)`` and its small driver class.

The driver follows Warp's examples: ``EscapeSimulation`` allocates everything in ``__init__``
(per-particle state, event buffers) and advances all particles by one launch in ``step()``;
the device comes from ``wp.ScopedDevice``. ``simulate`` runs launches until the escape target
is met and every particle has run at least ``min_time`` (start-up transient, below), or the
particle-step budget is spent (``_run_to_target``), and returns a ``SimulationResult``
(``_result``).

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
(see its docstring). Only points
with few escapes per particle pay for the rule; where ``events * T / particles`` exceeds
``min_time`` it costs nothing.

CPU parallelism
---------------
Warp's CPU device runs one launch on one thread. Warp releases the GIL during a CPU launch
(docs/performance.md), so on CPU the particles are split into ``chunks`` (default: the number
of available cores) launched from a thread pool. A particle's random numbers depend only on
``(seed, particle id, step)``, so the results do not depend on the chunking, the launch shape
or ``steps_per_launch``.
"""

from __future__ import annotations

import math
import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from .fit import censored_exponential_mle
from .kernels.cpu_lanes import LANES, LANES_LIBM, LANES_OFF, LANES_POLY
from .kernels.params import (
    LAWS,
    SCHEMES,
    SKELLAM_TABLE,
    SKELLAM_WIDE,
    STEP_PARAMS,
    WIDE_THRESHOLDS,
    EventBuffer,
    kernel_params,
)
from .kernels.potentials import KIND_CUBIC, KIND_HARMONIC
from .kernels.rng import POISSON_PTRS_MIN
from .noise import LAWS as NOISE_LAWS
from .problem import Problem
from .result import SimulationResult
from .timescales import DEFAULT_PARTICLES, TRANSIENT_FACTOR, default_min_time, transient_time

__all__ = [
    "simulate",
    "EscapeSimulation",
    "resolve_device",
    "transient_time",
    "default_min_time",
    "check_run_size",
    "MAX_PARTICLES",
    "MAX_EVENTS",
    "step_params",
    "make_step_params",
    "event_buffer",
    "poisson_thresholds",
    "skellam_pmf",
    "skellam_table",
    "skellam_wide_table",
    "bipoisson_regime",
    "exponential_regime",
    "exponential_constants",
    "TRANSIENT_FACTOR",
    "DEFAULT_PARTICLES",
]

#: Target particle-steps per launch (all chunks; about a second or less per launch on the CPU
#: and on one GPU). The default steps per launch depends only on this and the particle count,
#: so a seed gives the same run on any machine of the same device type.
_STEPS_PER_LAUNCH_TARGET = {"cpu": 1 << 24, "cuda": 1 << 34}

#: CPU lanes kernel (``kernels/cpu_lanes.py``: 16 particles per thread, vectorised) for the
#: cases it covers ('count', float32, cubic or harmonic potential, Poisson mean per step below
#: 10): ``ESCAPE_CPU_LANES=0`` turns it off (the scalar kernel, as on CUDA), ``2`` selects its
#: libm Box-Muller (bit for bit the scalar kernel; for tests and A/B benchmarks).
CPU_LANES = int(os.environ.get("ESCAPE_CPU_LANES", "1"))


def cpu_lanes_mode(problem: Problem, device: str, mode: int | None = None) -> int:
    """The lanes mode (``cpu_lanes.LANES_*``; ``LANES_OFF``: the scalar kernel) the simulator
    uses for ``problem`` on ``device``."""
    mode = CPU_LANES if mode is None else int(mode)
    ok = (device == "cpu" and problem.scheme == "count" and problem.precision == "float32"
          and problem.law == "poisson"
          and problem.potential.kind in (KIND_CUBIC, KIND_HARMONIC)
          and not uses_ptrs(problem.rate * problem.dt))
    return mode if ok else LANES_OFF


_MAX_STEPS_PER_LAUNCH = 100_000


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
#: Bytes per particle (state, counters, event buffers on the device and the host): for the
#: memory check.
_BYTES_PER_PARTICLE = 96


def _device_memory(device: str) -> float:
    """Memory of a Warp device in bytes (CPU: the host's physical memory)."""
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
    float type of ``precision``) from the model's numbers.

    Every derived constant is computed here once, in float64, and rounded once to the field's
    type (the fields: ``kernels.params.step_params_fields``). ``kind`` and ``(p0, p1)``: the
    potential (``Potential.kind``, ``Potential.params``; ``KIND_HARMONIC`` for the test
    oscillator); ``D``, ``lam``, ``rate``, ``sign``, ``law``, ``rate_back``, ``transmission``: the
    noise as in ``Problem`` (``lam``: the pulse amplitude, the mean one for ``exponential``;
    ``rate``: the pulse rate, the forward one ``Lf`` for ``bipoisson``, the attempt frequency
    ``f`` for ``binomial``). Use ``step_params`` for a ``Problem``.
    """
    if law not in LAWS:
        raise ValueError(f"law must be one of {sorted(LAWS)}, got {law!r}")
    # the law's mean current kappa_1 (the drift removes it) and the events a step draws
    # (pulses; binomial: clock attempts), from the one description of the law
    cls = NOISE_LAWS[law]
    given = {"rate_back": rate_back, "transmission": transmission}
    noise = cls(D=D, lam=lam, rate=rate, **{k: given[k] for k in cls.extra_fields})
    current, total = noise.current, noise.pulse_rate
    mu = total * dt  # events per step (Poisson mean of the count scheme)
    prm = STEP_PARAMS[_float_type(precision)]()
    prm.scheme = SCHEMES[scheme]
    prm.kind = int(kind)
    prm.law = LAWS[law]
    # integer inversion thresholds of a Poisson count (never exceeded where the law has none)
    thr = poisson_thresholds(mu) if law in ("poisson", "exponential") else (_NEVER,) * 4
    if law == "binomial":
        prm.ptrs = clock_regime(rate, dt)
    elif law == "bipoisson":
        prm.ptrs = bipoisson_regime(rate * dt, rate_back * dt)
    elif law == "exponential":
        prm.ptrs = exponential_regime(mu, thr)
    else:
        prm.ptrs = uses_ptrs(mu)
    prm.p0, prm.p1, prm.alpha, prm.dt = p0, p1, alpha, dt
    prm.g = math.sqrt(alpha * D * dt)  # Gaussian increment scale of a step
    prm.kick = sign * lam  # velocity jump of one pulse
    prm.drift = sign * current * dt  # bias removed per step
    # shot-noise velocity increment of a count step with j = 1, 2, 3 pulses
    prm.jump1, prm.jump2, prm.jump3 = (sign * (lam * j - current * dt) for j in (1, 2, 3))
    prm.x_exit, prm.x_min = x_exit, x_min
    prm.mu = mu
    prm.emu = math.exp(-mu)
    prm.thr0, prm.thr1, prm.thr2, prm.thr3 = thr
    prm.alpha_D = alpha * D
    prm.sdrift = sign * current
    prm.rate = total
    if law != "poisson":
        _set_law_fields(prm, law=law, lam=lam, rate=rate, rate_back=rate_back, transmission=transmission,
                        sign=sign, dt=dt, current=current, total=total)
    return prm


_NEVER = (1 << 32) - 1


def _word_threshold(p: float) -> int:
    """The largest word ``w`` with ``(w + 1/2) 2^-32 <= p`` (clipped to ``[0, 2^32 - 1]``): a word
    ``uw <= w`` has probability ``p`` (to 2^-32)."""
    return max(0, min(int(math.floor(p * 2.0**32 - 0.5)), _NEVER))


def skellam_pmf(m: int, mf: float, mb: float, emt: float) -> float:
    """``P(n_f - n_b = m)`` for Poisson counts of means ``mf, mb`` (``emt = exp(-mf) exp(-mb)``):
    the host twin of ``kernels.laws.skellam_pmf`` (the same series, the same order)."""
    a, b, am = (mf, mb, m) if m >= 0 else (mb, mf, -m)
    t = emt
    for i in range(am):
        t = t * a / float(i + 1)
    s = t
    ab = a * b
    j = 1
    while j < 1000 and t > 1.0e-17 * s:
        t = t * ab / (float(j) * float(j + am))
        s = s + t
        j += 1
    return s


def skellam_table(mf: float, mb: float) -> tuple[tuple[int, ...], float]:
    """Integer thresholds of the bipoisson 'count' scheme's net count ``m = n_f - n_b`` and the
    CDF at the table's end.

    The net counts in the order 0, +1, -1, ..., +6, -6 (``SKELLAM_TABLE`` of them,
    ``kernels.laws.skellam_value``): a word ``uw`` gives position ``i`` when ``thr_{i-1} < uw <= thr_i``
    (as ``poisson_thresholds``), and the device sums the CDF on from the returned ``cdf`` past the last.
    """
    emt = math.exp(-mf) * math.exp(-mb)
    cdf = 0.0
    thr = []
    for i in range(SKELLAM_TABLE):
        m = 0 if i == 0 else ((i + 1) // 2 if i % 2 else -((i + 1) // 2))
        cdf = cdf + skellam_pmf(m, mf, mb, emt)
        thr.append(min(int(math.floor(cdf * 2.0**32 - 0.5)), _NEVER))
    return tuple(thr), cdf


#: Largest probability per step that the net count of a bipoisson 'count' step falls outside
#: the 13-entry table around 0 (``skellam_table``) before the kernel switches to the wide table
#: around the mean (``bipoisson_regime``): beyond it the float64 series of the table's tail would
#: run in a noticeable fraction of the warps (docs/laws.md, "Speed of the laws in these runs").
SKELLAM_WIDE_TAIL = 1.0e-5


def bipoisson_regime(mf: float, mb: float) -> int:
    """The bipoisson law's count-scheme regime (its kernels' ``ptrs``) for means ``mf, mb`` per
    step: 1 (both counts by their own draws) from ``POISSON_PTRS_MIN`` pulses per step, else 0
    (the 13-entry table around 0) while it leaves at most ``SKELLAM_WIDE_TAIL`` outside, else 2
    (the wide table around the mean, ``skellam_wide_table``)."""
    if uses_ptrs(mf + mb):
        return 1
    return 0 if 1.0 - skellam_table(mf, mb)[1] <= SKELLAM_WIDE_TAIL else 2


def skellam_wide_table(mf: float, mb: float) -> tuple[tuple[int, ...], int, float, float]:
    """The bipoisson wide table: ``(thresholds, lo, F(lo), F(lo + SKELLAM_WIDE - 1))``.

    ``F`` is the net count's CDF; the thresholds are the word bounds ``floor(F(m) 2^32 - 1/2)``
    for ``m = lo, ..., lo + SKELLAM_WIDE - 1``, so that a word ``uw`` exceeding ``n`` of them
    (``0 < n < SKELLAM_WIDE``) is the net count ``lo + n``, the natural-order inversion of its
    uniform (``kernels.laws.skellam_wide``; ``n = 0``: ``m <= lo``, found by the series). ``lo`` is
    ``round(mf - mb) - 17``, or above it the first ``m`` whose ``F(m)`` some word's uniform
    reaches (``F(m) 2^32 >= 1/2``), so that no threshold stands for a CDF no word lies below.
    ``F(lo)`` sums the series of ``skellam_pmf`` from far below (terms below 1e-30 of the first
    are dropped)."""
    emt = math.exp(-mf) * math.exp(-mb)
    m0 = int(round(mf - mb)) - 17
    # the left tail at m0, summed upwards from where its terms vanish
    left, m = [], m0
    while True:
        t = skellam_pmf(m, mf, mb, emt)
        left.append(t)
        if t < 1.0e-300 or (len(left) > 1 and t < 1.0e-30 * left[0]):
            break
        m -= 1
    cdf = math.fsum(reversed(left))
    lo = m0
    while cdf * 2.0**32 < 0.5:
        lo += 1
        cdf = cdf + skellam_pmf(lo, mf, mb, emt)
    F = [cdf]  # noqa: N806
    for j in range(1, SKELLAM_WIDE):
        cdf = cdf + skellam_pmf(lo + j, mf, mb, emt)
        F.append(cdf)
    return tuple(_word_threshold(f) for f in F), lo, F[0], F[-1]


def _set_law_fields(prm, *, law: str, lam: float, rate: float, rate_back: float, transmission: float,
                    sign: int, dt: float, current: float, total: float) -> None:
    """The fields of the laws beyond Poisson (``kernels/laws.py`` reads them) on ``prm``."""
    prm.jm1, prm.jm2, prm.jm3 = (sign * (-lam * j - current * dt) for j in (1, 2, 3))
    for i in range(SKELLAM_TABLE):
        setattr(prm, f"lt{i}", _NEVER)
    prm.thr_mark = _NEVER
    prm.cdf_tab = 1.0
    prm.mf, prm.mb = rate * dt, rate_back * dt
    prm.emf, prm.emb = math.exp(-prm.mf), math.exp(-prm.mb)
    prm.wlo, prm.wcdf_lo, prm.wcdf_hi = 0, 0.0, 1.0
    prm.wt = WIDE_THRESHOLDS(*((_NEVER,) * SKELLAM_WIDE))
    if law == "bipoisson":
        if prm.ptrs == 0:
            thr, prm.cdf_tab = skellam_table(rate * dt, rate_back * dt)
            for i, w in enumerate(thr):
                setattr(prm, f"lt{i}", w)
        elif prm.ptrs == 2:
            wt, prm.wlo, prm.wcdf_lo, prm.wcdf_hi = skellam_wide_table(rate * dt, rate_back * dt)
            prm.wt = WIDE_THRESHOLDS(*wt)
        # exact scheme: a pulse is backward when its mark word exceeds thr_mark
        prm.thr_mark = _word_threshold(rate / total) if total > 0 else _NEVER
    prm.period = 1.0 / rate if (law == "binomial" and rate > 0) else 1.0e300
    prm.tprob = transmission
    prm.bn0, prm.bp0, prm.bp1 = 0, 0.0, 0.0
    if law == "binomial":
        # an attempt fires when its word exceeds thr_mark (probability tau)
        prm.thr_mark = _word_threshold(1.0 - transmission)
        if prm.ptrs:
            prm.bn0, prm.bp0, prm.bp1 = binomial_mode_pmfs(rate * dt, transmission)
    (prm.ek, prm.ec1, prm.ec2, prm.ew0, prm.eh0, prm.ew2h, prm.eo1, prm.eo2, prm.e2w, prm.ethr,
     prm.ethr1) = (exponential_constants(sign * lam, prm.thr0, prm.thr1, prm.thr2, float(prm.drift))
                   if law == "exponential" else (0.0,) * 6 + (0, 0, 0, _NEVER, _NEVER))


#: the fewest words of an interval whose position is a uniform for an exponential amplitude
#: (``exponential_constants``): 24 bits, a float32 uniform's resolution
EXPONENTIAL_MIN_WIDTH = 2**24

#: the cost of ``kernels.laws.gamma2_survival_inverse`` relative to the fresh-word path of
#: ``gamma_words`` (a Philox call: about 40-45 against 90 instructions, SASS sm_90 float32)
GAMMA2_INVERSION_COST = 0.5


def gamma2_inversion_pays(mu: float, warp: int = 32) -> bool:
    """Whether the exponential 'count' kernel should invert ``Gamma(2)`` for ``N = 2`` beside a
    partner step with pulses (``kernels.laws.gamma2_survival_inverse``) rather than draw fresh
    words, at ``mu`` pulses per step. A branch costs a warp when any of its ``warp`` threads
    takes it: per step the inversion is taken with ``a = 1 - (1 - p_i)^warp`` (``p_i = P(N = 2)
    P(N >= 1)``), fresh words then still with ``b`` (``N >= 3`` alone), against ``c`` (either)
    without it; the inversion pays when ``GAMMA2_INVERSION_COST a + b < c``, i.e. below about
    0.59 pulses per step (at 0.18, issue 14's benchmark, ``0.06 < 0.09``; at 1, ``1.42 > 1.00``:
    there nearly every warp holds an ``N >= 3`` as well, so the inversion would add to the
    Philox call instead of replacing it). ``exponential_regime`` then picks the kernel regime
    ``ptrs = 2`` (the inversion compiled in); measured on one H100 (docs/performance.md) the
    inversion gains 5-11% at 0.29-0.58 pulses per step and loses 2% at 0.67, 14-15% at 1-2."""
    if mu <= 0.0:
        return False
    p0 = math.exp(-mu)
    pi = p0 * mu * mu / 2.0 * (1.0 - p0)
    p3 = max(1.0 - p0 * (1.0 + mu + mu * mu / 2.0), 0.0)
    a, b, c = (1.0 - (1.0 - p) ** warp for p in (pi, p3, pi + p3))
    return GAMMA2_INVERSION_COST * a + b < c


def exponential_word_bound(thr0: int, thr1: int, thr2: int) -> int:
    """``ethr`` of ``exponential_constants``: the words up to which the exponential 'count' kernel
    takes a pulse's uniforms from the words' positions in their intervals (``[0, thr0]``,
    ``(thr0, thr1]``, ``(thr1, thr2]`` for ``N = 0, 1, 2``): ``thr2``, lowered to ``thr1`` unless
    the ``N = 2`` and ``N = 0`` intervals hold ``EXPONENTIAL_MIN_WIDTH`` words each, and to
    ``thr0`` unless the ``N = 1`` interval does."""
    if thr1 - thr0 < EXPONENTIAL_MIN_WIDTH:
        return thr0
    return thr2 if min(thr0 + 1, thr2 - thr1) >= EXPONENTIAL_MIN_WIDTH else thr1


def exponential_regime(mu: float, thr: tuple[int, ...]) -> int:
    """The exponential law's count-scheme regime (its kernels' ``ptrs``) at ``mu`` pulses per step
    with the Poisson thresholds ``thr`` (``poisson_thresholds(mu)``): 1 for the rejection sampler
    (``uses_ptrs``); 2 where ``N = 2`` beside a partner step with pulses inverts ``Gamma(2)``
    (``kernels.laws.gamma2_survival_inverse``): every interval holds a uniform's words
    (``exponential_word_bound`` is ``thr2``) and ``gamma2_inversion_pays(mu)``; 0 otherwise."""
    if uses_ptrs(mu):
        return 1
    return 2 if exponential_word_bound(*thr[:3]) == thr[2] and gamma2_inversion_pays(mu) else 0


def exponential_constants(kick: float, thr0: int, thr1: int, thr2: int,
                          drift: float = 0.0) -> tuple:
    """The exponential law's 'count' constants ``(ek, ec1, ec2, ew0, eh0, ew2h, eo1, eo2, e2w, ethr,
    ethr1)`` for a pulse ``kick``, the Poisson thresholds ``thr0..thr2`` (``poisson_thresholds``)
    and the step's ``drift`` (``kernels.laws.exponential_jump``).

    The words of ``N = 0, 1, 2`` pulses are ``[0, thr0]``, ``(thr0, thr1]``, ``(thr1, thr2]``, of
    ``W_0, W_1, W_2`` words. A word ``d`` words into the ``N = 1`` interval (``1 <= d <= W_1``)
    stands for the uniform ``u = (2d - 1)/(2 W_1)`` and the shot-noise part of its step ``kick (-ln
    u) - drift = ek log2(2d - 1) + ec1`` with ``ek = -kick ln 2`` and ``ec1 = kick ln(2 W_1) -
    drift``; the kernel forms ``2d - 1 = 2 uw + eo1`` in uint32 with ``eo1 = -(2 thr0 + 1) mod
    2^32`` (exact: ``2 W_1 < 2^32``). ``N = 2`` beside a partner step without pulses: ``-ln(u_2
    u_0)`` with ``u_2 = (2 d_2 - 1)/(2 W_2)`` (``eo2 = -(2 thr1 + 1) mod 2^32``, ``ec2 = kick ln(2
    W_2) - drift``) and the partner's ``u_0 = (up + 1/2)/W_0 = up ew0 + eh0`` (``ew0 = 1/W_0``,
    ``eh0 = ew0/2``). ``N = 2`` beside a partner with pulses: ``Gamma(2)`` by inverting its
    survival function at ``u_2`` (``kernels.laws.gamma2_survival_inverse``), from ``ms = 2 d_2 - 1``
    and ``e2w - ms`` with ``e2w = 2 W_2``, ``ew2h = 1/(2 W_2)``. ``ec1``, ``ec2`` are ``-drift``
    (``ew2h`` 0) for an empty interval. ``ethr``
    (``exponential_word_bound``): the words up to which the kernel takes a pulse's uniforms from
    those positions (``N = 1`` from its own word, ``N = 2`` beside a partner step without pulses
    from the two words); above ``ethr`` the amplitudes come from fresh words; ``ethr1 = min(thr1,
    ethr)``. (``N = 2`` beside a partner with pulses inverts ``Gamma(2)`` in the kernel regime
    ``ptrs = 2``, which ``exponential_regime`` picks.)"""
    w0, w1, w2 = thr0 + 1, thr1 - thr0, thr2 - thr1
    ethr = exponential_word_bound(thr0, thr1, thr2)
    mod = 1 << 32
    ec1, ec2 = ((kick * math.log(2.0 * w) if w > 0 else 0.0) - drift for w in (w1, w2))
    return (-kick * math.log(2.0), ec1, ec2, 1.0 / w0, 0.5 / w0, 0.5 / w2 if w2 > 0 else 0.0,
            -(2 * thr0 + 1) % mod, -(2 * thr1 + 1) % mod, (2 * w2) % mod, ethr, min(thr1, ethr))


def step_params(problem: Problem):
    """The kernels' step parameters for ``problem`` (``make_step_params``)."""
    pot = problem.potential
    p0, p1 = pot.params
    return make_step_params(problem.precision, scheme=problem.scheme, kind=pot.kind, p0=p0, p1=p1,
                            alpha=problem.alpha, D=problem.D, lam=problem.lam, rate=problem.rate,
                            sign=problem.sign, dt=problem.dt, x_exit=problem.x_exit, x_min=pot.x_min,
                            law=problem.law, rate_back=problem.rate_back, transmission=problem.transmission)


def event_buffer(capacity: int, device: str, count=None) -> EventBuffer:
    """An event buffer (``kernels.params.EventBuffer``) of ``capacity`` slots on ``device``, with
    the counter ``count`` (a 1-element int32 array; default a new zeroed one)."""
    import warp as wp

    ev = EventBuffer()
    ev.count = wp.zeros(1, dtype=wp.int32, device=device) if count is None else count
    ev.pid = wp.empty(int(capacity), dtype=wp.int32, device=device)
    ev.steps = wp.empty(int(capacity), dtype=wp.int64, device=device)
    ev.capacity = int(capacity)
    return ev


def poisson_thresholds(mu: float) -> tuple[int, int, int, int]:
    """Integer inversion thresholds of the 'count' scheme for ``n ~ Poisson(mu)`` per step.

    The kernel draws one 32-bit word ``uw``; float64 inversion of ``u = (uw + 1/2) 2^-32``
    gives ``n <= j`` exactly when ``u <= F(j)``, i.e. ``uw <= floor(F(j) 2^32 - 1/2)``, with
    the CDF ``F`` summed as the device's sequential inversion sums it. Returns those bounds
    for ``j = 0..3`` as unsigned 32-bit values; ``(2^32 - 1,) * 4`` (never exceeded) when
    ``mu = 0`` (no pulse ever) and for ``mu >= POISSON_PTRS_MIN``, where every count comes
    from the rejection sampler and the thresholds are not used.
    """
    never = (1 << 32) - 1
    if mu <= 0.0 or uses_ptrs(mu):
        return (never,) * 4
    p = cdf = math.exp(-mu)
    out = []
    for j in range(4):
        if j:
            p = p * mu / j
            cdf = cdf + p
        out.append(min(int(math.floor(cdf * 2.0**32 - 0.5)), never))
    return tuple(out)


def uses_ptrs(mu: float) -> int:
    """1 when the count scheme's Poisson mean per step needs the rejection sampler, else 0."""
    return int(mu >= float(POISSON_PTRS_MIN))


def binomial_mode_pmfs(attempts: float, tau: float) -> tuple[int, float, float]:
    """``(n0, P0, P1)`` for a binomial clock of ``attempts = f dt`` per step: a step holds ``n0``
    or ``n0 + 1`` attempts (``n0 = ceil(f dt) - 1``: with the next attempt ``t`` in ``(0, 1/f]``
    after the step's start, the attempts ``t + j/f < dt``), and ``P0``, ``P1`` are the
    probabilities of the modes ``floor((n + 1) tau)`` of ``Binomial(n, tau)`` for ``n = n0, n0 + 1``,
    where the kernel's inversion (``kernels.laws.binomial_inversion``) starts."""
    n0 = max(int(math.ceil(attempts)) - 1, 0)

    def mode_pmf(n: int) -> float:
        m0 = min(int(math.floor(float(n + 1) * tau)), n)
        return math.comb(n, m0) * tau**m0 * (1.0 - tau) ** (n - m0)

    return n0, mode_pmf(n0), mode_pmf(n0 + 1)


def clock_regime(rate: float, dt: float) -> int:
    """The binomial law's count-scheme regime (its kernels' ``ptrs``): 0 when the clock's period
    ``1/f`` exceeds the step (with a margin of 1e-9, so that ``floor((dt - tau) f)`` is 0 in
    float64 as well), so that a step holds at most one attempt; 1 otherwise."""
    return int(not (rate <= 0.0 or 1.0 / rate > dt * (1.0 + 1e-9)))


def _default_chunks(device: str) -> int:
    if device != "cpu":
        return 1
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - non-Linux
        n = os.cpu_count() or 1
    return max(1, min(n, 16))


# ----------------------------------------------------------------------------- driver


class _Chunk:
    """State and event buffer of particles ``pid0 .. pid0 + n - 1`` on one device."""

    def __init__(self, wp, T, n: int, pid0: int, device: str, capacity: int):
        self.n = n
        self.pid0 = pid0
        self.device = device
        self.x = wp.empty(n, dtype=T, device=device)
        self.y = wp.empty(n, dtype=T, device=device)
        self.step = wp.zeros(n, dtype=wp.int64, device=device)
        self.start = wp.zeros(n, dtype=wp.int64, device=device)  # step of the last (re)start
        self.tau = wp.empty(n, dtype=wp.float64, device=device)
        self.ev = event_buffer(capacity, device)
        # Events accumulate on the host until drained, in buffers reused between launches and
        # grown by doubling; on CUDA they are page-locked and filled by DMA straight from the
        # device buffer (fresh host arrays per launch cost mostly page faults:
        # docs/performance.md, version 6).
        self.cuda = device != "cpu"
        self.h_count = wp.zeros(1, dtype=wp.int32, device="cpu", pinned=self.cuda)
        self.acc_n = 0
        self.acc_pid = wp.empty(4096, dtype=wp.int32, device="cpu", pinned=self.cuda)
        self.acc_steps = wp.empty(4096, dtype=wp.int64, device="cpu", pinned=self.cuda)

    def grow_events(self, capacity: int) -> None:
        """A larger event buffer (same counter), for the next launch."""
        self.ev = event_buffer(capacity, self.device, count=self.ev.count)

    def read_events(self, wp) -> int:
        """Append the last launch's events (the first ``min(recorded, capacity)``) to the host
        buffers; returns ``recorded`` (more than ``capacity``: some particles are parked).
        Waits for the launch to finish."""
        ev = self.ev
        if self.cuda:
            wp.copy(self.h_count, ev.count)
            wp.synchronize_stream(ev.count.device.stream)
            recorded = int(self.h_count.numpy()[0])
        else:
            recorded = int(ev.count.numpy()[0])
        m = min(recorded, ev.capacity)
        if m == 0:
            return recorded
        need = self.acc_n + m
        if need > self.acc_pid.shape[0]:
            size = max(need, 2 * self.acc_pid.shape[0])
            for name, dtype in (("acc_pid", wp.int32), ("acc_steps", wp.int64)):
                new = wp.empty(size, dtype=dtype, device="cpu", pinned=self.cuda)
                new.numpy()[: self.acc_n] = getattr(self, name).numpy()[: self.acc_n]
                setattr(self, name, new)
        if self.cuda:
            wp.copy(self.acc_pid, ev.pid, dest_offset=self.acc_n, count=m)
            wp.copy(self.acc_steps, ev.steps, dest_offset=self.acc_n, count=m)
            wp.synchronize_stream(ev.count.device.stream)
        else:
            self.acc_pid.numpy()[self.acc_n:need] = ev.pid.numpy()[:m]
            self.acc_steps.numpy()[self.acc_n:need] = ev.steps.numpy()[:m]
        self.acc_n = need
        return recorded

    def take_events(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the accumulated events, in the order recorded; empties the buffers."""
        n, self.acc_n = self.acc_n, 0
        return self.acc_pid.numpy()[:n].copy(), self.acc_steps.numpy()[:n].copy()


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

    The step parameters of the kernels are in ``params`` (``step_params(problem)``). After
    ``step()``, ``drain()`` returns the escapes recorded since the last drain as
    ``(particle ids int32, steps since restart int64)``.
    """

    def __init__(self, problem: Problem, *, particles: int, device: str, seed: int = 0,
                 steps_per_launch: int = 1000, chunks: int | None = None,
                 capacity: int | None = None, lanes: int | None = None):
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
        self.params = prm = step_params(problem)
        nchunks = _default_chunks(device) if chunks is None else int(chunks)
        nchunks = max(1, min(nchunks, self.particles))
        bounds = np.linspace(0, self.particles, nchunks + 1).astype(np.int64)
        self.launches = 0
        self.overflows = 0
        self.lanes = cpu_lanes_mode(problem, device, lanes)
        self._escape_kernel = ek.escape_kernel(T, prm.scheme, prm.kind, prm.ptrs, self.lanes, prm.law)
        self._kernel_params = kernel_params(prm)  # the struct of the escape kernel's law
        # load (compile) it here, not concurrently from the launch threads
        wp.load_module(self._escape_kernel.module, device=device)
        with wp.ScopedDevice(device):
            self.chunks = []
            for c in range(nchunks):
                n = int(bounds[c + 1] - bounds[c])
                cap = max(1024, 2 * n) if capacity is None else max(1, int(capacity))
                ch = _Chunk(wp, T, n, int(bounds[c]), device, cap)
                wp.launch(ek.OVERLOADS[T]["init"], dim=n,
                          inputs=[ch.x, ch.y, ch.step, ch.tau, prm, ch.pid0, wp.uint32(self.seed)])
                self.chunks.append(ch)
            wp.synchronize_device(device)
        self._pool = ThreadPoolExecutor(max_workers=nchunks) if (nchunks > 1 and device == "cpu") else None

    # -- launching ----------------------------------------------------------------------
    def _launch(self, ch: _Chunk, n_steps: int) -> int:
        wp = self.wp
        with wp.ScopedDevice(self.device):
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
    return int(min(max(spl, 100), _MAX_STEPS_PER_LAUNCH))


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
        CUDA 2^20).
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
    """
    if not isinstance(problem, Problem):
        raise ValueError(f"problem must be a Problem, got {type(problem).__name__}")
    if max_steps is not None and not (isinstance(max_steps, (int, np.integer)) and max_steps >= 1):
        raise ValueError(f"max_steps must be an integer >= 1 or None, got {max_steps!r}")
    dev = resolve_device(device)
    kind = "cpu" if dev == "cpu" else "cuda"
    if particles is None:
        particles = DEFAULT_PARTICLES[kind]
    check_run_size(particles, events, dev)  # both counts' bounds, and the device's memory
    nchunks = _default_chunks(dev) if chunks is None else int(chunks)
    if steps_per_launch is None:
        steps_per_launch = _default_steps_per_launch(dev, int(particles))
    relax = min_time is None  # the default rule may relax where T itself is short (_run_to_target)
    if min_time is None:
        min_time = default_min_time(problem)
    min_time = float(min_time)
    if not (math.isfinite(min_time) and min_time >= 0.0):
        raise ValueError(f"min_time must be finite and >= 0, got {min_time!r}")
    min_steps = int(math.ceil(min_time / problem.dt - 1e-9)) if min_time > 0 else 0

    t0 = time.perf_counter()
    sim = EscapeSimulation(problem, particles=int(particles), device=dev, seed=int(seed),
                           steps_per_launch=int(steps_per_launch), chunks=nchunks)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=int(events), desc="escapes", unit="esc", dynamic_ncols=True, leave=False)
    try:
        run = _run_to_target(sim, events=int(events), max_steps=max_steps, min_steps=min_steps, relax=relax,
                             bar=bar)
    finally:
        if bar is not None:
            bar.close()
        sim.close()
    return _result(sim, run, min_time=min_time, wall=time.perf_counter() - t0)


@dataclass
class _Run:
    """What the stopping-rule loop leaves for the result builder."""

    pids: np.ndarray  # int32 (escapes,): the particle of each escape, in drain order
    steps: np.ndarray  # int64 (escapes,): steps from its restart to its crossing
    events: int
    particle_steps: int  # total over all particles
    status: str  # "complete" or "budget"
    min_steps: int  # the start-up-transient rule's steps per particle, as finally applied
    censored: int  # particles in flight at the end
    step_counts: np.ndarray  # int64 (particles,): steps each particle ran


def _run_to_target(sim: EscapeSimulation, *, events: int, max_steps: int | None, min_steps: int, relax: bool,
                   bar=None) -> _Run:
    """Launch until ``events`` escapes are recorded and every particle has run ``min_steps``
    steps (status ``"complete"``), or until ``max_steps`` particle-steps are spent
    (``"budget"``). ``relax``: ``min_steps`` is the default rule, which may relax where ``T``
    is short (below). ``bar``: a tqdm bar to update, or None."""
    from .stopping import StopRule

    dt = sim.problem.dt
    rule = StopRule(events=events, max_steps=max_steps, min_steps=min_steps, relax=relax,
                    particles=sim.particles, steps_per_launch=sim.steps_per_launch, dt=dt)
    all_pids: list[np.ndarray] = []
    all_steps: list[np.ndarray] = []
    while True:
        counts = sim.step_counts()
        n = rule.next_steps(int(counts.sum()), int(counts.min()))
        if n is None:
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
    n_events, particle_steps, status, min_steps = (rule.n_events, rule.particle_steps, rule.status,
                                                   rule.min_steps)
    return _Run(
        pids=np.concatenate(all_pids) if all_pids else np.zeros(0, np.int32),
        steps=np.concatenate(all_steps) if all_steps else np.zeros(0, np.int64),
        events=n_events, particle_steps=particle_steps, status=status, min_steps=min_steps,
        censored=sim.in_flight(), step_counts=sim.step_counts(),
    )


#: ``info["kernel"]``: which escape kernel drew the noise.
_KERNEL_NAMES = {LANES_OFF: "scalar", LANES_POLY: "lanes", LANES_LIBM: "lanes-libm"}


def _result(sim: EscapeSimulation, run: _Run, *, min_time: float, wall: float) -> SimulationResult:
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
