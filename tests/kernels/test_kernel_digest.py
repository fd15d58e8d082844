"""Escape times and final states are bit-identical to the ones recorded before a refactor.

The digests below were recorded on commit 5a95eff (main before the kernels took their
parameters as Warp structs, issue 15), with ``python tests/kernels/test_kernel_digest.py``: each is the
first 16 hex digits of the SHA-256 of every escape drained in order (particle id int32, steps
since restart int64) and the final per-particle state (``x, y, step, start, tau``) after a fixed
sequence of launches, plus the escape count and the sum of the escape steps (readable, so that a
mismatch shows whether the count or only the bits changed). The cases cover both schemes, both
precisions, the cubic and the washboard, both signs, the scalar kernel and the lanes kernel
(both Box-Muller modes), the Poisson wide table and the rejection sampler (Poisson mean per step
>= 10, the table switched off for the latter: ``TABLE_OFF``), a full event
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
    "count-f32-cubic-ptrs-rejection": ("count", "float32", "cubic", 1, 0, None, True),
    "count-f64-wash-ptrs-rejection": ("count", "float64", "washboard", -1, 0, None, True),
}

#: The cases run with the Poisson wide table off (``escape.laws.poisson.POISSON_TABLE``): the
#: rejection sampler PTRS (``ptrs = 1``), which the count scheme used at these means before the table.
TABLE_OFF = ("count-f32-cubic-ptrs-rejection", "count-f64-wash-ptrs-rejection")

#: The laws beyond Poisson (issue 14; recorded on 2791753, before the binomial kernel's
#: single-attempt regime): name -> (law, shape, scheme, precision, sign, I). At ``ratio = 0.6``,
#: ``theta = DeltaU/2.5``: binomial ``f dt`` = 0.72 (``I = 0.05``, tau 0.3: at most one attempt per
#: step) and 1.77 (``I = 0.12``, tau 0.5: several); bipoisson on the 13-entry table with net
#: counts past +-3 (``I = 0.03``: forward mean 0.66 per step), on the wide table (``I = 0.05``:
#: 1.84) and the rejection sampler (``I = 0.12``: 10.6); exponential
#: ``N >= 2`` in a step (mean 0.61) and, at ``I = 0.03`` (mean 0.22), ``N = 2`` beside a
#: partner with pulses by the ``Gamma(2)`` inversion.
LAW_CASES = {
    "law-binomial-count-f32-single": ("binomial", {"transmission": 0.3}, "count", "float32", 1, 0.05),
    "law-binomial-count-f64-multi": ("binomial", {"transmission": 0.5}, "count", "float64", -1, 0.12),
    "law-binomial-exact-f32": ("binomial", {"transmission": 0.3}, "exact", "float32", 1, 0.05),
    "law-bipoisson-count-f32": ("bipoisson", {"back_ratio": 0.5}, "count", "float32", 1, 0.05),
    "law-bipoisson-count-f32-table": ("bipoisson", {"back_ratio": 0.5}, "count", "float32", 1, 0.03),
    "law-bipoisson-count-f32-ptrs": ("bipoisson", {"back_ratio": 0.5}, "count", "float32", -1, 0.12),
    "law-bipoisson-exact-f64": ("bipoisson", {"back_ratio": 0.5}, "exact", "float64", 1, 0.05),
    "law-exponential-count-f32": ("exponential", {}, "count", "float32", 1, 0.05),
    "law-exponential-count-f32-inv": ("exponential", {}, "count", "float32", -1, 0.03),
    "law-exponential-exact-f32": ("exponential", {}, "exact", "float32", -1, 0.05),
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
    # the two cases of 61 pulses per step again when those means moved from PTRS to the wide table
    # (``ptrs = 2``, the exact quantile of the step's own word: other draws, the same law); their
    # digests of 5a95eff stay pinned with the table off (PTRS unchanged)
    "count-f32-cubic-ptrs": (8, 14143, "61fb329b1b7d2132"),
    "count-f64-wash-ptrs": (9, 13528, "d7c852e0697687f0"),
    "count-f32-cubic-ptrs-rejection": (9, 19256, "e736502b8bd94ef9"),
    "count-f64-wash-ptrs-rejection": (6, 8366, "46e8d7127f23b57c"),
}

#: name -> (escapes, sum of escape steps, digest) of ``LAW_CASES``, recorded on 2791753; the
#: exponential 'count' case again after ``laws.gamma_words`` replaced the float64 sum of logs for
#: ``N >= 2`` (same law, float32 arithmetic: the same escapes and escape steps, other final bits);
#: the exponential 'count' case again when ``N = 2`` beside a partner step without pulses took
#: its second uniform from the partner's word (other draws, the same law: 11 escapes, steps
#: 15343 -> 15020), and again when the word's position in its interval took the host's reciprocal
#: width and the amplitude ``ek log2 u`` (``escape.simulate.exponential_constants``: the same
#: escapes and escape steps, other final bits), and again (kernel version 13) when the amplitude
#: became ``ek log2(2d - 1) + ec`` from the integer position (the same draws, float32 rounding of
#: about ``1e-6 kick``: the same 11 escapes, one escape a step later, 15020 -> 15021; version 14,
#: which inverted ``Gamma(2)`` for ``N = 2`` beside a partner with pulses at every mean, gave
#: 16140 steps; version 15 inverts only below about 0.59 pulses per step and is back at version
#: 13's digest at this case's 0.61), and the exponential case at ``I = 0.03`` (0.22 pulses per
#: step, ``s = -1``: the inversion) added with version 15; the
#: bipoisson 'count' case at ``I = 0.05``
#: again when its means (2.76 pulses per step) moved to the wide table (``ptrs = 2``,
#: natural-order inversion: other draws, the same law), and the case at ``I = 0.03`` (0.99 per
#: step, still the 13-entry table) added, recorded before and after that change with the same
#: digest
EXPECTED_LAWS = {
    "law-binomial-count-f32-single": (11, 15877, "5147d8cdc05b7f18"),
    "law-binomial-count-f64-multi": (9, 15420, "4eab50df87ef39e3"),
    "law-binomial-exact-f32": (10, 11714, "99e9619a711dacef"),
    "law-bipoisson-count-f32": (8, 14596, "ea10e85357a7a6af"),  # the wide table (see above)
    "law-bipoisson-count-f32-table": (14, 22354, "6cda2be289f2b3bb"),  # = before the wide table
    "law-bipoisson-count-f32-ptrs": (10, 15951, "01bed42a8d32943c"),
    "law-bipoisson-exact-f64": (11, 15620, "2e388915b7f6a03c"),
    "law-exponential-count-f32": (11, 15021, "d3cb1cba37537ce7"),  # log2(2d - 1) + ec (see above)
    "law-exponential-count-f32-inv": (6, 9634, "3bbd85b2d674d65d"),  # Gamma(2) inversion (version 15)
    "law-exponential-exact-f32": (4, 6864, "a78b0c7ea59028de"),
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

    if case in LAW_CASES:
        law, shape, scheme, precision, sign, current = LAW_CASES[case]
        return Problem.from_groups(Cubic().delta_U / 2.5, 0.6, current, law=law, sign=sign, scheme=scheme,
                                   precision=precision, potential=Cubic(), **shape)
    scheme, precision, pot, sign, _, _, big = CASES[case]
    potential = Cubic() if pot == "cubic" else Washboard()
    theta = potential.delta_U / 2.5
    if big:  # Poisson mean per step >= 10: the wide table (or PTRS, TABLE_OFF)
        return Problem.from_groups(theta, 0.3, 0.5, sign=sign, scheme=scheme,
                                   precision=precision, potential=potential)
    return Problem.from_groups(theta, 0.6, 0.12, sign=sign, scheme=scheme,
                               precision=precision, potential=potential)


def run_case(case) -> tuple[int, int, str]:
    import escape.laws.poisson as poisson_law

    table, poisson_law.POISSON_TABLE = poisson_law.POISSON_TABLE, case not in TABLE_OFF
    try:
        return _run_case(case)
    finally:
        poisson_law.POISSON_TABLE = table


def _run_case(case) -> tuple[int, int, str]:
    from escape.simulate import EscapeSimulation

    lanes, capacity = CASES[case][4:6] if case in CASES else (0, None)  # the laws: scalar kernel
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


@pytest.mark.parametrize("case", sorted(CASES) + sorted(LAW_CASES))
def test_escape_times_bit_identical_to_recorded(case):
    n, total, digest = run_case(case)
    want_n, want_total, want_digest = {**EXPECTED, **EXPECTED_LAWS}[case]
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
    print("EXPECTED_LAWS = {")
    for c in LAW_CASES:
        print(f"    {c!r}: {run_case(c)!r},")
    print("}")
    print("EXPECTED_MOMENTS = {")
    for s in ("count", "exact"):
        for p in ("float32", "float64"):
            print(f"    ({s!r}, {p!r}): {run_moments(s, p)!r},")
    print("}")
