"""The CPU escape kernel's vector core: 16 particles per thread, in native C++.

Warp's CPU code runs one thread (one particle) after the other, each step a dependent chain,
and the Box-Muller transform goes through scalar libm calls: the core waits on latency
(docs/performance.md). ``advance_lanes`` advances 16 particles at once as clang vector types
(``ext_vector_type``), which the compiler lowers to SIMD code whatever the target (AVX2 or
AVX-512 with Warp's ``-march=native``). Plain loops over the lanes, as before 2026-12-24, came
out of Warp 1.20's clang as scalar code (``objdump``: ``vmulss``, ``imul``; its library carries
``-fno-vectorize -fno-slp-vectorize`` beside ``-march=native``), which left an AVX2 core at 2x
the scalar kernel. Vectorised: Philox4x32-10, Box-Muller and the Heun step of the 'count' scheme
with the pulse jump from the integer thresholds; the rare per-lane work (exits, four or more
pulses, libm's Box-Muller) loops over the lanes.

It computes what ``escape_kernel`` computes, with one difference: the logarithm, sine and
cosine of the Box-Muller transform are polynomials instead of libm calls: the normals are
within 3 float32 ulps of the exact transform of the same random words, closer than libm's
path (tests/kernels/test_cpu_lanes.py; the measured errors: docs/performance.md). Everything else is
the same arithmetic in the same order, with floating-point contraction off (no FMA), so it
matches the scalar kernel bit for bit when given the same normals: the random words,
uniforms, pulse counts and jumps, the Heun step, the exit test (one branch per pair, the
pair's second step redone from the restart when the first exited), escape recording and
parking on a full buffer.

Scope: the 'count' scheme, float32, the cubic and harmonic potentials and means per step
below ``POISSON_PTRS_MIN``; the lanes kernel (``escape_kernel.make_escape_kernel`` with
``LANES``) hands every other case, and the irregular particles (parked on a full buffer, odd
step index, odd last step), to the scalar code of ``run_particle``.
"""

import warp as wp

from .params import POISSON_STEP_PARAMS, POISSON_TABLE, POISSON_TABLE_PARAMS, EventBuffer
from .potentials import KIND_CUBIC
from .rng import word_uniform_cpp

#: Particles per thread of the lanes kernel (one AVX-512 register of float32).
LANES = 16

#: Lanes-kernel modes (``escape_kernel.make_escape_kernel``'s ``LANES``): off (the scalar
#: kernel), polynomial Box-Muller, libm's Box-Muller (bit for bit the scalar kernel), probe
#: (tests: store the first pair's normals instead of advancing).
LANES_OFF, LANES_POLY, LANES_LIBM, LANES_PROBE = 0, 1, 2, 3

#: The Poisson count regimes (``ptrs``) the lanes kernel covers, and the struct each takes: the
#: integer thresholds (0, ``advance_lanes``) and the wide table (``POISSON_TABLE``,
#: ``advance_lanes_table``).
LANES_REGIMES = {0: POISSON_STEP_PARAMS[wp.float32], POISSON_TABLE: POISSON_TABLE_PARAMS[wp.float32]}

