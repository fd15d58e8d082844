"""The chunks of a run's datasets, filtered in this process where that is faster than HDF5.

A run's ``escape_time`` and ``event`` datasets are stored with HDF5's shuffle and deflate (gzip)
filters at ``GZIP_LEVEL`` (``_layout``). HDF5 runs its filters inside the write call, one chunk
after the other; the deflate of the escape times is most of an archive write, and the batch
engine's writer thread (``escape.sweep._batch``) does every point's write in turn. Two of the
writes are done here instead, chunk by chunk with ``write_direct_chunk`` and a filter mask of 0
(every filter applied):

- ``event`` is ``0 .. n-1``: its full chunks are the same in every run, so each is filtered once
  per process and kept (``index_chunk``);
- ``escape_time`` on a host of four or more cores: each chunk is shuffled (numpy) and deflated
  (``zlib``, which releases the GIL) on a thread pool (``write_parallel``): the archive's writer
  took 0.079 s against 0.516 s for 2*10^6 escapes on the 16-core Xeon of a GPU machine
  (``benchmarks/archive_write.py``, 2026-12-24). With fewer cores the pool gains nothing (one
  2-core AMD EPYC: 0.708 s against 0.701 s), and HDF5's own pipeline writes them.

Either way the file is the one HDF5's pipeline writes: the same dataset creation properties, each
chunk the same shuffle of the full chunk (a partial last chunk zero-padded, as HDF5 pads it with
the fill value 0) deflated at the same level in zlib's format; tests/analysis/test_archive_chunks.py
compares the stored chunks byte for byte with HDF5's and reads them back through its pipeline.
"""

from __future__ import annotations

import os
import threading
import zlib
from concurrent.futures import ThreadPoolExecutor
from functools import lru_cache

import numpy as np

_POOL: ThreadPoolExecutor | None = None
_POOL_LOCK = threading.Lock()
#: Cores from which ``escape_time`` is deflated on the thread pool, not by HDF5.
PARALLEL_FROM_CORES = 4


def cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _forget_pool() -> None:
    """In a forked child: the parent's pool threads do not exist there, so make a new pool."""
    global _POOL, _POOL_LOCK
    _POOL, _POOL_LOCK = None, threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool)


def _pool() -> ThreadPoolExecutor:
    global _POOL
    with _POOL_LOCK:
        if _POOL is None:
            _POOL = ThreadPoolExecutor(max_workers=max(1, min(8, cores() - 1)),
                                       thread_name_prefix="escape-deflate")
        return _POOL


def filtered_chunk(values: np.ndarray, chunk: int, level: int) -> bytes:
    """One chunk as HDF5's shuffle then deflate filters store it: ``values`` (at most ``chunk``
    elements, zero-padded to ``chunk``) split into byte planes, then zlib at ``level``."""
    size = values.dtype.itemsize
    buf = np.zeros(chunk, dtype=values.dtype)
    buf[:values.size] = values
    # tobytes of the transposed view is C order: the byte planes one after the other
    return zlib.compress(buf.view(np.uint8).reshape(chunk, size).T.tobytes(), level)


@lru_cache(maxsize=4096)
def index_chunk(k: int, chunk: int, level: int) -> bytes:
    """Full chunk ``k`` of the ``event`` dataset (``k * chunk .. (k + 1) * chunk - 1``, int64),
    filtered; the same in every run (4096 kept: runs of up to 5*10^8 escapes at 2^17 a chunk)."""
    return filtered_chunk(np.arange(k * chunk, (k + 1) * chunk, dtype=np.int64), chunk, level)


def put_chunk(ds, start: int, blob: bytes) -> None:
    """Store the filtered chunk ``blob`` at element ``start`` of ``ds`` (every filter applied)."""
    ds.id.write_direct_chunk((start,), blob, 0)


def write_index(ds, n: int, chunk: int, level: int) -> None:
    """``ds[:] = arange(n)`` (int64, chunks of ``chunk``, shuffle + deflate ``level``)."""
    for k in range(n // chunk):
        put_chunk(ds, k * chunk, index_chunk(k, chunk, level))
    if n % chunk:
        k = n // chunk
        tail = np.arange(k * chunk, n, dtype=np.int64)
        put_chunk(ds, k * chunk, filtered_chunk(tail, chunk, level))


def write_parallel(ds, values: np.ndarray, chunk: int, level: int) -> None:
    """``ds[:] = values`` (1-D, chunks of ``chunk``, shuffle + deflate ``level``), the chunks
    filtered on the thread pool, in order, each written as soon as it and those before it are."""
    values = np.ascontiguousarray(values)
    starts = range(0, int(values.size), chunk)
    blobs = _pool().map(lambda i: filtered_chunk(values[i:i + chunk], chunk, level), starts)
    for i, blob in zip(starts, blobs, strict=True):
        put_chunk(ds, i, blob)


def write_values(ds, values: np.ndarray, chunk: int, level: int) -> None:
    """``ds[:] = values``: on the thread pool from ``PARALLEL_FROM_CORES`` cores and more than
    one chunk, else through HDF5's pipeline (one write call per chunk)."""
    n = int(values.size)
    if n > chunk and cores() >= PARALLEL_FROM_CORES:
        write_parallel(ds, values, chunk, level)
        return
    for i in range(0, n, chunk):
        ds[i:i + chunk] = values[i:i + chunk]
