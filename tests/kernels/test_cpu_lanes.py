"""The CPU lanes kernel (kernels/cpu_lanes.py): 16 particles per thread in vectorised C++.

- With libm's Box-Muller (mode 2) it is the scalar escape kernel bit for bit: escapes and final
  states, odd launch lengths, partial lane groups, several chunks, pulse counts of four and
  more (the float64 inversion), both signs.
- With a full event buffer the particle that gets the last slot may differ (the lanes kernel
  takes its particles in another order), but no escape is lost or changed: each particle's
  sequence of escape times is a prefix of the other kernel's.
- Its polynomial Box-Muller (mode 1, the default) is within 3 float32 ulps of the exact
  transform of the same random words (closer than ``rng.normal_pair`` through libm).
- In the wide-table regime (ptrs = 2) too, its tails beyond the table included.
- The driver picks it exactly for the cases it covers.

The physics tests on the CPU (tests/kernels/test_simulate.py, the quick reproduction in
tests/sweep/test_sweep.py) run through it, since it is the CPU default for the count scheme in float32.
"""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp
from escape.kernels import rng
from helpers import launch_and_drain

from escape.potential import Washboard
from escape.problem import Problem
from escape.simulate import EscapeSimulation

wp.config.quiet = True

CASES = {
    "fig2": dict(ratio=0.3, current=0.015, sign=1),
    "poisson-s-": dict(ratio=1.0, current=1 / 20, sign=-1),
    "gauss": dict(ratio=0.0, current=None, sign=1),
    # Lambda dt = 1.76: counts of 4 and more in 10 % of the steps (the float64 inversion)
    "many-pulses": dict(ratio=0.6, current=0.12, sign=-1),
    # Lambda dt = 18.4: the wide table (ptrs = 2, advance_lanes_table)
    "wide-table": dict(ratio=1.0, current=0.5, sign=-1),
}
LAUNCHES = (1001, 999, 1, 2, 3000, 0, 777)


def _problem(case, **kw):
    c = CASES[case]
    return Problem.from_groups(0.0017 / 2.5, c["ratio"], c["current"], sign=c["sign"], **kw)


def _run(problem, lanes, *, particles=37, chunks=1, capacity=None):
    sim = EscapeSimulation(problem, particles=particles, device="cpu", seed=5, steps_per_launch=1000,
                           chunks=chunks, capacity=capacity, lanes=lanes)
    pids, steps = launch_and_drain(sim, LAUNCHES)
    order = np.lexsort((steps, pids))
    return sim, pids[order], steps[order]


def _per_particle(pids, steps):
    """Each particle's escape times (steps since restart) in the order they happened."""
    return {int(p): list(steps[pids == p]) for p in np.unique(pids)}


def _assert_same_run(ref, got) -> None:
    """Two ``_run`` results equal: every particle's escapes in order, at least 15 of them, and
    the final states."""
    (rs, rp, rt), (gs, gp, gt) = ref, got
    assert len(rp) >= 15  # escapes happened
    assert _per_particle(gp, gt) == _per_particle(rp, rt)
    a, b = rs.state(), gs.state()
    for k in ("x", "y", "step", "start"):
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("chunks", [1, 2])
def test_lanes_with_libm_box_muller_is_the_scalar_kernel_bit_for_bit(case, chunks):
    prob = _problem(case)
    ref, got = _run(prob, 0, chunks=chunks), _run(prob, 2, chunks=chunks)
    assert ref[0].lanes == 0 and got[0].lanes == 2
    _assert_same_run(ref, got)
    assert ref[0].state()["step"].min() == sum(LAUNCHES)


def test_wide_table_tails_are_the_scalar_kernel_bit_for_bit(monkeypatch):
    """The wide table's float64 inversion beyond its ends, lane by lane: with its tails widened
    (``POISSON_TABLE_TAIL`` 0.1, 16 entries; 1e-7 by default, too rare to reach here) about 8 % of
    the counts come from it, and the lanes kernel (libm's Box-Muller) is still the scalar kernel
    bit for bit; the narrow table changes no count (the same quantile of each word), so the runs
    also equal the default table's."""
    from escape.kernels.params import POISSON_TABLE

    import escape.laws.poisson as law

    prob = _problem("wide-table")
    mu = prob.rate * prob.dt
    default = _run(prob, 2)
    monkeypatch.setattr(law, "POISSON_TABLE_TAIL", 0.1)
    thr, lo, cdf_lo, cdf_hi, _, _ = law.poisson_wide_table(mu)
    assert len(thr) == 16 and cdf_lo > 0.03 and 1.0 - cdf_hi > 0.03  # the tails are reached often
    ref, got = _run(prob, 0), _run(prob, 2)
    assert ref[0].params.ptrs == POISSON_TABLE and got[0].lanes == 2
    _assert_same_run(ref, got)
    _assert_same_run(ref, default)


def test_wide_table_from_the_count_zero_is_the_scalar_kernel_bit_for_bit(monkeypatch):
    """The table at 1.76 pulses per step (``POISSON_TABLE_MIN_MU`` lowered): its first entry is the
    count 0 (``plo = 0``), which the lanes take without the tail; libm mode is still the scalar
    kernel bit for bit."""
    from escape.kernels.params import POISSON_TABLE

    import escape.laws.poisson as law

    monkeypatch.setattr(law, "POISSON_TABLE_MIN_MU", 0.0)
    prob = _problem("many-pulses")
    assert law.poisson_wide_table(prob.rate * prob.dt)[1] == 0
    ref, got = _run(prob, 0), _run(prob, 2)
    assert ref[0].params.ptrs == POISSON_TABLE and got[0].lanes == 2
    _assert_same_run(ref, got)