_TEMPLATE = f"""
#pragma clang fp contract(off)
constexpr int L = {LANES};
constexpr int kind_cubic = {int(KIND_CUBIC)};
const int libm = mode == {LANES_LIBM}, probe = mode == {LANES_PROBE};
""" + r"""
// the lanes as clang vector types: SIMD code whatever Warp's clang vectorisers do (module docstring)
typedef float vf __attribute__((ext_vector_type(L)));
typedef int32_t vi __attribute__((ext_vector_type(L)));
typedef uint32_t vu __attribute__((ext_vector_type(L)));
typedef int64_t vk __attribute__((ext_vector_type(L)));
typedef uint64_t vq __attribute__((ext_vector_type(L)));
typedef uint64_t vq2 __attribute__((ext_vector_type(L / 2)));
// the high and low words of the 32 x 32 -> 64-bit products a M, on the 64-bit view of the lanes
// (lanes 2i, 2i + 1 the low and high half of word i): two even-lane multiplies (pmuludq on x86)
// and no widening of the lanes
auto mulhilo = [](const vu a, const uint64_t m, vu& hi, vu& lo) {
    const vq2 w = (vq2)(a);
    const vq2 pe = (w & 0xffffffffull) * m, po = (w >> 32) * m;
    hi = (vu)((pe >> 32) | (po & 0xffffffff00000000ull));
    lo = (vu)((pe & 0xffffffffull) | (po << 32));
};
// the step parameters as local constants (no aliasing with the arrays written below)
const float p0 = prm.p0, p1 = prm.p1, alpha = prm.alpha, dt = prm.dt, g = prm.g, kick = prm.kick;
const float drift = prm.drift, jump1 = prm.jump1, jump2 = prm.jump2, jump3 = prm.jump3;
const float x_exit = prm.x_exit, x_min = prm.x_min;
const double mu = prm.mu, emu = prm.emu;
const uint32_t thr0 = prm.thr0, thr1 = prm.thr1, thr2 = prm.thr2, thr3 = prm.thr3;
const int capacity = ev.capacity;
const uint32_t M0 = 0xD2511F53u, M1 = 0xCD9E8D57u, W0 = 0x9E3779B9u, W1 = 0xBB67AE85u;
vf X, Y;
vk K;
vu P;
vi on;  // -1: the lane advances, 0: not
for (int l = 0; l < L; ++l) {
    const int i = base + l;
    const int o = (mask >> l) & 1;
    on[l] = -o;
    X[l] = o ? x[i] : x_min;
    Y[l] = o ? y[i] : 0.0f;
    K[l] = o ? step[i] : 0;
    P[l] = uint32_t(pid0 + i);
}
COUNT_FUNCS
// escape at step k of lane l: record and restart (returns 0), or park on a full buffer (1)
auto exited = [&](int l, float& xv, float& yv, int64_t k) -> int {
    const int i = base + l;
    const int slot = __atomic_fetch_add(&ev.count[0], 1, __ATOMIC_RELAXED);
    if (slot < capacity) {
        ev.pid[slot] = int32_t(pid0 + i);
        ev.steps[slot] = k - start[i];
        start[i] = k;
        xv = x_min;
        yv = 0.0f;
        return 0;
    }
    return 1;
};
// the Heun step (kernels/integrator.heun, same operations in the same order), on a lane's
// floats or on the vectors of all lanes
#define ESCAPE_DU(xv) (kind == kind_cubic ? p0 - p1 * (xv) * (xv) : p0 * (xv))
#define ESCAPE_HEUN(xv, yv, dn) do { \
    const auto f0_ = -alpha * (yv) - ESCAPE_DU(xv); \
    const auto xp_ = (xv) + (yv) * dt; \
    const auto yp_ = (yv) + f0_ * dt + (dn); \
    const auto f1_ = -alpha * yp_ - ESCAPE_DU(xp_); \
    const float hh_ = 0.5f * dt; \
    (xv) = (xv) + ((yv) + yp_) * hh_; \
    (yv) = yp_ + (f1_ - f0_) * hh_; \
} while (0)
int blocked = 0;
for (int j = 0; j < n_pairs; ++j) {
    // Philox4x32-10 of the counter (m, m >> 32, pid, 0), m = step / 2 (rng.philox)
    const vq m = __builtin_convertvector(K >> 1, vq);
    vu c0 = __builtin_convertvector(m, vu), c1 = __builtin_convertvector(m >> 32, vu), c2 = P, c3 = 0u;
    uint32_t k0 = seed, k1 = 0u;
    for (int r = 0; r < 10; ++r) {
        vu h0, l0, h1, l1;
        mulhilo(c0, M0, h0, l0);
        mulhilo(c2, M1, h1, l1);
        const vu n0 = h1 ^ c1 ^ k0;
        const vu n2 = h0 ^ c3 ^ k1;
        c1 = l1; c3 = l0; c0 = n0; c2 = n2;
        k0 += W0; k1 += W1;
    }
    // Box-Muller on u1, u2 = (m + 1/2) 2^-23, m the top 23 bits (rng.uniform_open); the
    // conversions are exact (m < 2^23), signed or not
    const float ulp = 1.1920928955078125e-07f, half = 5.9604644775390625e-08f;
    const vf u1 = __builtin_convertvector((vi)(c0 >> 9), vf) * ulp + half;
    const vf u2 = __builtin_convertvector((vi)(c1 >> 9), vf) * ulp + half;
    vf ZA, ZB;
    if (libm) {
        // rng.normal_pair as compiled for the CPU (for the bit-for-bit tests)
        for (int l = 0; l < L; ++l) {
            const float rad = wp::sqrt((float)(-1.3862943611198906) * wp::log2(u1[l]));
            const float phi = (float)(6.283185307179586) * (u2[l] - 0.5f);
            ZA[l] = rad * wp::cos(phi);
            ZB[l] = rad * wp::sin(phi);
        }
    } else {
        // ln u1 = e ln 2 + ln m, m in [sqrt(1/2), sqrt(2)): 2 atanh((m - 1)/(m + 1)) series
        const vi b = (vi)(u1);
        const vi mb = (b & 0x007fffff) | 0x3f800000;
        const vf m1 = (vf)(mb);
        const vi up = m1 > 1.41421356f;  // -1 where m is halved (and the exponent raised)
        const vf mf = up ? 0.5f * m1 : m1;
        const vi e = ((b >> 23) & 0xff) - 127 - up;
        const vf t = (mf - 1.0f) / (mf + 1.0f);
        const vf t2 = t * t;
        const vf lnm = 2.0f * t * (1.0f + t2 * (0.33333334f + t2 * (0.2f + t2 * (0.14285715f
                       + t2 * 0.11111111f))));
        const vf ef = __builtin_convertvector(e, vf);
        const vf rad = __builtin_elementwise_sqrt(-2.0f * (ef * 0.6931472f + lnm));
        // angle 2 pi (u2 - 1/2) = q pi/2 + w: q the integer nearest 4 (u2 - 1/2), |w| <= pi/4
        const vf h = u2 - 0.5f;
        const vf qf = __builtin_elementwise_rint(4.0f * h);
        const vf w = (h - 0.25f * qf) * 6.2831855f;
        const vf w2 = w * w;
        const vf sw = w * (1.0f + w2 * (-0.16666667f + w2 * (0.008333334f + w2 * (-1.984127e-04f
                      + w2 * 2.7557319e-06f))));
        const vf cw = 1.0f + w2 * (-0.5f + w2 * (0.041666668f + w2 * (-0.0013888889f
                      + w2 * (2.4801588e-05f + w2 * -2.7557319e-07f))));
        const vi qi = __builtin_convertvector(qf, vi) & 3;
        const vf cs = qi == 0 ? cw : (qi == 1 ? -sw : (qi == 2 ? -cw : sw));
        const vf sn = qi == 0 ? sw : (qi == 1 ? cw : (qi == 2 ? -sw : -cw));
        ZA = rad * cs;
        ZB = rad * sn;
    }
    if (probe) {
        // diagnostic (tests): the first pair's normals in place of the state, nothing advanced
        X = ZA; Y = ZB;
        break;
    }
    PULSE_JUMPS
    vf XA = X, YA = Y;
    ESCAPE_HEUN(XA, YA, g * ZA + CA);
    vf XB = XA, YB = YA;
    ESCAPE_HEUN(XB, YB, g * ZB + CB);
    const vi out = on & ((XA >= x_exit) | (XB >= x_exit));
    if (__builtin_reduce_or(out)) {
        // rare: the pair's exit tests in order, lane by lane (as run_particle)
        for (int l = 0; l < L; ++l) {
            if (!out[l]) continue;
            float xa = XA[l], ya = YA[l], xb = XB[l], yb = YB[l];
            if (xa >= x_exit) {
                if (exited(l, xa, ya, K[l] + 1)) {
                    X[l] = xa; Y[l] = ya; K[l] = K[l] + 1; on[l] = 0; blocked |= 1 << l;
                    continue;
                }
                xb = xa; yb = ya;
                ESCAPE_HEUN(xb, yb, g * ZB[l] + CB[l]);
            }
            if (xb >= x_exit && exited(l, xb, yb, K[l] + 2)) {
                X[l] = xb; Y[l] = yb; K[l] = K[l] + 2; on[l] = 0; blocked |= 1 << l;
                continue;
            }
            XB[l] = xb; YB[l] = yb;
        }
    }
    X = on ? XB : X;
    Y = on ? YB : Y;
    K = K + (__builtin_convertvector(on, vk) & 2);
}
#undef ESCAPE_HEUN
#undef ESCAPE_DU
for (int l = 0; l < L; ++l) {
    if ((mask >> l) & 1) {
        const int i = base + l;
        x[i] = X[l]; y[i] = Y[l]; step[i] = K[l];
    }
}
return blocked;
"""


