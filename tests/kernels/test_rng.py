"""Counter-based RNG (kernels/rng.py): Philox4x32-10 known answers, a pure-Python twin, and
statistics of the draws built on it (uniforms, normals, Poisson, exponential), independence
of particle streams.

Tolerances: every statistical check is ``|estimate - exact| < Z * standard error`` with the
standard error computed from the sample size (and the exact higher moments); ``Z = 5`` keeps
the false-alarm rate per check below 1e-6 for these fixed seeds while a real defect (a wrong
constant, a lost bit, a biased transform) shows up as tens of standard errors.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import warp as wp
from escape.kernels import escape_kernel as ek
from escape.kernels import rng
from escape.kernels.params import STEP_PARAMS
from escape.kernels.potentials import KIND_CUBIC
from scipy import stats

from escape.simulate import make_step_params, poisson_thresholds

wp.config.quiet = True
Z = 5.0
M32 = 0xFFFFFFFF

# Published known-answer vectors of Random123 (kat_vectors, philox4x32_10):
# counter (4 words), key (2 words) -> output (4 words).
KAT = [
    ((0x00000000, 0x00000000, 0x00000000, 0x00000000), (0x00000000, 0x00000000),
     (0x6627E8D5, 0xE169C58D, 0xBC57AC4C, 0x9B00DBD8)),
    ((0xFFFFFFFF, 0xFFFFFFFF, 0xFFFFFFFF, 0xFFFFFFFF), (0xFFFFFFFF, 0xFFFFFFFF),
     (0x408F276D, 0x41C83B0E, 0xA20BC7C6, 0x6D5451FD)),
    ((0x243F6A88, 0x85A308D3, 0x13198A2E, 0x03707344), (0xA4093822, 0x299F31D0),
     (0xD16CFE09, 0x94FDCCEB, 0x5001E420, 0x24126EA1)),
]


def philox_ref(counter, key, rounds: int = 10):
    """Pure-Python Philox4x32 (Salmon et al. 2011), written from the paper's definition."""
    c = [int(v) & M32 for v in counter]
    k = [int(v) & M32 for v in key]
    for _ in range(rounds):
        p0 = 0xD2511F53 * c[0]
        p1 = 0xCD9E8D57 * c[2]
        c = [((p1 >> 32) ^ c[1] ^ k[0]) & M32, p1 & M32, ((p0 >> 32) ^ c[3] ^ k[1]) & M32, p0 & M32]
        k = [(k[0] + 0x9E3779B9) & M32, (k[1] + 0xBB67AE85) & M32]
    return tuple(c)


# ----------------------------------------------------------------------------- kernels


@wp.kernel(enable_backward=False)
def _philox_kernel(c: wp.array(dtype=wp.vec4ui), k: wp.array(dtype=wp.vec2ui),
                   out: wp.array(dtype=wp.vec4ui)):
    i = wp.tid()
    out[i] = rng.philox4x32_10(c[i], k[i])


@wp.kernel(enable_backward=False)
def _stream_kernel(seed: wp.uint32, n_draws: int, out: wp.array2d(dtype=wp.vec4ui)):
    """out[p, j] = draw j (counter (j, 0, p, TAG_STEP << 24)) of particle p."""
    p = wp.tid()
    key = rng.stream_key(p, seed)
    for j in range(n_draws):
        out[p, j] = rng.random_bits(key, wp.int64(j), rng.TAG_STEP, wp.uint32(0))


@wp.kernel(enable_backward=False)
def _draws_kernel(seed: wp.uint32, n_draws: int, u32: wp.array2d(dtype=wp.float32),
                  u64: wp.array2d(dtype=wp.float64), z32: wp.array2d(dtype=wp.float32),
                  z64: wp.array2d(dtype=wp.float64), ex: wp.array2d(dtype=wp.float64)):
    """Per particle p and draw j: uniforms (both precisions), two normals each, an exponential."""
    p = wp.tid()
    key = rng.stream_key(p, seed)
    for j in range(n_draws):
        r = rng.random_bits(key, wp.int64(j), rng.TAG_STEP, wp.uint32(0))
        u32[p, j] = rng.uniform_open(r[0], wp.float32(0.0))
        u64[p, j] = rng.uniform_open(r[1], wp.float64(0.0))
        a32, b32 = rng.normal_pair(r[0], r[1], wp.float32(0.0))
        a64, b64 = rng.normal_pair(r[2], r[3], wp.float64(0.0))
        z32[p, 2 * j] = a32
        z32[p, 2 * j + 1] = b32
        z64[p, 2 * j] = a64
        z64[p, 2 * j + 1] = b64
        ex[p, j] = rng.exponential(r[3], wp.float64(2.5))


