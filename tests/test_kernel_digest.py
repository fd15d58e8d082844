"""Escape times and final states are bit-identical to the ones recorded before a refactor.

The digests below were recorded on commit 5a95eff (main before the kernels took their
parameters as Warp structs, issue 15), with ``python tests/test_kernel_digest.py``: each is the
first 16 hex digits of the SHA-256 of every escape drained in order (particle id int32, steps
since restart int64) and the final per-particle state (``x, y, step, start, tau``) after a fixed
sequence of launches, plus the escape count and the sum of the escape steps (readable, so that a
mismatch shows whether the count or only the bits changed). The cases cover both schemes, both
precisions, the cubic and the washboard, both signs, the scalar kernel and the lanes kernel
(both Box-Muller modes), the rejection sampler (Poisson mean per step >= 10), a full event
buffer (parking) and the moments kernel. Nothing here is statistical: any change in the
arithmetic of a step changes a digest, so the tolerance is zero.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

LAUNCHES = (1001, 999, 1, 0, 777, 2)

# name -> (scheme, precision, potential, sign, lanes mode, capacity, big mean per step)
CASES = {
    "count-f32-cubic-scalar": ("count", "float32", "cubic", 1, 0, None, False),
    "count-f64-cubic-scalar": ("count", "float64", "cubic", 1, 0, None, False),
    "exact-f32-cubic-scalar": ("exact", "float32", "cubic", 1, 0, None, False),
    "exact-f64-cubic-scalar": ("exact", "float64", "cubic", 1, 0, None, False),
    "count-f32-wash-scalar": ("count", "float32", "washboard", -1, 0, None, False),
    "count-f64-wash-scalar": ("count", "float64", "washboard", -1, 0, None, False),
    "exact-f32-wash-scalar": ("exact", "float32", "washboard", -1, 0, None, False),
    "exact-f64-wash-scalar": ("exact", "float64", "washboard", -1, 0, None, False),
    "count-f32-cubic-lanes": ("count", "float32", "cubic", 1, 1, None, False),
    "count-f32-cubic-lanes-libm": ("count", "float32", "cubic", -1, 2, None, False),
    "count-f32-cubic-lanes-full": ("count", "float32", "cubic", 1, 1, 2, False),
    "exact-f64-cubic-scalar-full": ("exact", "float64", "cubic", 1, 0, 2, False),
    "count-f32-cubic-ptrs": ("count", "float32", "cubic", 1, 0, None, True),
    "count-f64-wash-ptrs": ("count", "float64", "washboard", -1, 0, None, True),
}

#: name -> (escapes, sum of escape steps, digest), recorded on 5a95eff (see the module docstring)
EXPECTED = {
    "count-f32-cubic-scalar": (10, 19438, "46e8cac0d45357ce"),
    "count-f64-cubic-scalar": (10, 19438, "b5ce3a2154d71e74"),
    "exact-f32-cubic-scalar": (12, 18394, "516df94bef619bc7"),
    "exact-f64-cubic-scalar": (12, 18349, "40ba89e8f1e2757f"),
    "count-f32-wash-scalar": (13, 17386, "99977f4518f4d5e4"),
    "count-f64-wash-scalar": (13, 17386, "edff1a728e8a6a1b"),
    "exact-f32-wash-scalar": (12, 16830, "9541ed0b1f3508ed"),
    "exact-f64-wash-scalar": (12, 16831, "630eed7553a871df"),
    "count-f32-cubic-lanes": (10, 19438, "22f50f7a5bccf08f"),
    "count-f32-cubic-lanes-libm": (13, 17300, "ff65d26a2ca4b3c9"),
    "count-f32-cubic-lanes-full": (10, 19438, "5126555248d25cd4"),
    "exact-f64-cubic-scalar-full": (12, 18349, "3765c8550361dfba"),
    "count-f32-cubic-ptrs": (9, 19256, "e736502b8bd94ef9"),
    "count-f64-wash-ptrs": (6, 8366, "46e8d7127f23b57c"),
}

#: (scheme, precision) -> digest of ``stationary_moments``' float64 output bytes (5a95eff)
EXPECTED_MOMENTS = {
    ("count", "float32"): "8a71cb78381247f7",
    ("count", "float64"): "4c3d664c16058388",
    ("exact", "float32"): "afe2ef62426a1427",
    ("exact", "float64"): "ac93c1abb45d4fb0",
}


def _problem(case):
    from escape.potential import Cubic, Washboard
    from escape.problem import Problem

    scheme, precision, pot, sign, _, _, big = CASES[case]
    potential = Cubic() if pot == "cubic" else Washboard()
    theta = potential.delta_U / 2.5
    if big:  # Poisson mean per step >= 10: every count from the rejection sampler
        return Problem.from_groups(theta, 0.3, 0.5, sign=sign, scheme=scheme,
                                   precision=precision, potential=potential)
    return Problem.from_groups(theta, 0.6, 0.12, sign=sign, scheme=scheme,
                               precision=precision, potential=potential)


def run_case(case) -> tuple[int, int, str]:
    from escape.simulate import EscapeSimulation

    *_, lanes, capacity, _ = CASES[case]
    sim = EscapeSimulation(_problem(case), particles=37, device="cpu", seed=5, steps_per_launch=1000,
                           chunks=1, capacity=capacity, lanes=lanes)
    try:
        assert sim.lanes == lanes
        h = hashlib.sha256()
        n = total = 0
        for k in LAUNCHES:
            sim.step(k)
            pids, steps = sim.drain()
            h.update(pids.astype(np.int32).tobytes())
            h.update(steps.astype(np.int64).tobytes())
            n += len(steps)
            total += int(steps.sum())
        if capacity is not None:
            assert sim.overflows >= 1  # the full-buffer path (parking) ran
        st = sim.state()
        for key in ("x", "y", "step", "start", "tau"):
            h.update(np.ascontiguousarray(st[key]).tobytes())
    finally:
        sim.close()
    return n, total, h.hexdigest()[:16]


def run_moments(scheme, precision) -> str:
    from escape.moments import stationary_moments

    m = stationary_moments(omega2=1.3, alpha=0.5, D=0.02, lam=0.4, rate=0.6, sign=-1, dt=0.05, scheme=scheme,
                           precision=precision, particles=19, t_burn=20.0, t_sample=40.0, stride=3, seed=9,
                           device="cpu", chunks=2)
    return hashlib.sha256(np.ascontiguousarray(m, dtype=np.float64).tobytes()).hexdigest()[:16]


@pytest.mark.parametrize("case", sorted(CASES))
def test_escape_times_bit_identical_to_recorded(case):
    n, total, digest = run_case(case)
    want_n, want_total, want_digest = EXPECTED[case]
    assert n > 0  # escapes happened
    assert (n, total) == (want_n, want_total)
    assert digest == want_digest


@pytest.mark.parametrize("scheme", ["count", "exact"])
@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_stationary_moments_bit_identical_to_recorded(scheme, precision):
    assert run_moments(scheme, precision) == EXPECTED_MOMENTS[(scheme, precision)]


if __name__ == "__main__":  # print the tables above (record them on the reference commit)
    print("EXPECTED = {")
    for c in CASES:
        print(f"    {c!r}: {run_case(c)!r},")
    print("}")
    print("EXPECTED_MOMENTS = {")
    for s in ("count", "exact"):
        for p in ("float32", "float64"):
            print(f"    ({s!r}, {p!r}): {run_moments(s, p)!r},")
    print("}")
