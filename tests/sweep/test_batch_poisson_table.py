"""Batching changes nothing but time for the Poisson count's wide-table regime (``ptrs = 2``,
tens of pulses per step): three runs at different means per step, each with its own table (one
array per run, pointed to by its element of the batch's array of structs), batched in one
variant, are bit-identical to the same runs alone (as ``test_batch.py`` for the other regimes;
tolerance zero).
"""

from __future__ import annotations

import os

import pytest

from escape.potential import Cubic

DU = 4.0 / 3.0  # Cubic(a=1, b=1)


@pytest.fixture(autouse=True)
def _warp_cache(monkeypatch):
    monkeypatch.setenv("WARP_CACHE_PATH", os.environ.get("WARP_CACHE_PATH", "/tmp/warpcache-sweep"))


# float64: other kernels to build and load (a few seconds more), so under -m slow
@pytest.mark.parametrize("precision", ["float32", pytest.param("float64", marks=pytest.mark.slow)])
def test_batched_wide_table_runs_equal_runs_alone(device, precision):
    from escape.batch import RunRequest, run_batched
    from escape.laws.poisson import poisson_wide_table
    from escape.problem import Problem
    from escape.simulate import CUDA_ALONE_BATCHED, simulate, step_params

    if device != "cpu" and precision == "float32" and not CUDA_ALONE_BATCHED:
        pytest.skip("ESCAPE_CUDA_ALONE=kernel: batched count float32 is not bit-identical to the escape "
                    "kernel on CUDA (test_batch.CUDA_F32_COUNT)")
    # pure shot noise, I = 20: mu = I^2 dt / theta = 15 DeltaU/theta pulses per step (18, 21, 24 on
    # the CPU; on CUDA, as in test_batch.py, higher barriers, 52-67 per step, so that no run's
    # buffer of 1024 slots overflows in a launch: an overflow makes even two CUDA runs alone
    # differ); the third run stops on its step budget
    exponents = (1.2, 1.4, 1.6) if device == "cpu" else (3.5, 4.0, 4.5)
    reqs = []
    for k, (e, n, ev, ms) in enumerate(zip(exponents, (8, 13, 8), (20, 40, 30), (None, None, 100_000),
                                           strict=True)):
        pr = Problem.from_groups(DU / e, 1.0, 20.0, sign="+-"[k % 2], scheme="count", precision=precision,
                                 potential=Cubic(a=1.0, b=1.0))
        reqs.append(RunRequest(pr, ev, n, ms, 5 + k))
    prms = [step_params(r.problem) for r in reqs]
    assert [int(p.ptrs) for p in prms] == [2, 2, 2]
    # the runs' tables differ (each run must use its own)
    assert len({tuple(poisson_wide_table(p.mu)[0][:8]) for p in prms}) == 3
    batched = run_batched(reqs, device)
    alone = [simulate(r.problem, events=r.events, particles=r.particles, max_steps=r.max_steps, seed=r.seed,
                      device=device, progress=False) for r in reqs]
    assert alone[2].status == "budget" and alone[0].status == "complete"
    for a, b in zip(alone, batched, strict=True):
        assert device == "cpu" or not a.info["buffer_overflows"]
        assert a.escape_times.tobytes() == b.escape_times.tobytes()
        for key in ("events", "censored", "particle_steps", "status", "mean_time", "seed", "particles"):
            assert getattr(a, key) == getattr(b, key), key
