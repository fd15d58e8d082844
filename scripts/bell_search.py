"""Does S_-(1/I) have a maximum (the paper's bell shape) for other parameters? A coarse search.

    python scripts/bell_search.py [--out docs/data/bell_search.json]

S_- (all cumulants, s = -1) along 1/I on a coarse grid by continuation (solve_bvp from the
previous orbit with step halving, else solve_bvp alone; no shooting), for pure Poisson noise at
alpha = 0.1, 0.2, 1.0, the washboard potential at alpha = 0.5, and a Gaussian share
(shot share r = 0.5, 0.8 at lam/theta = r/I: the Fig. 5 scan with D > 0). Reports for each set
the values, whether the sequence has an interior maximum, and where the chain ends.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from escape import wkb
from escape.potential import Washboard

GRID = [1, 5, 10, 20, 30, 40, 50, 60, 70, 80, 85, 90, 95, 100, 105, 110, 115, 120, 130, 140, 150]


def sets():
    yield "poisson alpha=0.1", lambda inv: wkb.WKBParams.pure_poisson(1 / inv, sign=-1, alpha=0.1)
    yield "poisson alpha=0.2", lambda inv: wkb.WKBParams.pure_poisson(1 / inv, sign=-1, alpha=0.2)
    yield "poisson alpha=1.0", lambda inv: wkb.WKBParams.pure_poisson(1 / inv, sign=-1, alpha=1.0)
    yield "poisson washboard alpha=0.5", lambda inv: wkb.WKBParams.pure_poisson(
        1 / inv, sign=-1, potential=Washboard())
    for r in (0.5, 0.8):
        yield f"ratio={r} alpha=0.5", lambda inv, r=r: wkb.WKBParams.from_groups(
            1.0, r, r / inv, sign=-1)


def _continue(last, p):
    """solve_bvp from the last orbit, with step halving (as ``wkb.action_scan``); else alone."""
    if last is not None:
        r = wkb.action(p, method="bvp", guess=last)
        if not r.exists:
            r = wkb.continue_by_halving(last, p, cumulants="all", depth=3)
        if r is not None and r.exists:
            return r, True
    return wkb.action(p, method="bvp"), False


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/data/bell_search.json")
    ap.add_argument("--sets", nargs="*", help="names (substrings) of the parameter sets to run")
    ap.add_argument("--poisson-max", type=float, default=None,
                    help="last 1/I for the pure Poisson sets (beyond 1/a = 107.4 the s = -1 chain "
                         "diverges and each failing point costs minutes of step halving)")
    args = ap.parse_args(argv)
    out = {"command": "python scripts/bell_search.py " + " ".join(argv if argv is not None else sys.argv[1:]),
           "grid_inv_I": GRID, "method": "solve_bvp continued from the previous orbit (step halving), "
           "else solve_bvp alone from the Gaussian path; no shooting", "sets": {}}
    t0 = time.time()
    for name, make in sets():
        if args.sets and not any(k in name for k in args.sets):
            continue
        t1 = time.time()
        last = None
        vals, cont = [], []
        grid = [g for g in GRID if args.poisson_max is None or "poisson" not in name or g <= args.poisson_max]
        for inv in grid:
            res, c = _continue(last, make(inv))
            vals.append(res.S_over_dU if res.exists else None)
            cont.append(c)
            if res.exists:
                last = res
            print(name, inv, vals[-1], c, file=sys.stderr, flush=True)
        found = [(g, v) for g, v in zip(grid, vals, strict=True) if v is not None]
        peak = max(found, key=lambda gv: gv[1]) if found else None
        interior = bool(peak and peak[0] != found[-1][0])
        out["sets"][name] = {"grid_inv_I": grid, "S_minus_over_dU": vals, "continued": cont, "max": peak,
                             "interior_maximum": interior, "last_found": found[-1][0] if found else None,
                             "wall_s": time.time() - t1}
        print(name, "interior max" if interior else "monotone", peak, "last", found[-1][0] if found else None,
              [None if v is None else round(v, 4) for v in vals], file=sys.stderr, flush=True)
        out["wall_s"] = time.time() - t0
        with open(args.out, "w") as fh:  # after every set
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
