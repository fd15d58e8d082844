"""The switching mode (``escape.switching``, kernels ``KIND_WASHBOARD_RAMP``): a washboard whose tilt
ramps in time, each particle run from rest at the well bottom to its first escape, no renewal.

- the kernel's tilt at every step and both Heun stages: a noiseless float64 trajectory against
  the time-dependent Heun step written here in NumPy (and not against the one that keeps the
  step's starting tilt in the corrector); ``tilt_at`` at sub-step times against its host twin;
- a ramp of rate 0 is the fixed-bias kernel, bit for bit, up to the first escape;
- bit-reproducible per seed, whatever the launch shape;
- the switching tilts of a ramp against the Fulton-Dunkleberger distribution of the fixed-bias
  renewal rates (KS), on CPU and CUDA;
- a pulse's switching probability against ``1 - exp(-t_p / T)`` and the renewal escape times;
- the archive round trip; bad input.
"""

import numpy as np
import pytest
from scipy import stats

from escape import Problem
from escape import switching as sw
from escape.potential import Cubic, Washboard

# The FD problem: Gaussian noise (kT = D/2 = 0.025), alpha = 1 (the well relaxes in a few time
# units), the ramp from s0 = 0.85 (DeltaU/kT = 4.8) at ds/dt = 3e-4: the particles switch near
# s = 0.93 (DeltaU/kT ~ 1.9, Gamma ~ 1/100), where the rate changes on the time scale
# 1/(r dlnGamma/ds) ~ 80, far slower than the well's relaxation: the quasi-static regime of FD.
FD_PROBLEM = Problem(potential=Washboard(0.85), alpha=1.0, D=0.05, dt=0.05)
FD_RATE = 3e-4
FD_TILTS = (0.88, 0.90, 0.92, 0.94, 0.96, 0.98)  # T from 450 to 35: the lower tail extrapolates


def _heun_ramp(s0, r, alpha, dt, n, x, y, correct=True):
    """n noiseless Heun steps of x'' + alpha x' + cos x - s(t) = 0, s = s0 + r t, in float64."""
    for k in range(n):
        sa = s0 + r * (k * dt)
        sb = sa + r * dt if correct else sa
        f0 = -alpha * y - (np.cos(x) - sa)
        xp, yp = x + y * dt, y + f0 * dt
        f1 = -alpha * yp - (np.cos(xp) - sb)
        x, y = x + (y + yp) * 0.5 * dt, yp + (f1 - f0) * 0.5 * dt
    return x, y


def test_tilt_at_every_step_float64():
    """A noiseless ramp (D = 1e-300: the Gaussian increment ~1e-151 vanishes in float64) follows
    the time-dependent Heun step to rounding: f0 at the tilt of the step's start, f1 at its end."""
    from escape.simulate import EscapeSimulation

    s0, r, n = 0.5, 2e-3, 3001
    prob = Problem(potential=Washboard(s0), alpha=0.3, D=1e-300, dt=0.05, precision="float64")
    sim = EscapeSimulation(prob, particles=3, device="cpu", seed=7, steps_per_launch=1000, chunks=1, ramp=r)
    for m in (1000, 1, 999, 1001):  # odd starts and ends: the single steps too
        sim.step(m)
    st = sim.state()
    sim.close()
    assert np.all(st["step"] == n)
    x, y = _heun_ramp(s0, r, 0.3, 0.05, n, prob.potential.x_min, 0.0)
    # rounding only: 3001 steps of O(1) values, float64 (the kernel's tilt is p0 + p1 k dt from the
    # step index, the loop's the same sum; the difference is a few ulps per step, ~1e-13 in all)
    np.testing.assert_allclose(st["x"], x, rtol=0, atol=1e-11)
    np.testing.assert_allclose(st["y"], y, rtol=0, atol=1e-11)
    # the corrector at the step's starting tilt is off by r dt^2/2 per step: far beyond rounding
    xw, yw = _heun_ramp(s0, r, 0.3, 0.05, n, prob.potential.x_min, 0.0, correct=False)
    assert abs(yw - y) > 1e-6 or abs(xw - x) > 1e-6
    # the particle follows the moving well bottom (overdamped enough over 150 time units)
    assert abs(x - (-np.arccos(s0 + r * n * 0.05))) < 0.05


