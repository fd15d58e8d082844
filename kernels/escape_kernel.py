"""The escape kernel (one thread per particle, many steps per launch) and its helpers.

Per-particle state lives in arrays that persist between launches and in registers during
one: position ``x``, velocity ``y`` (float32 or float64), the particle's int64 step index
``step`` (never reset: it is also the RNG counter), the step of its last (re)start ``start``
and ``tau``, the float64 time to the next pulse ('exact' scheme).

An escape is the first crossing ``x >= x_exit``. The kernel appends ``(particle, steps since
the restart)`` to an event buffer through ``wp.atomic_add`` on a counter and restarts the
particle at ``(x_min, 0)`` (renewal). The step of the last restart, ``start``, is read and
written in memory only when a particle escapes, so the hot loop keeps no register (and no
select) for it. If the buffer is full, the particle stops where it is (past ``x_exit``, its step
index frozen) and records the escape at the start of the next launch, after the host has
drained the buffer: nothing is lost and no time is counted twice. Time is an integer step
count throughout; the host multiplies by ``dt`` in float64.

Besides the state arrays, every kernel takes the step parameters ``prm`` (a
``params.STEP_PARAMS[T]`` struct) and, where it records escapes, the event buffer ``ev``
(``params.EventBuffer``); both are built on the host by ``escape.simulate``.

Kernels:

- ``init_kernel``: particles at ``(x_min, 0)``, step 0, first waiting time drawn.
- ``escape_kernel(T, scheme, kind, ptrs)``: advance every particle by ``n_steps`` steps
  (fewer if blocked); built per (scheme, potential, Poisson regime) so that each variant
  compiles only its own code (``make_escape_kernel``). The potential ``KIND_WASHBOARD_RAMP``
  builds the switching mode: the tilt ramps in time (``integrator.tilt_at``) and an escaped
  particle stops at its first crossing (no renewal, no event; ``escape.switching``).
- ``moments_kernel``: run without exit (e.g. the harmonic test potential) and accumulate
  per-particle power sums of ``x`` and ``y`` every ``stride`` steps (stationary moments).

Generic arguments (``Any``: the state arrays and ``prm``) are resolved per float type by the
overloads in ``OVERLOADS`` and ``escape_kernel``.
"""

import os
from typing import Any

import warp as wp

from . import cpu_lanes
from .cpu_lanes import LANES_OFF, LANES_REGIMES
from .laws import advance, advance_law, advance_table, pulse_jump  # noqa: F401 - pulse_jump: re-exported
from .params import (
    LAW_BINOMIAL,
    LAW_BIPOISSON,
    LAW_POISSON,
    LAWS,
    POISSON_TABLE,
    SCHEME_COUNT,
    SCHEME_EXACT,
    STEP_PARAMS,
    EventBuffer,
    kernel_structs,
)
from .potentials import KIND_CUBIC, KIND_HARMONIC, KIND_WASHBOARD, KIND_WASHBOARD_RAMP, potential_dU
from .rng import (  # noqa: F401 - pulse_count: re-exported
    TAG_INIT,
    TAG_STEP,
    exponential,
    normal_pair,
    pulse_count,
    random_bits,
    stream_key,
    uniform_open,
)

#: CUDA builds of this module use fast math (``__logf``, ``__sinf``, ``__cosf``, approximate
#: ``sqrt`` and division), which makes the Box-Muller transform cheap (docs/performance.md).
#: The physics tests pass with it on the GPU; ``ESCAPE_FAST_MATH=0`` turns it off (for A/B
#: benchmarks). Warp's CPU builds ignore the option.
FAST_MATH = os.environ.get("ESCAPE_FAST_MATH", "1") != "0"
wp.set_module_options({"fast_math": FAST_MATH})

