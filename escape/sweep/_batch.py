"""The inline sweep through the batch engine (``escape.batch``): the points of a kernel variant
advanced by the same launches, each written to the archive as soon as it finishes.

Each point's run is bit-identical to its run alone (``escape.batch``), so the archive is the
one the one-point-at-a-time path writes, but for wall times and the order in which the runs
were written. The default on CUDA (``batch_default``); on the CPU ``escape sweep --batch`` or
``ESCAPE_BATCH=1``.
"""

from __future__ import annotations

import os
import time


def batch_default(device: str) -> bool:
    """Whether an inline sweep on the Warp device ``device`` goes through the batch engine by
    default: on CUDA yes, on the CPU no; ``ESCAPE_BATCH=1`` or ``0`` (``escape sweep --batch`` or
    ``--no-batch``) decides for both.

    On CUDA a run alone is a batch of one run (``escape.simulate.CUDA_ALONE_BATCHED``), so batched
    runs are their runs alone bit for bit (``-m cuda`` of tests/sweep/test_batch.py: 101 CUDA tests
    passed on one H200, 2026-12-24), and the paper spec's 478 points took 51.9 s against a kernel
    bound of 30.8 s (``benchmarks/sweep_rate.py``, one H200; ``escape sweep`` of it 54 s on that
    machine, its kernels compiled in it: docs/sweeps.md). On the CPU it is not faster:
    on the 2-core AMD EPYC of 2026-12-24 the quick spec took 37.5 s and 34.9 s batched against 37.2 s
    and 38.3 s one point after the other (docs/sweeps.md), and an escape-heavy spec
    (tests/sweep/test_crash.py's ``spec_text(12, particles=256, big=1536)``) 44.6 s and 44.7 s
    against 43.3 s and 42.9 s (``/usr/bin/time escape sweep``, interleaved;
    docs/data/bench/heavy_spec_cpu_batch_ab_2026-12-24.txt; 57.8 s against 45.6 s before the
    results were built on a thread of their own)."""
    env = os.environ.get("ESCAPE_BATCH", "").strip()
    if env in ("0", "1"):
        return env == "1"
    return device != "cpu"


#: benchmarks/sweep_rate.py sets a dict here: it receives, per point id, the point's share of
#: its batch's start-up, launches and event reads, its archive write and its result's counts.
PROFILE: dict | None = None


def run_points(sweep, todo, archive_path: str, device: str, stale: set, report, bar) -> None:
    """Run the points ``todo`` of ``sweep`` batched, appending each finished point to the
    archive (``replace`` for the ``stale`` ids) and to ``report.ran``; ``bar``: tqdm or None.

    The archive writes (gzip of every escape time) run on one writer thread, in the order the
    points finish, while the batch's launches go on: the main thread waits for the device inside
    Warp (a foreign call that releases the GIL), the writer compresses then. A write that fails
    stops the batch at the next finished point and its error is raised; on any exit the writes
    already queued are completed first, so a finished point is never lost to a later one's error
    or to Ctrl-C (a SIGKILL loses the queued writes: ``--resume`` runs those points again)."""
    from concurrent.futures import ThreadPoolExecutor

    from .. import archive as ar
    from ..batch import RunRequest, raise_failed, run_batched

    reqs = [RunRequest(p.problem, p.events, p.particles, p.max_steps, p.seed) for p in todo]
    timers: dict = {}
    profile = PROFILE
    writer = ThreadPoolExecutor(max_workers=1, thread_name_prefix="escape-archive")
    pending: list = []

    def write(i: int, result) -> None:
        p = todo[i]
        t0 = time.perf_counter()
        ar.append_run(archive_path, result, run_id=p.id, extra_attrs=p.archive_attrs(sweep),
                      replace=p.id in stale)
        if profile is not None:
            row = dict(timers.get(i, {}), group=p.group, archive_s=time.perf_counter() - t0,
                       particles=result.particles, particle_steps=int(result.particle_steps),
                       escapes=int(result.events), sim_wall_s=result.wall_s)
            row["point_s"] = result.wall_s
            profile[p.id] = row
        report.ran.append(p.id)
        if bar is not None:
            bar.set_postfix_str(p.id)
            bar.update(1)

    def done(i: int, result) -> None:
        raise_failed(pending)
        pending.append(writer.submit(write, i, result))

    try:
        run_batched(reqs, device, on_done=done, timers=timers)
    finally:
        writer.shutdown(wait=True)  # the queued writes complete, whatever ended the batch
    raise_failed(pending)
    # the spec's order, as the one-point-at-a-time path reports it
    ran = set(report.ran)
    report.ran[:] = [p for p in (q.id for q in sweep.points) if p in ran]
