"""Fig. 5 scan (pure Poisson noise): GMAM against docs/wkb_table.md (b) and solve_bvp.

    python scripts/gmam_fig5.py [--inv-I 2 8 32 65] [--nodes 200] [--out docs/data/gmam_fig5.json]

For each 1/I and sign (all cumulants): solve_bvp alone (Gaussian start), GMAM from its own start
(``wkb.action(method="gmam")``: Gaussian path, else slow arcs) and, for s = -1, GMAM started on
the solve_bvp orbit (s = -1 has other local minima of the geometric action: docs/wkb.md).
Relative differences to the table (6 decimals; rows shown every 5 beyond 1/I = 10, so 32 is
compared with solve_bvp only: "rel. diff." is to the table, at 32 to solve_bvp). Writes JSON and
prints a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from escape import wkb

#: docs/wkb_table.md (b), S+/dU and S-/dU, all cumulants.
TABLE = {2: (0.990552, 1.009699), 8: (0.963609, 1.040422), 65: (0.778933, 1.583666)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--inv-I", type=float, nargs="*", default=[2, 8, 32, 65])
    ap.add_argument("--nodes", type=int, default=200)
    ap.add_argument("--out", default="docs/data/gmam_fig5.json")
    args = ap.parse_args(argv)
    rows = []
    t_all = time.time()
    for inv in args.inv_I:
        for sign in (1, -1):
            p = wkb.WKBParams.pure_poisson(1.0 / inv, sign=sign)
            row = {"inv_I": inv, "sign": sign}
            ref = TABLE.get(int(inv)) if inv == int(inv) else None
            row["table"] = None if ref is None else ref[0 if sign == 1 else 1]
            t0 = time.time()
            b = wkb.action(p, method="bvp")
            row["bvp"] = b.S_over_dU if b.exists else None
            row["t_bvp_s"] = round(time.time() - t0, 2)
            starts = [("own", None)] + ([("bvp", b)] if sign == -1 and b.exists else [])
            for name, guess in starts:
                t0 = time.time()
                g = wkb.action(p, method="gmam", guess=guess, gmam_nodes=args.nodes)
                key = f"gmam_{name}"
                row[key] = g.S_over_dU if g.exists else None
                row[key + "_message"] = g.message
                for k in ("start", "stop", "stop_coarse", "err_N", "force_margin", "bound_segments"):
                    if k in g.info:
                        v = g.info[k]
                        row[f"{key}_{k}"] = v / p.delta_U if k == "err_N" else v
                row[f"t_{key}_s"] = round(time.time() - t0, 2)
                for refname in ("table", "bvp"):
                    if row[refname] is not None and row[key] is not None:
                        row[f"{key}_rel_{refname}"] = row[key] / row[refname] - 1.0
            rows.append(row)
            print(json.dumps(row), file=sys.stderr, flush=True)
            with open(args.out, "w") as fh:
                json.dump({"command": "python scripts/gmam_fig5.py " + " ".join(
                    argv if argv is not None else sys.argv[1:]), "nodes": args.nodes,
                    "wall_s": time.time() - t_all, "rows": rows}, fh, indent=1)

    def f(v, d=6):
        return "—" if v is None else f"{v:.{d}f}"

    def e(v):
        return "—" if v is None else f"{v:+.1e}"

    print("| 1/I | s | table | bvp | gmam own start | rel. diff. | gmam from bvp orbit | rel. diff. |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        own_rel = r.get("gmam_own_rel_table", r.get("gmam_own_rel_bvp"))
        tb = r.get("gmam_bvp_rel_table", r.get("gmam_bvp_rel_bvp"))
        print(f"| {r['inv_I']:g} | {r['sign']:+d} | {f(r['table'])} | {f(r['bvp'])} | {f(r['gmam_own'])} | "
              f"{e(own_rel)} | {f(r.get('gmam_bvp'))} | {e(tb)} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
