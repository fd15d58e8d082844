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

Kernels:

- ``init_kernel``: particles at ``(x0, 0)``, step 0, first waiting time drawn.
- ``escape_kernel(T, scheme, kind, ptrs)``: advance every particle by ``n_steps`` steps
  (fewer if blocked); built per (scheme, potential, Poisson regime) so that each variant
  compiles only its own code (``make_escape_kernel``).
- ``moments_kernel``: run without exit (e.g. the harmonic test potential) and accumulate
  per-particle power sums of ``x`` and ``y`` every ``stride`` steps (stationary moments).

Scalars are passed flat and typed (Warp generics: ``Any`` resolved by ``OVERLOADS``).
"""

import os
from typing import Any

import warp as wp

from . import cpu_lanes
from .integrator import exact_step, heun
from .potentials import potential_dU
from .rng import (
    TAG_INIT,
    TAG_STEP,
    exponential,
    normal_pair,
    poisson_inversion,
    poisson_ptrs,
    random_bits,
    stream_key,
)

#: CUDA builds of this module use fast math (``__logf``, ``__sinf``, ``__cosf``, approximate
#: ``sqrt`` and division): the Box-Muller transform is the costliest part of a step after the
#: generator itself. The physics tests pass with it on the GPU; ``ESCAPE_FAST_MATH=0`` turns
#: it off (for A/B benchmarks). Warp's CPU builds ignore the option.
FAST_MATH = os.environ.get("ESCAPE_FAST_MATH", "1") != "0"
wp.set_module_options({"fast_math": FAST_MATH})

#: Register cap of the CUDA escape kernels (``__maxnreg__``; 0: the compiler's choice, 76-80
#: for the float32 count kernel). Occupancy steps at 80 (3 blocks of 256 threads per SM), 64
#: (4) and 40 (6) registers; 64 spills nothing in the step loop and measured fastest on an
#: H100 (docs/performance.md). ``ESCAPE_MAX_REGISTERS`` overrides it (for A/B benchmarks).
MAX_REGISTERS = int(os.environ.get("ESCAPE_MAX_REGISTERS", "64"))

SCHEME_COUNT = wp.constant(0)
SCHEME_EXACT = wp.constant(1)

#: Number of power sums accumulated by ``moments_kernel``:
#: x, x^2, x^3, x^4, y, y^2, y^3, y^4, x*y.
N_SUMS = 9


@wp.func
def draw_pair(key: wp.vec3ui, m: wp.int64, like: Any):
    """Random numbers of steps ``2m`` and ``2m + 1``: normals ``zA, zB``, uniform words ``uA, uB``."""
    r = random_bits(key, m, TAG_STEP, wp.uint32(0))
    za, zb = normal_pair(r[0], r[1], like)
    return za, zb, r[2], r[3]


@wp.func
def pulse_count(uw: wp.uint32, thr0: wp.uint32, thr1: wp.uint32, thr2: wp.uint32, thr3: wp.uint32,
                mu: wp.float64, emu: wp.float64) -> wp.int32:
    """Pulses in one step of the 'count' scheme, ``n ~ Poisson(mu)`` with ``mu < POISSON_PTRS_MIN``.

    Inversion of the uniform word ``uw`` with integer thresholds: ``thr_j = floor(F(j) 2^32 -
    1/2)`` for the Poisson CDF ``F`` (host side, ``escape.simulate.poisson_thresholds``), so
    ``n = j`` exactly when ``thr_{j-1} < uw <= thr_j``, as the float64 inversion on ``(uw +
    1/2) 2^-32`` would give. The common counts 0-3 cost four integer comparisons and no
    branch; only ``uw > thr3`` (``n >= 4``, probability ~ mu^4/24) takes the float64
    inversion loop. No shot noise: all thresholds ``2^32 - 1`` (never exceeded).
    """
    n = wp.int32(0)
    if uw > thr0:
        n = n + 1
    if uw > thr1:
        n = n + 1
    if uw > thr2:
        n = n + 1
    if uw > thr3:
        u = wp.float64((wp.float64(uw) + wp.float64(0.5)) * wp.float64(2.3283064365386963e-10))
        n = poisson_inversion(u, mu, emu)
    return n


@wp.func
def pulse_jump(uw: wp.uint32, thr0: wp.uint32, thr1: wp.uint32, thr2: wp.uint32, thr3: wp.uint32,
               mu: wp.float64, emu: wp.float64, kick: Any, drift: Any, jump1: Any, jump2: Any, jump3: Any):
    """Shot-noise part of a 'count' step's velocity increment, ``kick n - drift``, for the count
    ``n = pulse_count(uw, ...)``.

    ``jump_j = s lam j - s I dt`` (``j = 1, 2, 3``, rounded once from float64 on the host) are
    selected by the same threshold comparisons as ``pulse_count`` (three selects, no
    conversion or multiply); ``n >= 4`` computes ``kick n - drift``.
    """
    c = -drift
    if uw > thr0:
        c = jump1
    if uw > thr1:
        c = jump2
    if uw > thr2:
        c = jump3
    if uw > thr3:
        u = wp.float64((wp.float64(uw) + wp.float64(0.5)) * wp.float64(2.3283064365386963e-10))
        c = kick * type(kick)(poisson_inversion(u, mu, emu)) - drift
    return c


@wp.func
def advance(scheme: int, kind: int, ptrs: int, p0: Any, p1: Any, alpha: Any, dt: Any, g: Any, kick: Any,
            drift: Any, jump1: Any, jump2: Any, jump3: Any, mu: wp.float64, emu: wp.float64,
            thr0: wp.uint32, thr1: wp.uint32, thr2: wp.uint32, thr3: wp.uint32, gsq: wp.float64,
            sdrift: wp.float64, rate: wp.float64, x: Any, y: Any, tau: wp.float64, z: Any, uw: wp.uint32,
            key: wp.vec3ui, k: wp.int64):
    """Step ``k`` of either scheme from ``(x, y, tau)``; returns the new ``(x, y, tau)``.

    The one definition of a step, for every kernel: the escape kernels pass ``scheme``,
    ``kind`` and ``ptrs`` as compile-time constants (the compiler drops the other branches),
    the moments kernel as runtime values. ``ptrs = 1``: the count scheme's Poisson mean per
    step is ``>= POISSON_PTRS_MIN`` and counts come from the rejection sampler.
    """
    if scheme == 0:
        c = -drift
        if ptrs == 1:
            c = kick * type(kick)(poisson_ptrs(mu, key, k)) - drift
        else:
            c = pulse_jump(uw, thr0, thr1, thr2, thr3, mu, emu, kick, drift, jump1, jump2, jump3)
        xn, yn = heun(kind, p0, p1, alpha, x, y, dt, g * z + c)
        return xn, yn, tau
    xe, ye, te = exact_step(kind, p0, p1, alpha, x, y, dt, z, g, gsq, kick, sdrift, tau, rate, key, k)
    return xe, ye, te


@wp.kernel(enable_backward=False)
def init_kernel(x: wp.array(dtype=Any), y: wp.array(dtype=Any), step: wp.array(dtype=wp.int64),
                tau: wp.array(dtype=wp.float64), x0: Any, rate: wp.float64, pid0: int, seed: wp.uint32):
    tid = wp.tid()
    key = stream_key(pid0 + tid, seed)
    x[tid] = x0
    y[tid] = type(x0)(0.0)
    step[tid] = wp.int64(0)
    t = wp.float64(1.0e300)
    if rate > wp.float64(0.0):
        r = random_bits(key, wp.int64(0), TAG_INIT, wp.uint32(0))
        t = exponential(r[0], rate)
    tau[tid] = t


def make_escape_kernel(SCHEME: int, KIND: int, PTRS: int, MAXREG: int = 0, LANES: int = 0):  # noqa: N803
    """The escape kernel specialised for one scheme, one potential and one Poisson regime.

    ``SCHEME`` (0: count, 1: exact), ``KIND`` (the potential, ``potentials.potential_dU``) and
    ``PTRS`` (1: the count scheme's mean per step is ``>= POISSON_PTRS_MIN``, every count
    comes from the rejection sampler; 0: integer inversion thresholds) are fixed when the
    kernel is built, so only the code of that case is compiled in: fewer instructions per
    step and fewer registers per thread (higher occupancy). The ``scheme`` and ``kind``
    arguments are kept for a uniform launch signature and must equal ``SCHEME`` and ``KIND``.

    The step loop is unrolled by two: one Philox call gives the normals and uniform words of
    the pair of steps ``(2m, 2m + 1)``. A launch that starts at an odd step (a particle that
    was parked on a full buffer) first takes one step alone, and an odd ``n_steps`` ends with
    one; the random numbers of step ``k`` are the same whatever the launch shape. Escapes are
    recorded where they happen, inside the loop: leaving the loop to record one (and
    re-entering it) made the escaped thread wait, on the GPU, for the rest of its warp to
    finish the launch (docs/performance.md, version 4). ``MAXREG`` caps the registers of the
    CUDA build (0: no cap).

    ``LANES`` (CPU only; 'count', float32, cubic or harmonic, ``PTRS = 0``): 1 builds the lanes
    kernel instead, one thread per ``cpu_lanes.LANES`` particles, whose regular particles go
    through the vectorised ``cpu_lanes.advance_lanes`` and the others (parked, odd step
    index, the odd last step) through the scalar ``run_particle``; 2 the same with libm's
    Box-Muller (bit-for-bit equal to the scalar kernel, for the tests); 3 (tests) stores the
    normals of each particle's next pair in ``x, y`` instead of advancing. Launch it with
    ``dim = ceil(n / cpu_lanes.LANES)``.
    """
    SC, KD, PT = SCHEME, KIND, PTRS  # noqa: N806 - short names for wp.static below

    @wp.func
    def exited(xi: Any, yi: Any, k: wp.int64, x_exit: Any, x_min: Any, pid: int,
               start: wp.array(dtype=wp.int64), tid: int, ev_count: wp.array(dtype=wp.int32),
               ev_pid: wp.array(dtype=wp.int32), ev_steps: wp.array(dtype=wp.int64), capacity: int):
        """Record an escape at step ``k`` if ``xi >= x_exit`` and restart the particle; returns
        ``(x, y, blocked)``, ``blocked = 1`` (state kept) when the buffer is full."""
        if xi >= x_exit:
            slot = wp.atomic_add(ev_count, 0, 1)
            if slot < capacity:
                ev_pid[slot] = pid
                ev_steps[slot] = k - start[tid]
                start[tid] = k
                return x_min, type(xi)(0.0), wp.int32(0)
            return xi, yi, wp.int32(1)
        return xi, yi, wp.int32(0)

    @wp.func
    def single(xi: Any, yi: Any, tc: wp.float64, k: wp.int64, key: wp.vec3ui, p0: Any, p1: Any, alpha: Any,
               dt: Any, g: Any, kick: Any, drift: Any, jump1: Any, jump2: Any, jump3: Any, mu: wp.float64,
               emu: wp.float64, thr0: wp.uint32, thr1: wp.uint32, thr2: wp.uint32, thr3: wp.uint32,
               gsq: wp.float64, sdrift: wp.float64, rate: wp.float64, x_exit: Any, x_min: Any, pid: int,
               start: wp.array(dtype=wp.int64), tid: int, ev_count: wp.array(dtype=wp.int32),
               ev_pid: wp.array(dtype=wp.int32), ev_steps: wp.array(dtype=wp.int64), capacity: int):
        """Step ``k`` alone (a launch's odd first or last step), with the random numbers of its
        lane of the pair ``k >> 1``; returns ``(x, y, tau, k + 1, blocked)``."""
        za, zb, ua, ub = draw_pair(key, k >> wp.int64(1), xi)
        z = za
        uw = ua
        if (k & wp.int64(1)) == wp.int64(1):
            z = zb
            uw = ub
        xn, yn, tn = advance(wp.static(SC), wp.static(KD), wp.static(PT), p0, p1, alpha, dt, g, kick, drift,
                             jump1, jump2, jump3, mu, emu, thr0, thr1, thr2, thr3, gsq, sdrift, rate, xi, yi,
                             tc, z, uw, key, k)
        xn, yn, blocked = exited(xn, yn, k + wp.int64(1), x_exit, x_min, pid, start, tid, ev_count, ev_pid,
                                 ev_steps, capacity)
        return xn, yn, tn, k + wp.int64(1), blocked

    @wp.func
    def run_particle(
        tid: int,
        x: wp.array(dtype=Any),
        y: wp.array(dtype=Any),
        step: wp.array(dtype=wp.int64),
        start: wp.array(dtype=wp.int64),
        tau: wp.array(dtype=wp.float64),
        n_steps: wp.int64,
        pid0: int,
        seed: wp.uint32,
        p0: Any,
        p1: Any,
        alpha: Any,
        dt: Any,
        g: Any,
        kick: Any,
        drift: Any,
        jump1: Any,
        jump2: Any,
        jump3: Any,
        x_exit: Any,
        x_min: Any,
        mu: wp.float64,
        emu: wp.float64,
        thr0: wp.uint32,
        thr1: wp.uint32,
        thr2: wp.uint32,
        thr3: wp.uint32,
        gsq: wp.float64,
        sdrift: wp.float64,
        rate: wp.float64,
        ev_count: wp.array(dtype=wp.int32),
        ev_pid: wp.array(dtype=wp.int32),
        ev_steps: wp.array(dtype=wp.int64),
        capacity: int,
    ):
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
        xi, yi, blocked = exited(xi, yi, k, x_exit, x_min, pid, start, tid, ev_count, ev_pid, ev_steps,
                                 capacity)
        if blocked == 0 and (k & wp.int64(1)) == wp.int64(1) and k < k_end:
            # odd start (a particle parked at an odd step): the second step of its pair alone
            xi, yi, tc, k, blocked = single(xi, yi, tc, k, key, p0, p1, alpha, dt, g, kick, drift, jump1,
                                            jump2, jump3, mu, emu, thr0, thr1, thr2, thr3, gsq, sdrift,
                                            rate, x_exit, x_min, pid, start, tid, ev_count, ev_pid,
                                            ev_steps, capacity)
        if blocked == 0 and (k & wp.int64(1)) == wp.int64(0):
            # the hot loop: pairs of steps (2m, 2m + 1) on one Philox call and one exit branch
            # per pair; i counts the steps taken (int32: a launch has fewer than 2^31 steps)
            m = k >> wp.int64(1)
            n_loop = wp.int32(((k_end >> wp.int64(1)) - m) * wp.int64(2))
            i = wp.int32(0)
            while i < n_loop:
                k0 = (m + wp.int64(i >> 1)) * wp.int64(2)
                za, zb, ua, ub = draw_pair(key, k0 >> wp.int64(1), xi)
                xa, ya, ta = advance(wp.static(SC), wp.static(KD), wp.static(PT), p0, p1, alpha, dt, g,
                                     kick, drift, jump1, jump2, jump3, mu, emu, thr0, thr1, thr2, thr3,
                                     gsq, sdrift, rate, xi, yi, tc, za, ua, key, k0)
                xb, yb, tb = advance(wp.static(SC), wp.static(KD), wp.static(PT), p0, p1, alpha, dt, g,
                                     kick, drift, jump1, jump2, jump3, mu, emu, thr0, thr1, thr2, thr3,
                                     gsq, sdrift, rate, xa, ya, ta, zb, ub, key, k0 + wp.int64(1))
                if xa >= x_exit or xb >= x_exit:
                    # rare: replay the pair's exit tests in order; when the first step exited,
                    # the second is redone from the restart (same random numbers, so the result
                    # is the one of testing after every step). The branch ends in continue or
                    # break, so the hot path below needs no merge of its values.
                    first = xa >= x_exit
                    xr, yr, blocked = exited(xa, ya, k0 + wp.int64(1), x_exit, x_min, pid, start, tid,
                                             ev_count, ev_pid, ev_steps, capacity)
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
                        xs, ys, ts = advance(wp.static(SC), wp.static(KD), wp.static(PT), p0, p1, alpha, dt,
                                             g, kick, drift, jump1, jump2, jump3, mu, emu, thr0, thr1, thr2,
                                             thr3, gsq, sdrift, rate, xr, yr, ta, zb, ub, key,
                                             k0 + wp.int64(1))
                    xs, ys, blocked = exited(xs, ys, k0 + wp.int64(2), x_exit, x_min, pid, start, tid,
                                             ev_count, ev_pid, ev_steps, capacity)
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
            xi, yi, tc, k, blocked = single(xi, yi, tc, k, key, p0, p1, alpha, dt, g, kick, drift, jump1,
                                            jump2, jump3, mu, emu, thr0, thr1, thr2, thr3, gsq, sdrift,
                                            rate, x_exit, x_min, pid, start, tid, ev_count, ev_pid,
                                            ev_steps, capacity)
        x[tid] = xi
        y[tid] = yi
        step[tid] = k
        tau[tid] = tc

    @wp.kernel(enable_backward=False, module="unique", module_options={"fast_math": FAST_MATH},
               cuda_max_registers=MAXREG or None)
    def escape_kernel(
        x: wp.array(dtype=Any),
        y: wp.array(dtype=Any),
        step: wp.array(dtype=wp.int64),
        start: wp.array(dtype=wp.int64),
        tau: wp.array(dtype=wp.float64),
        n_steps: wp.int64,
        pid0: int,
        seed: wp.uint32,
        scheme: int,
        kind: int,
        p0: Any,
        p1: Any,
        alpha: Any,
        dt: Any,
        g: Any,
        kick: Any,
        drift: Any,
        jump1: Any,
        jump2: Any,
        jump3: Any,
        x_exit: Any,
        x_min: Any,
        mu: wp.float64,
        emu: wp.float64,
        thr0: wp.uint32,
        thr1: wp.uint32,
        thr2: wp.uint32,
        thr3: wp.uint32,
        gsq: wp.float64,
        sdrift: wp.float64,
        rate: wp.float64,
        ev_count: wp.array(dtype=wp.int32),
        ev_pid: wp.array(dtype=wp.int32),
        ev_steps: wp.array(dtype=wp.int64),
        capacity: int,
    ):
        """Advance each particle ``n_steps`` steps, recording escapes and restarting escaped ones.

        Events: ``ev_pid[i]`` (global particle id ``pid0 + tid``) and ``ev_steps[i]`` (steps from
        the restart to the crossing) for ``i < min(ev_count[0], capacity)``.
        """
        tid = wp.tid()
        run_particle(tid, x, y, step, start, tau, n_steps, pid0, seed, p0, p1, alpha, dt, g, kick,
                     drift, jump1, jump2, jump3, x_exit, x_min, mu, emu, thr0, thr1, thr2, thr3,
                     gsq, sdrift, rate, ev_count, ev_pid, ev_steps, capacity)

    if not LANES:
        return escape_kernel
    if SC != 0 or PT != 0 or KD not in (0, 2):
        raise ValueError("the lanes kernel covers the count scheme, cubic or harmonic, PTRS = 0")
    NL, LIBM, PROBE = cpu_lanes.LANES, int(LANES == 2), int(LANES == 3)  # noqa: N806

    @wp.kernel(enable_backward=False, module="unique")
    def lanes_kernel(
        x: wp.array(dtype=wp.float32),
        y: wp.array(dtype=wp.float32),
        step: wp.array(dtype=wp.int64),
        start: wp.array(dtype=wp.int64),
        tau: wp.array(dtype=wp.float64),
        n_steps: wp.int64,
        pid0: int,
        seed: wp.uint32,
        scheme: int,
        kind: int,
        p0: wp.float32,
        p1: wp.float32,
        alpha: wp.float32,
        dt: wp.float32,
        g: wp.float32,
        kick: wp.float32,
        drift: wp.float32,
        jump1: wp.float32,
        jump2: wp.float32,
        jump3: wp.float32,
        x_exit: wp.float32,
        x_min: wp.float32,
        mu: wp.float64,
        emu: wp.float64,
        thr0: wp.uint32,
        thr1: wp.uint32,
        thr2: wp.uint32,
        thr3: wp.uint32,
        gsq: wp.float64,
        sdrift: wp.float64,
        rate: wp.float64,
        ev_count: wp.array(dtype=wp.int32),
        ev_pid: wp.array(dtype=wp.int32),
        ev_steps: wp.array(dtype=wp.int64),
        capacity: int,
    ):
        """``escape_kernel`` for the particles ``NL tid .. NL tid + NL - 1`` (CPU)."""
        base = wp.tid() * wp.static(NL)
        n = x.shape[0]
        mask = int(0)  # noqa: UP018 - a dynamic int (Warp: mutated below)
        for lane in range(wp.static(NL)):
            i = base + lane
            if i < n:
                if n_steps >= wp.int64(2) and (step[i] & wp.int64(1)) == wp.int64(0) and x[i] < x_exit:
                    mask = mask | (1 << lane)
                else:
                    run_particle(i, x, y, step, start, tau, n_steps, pid0, seed, p0, p1, alpha, dt, g, kick,
                                 drift, jump1, jump2, jump3, x_exit, x_min, mu, emu, thr0, thr1, thr2, thr3,
                                 gsq, sdrift, rate, ev_count, ev_pid, ev_steps, capacity)
        if mask != 0:
            parked = cpu_lanes.advance_lanes(x, y, step, start, base, mask, int(n_steps >> wp.int64(1)), pid0,
                                             seed, wp.static(KD), p0, p1, alpha, dt, g, kick, drift, jump1,
                                             jump2, jump3, x_exit, x_min, mu, emu, thr0, thr1, thr2, thr3,
                                             ev_count, ev_pid, ev_steps, capacity, wp.static(LIBM),
                                             wp.static(PROBE))
            if (n_steps & wp.int64(1)) == wp.int64(1):
                # the odd last step of the vectorised particles, one by one
                for lane in range(wp.static(NL)):
                    if ((mask >> lane) & 1) == 1 and ((parked >> lane) & 1) == 0:
                        run_particle(base + lane, x, y, step, start, tau, wp.int64(1), pid0, seed, p0, p1,
                                     alpha, dt, g, kick, drift, jump1, jump2, jump3, x_exit, x_min, mu, emu,
                                     thr0, thr1, thr2, thr3, gsq, sdrift, rate, ev_count, ev_pid, ev_steps,
                                     capacity)

    return lanes_kernel


@wp.kernel(enable_backward=False)
def moments_kernel(
    x: wp.array(dtype=Any),
    y: wp.array(dtype=Any),
    step: wp.array(dtype=wp.int64),
    tau: wp.array(dtype=wp.float64),
    n_burn: wp.int64,
    n_sample: wp.int64,
    stride: wp.int64,
    pid0: int,
    seed: wp.uint32,
    scheme: int,
    kind: int,
    ptrs: int,
    p0: Any,
    p1: Any,
    alpha: Any,
    dt: Any,
    g: Any,
    kick: Any,
    drift: Any,
    jump1: Any,
    jump2: Any,
    jump3: Any,
    mu: wp.float64,
    emu: wp.float64,
    thr0: wp.uint32,
    thr1: wp.uint32,
    thr2: wp.uint32,
    thr3: wp.uint32,
    gsq: wp.float64,
    sdrift: wp.float64,
    rate: wp.float64,
    sums: wp.array2d(dtype=wp.float64),
):
    """Run ``n_burn`` steps, then ``n_sample`` more, adding power sums every ``stride`` steps.

    ``sums[tid, :]`` gets ``x, x^2, x^3, x^4, y, y^2, y^3, y^4, x y`` (float64) at the grid
    times ``n_burn + stride, n_burn + 2 stride, ...`` (no exit, no renewal).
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
    s1 = wp.float64(0.0)
    s2 = wp.float64(0.0)
    s3 = wp.float64(0.0)
    s4 = wp.float64(0.0)
    q1 = wp.float64(0.0)
    q2 = wp.float64(0.0)
    q3 = wp.float64(0.0)
    q4 = wp.float64(0.0)
    sxy = wp.float64(0.0)
    while k < k_end:
        odd = (k & wp.int64(1)) == wp.int64(1)
        if fresh == 1 or not odd:
            za, zb, ua, ub = draw_pair(key, k >> wp.int64(1), xi)
            fresh = 0
        z = za
        uw = ua
        if odd:
            z = zb
            uw = ub
        xi, yi, tc = advance(scheme, kind, ptrs, p0, p1, alpha, dt, g, kick, drift, jump1, jump2, jump3, mu,
                             emu, thr0, thr1, thr2, thr3, gsq, sdrift, rate, xi, yi, tc, z, uw, key, k)
        k = k + wp.int64(1)
        if k > k_begin and (k - k_begin) % stride == wp.int64(0):
            xd = wp.float64(xi)
            yd = wp.float64(yi)
            s1 = s1 + xd
            s2 = s2 + xd * xd
            s3 = s3 + xd * xd * xd
            s4 = s4 + xd * xd * xd * xd
            q1 = q1 + yd
            q2 = q2 + yd * yd
            q3 = q3 + yd * yd * yd
            q4 = q4 + yd * yd * yd * yd
            sxy = sxy + xd * yd
    x[tid] = xi
    y[tid] = yi
    step[tid] = k
    tau[tid] = tc
    sums[tid, 0] = sums[tid, 0] + s1
    sums[tid, 1] = sums[tid, 1] + s2
    sums[tid, 2] = sums[tid, 2] + s3
    sums[tid, 3] = sums[tid, 3] + s4
    sums[tid, 4] = sums[tid, 4] + q1
    sums[tid, 5] = sums[tid, 5] + q2
    sums[tid, 6] = sums[tid, 6] + q3
    sums[tid, 7] = sums[tid, 7] + q4
    sums[tid, 8] = sums[tid, 8] + sxy


@wp.kernel(enable_backward=False)
def dU_kernel(kind: int, p0: Any, p1: Any, xs: wp.array(dtype=Any), out: wp.array(dtype=Any)):  # noqa: N802
    """``out[i] = U'(xs[i])`` through the device function (host/device twin tests)."""
    i = wp.tid()
    out[i] = potential_dU(kind, p0, p1, xs[i])


def _overloads():
    table = {}
    for T in (wp.float32, wp.float64):
        arr = wp.array(dtype=T)
        table[T] = {
            "init": wp.overload(init_kernel, {"x": arr, "y": arr, "x0": T}),
            "moments": wp.overload(moments_kernel, {
                "x": arr, "y": arr, "p0": T, "p1": T, "alpha": T, "dt": T, "g": T, "kick": T,
                "drift": T, "jump1": T, "jump2": T, "jump3": T}),
            "dU": wp.overload(dU_kernel, {"p0": T, "p1": T, "xs": arr, "out": arr}),
        }
    return table


_ESCAPE_KERNELS: dict = {}


def escape_kernel(T, scheme: int, kind: int, ptrs: int = 0, lanes: int = 0):
    """The escape kernel overload for float type ``T``, ``scheme`` (0 count, 1 exact), potential
    ``kind`` and Poisson regime ``ptrs`` (1 when the count scheme's mean per step is at least
    ``POISSON_PTRS_MIN``; ignored for 'exact'), built on first use with the register cap
    ``MAX_REGISTERS``, then cached."""
    ptrs = int(ptrs) if scheme == 0 else 0
    key = (int(scheme), int(kind), ptrs, MAX_REGISTERS, int(lanes))
    if key not in _ESCAPE_KERNELS:
        if key[0] not in (0, 1) or key[1] not in (0, 1, 2):
            raise ValueError(f"no escape kernel for scheme {scheme!r}, potential kind {kind!r}")
        kern = make_escape_kernel(*key)
        if lanes:
            _ESCAPE_KERNELS[key] = {wp.float32: kern}
            return kern
        # both float types at once: the module's hash (its kernel-cache entry) depends on the
        # overloads registered when it is loaded, so it must not depend on the order of use
        by_type = {}
        for F in (wp.float32, wp.float64):  # noqa: N806
            arr = wp.array(dtype=F)
            by_type[F] = wp.overload(kern, {"x": arr, "y": arr, "p0": F, "p1": F, "alpha": F, "dt": F, "g": F,
                                            "kick": F, "drift": F, "jump1": F, "jump2": F, "jump3": F,
                                            "x_exit": F, "x_min": F})
        _ESCAPE_KERNELS[key] = by_type
    return _ESCAPE_KERNELS[key][T]


#: ``OVERLOADS[wp.float32 | wp.float64][name]`` with name in init, moments, dU (the escape
#: kernels, specialised per case, come from ``escape_kernel``).
OVERLOADS = _overloads()
