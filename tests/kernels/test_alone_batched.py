"""A run alone as a batch of one run (``escape.simulate.CUDA_ALONE_BATCHED``, the CUDA default):
``EscapeSimulation`` launches the batched kernel (``kernels/batch_kernel.py``) with one run's
tables instead of the escape kernel.

On the CPU the two kernels are the same arithmetic (no fast math), so the batch of one must be
the escape kernel bit for bit: every escape, the final states, odd launch lengths and zero-step
launches, several chunks, a full event buffer that grows (the parked particles' records), every
law and both schemes and precisions, the Poisson wide table. That checks the tables
(``_AloneRun``: slots, segment ids, the steps of each launch, the event buffer renewed when it
grows). On CUDA the batch of one is what makes a sweep's batched runs its runs alone
(tests/sweep/test_batch.py under ``-m cuda``).
"""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp
from helpers import launch_and_drain

from escape import Cubic, Problem
from escape.simulate import CUDA_ALONE_BATCHED, EscapeSimulation

wp.config.quiet = True

LAUNCHES = (1001, 999, 1, 0, 2, 3000, 777)

CASES = {
    "poisson-count-f32": dict(ratio=0.6, current=0.12),  # 1.76 pulses per step: counts of 4 and more
    "poisson-count-f64": dict(ratio=0.6, current=0.12, precision="float64"),
    "poisson-exact-f32": dict(ratio=0.6, current=0.12, scheme="exact"),
    "poisson-wide-table": dict(ratio=1.0, current=0.5),  # 18.4 pulses per step: ptrs = 2
    "gauss-f32": dict(ratio=0.0, current=None),
    "bipoisson-count-f32": dict(ratio=0.6, current=0.12, law="bipoisson", back_ratio=0.5),
    "exponential-count-f64": dict(ratio=0.6, current=0.12, law="exponential", precision="float64"),
    "binomial-exact-f32": dict(ratio=0.6, current=0.12, law="binomial", transmission=0.3, scheme="exact"),
}


def _problem(case: str) -> Problem:
    c = dict(CASES[case])
    ratio, current = c.pop("ratio"), c.pop("current")
    return Problem.from_groups(Cubic().delta_U / 2.0, ratio, current, sign=-1, **c)


def _run(problem, batched: bool, *, chunks: int, capacity: int | None):
    sim = EscapeSimulation(problem, particles=37, device="cpu", seed=11, steps_per_launch=1000, chunks=chunks,
                           capacity=capacity, lanes=0, batched=batched)
    try:
        pids, steps = launch_and_drain(sim, LAUNCHES)
        return sim._batched, sim.overflows, pids, steps, sim.state()
    finally:
        sim.close()


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("chunks,capacity", [(1, None), (2, 4)])
def test_a_batch_of_one_is_the_escape_kernel_bit_for_bit(case, chunks, capacity):
    prob = _problem(case)
    flag_a, over_a, pa, sa, st_a = _run(prob, False, chunks=chunks, capacity=capacity)
    flag_b, over_b, pb, sb, st_b = _run(prob, True, chunks=chunks, capacity=capacity)
    assert (flag_a, flag_b) == (False, True)
    assert len(pa) >= 20  # escapes happened
    if capacity is not None:
        assert over_a > 0  # the buffers of 4 slots overflowed and grew
    assert over_a == over_b
    np.testing.assert_array_equal(pa, pb)  # one chunk per thread: the order of the records too
    np.testing.assert_array_equal(sa, sb)
    for k in ("x", "y", "step", "start", "tau"):
        np.testing.assert_array_equal(st_a[k], st_b[k], err_msg=k)
    if capacity is None:  # else parked particles (a full buffer) stopped short of the launches
        assert st_a["step"].min() == sum(LAUNCHES)


def test_the_default_is_the_batch_of_one_on_cuda_only(device):
    sim = EscapeSimulation(_problem("poisson-count-f32"), particles=8, device=device, seed=1)
    try:
        assert sim._batched is (device != "cpu" and CUDA_ALONE_BATCHED)
        if device == "cpu":
            assert sim.lanes != 0  # the CPU default is still the lanes kernel
    finally:
        sim.close()