#: Register cap of the CUDA escape kernels (``__maxnreg__``; 0: the compiler's choice).
#: Occupancy steps at 80 (3 blocks of 256 threads per SM), 64 (4) and 40 (6) registers; the
#: default 64 spills nothing in the step loop (the register scan: docs/performance.md).
#: ``ESCAPE_MAX_REGISTERS`` overrides it (for A/B benchmarks).
MAX_REGISTERS = int(os.environ.get("ESCAPE_MAX_REGISTERS", "64"))

#: Number of power sums accumulated by ``moments_kernel``:
#: x, x^2, x^3, x^4, y, y^2, y^3, y^4, x*y.
N_SUMS = 9
#: One particle's power sums in ``moments_kernel`` (float64, in the order of ``sums``).
PowerSums = wp.types.vector(length=N_SUMS, dtype=wp.float64)


@wp.func
def draw_pair(key: wp.vec3ui, m: wp.int64, like: Any):
    """Random numbers of steps ``2m`` and ``2m + 1``: normals ``zA, zB``, uniform words ``uA, uB``."""
    r = random_bits(key, m, TAG_STEP, wp.uint32(0))
    za, zb = normal_pair(r[0], r[1], like)
    return za, zb, r[2], r[3]


@wp.kernel(enable_backward=False)
def init_kernel(x: wp.array(dtype=Any), y: wp.array(dtype=Any), step: wp.array(dtype=wp.int64),
                tau: wp.array(dtype=wp.float64), prm: Any, pid0: int, seed: wp.uint32):
    """Particles ``pid0 + tid`` at ``(prm.x_min, 0)``, step 0, first waiting time to a pulse drawn
    (``1e300``: no shot noise; binomial law: the time to the clock's first attempt, uniform in
    ``[0, period)``, the particle's phase)."""
    tid = wp.tid()
    key = stream_key(pid0 + tid, seed)
    x0 = prm.x_min
    x[tid] = x0
    y[tid] = type(x0)(0.0)
    step[tid] = wp.int64(0)
    t = wp.float64(1.0e300)
    if prm.rate > wp.float64(0.0):
        r = random_bits(key, wp.int64(0), TAG_INIT, wp.uint32(0))
        t = exponential(r[0], prm.rate)
        if prm.law == LAW_BINOMIAL:
            t = uniform_open(r[0], wp.float64(0.0)) * prm.period
    tau[tid] = t


