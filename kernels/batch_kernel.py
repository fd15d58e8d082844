"""Batched escape kernels: one launch advances the particles of many runs (sweep points) of one
kernel variant.

Each run keeps everything it has alone: its step parameters (an element of an array of the
variant's step-parameter struct), its seed, its particles' ids ``0 .. n - 1`` (the Philox
counter), its steps for this launch, and one event buffer per chunk of its particles (the
chunks of ``escape.simulate.EscapeSimulation``, with the same capacities). The per-particle
work is the escape kernel's own ``run_particle`` (``escape_kernel.make_escape_kernel``), so a
particle's steps, random numbers and escape records are those of the run alone; the host
driver (``escape.batch``) gives every run the launch schedule it has alone.

Layout: the runs' particles lie in one set of state arrays (``x, y, step, start, tau``), a
chunk (a *segment*) in consecutive slots. A segment ``s`` has ``seg_pid0[s]`` (added to a slot
index it gives the particle's id within its run, as ``pid0 + tid`` alone), ``seg_point[s]``
(its run) and ``evs[s]`` (its event buffer); a run ``p`` has ``n_steps[p]``, ``seeds[p]`` and
``prms[p]``.

- ``batch_kernel(T, scheme, kind, ptrs, law)``: one thread per slot listed in ``slots``
  (the particles of the runs launched now; finished runs are left out).
- ``batch_lanes_kernel(kind, mode, ptrs)`` (CPU, the lanes kernel's cases): one thread per group of
  ``cpu_lanes.LANES`` slots listed in ``groups`` (``g_base``, ``g_n`` valid slots, ``g_seg``);
  the groups of a segment start at its first slot, as the lanes kernel's threads do in a
  chunk, and it handles its regular particles through ``cpu_lanes.advance_lanes`` and the
  others through ``run_particle``: ``escape_kernel.make_run_lanes``, the body of
  ``escape_kernel``'s lanes kernel too.
"""

from typing import Any

import warp as wp

from .cpu_lanes import LANES_OFF
from .escape_kernel import FAST_MATH, LANES_REGIMES, MAX_REGISTERS, make_escape_kernel, make_run_lanes
from .params import (
    LAW_BIPOISSON,
    LAW_POISSON,
    SCHEME_COUNT,
    EventBuffer,
    kernel_structs,
)

_BATCH_KERNELS: dict = {}


def _make_batch_kernel(SCHEME: int, KIND: int, PTRS: int, MAXREG: int, LAW: int):  # noqa: N803
    run_particle = make_escape_kernel(SCHEME, KIND, PTRS, MAXREG, LANES_OFF, LAW).run_particle
    options = {"fast_math": FAST_MATH, **({"max_unroll": 64} if LAW == LAW_BIPOISSON else {})}

    @wp.kernel(enable_backward=False, module="unique", module_options=options,
               cuda_max_registers=MAXREG or None)
    def batch_kernel(x: wp.array(dtype=Any), y: wp.array(dtype=Any), step: wp.array(dtype=wp.int64),
                     start: wp.array(dtype=wp.int64), tau: wp.array(dtype=wp.float64),
                     slots: wp.array(dtype=wp.int32), seg_of: wp.array(dtype=wp.int32),
                     seg_pid0: wp.array(dtype=wp.int32), seg_point: wp.array(dtype=wp.int32),
                     n_steps: wp.array(dtype=wp.int64), seeds: wp.array(dtype=wp.uint32),
                     prms: wp.array(dtype=Any), evs: wp.array(dtype=EventBuffer)):
        """Advance slot ``slots[tid]`` by its run's ``n_steps``, recording into its segment's
        buffer, as the escape kernel advances particle ``tid`` of a run alone."""
        i = slots[wp.tid()]
        s = seg_of[i]
        p = seg_point[s]
        run_particle(i, x, y, step, start, tau, n_steps[p], seg_pid0[s], seeds[p], prms[p], evs[s])

    return batch_kernel


def _make_batch_lanes_kernel(KIND: int, LANES: int, PTRS: int):  # noqa: N803
    run_particle = make_escape_kernel(SCHEME_COUNT, KIND, PTRS, 0, LANES_OFF, LAW_POISSON).run_particle
    run_lanes = make_run_lanes(run_particle, KIND, LANES, PTRS)

    @wp.kernel(enable_backward=False, module="unique")
    def batch_lanes_kernel(x: wp.array(dtype=wp.float32), y: wp.array(dtype=wp.float32),
                           step: wp.array(dtype=wp.int64), start: wp.array(dtype=wp.int64),
                           tau: wp.array(dtype=wp.float64), groups: wp.array(dtype=wp.int32),
                           g_base: wp.array(dtype=wp.int32), g_n: wp.array(dtype=wp.int32),
                           g_seg: wp.array(dtype=wp.int32), seg_pid0: wp.array(dtype=wp.int32),
                           seg_point: wp.array(dtype=wp.int32), n_steps: wp.array(dtype=wp.int64),
                           seeds: wp.array(dtype=wp.uint32),
                           prms: wp.array(dtype=LANES_REGIMES[PTRS]),
                           evs: wp.array(dtype=EventBuffer)):
        """The lanes kernel's thread for group ``groups[tid]`` (CPU)."""
        g = groups[wp.tid()]
        s = g_seg[g]
        p = seg_point[s]
        run_lanes(g_base[g], g_n[g], x, y, step, start, tau, n_steps[p], seg_pid0[s], seeds[p], prms[p],
                  evs[s])

    return batch_lanes_kernel


def batch_kernel(T, scheme: int, kind: int, ptrs: int = 0, lanes: int = LANES_OFF, law: int = LAW_POISSON):
    """The batched kernel of the variant that ``escape_kernel.escape_kernel`` takes the same
    arguments for (float type ``T``; ``lanes`` other than ``LANES_OFF``: the CPU lanes kernel's
    batched twin, float32 only), built on first use and cached. Its ``prms`` are the structs of
    ``params.kernel_params`` (the Poisson law's fields alone for the Poisson law)."""
    ptrs = int(ptrs) if scheme == SCHEME_COUNT else 0
    key = (int(scheme), int(kind), ptrs, MAX_REGISTERS, int(lanes), int(law))
    if key not in _BATCH_KERNELS:
        if lanes:
            if int(law) != LAW_POISSON or key[0] != SCHEME_COUNT or ptrs not in LANES_REGIMES:
                raise ValueError("the lanes kernel covers the Poisson law's count scheme, the integer "
                                 "thresholds or the wide table")
            _BATCH_KERNELS[key] = {wp.float32: _make_batch_lanes_kernel(int(kind), int(lanes), ptrs)}
        else:
            kern = _make_batch_kernel(key[0], key[1], ptrs, MAX_REGISTERS, int(law))
            structs = kernel_structs(int(law), key[0], ptrs)
            # both float types at once (the module hash must not depend on the order of use)
            _BATCH_KERNELS[key] = {
                F: wp.overload(kern, {"x": wp.array(dtype=F), "y": wp.array(dtype=F),
                                      "prms": wp.array(dtype=structs[F])})
                for F in (wp.float32, wp.float64)
            }
    return _BATCH_KERNELS[key][T]