@wp.kernel(enable_backward=False)
def _poisson_kernel(seed: wp.uint32, mu: wp.float64, n_draws: int, out: wp.array2d(dtype=wp.int32)):
    p = wp.tid()
    key = rng.stream_key(p, seed)
    emu = wp.exp(-mu)
    for j in range(n_draws):
        r = rng.random_bits(key, wp.int64(j), rng.TAG_STEP, wp.uint32(0))
        u = rng.uniform_open(r[2], wp.float64(0.0))
        out[p, j] = rng.poisson(u, mu, emu, key, wp.int64(j))


@wp.kernel(enable_backward=False)
def _uniform_edges(words: wp.array(dtype=wp.uint32), u32: wp.array(dtype=wp.float32),
                   u64: wp.array(dtype=wp.float64)):
    i = wp.tid()
    u32[i] = rng.uniform_open(words[i], wp.float32(0.0))
    u64[i] = rng.uniform_open(words[i], wp.float64(0.0))


def _philox_device(counters, keys, device):
    c = wp.array(np.asarray(counters, dtype=np.uint32), dtype=wp.vec4ui, device=device)
    k = wp.array(np.asarray(keys, dtype=np.uint32), dtype=wp.vec2ui, device=device)
    out = wp.zeros(len(counters), dtype=wp.vec4ui, device=device)
    wp.launch(_philox_kernel, len(counters), inputs=[c, k, out], device=device)
    return out.numpy()


# ----------------------------------------------------------------------------- known answers


def test_reference_matches_published_vectors():
    for counter, key, expected in KAT:
        assert philox_ref(counter, key) == expected


def test_device_matches_published_vectors(device):
    out = _philox_device([v[0] for v in KAT], [v[1] for v in KAT], device)
    for row, (_, _, expected) in zip(out, KAT, strict=True):
        assert tuple(int(v) for v in row) == expected


def test_device_matches_reference_on_random_inputs(device):
    gen = np.random.default_rng(20240601)
    counters = gen.integers(0, 2**32, size=(2000, 4), dtype=np.uint64).astype(np.uint32)
    keys = gen.integers(0, 2**32, size=(2000, 2), dtype=np.uint64).astype(np.uint32)
    out = _philox_device(counters, keys, device)
    ref = np.array([philox_ref(c, k) for c, k in zip(counters, keys, strict=True)], dtype=np.uint32)
    np.testing.assert_array_equal(out, ref)


def test_stream_layout(device):
    """Particle p, draw j is Philox(counter=(j, 0, p, TAG_STEP << 24), key=(seed, 0)); the
    other tags and sub-indices sit in the top byte and low 24 bits of the fourth word."""
    seed, P, J = 123456789, 8, 5
    out = wp.zeros((P, J), dtype=wp.vec4ui, device=device)
    wp.launch(_stream_kernel, P, inputs=[wp.uint32(seed), J, out], device=device)
    got = out.numpy()
    for p in range(P):
        for j in range(J):
            assert tuple(int(v) for v in got[p, j]) == philox_ref((j, 0, p, 0), (seed, 0))
    tagged = wp.zeros(3, dtype=wp.vec4ui, device=device)
    wp.launch(_tagged_kernel, 1, inputs=[wp.uint32(seed), tagged], device=device)
    want = [philox_ref(((2**33 + 5) & M32, 2, 7, (1 << 24) | 3), (seed, 0)),
            philox_ref((9, 0, 7, (2 << 24) | 0xFFFFFF), (seed, 0)),
            philox_ref((0, 0, 7, 3 << 24), (seed, 0))]
    assert [tuple(int(v) for v in row) for row in tagged.numpy()] == want


