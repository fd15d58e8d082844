"""Executors for sweeps: where the points of ``run_sweep`` run.

``make_executor(kind)`` returns a ``concurrent.futures``-style executor (``submit`` returning
futures, ``shutdown``; usable as a context manager) or ``None`` for the in-process default::

    "inline" / None   in this process, one point after the other (run_sweep's default)
    "processes"       N spawned CPU worker processes (ProcessPoolExecutor, spawn, never fork)
    "gpus"            one spawned worker process per visible CUDA device, each pinned to its
                      GPU ("cuda:<i>") by the pool's initializer
    "dask"            ``dask.distributed``: ``Client(scheduler).get_executor()``, or a
                      ``LocalCluster`` of ``workers`` single-threaded processes without a scheduler

Whatever the executor, only the driver writes the archive: a worker simulates one point and
writes a shard file (``archive.write_shard``: ``.tmp`` then ``os.replace``) next to the archive
(``<archive>.shards/<point id>.h5``; on a cluster that directory must be on a file system the
workers share), and the driver merges it (``archive.merge_shard``). A point's random numbers
depend only on its seed and particle count, so every executor gives bit-identical escape times.

Warp compiles kernels into a cache directory on first use (``WARP_CACHE_PATH``, default the
user cache). Workers that start together would all compile the same modules into one cache at
once, so the kernel modules are loaded (compiled if needed) once before workers start: in the
driver for ``processes``, ``gpus`` and a local Dask cluster, on one worker after the other for
a remote Dask scheduler (each host may have its own cache).

Spawned workers (``processes``, ``gpus``) exit when the driver dies (even by ``SIGKILL``):
each watches its parent and leaves instead of holding a GPU as an orphan.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
import threading
import time
from collections.abc import Sequence

__all__ = ["EXECUTORS", "make_executor", "gpu_devices", "warm_kernel_cache", "worker_device"]

#: The kinds ``make_executor`` knows (``None`` means ``"inline"``).
EXECUTORS = ("inline", "processes", "gpus", "dask")

#: Device this worker process is pinned to (set by the pool initializer; None: not pinned).
_PINNED: str | None = None
#: Seconds between the parent-liveness checks of a spawned worker.
_PARENT_POLL_S = 1.0


# ==================================================================================== workers
def worker_device(requested: str) -> str:
    """The device a point should run on in this process: the pinned one of a ``gpus`` worker,
    else ``requested`` (``run_sweep``'s ``device``)."""
    return _PINNED if _PINNED is not None else requested


def _watch_parent(ppid: int) -> None:
    while True:
        time.sleep(_PARENT_POLL_S)
        if os.getppid() != ppid:  # re-parented: the driver is gone
            os._exit(1)


def _init_worker(devices, ppid: int) -> None:
    """Pool initializer: take a device from the queue (if any), watch the parent."""
    global _PINNED
    if devices is not None:
        _PINNED = devices.get(timeout=60)
    threading.Thread(target=_watch_parent, args=(ppid,), daemon=True,
                     name="escape-parent-watch").start()


def _warm_here(device: str = "auto") -> str:
    """Load (compile if needed) every escape kernel module for ``device`` in this process."""
    return warm_kernel_cache(worker_device(device))


# ==================================================================================== helpers
def warm_kernel_cache(device: str = "cpu") -> str:
    """Load the kernel modules for ``device`` (compiling them into Warp's kernel cache if they
    are not there yet) and return the Warp device name.

    The escape kernel is specialised per (scheme, potential, Poisson regime) and each variant
    lives in a module of its own (``module="unique"``). Warmed here: both schemes for the
    cubic and washboard potentials in float32 and float64 (the paper's cases), and the module
    of ``escape.kernels.escape_kernel`` (init, moments), and on the CPU the lanes kernel of the
    cubic. Other variants (the harmonic test potential, a Poisson mean per step of 10 or more)
    compile on first use.
    """
    import warp as wp

    from .kernels import escape_kernel as ek
    from .kernels.params import SCHEME_COUNT, SCHEME_EXACT
    from .kernels.potentials import KIND_CUBIC, KIND_WASHBOARD
    from .simulate import resolve_device

    dev = resolve_device(device)
    wp.load_module(ek, device=dev)
    from ._chunk import alone_batched, alone_kernel

    for scheme in (SCHEME_COUNT, SCHEME_EXACT):
        for kind in (KIND_CUBIC, KIND_WASHBOARD):  # the kernels a run alone launches here
            kern = alone_kernel(wp.float32, scheme, kind, batched=alone_batched(dev))
            wp.load_module(kern.module, device=dev)
    if dev == "cpu":
        from .simulate import CPU_LANES

        if CPU_LANES:
            wp.load_module(ek.escape_kernel(wp.float32, SCHEME_COUNT, KIND_CUBIC, 0, CPU_LANES).module,
                           device=dev)
    return dev


def gpu_devices(gpus=None, *, available: int | None = None) -> list[str]:
    """Warp device names of the GPUs to use, one worker each.

    Parameters
    ----------
    gpus : None, int or sequence of int
        ``None``: every visible CUDA device; an int ``n``: the first ``n``; a sequence: those
        ordinals (``CUDA_VISIBLE_DEVICES`` numbering).
    available : int, optional
        Number of visible CUDA devices (default: asked from Warp).

    Returns
    -------
    list of str
        ``["cuda:0", "cuda:1", ...]``.

    Raises
    ------
    ValueError
        No CUDA device, or a count or ordinal that is not available (the message names ``gpus``).
    """
    if available is None:
        import warp as wp

        wp.init()
        available = wp.get_cuda_device_count() if wp.is_cuda_available() else 0
    if isinstance(gpus, bool):
        raise ValueError(f"gpus must be a count or a list of device ordinals, got {gpus!r}")
    if gpus is None:
        ids = list(range(available))
    elif isinstance(gpus, int):
        if gpus < 1 or gpus > available:
            raise ValueError(f"gpus = {gpus}: {available} CUDA device(s) visible")
        ids = list(range(gpus))
    elif isinstance(gpus, Sequence) and not isinstance(gpus, str):
        ids = []
        for g in gpus:
            if isinstance(g, bool) or not isinstance(g, int) or not 0 <= g < available:
                raise ValueError(f"gpus: device ordinal {g!r} is not one of the {available} visible "
                                 f"CUDA device(s)")
            if g in ids:
                raise ValueError(f"gpus: device ordinal {g} given twice")
            ids.append(g)
    else:
        raise ValueError(f"gpus must be a count or a list of device ordinals, got {gpus!r}")
    if not ids:
        raise ValueError("gpus: no CUDA device visible (use the 'processes' or 'inline' executor)")
    return [f"cuda:{i}" for i in ids]


def _positive(name: str, value, default: int) -> int:
    if value is None:
        return default
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return value


def pinned_pool(devices: Sequence[str]) -> cf.ProcessPoolExecutor:
    """A spawned ``ProcessPoolExecutor`` of ``len(devices)`` workers, worker ``k`` pinned to
    ``devices[k]`` (``worker_device`` returns it there). The kernel cache is not warmed here."""
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    for d in devices:
        queue.put(str(d))
    return cf.ProcessPoolExecutor(max_workers=len(devices), mp_context=ctx, initializer=_init_worker,
                                  initargs=(queue, os.getpid()))


class DaskExecutor(cf.Executor):
    """``Client.get_executor()`` that also closes its client (and local cluster) on shutdown."""

    def __init__(self, client, cluster=None):
        self.client = client
        self.cluster = cluster
        self._inner = client.get_executor(pure=False)

    def submit(self, fn, /, *args, **kwargs):
        return self._inner.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False):
        try:
            self._inner.shutdown(wait=wait and not cancel_futures)
        finally:
            self.client.close()
            if self.cluster is not None:
                self.cluster.close()