# the Poisson count of the small means: integer thresholds, n >= 4 by the float64 inversion
_THRESHOLDS = (r"""
// the shot-noise jump of a step with n >= 4 pulses (rare), as kernels/laws/poisson.pulse_jump
auto big_jump = [&](uint32_t uw) -> float {
    const double u = WORD_UNIFORM;
    double p = emu, cdf = emu;
    int n = 0;
    while (u > cdf && n < 200) { n = n + 1; p = p * mu / (double)(n); cdf = cdf + p; }
    return kick * (float)(n) - drift;
};
""", r"""
    // pulse jumps from the integer thresholds (laws/poisson.pulse_jump); n >= 4 below
    vf CA = c2 > thr2 ? jump3 : (c2 > thr1 ? jump2 : (c2 > thr0 ? jump1 : -drift));
    vf CB = c3 > thr2 ? jump3 : (c3 > thr1 ? jump2 : (c3 > thr0 ? jump1 : -drift));
    if (__builtin_reduce_or((c2 > thr3) | (c3 > thr3))) {
        // lane by lane on arrays (element access of the vectors in this loop cost 20 %)
        float ca[L], cb[L];
        uint32_t wa[L], wb[L];
        __builtin_memcpy(ca, &CA, sizeof ca); __builtin_memcpy(cb, &CB, sizeof cb);
        __builtin_memcpy(wa, &c2, sizeof wa); __builtin_memcpy(wb, &c3, sizeof wb);
        for (int l = 0; l < L; ++l) {
            if (wa[l] > thr3) ca[l] = big_jump(wa[l]);
            if (wb[l] > thr3) cb[l] = big_jump(wb[l]);
        }
        __builtin_memcpy(&CA, ca, sizeof ca); __builtin_memcpy(&CB, cb, sizeof cb);
    }
""")