def test_tilt_at_host_twin():
    """``integrator.tilt_at`` at whole steps and sub-step times against ``kernel_tilt`` (float32:
    computed in float64 from the fields, rounded once; the same fused operations, so equal bits)."""
    import warp as wp
    from escape.kernels.integrator import tilt_at
    from escape.kernels.params import STEP_PARAMS
    from escape.kernels.potentials import KIND_WASHBOARD_RAMP

    from escape.simulate import step_params

    @wp.kernel
    def probe(k: wp.array(dtype=wp.int64), t0: wp.array(dtype=wp.float64), prm: STEP_PARAMS[wp.float32],
              out: wp.array(dtype=wp.float32)):
        i = wp.tid()
        out[i] = tilt_at(KIND_WASHBOARD_RAMP, prm, k[i], t0[i])

    prob = Problem(potential=Washboard(0.8), alpha=1.0, D=0.05, dt=0.05)
    prm = step_params(prob, ramp=3e-4)
    ks = np.array([0, 1, 2, 12345, 10**7 + 1, 2**33], dtype=np.int64)
    out = wp.zeros(ks.size, dtype=wp.float32, device="cpu")
    k_arr = wp.array(ks, dtype=wp.int64, device="cpu")
    wp.launch(probe, dim=ks.size, inputs=[k_arr, wp.zeros(ks.size, dtype=wp.float64, device="cpu"), prm, out],
              device="cpu")
    np.testing.assert_array_equal(out.numpy(), sw.kernel_tilt(prm, ks))
    # a sub-step 0.02 into step k has the tilt of time k dt + 0.02 (the exact scheme's split steps)
    dt32 = np.float64(np.float32(0.05))
    t0 = np.full(ks.size, 0.02)
    wp.launch(probe, dim=ks.size, inputs=[k_arr, wp.array(t0, dtype=wp.float64, device="cpu"), prm, out],
              device="cpu")
    np.testing.assert_array_equal(out.numpy(), sw.kernel_tilt(prm, ks, t0))
    want = np.float64(np.float32(0.8)) + np.float64(np.float32(3e-4)) * (ks * dt32 + 0.02)
    np.testing.assert_allclose(out.numpy(), want, rtol=2.0**-23)  # the fused/unfused difference: an ulp
    # and the host's switching tilt s0 + r k dt (float64, problem values) within float32 rounding:
    # p0, p1, dt and the result each rounded once, 2^-24 relative each
    np.testing.assert_allclose(sw.kernel_tilt(prm, ks), 0.8 + 3e-4 * ks * 0.05, rtol=4 * 2.0**-24)


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_rate_zero_is_the_fixed_bias_kernel(precision):
    """At ramp rate 0 the ramp kernel's step is the fixed-bias kernel's, bit for bit: particles
    that have not escaped have the same state after the same launches (the escaped ones stop in
    one and restart in the other)."""
    from escape.simulate import EscapeSimulation

    prob = Problem(potential=Washboard(0.9), alpha=1.0, D=0.05, dt=0.05, precision=precision)
    states = []
    for ramp in (None, 0.0):
        sim = EscapeSimulation(prob, particles=256, device="cpu", seed=3, steps_per_launch=301, chunks=1,
                               ramp=ramp)
        sim.step(301)
        pids, _ = sim.drain()
        states.append((sim.state(), pids))
        sim.close()
    (fixed, esc), (ramp0, _) = states
    alive = np.ones(256, bool)
    alive[esc] = False
    assert 50 < alive.sum() < 256  # both kinds of particle occur (T ~ 50 at this tilt)
    for name in ("x", "y", "step"):
        np.testing.assert_array_equal(fixed[name][alive], ramp0[name][alive])
    assert np.all(ramp0["x"][~alive] >= prob.x_exit * (1 - 1e-6))  # stopped past the exit


def test_reproducible_per_seed_any_launch_shape(device):
    """Same seed, other launch shape (steps per launch, particle chunks): the same switching steps;
    another seed: other ones. (No atomics in the switching kernel: on CUDA too.)"""
    prob = FD_PROBLEM.replace(potential=Washboard(0.9))
    kw = dict(rate=1e-3, tilt_end=1.1, particles=300, device=device)
    a = sw.switching(prob, seed=11, steps_per_launch=500, chunks=2, **kw)
    b = sw.switching(prob, seed=11, steps_per_launch=333, chunks=1, **kw)
    c = sw.switching(prob, seed=12, steps_per_launch=500, chunks=2, **kw)
    assert a.censored == 0 and a.switch_steps.size == 300
    np.testing.assert_array_equal(a.switch_steps, b.switch_steps)
    assert not np.array_equal(a.switch_steps, c.switch_steps)
    # every particle switched between the start and the ramp's end, most before the barrier is gone
    assert np.all((a.tilts > 0.9) & (a.tilts <= 1.1)) and np.mean(a.tilts < 1.0) > 0.7