def _dask(scheduler, workers, device: str) -> DaskExecutor:
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise ValueError("the dask executor needs dask.distributed: "
                         "pip install 'dask[distributed]'") from None
    if scheduler is not None:
        if not isinstance(scheduler, str) or not scheduler.strip():
            raise ValueError(f"scheduler must be an address like tcp://host:8786, got {scheduler!r}")
        try:
            client = Client(scheduler, timeout=30)
        except (OSError, TimeoutError) as exc:
            raise ValueError(f"scheduler {scheduler}: cannot connect: {' '.join(str(exc).split())}") from None
        # One worker after the other, so that workers sharing a cache do not compile at once.
        for addr in sorted(client.scheduler_info()["workers"]):
            client.run(_warm_here, device, workers=[addr])
        return DaskExecutor(client)
    n = _positive("workers", workers, max(1, (os.cpu_count() or 2) // 2))
    warm_kernel_cache("cpu" if device in ("auto", "cpu") else device)
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None)
    return DaskExecutor(Client(cluster), cluster)


def make_executor(kind: str | None = None, *, scheduler: str | None = None, gpus=None,
                  workers: int | None = None, device: str = "cpu"):
    """An executor for ``run_sweep(..., executor=...)``, or ``None`` for the in-process default.

    Parameters
    ----------
    kind : {"inline", "processes", "gpus", "dask"} or None
        See the module docstring. A ``scheduler`` without a kind means ``"dask"``.
    scheduler : str, optional
        Dask scheduler address (``tcp://host:8786``); without one ``"dask"`` starts a
        ``LocalCluster``.
    gpus : None, int or sequence of int
        ``"gpus"``: which CUDA devices (see ``gpu_devices``; default all visible).
    workers : int, optional
        ``"processes"``: worker processes (default: CPU cores); local ``"dask"``: workers
        (default: half the cores, at least 1). Each worker's simulation still uses a thread
        per available core.
    device : str
        ``"processes"`` and local ``"dask"``: the device whose kernels are warmed in the
        driver (the points run on ``run_sweep``'s ``device``). ``"gpus"`` warms one GPU of
        each architecture among those selected and runs each worker on its own GPU, whatever
        ``run_sweep``'s ``device``.

    Returns
    -------
    concurrent.futures.Executor or None
        Shut it down after use (``with make_executor(...) as ex: run_sweep(..., executor=ex)``).

    Raises
    ------
    ValueError
        Unknown kind, bad worker count, no GPU for ``"gpus"``, unreachable scheduler.
    """
    if kind is None and scheduler is not None:
        kind = "dask"
    if kind is None or kind == "inline":
        if workers is not None:
            raise ValueError("workers: only the processes and dask executors take a worker count")
        return None
    if kind not in EXECUTORS:
        raise ValueError(f"executor must be one of {EXECUTORS}, got {kind!r}")
    if scheduler is not None and kind != "dask":
        raise ValueError(f"scheduler: only the dask executor takes a scheduler address, not {kind!r}")
    if kind == "dask":
        return _dask(scheduler, workers, device)
    if kind == "processes":
        n = _positive("workers", workers, os.cpu_count() or 1)
        warm_kernel_cache("cpu" if device in ("auto", "cpu") else device)
        return _cpu_pool(n)
    devices = _check_gpu_workers(gpu_devices(gpus), workers)
    _warm_architectures(devices)
    return pinned_pool(devices)


def _warm_architectures(devices: Sequence[str]) -> None:
    """Warm the cache once per distinct GPU architecture among ``devices`` (the cached
    binaries are per architecture; identical GPUs share one)."""
    import warp as wp

    seen = set()
    for d in devices:
        arch = wp.get_device(d).arch
        if arch not in seen:
            seen.add(arch)
            warm_kernel_cache(d)


def _check_gpu_workers(devices: list[str], workers) -> list[str]:
    if workers is not None and _positive("workers", workers, 1) != len(devices):
        raise ValueError(f"workers = {workers}: the gpus executor runs one worker per GPU "
                         f"({len(devices)} selected)")
    return devices


def _cpu_pool(n: int) -> cf.ProcessPoolExecutor:
    ctx = mp.get_context("spawn")
    return cf.ProcessPoolExecutor(max_workers=n, mp_context=ctx, initializer=_init_worker,
                                  initargs=(None, os.getpid()))


def recover_shards(archive_path, shard_dir, ids: Sequence[str], *, done: Sequence[str] = (),
                   stale: Sequence[str] = ()) -> list[str]:
    """Merge the shards a killed driver left behind; return the point ids they completed.

    A shard exists only once its worker finished (``write_shard`` moves it into place last),
    so a shard ``<id>.h5`` of a point in ``ids`` is merged instead of being run again; a shard
    that does not read as a finished run is deleted (the point runs again), as are leftover
    ``.tmp`` files and shards of points already in ``done`` (merged before the crash).
    """
    from . import archive as ar

    merged: list[str] = []
    d = os.fspath(shard_dir)
    if not os.path.isdir(d):
        return merged
    want, done, stale = set(ids), set(done), set(stale)
    for name in sorted(os.listdir(d)):
        path = os.path.join(d, name)
        pid = name[:-3] if name.endswith(".h5") else None
        if name.endswith(".tmp") or pid in done:
            os.remove(path)
        elif pid in want:
            try:
                ar.merge_shard(archive_path, path, replace=pid in stale)
            except ar.ArchiveError:
                raise
            except (OSError, ValueError, KeyError):
                os.remove(path)
                continue
            merged.append(pid)
    return merged
