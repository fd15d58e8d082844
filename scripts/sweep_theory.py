"""Write the WKB theory of sweep specs' groups to escape/data/sweep_theory.json (package data).

    python scripts/sweep_theory.py scripts/paper.toml scripts/paper_quick.toml scripts/precision.toml \\
        [--out escape/data/sweep_theory.json] [--workers N]

``escape analyze`` (``escape.analysis.sweep_theory``) reads this file first, by the key of a
spec's problems (``shipped_key``: every group's first problem of each sign, its potential and WKB
groups), so that the analysis of these specs solves nothing on a fresh machine or a wheel install
(the paper spec's ~110 solves take minutes on one core). Each entry is solved here from scratch,
as ``sweep_theory`` solves it (the same continuation rule, in the analysis's order); entries of
specs not named are kept. Rerun it when the theory's code changes what it computes
(``tests/analysis/test_sweep_theory.py``'s slow test compares the file with a fresh solve).
"""

from __future__ import annotations

import argparse
import json
import time

from escape.analysis import SWEEP_THEORY_FILE
from escape.analysis._theory import shipped_entry, walk_order
from escape.sweep import load_spec


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("specs", nargs="+")
    ap.add_argument("--out", default=str(SWEEP_THEORY_FILE))
    ap.add_argument("--workers", type=int, default=None, help="processes (default: every core)")
    a = ap.parse_args(argv)
    try:
        doc = json.load(open(a.out))
    except (OSError, ValueError):
        doc = {}
    for path in a.specs:
        sweep = load_spec(path)
        t0 = time.perf_counter()
        digest, entry = shipped_entry(sweep, walk_order(sweep), a.workers)
        doc = {k: v for k, v in doc.items() if v.get("sweep") != sweep.name}
        doc[digest] = entry
        print(f"{path}: {len(entry['theory'])} groups solved in {time.perf_counter() - t0:.0f} s")
    with open(a.out, "w") as f:
        json.dump(doc, f, indent=0, allow_nan=True)
        f.write("\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