def test_many_pulses_case_draws_counts_of_four_and_more():
    from escape.simulate import poisson_thresholds

    prob = _problem("many-pulses")
    mu = prob.rate * prob.dt
    thr3 = poisson_thresholds(mu)[3]
    assert 1 - thr3 / 2**32 > 0.1  # P(n >= 4): the inversion path runs in 10 % of the steps


def test_full_buffer_parks_other_particles_but_loses_and_changes_no_escape():
    prob = _problem("fig2")
    _, rp, rs = _run(prob, 0, capacity=1)
    got, gp, gs = _run(prob, 2, capacity=1)
    assert got.overflows >= 1
    ref_seq, got_seq = _per_particle(rp, rs), _per_particle(gp, gs)
    n_common = 0
    for p in set(ref_seq) | set(got_seq):
        a, b = ref_seq.get(p, []), got_seq.get(p, [])
        short, long_ = (a, b) if len(a) <= len(b) else (b, a)
        assert long_[: len(short)] == short, p
        n_common += len(short)
    assert n_common >= 15


@wp.kernel(enable_backward=False)
def _normals_kernel(seed: wp.uint32, za: wp.array(dtype=wp.float32), zb: wp.array(dtype=wp.float32),
                    w0: wp.array(dtype=wp.uint32), w1: wp.array(dtype=wp.uint32)):
    p = wp.tid()
    r = rng.random_bits(rng.stream_key(p, seed), wp.int64(0), rng.TAG_STEP, wp.uint32(0))
    a, b = rng.normal_pair(r[0], r[1], wp.float32(0.0))
    za[p] = a
    zb[p] = b
    w0[p] = r[0]
    w1[p] = r[1]


def test_polynomial_box_muller_is_within_three_ulps_of_the_exact_transform():
    n = 1 << 16
    sim = EscapeSimulation(_problem("gauss"), particles=n, device="cpu", seed=11, steps_per_launch=2,
                           chunks=1, lanes=3)
    sim.step(2)  # probe mode: each particle's normals of pair 0 in (x, y), nothing advanced
    st = sim.state()
    assert (st["step"] == 0).all()
    arrs = [wp.zeros(n, dtype=t, device="cpu") for t in (wp.float32, wp.float32, wp.uint32, wp.uint32)]
    wp.launch(_normals_kernel, n, inputs=[wp.uint32(11), *arrs], device="cpu")
    za, zb, w0, w1 = (a.numpy() for a in arrs)
    # the same words through the exact transform in float64: u = (m + 1/2) 2^-23, m = top 23 bits
    u1 = ((w0 >> 9).astype(np.float64) + 0.5) * 2.0**-23
    u2 = ((w1 >> 9).astype(np.float64) + 0.5) * 2.0**-23
    rad, phi = np.sqrt(-2 * np.log(u1)), 2 * np.pi * (u2 - 0.5)
    exact = np.concatenate([rad * np.cos(phi), rad * np.sin(phi)])
    ulp = np.spacing(np.maximum(np.abs(exact), 1.0).astype(np.float32)).astype(np.float64)
    poly = np.abs(np.concatenate([st["x"], st["y"]]) - exact) / ulp
    libm = np.abs(np.concatenate([za, zb]) - exact) / ulp
    # measured: polynomials max 2.46, mean 0.26 ulps; libm (normal_pair on the CPU) 6.3 and 0.44
    assert poly.max() < 3.0 and poly.mean() < 0.3
    assert poly.mean() < libm.mean()
    assert np.abs(exact).max() > 4.0  # the tails were exercised


@pytest.mark.parametrize("kw, lanes", [
    ({}, 1),
    ({"precision": "float64"}, 0),
    ({"scheme": "exact"}, 0),
    ({"potential": Washboard()}, 0),
])
def test_driver_uses_lanes_exactly_where_they_apply(monkeypatch, kw, lanes):
    prob = _problem("fig2", **kw) if "potential" not in kw else Problem.from_groups(
        0.05, 0.3, 0.015, potential=kw["potential"])
    assert EscapeSimulation(prob, particles=4, device="cpu").lanes == lanes
    if not kw:  # the result records the kernel
        from escape.simulate import simulate

        r = simulate(prob, events=2, particles=16, device="cpu", progress=False, min_time=0)
        assert r.info["kernel"] == "lanes"
    # a Poisson mean per step of 10 or more: the lanes kernel on the wide table, the scalar
    # kernel on the rejection sampler PTRS (the table off, or beyond its largest mean)
    big = Problem.from_groups(0.0017 / 2.5, 0.3, 0.5)
    assert big.rate * big.dt >= 10
    assert EscapeSimulation(big, particles=4, device="cpu").lanes == 1
    import escape.laws.poisson as law

    monkeypatch.setattr(law, "POISSON_TABLE", False)
    assert EscapeSimulation(big, particles=4, device="cpu").lanes == 0
