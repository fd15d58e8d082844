"""Throughput of the switching mode's kernel (a bias ramp) against the fixed-bias kernel, same run.

    python benchmarks/ramp_throughput.py --device cpu
    python benchmarks/ramp_throughput.py --device cuda --out ramp_throughput.json

For each case (scheme x precision x law) the same washboard problem (tilt 0.9, ``alpha = 1``,
``DeltaU/theta = 8``: few escapes in the timed launches, so both kernels advance every particle
every step) runs on ``EscapeSimulation`` twice, fixed bias (the renewal kernel) and ramped
(``ramp = 1e-7``: the ramp kernel, the tilt moving by ~1e-4 over the benchmark), in alternating
launches after a warm-up of each (``--reps`` timed launches each). It prints the median
particle-steps/s of both and their ratio (the target: ramp >= 0.8 fixed).

``--experiment`` also times a whole switching run (``escape.switching.switching``, a ramp from
tilt 0.85 at ``ds/dt = 3e-4`` under Gaussian noise ``D = 0.05``: tests/junction/test_switching.py's FD
problem) and reports its particle-steps (the steps of particles not yet switched) per wall
second against the fixed-bias kernel's: on a GPU the threads of switched particles idle until
their warp's launch ends, which this ratio includes.

Prints a table and writes JSON (``--out``).
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time

from _common import add_launch_args, launch_shape

from escape import Problem
from escape._json import write_json
from escape.potential import Washboard

TILT = 0.9


def case_problem(scheme: str, precision: str, law: str) -> Problem:
    pot = Washboard(TILT)
    theta = pot.delta_U / 8.0
    if law == "gaussian":
        return Problem(potential=pot, alpha=1.0, D=theta, scheme=scheme, precision=precision)
    shape = {"bipoisson": {"back_ratio": 0.5}, "binomial": {"transmission": 0.5}}.get(law, {})
    # shot share 0.3 at kappa_1 = 0.015 (Fig. 2's groups), on the washboard
    return Problem.from_groups(theta, 0.3, 0.015, law=law, potential=pot, alpha=1.0, scheme=scheme,
                               precision=precision, **shape)


def bench_pair(problem: Problem, device: str, particles: int, steps: int, reps: int) -> dict:
    import warp as wp

    from escape.simulate import EscapeSimulation

    sims = {name: EscapeSimulation(problem, particles=particles, device=device, seed=1,
                                   steps_per_launch=steps, ramp=ramp)
            for name, ramp in (("fixed", None), ("ramp", 1e-7))}
    out = {}
    try:
        for sim in sims.values():
            sim.step()  # warm-up: module load, first launch
            sim.drain()
        samples = {name: [] for name in sims}
        for _ in range(reps):
            for name, sim in sims.items():
                wp.synchronize_device(device)
                t0 = time.perf_counter()
                sim.step()
                wp.synchronize_device(device)
                samples[name].append(particles * steps / (time.perf_counter() - t0))
                sim.drain()
        for name, v in samples.items():
            out[name] = {"steps_per_s": statistics.median(v), "min": min(v), "max": max(v), "samples": v}
        # the ramp kernel stops switched particles: the share still running after the timed launches
        st = sims["ramp"].state()
        out["ramp_running"] = float((st["x"] < sims["ramp"].params.x_exit).mean())
    finally:
        for sim in sims.values():
            sim.close()
    out["ratio"] = out["ramp"]["steps_per_s"] / out["fixed"]["steps_per_s"]
    return out


def experiment(device: str, particles: int, fixed_rate: float) -> dict:
    """Time a whole switching run (module docstring) and print its line; its numbers as a dict."""
    from escape import switching as sw

    prob = Problem(potential=Washboard(0.85), alpha=1.0, D=0.05, dt=0.05)
    sw.switching(prob, rate=3e-4, tilt_end=1.05, particles=min(particles, 1024), device=device)  # warm-up
    res = sw.switching(prob, rate=3e-4, tilt_end=1.05, particles=particles, device=device, seed=3)
    rate = res.particle_steps / res.wall_s
    print(f"switching run: {res.particle_steps:.3e} particle-steps in {res.wall_s:.2f} s = "
          f"{rate:.3e}/s, {rate / fixed_rate:.3f} of the fixed-bias kernel's")
    return {"particles": particles, "particle_steps": res.particle_steps, "wall_s": res.wall_s,
            "steps_per_s": rate, "ratio_to_fixed": rate / fixed_rate, "censored": res.censored,
            "mean_tilt": float(res.tilts.mean()), "steps_run": res.info["steps_run"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_launch_args(ap)
    ap.add_argument("--schemes", default="count,exact")
    ap.add_argument("--precisions", default="float32,float64")
    ap.add_argument("--laws", default="gaussian,poisson",
                    help="comma list: gaussian, poisson, bipoisson, exponential, binomial")
    ap.add_argument("--experiment", action="store_true", help="also time a whole switching run")
    ap.add_argument("--out", default=None, help="write JSON here")
    args = ap.parse_args(argv)

    import warp as wp

    dev, particles, steps = launch_shape(args)
    rows = []
    print(f"{'case':34s} {'fixed steps/s':>14s} {'ramp steps/s':>14s} {'ratio':>6s}")
    for law in args.laws.split(","):
        for scheme in args.schemes.split(","):
            for precision in args.precisions.split(","):
                prob = case_problem(scheme, precision, law)
                r = bench_pair(prob, dev, particles, steps, args.reps)
                name = f"{law}-{scheme}-{precision}"
                rows.append({"case": name, **r})
                print(f"{name:34s} {r['fixed']['steps_per_s']:14.3e} {r['ramp']['steps_per_s']:14.3e} "
                      f"{r['ratio']:6.3f}", flush=True)
    out = {"device": dev, "device_name": wp.get_device(dev).name, "platform": platform.platform(),
           "particles": particles, "steps_per_launch": steps, "reps": args.reps, "cases": rows}
    if args.experiment:
        base = next((r for r in rows if r["case"] == "gaussian-count-float32"), None)
        if base is None:
            base = bench_pair(case_problem("count", "float32", "gaussian"), dev, particles, steps, args.reps)
        out["experiment"] = experiment(dev, particles, base["fixed"]["steps_per_s"])
    write_json(args.out, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
