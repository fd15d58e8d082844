"""The particle-steps and escapes a spec's points would take, from the mean escape times a
``benchmarks/sweep_rate.py`` run measured (its ``per_point`` rows), under a launch schedule.

    python benchmarks/sweep_work_model.py SWEEP_RATE.json SPEC [SPEC ...] [--max-steps N,...]

A point of ``N`` particles needs ``s = max(events T/N, min(min_time, 500 T))/dt`` steps a particle
(the escape target, or the start-up rule relaxed to 500 mean escape times: ``escape._stopping``),
``T/dt`` taken as the run's particle-steps per escape; it runs whole launches of
``L = min(max(2^34/N, 100), max_steps)`` steps (``escape.simulate._default_steps_per_launch`` on
CUDA), so ``ceil(s/L) L N`` particle-steps. Check the model on the spec that ran (its measured
particle-steps and escapes are printed beside), then apply it to another spec or schedule. A model
of the stopping rule's arithmetic only: the escape counts it predicts are means.
"""

from __future__ import annotations

import argparse
import json
import math
import sys


def model(rows: dict, spec, max_steps: int) -> dict:
    from escape.timescales import default_min_time

    steps = escapes = 0.0
    launches = 0
    for p in spec.points:
        r = rows[p.id]
        per_escape = r["particle_steps"] / max(r["escapes"], 1)
        n = p.particles
        ms = default_min_time(p.problem) / p.problem.dt
        need = max(p.events * per_escape / n, min(ms, 500.0 * per_escape))
        lsteps = min(max((1 << 34) // n, 100), max_steps)
        k = math.ceil(need / lsteps)
        steps += k * lsteps * n
        escapes += k * lsteps * n / per_escape
        launches = max(launches, k)
    return {"particle_steps": steps, "escapes": escapes, "most_launches": launches}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("report", help="benchmarks/sweep_rate.py JSON (per_point rows)")
    ap.add_argument("specs", nargs="+")
    ap.add_argument("--max-steps", default="100000,16384", help="comma-separated caps on steps per launch")
    a = ap.parse_args(argv)
    from escape.sweep import load_spec

    rep = json.loads(open(a.report).read())
    rows = rep["per_point"]
    print(f"{a.report}: measured {rep['particle_steps']:.3e} particle-steps, "
          f"{sum(r['escapes'] for r in rows.values()):.3e} escapes")
    for path in a.specs:
        spec = load_spec(path)
        missing = [p.id for p in spec.points if p.id not in rows]
        if missing:
            print(f"sweep_work_model: {path}: {len(missing)} points not in the report, e.g. {missing[0]}",
                  file=sys.stderr)
            return 2
        for cap in (int(v) for v in a.max_steps.split(",")):
            m = model(rows, spec, cap)
            print(f"{path}, at most {cap} steps a launch: {m['particle_steps']:.3e} particle-steps, "
                  f"{m['escapes']:.3e} escapes, at most {m['most_launches']} launches a point")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
