"""Compare two precision analyses (``analyze_summaries.py --precision-json`` output), group by group.

    python scripts/compare_precision.py docs/data/precision_analysis.json NEW.json [--z 3]

For each group and sign present in both, and for the fitted action ``S_over_dU`` (the default
prefactor model) and the straight line ``S_over_dU_line``: ``z = (new - old) / sqrt(err_new^2 +
err_old^2)`` with each side's total error. Prints one row per group and sign, then the largest
``|z|`` and ``sum z^2`` against its degrees of freedom. Exit status 0 when every ``|z|`` is below
``--z``, ``sum z^2`` is not improbably large (chi-square p-value of at least 0.001) and both files
hold the same groups, else 1. The runs of one spec share seeds and
particles, so their draws are mostly the same and their differences are smaller than independent
runs' (``sqrt(2)`` times the error): the test is a loose one, that the two engines (or kernels)
agree within the errors, not a measure of either error.
"""

from __future__ import annotations

import argparse
import json
import math


def _rows(path: str) -> dict:
    d = json.loads(open(path).read())
    return {(g["group"], g["sign"]): g for g in d["groups"] if g.get("status", "ok") == "ok"}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--z", type=float, default=3.0, help="largest |z| accepted (default 3)")
    a = ap.parse_args(argv)
    old, new = _rows(a.old), _rows(a.new)
    keys = sorted(set(old) & set(new))
    if not keys:
        print("compare_precision: no group in both files")
        return 1
    zs = []
    pairs = (("S/dU old", "S/dU new"), ("line old", "line new"))
    head = "  ".join(f"{u:>10s} {v:>10s} {'z':>6s}" for u, v in pairs)
    print(f"{'group':16s} sign  {head}")
    for k in keys:
        o, n = old[k], new[k]
        row = []
        for key in ("S_over_dU", "S_over_dU_line"):
            err = math.hypot(o[f"{key}_err"], n[f"{key}_err"])
            z = (n[key] - o[key]) / err
            zs.append(z)
            row.append(f"{o[key]:10.6f} {n[key]:10.6f} {z:6.2f}")
        print(f"{k[0]:16s} {k[1]:>4s}  " + "  ".join(row))
    from scipy.stats import chi2 as chi2_law

    chi2 = sum(z * z for z in zs)
    p = float(chi2_law.sf(chi2, len(zs)))
    worst = max(abs(z) for z in zs)
    missing = sorted(set(old) ^ set(new))
    print(f"largest |z| {worst:.2f}, sum z^2 {chi2:.1f} over {len(zs)} (p = {p:.3g})"
          + (f"; in one file only: {missing}" if missing else ""))
    return 0 if worst < a.z and p >= 1e-3 and not missing else 1


if __name__ == "__main__":
    raise SystemExit(main())
