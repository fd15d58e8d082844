"""Particle-steps per second of the escape kernel, per scheme and precision (tiny benchmark).

    python benchmarks/cpu_throughput.py [--device cpu] [--particles N] [--steps S] [--chunks C]

Runs ``EscapeSimulation.step`` on the paper's default problem (shot share 0.6, I = 0.015,
``DeltaU/theta = 4``), after one warm-up launch (compilation, caches), and prints one line
per (scheme, precision) plus a JSON summary. ``--chunks 1`` measures one core; the default
uses every available core (CPU) through concurrent launches.
"""

from __future__ import annotations

import argparse
import json
import time

from escape import Cubic, Problem
from escape.simulate import EscapeSimulation, resolve_device


def measure(problem: Problem, *, device: str, particles: int, steps: int, chunks: int | None,
            repeats: int = 3) -> float:
    sim = EscapeSimulation(problem, particles=particles, device=device, seed=1, steps_per_launch=steps,
                           chunks=chunks)
    sim.step(min(steps, 200))  # warm-up
    best = 0.0
    for _ in range(repeats):
        t0 = time.perf_counter()
        sim.step()
        dt = time.perf_counter() - t0
        best = max(best, particles * steps / dt)
    sim.close()
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--particles", type=int, default=4096)
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--chunks", type=int, default=None)
    args = ap.parse_args(argv)
    dev = resolve_device(args.device)
    theta = Cubic().delta_U / 4.0
    out = {}
    for scheme in ("count", "exact"):
        for precision in ("float32", "float64"):
            p = Problem.from_groups(theta, 0.6, 0.015, scheme=scheme, precision=precision)
            rate = measure(p, device=dev, particles=args.particles, steps=args.steps, chunks=args.chunks)
            out[f"{scheme}/{precision}"] = rate
            print(f"{dev} {scheme:5s} {precision}: {rate:.3e} particle-steps/s", flush=True)
    print(json.dumps({"device": dev, "particles": args.particles, "chunks": args.chunks, **out}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
