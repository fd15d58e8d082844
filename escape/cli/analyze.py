"""``escape analyze ARCHIVE.h5``: scaling fits, asymmetry factors and WKB actions of a sweep;
for an archive of ``escape simulate --out`` runs, each run's ``T`` beside its WKB action.

For each constrained scan of a sweep archive, fit log T = log Z + S/theta (the straight line on the
spec's fit window, and the finite-barrier fit that models log Z(theta)), compute the asymmetry
factors Gamma_T and Gamma_S at theta_ref, and the WKB actions (all cumulants and third-cumulant
truncation) for comparison. Actions are printed as S/DeltaU; T in model time units. An archive
without a sweep spec (written by 'escape simulate --out') gets one line per run instead: T +- err
beside the WKB action of its problem and the prefactor Z = T exp(-S/theta) that action implies, and
a straight line only over runs that differ in theta alone (nothing is stored in such an archive).
"""

from __future__ import annotations

import argparse
import math

from .common import add_command, print_json, say


def register(sub) -> None:
    a = add_command(sub, "analyze",
                    "fit S and log Z per scan, Gamma factors, WKB theory; stores /analysis in the archive",
                    __doc__, run)
    a.add_argument("archive", help="archive written by 'escape sweep' or 'escape simulate --out'")
    a.add_argument("--json", action="store_true", help="print one JSON object")
    a.add_argument("--no-theory", action="store_true", help="skip the WKB actions")
    a.add_argument("--no-write", action="store_true", help="do not store /analysis in the archive")
    a.add_argument("--precision-json", default=None, metavar="PATH",
                   help="also write one row per group and sign (corrected and straight-line actions) "
                        "here (sweep archives)")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..archive import check_readable

    check_readable(args.archive)
    if args.precision_json is not None and not Path(args.precision_json).resolve().parent.is_dir():
        raise ValueError(f"--precision-json: folder of {args.precision_json} does not exist")
    if not _has_sweep_spec(args.archive):
        return _run_runs(args)
    from ..analysis import analyze, format_table

    result = analyze(args.archive, write=not args.no_write, theory=not args.no_theory)
    if args.precision_json is not None:
        from ..analysis import write_precision_json

        write_precision_json(result, args.precision_json)
    if args.json:
        print_json(result.to_dict())
    else:
        say(format_table(result))
        note = small_barrier_note(result)
        if note:
            say(note)
    return 0


def _has_sweep_spec(path) -> bool:
    from .. import archive

    try:
        return bool(archive.get_parameters(path).get("sweep_spec"))
    except KeyError:  # no /parameters group
        return False


def _run_runs(args: argparse.Namespace) -> int:
    """An archive without a sweep spec: its runs, one line each (``escape.analysis.runs_analysis``)."""
    from ..analysis import format_runs, runs_analysis

    if args.precision_json is not None:
        raise ValueError(f"--precision-json: {args.archive} holds no sweep spec (runs of 'escape simulate "
                         "--out'), so it has no scans to write rows of")
    result = runs_analysis(args.archive, theory=not args.no_theory)
    if args.json:
        print_json(result)
    else:
        say(format_runs(result))
    return 0


def small_barrier_note(result) -> str | None:
    """One line on rows without a finite-barrier fit, when some have none because their barriers
    are small (``corrected_status`` says the window holds too few points); else None.

    It gives the count of such rows, their largest ``S/theta`` (small barriers, where that is
    below 1.5 times the window's start), what the fit needs
    (``escape.fit``'s window and point count), how the straight line compares with the WKB value
    over all rows (its well-known low bias at small barriers), and where the precise numbers are.
    """
    from ..analysis import FB_S_MIN
    from ..fit import DEFAULT_MODELS, MODELS

    rows = [b for g in result.groups.values() for _, b in g.signs() if b.line is not None]
    # fit_finite_barrier's refusal of a short window ("3 points with S/theta >= 4: ... needs 5")
    short = [b for b in rows if b.corrected is None and "points with S/theta" in b.corrected_status]
    if not short:
        return None
    need = min(4 + len(MODELS[m]) for m in DEFAULT_MODELS)  # fit_finite_barrier's rule (k + 2 points)
    smax = [b.line.S / float(min(b.points.theta)) for b in short]
    below, sig = 0, []
    for b in rows:
        th = b.theory.get("all")
        if th is None or not th.exists:
            continue
        s, err = b.line_S_over_dU()
        sig.append((th.S_over_dU - s) / err)
        below += s < th.S_over_dU
    theory = ""
    if sig:
        theory = (f" At small barriers the straight line lies below the WKB value (here {below} of "
                  f"{len(sig)} rows, {min(sig):.1f} to {max(sig):.1f} sigma) because log Z still varies "
                  "with theta.")
    small = max(smax) < 1.5 * FB_S_MIN
    why = "their barriers are small" if small else "too few of their points are at large barriers"
    return (f"note: {len(short)} of {len(rows)} rows have no finite-barrier fit ('-' in S/dU corr): {why} "
            f"(largest S/theta {_range(smax)}), and that fit needs {need} points at S/theta >= "
            f"{FB_S_MIN:g}.{theory} Precise actions (the full GPU run): docs/results.md")


def _range(values) -> str:
    lo, hi = min(values), max(values)
    return f"{hi:.1f}" if math.isclose(lo, hi, rel_tol=0.05) else f"{lo:.1f}-{hi:.1f}"
