"""Throughput of the escape kernel against the same scheme in NumPy and PyTorch.

At the paper's Fig. 2 parameters (``r = 0.3``, ``I = 0.015``, ``DeltaU/theta = 4``, cubic,
``alpha = 0.5``, default ``dt``) this measures particle-steps/s and escapes/s of
``EscapeSimulation.step`` (counter-based RNG and event recording on) for both shot-noise
schemes and both precisions, after a warm-up launch, over several repetitions (median and
min-max spread); then the ``count`` scheme written as a user would: vectorised NumPy on the
CPU and, where PyTorch is installed, elementwise PyTorch and ``torch.compile`` on the GPU.

    python benchmarks/throughput.py --device cuda --out throughput.json
    python benchmarks/throughput.py --device cpu
    python benchmarks/throughput.py --device cuda --laws poisson,bipoisson,exponential,binomial

``--laws`` instead runs each shot-noise law at the same groups (``r = 0.3``, ``I = 0.015``,
``DeltaU/theta = 4``; shapes ``--back-ratio``, ``--transmission``) side by side, for each
scheme and precision, and prints each law's throughput relative to the Poisson law's of the
same scheme and precision (measured in the same run).

Prints a table and writes JSON (``--out``).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(__file__))

from _common import add_launch_args, launch_shape  # noqa: E402
from baselines import numpy_run, torch_run  # noqa: E402

from escape import Problem  # noqa: E402
from escape._json import write_json  # noqa: E402
from escape.potential import Cubic  # noqa: E402


def fig2_problem(scheme: str = "count", precision: str = "float32", law: str = "poisson",
                 back_ratio: float = 0.5, transmission: float = 0.5) -> Problem:
    theta = Cubic().delta_U / 4.0
    shape = {"bipoisson": {"back_ratio": back_ratio}, "binomial": {"transmission": transmission}}.get(law, {})
    kw = {"law": law, **shape} if law != "poisson" else {}
    return Problem.from_groups(theta, 0.3, 0.015, sign=1, scheme=scheme, precision=precision, **kw)


def laws(args) -> int:
    """Each law at r = 0.3 side by side with the Poisson law, per scheme and precision."""
    import warp as wp

    dev, particles, steps = launch_shape(args)
    names = args.laws.split(",")
    if "poisson" not in names:
        names = ["poisson"] + names
    rows = []
    for scheme in args.schemes.split(","):
        for prec in args.precisions.split(","):
            base = None
            for law in names:
                prob = fig2_problem(scheme, prec, law, args.back_ratio, args.transmission)
                r = bench_warp(prob, dev, particles, steps, args.reps, args.chunks)
                base = r["steps_per_s"] if law == "poisson" else base
                r.update(law=law, scheme=scheme, precision=prec, relative_to_poisson=r["steps_per_s"] / base,
                         pulses_per_step=prob.noise.pulse_rate * prob.dt,
                         problem=prob.to_dict())
                rows.append(r)
    print(f"device: {device_description(dev)}   warp {wp.config.version}   particles {particles}   "
          f"steps/launch {steps}   max registers {_max_registers() or 'auto'}   "
          f"back_ratio {args.back_ratio}   transmission {args.transmission}")
    print(f"{'law':12s} {'scheme':6s} {'precision':9s} {'steps/s':>10s} {'min':>10s} {'max':>10s} "
          f"{'/poisson':>9s}")
    for r in rows:
        print(f"{r['law']:12s} {r['scheme']:6s} {r['precision']:9s} {r['steps_per_s']:10.3e} "
              f"{r['steps_per_s_min']:10.3e} {r['steps_per_s_max']:10.3e} {r['relative_to_poisson']:9.3f}")
    write_json(args.out, {"device": device_description(dev), "warp": wp.config.version,
                          "max_registers": _max_registers(), "laws": rows})
    return 0


def _stats(samples: list[dict]) -> dict:
    rates = [s["particle_steps"] / s["wall_s"] for s in samples]
    esc = [s["escapes"] / s["wall_s"] for s in samples]
    return {
        "steps_per_s": statistics.median(rates),
        "steps_per_s_min": min(rates),
        "steps_per_s_max": max(rates),
        "escapes_per_s": statistics.median(esc),
        "reps": len(samples),
        "samples": samples,
    }


def bench_warp(problem: Problem, device: str, particles: int, steps: int, reps: int,
               chunks: int | None = None, graph: bool = False) -> dict:
    import warp as wp

    from escape.simulate import EscapeSimulation, resolve_device

    dev = resolve_device(device)
    sim = EscapeSimulation(problem, particles=particles, device=dev, seed=1, steps_per_launch=steps,
                           chunks=chunks)
    try:
        sim.step()  # warm-up: module load, first launch
        sim.drain()
        samples = []
        for _ in range(reps):
            wp.synchronize_device(dev)
            t0 = time.perf_counter()
            got = sim.step()
            wp.synchronize_device(dev)
            wall = time.perf_counter() - t0
            sim.drain()
            samples.append({"wall_s": wall, "particle_steps": particles * steps, "escapes": got})
        out = _stats(samples)
        out["chunks"] = len(sim.chunks)
    finally:
        sim.close()
    out.update(device=dev, particles=particles, steps_per_launch=steps)
    return out


def _baseline_counts(option: str | None, warp_particles: int, second: int) -> list[int]:
    """Particle counts of the baselines: ``--baseline-particles`` (comma-separated) or Warp's own
    count and ``second``, largest first, without repeats."""
    if option:
        counts = [int(float(v)) for v in str(option).split(",") if v.strip()]
        if not counts or min(counts) < 1:
            raise SystemExit(f"throughput.py: --baseline-particles needs positive counts, got {option!r}")
    else:
        counts = [warp_particles, second]
    return sorted(set(counts), reverse=True)


def bench_numpy(problem: Problem, particles: int, steps: int, reps: int) -> dict:
    samples = [numpy_run(problem, particles, steps, seed=i) for i in range(reps)]
    out = _stats(samples)
    out.update(particles=particles, steps=steps)
    return out


def bench_torch(problem: Problem, particles: int, steps: int, reps: int, compile: bool) -> dict:
    samples = [torch_run(problem, particles, steps, seed=i, compile=compile) for i in range(reps)]
    out = _stats(samples)
    out.update(particles=particles, steps=steps, compile=compile)
    return out


def scaling(args) -> int:
    """Throughput of ``count``/float32 against particles (10^4..10^7) and steps per launch."""
    import numpy as np

    from escape.simulate import resolve_device

    dev = resolve_device(args.device)
    cuda = dev != "cpu"
    counts = [10**4, 10**5, 10**6, 10**7] if cuda else [10**3, 10**4, 10**5]
    steps = [100, 1000, 10000] if cuda else [100, 1000]
    rows = []
    for n in counts:
        for k in steps:
            if not cuda and n * k > 2e8:
                continue  # keep the CPU scan within a minute
            r = bench_warp(fig2_problem(), dev, n, k, max(2, args.reps // 2), args.chunks)
            rows.append({"particles": n, "steps_per_launch": k, "steps_per_s": r["steps_per_s"],
                         "steps_per_s_min": r["steps_per_s_min"], "steps_per_s_max": r["steps_per_s_max"]})
            print(f"particles {n:>9d}  steps/launch {k:>6d}  {r['steps_per_s']:.3e} steps/s")
    write_json(args.out, {"device": device_description(dev), "numpy": np.__version__,
                          "max_registers": _max_registers(), "scaling": rows})
    return 0


def _max_registers() -> int:
    from escape.kernels import escape_kernel as ek

    return ek.MAX_REGISTERS


def device_description(device: str) -> str:
    import warp as wp

    from escape.simulate import resolve_device

    d = wp.get_device(resolve_device(device))
    if d.is_cuda:
        return f"{d.name} ({d.alias})"
    return f"cpu: {platform.processor() or platform.machine()}, {os.cpu_count()} logical cores"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_launch_args(ap)
    ap.add_argument("--chunks", type=int, default=None, help="CPU threads (default: cores)")
    ap.add_argument("--schemes", default="count,exact")
    ap.add_argument("--precisions", default="float32,float64")
    ap.add_argument("--skip-baselines", action="store_true")
    ap.add_argument("--baseline-particles", default=None,
                    help="comma-separated particle counts of the baselines (default: Warp's count and "
                         "2^20 on CUDA, 2^16 for NumPy on the CPU)")
    ap.add_argument("--baseline-steps", type=int, default=200)
    ap.add_argument("--out", default=None, help="write JSON here")
    ap.add_argument("--scaling", action="store_true",
                    help="instead: count/float32 throughput against particle count and steps per launch")
    ap.add_argument("--laws", default=None,
                    help="instead: these shot-noise laws (comma-separated) side by side with poisson")
    ap.add_argument("--back-ratio", type=float, default=0.5, help="bipoisson shape q (with --laws)")
    ap.add_argument("--transmission", type=float, default=0.5, help="binomial shape tau (with --laws)")
    args = ap.parse_args(argv)
    if args.scaling:
        return scaling(args)
    if args.laws:
        return laws(args)

    import numpy as np
    import warp as wp

    dev, particles, steps = launch_shape(args)
    cuda = dev != "cpu"
    report = {
        "device": device_description(dev),
        "warp": wp.config.version,
        "numpy": np.__version__,
        "python": platform.python_version(),
        "problem": fig2_problem().to_dict(),
        "max_registers": _max_registers(),
        "warp_runs": [],
        "baselines": [],
        "command": " ".join([os.path.basename(sys.argv[0])] + (argv if argv is not None else sys.argv[1:])),
    }
    rows = []
    for scheme in args.schemes.split(","):
        for prec in args.precisions.split(","):
            r = bench_warp(fig2_problem(scheme, prec), dev, particles, steps, args.reps, args.chunks)
            r.update(scheme=scheme, precision=prec)
            report["warp_runs"].append(r)
            rows.append((f"warp {scheme} {prec}", r))
    if not args.skip_baselines:
        # Like with like: every baseline at Warp's own particle count, and at 2^20 (CUDA) or
        # 2^16 (NumPy) as a second row; NumPy, a CPU baseline, at most 2^20 particles.
        counts = _baseline_counts(args.baseline_particles, particles, 1 << 20 if cuda else 1 << 16)
        for npp in sorted({min(n, 1 << 20) for n in counts}, reverse=True):
            r = bench_numpy(fig2_problem(), npp, args.baseline_steps, 3)
            r.update(name=f"numpy count float32 (cpu) n={npp}")
            report["baselines"].append(r)
            rows.append((r["name"], r))
        try:
            import torch
        except ImportError:
            torch = None
        if torch is not None and torch.cuda.is_available() and cuda:
            report["torch"] = torch.__version__
            for bp in counts:
                for comp in (False, True):
                    r = bench_torch(fig2_problem(), bp, args.baseline_steps, 3, comp)
                    r.update(name=f"torch{' compile' if comp else ''} count float32 (cuda) n={bp}")
                    report["baselines"].append(r)
                    rows.append((r["name"], r))
    print(f"device: {report['device']}   warp {report['warp']}   particles {particles}   "
          f"steps/launch {steps}   max registers {report['max_registers'] or 'auto'}")
    print(f"{'variant':34s} {'steps/s (median)':>17s} {'min':>10s} {'max':>10s} {'escapes/s':>10s}")
    for name, r in rows:
        print(f"{name:34s} {r['steps_per_s']:17.3e} {r['steps_per_s_min']:10.3e} "
              f"{r['steps_per_s_max']:10.3e} {r['escapes_per_s']:10.3e}")
    write_json(args.out, report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
