"""Particle-steps per second of the escape kernel on given points of a sweep spec.

    python benchmarks/point_rate.py SPEC ID[,ID...] [--device cpu] [--particles N]
        [--steps-per-launch S] [--launches L] [--compare-table] [--standard] [--out OUT.json]

Each point's problem (its law, shape, ``theta``, scheme and precision as the spec has them) runs
``L`` timed launches of ``N`` particles x ``S`` steps after one untimed launch (compilation,
start-up), with the point's seed; the rate is ``N S L`` over the timed launches' wall time
(escapes restart their particles, as in a run). For the regimes in which a law's rates per step
differ from ``benchmarks/throughput.py``'s one point (docs/laws.md, "Speed of the laws in these
runs"). Defaults: 2^23 particles x 2000 steps x 5 launches on CUDA, 2^14 x 4000 x 3 on the CPU.

``--compare-table``: a Poisson 'count' point also runs in the Poisson count's other regime, in the
same call on the same device: where the default is the wide table (``ptrs = 2``, from
``escape.laws.poisson.POISSON_TABLE_MIN_MU`` = 2 pulses per step), the table off: the rejection
sampler PTRS from ``POISSON_PTRS_MIN`` (10; ``ptrs = 1``, row ``ID@ptrs``), the integer thresholds
below (``ptrs = 0``, row ``ID@thresholds``); below 2 the wide table (row ``ID@table``,
``POISSON_TABLE_MIN_MU`` lowered) beside the default thresholds. ``--standard``: also the standard
benchmark's count float32 rate (``benchmarks/throughput.py``'s Fig. 2 point at 2^23 particles on
CUDA, ``sweep_rate.standard_rate``), key ``standard``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


@contextlib.contextmanager
def poisson_regime(variant: str):
    """The Poisson count regimes of a ``--compare-table`` row: ``""`` (the defaults), ``"ptrs"``
    (the wide table off), ``"thresholds"`` (the same, below 10 pulses per step) or ``"table"`` (the
    wide table from any mean per step)."""
    import escape.laws.poisson as law

    saved = law.POISSON_TABLE, law.POISSON_TABLE_MIN_MU
    if variant in ("ptrs", "thresholds"):
        law.POISSON_TABLE = False
    elif variant == "table":
        law.POISSON_TABLE, law.POISSON_TABLE_MIN_MU = True, 0.0
    try:
        yield
    finally:
        law.POISSON_TABLE, law.POISSON_TABLE_MIN_MU = saved


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("spec")
    ap.add_argument("ids", help="comma-separated point ids")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--particles", type=int, default=None)
    ap.add_argument("--steps-per-launch", type=int, default=None)
    ap.add_argument("--launches", type=int, default=None)
    ap.add_argument("--compare-table", action="store_true",
                    help="Poisson count points also in their other regime (PTRS or the table)")
    ap.add_argument("--standard", action="store_true",
                    help="also the standard benchmark's count float32 rate")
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
    from escape.kernels.params import POISSON_TABLE
    from escape.kernels.rng import POISSON_PTRS_MIN

    from escape.laws.poisson import poisson_regime as poisson_regime_of

    if a.standard:
        from sweep_rate import standard_rate

        out["standard"] = std = standard_rate(device)
        print(f"standard (throughput.py Fig. 2 point, count float32, {std['particles']} particles): "
              f"{std['particle_steps_per_s']:.3e} particle-steps/s", flush=True)
    runs = []
    for p in points:
        runs.append((p, ""))
        if a.compare_table and p.problem.law == "poisson" and p.problem.scheme == "count":
            mu = p.problem.rate * p.problem.dt
            if poisson_regime_of(mu) == POISSON_TABLE:
                runs.append((p, "ptrs" if mu >= float(POISSON_PTRS_MIN) else "thresholds"))
            else:
                runs.append((p, "table"))
    for p, variant in runs:
        pr = p.problem
        name = f"{p.id}@{variant}" if variant else p.id
        with poisson_regime(variant):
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
        out["points"][name] = row
        print(f"{name}: {pr.law} {pr.scheme} {pr.precision}, events per step {row['events_per_step']:.3f}, "
              f"ptrs {row['kernel_ptrs']}: {rate:.3e} particle-steps/s", flush=True)
    if a.out:
        Path(a.out).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
