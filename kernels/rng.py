"""Counter-based random numbers on the device: Philox4x32-10 and the draws built on it.

Philox4x32-10 (Salmon, Moraes, Dror, Shaw, "Parallel random numbers: as easy as 1, 2, 3",
SC'11; the Random123 library) maps a 128-bit counter and a 64-bit key to 128 random bits
through ten rounds of multiply/xor. It has no state: the numbers of a particle are a pure
function of ``(key, counter)``. ``escape`` keys it on the run's seed and puts the particle id,
the step index and a small tag for the kind of draw into the counter (counter mode, as
cuRAND's Philox does with its subsequences), so

- every particle has its own stream (disjoint counters), independent of the others;
- a particle's trajectory is reproducible bit for bit, whatever the launch shape, the number
  of steps per launch or the way particles are split between launches (a whole run too,
  except where CUDA threads race for the last slots of a full event buffer:
  ``escape.simulate.simulate``);
- the period per stream is 2^128 draws (no cycle in reach of any simulation).

Warp's built-in ``rand_init``/``randf`` are not used for the noise: they iterate a hash of a
32-bit state, so all streams together visit at most 2^32 states, while ~10^6 particles
drawing ~10^9 numbers each (a sweep) need ~10^15: the streams must fall on shared cycles,
one particle replaying another's noise.

Key ``(seed, 0)``; counter ``(c0, c1, p, tag << 24 | j)`` with ``c0, c1`` the low/high 32
bits of an int64 index ``k`` and ``p`` the particle id::

    (c0, c1, p, TAG_STEP << 24)        the draw of steps (2k, 2k+1): lanes 0, 1 -> two
                                       normals (Box-Muller), lanes 2, 3 -> two uniform words,
                                       the first of each pair for step 2k (one Philox call
                                       per two steps)
    (c0, c1, p, TAG_PULSE << 24 | j)   'exact' scheme: the j-th pulse inside step k (waiting
                                       time and the normal of the sub-step after the pulse)
    (c0, c1, p, TAG_POISSON << 24 | j) large-mean Poisson at step k (PTRS rejection),
                                       attempt pairs j
    (0, 0, p, TAG_INIT << 24)          initial waiting time to the first pulse (binomial law:
                                       the clock's phase)
    (c0, c1, p, TAG_LAW << 24 | j)     laws beyond Poisson, 'count' scheme: fresh words of
                                       step k (exponential amplitudes, bipoisson large-mean
                                       uniforms); TAG_LAW_F, TAG_LAW_B: the bipoisson law's
                                       forward and backward large-mean (PTRS) counts

The key is the same for every particle of a launch, so its ten-round schedule is uniform
across a warp (computed once, kept in uniform registers) and only the counter varies per
thread: on the GPU that saves a register and an add per round against a per-particle key.

Uniforms are in the open interval (0, 1) (never 0, so ``log`` is safe, never 1).
"""

from typing import Any

import warp as wp

#: Philox4x32's round multipliers M0, M1 and Weyl key increments W0, W1 (Salmon et al.).
PHILOX_M0, PHILOX_M1, PHILOX_W0, PHILOX_W1 = (
    wp.constant(wp.uint32(v)) for v in (0xD2511F53, 0xCD9E8D57, 0x9E3779B9, 0xBB67AE85))

#: The kinds of draw in a counter's last word (module docstring), numbered 0, 1, 2, ...: a step's
#: pair of normals and words, an 'exact' pulse, a large-mean Poisson count, the initial waiting
#: time; then the draws of the laws beyond Poisson (``kernels/laws/``): marks and amplitudes of a
#: count step's pulses (``TAG_LAW``), and the bipoisson law's large-mean counts forward and back.
TAG_STEP, TAG_PULSE, TAG_POISSON, TAG_INIT, TAG_LAW, TAG_LAW_F, TAG_LAW_B = (
    wp.constant(wp.uint32(tag)) for tag in range(7))

#: Means below this use inversion (one uniform); at or above, PTRS rejection (Hoermann 1993) in
#: ``poisson_tagged`` (the bipoisson law's counts, the moments kernel). The Poisson law's count
#: scheme takes its wide table there instead (``kernels/poisson_table.py``, ``ptrs = 2``, up to
#: ``escape.laws.poisson`` 's table limit) and PTRS only beyond it.
POISSON_PTRS_MIN = wp.constant(wp.float64(10.0))

TWO_PI = wp.constant(6.283185307179586)


