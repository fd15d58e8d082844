"""The Poisson count's wide table (count regime ``ptrs = 2``: ``escape.laws.poisson.poisson_wide_table``,
``kernels/poisson_table.py``): the count of a step's uniform word is SciPy's Poisson quantile of
its uniform, on the host and on the device, in the escape kernel itself, batched or alone.

Nothing here but the moments test is statistical: the comparisons are of integers (tolerance
zero). The table's thresholds are the word bounds of SciPy's CDF (``pdtr``), so inside the table
the count is ``scipy.stats.poisson.ppf`` exactly; beyond its ends (at most 1e-7 per step on each
side) the host and the device sum the CDF on with the same float64 operations, which differ from
``pdtr`` by rounding of about 1e-16: a word's uniform, a multiple of 2^-33, falls within that of a
CDF value with probability ~1e-6 per value, so the words below (the ends, the tails' first 5000
words, 2000 random words) are compared with SciPy too.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import warp as wp
from escape.kernels import escape_kernel as ek
from escape.kernels import rng
from escape.kernels.params import POISSON_TABLE, POISSON_TABLE_MAX, POISSON_TABLE_PARAMS, kernel_params
from escape.kernels.poisson_table import poisson_table_count as device_count
from escape.kernels.potentials import KIND_HARMONIC
from scipy import stats

from escape.laws.poisson import (
    POISSON_TABLE_MAX_MU,
    POISSON_TABLE_TAIL,
    poisson_regime,
    poisson_table_count,
    poisson_wide_table,
)
from escape.simulate import event_buffer, make_step_params

MUS = (2.5, 10.0, 23.7, 100.0, 400.0, 1000.0)  # 2.5: near the bottom of the default range (from 2)


def _words(table, n_random: int = 2000, seed: int = 3) -> np.ndarray:
    """Every threshold and its two neighbours, the first and last 5000 words, the 5000 words at
    or below the first threshold and above the last (the tails beyond both ends of the table,
    where words reach them), and random words."""
    thr = table[0].astype(np.int64)
    ends = np.arange(5000, dtype=np.int64)
    rand = np.random.default_rng(seed).integers(0, 2**32, n_random, dtype=np.int64)
    w = np.concatenate([thr - 1, thr, thr + 1, ends, 2**32 - 1 - ends, thr[0] - ends, thr[-1] + 1 + ends,
                        rand])
    return np.unique(w[(w >= 0) & (w < 2**32)])


def _uniform(words: np.ndarray) -> np.ndarray:
    return (words.astype(np.float64) + 0.5) * 2.0**-32  # rng.word_uniform


@pytest.mark.parametrize("mu", MUS)
def test_host_table_is_scipy_quantile(mu):
    table = poisson_wide_table(mu)
    thr, lo, cdf_lo, cdf_hi = table[:4]
    width = len(thr)
    assert width & (width - 1) == 0 and width <= POISSON_TABLE_MAX
    assert np.all(np.diff(thr.astype(np.int64)) >= 0)
    # the tails beyond the ends: at most POISSON_TABLE_TAIL each (F(lo) by the ppf's definition
    # of lo, or a lo raised to the first count whose CDF a word reaches)
    assert cdf_lo <= POISSON_TABLE_TAIL or lo == 0
    assert 1.0 - cdf_hi <= POISSON_TABLE_TAIL
    assert cdf_lo * 2.0**32 >= 0.5  # no threshold clipped to 0
    words = _words(table)
    got = np.array([poisson_table_count(int(w), mu, table) for w in words])
    want = stats.poisson.ppf(_uniform(words), mu).astype(np.int64)
    np.testing.assert_array_equal(got, want)
    # the tails were reached: the words at or below the first threshold (counts <= lo) and, where
    # some word exceeds the last threshold (F(hi) 2^32 < 2^32 - 1/2), counts beyond the table
    assert np.count_nonzero(words <= thr[0]) > 0
    if thr[-1] < 2**32 - 1:
        assert got.max() > lo + width - 1


def test_table_ends_over_the_regime():
    """At 40 means from 10 to 8192 per step: a power-of-two width of at most ``POISSON_TABLE_MAX``,
    sorted thresholds, at most ``POISSON_TABLE_TAIL`` beyond either end (below: or ``lo`` at the
    first count whose CDF a word reaches, ``F(lo - 1) 2^32 < 1/2``), no threshold clipped to 0."""
    from scipy.special import pdtr

    for mu in np.geomspace(10.0, POISSON_TABLE_MAX_MU, 40):
        thr, lo, cdf_lo, cdf_hi, p_lo, p_hi = poisson_wide_table(float(mu))
        w = len(thr)
        assert w & (w - 1) == 0 and w <= POISSON_TABLE_MAX
        assert np.all(np.diff(thr.astype(np.int64)) >= 0)
        assert cdf_lo * 2.0**32 >= 0.5
        assert cdf_lo <= POISSON_TABLE_TAIL or lo == 0 or pdtr(lo - 1, mu) * 2.0**32 < 0.5
        assert 1.0 - cdf_hi <= POISSON_TABLE_TAIL
        np.testing.assert_allclose([p_lo, p_hi], stats.poisson.pmf([lo, lo + w - 1], mu), rtol=1e-12)


def test_regimes_and_the_largest_table(monkeypatch):
    import escape.laws.poisson as law
    from escape.potential import Cubic
    from escape.problem import Problem
    from escape.simulate import LANES_OFF, cpu_lanes_mode

    assert poisson_regime(0.0) == poisson_regime(1.99) == 0  # the integer thresholds below 2
    assert poisson_regime(2.0) == poisson_regime(9.99) == POISSON_TABLE  # the table from 2 (was 10)
    assert poisson_regime(float(rng.POISSON_PTRS_MIN)) == POISSON_TABLE
    assert poisson_regime(POISSON_TABLE_MAX_MU) == POISSON_TABLE
    assert poisson_regime(POISSON_TABLE_MAX_MU * 1.01) == 1  # PTRS beyond the table's design limit
    assert len(poisson_wide_table(POISSON_TABLE_MAX_MU)[0]) <= POISSON_TABLE_MAX
    monkeypatch.setattr(law, "POISSON_TABLE", False)  # ESCAPE_POISSON_TABLE=0: PTRS as before
    assert poisson_regime(10.0) == poisson_regime(POISSON_TABLE_MAX_MU) == 1 and poisson_regime(9.99) == 0
    monkeypatch.setattr(law, "POISSON_TABLE", True)
    monkeypatch.setattr(law, "POISSON_TABLE_MIN_MU", 10.0)  # ESCAPE_POISSON_TABLE_MIN=10: as before
    assert poisson_regime(9.99) == 0 and poisson_regime(10.0) == POISSON_TABLE
    monkeypatch.setattr(law, "POISSON_TABLE_MIN_MU", 2.0)
    # 5 pulses per step on the table: the CPU's lanes kernel has the table too (float32); PTRS and
    # float64 take the scalar kernel
    pr = Problem.from_groups(0.05, 1.0, math.sqrt(5.0), scheme="count", potential=Cubic())  # rate 100
    assert abs(pr.rate * pr.dt - 5.0) < 1e-9 and pr.noise.regime(pr.dt) == POISSON_TABLE
    assert cpu_lanes_mode(pr, "cpu", 1) == 1
    assert cpu_lanes_mode(dataclasses.replace(pr, precision="float64"), "cpu", 1) == LANES_OFF
    monkeypatch.setattr(law, "POISSON_TABLE", False)
    assert pr.noise.regime(pr.dt) == 0 and cpu_lanes_mode(pr, "cpu", 1) == 1  # 5 < POISSON_PTRS_MIN
    pr10 = Problem.from_groups(0.05, 1.0, math.sqrt(10.0), scheme="count", potential=Cubic())
    assert pr10.noise.regime(pr10.dt) == 1 and cpu_lanes_mode(pr10, "cpu", 1) == LANES_OFF


def test_the_table_regime_has_its_own_struct():
    """Only the wide-table kernel takes ``POISSON_TABLE_PARAMS``; the Poisson kernels of the other
    regimes keep ``POISSON_STEP_PARAMS`` (whose layout the CUDA float32 count kernel's code depends
    on), and the table struct begins with its fields in their order."""
    from escape.kernels.params import POISSON_STEP_PARAMS, SCHEME_COUNT, step_params_fields

    cases = ((0, POISSON_STEP_PARAMS), (1, POISSON_STEP_PARAMS), (POISSON_TABLE, POISSON_TABLE_PARAMS))
    for ptrs, structs in cases:
        kern = ek.escape_kernel(wp.float32, SCHEME_COUNT, KIND_HARMONIC, ptrs)
        (arg,) = [a for a in kern.adj.args if a.label == "prm"]
        assert arg.type is structs[wp.float32]
    short = list(step_params_fields(wp.float32, laws=False))
    assert list(POISSON_TABLE_PARAMS[wp.float32].vars)[: len(short)] == short


@wp.kernel(enable_backward=False)
def _count_kernel(uw: wp.array(dtype=wp.uint32), prm: POISSON_TABLE_PARAMS[wp.float64],
                  out: wp.array(dtype=wp.int32)):
    i = wp.tid()
    out[i] = device_count(uw[i], prm)


def _table_params(mu: float, precision: str = "float64", *, lam: float = 1.0, dt: float = 0.05, device="cpu"):
    """Step parameters of pure shot noise at ``mu`` pulses per step on a flat, undamped harmonic
    potential (``U = 0``, ``alpha = 0``): a count step moves ``y`` by ``lam n - lam mu`` exactly."""
    prm = make_step_params(precision, scheme="count", kind=KIND_HARMONIC, p0=0.0, p1=0.0, alpha=0.0, D=0.0,
                           lam=lam, rate=mu / dt, sign=1, dt=dt, x_exit=1e30, x_min=0.0)
    if mu < 2.0:  # below the table's default range (POISSON_TABLE_MIN_MU)
        prm.ptrs = POISSON_TABLE
    assert prm.ptrs == POISSON_TABLE
    return prm, kernel_params(prm, device)


@pytest.mark.parametrize("mu", MUS + (8000.0,))
def test_device_count_equals_host_inversion(device, mu):
    prm, kp = _table_params(mu, device=device)
    table = poisson_wide_table(prm.mu)
    words = _words(table, n_random=20000)
    out = wp.zeros(len(words), dtype=wp.int32, device=device)
    uw = wp.array(words.astype(np.uint32), dtype=wp.uint32, device=device)
    wp.launch(_count_kernel, len(words), inputs=[uw, kp, out], device=device)
    want = np.array([poisson_table_count(int(w), prm.mu, table) for w in words])
    np.testing.assert_array_equal(out.numpy(), want)


@wp.kernel(enable_backward=False)
def _step_words_kernel(seed: wp.uint32, n_pairs: int, out: wp.array2d(dtype=wp.uint32)):
    """The uniform words of steps ``0 .. 2 n_pairs - 1`` of particle ``tid`` (``draw_pair``'s lanes 2, 3)."""
    p = wp.tid()
    key = rng.stream_key(p, seed)
    for m in range(n_pairs):
        r = rng.random_bits(key, wp.int64(m), rng.TAG_STEP, wp.uint32(0))
        out[p, 2 * m] = r[2]
        out[p, 2 * m + 1] = r[3]


def test_escape_kernel_counts_are_the_quantiles_of_its_words(device):
    """The escape kernel's wide-table regime at 31.4 pulses per step: launches of 1, 1, 2 and 1
    steps (a launch's single even and odd steps, the pair loop) move every particle's ``y`` by
    ``n - mu`` per step; ``n`` is the host inversion of the step's own uniform word (exact), and
    the per-step counts have the Poisson mean, variance and third cumulant ``mu``."""
    mu, n, seed = 31.4, 20000, 17
    prm, kp = _table_params(mu, device=device)
    x = wp.empty(n, dtype=wp.float64, device=device)
    y = wp.empty(n, dtype=wp.float64, device=device)
    st = wp.zeros(n, dtype=wp.int64, device=device)
    tau = wp.empty(n, dtype=wp.float64, device=device)
    s0 = wp.zeros(n, dtype=wp.int64, device=device)
    wp.launch(ek.OVERLOADS[wp.float64]["init"], n, device=device,
              inputs=[x, y, st, tau, prm, 0, wp.uint32(seed)])
    ev = event_buffer(16, device)
    kern = ek.escape_kernel(wp.float64, prm.scheme, KIND_HARMONIC, prm.ptrs)
    ys = [y.numpy().copy()]
    for n_steps in (1, 1, 2, 1):
        wp.launch(kern, n, device=device,
                  inputs=[x, y, st, s0, tau, wp.int64(n_steps), 0, wp.uint32(seed), kp, ev])
        ys.append(y.numpy().copy())
    assert int(ev.count.numpy()[0]) == 0
    np.testing.assert_array_equal(st.numpy(), np.full(n, 5))
    # y moves by kick n - drift = n - mu (float64: the count is recovered exactly by rounding)
    steps = np.array([1, 1, 2, 1])[:, None]
    counts = np.rint(np.diff(np.array(ys), axis=0) + steps * prm.drift).astype(np.int64)
    words = wp.zeros((n, 6), dtype=wp.uint32, device=device)
    wp.launch(_step_words_kernel, n, device=device, inputs=[wp.uint32(seed), 3, words])
    words = words.numpy()
    table = poisson_wide_table(prm.mu)
    host = np.vectorize(lambda w: poisson_table_count(int(w), prm.mu, table))(words[:, :5])
    np.testing.assert_array_equal(counts[0], host[:, 0])
    np.testing.assert_array_equal(counts[1], host[:, 1])
    np.testing.assert_array_equal(counts[2], host[:, 2] + host[:, 3])
    np.testing.assert_array_equal(counts[3], host[:, 4])
    # the per-step counts' cumulants (all mu) within 5 standard errors: Var of the mean mu/N, of
    # the variance (mu + 2 mu^2)/N, of k3 (kappa_6 + 9 k2 k4 + 9 k3^2 + 6 k2^3)/N
    s = np.concatenate([counts[0], counts[1], counts[3]]).astype(np.float64)
    N = s.size  # noqa: N806
    assert abs(s.mean() - mu) < 5 * math.sqrt(mu / N)
    assert abs(s.var(ddof=1) - mu) < 5 * math.sqrt((mu + 2 * mu**2) / N)
    assert abs(stats.kstat(s, 3) - mu) < 5 * math.sqrt((mu + 18 * mu**2 + 6 * mu**3) / N)
    # and the pair's sum, a Poisson(2 mu) count (the pair loop's two lanes independent)
    p2 = counts[2].astype(np.float64)
    assert abs(p2.mean() - 2 * mu) < 5 * math.sqrt(2 * mu / n)
    assert abs(p2.var(ddof=1) - 2 * mu) < 5 * math.sqrt((2 * mu + 8 * mu**2) / n)


@pytest.mark.slow
def test_escape_times_agree_with_ptrs(monkeypatch):
    """Two exact samplers of one law: the mean escape time at 21 pulses per step (pure shot noise
    on the cubic, DeltaU/theta = 1.4, sign +) from the wide table equals PTRS's (the table off)
    within 4 combined standard errors (independent runs: different seeds; about 47,000 escapes
    each, the start-up rule's, so a standard error of 0.5%)."""
    import escape.laws.poisson as law
    from escape.potential import Cubic
    from escape.problem import Problem
    from escape.simulate import simulate, step_params

    pr = Problem.from_groups(4.0 / 3.0 / 1.4, 1.0, 20.0, sign=1, scheme="count",
                             potential=Cubic(a=1.0, b=1.0))
    assert abs(pr.rate * pr.dt - 21.0) < 1e-9
    res = {}
    for on, seed in ((True, 1), (False, 2)):
        monkeypatch.setattr(law, "POISSON_TABLE", on)
        assert step_params(pr).ptrs == (POISSON_TABLE if on else 1)
        res[on] = simulate(pr, events=4000, particles=64, seed=seed, device="cpu", progress=False)
    a, b = res[True], res[False]
    assert abs(a.mean_time - b.mean_time) < 4 * math.hypot(a.stderr, b.stderr), (a.mean_time, b.mean_time)