# the Poisson count of the wide table (ptrs = 2, kernels/poisson_table.poisson_table_count)
_TABLE = (r"""
const uint32_t* const tab = prm.ptab.data;
const int pwidth = prm.pwidth, plo = prm.plo;
// c = #{j : tab[j] < uw}: the branch-free binary search, the same halvings for every lane
auto table_index = [&](const vu uw) -> vi {
    vi c = 0;
    for (int h = pwidth >> 1; h > 0; h >>= 1) {
        vu t;
        for (int l = 0; l < L; ++l) t[l] = tab[c[l] + h - 1];
        c = c + ((uw > t) & h);
    }
    vu t;
    for (int l = 0; l < L; ++l) t[l] = tab[c[l]];
    return c - (uw > t);  // a true comparison is -1
};
// beyond the table's ends (c = 0 or pwidth, rare): the float64 inversion from its end
auto table_tail = [&](uint32_t uw, int c) -> int {
    const double u = WORD_UNIFORM;
    int n = plo + c;
    if (c == 0) {
        double cdf = prm.pcdf_lo, p = prm.ppmf_lo;
        while (n > 0) {
            const double below = cdf - p;
            if (u > below) break;
            cdf = below;
            p = p * (double)(n) / mu;
            n = n - 1;
        }
    } else {
        n = n - 1;
        double cdf = prm.pcdf_hi, p = prm.ppmf_hi;
        int it = 0;
        while (it < 100000) {
            n = n + 1;
            p = p * mu / (double)(n);
            cdf = cdf + p;
            it = it + 1;
            if (u <= cdf) break;
        }
    }
    return n;
};
""", r"""
    // pulse jumps kick n - drift, n = plo + c from the wide table
    vi NA = table_index(c2), NB = table_index(c3);
    // c = 0 with plo = 0 is the count 0 itself (the tail's loop would not run)
    const int low = plo > 0 ? 0 : -1;
    if (__builtin_reduce_or((NA == low) | (NA == pwidth) | (NB == low) | (NB == pwidth))) {
        for (int l = 0; l < L; ++l) {
            NA[l] = (NA[l] == low || NA[l] == pwidth) ? table_tail(c2[l], NA[l]) : plo + NA[l];
            NB[l] = (NB[l] == low || NB[l] == pwidth) ? table_tail(c3[l], NB[l]) : plo + NB[l];
        }
    } else {
        NA = NA + plo;
        NB = NB + plo;
    }
    const vf CA = kick * __builtin_convertvector(NA, vf) - drift;
    const vf CB = kick * __builtin_convertvector(NB, vf) - drift;
""")


