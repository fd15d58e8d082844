"""``escape figures ARCHIVE.h5 --out DIR``: the paper's Figs. 1(b, c) and 2-6 as PNG and PDF.

Draw the paper's Figs. 1(b, c) and 2-6 from a sweep archive into a folder, as PNG and PDF: from the
analysis 'escape analyze' stored in it when that is current, else analysed on the fly.
"""

from __future__ import annotations

import argparse

from .common import add_command, say


def register(sub) -> None:
    f = add_command(sub, "figures", "draw Figs. 1b, 1c, 2-6 (PNG and PDF) from a sweep archive", __doc__, run)
    f.add_argument("archive", help="archive written by 'escape sweep' (and 'escape analyze')")
    f.add_argument("--out", required=True, help="output directory (created if missing)")
    f.add_argument("--no-theory", action="store_true", help="draw no WKB lines (faster)")


def run(args: argparse.Namespace) -> int:
    import sys
    from pathlib import Path

    from ..archive import check_readable
    from ..figures import draw_all

    check_readable(args.archive)
    _check_out_dir(Path(args.out))
    report = draw_all(args.archive, args.out, theory=not args.no_theory, workers=None)  # on every core
    for name, note in report.items():  # what was drawn on stdout; what was not (no file) on stderr
        if note.startswith("skipped"):
            print(f"escape figures: {name}: {note}", file=sys.stderr)
        else:
            say(f"{name}: {note}")
    return 0


def _check_out_dir(out) -> None:
    """``ValueError`` (one line) unless figures can be written into the folder ``out``."""
    import os

    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out}: exists and is not a directory")
    parent = out
    while not parent.exists():  # the nearest existing ancestor must let us create the rest
        parent = parent.parent
    if not parent.is_dir():
        raise ValueError(f"--out {out}: {parent} is not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ValueError(f"--out {out}: {parent} is not writable")
