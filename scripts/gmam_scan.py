"""s = -1, pure Poisson noise, 1/I = 85..110: the three action methods side by side.

    python scripts/gmam_scan.py [--nodes 200] [--out docs/data/gmam_scan_s_minus.json]

For each 1/I: ``gmam`` from the Gaussian escape path (no continuation), ``gmam`` from the
continued orbit where there is one, the single-point solve (``method="auto"``: solve_bvp, then
shooting), shooting alone, and the continuation chain (``wkb.ActionChain``, points in scan
order, grid step 0.5 from 1/I = 80). Writes one JSON object (all actions in units of DeltaU;
``null`` = none) and prints a
Markdown table.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

from escape import wkb

INV_I = (85, 88, 90, 92, 95, 98, 100, 102.5, 105, 107.5, 110)


def _s(res):
    return res.S_over_dU if res.exists else None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nodes", type=int, default=200, help="gmam path segments N (even)")
    ap.add_argument("--out", default="docs/data/gmam_scan_s_minus.json")
    ap.add_argument("--inv-I", type=float, nargs="*", default=INV_I)
    args = ap.parse_args(argv)
    t_all = time.time()
    # The continuation chain on a grid of step 0.5 in 1/I from 80 (as docs/wkb_table.md),
    # read off at the scan points.
    chain = wkb.ActionChain("all")
    chained = {}
    grid = [80 + 0.5 * k for k in range(int(2 * (max(args.inv_I) - 80)) + 1)]
    for inv in sorted(set(grid) | set(args.inv_I)):
        chained[inv] = chain.action(wkb.WKBParams.pure_poisson(1.0 / inv, sign=-1))
    rows = []
    for inv in args.inv_I:
        p = wkb.WKBParams.pure_poisson(1.0 / inv, sign=-1)
        row = {"inv_I": inv}
        t0 = time.time()
        g = wkb.action(p, method="gmam", gmam_nodes=args.nodes)
        row["gmam"] = _s(g)
        row["gmam_status"] = g.status
        row["gmam_err_N"] = g.info.get("err_N", math.nan) / p.delta_U
        row["gmam_H_rel"] = g.H_max / p.hamiltonian().scale() if g.exists else None
        row["gmam_T"] = g.info.get("T")
        row["gmam_dt_max_interior"] = g.info.get("dt_max_interior")
        row["t_gmam_s"] = time.time() - t0
        single = wkb.action(p)
        row["single"] = _s(single)
        row["single_method"] = single.method
        row["single_status"] = single.status
        t0 = time.time()
        sh = wkb.action(p, method="shoot")
        row["shoot"] = _s(sh)
        row["shoot_status"] = sh.status
        row["t_shoot_s"] = time.time() - t0
        c, continued = chained[inv]
        row["chain"] = _s(c)
        row["chain_continued"] = bool(continued)
        if c.exists:
            gc = wkb.action(p, method="gmam", gmam_nodes=args.nodes, guess=c)
            row["gmam_from_chain"] = _s(gc)
        else:
            row["gmam_from_chain"] = None
        rows.append(row)
        print(json.dumps(row), file=sys.stderr, flush=True)
    out = {"command": "python scripts/gmam_scan.py " + " ".join(argv or sys.argv[1:]),
           "nodes": args.nodes, "sign": -1, "noise": "pure Poisson (ratio 1)",
           "wall_s": time.time() - t_all, "rows": rows}
    with open(args.out, "w") as fh:
        json.dump(out, fh, indent=1)

    def f(v, d=6):
        return "—" if v is None else f"{v:.{d}f}"

    print("| 1/I | gmam (Gaussian start) | gmam (from chain) | single-point (method) | shoot | chain |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['inv_I']:g} | {f(r['gmam'])} | {f(r['gmam_from_chain'])} | {f(r['single'])} "
              f"({r['single_method']}, {r['single_status']}) | {f(r['shoot'])} | {f(r['chain'])}"
              f"{' (cont.)' if r['chain_continued'] else ''} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
