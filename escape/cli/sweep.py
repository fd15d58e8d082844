"""``escape sweep SPEC.toml --out ARCHIVE.h5``: run every point of a sweep spec into one archive."""

from __future__ import annotations

import argparse
import sys


def register(sub) -> None:
    s = sub.add_parser("sweep", help="run a TOML sweep spec (many points) into one HDF5 archive")
    s.add_argument("spec", help="sweep spec (TOML; format in docs/sweeps.md)")
    s.add_argument("--out", required=True, help="HDF5 archive to write (one group per point)")
    s.add_argument("--device", choices=("auto", "cpu", "cuda"), default="auto")
    s.add_argument("--resume", action="store_true",
                   help="complete an interrupted sweep: skip points already complete in --out")
    s.add_argument("--no-progress", action="store_true", help="no progress bars")
    s.add_argument("--cost", action="store_true",
                   help="only validate the spec and print its estimated cost (particle-steps)")
    s.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..sweep import estimate_cost, load_spec, run_sweep

    sweep = load_spec(args.spec)  # validates every point before anything runs
    if args.cost:
        c = estimate_cost(sweep)
        for gid, steps in c["groups"].items():
            print(f"{gid or '(no group)':<24} {steps:.3e} particle-steps")
        print(f"{'total':<24} {c['total']:.3e} particle-steps ({len(sweep)} points)")
        return 0
    try:
        report = run_sweep(sweep, args.out, device=args.device, resume=args.resume,
                           progress=not args.no_progress)
    except KeyboardInterrupt:
        print(f"escape: interrupted; finished points are kept in {args.out}: rerun with --resume "
              "to complete the sweep", file=sys.stderr)
        return 130
    print(f"sweep {sweep.name}: {len(report.ran)} point(s) run, {len(report.skipped)} already complete, "
          f"{report.wall_s:.1f} s -> {args.out}")
    return 0