def _snippet(count: tuple[str, str]) -> str:
    """The lanes kernel's C++ with the Poisson count ``count`` (its preamble, its pair's jumps
    ``CA``, ``CB``)."""
    return (_TEMPLATE.replace("COUNT_FUNCS", count[0]).replace("PULSE_JUMPS", count[1].strip())
            .replace("WORD_UNIFORM", word_uniform_cpp("uw")))  # rng.word_uniform, in C++


@wp.func_native(_snippet(_THRESHOLDS))
def advance_lanes(x: wp.array(dtype=wp.float32), y: wp.array(dtype=wp.float32),
                  step: wp.array(dtype=wp.int64), start: wp.array(dtype=wp.int64), base: int, mask: int,
                  n_pairs: int, pid0: int, seed: wp.uint32, kind: int, mode: int,
                  prm: POISSON_STEP_PARAMS[wp.float32], ev: EventBuffer) -> int:
    """Advance the particles ``base + l`` (lanes ``l`` set in ``mask``; even step index, not
    parked) by ``n_pairs`` pairs of steps; returns the mask of lanes parked on a full buffer.
    ``kind``: the potential (cubic or harmonic). ``mode``: ``LANES_POLY``, Box-Muller through
    polynomials; ``LANES_LIBM``, through Warp's ``log2``, ``cos``, ``sin`` (``rng.normal_pair``'s
    values, for the bit-for-bit tests); ``LANES_PROBE`` (tests), store the first pair's normals
    ``(z_2m, z_2m+1)`` in ``x, y`` instead of advancing."""
    ...


@wp.func_native(_snippet(_TABLE))
def advance_lanes_table(x: wp.array(dtype=wp.float32), y: wp.array(dtype=wp.float32),
                        step: wp.array(dtype=wp.int64), start: wp.array(dtype=wp.int64), base: int, mask: int,
                        n_pairs: int, pid0: int, seed: wp.uint32, kind: int, mode: int,
                        prm: POISSON_TABLE_PARAMS[wp.float32], ev: EventBuffer) -> int:
    """``advance_lanes`` in the Poisson count's wide-table regime (``ptrs = params.POISSON_TABLE``):
    each step's count from the table of ``prm`` (``poisson_table.poisson_table_count``'s search on
    the same word, its float64 tails beyond the table lane by lane)."""
    ...
