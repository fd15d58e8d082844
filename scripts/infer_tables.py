"""The tables of docs/inference.md: expected (Asimov) intervals, systematics and model
discrimination of ``escape.infer`` at a given number of escapes.

Asimov data: every point's observed time is exactly ``n T`` of the model, so the profile
likelihood's interval is the median interval of repeated experiments, and a likelihood ratio
is its expected value. Setup: ``DeltaU/theta = 4, 5, 6``, both signs, ``N`` escapes per point,
cubic potential, ``alpha = 0.5``; tables from docs/data/infer_tables.json where they are there.

    python scripts/infer_tables.py            # ~1-3 minutes (new WKB tables for the last table)
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from escape.infer import Inference, Point, TableCache, infer
from escape.potential import Cubic

DU = Cubic().delta_U
X = (4.0, 5.0, 6.0)
CACHE = TableCache("docs/data/infer_tables.json")


def points(law, n, ratio=0.6, current=0.05, x=X):
    return [Point(s, DU / k, ratio, current, n, 1.0, law=law) for k in x for s in (1, -1)]


def asimov(inf, model, x, nu, S_factor=1.0, eps=0.0):  # noqa: N803
    """Points with ``t = n T`` (``S`` times ``S_factor``, ``log Z_s`` shifted by ``s eps/2``)."""
    u, phi = inf._split(model, x)
    S = inf.actions(model, phi) * S_factor
    logT = inf.b + S / (math.exp(u) * inf.theta) + inf.A @ np.asarray(nu, float) + inf.sign * eps / 2
    return [dataclasses.replace(p, total_time=p.escapes * math.exp(v)) for p, v in zip(inf.points, logT,
                                                                                     strict=True)]


def half(e):
    return (e["hi"] - e["lo"]) / 2


def table_widths():
    print("| N per point | F3 (Z+ = Z-) | F3 (prior 0.01 on log Z+/Z-) | F3 (prior 0.03) | F3 (per-sign Z) |"
          " theta_scale (WKB err 0) | theta_scale (WKB err 1%) |")
    print("|---|---|---|---|---|---|---|")
    for n in (1000, 10000, 100000, 1000000):
        inf0 = Inference(points("poisson", n), cache=CACHE)
        pts = asimov(inf0, "all", [0.0, 1.0], [3.6])
        row = []
        for kw in ({}, {"z_asym_err": 0.01}, {"z_asym_err": 0.03}, {"prefactor": "per-sign"}):
            r = infer(pts, tables=inf0.tables, models=("all",), **kw)
            row.append(f"{half(r['estimates']['F3']):.3g}")
        for w in (0.0, 0.01):
            r = infer(pts, tables=inf0.tables, models=("all",), wkb_err=w)
            row.append(f"{half(r['estimates']['theta_scale']):.3g}")
        print(f"| {n:,} | " + " | ".join(row) + " |")


def table_systematics():
    n = 100000
    inf0 = Inference(points("poisson", n), cache=CACHE)
    print("| data made with | fitted F3 | fitted theta_scale |")
    print("|---|---|---|")
    for label, kw in (("the model (F3 = 1, theta_scale = 1)", {}), ("log(Z+/Z-) = +0.03", {"eps": 0.03}),
                      ("log(Z+/Z-) = -0.03", {"eps": -0.03}), ("S 1% low (both signs)", {"S_factor": 0.99}),
                      ("S_+ 1% low only", None)):
        if kw is None:
            pts = asimov(inf0, "all", [0.0, 1.0], [3.6])
            pts = [dataclasses.replace(p, total_time=p.total_time * (math.exp(-0.01 * 0.966 * DU / p.theta)
                                                                      if p.sign > 0 else 1.0)) for p in pts]
        else:
            pts = asimov(inf0, "all", [0.0, 1.0], [3.6], **kw)
        r = infer(pts, tables=inf0.tables, models=("all",), wkb_err=0.0)
        e = r["estimates"]
        print(f"| {label} | {e['F3']['value']:.4f} +- {half(e['F3']):.4f} | "
              f"{e['theta_scale']['value']:.4f} +- {half(e['theta_scale']):.4f} |")


def table_discrimination():
    """Third against all cumulants; the last row: two currents at one charge l = r/I = 12."""
    print("| setup | N per point | 2 dlogL gaussian - all | dAIC third - all (theta free) |"
          " dAIC third - all (theta known) | F3 of the third model |")
    print("|---|---|---|---|---|---|")
    for setups in ([(0.6, 0.05)], [(1.0, 1 / 20)], [(1.0, 1 / 32)], [(0.6, 0.05), (1.0, 1 / 12)]):
        label = " and ".join(f"r = {r:g}, 1/I = {1 / c:g}" for r, c in setups)
        for n in (10000, 1000000):
            inf0 = Inference([p for r, c in setups for p in points("poisson", n, r, c)], cache=CACHE)
            pts = asimov(inf0, "all", [0.0, 1.0], [3.6])
            row = []
            r = infer(pts, tables=inf0.tables, wkb_err=0.0)
            row.append(f"{r['model_comparison']['likelihood_ratio']['all_vs_gaussian']['statistic']:.4g}")
            row.append(f"{r['models']['third']['aic'] - r['models']['all']['aic']:.3g}")
            rk = infer(pts, tables=inf0.tables, wkb_err=0.0, theta_known=True)
            row.append(f"{rk['models']['third']['aic'] - rk['models']['all']['aic']:.3g}")
            f3 = r["models"]["third"]["params"]["F3"]
            row.append(f"{f3['value']:.4f} [{f3['lo']:.4f}, {f3['hi']:.4f}]")
            print(f"| poisson {label} | {n:,} | " + " | ".join(row) + " |")


def table_laws():
    print("| truth | N per point | tau (binomial model) | F3 (Poisson-amplitude model) |")
    print("|---|---|---|---|")
    for n in (1000, 10000, 100000):
        inf_b = Inference(points("binomial", n), cache=CACHE)
        pts = asimov(inf_b, "all", [0.0, 0.3], [3.6])
        rb = infer(pts, tables=inf_b.tables, models=("all",))
        inf_p = Inference([dataclasses.replace(p, law="poisson") for p in pts], cache=CACHE)
        rp = infer(inf_p.points, tables=inf_p.tables, models=("all",))
        t, f = rb["estimates"]["tau"], rp["estimates"]["F3"]
        print(f"| binomial tau = 0.3 (F3 = 0.571) | {n:,} | "
              f"{t['value']:.3f} [{t['lo']:.3f}, {t['hi']:.3f}] | "
              f"{f['value']:.3f} [{f['lo']:.3f}, {f['hi']:.3f}] |")


if __name__ == "__main__":
    print("## widths (95% half-widths, Asimov, Poisson F3 = 1, ratio 0.6, I = 0.05)\n")
    table_widths()
    print("\n## systematics (N = 100,000 per point, prefactor common, Z+ = Z- assumed)\n")
    table_systematics()
    print("\n## laws\n")
    table_laws()
    print("\n## discrimination\n")
    table_discrimination()
    CACHE.save()