@wp.kernel(enable_backward=False)
def _tagged_kernel(seed: wp.uint32, out: wp.array(dtype=wp.vec4ui)):
    key = rng.stream_key(7, seed)
    k = wp.int64(2) * wp.int64(4294967296) + wp.int64(5)
    out[0] = rng.random_bits(key, k, rng.TAG_PULSE, wp.uint32(3))
    out[1] = rng.random_bits(key, wp.int64(9), rng.TAG_POISSON, wp.uint32(0xFFFFFF))
    out[2] = rng.random_bits(key, wp.int64(0), rng.TAG_INIT, wp.uint32(0))


# ----------------------------------------------------------------------------- draws


@pytest.fixture(scope="module")
def draws():
    """Draws per device, computed once: 512 particles x 256 draws."""
    cache = {}

    def get(device):
        if device not in cache:
            P, J = 512, 256
            arrs = [wp.zeros((P, J), dtype=wp.float32, device=device),
                    wp.zeros((P, J), dtype=wp.float64, device=device),
                    wp.zeros((P, 2 * J), dtype=wp.float32, device=device),
                    wp.zeros((P, 2 * J), dtype=wp.float64, device=device),
                    wp.zeros((P, J), dtype=wp.float64, device=device)]
            wp.launch(_draws_kernel, P, inputs=[wp.uint32(7), J, *arrs], device=device)
            cache[device] = [a.numpy() for a in arrs]
        return cache[device]

    return get


def test_uniform_open_interval_edges(device):
    words = np.array([0, 1, 511, 512, 2**31, M32 - 511, M32], dtype=np.uint32)
    u32 = wp.zeros(len(words), dtype=wp.float32, device=device)
    u64 = wp.zeros(len(words), dtype=wp.float64, device=device)
    wp.launch(_uniform_edges, len(words), inputs=[wp.array(words, dtype=wp.uint32, device=device), u32, u64],
              device=device)
    a, b = u32.numpy(), u64.numpy()
    assert np.all(a > 0) and np.all(a < 1) and np.all(b > 0) and np.all(b < 1)
    assert a[0] == np.float32(2.0**-24) and a[-1] == np.float32(1 - 2.0**-24)
    assert b[0] == 2.0**-33 and b[-1] == 1 - 2.0**-33
    np.testing.assert_array_equal(b, (words.astype(np.float64) + 0.5) * 2.0**-32)


def test_uniform_moments(device, draws):
    for u in draws(device)[:2]:
        x = u.ravel().astype(np.float64)
        n = x.size
        assert x.min() > 0 and x.max() < 1
        assert abs(x.mean() - 0.5) < Z * math.sqrt(1 / 12 / n)
        # var of (x - 1/2)^2: E = 1/12, Var = 1/80 - 1/144
        assert abs(((x - 0.5) ** 2).mean() - 1 / 12) < Z * math.sqrt((1 / 80 - 1 / 144) / n)
        # distribution: Kolmogorov-Smirnov against U(0,1)
        assert stats.kstest(x, "uniform").pvalue > 1e-6


def test_normal_moments(device, draws):
    for z in draws(device)[2:4]:
        x = z.ravel().astype(np.float64)
        n = x.size
        k1, k2 = x.mean(), x.var(ddof=1)
        k3, k4 = stats.kstat(x, 3), stats.kstat(x, 4)
        # standard errors of the k-statistics of N(0,1): 1, sqrt(2), sqrt(6), sqrt(24) over sqrt(n)
        assert abs(k1) < Z / math.sqrt(n)
        assert abs(k2 - 1) < Z * math.sqrt(2 / n)
        assert abs(k3) < Z * math.sqrt(6 / n)
        assert abs(k4) < Z * math.sqrt(24 / n)
        assert stats.kstest(x, "norm").pvalue > 1e-6
        # the two Box-Muller outputs are uncorrelated
        a, b = z[:, 0::2].ravel(), z[:, 1::2].ravel()
        assert abs(np.corrcoef(a, b)[0, 1]) < Z / math.sqrt(a.size)


