"""``escape info ARCHIVE.h5``: the runs an archive holds, one line each.

List the complete runs of an archive written by 'escape sweep' or 'escape simulate --out', one line
each: the run id, its problem in brief (defaults left out: the paper's cubic, alpha 0.5, dt 0.05),
the escapes recorded, the mean escape time T with its standard error (model time units), the run's
status (complete, or budget when its step budget ran out first), the device it ran on and the escape
version (and git commit) that wrote it. Runs whose write did not finish are counted, not read. Reads
only; the archive is not changed.
"""

from __future__ import annotations

import argparse

from .common import add_command, print_json, say


def register(sub) -> None:
    i = add_command(sub, "info", "list the runs of an archive: problem, escapes, T, status, device, version",
                    __doc__, run)
    i.add_argument("archive", help="archive written by 'escape sweep' or 'escape simulate --out'")
    i.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    from .. import archive
    from ..analysis import brief

    archive.check_readable(args.archive)
    ids = archive.list_runs(args.archive)
    partial = [r for r in archive.list_runs(args.archive, complete_only=False) if r not in set(ids)]
    try:
        params = archive.get_parameters(args.archive)
    except KeyError:
        params = {}
    rows = []
    results = archive.read_runs(args.archive, ids, times=False)  # summaries: no escape times read
    for rid in ids:
        r = results[rid]
        a = archive.run_attrs(args.archive, rid)
        commit = str(a.get("git_commit", ""))
        rows.append({"id": rid, "brief": brief(r.problem), "problem": r.problem.to_dict(), "events": r.events,
                     "T": r.mean_time,
                     "T_err": r.stderr, "status": r.status, "device": r.device,
                     "version": str(a.get("version.escape", "?")) + (f" ({commit[:7]})" if commit else ""),
                     "created": str(a.get("created", ""))})
    sweep = params.get("sweep_name")
    head = (f"archive {args.archive}: {len(rows)} run(s)"
            + (f" of sweep {sweep}" if sweep else " (no sweep spec: runs of 'escape simulate --out')")
            + (f"; {len(partial)} unfinished write(s) not read: {', '.join(partial[:4])}"
               + (" ..." if len(partial) > 4 else "") if partial else ""))
    if args.json:
        print_json({"archive": str(args.archive), "sweep": sweep, "runs": rows, "unfinished": partial})
        return 0
    say(head)
    if not rows:
        return 0
    wid = max(len(r["id"]) for r in rows)
    wp = max(len(r["brief"]) for r in rows)
    hdr = (f"{'id':<{wid}}  {'problem':<{wp}}  {'escapes':>9}  {'T +- err':>22}  {'status':<8}  "
           f"{'device':<7}  version")
    say(hdr)
    say("-" * len(hdr))
    for r in rows:
        t = f"{r['T']:.6g} +- {r['T_err']:.3g}"
        say(f"{r['id']:<{wid}}  {r['brief']:<{wp}}  {r['events']:>9}  {t:>22}  {r['status']:<8}  "
            f"{r['device']:<7}  {r['version']}")
    return 0