def make_escape_kernel(SCHEME: int, KIND: int, PTRS: int, MAXREG: int = 0, LANES: int = LANES_OFF,  # noqa: N803
                       LAW: int = LAW_POISSON):  # noqa: N803
    """The escape kernel specialised for one scheme, one potential, one Poisson regime and one
    shot-noise law.

    ``SCHEME`` (``SCHEME_*``), ``KIND`` (the potential, ``potentials.KIND_*``) and ``PTRS`` (1:
    the count scheme's mean per step is ``>= POISSON_PTRS_MIN``, every count comes from the
    rejection sampler; 0: integer inversion thresholds; Poisson 2, ``POISSON_TABLE``: the wide
    table, ``laws.advance_table``, on a ``POISSON_TABLE_PARAMS`` struct) are fixed when the
    kernel is built, so only the code of that case is compiled in: fewer instructions per step
    and fewer registers per thread (higher occupancy). The kernel ignores ``prm.scheme``, ``prm.kind`` and
    ``prm.ptrs``; the host picks the kernel from them (``escape_kernel``).

    The step loop is unrolled by two: one Philox call gives the normals and uniform words of
    the pair of steps ``(2m, 2m + 1)``. A launch that starts at an odd step (a particle that
    was parked on a full buffer) first takes one step alone, and an odd ``n_steps`` ends with
    one; the random numbers of step ``k`` are the same whatever the launch shape. Escapes are
    recorded where they happen, inside the loop: leaving the loop to record one (and
    re-entering it) made the escaped thread wait, on the GPU, for the rest of its warp to
    finish the launch (docs/performance.md, version 4). ``MAXREG`` caps the registers of the
    CUDA build (0: no cap).

    ``LANES`` (CPU only; 'count', float32, cubic or harmonic, ``PTRS = 0``; the modes
    ``cpu_lanes.LANES_*``): ``LANES_POLY``
    builds the lanes kernel instead, one thread per ``cpu_lanes.LANES`` particles, whose
    regular particles go through the vectorised ``cpu_lanes.advance_lanes`` and the others
    (parked, odd step index, the odd last step) through the scalar ``run_particle``;
    ``LANES_LIBM`` the same with libm's Box-Muller (bit-for-bit equal to the scalar kernel, for
    the tests); ``LANES_PROBE`` (tests) stores the normals of each particle's next pair in
    ``x, y`` instead of advancing. Launch it with ``dim = ceil(n / cpu_lanes.LANES)``.

    ``LAW`` (``params.LAW_*``): the shot-noise law. The Poisson law's step is ``advance``; the
    others' is ``laws.advance_law`` (``PTRS = 1`` where their pulses per step need the
    large-mean samplers); the lanes kernel covers the Poisson law only.
    """
    SC, KD, PT, LW = SCHEME, KIND, PTRS, LAW  # noqa: N806 - short names for wp.static below

    @wp.func
    def exited(xi: Any, yi: Any, k: wp.int64, prm: Any, pid: int, start: wp.array(dtype=wp.int64), tid: int,
               ev: EventBuffer):
        """Record an escape at step ``k`` if ``xi >= x_exit`` and restart the particle; returns
        ``(x, y, blocked)``, ``blocked = 1`` (state kept) when the buffer is full."""
        if xi >= prm.x_exit:
            slot = wp.atomic_add(ev.count, 0, 1)
            if slot < ev.capacity:
                ev.pid[slot] = pid
                ev.steps[slot] = k - start[tid]
                start[tid] = k
                return prm.x_min, type(xi)(0.0), wp.int32(0)
            return xi, yi, wp.int32(1)
        return xi, yi, wp.int32(0)

    if KD == KIND_WASHBOARD_RAMP:
        @wp.func
        def exited(xi: Any, yi: Any, k: wp.int64, prm: Any, pid: int, start: wp.array(dtype=wp.int64),  # noqa: F811
                   tid: int, ev: EventBuffer):
            """The switching mode's exit (no renewal, nothing recorded): a particle at ``xi >=
            x_exit`` stops there, its step index frozen at its first crossing, in this launch and
            every later one (``escape.switching`` reads the switching step from ``step``)."""
            if xi >= prm.x_exit:
                return xi, yi, wp.int32(1)
            return xi, yi, wp.int32(0)

    if LW == LAW_POISSON and SC == SCHEME_COUNT and PT == POISSON_TABLE:
        @wp.func
        def advance_case(xi: Any, yi: Any, tc: wp.float64, z: Any, uw: wp.uint32, up: wp.uint32,
                         key: wp.vec3ui, k: wp.int64, prm: Any):
            """The Poisson wide-table count step (``laws.advance_table``; ``prm``: a
            ``POISSON_TABLE_PARAMS`` struct)."""
            return advance_table(wp.static(KD), prm, xi, yi, tc, z, uw, k)
    elif LW == LAW_POISSON:
        @wp.func
        def advance_case(xi: Any, yi: Any, tc: wp.float64, z: Any, uw: wp.uint32, up: wp.uint32,
                         key: wp.vec3ui, k: wp.int64, prm: Any):
            """``advance`` of this kernel's case (scheme, potential and Poisson regime fixed); ``up``,
            the pair's other count word, is not used by the Poisson law."""
            return advance(wp.static(SC), wp.static(KD), wp.static(PT), prm, xi, yi, tc, z, uw, key, k)
    else:
        if LANES:
            raise ValueError("the lanes kernel covers the Poisson law only")

        @wp.func
        def advance_case(xi: Any, yi: Any, tc: wp.float64, z: Any, uw: wp.uint32, up: wp.uint32,
                         key: wp.vec3ui, k: wp.int64, prm: Any):
            """``laws.advance_law`` of this kernel's case (law, scheme, potential, regime fixed)."""
            return advance_law(wp.static(LW), wp.static(SC), wp.static(KD), wp.static(PT), prm, xi, yi, tc, z,
                               uw, up, key, k)

    @wp.func
    def single(xi: Any, yi: Any, tc: wp.float64, k: wp.int64, key: wp.vec3ui, prm: Any, pid: int,
               start: wp.array(dtype=wp.int64), tid: int, ev: EventBuffer):
        """Step ``k`` alone (a launch's odd first or last step), with the random numbers of its
        lane of the pair ``k >> 1``; returns ``(x, y, tau, k + 1, blocked)``."""
        za, zb, ua, ub = draw_pair(key, k >> wp.int64(1), xi)
        z = za
        uw = ua
        up = ub
        if (k & wp.int64(1)) == wp.int64(1):
            z = zb
            uw = ub
            up = ua
        xn, yn, tn = advance_case(xi, yi, tc, z, uw, up, key, k, prm)
        xn, yn, blocked = exited(xn, yn, k + wp.int64(1), prm, pid, start, tid, ev)
        return xn, yn, tn, k + wp.int64(1), blocked

    @wp.func
    def run_particle(tid: int, x: wp.array(dtype=Any), y: wp.array(dtype=Any), step: wp.array(dtype=wp.int64),
                     start: wp.array(dtype=wp.int64), tau: wp.array(dtype=wp.float64), n_steps: wp.int64,
                     pid0: int, seed: wp.uint32, prm: Any, ev: EventBuffer):
        """Advance particle ``tid`` of the arrays by ``n_steps`` steps, recording its escapes (the
        body of ``escape_kernel``; ``lanes_kernel`` runs it for the particles it does not
        vectorise)."""
        pid = pid0 + tid
        key = stream_key(pid, seed)
        xi = x[tid]
        yi = y[tid]
        k = step[tid]
        tc = tau[tid]
        k_end = k + n_steps
        # an escape that found the buffer full in the previous launch is recorded first
        xi, yi, blocked = exited(xi, yi, k, prm, pid, start, tid, ev)
        if blocked == 0 and (k & wp.int64(1)) == wp.int64(1) and k < k_end:
            # odd start (a particle parked at an odd step): the second step of its pair alone
            xi, yi, tc, k, blocked = single(xi, yi, tc, k, key, prm, pid, start, tid, ev)
        if blocked == 0 and (k & wp.int64(1)) == wp.int64(0):
            # the hot loop: pairs of steps (2m, 2m + 1) on one Philox call and one exit branch
            # per pair; i counts the steps taken (int32: a launch has fewer than 2^31 steps)
            m = k >> wp.int64(1)
            n_loop = wp.int32(((k_end >> wp.int64(1)) - m) * wp.int64(2))
            i = wp.int32(0)
            while i < n_loop:
                k0 = (m + wp.int64(i >> 1)) * wp.int64(2)
                za, zb, ua, ub = draw_pair(key, k0 >> wp.int64(1), xi)
                xa, ya, ta = advance_case(xi, yi, tc, za, ua, ub, key, k0, prm)
                xb, yb, tb = advance_case(xa, ya, ta, zb, ub, ua, key, k0 + wp.int64(1), prm)
                if xa >= prm.x_exit or xb >= prm.x_exit:
                    # rare: replay the pair's exit tests in order; when the first step exited,
                    # the second is redone from the restart (same random numbers, so the result
                    # is the one of testing after every step). The branch ends in continue or
                    # break, so the hot path below needs no merge of its values.
                    first = xa >= prm.x_exit
                    xr, yr, blocked = exited(xa, ya, k0 + wp.int64(1), prm, pid, start, tid, ev)
                    if blocked == 1:
                        xi = xr
                        yi = yr
                        tc = ta
                        i = i + 1
                        break
                    xs = xb
                    ys = yb
                    ts = tb
                    if first:
                        xs, ys, ts = advance_case(xr, yr, ta, zb, ub, ua, key, k0 + wp.int64(1), prm)
                    xs, ys, blocked = exited(xs, ys, k0 + wp.int64(2), prm, pid, start, tid, ev)
                    xi = xs
                    yi = ys
                    tc = ts
                    i = i + 2
                    if blocked == 1:
                        break
                    continue
                xi = xb
                yi = yb
                tc = tb
                i = i + 2
            k = m + m + wp.int64(i)
        if blocked == 0 and k < k_end:
            # odd n_steps: the last step alone (k even: the first of its pair)
            xi, yi, tc, k, blocked = single(xi, yi, tc, k, key, prm, pid, start, tid, ev)
        x[tid] = xi
        y[tid] = yi
        step[tid] = k
        tau[tid] = tc

    # the bipoisson wide table's count over its SKELLAM_WIDE thresholds is unrolled
    options = {"fast_math": FAST_MATH, **({"max_unroll": 64} if LAW == LAW_BIPOISSON else {})}

    @wp.kernel(enable_backward=False, module="unique", module_options=options,
               cuda_max_registers=MAXREG or None)
    def escape_kernel(x: wp.array(dtype=Any), y: wp.array(dtype=Any), step: wp.array(dtype=wp.int64),
                      start: wp.array(dtype=wp.int64), tau: wp.array(dtype=wp.float64), n_steps: wp.int64,
                      pid0: int, seed: wp.uint32, prm: Any, ev: EventBuffer):
        """Advance each particle ``n_steps`` steps, recording escapes in ``ev`` (global particle
        id ``pid0 + tid``) and restarting escaped particles."""
        run_particle(wp.tid(), x, y, step, start, tau, n_steps, pid0, seed, prm, ev)

    # the per-particle body, for the batched kernels of kernels/batch_kernel.py
    escape_kernel.run_particle = run_particle
    if not LANES:
        return escape_kernel
    if SC != SCHEME_COUNT or PT not in LANES_REGIMES or KD not in (KIND_CUBIC, KIND_HARMONIC):
        raise ValueError("the lanes kernel covers the count scheme, cubic or harmonic, the integer "
                         "thresholds or the wide table")
    NL = cpu_lanes.LANES  # noqa: N806
    run_lanes = make_run_lanes(run_particle, KD, LANES, PT)

    @wp.kernel(enable_backward=False, module="unique")
    def lanes_kernel(x: wp.array(dtype=wp.float32), y: wp.array(dtype=wp.float32),
                     step: wp.array(dtype=wp.int64), start: wp.array(dtype=wp.int64),
                     tau: wp.array(dtype=wp.float64), n_steps: wp.int64, pid0: int, seed: wp.uint32,
                     prm: LANES_REGIMES[PT], ev: EventBuffer):
        """``escape_kernel`` for the particles ``NL tid .. NL tid + NL - 1`` (CPU)."""
        base = wp.tid() * wp.static(NL)
        run_lanes(base, x.shape[0] - base, x, y, step, start, tau, n_steps, pid0, seed, prm, ev)

    return lanes_kernel


