"""The CPU escape kernel's vector core: 16 particles per thread, in native C++.

Warp's CPU code runs one thread (one particle) after the other, each step a dependent chain,
and the Box-Muller transform goes through scalar libm calls: the core waits on latency
(docs/performance.md). ``advance_lanes`` advances 16 particles at once in plain loops over the
lanes that the compiler turns into SIMD code (AVX2/AVX-512 with Warp's ``-march=native``):
Philox4x32-10, Box-Muller and the Heun step of the 'count' scheme with the pulse jump from the
integer thresholds.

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

from .params import POISSON_STEP_PARAMS, EventBuffer
from .potentials import KIND_CUBIC
from .rng import word_uniform_cpp

#: Particles per thread of the lanes kernel (one AVX-512 register of float32).
LANES = 16

#: Lanes-kernel modes (``escape_kernel.make_escape_kernel``'s ``LANES``): off (the scalar
#: kernel), polynomial Box-Muller, libm's Box-Muller (bit for bit the scalar kernel), probe
#: (tests: store the first pair's normals instead of advancing).
LANES_OFF, LANES_POLY, LANES_LIBM, LANES_PROBE = 0, 1, 2, 3

_SNIPPET = f"""
#pragma clang fp contract(off)
constexpr int L = {LANES};
constexpr int kind_cubic = {int(KIND_CUBIC)};
const int libm = mode == {LANES_LIBM}, probe = mode == {LANES_PROBE};
""" + r"""
// the step parameters as local constants (no aliasing with the arrays written below)
const float p0 = prm.p0, p1 = prm.p1, alpha = prm.alpha, dt = prm.dt, g = prm.g, kick = prm.kick;
const float drift = prm.drift, jump1 = prm.jump1, jump2 = prm.jump2, jump3 = prm.jump3;
const float x_exit = prm.x_exit, x_min = prm.x_min;
const double mu = prm.mu, emu = prm.emu;
const uint32_t thr0 = prm.thr0, thr1 = prm.thr1, thr2 = prm.thr2, thr3 = prm.thr3;
const int capacity = ev.capacity;
const uint32_t M0 = 0xD2511F53u, M1 = 0xCD9E8D57u, W0 = 0x9E3779B9u, W1 = 0xBB67AE85u;
float X[L], Y[L];
int64_t K[L];
uint32_t P[L];
int on[L];
for (int l = 0; l < L; ++l) {
    on[l] = (mask >> l) & 1;
    const int i = base + l;
    X[l] = on[l] ? x[i] : x_min;
    Y[l] = on[l] ? y[i] : 0.0f;
    K[l] = on[l] ? step[i] : 0;
    P[l] = uint32_t(pid0 + i);
}
// the shot-noise jump of a step with n >= 4 pulses (rare), as kernels/laws/poisson.pulse_jump
auto big_jump = [&](uint32_t uw) -> float {
    const double u = WORD_UNIFORM;
    double p = emu, cdf = emu;
    int n = 0;
    while (u > cdf && n < 200) { n = n + 1; p = p * mu / (double)(n); cdf = cdf + p; }
    return kick * (float)(n) - drift;
};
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
// the Heun step (kernels/integrator.heun, same operations in the same order)
#define ESCAPE_DU(xv) (kind == kind_cubic ? p0 - p1 * (xv) * (xv) : p0 * (xv))
#define ESCAPE_HEUN(xv, yv, dn) do { \
    const float f0_ = -alpha * (yv) - ESCAPE_DU(xv); \
    const float xp_ = (xv) + (yv) * dt; \
    const float yp_ = (yv) + f0_ * dt + (dn); \
    const float f1_ = -alpha * yp_ - ESCAPE_DU(xp_); \
    const float hh_ = 0.5f * dt; \
    (xv) = (xv) + ((yv) + yp_) * hh_; \
    (yv) = yp_ + (f1_ - f0_) * hh_; \
} while (0)
int blocked = 0;
for (int j = 0; j < n_pairs; ++j) {
    uint32_t c0[L], c1[L], c2[L], c3[L];
    for (int l = 0; l < L; ++l) {
        const uint64_t m = uint64_t(K[l] >> 1);
        c0[l] = uint32_t(m); c1[l] = uint32_t(m >> 32); c2[l] = P[l]; c3[l] = 0u;
    }
    uint32_t k0 = seed, k1 = 0u;
    for (int r = 0; r < 10; ++r) {
        for (int l = 0; l < L; ++l) {
            const uint64_t q0 = uint64_t(c0[l]) * M0;
            const uint64_t q1 = uint64_t(c2[l]) * M1;
            const uint32_t n0 = uint32_t(q1 >> 32) ^ c1[l] ^ k0;
            const uint32_t n2 = uint32_t(q0 >> 32) ^ c3[l] ^ k1;
            c1[l] = uint32_t(q1); c3[l] = uint32_t(q0); c0[l] = n0; c2[l] = n2;
        }
        k0 += W0; k1 += W1;
    }
    float ZA[L], ZB[L], CA[L], CB[L];
    int anybig = 0;
    for (int l = 0; l < L; ++l) {
        // Box-Muller on u1, u2 = (m + 1/2) 2^-23, m the top 23 bits (rng.uniform_open)
        const float u1 = (float)(c0[l] >> 9) * 1.1920928955078125e-07f + 5.9604644775390625e-08f;
        const float u2 = (float)(c1[l] >> 9) * 1.1920928955078125e-07f + 5.9604644775390625e-08f;
        float rad, cs, sn;
        if (libm) {
            // rng.normal_pair as compiled for the CPU (for the bit-for-bit tests)
            rad = wp::sqrt((float)(-1.3862943611198906) * wp::log2(u1));
            const float phi = (float)(6.283185307179586) * (u2 - 0.5f);
            cs = wp::cos(phi);
            sn = wp::sin(phi);
        } else {
            // ln u1 = e ln 2 + ln m, m in [sqrt(1/2), sqrt(2)): 2 atanh((m - 1)/(m + 1)) series
            int32_t b; __builtin_memcpy(&b, &u1, 4);
            int e = ((b >> 23) & 0xff) - 127;
            const int32_t mb = (b & 0x007fffff) | 0x3f800000;
            float mf; __builtin_memcpy(&mf, &mb, 4);
            const int up = mf > 1.41421356f;
            mf = up ? 0.5f * mf : mf;
            e = e + up;
            const float t = (mf - 1.0f) / (mf + 1.0f);
            const float t2 = t * t;
            const float lnm = 2.0f * t * (1.0f + t2 * (0.33333334f + t2 * (0.2f + t2 * (0.14285715f
                              + t2 * 0.11111111f))));
            rad = __builtin_sqrtf(-2.0f * ((float)(e) * 0.6931472f + lnm));
            // angle 2 pi (u2 - 1/2) = q pi/2 + w: q the integer nearest 4 (u2 - 1/2), |w| <= pi/4
            const float h = u2 - 0.5f;
            const float qf = __builtin_rintf(4.0f * h);
            const float w = (h - 0.25f * qf) * 6.2831855f;
            const float w2 = w * w;
            const float sw = w * (1.0f + w2 * (-0.16666667f + w2 * (0.008333334f + w2 * (-1.984127e-04f
                             + w2 * 2.7557319e-06f))));
            const float cw = 1.0f + w2 * (-0.5f + w2 * (0.041666668f + w2 * (-0.0013888889f
                             + w2 * (2.4801588e-05f + w2 * -2.7557319e-07f))));
            const int qi = (int)(qf) & 3;
            cs = qi == 0 ? cw : (qi == 1 ? -sw : (qi == 2 ? -cw : sw));
            sn = qi == 0 ? sw : (qi == 1 ? cw : (qi == 2 ? -sw : -cw));
        }
        ZA[l] = rad * cs;
        ZB[l] = rad * sn;
        // pulse jumps from the integer thresholds (laws/poisson.pulse_jump); n >= 4 below
        const uint32_t ua = c2[l], ub = c3[l];
        CA[l] = ua > thr2 ? jump3 : (ua > thr1 ? jump2 : (ua > thr0 ? jump1 : -drift));
        CB[l] = ub > thr2 ? jump3 : (ub > thr1 ? jump2 : (ub > thr0 ? jump1 : -drift));
        anybig |= (ua > thr3) | (ub > thr3);
    }
    if (probe) {
        // diagnostic (tests): the first pair's normals in place of the state, nothing advanced
        for (int l = 0; l < L; ++l) { X[l] = ZA[l]; Y[l] = ZB[l]; }
        break;
    }
    if (anybig) {
        for (int l = 0; l < L; ++l) {
            if (c2[l] > thr3) CA[l] = big_jump(c2[l]);
            if (c3[l] > thr3) CB[l] = big_jump(c3[l]);
        }
    }
    float XA[L], YA[L], XB[L], YB[L];
    int any = 0;
    for (int l = 0; l < L; ++l) {
        float xa = X[l], ya = Y[l];
        ESCAPE_HEUN(xa, ya, g * ZA[l] + CA[l]);
        float xb = xa, yb = ya;
        ESCAPE_HEUN(xb, yb, g * ZB[l] + CB[l]);
        XA[l] = xa; YA[l] = ya; XB[l] = xb; YB[l] = yb;
        any |= on[l] & ((xa >= x_exit) | (xb >= x_exit));
    }
    if (any) {
        // rare: the pair's exit tests in order, lane by lane (as run_particle)
        for (int l = 0; l < L; ++l) {
            if (!on[l] || !((XA[l] >= x_exit) | (XB[l] >= x_exit))) continue;
            if (XA[l] >= x_exit) {
                if (exited(l, XA[l], YA[l], K[l] + 1)) {
                    X[l] = XA[l]; Y[l] = YA[l]; K[l] = K[l] + 1; on[l] = 0; blocked |= 1 << l;
                    continue;
                }
                XB[l] = XA[l]; YB[l] = YA[l];
                ESCAPE_HEUN(XB[l], YB[l], g * ZB[l] + CB[l]);
            }
            if (XB[l] >= x_exit && exited(l, XB[l], YB[l], K[l] + 2)) {
                X[l] = XB[l]; Y[l] = YB[l]; K[l] = K[l] + 2; on[l] = 0; blocked |= 1 << l;
            }
        }
    }
    for (int l = 0; l < L; ++l) {
        if (on[l]) { X[l] = XB[l]; Y[l] = YB[l]; K[l] = K[l] + 2; }
    }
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
""".replace("WORD_UNIFORM", word_uniform_cpp("uw"))  # rng.word_uniform, in C++


@wp.func_native(_SNIPPET)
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
