"""escape.simulate: Kramers' rate, estimator invariances, reproducibility, the driver's contract.

Problems use ``Cubic(a=1, b=1)`` (``DeltaU = 4/3``, ``w0 = wb = sqrt 2``, ``x_min = -1``,
``x_max = 1``, default ``x_exit = 3``): the same physics as the paper's cubic on a ~4x faster
time scale, so CPU tests stay cheap. Statistical checks use ``Z = 3.5`` standard errors of
the censoring-aware estimator (``T_hat / sqrt(n)``); differences of independent runs use the
combined error.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate

from escape import Cubic, Problem
from escape.simulate import EscapeSimulation, default_min_time, resolve_device, simulate, transient_time

Z = 3.5
POT = Cubic(1.0, 1.0)


def gaussian(barrier_kT: float, **kw) -> Problem:  # noqa: N803
    """Pure Gaussian noise with ``DeltaU / kT = barrier_kT`` (``kT = D / 2``), alpha = 0.5."""
    kT = POT.delta_U / barrier_kT
    return Problem(potential=POT, alpha=0.5, D=2.0 * kT, **kw)


def short_min_time(problem: Problem) -> float:
    """100 lags per particle (a bias of ~0.8 %, the same for both runs of a comparison whose
    statistical error is ~2 %): for invariance tests that compare runs, at a tenth of the cost
    of the default rule (1000 lags)."""
    return 100.0 * transient_time(problem)


def agree(a, b, z=Z) -> bool:
    return abs(a.mean_time - b.mean_time) < z * math.hypot(a.stderr, b.stderr)


# ----------------------------------------------------------------------------- Kramers


def kramers_reference(problem: Problem) -> dict:
    """Kramers' moderate-damping time and the computed size of its leading corrections.

    - ``T_K = (wb / lambda_+) (2 pi / w0) exp(DeltaU / kT)``, ``lambda_+ = sqrt(alpha^2/4 +
      wb^2) - alpha/2``.
    - Energy diffusion (Mel'nikov-Meshkov 1986): the rate carries the depopulation factor
      ``A(Delta) = exp[(1/(2 pi)) int ln(1 - exp(-Delta (x^2 + 1/4))) / (x^2 + 1/4) dx]`` over
      the real line (``A -> Delta`` as ``Delta -> 0``; ``escape.rates.depopulation_factor``,
      computed here independently), ``Delta = alpha I_b / kT`` with ``I_b = oint y dx`` on the
      separatrix (6.788 for this cubic). At 6 kT: ``Delta = 15.3``, ``A = 0.9943`` (T longer by
      0.6 %). (Before 2026-12-23 this test wrote ``1/pi``, ``A = 0.9885``: ``A -> Delta^2``.)
    - Finite barrier, well side: the population of the well is ``Z_well = int e^{-U/kT}``,
      not its harmonic value; the exact ratio (quadrature) is 1.030 at 6 kT (first-order
      Laplace: ``1 + (5/24) U'''^2 / U''^3 kT = 1.023``).
    - Finite barrier, both sides: no closed form at moderate damping; its size is bracketed
      by the overdamped limit, where the exact mean first-passage time (quadrature) exceeds
      Kramers-Smoluchowski by 6.0 % at 6 kT (well 3.0 % + barrier 2.9 %).

    The simulated ``T`` must lie in ``[T_K Z_well/Z_harm / A, T_K R_od / A]`` up to ``Z``
    standard errors (plus 1 % for the transient lag ``~15 / T`` and the start-up bias rule).
    """
    pot = problem.potential
    a = problem.alpha
    kT = problem.D / 2.0
    barrier = pot.delta_U / kT
    w0, wb = pot.omega0, pot.omega_b
    lam_plus = math.sqrt(a * a / 4 + wb * wb) - a / 2
    t_k = (wb / lam_plus) * (2 * math.pi / w0) * math.exp(barrier)
    U = lambda x: float(pot.U(x))  # noqa: E731
    u_min, e_b = U(pot.x_min), U(pot.x_max)
    # separatrix: from the left turning point (U = e_b) to the barrier top
    x_turn = float(np.roots([-pot.b / 3, 0.0, pot.a, -e_b]).real.min())
    i_b = 2 * integrate.quad(lambda x: math.sqrt(max(0.0, 2 * (e_b - U(x)))), x_turn, pot.x_max)[0]
    delta = a * i_b / kT

    def f(x):
        return math.log1p(-math.exp(-delta * (x * x + 0.25))) / (x * x + 0.25)

    A = math.exp(integrate.quad(f, -np.inf, np.inf, limit=200)[0] / (2 * math.pi))
    z_well = integrate.quad(lambda x: math.exp(-(U(x) - u_min) / kT), x_turn - 2.0, pot.x_max)[0]
    c_well = z_well / (math.sqrt(2 * math.pi * kT) / w0)
    # overdamped exact MFPT (friction a, D_x = kT / a) from x_min to x_exit vs Kramers-Smoluchowski
    inner = lambda x: integrate.quad(lambda y: math.exp(-(U(y) - u_min) / kT), x_turn - 4.0, x)[0]  # noqa: E731
    t_od = (a / kT) * integrate.quad(lambda x: math.exp((U(x) - u_min) / kT) * inner(x), pot.x_min,
                                     problem.x_exit, limit=200)[0]
    r_od = t_od / (2 * math.pi * a / (w0 * wb) * math.exp(barrier))
    return {"T_K": t_k, "A": A, "Delta": delta, "I_b": i_b, "c_well": c_well, "r_od": r_od,
            "lo": t_k * c_well / A, "hi": t_k * r_od / A * 1.01}


def test_kramers_reference_numbers():
    ref = kramers_reference(gaussian(6.0))
    assert ref["I_b"] == pytest.approx(2 * math.sqrt(2 / 3) * (2 * 3**1.5 - 0.4 * 3**2.5), rel=1e-9)
    assert ref["T_K"] == pytest.approx(2137.0, rel=1e-3)
    assert ref["A"] == pytest.approx(0.9943, abs=2e-4)
    from escape.rates import depopulation_factor  # the package's own A(Delta), another quadrature

    assert ref["A"] == pytest.approx(float(depopulation_factor(ref["Delta"])), rel=1e-9)
    assert ref["c_well"] == pytest.approx(1.030, abs=1e-3)
    assert ref["r_od"] == pytest.approx(1.060, abs=1e-3)


#: The Kramers checks: barrier DeltaU/theta, escapes asked, particles, seed, and the reach of the bare
#: asymptotic T_K, O(theta/DeltaU). Measured (CPU, float32, dt 0.01):
#: - 4 kT (256 particles, ~11,900 escapes run by the start-up rule, seeds 6 and 7): T = 312.7 and
#:   311.1 +- 2.9 against the band [311.4, 328.2], T_K = 289.2: a rate off by more than ~4 % (Z se)
#:   fails; 6 s (10 s on a loaded machine);
#: - 6 kT (8090 escapes, seed 42): T = 2240 +- 25 against T_K = 2137, band [2227, 2291]; T / T_K =
#:   1.048 +- 0.012; 37 s on the 2-core machine;
#: - 8 kT: longer still.
KRAMERS = [pytest.param(4.0, 3000, 256, 6, 0.15, id="4kT", marks=pytest.mark.slow),
           pytest.param(6.0, 3000, 1000, 6, 0.12, id="6kT", marks=pytest.mark.slow),
           pytest.param(8.0, 4000, 2000, 8, None, id="8kT", marks=pytest.mark.slow)]


@pytest.mark.parametrize("barrier, events, particles, seed, reach", KRAMERS)
def test_kramers_rate(device, barrier, events, particles, seed, reach):
    """Gaussian escape over a ``barrier`` kT barrier within the corrected Kramers band (with ``Z``
    standard errors), and the bare asymptotic formula within its reach."""
    p = gaussian(barrier, dt=0.01, precision="float32")
    r = simulate(p, events=events, particles=particles, device=device, seed=seed, progress=False)
    ref = kramers_reference(p)
    assert r.status == "complete"
    assert ref["lo"] - Z * r.stderr < r.mean_time < ref["hi"] + Z * r.stderr, (r.mean_time, r.stderr, ref)
    if reach is not None:
        assert abs(r.mean_time / ref["T_K"] - 1) < reach


# ----------------------------------------------------------------------------- invariances


@pytest.mark.slow  # 7.5 s
def test_mean_time_independent_of_particle_count(device):
    """Same escape target with 10^1.5, 10^2, 10^2.5 particles (default min_time rule).

    dt = 0.02 (w0 dt = 0.03) halves the cost; a run's cost is set by min_time from ~300
    particles on (10^3 particles took 15 of this test's 23 s: it is the 10^5 test's job).
    """
    p = gaussian(4.0, dt=0.02)
    runs = [simulate(p, events=2000, particles=n, device=device, seed=100 + i, progress=False)
            for i, n in enumerate((32, 100, 316))]
    for r in runs:
        assert r.info["min_particle_time"] >= default_min_time(p) - p.dt
    for a in runs:
        for b in runs:
            assert agree(a, b), [(r.particles, r.mean_time, r.stderr) for r in runs]


def test_transient_bias_without_min_time(device):
    """Why the min_time rule exists: 3 10^4 particles run only L ~ 25 each are biased high.

    Measured: 10^4 particles, L = 84: +7 % (t_lag / L with t_lag ~ 6); L ~ 25: ~ +20 %.
    """
    p = gaussian(4.0, dt=0.02)
    # steps_per_launch fixed: the default on CUDA (2^14 steps = 330 time units) would let
    # every particle run far past the transient before the escape target is checked
    short = simulate(p, events=2000, particles=30_000, device=device, seed=1, progress=False, min_time=0,
                     steps_per_launch=500)
    ref = simulate(p, events=2000, particles=100, device=device, seed=2, progress=False)
    assert short.info["max_particle_time"] < 40
    assert short.mean_time / ref.mean_time - 1 > 0.08
    assert short.mean_time - ref.mean_time > Z * math.hypot(short.stderr, ref.stderr)


@pytest.mark.slow
def test_mean_time_independent_of_particle_count_1e5(device):
    p = gaussian(4.0, dt=0.02)
    # 100 lags per particle (the old default): the default 1000 would take 8 minutes on 2 cores;
    # the 0.8 % bias it leaves is far inside the 2.2 % statistical error compared
    big = simulate(p, events=2000, particles=100_000, device=device, seed=7, progress=False,
                   min_time=short_min_time(p))
    small = simulate(p, events=4000, particles=200, device=device, seed=8, progress=False)
    assert agree(big, small)


@pytest.mark.slow  # 7.3 s
def test_mean_time_independent_of_x_exit(device):
    """x_exit = 2, 3 (default), 5: the run from past the barrier adds only a few time units."""
    runs = [simulate(gaussian(4.0, dt=0.01, x_exit=xe), events=2000, particles=500, device=device,
                     seed=200 + i, progress=False, min_time=short_min_time(gaussian(4.0)))
            for i, xe in enumerate((2.0, 3.0, 5.0))]
    for a in runs:
        for b in runs:
            assert agree(a, b), [(r.problem.x_exit, r.mean_time, r.stderr) for r in runs]


@pytest.mark.parametrize("scheme", ["count", "exact"])
@pytest.mark.slow  # 17 s: escape runs in both precisions
def test_float32_agrees_with_float64(device, scheme):
    """Mixed Gaussian + shot noise, both precisions, independent seeds."""
    base = Problem.from_groups(POT.delta_U / 3.5, 0.6, 0.5, potential=POT, dt=0.01, scheme=scheme)
    kw = {"events": 2000, "particles": 500, "device": device, "progress": False,
          "min_time": short_min_time(base)}
    r32 = simulate(base.replace(precision="float32"), seed=1, **kw)
    r64 = simulate(base.replace(precision="float64"), seed=2, **kw)
    assert agree(r32, r64), (r32.mean_time, r32.stderr, r64.mean_time, r64.stderr)


@pytest.mark.slow  # 11 s
def test_schemes_agree_and_sign_matters(device):
    """count and exact give the same T for both signs; pulses towards the barrier (s = +1)
    escape faster than s = -1 (the asymmetry the project measures)."""
    res = {}
    for sign in (1, -1):
        for scheme in ("count", "exact"):
            p = Problem.from_groups(POT.delta_U / 3.5, 0.8, 0.4, potential=POT, dt=0.01, scheme=scheme,
                                    sign=sign)
            res[sign, scheme] = simulate(p, events=2000, particles=500, device=device, seed=300 + sign,
                                         progress=False, min_time=short_min_time(p))
    for sign in (1, -1):
        assert agree(res[sign, "count"], res[sign, "exact"])
    for scheme in ("count", "exact"):
        plus, minus = res[1, scheme], res[-1, scheme]
        assert minus.mean_time - plus.mean_time > Z * math.hypot(plus.stderr, minus.stderr)


# ----------------------------------------------------------------------------- reproducibility


def _small(**kw) -> Problem:
    return Problem.from_groups(POT.delta_U / 2.0, 0.5, 0.5, potential=POT, dt=0.02, **kw)


@pytest.mark.parametrize("scheme", ["count", "exact"])
def test_same_seed_same_times_other_seed_different(device, scheme):
    p = _small(scheme=scheme)
    kw = dict(events=10**9, particles=64, max_steps=64 * 20_000, device=device, progress=False)
    a = simulate(p, seed=5, **kw)
    b = simulate(p, seed=5, **kw)
    c = simulate(p, seed=6, **kw)
    assert a.status == "budget" and a.events > 100
    np.testing.assert_array_equal(a.escape_times, b.escape_times)
    assert a.particle_steps == b.particle_steps == 64 * 20_000
    assert a.escape_times.dtype == np.float64
    assert not (a.events == c.events and np.array_equal(a.escape_times, c.escape_times))


@pytest.mark.parametrize("scheme", ["count", "exact"])
def test_independent_of_steps_per_launch_and_chunks(device, scheme):
    p = _small(scheme=scheme, precision="float64")
    kw = dict(events=10**9, particles=50, max_steps=50 * 12_000, device=device, progress=False, seed=9)
    ref = simulate(p, steps_per_launch=12_000, chunks=1, **kw)
    for spl, chunks in ((1000, 1), (3000, 2), (777, 3)):
        r = simulate(p, steps_per_launch=spl, chunks=chunks, **kw)
        np.testing.assert_array_equal(r.escape_times, ref.escape_times)
        assert r.particle_steps == ref.particle_steps
        assert r.info["launches"] == math.ceil(12_000 / spl)


def _per_particle(sim: EscapeSimulation, pids, steps):
    out = {i: [] for i in range(sim.particles)}
    for p_, s_ in zip(pids, steps, strict=True):
        out[int(p_)].append(int(s_))
    return out


def test_full_event_buffer_loses_nothing(device):
    """A tiny buffer parks escaped particles until the host drains it: every step is
    accounted for (sum of a particle's escape steps + its running time = its step count) and
    each particle's escapes are a prefix of the unconstrained run's."""
    p = _small()
    n = 40
    tight = EscapeSimulation(p, particles=n, device=device, seed=3, steps_per_launch=5000, capacity=4)
    loose = EscapeSimulation(p, particles=n, device=device, seed=3, steps_per_launch=5000)
    for _ in range(4):
        tight.step()
        loose.step()
    assert tight.overflows >= 1 and loose.overflows == 0
    ev_t = _per_particle(tight, *tight.drain())
    ev_l = _per_particle(loose, *loose.drain())
    st_t, st_l = tight.state(), loose.state()
    for i in range(n):
        assert sum(ev_t[i]) + st_t["step"][i] - st_t["start"][i] == st_t["step"][i]
        assert sum(ev_l[i]) + st_l["step"][i] - st_l["start"][i] == st_l["step"][i]
        assert ev_t[i] == ev_l[i][: len(ev_t[i])]
    assert sum(map(len, ev_t.values())) > 40
    assert (st_t["x"] < p.x_exit).all()  # no particle left parked after step(): all recorded
    tight.close()
    loose.close()


def test_overflowing_launches_do_not_bias_T(device):
    """Launches long enough for many escapes per particle overflow the event buffer; the escapes
    of particles parked past x_exit must be recorded before the run stops, or their time counts
    without their escape and T is biased high (a bug the first GPU reproduction found: ~1e5
    steps per launch, 16384 particles, T up to 40 % too high). Long launches must agree with
    short ones within the statistical error."""
    p = gaussian(2.0, dt=0.02)
    # 2000 particles, ~8 escapes each per long launch: 16000 escapes against a buffer of
    # 2 x particles, so half the particles end the first launch parked (a +50 % bias unflushed)
    long_ = simulate(p, events=3000, particles=2000, device=device, seed=11, progress=False,
                     steps_per_launch=20_000, min_time=0)
    short = simulate(p, events=3000, particles=2000, device=device, seed=11, progress=False,
                     steps_per_launch=200, min_time=0)
    assert long_.info["buffer_overflows"] >= 1
    assert abs(long_.mean_time - short.mean_time) < Z * math.hypot(long_.stderr, short.stderr)


# ----------------------------------------------------------------------------- contract


def test_result_contract(device):
    p = gaussian(3.0, dt=0.02)
    # 1000 steps (20 time units) per launch: with CUDA's default (1e5 steps for 100 particles)
    # one launch holds ~17 escapes per particle, the buffer fills, every particle ends parked
    # and freshly restarted, and no running time is left to censor (seen on an H100)
    r = simulate(p, events=300, particles=100, device=device, seed=1, progress=False, min_time=50.0,
                 steps_per_launch=1000)
    assert r.status == "complete" and r.events >= 300
    assert r.device == device and r.particles == 100 and r.seed == 1
    assert r.mean_time == pytest.approx(r.particle_steps * p.dt / r.events)
    assert r.stderr == pytest.approx(r.mean_time / math.sqrt(r.events))
    assert r.naive_mean == pytest.approx(r.escape_times.mean())
    assert r.naive_mean < r.mean_time  # censoring biases the plain mean low
    assert 0 < r.censored <= r.particles
    assert r.escape_times.shape == (r.events,) and np.all(r.escape_times > 0)
    assert r.info["min_particle_time"] >= 50.0 - p.dt
    for key in ("steps_per_launch", "launches", "warp_version", "chunks", "min_time"):
        assert key in r.info


def test_budget_status(device):
    p = gaussian(8.0, dt=0.02)
    r = simulate(p, events=10**6, particles=64, max_steps=64 * 1000, device=device, progress=False)
    assert r.status == "budget" and r.particle_steps == 64 * 1000


def test_progress_bar_runs(device, capsys):
    simulate(gaussian(3.0, dt=0.02), events=50, particles=32, device=device, progress=True, min_time=10.0)
    err = capsys.readouterr().err
    # tqdm on stderr: the bar's label, its unit and the escape target
    assert "escapes:" in err and "/50" in err and "esc/s" in err, err[-500:]


def test_device_errors():
    from conftest import cuda_available

    with pytest.raises(ValueError, match="device"):
        resolve_device("tpu")
    if not cuda_available():
        with pytest.raises(ValueError, match="device 'cuda'"):
            simulate(gaussian(4.0), events=1, device="cuda", progress=False)
        assert resolve_device("auto") == "cpu"


def test_bad_arguments():
    p = gaussian(4.0)
    for kw in ({"events": 0}, {"events": 1, "particles": 0}, {"events": 1, "max_steps": 0},
               {"events": 1, "min_time": -1.0}, {"events": 1, "seed": -1}):
        with pytest.raises(ValueError):
            simulate(p, device="cpu", progress=False, **kw)


def test_transient_time_estimate():
    """Paper's cubic at alpha = 0.5: ~27 (an independent code measured 20-25)."""
    assert transient_time(Problem(D=0.001)) == pytest.approx(27.4, abs=0.5)
    # 1000 lags per particle: the renewal estimator's bias t_lag / min_time stays below 0.1 %
    assert default_min_time(Problem(D=0.001)) == pytest.approx(1000 * 27.4, rel=0.02)


@pytest.mark.slow  # 9.4 s
def test_washboard_matches_cubic(device):
    """The paper replaces one well of the washboard by the cubic (same w0, wb, DeltaU to
    <0.1 %); at DeltaU/theta = 3 their mean escape times agree within the statistics."""
    from escape import Washboard

    out = []
    for i, pot in enumerate((Cubic(), Washboard())):
        p = Problem.from_groups(pot.delta_U / 3.0, 0.5, 0.015, potential=pot)
        out.append(simulate(p, events=2000, particles=200, device=device, seed=40 + i, progress=False))
    assert agree(out[0], out[1]), [(r.mean_time, r.stderr) for r in out]



# ----------------------------------------------------------------------------- Ctrl-C, sizing
@pytest.fixture
def default_sigint():
    """Python's default SIGINT handler for the test, restored after: a process that a
    non-interactive shell starts in the background ignores SIGINT (POSIX), and the simulator
    then leaves SIGINT alone (``escape._stopping.deferred_sigint``), so the signals these tests
    send would be lost."""
    import signal

    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


def _sigint_after(monkeypatch, launch: int, times: int = 1) -> list:
    """Make ``EscapeSimulation.step`` send this process ``times`` SIGINTs after launch ``launch``."""
    import os
    import signal

    step, calls = EscapeSimulation.step, []

    def step_then_sigint(self, *a, **kw):
        out = step(self, *a, **kw)
        calls.append(out)
        if len(calls) == launch:
            for _ in range(times):
                os.kill(os.getpid(), signal.SIGINT)
        return out

    monkeypatch.setattr(EscapeSimulation, "step", step_then_sigint)
    return calls


def test_ctrl_c_stops_at_the_launch_and_keeps_the_run(monkeypatch, default_sigint):
    """The first SIGINT stops the run at the end of the launch in progress: SimulationInterrupted
    (a KeyboardInterrupt) holds every escape of the launches run and their time."""
    import pickle

    from escape.simulate import SimulationInterrupted

    calls = _sigint_after(monkeypatch, 2)
    p = gaussian(3.0, dt=0.02)  # T ~ 650: ~40 escapes in 2 launches of 10^4 steps x 64 particles
    with pytest.raises(SimulationInterrupted) as info:
        simulate(p, events=10**7, particles=64, device="cpu", progress=False, steps_per_launch=10_000)
    r = info.value.result
    assert isinstance(info.value, KeyboardInterrupt) and len(calls) == 2
    assert r.status == "interrupted" and r.particle_steps == 2 * 64 * 10_000 and r.censored == 64
    assert r.events == sum(calls) == r.escape_times.size > 0
    assert r.mean_time == pytest.approx(r.particle_steps * p.dt / r.events, rel=1e-12)
    # the same seed stopped by a budget at the same particle-steps: the same escapes
    monkeypatch.undo()
    ref = simulate(p, events=10**7, particles=64, device="cpu", progress=False, steps_per_launch=10_000,
                   max_steps=r.particle_steps)
    assert np.array_equal(ref.escape_times, r.escape_times)
    # picklable, result included (a process-pool worker sends it back)
    assert pickle.loads(pickle.dumps(info.value)).result.events == r.events


def test_a_second_ctrl_c_aborts_at_once(monkeypatch, default_sigint):
    from escape.simulate import SimulationInterrupted

    _sigint_after(monkeypatch, 1, times=2)
    with pytest.raises(KeyboardInterrupt) as info:
        # a step budget of 100 launches: a lost signal ends the run (and fails the test), no hang
        simulate(gaussian(3.0, dt=0.02), events=10**7, particles=64, device="cpu", progress=False,
                 steps_per_launch=1000, max_steps=64 * 1000 * 100)
    assert not isinstance(info.value, SimulationInterrupted)


def test_simulate_lowers_the_default_particle_count(monkeypatch):
    """Without a count, simulate asks the cost model (escape.sweep._cost.default_particles): 1024
    particles x min_time 2.5e5 (5e6 steps each, 5e9 in all, 11 s at the rule's 4.5e8/s) for 20
    escapes of T ~ 650 are 2e4 times the target's work, so it runs the floor of 64."""
    import escape.simulate as sim_mod

    class Stop(Exception):
        pass

    seen = {}

    class Recorder:
        def __init__(self, problem, *, particles, **kw):
            seen["particles"] = particles
            raise Stop

    monkeypatch.setattr(sim_mod, "EscapeSimulation", Recorder)
    with pytest.raises(Stop):
        simulate(gaussian(3.0, dt=0.05), events=20, device="cpu", progress=False, min_time=2.5e5)
    assert seen["particles"] == 64
    with pytest.raises(Stop):  # a budget bounds the cost: the default stays
        simulate(gaussian(3.0, dt=0.05), events=20, device="cpu", progress=False, min_time=2.5e5,
                 max_steps=10**8)
    assert seen["particles"] == 1024
