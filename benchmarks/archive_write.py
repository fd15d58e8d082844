"""Wall time of writing one run's escape times to an archive, by HDF5 filter.

    python benchmarks/archive_write.py [--escapes N] [--out OUT.json]

Writes one run's two datasets as ``escape.archive`` lays them out (``escape_time`` float64 and
its ``event`` index int64, chunks of ``escape.archive._layout.CHUNK``) with the archive's filter
(gzip 4 with shuffle) and the alternatives (gzip 1, lzf, none), into a temporary file each, and
prints the seconds and the file size; then the archive's own writer (``_layout._write_group``),
with the escape times through HDF5's pipeline and on ``_chunks``' thread pool (best of three).
The times are exponential (mean 650) and rounded to the
step ``dt = 0.05``, as a run's are. For issue 30: archive writes took 8.7 s of a 24.7 s batched
GPU sweep (docs/sweeps.md).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

from escape._json import write_json

FILTERS = {
    "gzip4+shuffle (the archive's)": {"compression": "gzip", "compression_opts": 4, "shuffle": True},
    "gzip1+shuffle": {"compression": "gzip", "compression_opts": 1, "shuffle": True},
    "lzf+shuffle": {"compression": "lzf", "shuffle": True},
    "none": {},
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--escapes", type=int, default=2_000_000)
    ap.add_argument("--out", default=None, help="also write the rows as JSON here")
    a = ap.parse_args(argv)
    if a.escapes < 1:
        print("archive_write: error: --escapes must be >= 1", file=sys.stderr)
        return 2
    import h5py
    import numpy as np

    from escape.archive._layout import CHUNK

    rng = np.random.default_rng(1)
    n = a.escapes
    times = np.round(rng.exponential(650.0, n) / 0.05) * 0.05
    event = np.arange(n, dtype=np.int64)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, kw in FILTERS.items():
            path = os.path.join(tmp, "w.h5")
            t0 = time.perf_counter()
            with h5py.File(path, "w") as h:
                ds = h.create_dataset("escape_time", shape=(n,), dtype=np.float64, maxshape=(None,),
                                      chunks=(CHUNK,), **kw)
                for i in range(0, n, CHUNK):
                    ds[i:i + CHUNK] = times[i:i + CHUNK]
                h.create_dataset("event", data=event, maxshape=(None,), chunks=(CHUNK,), **kw)
            dt = time.perf_counter() - t0
            rows.append({"filter": name, "escapes": n, "write_s": dt, "size_MB": os.path.getsize(path) / 1e6,
                         "raw_MB": 16 * n / 1e6})
            os.remove(path)
        # the archive's own writer (escape.archive._layout._write_group, gzip 4 + shuffle): the
        # event index from kept chunks, the times on a thread pool from 4 cores (_chunks), each
        # the best of three into a new file; the first call also fills the kept chunks
        from escape.archive import _chunks, _layout

        for label, par in (("archive writer (HDF5 pipeline for the times)", False),
                           ("archive writer (times on the thread pool)", True)):
            saved = _chunks.PARALLEL_FROM_CORES
            _chunks.PARALLEL_FROM_CORES = 1 if par else 10**9
            best = float("inf")
            try:
                for rep in range(3):
                    path = os.path.join(tmp, f"a{rep}.h5")
                    t0 = time.perf_counter()
                    with h5py.File(path, "w") as h:
                        _layout._write_group(h, "run", {}, {}, times)
                    best = min(best, time.perf_counter() - t0)
                    size = os.path.getsize(path) / 1e6
                    os.remove(path)
            finally:
                _chunks.PARALLEL_FROM_CORES = saved
            rows.append({"filter": label, "escapes": n, "write_s": best, "size_MB": size,
                         "raw_MB": 16 * n / 1e6, "cores": _chunks.cores()})
    for r in rows:
        print(f"{r['filter']:46s} {r['write_s']:7.3f} s  {r['size_MB']:7.1f} MB of {r['raw_MB']:.0f}")
    write_json(a.out, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