def test_exponential_moments(device, draws):
    x = draws(device)[4].ravel()
    rate, n = 2.5, x.size
    assert x.min() > 0
    assert abs(x.mean() - 1 / rate) < Z / rate / math.sqrt(n)
    assert abs(x.var() - 1 / rate**2) < Z * math.sqrt(8 / n) / rate**2  # Var(X^2)-ish: 8/rate^4
    assert stats.kstest(x, "expon", args=(0, 1 / rate)).pvalue > 1e-6


@pytest.mark.parametrize("mu", [0.001, 0.02, 0.5, 3.0, 9.99, 10.0, 37.0, 2500.0])
def test_poisson_moments_and_pmf(device, mu):
    """Inversion (mu < 10) and PTRS (mu >= 10): mean, variance and the pmf of the counts."""
    P, J = 512, 128
    out = wp.zeros((P, J), dtype=wp.int32, device=device)
    wp.launch(_poisson_kernel, P, inputs=[wp.uint32(11), float(mu), J, out], device=device)
    n_ = out.numpy().ravel().astype(np.float64)
    n = n_.size
    assert n_.min() >= 0
    assert abs(n_.mean() - mu) < Z * math.sqrt(mu / n)
    # Var of the sample variance of Poisson(mu): (mu + 2 mu^2) / n
    assert abs(n_.var(ddof=1) - mu) < Z * math.sqrt((mu + 2 * mu * mu) / n)
    # third cumulant is mu as well (the asymmetry the physics is about)
    assert abs(stats.kstat(n_, 3) - mu) < Z * math.sqrt((mu + 18 * mu**2 + 6 * mu**3) / n)
    # chi-square of the pmf over bins with >= 20 expected counts (plus the two tails)
    ks = np.arange(int(mu + 12 * math.sqrt(mu) + 20))
    expected = stats.poisson.pmf(ks, mu) * n
    keep = expected >= 20
    lo, hi = ks[keep].min(), ks[keep].max()
    obs = [np.count_nonzero(n_ < lo)] + [np.count_nonzero(n_ == k) for k in range(lo, hi + 1)]
    obs.append(np.count_nonzero(n_ > hi))
    exp = [stats.poisson.cdf(lo - 1, mu) * n] + list(expected[lo : hi + 1]) + [stats.poisson.sf(hi, mu) * n]
    obs, exp = np.array(obs, float), np.array(exp, float)
    m = exp > 0
    if m.sum() >= 2:
        chi2 = float((((obs - exp) ** 2)[m] / exp[m]).sum())
        assert stats.chi2.sf(chi2, m.sum() - 1) > 1e-6


# ----------------------------------------------------------------------------- independence


def test_streams_independent_between_particles(device):
    """Neighbouring particles (keys p, p+1) are uncorrelated; no two streams share a block."""
    P, J = 4096, 32
    out = wp.zeros((P, J), dtype=wp.vec4ui, device=device)
    wp.launch(_stream_kernel, P, inputs=[wp.uint32(0), J, out], device=device)
    words = out.numpy()  # (P, J, 4) uint32
    u = (words.astype(np.float64) + 0.5) / 2.0**32
    for lag in (1, 2, 64):
        a = u[:-lag].ravel()
        b = u[lag:].ravel()
        assert abs(np.corrcoef(a, b)[0, 1]) < Z / math.sqrt(a.size)
    # serial correlation along one stream (draw j vs j+1)
    a, b = u[:, :-1].ravel(), u[:, 1:].ravel()
    assert abs(np.corrcoef(a, b)[0, 1]) < Z / math.sqrt(a.size)
    # all P*J 128-bit blocks distinct: no particle replays another's (or its own) numbers;
    # with independent streams a collision has probability ~ (P J)^2 / 2^129 ~ 1e-31
    blocks = words.view(np.dtype((np.void, 16))).ravel()
    assert np.unique(blocks).size == blocks.size
    # and the first 32-bit word alone repeats only as often as birthday statistics allow
    first = words[:, :, 0].ravel()
    dup = first.size - np.unique(first).size
    expected_dup = first.size**2 / 2 / 2.0**32
    assert dup < expected_dup + Z * math.sqrt(expected_dup) + 1


