"""Write the WKB theory curves of Figs. 3-6 for the paper's sweep to escape/data/theory_curves.json.

    python scripts/theory_curves.py scripts/paper.toml docs/data/paper_summaries_fig2_ratio.json \\
        docs/data/paper_summaries_poisson.json docs/data/paper_summaries_poisson_invI100_120.json \\
        [--out escape/data/theory_curves.json] [--workers 2]

The figures (``escape.figures.draw_result``, e.g. through ``scripts/analyze_summaries.py``) read
this file when its key (scan, base grid, theta, alpha, potential, tolerances) matches what they
would compute, and solve nothing; otherwise they compute the curves themselves (minutes: each
end of a connection costs one or two failing ``wkb.ActionChain`` continuations of ~2-3 min).
The analysis here runs without theory (only the groups' theta_ref, alpha, lam/theta and the
largest 1/I are needed).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from escape.analysis import THEORY_FILE, result_theory


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("spec")
    ap.add_argument("summaries", nargs="+")
    ap.add_argument("--out", default=str(THEORY_FILE))
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args(argv)
    sys.path.insert(0, __file__.rsplit("/", 1)[0])
    from analyze_summaries import load_runs

    from escape.analysis import analyze_runs
    from escape.sweep import load_spec

    sweep = load_spec(a.spec)
    runs = {}
    for path in a.summaries:
        runs.update(load_runs(sweep, path))
    result = analyze_runs(sweep, runs, theory=False)
    t0 = time.perf_counter()
    stats: dict = {}
    th = result_theory(result, cache=a.out, stats=stats, workers=a.workers)
    for kind in ("ratio", "poisson"):
        for k, c in th[kind].items():
            if k != "key":
                print(f"{kind} {k}: {len(c['x'])} points, end {c['end']}")
    print(f"{stats['solved']} curves solved in {time.perf_counter() - t0:.0f} s -> {a.out}")
    # keep only the entries of this result (the file is the repository's cache)
    doc = json.load(open(a.out))
    keep = {th["ratio"]["key"], th["poisson"]["key"]}
    with open(a.out, "w") as f:
        json.dump({k: v for k, v in doc.items() if k in keep}, f, indent=0, allow_nan=True)
        f.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