_MUL_WIDE = """
#if defined(__CUDA_ARCH__)
    wp::uint64 r;
    asm("mul.wide.u32 %0, %1, %2;" : "=l"(r) : "r"(a), "r"(b));
    return r;
#else
    return wp::uint64(a) * wp::uint64(b);
#endif
"""


@wp.func_native(_MUL_WIDE)
def mul_wide(a: wp.uint32, b: wp.uint32) -> wp.uint64:
    """The full 64-bit product of two 32-bit words.

    On CUDA it is one ``mul.wide.u32`` whose two halves Philox uses; written as a uint64
    product the compiler splits it into a ``mul.wide`` for the high word and a second
    ``mul.lo`` for the low word (one multiply more per Philox multiply).
    """
    ...


@wp.func
def philox4x32_10(c: wp.vec4ui, k: wp.vec2ui) -> wp.vec4ui:
    """Philox4x32 with 10 rounds: 128 random bits from counter ``c`` and key ``k``."""
    c0 = c[0]
    c1 = c[1]
    c2 = c[2]
    c3 = c[3]
    k0 = k[0]
    k1 = k[1]
    for _r in range(10):
        p0 = mul_wide(c0, PHILOX_M0)
        p1 = mul_wide(c2, PHILOX_M1)
        hi0 = wp.uint32(p0 >> wp.uint64(32))
        lo0 = wp.uint32(p0)
        hi1 = wp.uint32(p1 >> wp.uint64(32))
        lo1 = wp.uint32(p1)
        c0 = hi1 ^ c1 ^ k0
        c1 = lo1
        c2 = hi0 ^ c3 ^ k1
        c3 = lo0
        k0 = k0 + PHILOX_W0
        k1 = k1 + PHILOX_W1
    return wp.vec4ui(c0, c1, c2, c3)


@wp.func
def stream_key(particle: wp.int32, seed: wp.uint32) -> wp.vec3ui:
    """One particle's stream: ``(seed, 0)`` (the Philox key) and the particle id."""
    return wp.vec3ui(seed, wp.uint32(0), wp.uint32(particle))


@wp.func
def step_counter(stream: wp.vec3ui, k: wp.int64, tag: wp.uint32, j: wp.uint32) -> wp.vec4ui:
    """Counter ``(low32(k), high32(k), particle, tag << 24 | j)`` for the int64 index ``k >= 0``
    and ``j < 2^24``."""
    ku = wp.uint64(k)
    return wp.vec4ui(wp.uint32(ku & wp.uint64(0xFFFFFFFF)), wp.uint32(ku >> wp.uint64(32)), stream[2],
                     (tag << wp.uint32(24)) | j)


@wp.func
def random_bits(stream: wp.vec3ui, k: wp.int64, tag: wp.uint32, j: wp.uint32) -> wp.vec4ui:
    """Philox output of one particle's stream for index ``k``, tag and sub-index ``j``."""
    return philox4x32_10(step_counter(stream, k, tag, j), wp.vec2ui(stream[0], stream[1]))


# ----------------------------------------------------------------------------- uniforms


@wp.func
def uniform_open(r: wp.uint32, like: wp.float32) -> wp.float32:
    """Uniform in (0, 1) from 23 random bits: ``(m + 1/2) 2^-23``, exact in float32.

    Range ``[2^-24, 1 - 2^-24]``: never 0 (so ``log`` is finite) and never 1.
    """
    # m 2^-23 + 2^-24 = (2m + 1) 2^-24 (exact): one fused multiply-add
    m = wp.float32(r >> wp.uint32(9))
    return m * wp.float32(1.1920928955078125e-07) + wp.float32(5.9604644775390625e-08)


#: ``2^-32``: a 32-bit word's uniform is ``(uw + 1/2) WORD_SCALE`` (``word_uniform``).
WORD_SCALE = 2.0**-32


def word_uniform_cpp(word: str) -> str:
    """``word_uniform`` as a C++ expression of the ``uint32_t`` named ``word`` (the CPU lanes
    kernel's native snippet, ``cpu_lanes.py``): the same operations in the same order."""
    return f"((double)({word}) + 0.5) * {WORD_SCALE!r}"


@wp.func
def word_uniform(uw: wp.uint32) -> wp.float64:
    """``(uw + 1/2) 2^-32``, exact in float64: the uniform of a 32-bit word, which every inversion
    of a word uses (the host's integer thresholds are its bounds: ``escape.laws.word_threshold``).
    The literal is ``WORD_SCALE`` (a ``wp.constant`` would be loaded, not an immediate: other
    SASS for the Poisson count kernel)."""
    return wp.float64((wp.float64(uw) + wp.float64(0.5)) * wp.float64(2.3283064365386963e-10))


