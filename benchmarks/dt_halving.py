"""Rerun points of a sweep spec at another time step (or scheme) and compare T with a run's summaries.

    python benchmarks/dt_halving.py SPEC SUMMARIES.json ID[,ID...] [--dt 0.025] [--scheme exact]
        [--events 5000] [--device cpu] [--out OUT.json]

Each point runs with its spec seed and ``dt`` (and ``scheme``) replaced; the JSON (and the printed lines) give
``T`` and its standard error at both time steps. Used for docs/results.md item 5 (1/I = 120,
s = -1: the steps in T(theta) do not come from the time grid).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace

from escape._json import write_json


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("spec")
    ap.add_argument("summaries", help="the spec's exported run summaries (analyze_summaries.py --export)")
    ap.add_argument("ids", help="comma-separated point ids")
    ap.add_argument("--dt", type=float, default=0.025)
    ap.add_argument("--scheme", default=None, help="count or exact (default: the spec's)")
    ap.add_argument("--events", type=int, default=5000)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    from escape.simulate import simulate
    from escape.sweep import load_spec

    sweep = load_spec(a.spec)
    ref = json.load(open(a.summaries))["runs"]
    out = {"spec": a.spec, "summaries": a.summaries, "dt": a.dt, "scheme": a.scheme, "events": a.events,
           "points": {}}
    for pid in a.ids.split(","):
        p = sweep.point(pid)
        t0 = time.perf_counter()
        prob = replace(p.problem, dt=a.dt, **({"scheme": a.scheme} if a.scheme else {}))
        r = simulate(prob, events=a.events, device=a.device, seed=p.seed, progress=False)
        g = ref[pid]
        row = {"dU_over_theta": p.problem.delta_U / p.problem.theta, "T": r.mean_time, "T_err": r.stderr,
               "events": r.events, "T_ref": g["mean_time"], "T_ref_err": g["stderr"], "dt_ref": p.problem.dt,
               "wall_s": time.perf_counter() - t0}
        out["points"][pid] = row
        print(f"{pid}: dU/theta {row['dU_over_theta']:.3f}"
              f"  T(dt={a.dt:g}) = {r.mean_time:.5g} +- {r.stderr:.2g}"
              f"  T(dt={p.problem.dt:g}) = {g['mean_time']:.5g} +- {g['stderr']:.2g}"
              f"  ratio - 1 = {r.mean_time / g['mean_time'] - 1:+.4f}", flush=True)
    write_json(a.out, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