def test_seeds_give_different_streams(device):
    P, J = 64, 16
    a = wp.zeros((P, J), dtype=wp.vec4ui, device=device)
    b = wp.zeros((P, J), dtype=wp.vec4ui, device=device)
    wp.launch(_stream_kernel, P, inputs=[wp.uint32(1), J, a], device=device)
    wp.launch(_stream_kernel, P, inputs=[wp.uint32(2), J, b], device=device)
    assert np.count_nonzero(a.numpy() == b.numpy()) < 5  # chance matches of 32-bit words only


@wp.kernel(enable_backward=False)
def _pulse_count_kernel(words: wp.array(dtype=wp.uint32), prm: STEP_PARAMS[wp.float64],
                        fast: wp.array(dtype=wp.int32), ref: wp.array(dtype=wp.int32),
                        jump: wp.array(dtype=wp.float64)):
    i = wp.tid()
    uw = words[i]
    key = rng.stream_key(1, wp.uint32(2))
    fast[i] = ek.pulse_count(uw, prm)
    jump[i] = ek.pulse_jump(uw, prm)
    u = wp.float64((wp.float64(uw) + wp.float64(0.5)) * wp.float64(2.3283064365386963e-10))
    ref[i] = rng.poisson(u, prm.mu, prm.emu, key, wp.int64(i))


@pytest.mark.parametrize("mu", [1e-6, 0.0883, 0.5, 3.0, 9.5, 9.999])
def test_integer_pulse_count_equals_float64_inversion(device, mu):
    """The kernel's integer-threshold count (``pulse_count``) must give exactly the count of the
    float64 inversion of the same word, at the boundary words of every threshold and on random
    words: the fast path is an exact rewrite, not an approximation. (At means of
    ``POISSON_PTRS_MIN`` and above the kernels call the rejection sampler directly.)"""
    # the step parameters of a pure shot-noise step with this mean: s = -1, lam = 0.37, dt = 1
    prm = make_step_params("float64", scheme="count", kind=KIND_CUBIC, p0=0.0, p1=0.0, alpha=1.0, D=0.0,
                           lam=0.37, rate=mu, sign=-1, dt=1.0, x_exit=1.0, x_min=0.0)
    thr = poisson_thresholds(mu)
    assert (prm.thr0, prm.thr1, prm.thr2, prm.thr3) == thr and prm.emu == math.exp(-mu)
    edges = [t + d for t in thr for d in (-1, 0, 1) if 0 <= t + d < 2**32]
    words = np.concatenate([np.array(edges, dtype=np.uint32),
                            np.random.default_rng(5).integers(0, 2**32, 200_000, dtype=np.uint32)])
    w = wp.array(words, dtype=wp.uint32, device=device)
    fast = wp.zeros(len(words), dtype=wp.int32, device=device)
    ref = wp.zeros(len(words), dtype=wp.int32, device=device)
    jump = wp.zeros(len(words), dtype=wp.float64, device=device)
    kick, drift = -0.37, -0.37 * mu  # s = -1, lam = 0.37, I dt = lam mu
    jumps = [kick * j - drift for j in (1, 2, 3)]
    assert (prm.kick, prm.drift, prm.jump1, prm.jump2, prm.jump3) == (kick, drift, *jumps)
    wp.launch(_pulse_count_kernel, len(words), device=device, inputs=[w, prm, fast, ref, jump])
    np.testing.assert_array_equal(fast.numpy(), ref.numpy())
    # pulse_jump selects kick n - drift for the same n (the table for n <= 3, computed above)
    n = fast.numpy()
    got = jump.numpy()
    table = np.array([-drift, *jumps])
    np.testing.assert_array_equal(got[n <= 3], table[n[n <= 3]])
    # n >= 4 computes kick n - drift on the device (CUDA fuses it: an ulp of kick n)
    big = n > 3
    want = kick * n[big] - drift
    assert np.all(np.abs(got[big] - want) <= 2 * np.spacing(np.abs(kick * n[big])))
    assert n.max() >= (4 if mu > 0.5 else 1)
    if mu < 10:  # the thresholds really split the counts 0..3 at the boundary words
        counts = fast.numpy()[: len(edges)]
        assert set(counts[: 3]) <= {0, 1} and counts.min() == 0