@wp.func
def word_select(uw: wp.uint32, t0: wp.uint32, t1: wp.uint32, t2: wp.uint32, v0: Any, v1: Any, v2: Any,
                v3: Any):
    """``v_j`` for the uniform word ``uw`` in ``(t_{j-1}, t_j]`` of the increasing integer thresholds
    ``t0 <= t1 <= t2`` (``v3`` above ``t2``): three comparisons and selects, no branch. The common
    entries of a count law's inversion table (the Poisson law's ``pulse_jump``, the bipoisson
    law's ``bipoisson_jump``); Warp inlines it."""
    v = v0
    if uw > t0:
        v = v1
    if uw > t1:
        v = v2
    if uw > t2:
        v = v3
    return v


@wp.func
def uniform_open(r: wp.uint32, like: wp.float64) -> wp.float64:  # noqa: F811 - Warp overload
    """Uniform in (0, 1) from 32 random bits: ``(r + 1/2) 2^-32``, exact in float64, the number of
    ``word_uniform``, written ``r 2^-32 + 2^-33`` (one DFMA: the samplers' form)."""
    return wp.float64(r) * wp.float64(2.3283064365386963e-10) + wp.float64(1.1641532182693481e-10)


@wp.func
def normal_pair(r0: wp.uint32, r1: wp.uint32, like: Any):
    """Two independent standard normals from two random words (Box-Muller, both outputs).

    The largest |z| is ``sqrt(-2 ln u_min)``: 5.6 in float32, 6.8 in float64.
    """
    u1 = uniform_open(r0, like)
    u2 = uniform_open(r1, like)
    rad = wp.sqrt(type(like)(-1.3862943611198906) * wp.log2(u1))  # -2 ln u1 = -2 ln(2) log2(u1)
    # angle in (-pi, pi): the range where CUDA's fast-math __sinf/__cosf are most accurate
    phi = type(like)(TWO_PI) * (u2 - type(like)(0.5))
    return rad * wp.cos(phi), rad * wp.sin(phi)


@wp.func
def exponential(r: wp.uint32, rate: wp.float64) -> wp.float64:
    """Exponential waiting time with the given rate (> 0), in float64: ``-ln(u) / rate``."""
    return -wp.log(uniform_open(r, wp.float64(0.0))) / rate


# ----------------------------------------------------------------------------- Poisson


@wp.func
def poisson_inversion(u: wp.float64, mu: wp.float64, emu: wp.float64) -> wp.int32:
    """Poisson(mu) by sequential inversion of one uniform ``u``; ``emu = exp(-mu)``.

    Exact (up to rounding) for ``mu < POISSON_PTRS_MIN``; the common case ``u <= exp(-mu)``
    (no pulse, probability ``1 - mu`` for small ``mu``) costs one comparison. The loop stops
    at n = 200 (P(n > 200 | mu < 10) < 1e-180) so rounding of the cumulative sum can never
    make it run away.
    """
    p = emu
    cdf = emu
    n = wp.int32(0)
    while u > cdf and n < 200:
        n = n + 1
        p = p * mu / wp.float64(n)
        cdf = cdf + p
    return n


@wp.func
def log_factorial(k: wp.int32) -> wp.float64:
    """``ln(k!) = lgamma(k + 1)`` (Stirling series with upward shift, as NumPy's loggam)."""
    x = wp.float64(k) + wp.float64(1.0)
    if x <= wp.float64(2.0):
        return wp.float64(0.0)
    n = wp.int32(0)
    if x < wp.float64(7.0):
        n = wp.int32(wp.float64(7.0) - x)
    x0 = x + wp.float64(n)
    x2 = wp.float64(1.0) / (x0 * x0)
    gl0 = wp.float64(-1.39243221690590e00)
    gl0 = gl0 * x2 + wp.float64(1.796443723688307e-01)
    gl0 = gl0 * x2 + wp.float64(-2.955065359477124e-02)
    gl0 = gl0 * x2 + wp.float64(6.410256410256410e-03)
    gl0 = gl0 * x2 + wp.float64(-1.917526917526918e-03)
    gl0 = gl0 * x2 + wp.float64(8.417508417508418e-04)
    gl0 = gl0 * x2 + wp.float64(-5.952380952380952e-04)
    gl0 = gl0 * x2 + wp.float64(7.936507936507937e-04)
    gl0 = gl0 * x2 + wp.float64(-2.777777777777778e-03)
    gl0 = gl0 * x2 + wp.float64(8.333333333333333e-02)
    gl = gl0 / x0 + wp.float64(0.9189385332046727) + (x0 - wp.float64(0.5)) * wp.log(x0) - x0
    for _i in range(n):
        x0 = x0 - wp.float64(1.0)
        gl = gl - wp.log(x0)
    return gl


