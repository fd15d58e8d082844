"""Independent jobs run in forked worker processes, results back in the order given (``run_jobs``).

What the figures use: each figure is drawn by its own function from the same analysis result and
writes its own files, so they can be drawn at once on a machine with several cores (matplotlib
draws on one core; a paper-size set of figures takes tens of seconds on one). The workers are
forked (Linux), so they start in milliseconds with what the parent imported already (matplotlib,
the result); where fork is not the platform's way, or one worker is all there is, the jobs run
here, one after the other (and so in a daemonic process, a pool's worker, which may have no
children). Each job's result is the same either way (the same function on the
same inputs); a job's exception is raised here as it would be in a serial run.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Sequence

__all__ = ["available_cores", "run_jobs"]


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - platforms without affinity
        return max(1, os.cpu_count() or 1)


def _call(job):
    fn, args = job
    return fn(*args)


def run_jobs(jobs: Sequence[tuple[Callable, tuple]], workers: int | None = None) -> list:
    """``[fn(*args) for fn, args in jobs]``, computed by up to ``workers`` forked processes.

    Parameters
    ----------
    jobs : sequence of (callable, tuple)
        Module-level functions and their (picklable) arguments; results must be picklable.
    workers : int, optional
        Processes (default: ``available_cores()``); 1, a single job, or a platform without
        ``fork`` runs them here in order.

    Returns
    -------
    list
        The results in the order of ``jobs``.
    """
    import multiprocessing

    n = min(len(jobs), available_cores() if workers is None else max(1, int(workers)))
    # a daemonic process (a pool's worker) may not have children: there, one after the other
    if n <= 1 or not sys.platform.startswith("linux") or multiprocessing.current_process().daemon:
        return [_call(j) for j in jobs]
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(n, mp_context=multiprocessing.get_context("fork")) as pool:
        futures = [pool.submit(_call, j) for j in jobs]
        return [f.result() for f in futures]