def make_run_lanes(run_particle, KD: int, LANES: int, PT: int = 0):  # noqa: N803
    """The body of a lanes kernel's thread (CPU; ``kernels.cpu_lanes``), for the particles ``base ..
    base + min(nv, NL) - 1`` of one run (``run_particle``: that run's per-particle body; potential
    ``KD``, lanes variant ``LANES``, Poisson regime ``PT``, a key of ``cpu_lanes.LANES_REGIMES``): a
    particle with an even step count, two or more steps to go and no exit pending goes into the
    vectorised pairs of steps, the others run one by one. Shared
    by ``escape_kernel``'s lanes kernel and the batched one (``kernels/batch_kernel.py``)."""
    NL = cpu_lanes.LANES  # noqa: N806
    advance = cpu_lanes.advance_lanes_table if PT == POISSON_TABLE else cpu_lanes.advance_lanes

    @wp.func
    def run_lanes(base: int, nv: int, x: wp.array(dtype=wp.float32), y: wp.array(dtype=wp.float32),
                  step: wp.array(dtype=wp.int64), start: wp.array(dtype=wp.int64),
                  tau: wp.array(dtype=wp.float64), n_steps: wp.int64, pid0: int, seed: wp.uint32,
                  prm: LANES_REGIMES[PT], ev: EventBuffer):
        mask = int(0)  # noqa: UP018 - a dynamic int (Warp: mutated below)
        for lane in range(wp.static(NL)):
            i = base + lane
            if lane < nv:
                if n_steps >= wp.int64(2) and (step[i] & wp.int64(1)) == wp.int64(0) and x[i] < prm.x_exit:
                    mask = mask | (1 << lane)
                else:
                    run_particle(i, x, y, step, start, tau, n_steps, pid0, seed, prm, ev)
        if mask != 0:
            parked = wp.static(advance)(x, y, step, start, base, mask, int(n_steps >> wp.int64(1)), pid0,
                                        seed, wp.static(KD), wp.static(LANES), prm, ev)
            if (n_steps & wp.int64(1)) == wp.int64(1):
                # the odd last step of the vectorised particles, one by one
                for lane in range(wp.static(NL)):
                    if ((mask >> lane) & 1) == 1 and ((parked >> lane) & 1) == 0:
                        run_particle(base + lane, x, y, step, start, tau, wp.int64(1), pid0, seed, prm, ev)

    return run_lanes


