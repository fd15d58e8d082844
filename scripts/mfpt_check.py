#!/usr/bin/env python3
"""The exact escape times of a spec's points (``escape.mfpt``, the backward equation) against the
simulated ones, and the finite-barrier fit models on the exact ``T(theta)`` (issue 12).

    python scripts/mfpt_check.py SPEC --groups G1,G2 [--summaries S.json ...] [--max-s 13]
        [--n 24,32,48] [--json OUT.json]

For every point of the groups (``S/theta`` of the spec's grid up to ``--max-s``, both signs) it
solves the backward equation on three grids and extrapolates (``escape.mfpt.mfpt``); where a
summaries file has the point's run, it adds ``T_sim/T_exact - 1`` (the simulation's systematic
error at its ``dt`` and precision, plus its statistics). Then, per group and sign, the models of
``escape.fit`` fitted to the exact ``T`` on the windows ``S/theta <= 8`` and ``<= max-s``, and the
local slopes ``d log T / d(1/theta)`` of neighbouring points: with exact data the only error of
a model is its own, so this tells which model recovers the action (``S = DeltaU`` for the
Gaussian control, the WKB value otherwise, from ``--analysis``'s ``S_over_dU_all``).
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import math
import sys
import time

MODELS = ("line", "theta", "theta2", "log", "t0")
#: The windows of S/theta (low, high) the models are fitted on, by default.
WINDOWS = "3-8,4-8,5-8,3-13,4-12,4-13,6-13,8-13"


def _points(sweep, groups):
    return [p for p in sweep.points if any(fnmatch.fnmatchcase(p.group, g) for g in groups)]


def solve(spec, groups, summaries, n, max_s, log=print, *, min_s=None, sign=None) -> list[dict]:
    from escape.analysis import wkb_actions
    from escape.mfpt import mfpt
    from escape.problem import Problem
    from escape.sweep import load_spec

    sweep = load_spec(spec)
    runs = {}
    for path in summaries:
        runs.update(json.load(open(path))["runs"])
    rows, actions, solved = [], {}, {}
    for p in _points(sweep, groups):
        if sign is not None and p.problem.sign != sign:
            continue
        key = (p.group, p.problem.sign)
        if key not in actions:  # S does not depend on theta along a constrained scan
            th = wkb_actions(p.problem)
            actions[key] = (th["all"]["S"], th["3"]["S"])
        s_theta = actions[key][0] / p.problem.theta
        if (max_s is not None and s_theta > max_s * 1.02) or (min_s is not None and s_theta < min_s / 1.02):
            continue
        t0 = time.time()
        # without shot noise the sign does not enter: solve each problem once
        same = p.problem.replace(sign=1) if p.problem.rate == 0 else p.problem
        if same not in solved:
            solved[same] = mfpt(p.problem, n=n)
        m = solved[same]
        row = {"id": p.id, "group": p.group, "sign": "+" if p.problem.sign > 0 else "-",
               "theta": p.problem.theta, "delta_U": p.problem.delta_U, "S_wkb": actions[key][0],
               "S_wkb3": actions[key][1],
               "S_over_theta": s_theta, **m.to_dict(),
               "solve_s": time.time() - t0}
        r = runs.get(p.id)
        if r is not None and Problem.from_dict(r["problem"]) == p.problem:
            row.update(T_sim=r["mean_time"], T_sim_err=r["stderr"], events=r["events"],
                       sim_over_exact=r["mean_time"] / m.T - 1.0, sim_over_exact_err=r["stderr"] / m.T)
        log(f"{p.id:24s} S/theta {s_theta:6.2f}  T = {m.T:.6g} +- {m.T_err:.2g}"
            + (f"  sim/exact - 1 = {row['sim_over_exact']:+.4f} +- {row['sim_over_exact_err']:.4f}"
               if "T_sim" in row else "") + f"  ({row['solve_s']:.0f} s)")
        rows.append(row)
    return rows


# what analyse() reads of a row that solve() wrote
ROW_KEYS = frozenset(("group", "sign", "theta", "delta_U", "S_wkb", "S_wkb3", "T", "T_err"))


def parse_windows(text: str) -> list[tuple[float, float]]:
    """``"3-8,4-13"`` -> ``[(3, 8), (4, 13)]``."""
    out = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        try:
            w = (float(lo), float(hi))
        except ValueError:
            raise ValueError(f"--windows: {part!r} is not LOW-HIGH") from None
        if not (0 < w[0] < w[1]):
            raise ValueError(f"--windows: {part!r} needs 0 < LOW < HIGH")
        out.append(w)
    return out


def analyse(rows, windows=None) -> list[dict]:
    import numpy as np

    from escape.fit import fit_model, local_slopes

    out = []
    for key in sorted({(r["group"], r["sign"]) for r in rows}):
        pts = sorted((r for r in rows if (r["group"], r["sign"]) == key), key=lambda r: -r["theta"])
        dU, S = pts[0]["delta_U"], pts[0]["S_wkb"]
        th = np.array([r["theta"] for r in pts])
        T = np.array([r["T"] for r in pts])  # noqa: N806
        err = np.maximum([r["T_err"] for r in pts], 1e-6 * T)
        entry = {"group": key[0], "sign": key[1], "S_wkb_over_dU": S / dU,
                 "S_wkb3_over_S_wkb": pts[0]["S_wkb3"] / S, "fits": {}, "local": []}
        s_theta = S / th
        for lo, hi in windows or parse_windows(WINDOWS):
            sel = (s_theta >= lo / 1.001) & (s_theta <= hi * 1.001)
            name = f"{lo:g}-{hi:g}"
            for m in MODELS:
                try:
                    f = fit_model(th[sel], T[sel], err[sel], m, theta_unit=dU)
                except ValueError:
                    continue
                # S_err: the solver's T_err propagated (not scaled by chi2: the T errors are
                # extrapolation bounds, not samples)
                entry["fits"].setdefault(name, {})[m] = {"S_over_S_wkb": f.S / S,
                                                         "S_err_over_S_wkb": f.S_err / S,
                                                         "chi2": f.chi2, "dof": f.dof}
        if th.size >= 2:  # a one-point run (per-point drivers, combined later) has no slope
            ls = local_slopes(th, T, err)
            entry["local"] = [{"S_over_theta_mid": S * 0.5 * (1.0 / a + 1.0 / b),
                               "slope_over_S_wkb": slope / S, "slope_err_over_S_wkb": slope_err / S}
                              for a, b, slope, slope_err in zip(ls.theta_a, ls.theta_b, ls.slope,
                                                                ls.slope_err, strict=True)]
        sims = [r for r in pts if "T_sim" in r]
        if sims:
            w = np.array([1.0 / r["sim_over_exact_err"] ** 2 for r in sims])
            d = np.array([r["sim_over_exact"] for r in sims])
            entry["sim_over_exact_mean"] = float((w * d).sum() / w.sum())
            entry["sim_over_exact_mean_err"] = float(1.0 / math.sqrt(w.sum()))
            entry["sim_chi2"] = float((w * (d - entry["sim_over_exact_mean"]) ** 2).sum())
            entry["sim_points"] = len(sims)
        out.append(entry)
    return out


def _print(summary):
    for e in summary:
        print(f"\n{e['group']} {e['sign']}: S_wkb/DeltaU = {e['S_wkb_over_dU']:.5f}, "
              f"third-cumulant S_3/S_wkb = {e['S_wkb3_over_S_wkb']:.5f}")
        for w, fits in e["fits"].items():
            print(f"  S/theta {w:6s} " + "  ".join(
                f"{m} {f['S_over_S_wkb']:.5f} +- {f['S_err_over_S_wkb']:.5f}" for m, f in fits.items()))
        print("  local slopes/S_wkb: " + "  ".join(f"{q['S_over_theta_mid']:.1f}:{q['slope_over_S_wkb']:.5f}"
                                                   for q in e["local"]))
        if "sim_over_exact_mean" in e:
            print(f"  T_sim/T_exact - 1 = {e['sim_over_exact_mean']:+.4f} "
                  f"+- {e['sim_over_exact_mean_err']:.4f}"
                  f" (chi2 {e['sim_chi2']:.1f}/{e['sim_points'] - 1})")


def main(argv=None) -> int:
    from escape.mfpt import DEFAULT_N

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("spec")
    ap.add_argument("--groups", required=True, help="comma-separated group names or patterns")
    ap.add_argument("--summaries", nargs="*", default=[])
    ap.add_argument("--n", default=",".join(map(str, DEFAULT_N)),
                    help="points per thermal width of the three grids (default: escape.mfpt.DEFAULT_N)")
    ap.add_argument("--max-s", type=float, default=13.0, help="largest S/theta solved")
    ap.add_argument("--min-s", type=float, default=None, help="smallest S/theta solved")
    ap.add_argument("--sign", choices=["+", "-"], default=None, help="one sign only")
    ap.add_argument("--windows", default=WINDOWS, help="S/theta windows LOW-HIGH of the model fits")
    ap.add_argument("--json", default=None)
    ap.add_argument("--rows", default=None, help="read the solved points from this JSON instead of solving")
    a = ap.parse_args(argv)
    try:
        n = tuple(int(k) for k in a.n.split(","))
        windows = parse_windows(a.windows)
        if a.rows:
            rows = json.load(open(a.rows))["points"]
            bad = [i for i, r in enumerate(rows) if not ROW_KEYS <= r.keys()]
            if bad:
                raise ValueError(f"{a.rows}: point {bad[0]} is not a row of mfpt_check "
                                 f"(needs {', '.join(sorted(ROW_KEYS))})")
        else:
            rows = solve(a.spec, a.groups.split(","), a.summaries, n, a.max_s, min_s=a.min_s,
                         sign=None if a.sign is None else (1 if a.sign == "+" else -1))
    except (OSError, ValueError, KeyError) as exc:
        print(f"mfpt_check: {exc}", file=sys.stderr)
        return 1
    if not rows:
        print("mfpt_check: no points in the groups given", file=sys.stderr)
        return 1
    summary = analyse(rows, windows)
    _print(summary)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"spec": a.spec, "groups": a.groups, "n": list(n), "points": rows, "summary": summary},
                      fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
