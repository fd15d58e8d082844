"""Analyse and draw a sweep from exported run summaries, when the archive itself stayed elsewhere.

The full reproduction's archive (``scripts/paper.toml``: 480 runs, 30 million escape times,
about 120 MB) was written on the GPU machine; what came back are the per-run summaries
(``SimulationResult.summary()`` of every complete run, ``docs/data/paper_summaries.json``).
Those hold everything the fits and figures use (T, its standard error, counts), so this script
runs the same analysis as ``escape analyze`` / ``escape figures`` on them:

    python scripts/analyze_summaries.py scripts/paper.toml docs/data/paper_summaries.json \
        --figures docs/figures/paper --json docs/data/paper_analysis.json \
        --precision-json docs/data/paper_corrected_analysis.json

It checks that every summary belongs to the spec (same problem and seed as the spec's point).
``--exclude PATTERNS`` leaves out the runs whose ids match one of the comma-separated
shell-style patterns (e.g. ``'*-[pm]09,*-[pm]10'``: the same exponent window in every group).
A run read from two files is an error unless ``--replace``, with which the later file's run
replaces it (points rerun after a kernel change, e.g. ``docs/laws.md``'s exponential rerun).
On the machine that holds the archive, write the summaries with

    python scripts/analyze_summaries.py --export paper.h5 summaries.json
"""

from __future__ import annotations

import argparse
import json
import sys
from types import SimpleNamespace

from escape.analysis import analyze_runs, format_table, write_precision_json
from escape.problem import Problem
from escape.sweep import load_spec


def load_runs(sweep, path) -> dict:
    data = json.load(open(path))
    runs = data.get("runs", data)
    by_id = {p.id: p for p in sweep.points}
    out = {}
    for rid, r in runs.items():
        if rid not in by_id:
            raise ValueError(f"{path}: run {rid!r} is not a point of sweep {sweep.name!r}")
        point = by_id[rid]
        if Problem.from_dict(r["problem"]) != point.problem or int(r["seed"]) != point.seed:
            raise ValueError(f"{path}: run {rid!r} does not match the spec's problem/seed")
        out[rid] = SimpleNamespace(**{k: r[k] for k in ("mean_time", "stderr", "naive_mean", "events",
                                                        "censored", "particle_steps", "wall_s")})
    return out


def _exclude(runs: dict, patterns: str) -> dict:
    """``runs`` without the ids that match one of the comma-separated ``patterns`` (``ValueError``
    for a pattern that matches no run: a typo would otherwise change nothing)."""
    from fnmatch import fnmatchcase

    pats = [p.strip() for p in patterns.split(",") if p.strip()]
    if not pats:
        raise ValueError(f"--exclude: no pattern in {patterns!r}")
    for pat in pats:
        if not any(fnmatchcase(rid, pat) for rid in runs):
            raise ValueError(f"--exclude: pattern {pat!r} matches no run")
    return {rid: r for rid, r in runs.items() if not any(fnmatchcase(rid, pat) for pat in pats)}


def export(archive_path, out_path) -> int:
    """Write ``{"runs": {id: summary + problem}}`` of every complete run of an archive."""
    from escape import archive

    runs = {}
    for rid in archive.list_runs(archive_path):
        r = archive.read_run(archive_path, rid)
        runs[rid] = dict(r.summary(), problem=r.problem.to_dict(), info=r.info)
    with open(out_path, "w") as f:
        json.dump({"source": str(archive_path), "runs": runs}, f,
                  default=lambda o: o.item() if hasattr(o, "item") else str(o))
    print(f"{len(runs)} runs -> {out_path}")
    return 0


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "--export":
        if len(argv) != 3:
            raise SystemExit("usage: analyze_summaries.py --export ARCHIVE.h5 OUT.json")
        return export(argv[1], argv[2])
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("spec")
    ap.add_argument("summaries", nargs="+", help="one or more exports (e.g. of sweeps run with --only)")
    ap.add_argument("--figures", default=None, help="draw the figures into this folder")
    ap.add_argument("--json", default=None, help="write the analysis here")
    ap.add_argument("--precision-json", default=None,
                    help="write one row per group and sign here (corrected and straight-line actions)")
    ap.add_argument("--no-theory", action="store_true")
    ap.add_argument("--exclude", default=None, metavar="PATTERNS",
                    help="leave out the runs whose ids match one of these comma-separated patterns")
    ap.add_argument("--replace", action="store_true",
                    help="a run in a later file replaces the run of the same id from an earlier one "
                         "(e.g. points rerun with another kernel version); without it a run read twice "
                         "is an error")
    a = ap.parse_args(argv)
    try:
        return _run(a)
    except (ValueError, OSError, KeyError) as exc:  # bad input: one line, exit 2
        print(f"analyze_summaries.py: error: {exc}", file=sys.stderr)
        return 2


def _run(a) -> int:
    sweep = load_spec(a.spec)
    runs = {}
    for path in a.summaries:
        part = load_runs(sweep, path)
        twice = sorted(set(part) & set(runs))
        if twice and not a.replace:
            raise SystemExit(f"{path}: run(s) {twice[:5]} already read from an earlier file (--replace: "
                             "the later file's runs replace them)")
        if twice:
            print(f"{path}: {len(twice)} run(s) replace those of the same id read before", file=sys.stderr)
        runs.update(part)
    if a.exclude is not None:
        runs = _exclude(runs, a.exclude)
    result = analyze_runs(sweep, runs, theory=not a.no_theory, source=", ".join(a.summaries))
    print(format_table(result))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(result.to_dict(), f, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o))
    if a.precision_json:
        write_precision_json(result, a.precision_json)
    if a.figures:
        from escape.figures import draw_result

        for name, what in draw_result(result, a.figures, theory=not a.no_theory, formats=("png",)).items():
            print(f"{name}: {what}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
