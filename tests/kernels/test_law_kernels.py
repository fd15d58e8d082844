"""The kernels of the shot-noise laws beyond Poisson (``kernels/laws.py``), on the CPU and CUDA.

Campbell's theorem on the linear oscillator ``x'' + alpha x' + w^2 x = sqrt(alpha D) xi +
s (zeta - I)``: for a compound Poisson law (bipoisson, exponential amplitudes) the stationary
cumulants are ``escape.campbell.closed_forms_kappa`` with the law's ``kappa_2..kappa_4``
(``escape.noise``). The binomial law's pulses are not a Poisson process: attempts on a regular
clock with a uniform random phase. Conditioned on the phase, the response is a sum of
independent Bernoulli-marked terms; averaged over the phase, the clock's Riemann sums are
exactly ``f int h^n``, so the cumulants are those of ``kappa_n = f lam^n c_n(tau)`` plus the
spread over the phase, which here (``f = 20``, memory ``2/alpha = 2``) moves ``var y`` by 1.3 %
and ``kappa_3(y)`` by 10 % (several standard errors), ``x`` by less than 1e-6: the tests compare
with the exact phase mixture, ``escape.campbell.clock_cumulants``. Tolerance as in
tests/kernels/test_integrator.py: ``|estimate - exact| < 4.5`` jackknife standard errors (64 groups of
independent particles); the time step's weak error at ``dt = 0.02`` is below one standard
error there (docs/dt_study.md; the same holds here, the test is that they pass).

Then: every law's escape runs are reproducible per seed and independent of the launch shape,
and its count and exact schemes agree on the mean escape time at a small barrier.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import warp as wp
from escape.kernels import laws, rng
from escape.kernels.params import SKELLAM_WIDE, STEP_PARAMS
from helpers import launch_and_drain
from scipy import stats

from escape import Cubic, Problem
from escape.campbell import clock_cumulants, closed_forms_kappa, cumulants_with_errors
from escape.moments import stationary_moments
from escape.noise import LAWS
from escape.simulate import EscapeSimulation, simulate

Z = 4.5
#: Phase points of ``clock_cumulants``' midpoint rule: its error falls like ``1/n^2`` (measured:
#: 16x smaller from 250 to 1000 points, 63x from 500 to 4000; 4e-8 in ``var_y`` at 500), so at
#: 250 points it is below 2e-7, under 1e-4 of the smallest standard error below; 250 points cost
#: 1/16 of the default 4000 (4 s at f = 20, 26 s at f = 110).
N_PHASE = 250
#: Particles of the Campbell checks: 2048 (half the 4096 of the slow bipoisson check) resolve
#: every law's third cumulant by 5.9 to 61 standard errors (measured, seed 31), above the 5
#: asked, and standard errors stay jackknife estimates over 64 groups of 32 particles.
PARTICLES = 2048
OSC = {"w2": 1.0, "alpha": 1.0, "D": 0.5, "lam": 0.5}
#: law -> (rate, extra raw field, sign): rate the forward rate, the pulse rate or the clock's
#: frequency; kappa_2 ~ 1 each, kappa_3 resolved (binomial tau = 0.7: kappa_3, kappa_4 < 0)
LAW_CASES = {
    "bipoisson": (3.0, {"rate_back": 1.5}, -1),
    "exponential": (2.0, {}, 1),
    "binomial": (20.0, {"transmission": 0.7}, 1),
}


def expected(law: str, sign: int) -> dict:
    rate, extra, _ = LAW_CASES[law]
    if law == "binomial":
        return clock_cumulants(OSC["w2"], OSC["alpha"], OSC["D"], OSC["lam"], rate, extra["transmission"],
                               sign, n_phase=N_PHASE)
    noise = LAWS[law](D=OSC["D"], lam=OSC["lam"], rate=rate, **extra)
    kappa = tuple(noise.kappa(n) for n in (2, 3, 4))
    return closed_forms_kappa(OSC["w2"], OSC["alpha"], OSC["D"], kappa, sign)


@pytest.mark.parametrize("scheme", ["count", "exact"])
@pytest.mark.parametrize("law", sorted(LAW_CASES))
def test_campbell_cumulants_of_every_law(law, scheme, device):
    rate, extra, sign = LAW_CASES[law]
    assert_campbell(expected(law, sign), law=law, lam=OSC["lam"], rate=rate, sign=sign, scheme=scheme,
                    device=device, **extra)


def assert_campbell(exact: dict, *, law: str, lam: float, rate: float, sign: int, scheme: str, device: str,
                    third: bool = True, particles: int = PARTICLES, **extra) -> None:
    """The oscillator's stationary cumulants (``OSC``, ``dt = 0.02``, float64, ``particles``)
    within ``Z`` standard errors of ``exact``, and (``third``) its third cumulant seen with its
    sign."""
    m = stationary_moments(omega2=OSC["w2"], alpha=OSC["alpha"], D=OSC["D"], lam=lam, rate=rate,
                           sign=sign, dt=0.02, scheme=scheme, precision="float64", particles=particles,
                           t_burn=20.0, t_sample=120.0, stride=25, seed=31, device=device, law=law, **extra)
    est, se = cumulants_with_errors(m)
    for key, value in exact.items():
        assert abs(est[key] - value) < Z * se[key], (key, est[key], value, se[key])
    if third:  # the law's third cumulant is really seen, with its sign
        assert est["k3_x"] * np.sign(exact["k3_x"]) > 5 * se["k3_x"]


@pytest.mark.parametrize(("f", "tau"), [(75.0, 0.7), pytest.param(110.0, 0.3, marks=pytest.mark.slow)])
def test_campbell_cumulants_of_the_binomial_clock_faster_than_the_step(f, tau, device):
    """The binomial count scheme with several attempts per step (``f dt`` = 1.5 and 2.2: a step
    holds 1 or 2, 2 or 3 of them; the kernel's ``ptrs = 1``, its inversion starting from the
    host's mode probabilities) against the clock's exact cumulants, ``kappa_2`` as in
    ``LAW_CASES`` (``lam = 0.5 sqrt(20/f)``)."""
    from escape.simulate import clock_regime

    lam = 0.5 * math.sqrt(20.0 / f)
    assert clock_regime(f, 0.02) == 1
    exact = clock_cumulants(OSC["w2"], OSC["alpha"], OSC["D"], lam, f, tau, 1, n_phase=N_PHASE)
    assert_campbell(exact, law="binomial", lam=lam, rate=f, sign=1, scheme="count", device=device,
                    transmission=tau)


@pytest.mark.slow  # 10 s; the wide table's counts are checked exactly by the next test
def test_campbell_cumulants_of_bipoisson_with_several_pulses_per_step(device):
    """The bipoisson count scheme in its wide-table regime (``ptrs = 2``: 3 pulses per step, net
    mean 1, where the 13-entry table around 0 would leave 2e-3 outside) against Campbell's
    cumulants, ``kappa_2 = 1`` as in ``LAW_CASES``. Its third cumulant, ``(Lf - Lb) lam^3 =
    0.027``, is within the tolerance but not resolved here (the kernel-level inversion test
    below checks the counts exactly)."""
    from escape.simulate import bipoisson_regime

    lf, lb = 100.0, 50.0
    lam = 1.0 / math.sqrt(lf + lb)
    assert bipoisson_regime(lf * 0.02, lb * 0.02) == 2
    noise = LAWS["bipoisson"](D=OSC["D"], lam=lam, rate=lf, rate_back=lb)
    exact = closed_forms_kappa(OSC["w2"], OSC["alpha"], OSC["D"], tuple(noise.kappa(n) for n in (2, 3, 4)), 1)
    assert_campbell(exact, law="bipoisson", lam=lam, rate=lf, sign=1, scheme="count", device=device,
                    third=False, particles=4096, rate_back=lb)


@wp.kernel(enable_backward=False, module="unique", module_options={"max_unroll": 64})
def _skellam_wide_kernel(prm: STEP_PARAMS[wp.float64], words: wp.array(dtype=wp.uint32),
                         out: wp.array(dtype=wp.int32)):
    i = wp.tid()
    out[i] = laws.skellam_wide(words[i], prm)


@pytest.mark.parametrize(("mf", "mb"), [(2.0, 1.0), (4.46, 2.23), (6.6, 3.3), (0.9, 0.6)])
def test_skellam_wide_table_is_the_natural_order_inversion(mf, mb, device):
    """``laws.skellam_wide`` (the table, and the series past both of its ends) returns scipy's
    Skellam quantile of the word's uniform for words at and beside every threshold, the first
    and last 64 words and at random; the words whose uniform lies within 1e-12 of a CDF value
    are left out (there scipy's and the series' CDF may round apart). At 9.9 pulses per step
    both of the series' branches are reached."""
    from escape.simulate import bipoisson_regime, make_step_params

    prm = make_step_params("float64", scheme="count", kind=0, p0=1.0, p1=1.0, alpha=1.0, D=0.0, lam=0.1,
                           rate=mf / 0.05, sign=1, dt=0.05, x_exit=1.0, x_min=0.0, law="bipoisson",
                           rate_back=mb / 0.05)
    assert prm.ptrs == bipoisson_regime(mf, mb) == 2
    wt = np.array([int(prm.wt[j]) for j in range(SKELLAM_WIDE)], dtype=np.int64)
    rs = np.random.default_rng(3)
    words = np.concatenate([wt - 1, wt, wt + 1, np.arange(64), 2**32 - 1 - np.arange(64),
                            rs.integers(0, 2**32, 2000), rs.integers(0, max(int(wt[0]), 1), 200),
                            rs.integers(int(wt[-1]), 2**32, 200)])
    words = np.clip(words, 0, 2**32 - 1).astype(np.uint32)
    u = (words.astype(np.float64) + 0.5) * 2.0**-32
    want = stats.skellam.ppf(u, mf, mb).astype(np.int64)
    cdf = stats.skellam.cdf(want, mf, mb)
    clear = (np.abs(cdf - u) > 1e-12) & (np.abs(stats.skellam.cdf(want - 1, mf, mb) - u) > 1e-12)
    out = wp.zeros(len(words), dtype=wp.int32, device=device)
    wp.launch(_skellam_wide_kernel, dim=len(words), inputs=[prm, wp.array(words, device=device), out],
              device=device)
    got = out.numpy()
    assert clear.mean() > 0.9
    np.testing.assert_array_equal(got[clear], want[clear])
    if mf > 6:  # 9.9 pulses per step: words below the table's first and past its last bound
        lo = int(prm.wlo)
        assert (want[clear] <= lo).any() and (want[clear] >= lo + SKELLAM_WIDE).any()


def test_campbell_cumulants_of_exponential_amplitudes_from_partner_words(device):
    """The exponential law's count scheme at 0.2 pulses per step, where ``N = 2`` beside a
    partner step without pulses takes its second uniform from the partner's word (its interval
    holds 7e7 >= 2^24 words), against Campbell's cumulants (``kappa_2 = 1``)."""
    rate = 10.0
    lam = math.sqrt(1.0 / (2.0 * rate))
    noise = LAWS["exponential"](D=OSC["D"], lam=lam, rate=rate)
    exact = closed_forms_kappa(OSC["w2"], OSC["alpha"], OSC["D"], tuple(noise.kappa(n) for n in (2, 3, 4)), 1)
    assert_campbell(exact, law="exponential", lam=lam, rate=rate, sign=1, scheme="count", device=device)


@wp.kernel(enable_backward=False)
def _exponential_jump_kernel(prm: STEP_PARAMS[wp.float64], uw: wp.array(dtype=wp.uint32),
                             up: wp.array(dtype=wp.uint32), seed: wp.uint32, out: wp.array(dtype=wp.float64)):
    i = wp.tid()
    out[i] = laws.exponential_jump(uw[i], up[i], prm, rng.stream_key(i, seed), wp.int64(7), prm.ptrs)


@wp.kernel(enable_backward=False)
def _exponential_jump_kernel32(prm: STEP_PARAMS[wp.float32], uw: wp.array(dtype=wp.uint32),
                               up: wp.array(dtype=wp.uint32), seed: wp.uint32,
                               out: wp.array(dtype=wp.float32)):
    i = wp.tid()
    out[i] = laws.exponential_jump(uw[i], up[i], prm, rng.stream_key(i, seed), wp.int64(7), prm.ptrs)


@pytest.mark.parametrize("precision, worst, bias", [("float64", 1e-12, 1e-13), ("float32", 3e-6, 1e-6)])
def test_exponential_amplitudes_from_word_positions_are_exact(precision, worst, bias, device):
    """The amplitudes that ``laws.exponential_jump`` forms from word positions (``ek log2(2d - 1)
    + ec``, no normalised uniform) against float64 ``-lam ln u`` with ``u = (2d - 1)/(2W)`` for
    ``N = 1`` and ``u_2 u_0`` for ``N = 2`` beside a partner without pulses, at both ends of the
    intervals and 40,000 random positions: the largest error and the mean error (the bias a
    rounded ``ec`` would leave in every pulse), in units of ``lam``. float32: the logarithm of
    ``2d - 1 < 2^31`` is about 30, so its rounding (``2^-20``) and ``ec``'s set the scale."""
    from escape.simulate import make_step_params

    lam = 0.3
    prm = make_step_params(precision, scheme="count", kind=0, p0=1.0, p1=1.0, alpha=1.0, D=0.0, lam=lam,
                           rate=10.0, sign=1, dt=0.02, x_exit=1.0, x_min=0.0, law="exponential")
    t0, t1, t2 = int(prm.thr0), int(prm.thr1), int(prm.thr2)
    assert int(prm.ethr) == t2
    kern, T = ((_exponential_jump_kernel32, wp.float32) if precision == "float32"
               else (_exponential_jump_kernel, wp.float64))
    rs = np.random.default_rng(31)
    for lo, hi in ((t0, t1), (t1, t2)):
        w = hi - lo
        d = np.concatenate([[1, 2, 3, w // 2, w - 1, w], rs.integers(1, w + 1, 40_000)])
        up = np.concatenate([[0, t0, t0 // 2, 1, t0 - 1, 7], rs.integers(0, t0 + 1, d.size - 6)])
        out = wp.zeros(d.size, dtype=T, device=device)
        wp.launch(kern, dim=d.size, inputs=[prm, wp.array((lo + d).astype(np.uint32), device=device),
                  wp.array(up.astype(np.uint32), device=device), wp.uint32(3), out], device=device)
        got = (out.numpy().astype(np.float64) + float(prm.drift)) / lam
        u = (2.0 * d - 1.0) / (2.0 * (hi - lo))
        if lo == t1:
            u = u * (up + 0.5) / (t0 + 1.0)
        err = got + np.log(u)
        assert np.max(np.abs(err)) < worst, (lo, np.max(np.abs(err)))
        assert abs(err.mean()) < bias, (lo, err.mean())


@wp.kernel(enable_backward=False)
def _gamma2_kernel(prm32: STEP_PARAMS[wp.float32], prm64: STEP_PARAMS[wp.float64],
                   ms: wp.array(dtype=wp.uint32), out32: wp.array(dtype=wp.float32),
                   out64: wp.array(dtype=wp.float64)):
    i = wp.tid()
    out32[i] = laws.gamma2_survival_inverse(ms[i], prm32.e2w - ms[i], prm32, wp.float32(0.0))
    out64[i] = laws.gamma2_survival_inverse(ms[i], prm64.e2w - ms[i], prm64, wp.float64(0.0))


def test_gamma2_survival_inverse_against_scipy(device):
    """``laws.gamma2_survival_inverse`` (the exponential law's ``N = 2`` beside a partner with
    pulses) for words across the ``N = 2`` interval, its ends, both sides of the series/Newton
    boundary (``1 - u = 1/8``) and the far tail, against the exact survival function ``Q(2, x) =
    (1 + x) e^{-x}``: on the side where it is the smaller, the relative error of ``u = Q`` or of
    ``1 - u = P(2, x)`` (scipy's regularised incomplete gamma functions), below 1e-13 in float64
    and 5e-6 in float32 (there ``L = -ln u`` up to 19, rounded to 2^-20); and ``x`` itself
    against scipy's ``gammainccinv`` where ``x > 0.1``."""
    from scipy import special

    from escape.simulate import make_step_params

    prms = [make_step_params(p, scheme="count", kind=0, p0=1.0, p1=1.0, alpha=1.0, D=0.0, lam=0.3,
                             rate=10.0, sign=1, dt=0.02, x_exit=1.0, x_min=0.0, law="exponential")
            for p in ("float32", "float64")]
    w2 = int(prms[1].thr2) - int(prms[1].thr1)
    rs = np.random.default_rng(5)
    near = int(w2 * 0.875)  # 1 - u = 1/8 at d = 7 W_2/8
    d = np.concatenate([np.arange(1, 6), np.arange(w2 - 4, w2 + 1), np.arange(near - 50, near + 50),
                        rs.integers(1, w2 + 1, 30_000), rs.integers(1, 2000, 2000)])
    ms = 2 * d - 1
    o32 = wp.zeros(d.size, dtype=wp.float32, device=device)
    o64 = wp.zeros(d.size, dtype=wp.float64, device=device)
    wp.launch(_gamma2_kernel, dim=d.size, inputs=[*prms, wp.array(ms.astype(np.uint32), device=device),
              o32, o64], device=device)
    u = ms / (2.0 * w2)
    v = (2.0 * w2 - ms) / (2.0 * w2)
    for x, tol in ((o64.numpy(), 1e-13), (o32.numpy().astype(np.float64), 5e-6)):
        assert np.all(x > 0)
        err = np.where(u < 0.5, special.gammaincc(2.0, x) / u - 1.0, special.gammainc(2.0, x) / v - 1.0)
        assert np.max(np.abs(err)) < tol, np.max(np.abs(err))
    ref = special.gammainccinv(2.0, u)
    big = ref > 0.1
    assert np.max(np.abs(o64.numpy()[big] / ref[big] - 1.0)) < 1e-12


@pytest.mark.parametrize("dt, inversion", [(0.02, True), (0.08, False)])
def test_exponential_two_pulse_amplitude_is_gamma_2(dt, inversion, device):
    """``laws.exponential_jump`` for count words with ``N = 2``: beside a partner word with
    ``N = 0`` (the positions of both words) and beside one with ``N >= 1`` (at 0.2 pulses per
    step by inverting ``Gamma(2)`` at the word's position, at 0.8 from fresh words: the host's
    kernel regime ``ptrs``), the summed amplitude is ``Gamma(2, lam)`` (Kolmogorov-Smirnov on
    100,000 each)."""
    from escape.simulate import make_step_params

    lam = 0.3
    prm = make_step_params("float64", scheme="count", kind=0, p0=1.0, p1=1.0, alpha=1.0, D=0.0, lam=lam,
                           rate=10.0, sign=1, dt=dt, x_exit=1.0, x_min=0.0, law="exponential")
    assert int(prm.ethr) == int(prm.thr2) and (prm.ptrs == 2) == inversion
    t0, t1, t2 = int(prm.thr0), int(prm.thr1), int(prm.thr2)
    assert t2 - t1 >= 2**24 and prm.ptrs in (0, 2)
    rs = np.random.default_rng(11)
    n = 100_000
    uw = rs.integers(t1 + 1, t2 + 1, n).astype(np.uint32)
    for up in (rs.integers(0, t0 + 1, n), rs.integers(t0 + 1, 2**32, n)):
        out = wp.zeros(n, dtype=wp.float64, device=device)
        wp.launch(_exponential_jump_kernel, dim=n, inputs=[prm, wp.array(uw, device=device),
                  wp.array(up.astype(np.uint32), device=device), wp.uint32(5), out], device=device)
        amp = (out.numpy() + float(prm.drift)) / lam
        assert stats.kstest(amp, stats.gamma(2.0).cdf).pvalue > 1e-3
        assert abs(amp.mean() - 2.0) < 4 * math.sqrt(2.0 / n)


@pytest.mark.parametrize("dt, regime", [(0.02, "thr2"), (1.0e-3, "thr1"), (3.0e-4, "thr0")])
def test_exponential_jump_draws_gamma_n_in_every_word_interval(dt, regime, device):
    """``laws.exponential_jump`` with the host's constants (``escape.simulate.exponential_constants``)
    at 0.2, 0.01 and 0.003 pulses per step, where ``ethr`` is ``thr2`` (both word positions used),
    ``thr1`` (the ``N = 2`` interval holds fewer than 2^24 words: fresh words) and ``thr0`` (so
    does the ``N = 1`` one): words of ``N = 0`` give the bare drift, words of ``N = 1, 2, 3``
    (beside partners with and without pulses) the amplitude ``Gamma(N, lam)`` (Kolmogorov-Smirnov
    on 50,000 each, mean within 4 standard errors); the constants ``ek, ec1, ec2, ew0, eh0, ew2h,
    eo1, eo2, e2w, ethr1`` against their formulas."""
    from escape.simulate import EXPONENTIAL_MIN_WIDTH, exponential_constants, make_step_params

    lam = 0.3
    prm = make_step_params("float64", scheme="count", kind=0, p0=1.0, p1=1.0, alpha=1.0, D=0.0, lam=lam,
                           rate=10.0, sign=1, dt=dt, x_exit=1.0, x_min=0.0, law="exponential")
    t0, t1, t2, t3 = (int(prm.thr0), int(prm.thr1), int(prm.thr2), int(prm.thr3))
    assert prm.ptrs in (0, 2) and t0 < t1 < t2 <= t3
    assert int(prm.ethr) == {"thr2": t2, "thr1": t1, "thr0": t0}[regime]
    widths = (t0 + 1, t1 - t0, t2 - t1)
    assert (widths[1] >= EXPONENTIAL_MIN_WIDTH) == (regime != "thr0")
    assert (min(widths) >= EXPONENTIAL_MIN_WIDTH) == (regime == "thr2")
    drift = float(prm.drift)
    ek, ec1, ec2, ew0, eh0, ew2h, eo1, eo2, e2w, ethr, ethr1 = exponential_constants(lam, t0, t1, t2,
                                                                                      drift)
    assert ek == pytest.approx(-lam * math.log(2.0), rel=1e-15) and float(prm.ek) == ek
    assert ec1 == pytest.approx(lam * math.log(2.0 * widths[1]) - drift, rel=1e-15)
    assert ec2 == pytest.approx(lam * math.log(2.0 * widths[2]) - drift, rel=1e-15)
    assert ew0 == 1.0 / widths[0] and eh0 == 0.5 / widths[0] and ew2h == 0.5 / widths[2]
    assert e2w == 2 * widths[2]
    got = tuple(float(getattr(prm, f)) for f in ("ec1", "ec2", "ew0", "eh0", "ew2h"))
    assert got == (ec1, ec2, ew0, eh0, ew2h)
    assert (int(prm.eo1), int(prm.eo2), int(prm.e2w)) == (eo1, eo2, e2w)
    assert ethr == int(prm.ethr) and ethr1 == int(prm.ethr1) == min(t1, ethr)
    # Gamma(2) inversion beside a partner with pulses (kernel regime 2): at 0.2 pulses per step
    # (thr2), not where the N = 2 interval is too narrow for the positions
    assert prm.ptrs == (2 if regime == "thr2" else 0)
    # 2 uw + eo (uint32, wrapping) is 2d - 1 for the word d words into its interval, at both ends
    for lo, hi, eo in ((t0, t1, eo1), (t1, t2, eo2)):
        w = np.array([lo + 1, lo + 2, (lo + hi) // 2, hi], dtype=np.uint32)
        assert np.array_equal(w * np.uint32(2) + np.uint32(eo), 2 * (w.astype(np.int64) - lo) - 1)
    rs = np.random.default_rng(23)
    n = 50_000
    for count, lo, hi in ((0, 0, t0), (1, t0 + 1, t1), (2, t1 + 1, t2), (3, t2 + 1, t3)):
        uw = rs.integers(lo, hi + 1, n).astype(np.uint32)
        for up in (rs.integers(0, t0 + 1, n), rs.integers(t0 + 1, 2**32, n)):
            out = wp.zeros(n, dtype=wp.float64, device=device)
            wp.launch(_exponential_jump_kernel, dim=n, inputs=[prm, wp.array(uw, device=device),
                      wp.array(up.astype(np.uint32), device=device), wp.uint32(9 + count), out],
                      device=device)
            amp = (out.numpy() + float(prm.drift)) / lam
            if count == 0:
                assert np.all(out.numpy() == -float(prm.drift))
                continue
            assert np.all(amp > 0)
            assert stats.kstest(amp, stats.gamma(float(count)).cdf).pvalue > 1e-3
            assert abs(amp.mean() - count) < 4 * math.sqrt(count / n)


def test_gamma2_inversion_pays_below_about_0_59_pulses_per_step():
    """``escape.simulate.gamma2_inversion_pays``: the warp-level cost model (inversion at half a
    Philox path) against its own terms at 0.18 and 1 pulses per step (the numbers its docstring
    gives), its break-even between 0.58 and 0.60, none at zero mean, and a cheaper inversion
    moving the break-even up."""
    from escape import simulate

    def terms(mu):
        p0 = math.exp(-mu)
        pi, p3 = p0 * mu * mu / 2 * (1 - p0), 1 - p0 * (1 + mu + mu * mu / 2)
        a, b, c = (1 - (1 - p) ** 32 for p in (pi, p3, pi + p3))
        return 0.5 * a + b, c

    assert terms(0.18) == pytest.approx((0.061, 0.094), abs=1e-3)
    assert terms(1.0) == pytest.approx((1.422, 0.999), abs=1e-3)
    assert simulate.gamma2_inversion_pays(0.18) and not simulate.gamma2_inversion_pays(1.0)
    assert simulate.gamma2_inversion_pays(0.58) and not simulate.gamma2_inversion_pays(0.60)
    assert not simulate.gamma2_inversion_pays(0.0)
    grid = np.linspace(0.01, 2.0, 200)
    assert [simulate.gamma2_inversion_pays(m) for m in grid] == [terms(m)[0] < terms(m)[1] for m in grid]


def test_binomial_mode_pmfs_are_the_binomial_law():
    """The host's mode probabilities of the two attempt counts a step can hold, against scipy,
    and the counts themselves at and around integer ``f dt``."""
    from escape.simulate import binomial_mode_pmfs

    for attempts, n0 in ((1.5, 1), (2.0, 1), (2.0000001, 2), (3.7, 3), (1.0000001, 1)):
        for tau in (0.3, 0.5, 0.7):
            got = binomial_mode_pmfs(attempts, tau)
            assert got[0] == n0
            for n, p0 in ((n0, got[1]), (n0 + 1, got[2])):
                m0 = min(math.floor((n + 1) * tau), n)
                assert p0 == pytest.approx(stats.binom.pmf(m0, n, tau), rel=1e-14)
                assert p0 == pytest.approx(stats.binom.pmf(np.arange(n + 1), n, tau).max(), rel=1e-14)


@wp.kernel(enable_backward=False)
def _gamma_words_kernel(n: wp.int32, seed: wp.uint32, k: wp.int64, out32: wp.array(dtype=wp.float32),
                        out64: wp.array(dtype=wp.float64)):
    p = wp.tid()
    key = rng.stream_key(p, seed)
    out32[p] = laws.gamma_words(n, key, k, wp.float32(0.0))
    out64[p] = laws.gamma_words(n, key, k + wp.int64(1), wp.float64(0.0))


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 9, 17])
def test_gamma_words_is_the_gamma_law(n, device):
    """``laws.gamma_words`` (the exponential law's amplitude sum in the 'count' kernels below the
    rejection sampler's means: ``-ln`` of a product of four uniforms per logarithm) draws
    ``Gamma(n, 1)`` in both float types: Kolmogorov-Smirnov against scipy's law, the mean and
    the variance (both ``n``) within 4.5 standard errors, on 200,000 draws each."""
    m = 200_000
    o32 = wp.zeros(m, dtype=wp.float32, device=device)
    o64 = wp.zeros(m, dtype=wp.float64, device=device)
    wp.launch(_gamma_words_kernel, dim=m, inputs=[n, wp.uint32(12345 + n), wp.int64(3), o32, o64],
              device=device)
    for g in (o32.numpy().astype(np.float64), o64.numpy()):
        assert np.all(g > 0)
        assert stats.kstest(g, stats.gamma(n).cdf).pvalue > 1e-4
        assert abs(g.mean() - n) < Z * math.sqrt(n / m)
        assert abs(g.var() - n) < Z * math.sqrt((2 * n * n + 6 * n) / m)  # var of s^2: (mu4 - sigma^4)/m


def test_binomial_clock_formula_limits():
    """The clock's exact cumulants approach ``f lam^n c_n`` as ``f`` grows at fixed ``kappa_2``
    (the phase's spread vanishes like ``1/f`` for ``y``), and ``x`` is already there."""
    tau = 0.7
    c = tuple(LAWS["binomial"](lam=1.0, rate=1.0, transmission=tau).kappa(n) for n in (2, 3, 4))
    gaps = []
    for f in (20.0, 80.0):
        lam = 0.5 * math.sqrt(20.0 / f)  # kappa_2 = f lam^2 c_2 fixed
        got = clock_cumulants(1.0, 1.0, 0.5, lam, f, tau, 1, n_phase=N_PHASE)
        want = closed_forms_kappa(1.0, 1.0, 0.5, tuple(f * lam ** (n + 2) * c[n] for n in range(3)), 1)
        assert abs(got["var_x"] / want["var_x"] - 1) < 1e-5
        gaps.append(got["var_y"] / want["var_y"] - 1)
    # the phase's sawtooth: var y grows by (tau lam)^2 / 12
    assert gaps[0] == pytest.approx((tau * 0.5) ** 2 / 12 / 0.775, rel=0.05)
    assert gaps[1] == pytest.approx(gaps[0] / 4, rel=0.05)


# ----------------------------------------------------------------------------- escapes


def law_problem(law: str, scheme: str, precision: str = "float32", theta_ratio: float = 2.0) -> Problem:
    shape = {"bipoisson": {"back_ratio": 0.5}, "binomial": {"transmission": 0.3}}.get(law, {})
    return Problem.from_groups(Cubic().delta_U / theta_ratio, 0.6, 0.12, sign=1, scheme=scheme,
                               precision=precision, law=law, **shape)


def run_launches(problem: Problem, launches, device: str, seed: int = 5):
    sim = EscapeSimulation(problem, particles=37, device=device, seed=seed, steps_per_launch=1000, chunks=2)
    try:
        assert sim.params.law != 0 and sim.lanes == 0  # the law's own (scalar) kernel
        pids, steps = launch_and_drain(sim, launches)
        st = sim.state()
    finally:
        sim.close()
    order = np.argsort(pids, kind="stable")
    return pids[order], steps[order], st


@pytest.mark.parametrize("scheme", ["count", "exact"])
@pytest.mark.parametrize("law", sorted(LAW_CASES))
def test_reproducible_and_independent_of_launch_shape(law, scheme, device):
    prob = law_problem(law, scheme)
    a = run_launches(prob, (1000, 1000, 1000), device)
    b = run_launches(prob, (999, 1, 1001, 999), device)
    c = run_launches(prob, (1000, 1000, 1000), device)
    d = run_launches(prob, (1000, 1000, 1000), device, seed=6)
    assert len(a[1]) > 5  # escapes happened
    for other in (b, c):
        np.testing.assert_array_equal(a[0], other[0])
        np.testing.assert_array_equal(a[1], other[1])
        for key in ("x", "y", "step", "start", "tau"):
            np.testing.assert_array_equal(a[2][key], other[2][key])
    assert not np.array_equal(a[2]["x"], d[2]["x"])  # another seed, another run


#: 3000 escapes a scheme (slow run) resolve T to 1.8 %, so that the Z = 4.5 tolerance on the
#: difference is 12 % of T; the default run's 800 (a quarter of the time) still ask 23 %, which a
#: scheme off by a pulse-rate or amplitude factor (the defects this catches) exceeds.
@pytest.mark.parametrize("events", [pytest.param(800, id="800"),
                                    pytest.param(3000, id="3000", marks=pytest.mark.slow)])
@pytest.mark.parametrize("law", sorted(LAW_CASES))
@pytest.mark.slow  # 11 s at 800 escapes: escape runs of every law, both schemes
def test_count_and_exact_schemes_agree_on_escape_time(law, events, device):
    t = {}
    for scheme in ("count", "exact"):
        # launches of 4000 steps: the CPU default for 256 particles (48000 steps) runs 12e6
        # particle-steps in its first launch, three times what 800 escapes need
        r = simulate(law_problem(law, scheme, "float64"), events=events, particles=256, device=device,
                     seed=11, progress=False, min_time=300.0, steps_per_launch=4000)
        t[scheme] = (r.mean_time, r.stderr)
    (tc, sc), (te, se) = t["count"], t["exact"]
    assert abs(tc - te) < Z * math.hypot(sc, se), t
