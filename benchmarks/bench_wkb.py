"""Benchmark of escape.wkb: one action (target < 1 s on one core) and a 100-point sweep
with continuation (target < 30 s).

    python benchmarks/bench_wkb.py [--out FILE.json] [--repeat 3]

The single action is the paper's Fig. 2 point (theta = 0.00042, r = 0.3, I = 0.015, s = -1,
all cumulants) from a cold start; the sweep is the Fig. 3 scan, shot share r = 0..1 on
100 points (lambda/theta = 20), s = -1, started from the Gaussian orbit.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import numpy as np

from escape import wkb


def bench_single(repeat: int) -> dict:
    p = wkb.WKBParams.from_groups(0.00042, 0.3, 0.015, sign=-1)
    times, res = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = wkb.action(p)
        times.append(time.perf_counter() - t0)
    return {"best_s": min(times), "median_s": float(np.median(times)), "S_over_dU": res.S_over_dU,
            "method": res.method, "nodes": res.info.get("nodes")}


def bench_sweep() -> dict:
    rs = np.linspace(0.0, 1.0, 100)
    ps = [wkb.WKBParams.from_groups(0.00042, r, r * 0.05 if r > 0 else None, sign=-1) for r in rs]
    t0 = time.perf_counter()
    out = wkb.action_scan(ps)
    dt = time.perf_counter() - t0
    return {"points": len(ps), "total_s": dt, "per_point_s": dt / len(ps),
            "all_exist": all(r.exists for r in out), "S_over_dU_last": out[-1].S_over_dU}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="write the results as JSON")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    single = bench_single(args.repeat)
    print(f"single action: best {single['best_s']:.3f} s, median {single['median_s']:.3f} s "
          f"(S/dU = {single['S_over_dU']:.8f}, {single['method']}, {single['nodes']} nodes)")
    sweep = bench_sweep()
    print(f"100-point sweep: {sweep['total_s']:.2f} s ({sweep['per_point_s'] * 1e3:.1f} ms/point, "
          f"all exist: {sweep['all_exist']})")
    if args.out:
        meta = {"python": sys.version.split()[0], "numpy": np.__version__,
                "machine": platform.machine(), "cpus": os.cpu_count()}
        with open(args.out, "w") as fh:
            json.dump({"single": single, "sweep": sweep, "meta": meta}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