@wp.kernel(enable_backward=False)
def moments_kernel(x: wp.array(dtype=Any), y: wp.array(dtype=Any), step: wp.array(dtype=wp.int64),
                   tau: wp.array(dtype=wp.float64), n_burn: wp.int64, n_sample: wp.int64, stride: wp.int64,
                   pid0: int, seed: wp.uint32, prm: Any, sums: wp.array2d(dtype=wp.float64)):
    """Run ``n_burn`` steps, then ``n_sample`` more, adding power sums every ``stride`` steps.

    ``sums[tid, :]`` gets ``x, x^2, x^3, x^4, y, y^2, y^3, y^4, x y`` (float64) at the grid
    times ``n_burn + stride, n_burn + 2 stride, ...`` (no exit, no renewal). The law, scheme,
    potential and Poisson regime are the run-time values ``prm.law``, ``prm.scheme``,
    ``prm.kind``, ``prm.ptrs``.
    """
    tid = wp.tid()
    key = stream_key(pid0 + tid, seed)
    xi = x[tid]
    yi = y[tid]
    k = step[tid]
    tc = tau[tid]
    k_begin = k + n_burn
    k_end = k_begin + n_sample
    zero = type(xi)(0.0)
    za = zero
    zb = zero
    ua = wp.uint32(0)
    ub = wp.uint32(0)
    fresh = wp.int32(1)
    acc = PowerSums()  # zeros
    while k < k_end:
        odd = (k & wp.int64(1)) == wp.int64(1)
        if fresh == 1 or not odd:
            za, zb, ua, ub = draw_pair(key, k >> wp.int64(1), xi)
            fresh = 0
        z = za
        uw = ua
        up = ub
        if odd:
            z = zb
            uw = ub
            up = ua
        if prm.law == LAW_POISSON:
            xi, yi, tc = advance(prm.scheme, prm.kind, prm.ptrs, prm, xi, yi, tc, z, uw, key, k)
        else:
            xi, yi, tc = advance_law(prm.law, prm.scheme, prm.kind, prm.ptrs, prm, xi, yi, tc, z, uw, up, key,
                                     k)
        k = k + wp.int64(1)
        if k > k_begin and (k - k_begin) % stride == wp.int64(0):
            xd = wp.float64(xi)
            yd = wp.float64(yi)
            acc = acc + PowerSums(xd, xd * xd, xd * xd * xd, xd * xd * xd * xd,
                                  yd, yd * yd, yd * yd * yd, yd * yd * yd * yd, xd * yd)
    x[tid] = xi
    y[tid] = yi
    step[tid] = k
    tau[tid] = tc
    for j in range(wp.static(N_SUMS)):
        sums[tid, j] = sums[tid, j] + acc[j]