def _fd_check(device, particles, events, tilts=FD_TILTS, problem=FD_PROBLEM):
    ramp = sw.switching(problem, rate=FD_RATE, tilt_end=1.05, particles=particles, seed=5, device=device)
    # nothing survives the ramp: past s = 1 (no barrier) every particle runs away within ~50 time units
    assert ramp.censored == 0
    # quasi-stationary rates Gamma = 1/std and lags mean - std of the renewal escape times at fixed
    # tilts (the same integrator: Gaussian, dt = 0.05); 500 escapes: a 6% error per rate, ~2.5% on
    # the integral of Gamma over the switching region
    gam, err, lag = sw.fixed_bias_rates(problem, tilts, events=events, particles=64, device=device,
                                        seed=9, min_time=0)
    assert np.all(np.diff(gam) > 0)
    # the lag (relaxation from rest, then the run from the barrier to x_exit) is a few time units,
    # at the switching tilts ~8 (measured at 4000 escapes); it moves FD up by r lag ~ 0.0025
    lag_sw = float(np.interp(np.median(ramp.tilts), tilts, lag))
    assert 2.0 < lag_sw < 20.0, lag
    cdf = sw.fd_cdf(tilts, gam, rate=FD_RATE, tilt0=FD_PROBLEM.potential.tilt, lag=lag_sw)
    ks = stats.kstest(ramp.tilts, cdf)
    # agreement within the KS resolution 1.36/sqrt(N) (3% at N = 2000, 1% at 20000), FD's
    # errors (the rates') ~1% in the CDF; p > 0.001 fails once in a thousand runs. Without the lag
    # (or with 1/mean for the rate) the 20000 ramps reject FD at p < 1e-9 (test_fulton_dunkleberger_large)
    assert ks.pvalue > 1e-3, ks
    # and the test discriminates: a ramp 1.5 times faster (the same rates; the switching tilts
    # shift by ln(1.5)/(dlnGamma/ds) ~ 0.01, a third of the width) is rejected
    wrong = sw.fd_cdf(tilts, gam, rate=1.5 * FD_RATE, tilt0=FD_PROBLEM.potential.tilt, lag=lag_sw)
    assert stats.kstest(ramp.tilts, wrong).pvalue < 1e-6
    # the FD density integrates to the CDF
    pdf = sw.fd_density(tilts, gam, rate=FD_RATE, tilt0=FD_PROBLEM.potential.tilt, lag=lag_sw)
    s = np.linspace(0.85, 1.0, 3001)
    np.testing.assert_allclose(np.trapezoid(pdf(s), s), cdf(1.0) - cdf(0.85), rtol=1e-4)
    return ramp, gam, lag_sw


def test_fulton_dunkleberger(device):
    """The switching tilts of 2000 ramps against FD from the renewal rates at six tilts."""
    _fd_check(device, 2000, 500)


@pytest.mark.slow
def test_fulton_dunkleberger_large(device):
    """The same at 20000 ramps (KS resolution 1%) and 4000 escapes per rate at seven tilts (2.2%
    per rate). Here FD needs the quasi-stationary rate and the lag: the renewal rate 1/mean and no
    lag give KS p = 7e-10, the quasi-stationary rate without the lag 4e-26, with it 0.52 (CPU,
    2026-12-23)."""
    ramp, gam, lag_sw = _fd_check(device, 20000, 4000, tilts=(0.86,) + FD_TILTS)
    no_lag = sw.fd_cdf((0.86,) + FD_TILTS, gam, rate=FD_RATE, tilt0=FD_PROBLEM.potential.tilt)
    assert stats.kstest(ramp.tilts, no_lag).pvalue < 1e-6


@pytest.mark.slow
@pytest.mark.parametrize("scheme", ["count", "exact"])
def test_fulton_dunkleberger_shot_noise(device, scheme):
    """FD with Poisson shot noise (half of theta = 0.05 from pulses, kappa_1 = 0.25: amplitude 0.1,
    a third of the velocity sqrt(2 DeltaU) that crosses the barrier near s = 0.92, rate 2.5: 0.125
    per step), both schemes: the 'exact' scheme's pulses split steps, whose sub-steps take the
    tilt at their own times."""
    prob = Problem.from_groups(0.05, 0.5, 0.25, potential=Washboard(0.85), alpha=1.0, dt=0.05, scheme=scheme)
    _fd_check(device, 2000, 500, problem=prob)


