"""s = -1, pure Poisson noise, 1/I = 85..110: the three action methods side by side.

    python scripts/gmam_scan.py [--nodes 200] [--inv-I 95 100 ...] [--shoot]
                                [--out docs/data/gmam_scan_s_minus.json]

Continuation chain: solve_bvp from the Gaussian path at 1/I = 90 (where the single-point solve
finds the connection), then each point of the grid of step 0.5 from the previous orbit (with
:func:`escape.wkb.continue_by_halving` step halving), as ``wkb.ActionChain``/``action_scan`` do, until it
fails. For each scan point: the single-point solve_bvp (``method="bvp"``, Gaussian start),
shooting alone (only with ``--shoot``: minutes per point), GMAM started on the chain's orbit
(beyond the chain's end: on its last orbit), and GMAM from its own start (Gaussian path, then
slow arcs). Writes one JSON object (actions in units of DeltaU; ``null`` = none) and prints a
Markdown table.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from escape import wkb

INV_I = (85, 90, 95, 100, 105, 107, 107.5, 110)


def _s(res):
    return res.S_over_dU if res is not None and res.exists else None


def _gmam_row(prefix, g, row, t0):
    row[prefix] = _s(g)
    row[prefix + "_status"] = g.status
    row[prefix + "_message"] = g.message
    for k in ("err_N", "bound_segments", "force_margin", "T", "start", "stop", "stop_coarse", "spread",
              "spread_coarse", "outer", "outer_coarse", "S_lower"):
        if k in g.info:
            v = g.info[k]
            row[f"{prefix}_{k}"] = v / g.params.delta_U if k in ("err_N", "S_lower") else v
    row[f"t_{prefix}_s"] = round(time.time() - t0, 2)


def _write(args, chain_end, chained, t_chain, t_all, rows, argv):
    out = {"command": "python scripts/gmam_scan.py " + " ".join(argv if argv is not None else sys.argv[1:]),
           "nodes": args.nodes, "sign": -1, "noise": "pure Poisson (ratio 1)",
           "chain_end": chain_end, "chain_max": args.chain_max,
           "chain": {f"{k:g}": _s(v) for k, v in chained.items()}, "t_chain_s": t_chain,
           "wall_s": time.time() - t_all, "complete": len(rows) == len(args.inv_I), "rows": rows}
    with open(args.out, "w") as fh:
        json.dump(out, fh, indent=1)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nodes", type=int, default=200, help="gmam path segments N (even)")
    ap.add_argument("--out", default="docs/data/gmam_scan_s_minus.json")
    ap.add_argument("--inv-I", type=float, nargs="*", default=INV_I)
    ap.add_argument("--shoot", action="store_true", help="also shooting alone (slow)")
    ap.add_argument("--no-own", action="store_true", help="skip GMAM from its own start (slow)")
    ap.add_argument("--chain-max", type=float, default=107.0,
                    help="last 1/I of the chain (beyond 107, past which S diverges towards 1/a = 107.41, "
                         "the step halving ran > 4 min without result)")
    args = ap.parse_args(argv)
    t_all = time.time()
    P = lambda inv: wkb.WKBParams.pure_poisson(1.0 / inv, sign=-1)  # noqa: E731
    chained = {}
    last = wkb.action(P(90.0), method="bvp")
    chained[90.0] = last
    inv = 90.0
    chain_end = None
    while inv < min(max(args.inv_I), args.chain_max):
        inv += 0.5
        r = wkb.action(P(inv), method="bvp", guess=last)
        if not r.exists:
            r = wkb.continue_by_halving(last, P(inv), cumulants="all")
        if r is None or not r.exists:
            chain_end = inv
            break
        chained[inv] = last = r
        print(f"chain {inv:g} {r.S_over_dU:.6f} T={r.t[-1] - r.t[0]:.1f}", file=sys.stderr, flush=True)
    t_chain = time.time() - t_all
    rows = []
    for inv in args.inv_I:
        p = P(inv)
        row = {"inv_I": inv}
        t0 = time.time()
        b = wkb.action(p, method="bvp")
        row["bvp"], row["bvp_status"], row["t_bvp_s"] = _s(b), b.status, round(time.time() - t0, 2)
        if args.shoot:
            t0 = time.time()
            sh = wkb.action(p, method="shoot")
            row["shoot"], row["shoot_status"] = _s(sh), sh.status
            row["t_shoot_s"] = round(time.time() - t0, 2)
        c = chained.get(inv)
        row["chain"] = _s(c)
        if c is not None:
            row["chain_T"] = float(c.t[-1] - c.t[0])
        # GMAM on the chain's orbit (below 90: the single-point orbit), beyond its end on its last.
        below = [v for k, v in chained.items() if k < inv]
        base = c if c is not None else b if b.exists else max(below, key=lambda r: r.params.lam_over_theta)
        row["gmam_chain_start_inv_I"] = 1.0 / base.params.current
        t0 = time.time()
        _gmam_row("gmam_chain", wkb.action(p, method="gmam", gmam_nodes=args.nodes, guess=base), row, t0)
        if not args.no_own:
            t0 = time.time()
            _gmam_row("gmam_own", wkb.action(p, method="gmam", gmam_nodes=args.nodes), row, t0)
        rows.append(row)
        print(json.dumps(row), file=sys.stderr, flush=True)
        _write(args, chain_end, chained, t_chain, t_all, rows, argv)  # after every row

    def f(v, d=6):
        return "—" if v is None else f"{v:.{d}f}"

    print(f"chain (step 0.5 from 90 to {args.chain_max:g}) fails first at 1/I = {chain_end}")
    print("| 1/I | bvp alone | shoot alone | chain | gmam from chain orbit | gmam own start |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        sh = f(r["shoot"]) if "shoot" in r else "not run"
        print(f"| {r['inv_I']:g} | {f(r['bvp'])} | {sh} | {f(r['chain'])} | {f(r['gmam_chain'])} "
              f"(from {r['gmam_chain_start_inv_I']:g}) | {f(r.get('gmam_own'))} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
