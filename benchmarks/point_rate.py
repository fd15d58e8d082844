"""Particle-steps per second of the escape kernel on given points of a sweep spec.

    python benchmarks/point_rate.py SPEC ID[,ID...] [--device cpu] [--particles N]
        [--steps-per-launch S] [--launches L] [--out OUT.json]

Each point's problem (its law, shape, ``theta``, scheme and precision as the spec has them) runs
``L`` timed launches of ``N`` particles x ``S`` steps after one untimed launch (compilation,
start-up), with the point's seed; the rate is ``N S L`` over the timed launches' wall time
(escapes restart their particles, as in a run). For the regimes in which a law's rates per step
differ from ``benchmarks/throughput.py``'s one point (docs/laws.md, "Speed of the laws in these
runs"). Defaults: 2^23 particles x 2000 steps x 5 launches on CUDA, 2^14 x 4000 x 3 on the CPU.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("spec")
    ap.add_argument("ids", help="comma-separated point ids")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--particles", type=int, default=None)
    ap.add_argument("--steps-per-launch", type=int, default=None)
    ap.add_argument("--launches", type=int, default=None)
    ap.add_argument("--out", default=None, help="write JSON here")
    a = ap.parse_args(argv)
    from escape.simulate import EscapeSimulation, resolve_device
    from escape.sweep import load_spec

    device = resolve_device(a.device)
    cpu = device == "cpu"
    n = a.particles or (2**14 if cpu else 2**23)
    spl = a.steps_per_launch or (4000 if cpu else 2000)
    launches = a.launches or (3 if cpu else 5)
    if min(n, spl, launches) < 1:
        print("point_rate: --particles, --steps-per-launch and --launches must be >= 1", file=sys.stderr)
        return 2
    sweep = load_spec(a.spec)
    try:
        points = [sweep.point(pid) for pid in a.ids.split(",")]
    except (KeyError, ValueError) as e:
        print(f"point_rate: {a.spec}: no point {e}", file=sys.stderr)
        return 2
    out = {"spec": a.spec, "device": device, "particles": n, "steps_per_launch": spl, "launches": launches,
           "points": {}}
    for p in points:
        pr = p.problem
        sim = EscapeSimulation(pr, particles=n, device=device, seed=p.seed, steps_per_launch=spl)
        try:
            sim.step()
            sim.drain()
            t0 = time.perf_counter()
            escapes = 0
            for _ in range(launches):
                escapes += sim.step()
                sim.drain()
            wall = time.perf_counter() - t0
        finally:
            sim.close()
        rate = n * spl * launches / wall
        row = {"law": pr.law, "precision": pr.precision, "scheme": pr.scheme, "theta": pr.theta,
               "events_per_step": sim.params.rate * pr.dt, "kernel_ptrs": int(sim.params.ptrs),
               "particle_steps_per_s": rate, "escapes": escapes, "wall_s": wall}
        out["points"][p.id] = row
        print(f"{p.id}: {pr.law} {pr.scheme} {pr.precision}, events per step {row['events_per_step']:.3f}, "
              f"ptrs {row['kernel_ptrs']}: {rate:.3e} particle-steps/s", flush=True)
    if a.out:
        Path(a.out).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