def test_pulse_probability(device):
    """A pulse of length t_p at fixed tilt 0.92: the fraction switched against the renewal run's
    own first-passage times <= t_p (the same process: each renewal restarts from rest at the well
    bottom, as a pulse starts) and against 1 - exp(-Gamma (t_p - lag)), Gamma and lag from the
    renewal times (``fixed_bias_rates``), and 1 - exp(-t_p/T)."""
    from escape.simulate import simulate

    prob = FD_PROBLEM.replace(potential=Washboard(0.92))
    ren = simulate(prob, events=3000, particles=64, device=device, seed=2, progress=False, min_time=0)
    t_p = ren.mean_time  # P ~ 0.63: the most sensitive point
    n = 3000
    pul = sw.pulse(prob, t_p=t_p, particles=n, device=device, seed=4)
    p = pul.probability
    assert pul.censored == n - round(p * n)
    binom = np.sqrt(p * (1 - p) / n)  # 0.009
    q = np.mean(ren.escape_times <= pul.steps * prob.dt)
    assert abs(p - q) < 4 * np.hypot(binom, np.sqrt(q * (1 - q) / ren.events)), (p, q)
    t = ren.escape_times
    gamma, lag = 1.0 / t.std(ddof=1), t.mean() - t.std(ddof=1)  # as fixed_bias_rates
    theory = float(sw.pulse_probability(gamma, t_p, lag))
    # Gamma's error sqrt(2/3000) = 2.6% moves P by 0.01: with the binomial error, 4 sigma
    assert abs(p - theory) < 4 * np.hypot(binom, 0.01), (p, theory)
    # 1 - exp(-t_p/T), T the mean: the same within the lag's effect (~e^-1 lag/T ~ 0.02) and errors
    assert abs(p - float(sw.pulse_probability(1.0 / ren.mean_time, t_p))) < 4 * binom + 0.03


def test_archive_round_trip(tmp_path):
    from escape import archive

    prob = FD_PROBLEM.replace(potential=Washboard(0.9))
    res = sw.switching(prob, rate=1e-3, t_end=40.0, particles=200, device="cpu", seed=1)
    assert 0 < res.censored < 200
    path = tmp_path / "sw.h5"
    rid = archive.append_run(path, res.to_simulation_result(), extra_attrs=res.ramp_attrs())
    back = sw.read_switching(path, rid)
    np.testing.assert_array_equal(np.sort(back.tilts), np.sort(res.tilts))
    assert (back.censored, back.steps, back.rate, back.particles) == (res.censored, res.steps, 1e-3, 200)
    plain = archive.read_run(path, rid)  # the usual reader sees a run like any other
    assert plain.events == 200 - res.censored and plain.censored == res.censored
    assert archive.run_attrs(path, rid)["ramp.tilt0"] == 0.9


def test_bad_particles():
    with pytest.raises(ValueError, match="particles must be an integer"):
        sw.switching(FD_PROBLEM, rate=1e-3, tilt_end=1.0, particles=0, device="cpu")


@pytest.mark.parametrize("kwargs, match", [
    ({"rate": -1e-3, "tilt_end": 1.0}, "rate must be finite and >= 0"),
    ({"rate": 1e-3}, "exactly one of"),
    ({"rate": 1e-3, "tilt_end": 1.0, "t_end": 5.0}, "exactly one of"),
    ({"rate": 1e-3, "tilt_end": 0.8}, "tilt_end must lie in"),
    ({"rate": 1e-3, "tilt_end": 1.6}, "tilt_end must lie in"),
    ({"rate": 0.0, "tilt_end": 1.0}, "give t_end"),
    ({"rate": 1e-3, "t_end": 1e4}, "reaches tilt"),
    ({"rate": 1e-3, "t_end": -1.0}, "t_end must be finite"),
])
def test_bad_ramp(kwargs, match):
    with pytest.raises(ValueError, match=match):
        sw.ramp_steps(FD_PROBLEM.replace(potential=Washboard(0.9)), **kwargs)


def test_cubic_refused():
    with pytest.raises(ValueError, match="must be a Washboard"):
        sw.switching(Problem(potential=Cubic(), D=0.05), rate=1e-3, t_end=1.0, particles=1, device="cpu")