@wp.kernel(enable_backward=False)
def dU_kernel(kind: int, p0: Any, p1: Any, xs: wp.array(dtype=Any), out: wp.array(dtype=Any)):  # noqa: N802
    """``out[i] = U'(xs[i])`` through the device function (host/device twin tests)."""
    i = wp.tid()
    out[i] = potential_dU(kind, p0, p1, xs[i])


def _overloads():
    table = {}
    for T in (wp.float32, wp.float64):
        arr = wp.array(dtype=T)
        prm = STEP_PARAMS[T]
        table[T] = {
            "init": wp.overload(init_kernel, {"x": arr, "y": arr, "prm": prm}),
            "moments": wp.overload(moments_kernel, {"x": arr, "y": arr, "prm": prm}),
            "dU": wp.overload(dU_kernel, {"p0": T, "p1": T, "xs": arr, "out": arr}),
        }
    return table


_ESCAPE_KERNELS: dict = {}


def escape_kernel(T, scheme: int, kind: int, ptrs: int = 0, lanes: int = LANES_OFF, law: int = LAW_POISSON):
    """The escape kernel overload for float type ``T``, ``scheme`` (``SCHEME_*``), potential
    ``kind`` (``KIND_*``), Poisson regime ``ptrs`` (1 when the count scheme's mean per step is
    at least ``POISSON_PTRS_MIN``; binomial: when a step may hold several clock attempts;
    bipoisson: 2 for the wide table; exponential: 2 for the ``Gamma(2)`` inversion of
    ``laws.exponential_jump``; ignored for 'exact') and shot-noise ``law`` (``LAW_*``), built
    on first use with the register cap ``MAX_REGISTERS``, then cached. ``lanes`` (a
    ``cpu_lanes.LANES_*`` mode other than ``LANES_OFF``): the CPU lanes kernel, float32 and the
    Poisson law only."""
    ptrs = int(ptrs) if scheme == SCHEME_COUNT else 0
    key = (int(scheme), int(kind), ptrs, MAX_REGISTERS, int(lanes))
    if int(law) != LAW_POISSON:  # the Poisson law's key (and kernel) as before the laws
        key = key + (int(law),)
    if key not in _ESCAPE_KERNELS:
        if key[0] not in (SCHEME_COUNT, SCHEME_EXACT) or key[1] not in (KIND_CUBIC, KIND_WASHBOARD,
                                                                          KIND_HARMONIC, KIND_WASHBOARD_RAMP):
            raise ValueError(f"no escape kernel for scheme {scheme!r}, potential kind {kind!r}")
        if int(law) not in LAWS.values():
            raise ValueError(f"no escape kernel for shot-noise law {law!r}")
        kern = make_escape_kernel(*key)
        if lanes:
            _ESCAPE_KERNELS[key] = {wp.float32: kern}
            return kern
        # both float types at once: the module's hash (its kernel-cache entry) depends on the
        # overloads registered when it is loaded, so it must not depend on the order of use
        structs = kernel_structs(int(law), key[0], ptrs)  # params.kernel_params
        _ESCAPE_KERNELS[key] = {
            F: wp.overload(kern, {"x": wp.array(dtype=F), "y": wp.array(dtype=F), "prm": structs[F]})
            for F in (wp.float32, wp.float64)
        }
    return _ESCAPE_KERNELS[key][T]


#: ``OVERLOADS[wp.float32 | wp.float64][name]`` with name in init, moments, dU (the escape
#: kernels, specialised per case, come from ``escape_kernel``).
OVERLOADS = _overloads()
