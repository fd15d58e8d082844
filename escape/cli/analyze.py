"""``escape analyze ARCHIVE.h5``: scaling fits, asymmetry factors and WKB actions of a sweep."""

from __future__ import annotations

import argparse

from .common import print_json, say


def register(sub) -> None:
    a = sub.add_parser(
        "analyze",
        help="fit S and log Z per scan, Gamma factors, WKB theory; stores /analysis in the archive",
        description="For each constrained scan of a sweep archive, fit log T = log Z + S/theta (the "
                    "straight line on the spec's fit window, and the finite-barrier fit that models "
                    "log Z(theta)), compute the asymmetry factors Gamma_T and Gamma_S at theta_ref, and "
                    "the WKB actions (all cumulants and third-cumulant truncation) for comparison. "
                    "Actions are printed as S/DeltaU; T in model time units.")
    a.add_argument("archive", help="archive written by 'escape sweep'")
    a.add_argument("--json", action="store_true", help="print one JSON object")
    a.add_argument("--no-theory", action="store_true", help="skip the WKB actions")
    a.add_argument("--no-write", action="store_true", help="do not store /analysis in the archive")
    a.add_argument("--precision-json", default=None, metavar="PATH",
                   help="also write one row per group and sign (corrected and straight-line actions) here")
    a.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..analysis import analyze, format_table
    from ..archive import check_readable

    check_readable(args.archive)
    if args.precision_json is not None and not Path(args.precision_json).resolve().parent.is_dir():
        raise ValueError(f"--precision-json: folder of {args.precision_json} does not exist")
    result = analyze(args.archive, write=not args.no_write, theory=not args.no_theory)
    if args.precision_json is not None:
        from ..analysis import write_precision_json

        write_precision_json(result, args.precision_json)
    if args.json:
        print_json(result.to_dict())
    else:
        say(format_table(result))
    return 0
