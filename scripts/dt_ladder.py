#!/usr/bin/env python3
"""Time-step and precision systematics from the runs of scripts/precision_dt.toml (issue 12, item 3).

    python scripts/dt_ladder.py SUMMARIES.json [--json OUT.json]

For each r, sign and exponent ``S/theta`` (4 and 10) the spec has one point per (dt, precision):
dt = 0.05, 0.025, 0.0125 in float32 and 0.05 in float64. Prints ``T`` at each, the weighted
straight line ``T(dt) = T0 (1 + c dt)`` through the three float32 points (the Heun step with
shot noise is first order in the weak sense; docs/dt_study.md), the bias of the default
``dt = 0.05`` against ``T0`` with its error, and float64 / float32 - 1 at ``dt = 0.05``. The
summaries are those of ``scripts/analyze_summaries.py --export``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

from escape._json import write_json

ROOT = Path(__file__).resolve().parents[1]


def ladder(spec_path, summaries_path) -> list[dict]:
    from escape.sweep import load_spec

    sweep = load_spec(spec_path)
    runs = json.load(open(summaries_path))["runs"]
    rows: dict = {}
    for p in sweep.points:
        if p.id not in runs:
            continue
        r = runs[p.id]
        meta = sweep.groups[p.group].meta
        S = meta["S_grid_plus" if p.problem.sign > 0 else "S_grid_minus"]
        key = (round(p.problem.ratio, 6), p.problem.sign, round(S / p.problem.theta, 3))
        rows.setdefault(key, {})[(p.problem.dt, p.problem.precision)] = (r["mean_time"], r["stderr"],
                                                                          r["events"])
    out = []
    for (ratio, sign, expo), d in sorted(rows.items()):
        f32 = sorted((dt, *v) for (dt, prec), v in d.items() if prec == "float32")
        row = {"ratio": ratio, "sign": "+" if sign > 0 else "-", "S_over_theta": expo,
               "T": {f"{dt:g}/{prec}": {"T": v[0], "T_err": v[1], "events": v[2]}
                     for (dt, prec), v in d.items()}}
        if len(f32) >= 2:
            dts = np.array([x[0] for x in f32])
            T = np.array([x[1] for x in f32])  # noqa: N806
            e = np.array([x[2] for x in f32])
            A = np.column_stack([np.ones_like(dts), dts]) / e[:, None]  # noqa: N806
            coef, *_ = np.linalg.lstsq(A, T / e, rcond=None)
            cov = np.linalg.inv(A.T @ A)
            t0, slope = coef
            resid = (T - (t0 + slope * dts)) / e
            b = slope * 0.05 / t0  # bias of dt = 0.05 relative to T0 (first order)
            # error of b = 0.05 slope / t0 by first-order propagation
            g = np.array([-0.05 * slope / t0**2, 0.05 / t0])
            row.update(T0=float(t0), T0_err=float(math.sqrt(cov[0, 0])), bias_dt005=float(b),
                       bias_dt005_err=float(math.sqrt(g @ cov @ g)), chi2=float(resid @ resid),
                       dof=int(len(dts) - 2))
        if (0.05, "float32") in d and (0.05, "float64") in d:
            (a, ea, _), (c, ec, _) = d[(0.05, "float32")], d[(0.05, "float64")]
            row["f64_over_f32_minus_1"] = c / a - 1.0
            row["f64_over_f32_err"] = (c / a) * math.hypot(ea / a, ec / c)
        out.append(row)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("summaries")
    ap.add_argument("--spec", default=os.path.relpath(ROOT / "scripts" / "precision_dt.toml"))
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    try:
        rows = ladder(a.spec, a.summaries)
    except (OSError, ValueError, KeyError) as exc:
        print(f"dt_ladder: error: {exc}", file=sys.stderr)
        return 2
    print(f"{'r':>4} {'s':>2} {'S/th':>5}  {'T(0.05)':>10} {'T(0.025)':>10} {'T(0.0125)':>10} "
          f"{'T0':>10}  {'bias(0.05)':>16} {'chi2/dof':>8}  {'f64/f32-1':>16}")
    for r in rows:
        t = r["T"]

        def g(k, t=t):
            return f"{t[k]['T']:10.5g}" if k in t else f"{'-':>10}"

        bias = (f"{100 * r['bias_dt005']:+6.2f}+-{100 * r['bias_dt005_err']:.2f}%" if "bias_dt005" in r
                else "-")
        f64 = (f"{100 * r['f64_over_f32_minus_1']:+6.2f}+-{100 * r['f64_over_f32_err']:.2f}%"
               if "f64_over_f32_minus_1" in r else "-")
        print(f"{r['ratio']:4.1f} {r['sign']:>2} {r['S_over_theta']:5.1f}  {g('0.05/float32')} "
              f"{g('0.025/float32')} {g('0.0125/float32')} {r.get('T0', float('nan')):10.5g}  {bias:>16} "
              f"{r.get('chi2', float('nan')):5.2f}/{r.get('dof', 0)}  {f64:>16}")
    write_json(a.json, {"spec": a.spec, "summaries": a.summaries, "rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