@wp.func
def poisson_ptrs(mu: wp.float64, key: wp.vec3ui, k: wp.int64) -> wp.int32:
    """Poisson(mu) for ``mu >= 10`` by Hoermann's transformed rejection (PTRS, 1993).

    Uniform pairs come from counters ``(k, TAG_POISSON, j)``, two attempts per Philox call;
    the acceptance rate is above 0.9, so the loop almost always ends at once.
    """
    return poisson_ptrs_tagged(mu, key, k, TAG_POISSON)


@wp.func
def poisson_ptrs_tagged(mu: wp.float64, key: wp.vec3ui, k: wp.int64, tag: wp.uint32) -> wp.int32:
    """``poisson_ptrs`` on the counters ``(k, tag, j)`` (independent counts at one step)."""
    slam = wp.sqrt(mu)
    loglam = wp.log(mu)
    b = wp.float64(0.931) + wp.float64(2.53) * slam
    a = wp.float64(-0.059) + wp.float64(0.02483) * b
    invalpha = wp.float64(1.1239) + wp.float64(1.1328) / (b - wp.float64(3.4))
    vr = wp.float64(0.9277) - wp.float64(3.6224) / (b - wp.float64(2.0))
    one = wp.float64(0.0)
    result = wp.int32(-1)
    j = wp.uint32(0)
    while result < 0:
        r = random_bits(key, k, tag, j)
        j = j + wp.uint32(1)
        for half in range(2):
            if result < 0:
                uu = uniform_open(r[2 * half], one) - wp.float64(0.5)
                v = uniform_open(r[2 * half + 1], one)
                us = wp.float64(0.5) - wp.abs(uu)
                kk = wp.int32(wp.floor((wp.float64(2.0) * a / us + b) * uu + mu + wp.float64(0.43)))
                if us >= wp.float64(0.07) and v <= vr:
                    result = kk
                elif kk >= 0 and not (us < wp.float64(0.013) and v > us):
                    lhs = wp.log(v) + wp.log(invalpha) - wp.log(a / (us * us) + b)
                    rhs = -mu + wp.float64(kk) * loglam - log_factorial(kk)
                    if lhs <= rhs:
                        result = kk
    return result


@wp.func
def poisson_tagged(u: wp.float64, mu: wp.float64, emu: wp.float64, key: wp.vec3ui, k: wp.int64,
                   tag: wp.uint32) -> wp.int32:
    """Poisson(mu) count for any mean: inversion on ``u`` below ``POISSON_PTRS_MIN``, PTRS on the
    counters ``(k, tag, j)`` above (independent counts at one step: the bipoisson law's)."""
    if mu < POISSON_PTRS_MIN:
        return poisson_inversion(u, mu, emu)
    return poisson_ptrs_tagged(mu, key, k, tag)


@wp.func
def poisson(u: wp.float64, mu: wp.float64, emu: wp.float64, key: wp.vec3ui, k: wp.int64) -> wp.int32:
    """Poisson(mu) count for any mean: inversion on ``u`` below 10, PTRS (own draws) above."""
    return poisson_tagged(u, mu, emu, key, k, TAG_POISSON)


@wp.func
def pulse_count(uw: wp.uint32, prm: Any) -> wp.int32:
    """Pulses in one step of the 'count' scheme, ``n ~ Poisson(mu)`` with ``mu < POISSON_PTRS_MIN``.

    Inversion of the uniform word ``uw`` with integer thresholds: ``thr_j = floor(F(j) 2^32 -
    1/2)`` for the Poisson CDF ``F`` (host side, ``escape.laws.poisson.poisson_thresholds``), so
    ``n = j`` exactly when ``thr_{j-1} < uw <= thr_j``, as the float64 inversion on
    ``word_uniform(uw)`` would give. The common counts 0-3 cost four integer comparisons and no
    branch; only ``uw > thr3`` (``n >= 4``, probability ~ mu^4/24) takes the float64 inversion
    loop. No shot noise: all thresholds ``2^32 - 1`` (never exceeded).
    """
    n = wp.int32(0)
    if uw > prm.thr0:
        n = n + 1
    if uw > prm.thr1:
        n = n + 1
    if uw > prm.thr2:
        n = n + 1
    if uw > prm.thr3:
        n = poisson_inversion(word_uniform(uw), prm.mu, prm.emu)
    return n
