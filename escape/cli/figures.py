"""``escape figures ARCHIVE.h5 --out DIR``: the paper's Figs. 1(b, c) and 2-6 as PNG and PDF."""

from __future__ import annotations

import argparse


def register(sub) -> None:
    f = sub.add_parser("figures", help="draw Figs. 1b, 1c, 2-6 (PNG and PDF) from a sweep archive")
    f.add_argument("archive", help="archive written by 'escape sweep' (analysed on the fly)")
    f.add_argument("--out", required=True, help="output directory (created if missing)")
    f.add_argument("--no-theory", action="store_true", help="draw no WKB lines (faster)")
    f.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..figures import draw_all

    if not Path(args.archive).is_file():
        raise ValueError(f"archive {args.archive} does not exist")
    report = draw_all(args.archive, args.out, theory=not args.no_theory)
    for name, note in report.items():
        print(f"{name}: {note}")
    return 0
