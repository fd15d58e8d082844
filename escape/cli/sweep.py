"""``escape sweep SPEC.toml --out ARCHIVE.h5``: run every point of a sweep spec into one archive.

Validate a sweep spec (every point, before anything runs), then simulate each point into one HDF5
archive (a group per point, each with its own seed derived from the sweep's). The spec is stored in
the archive, so 'escape analyze' and 'escape figures' need nothing else. Interrupted sweeps keep
their finished points (--resume completes them). Runs estimated at more than a day on the device are
refused unless --force.
"""

from __future__ import annotations

import argparse
import sys

from .common import add_command, progress_bars, say


def register(sub) -> None:
    s = add_command(sub, "sweep", "run a TOML sweep spec (many points) into one HDF5 archive", __doc__, run)
    s.add_argument("spec", help="sweep spec (TOML; format in docs/sweeps.md)")
    s.add_argument("--out", default=None,
                   help="HDF5 archive to write (one group per point); needed unless --cost")
    s.add_argument("--device", choices=("auto", "cpu", "cuda"), default="auto",
                   help="where the points run: auto (CUDA if a GPU is present, else the CPU), cpu or "
                        "cuda (default %(default)s)")
    s.add_argument("--resume", action="store_true",
                   help="complete an interrupted sweep: skip points already complete in --out")
    s.add_argument("--no-progress", action="store_true",
                   help="no progress bars (there are none anyway where stderr is not a terminal)")
    b = s.add_mutually_exclusive_group()
    b.add_argument("--batch", action="store_true", help="inline executor: many points per launch, each "
                   "bit-identical to its run alone (escape.batch; the default on CUDA; also ESCAPE_BATCH=1)")
    b.add_argument("--no-batch", action="store_true", help="inline executor: one point after the other "
                   "(the default on the CPU; also ESCAPE_BATCH=0)")
    x = s.add_argument_group("executors (where the points run; README: Sweeps on a cluster)")
    x.add_argument("--executor", choices=("inline", "processes", "gpus", "dask"), default=None,
                   help="inline: in this process (default; many points per launch on CUDA, one "
                        "after the other on the CPU unless --batch); processes: --workers "
                        "spawned CPU processes; gpus: one process per visible GPU; dask: a "
                        "dask.distributed cluster (--scheduler, else a local one)")
    x.add_argument("--workers", type=int, default=None,
                   help="worker processes of the processes executor or of a local dask cluster "
                        "(default: the available cores)")
    x.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="dask scheduler address, e.g. tcp://host:8786 (implies --executor dask)")
    s.add_argument("--only", metavar="GROUPS", default=None,
                   help="run only the points of these groups: comma-separated names or shell patterns "
                        "(e.g. 'fig2,poisson-*'); seeds are those of the full sweep, so the points equal "
                        "its points (write them to an archive of their own)")
    s.add_argument("--time-limit", metavar="SECONDS", type=float, default=None,
                   help="start a point only if it is predicted to finish within SECONDS of the start "
                        "(from the rate of the points already run; inline executor only); the others "
                        "are left for --resume, and the exit status is 3")
    s.add_argument("--cost", action="store_true",
                   help="only validate the spec and print its estimated cost (particle-steps, and seconds "
                        "on --device: this machine's CPU cores, or one H100)")
    s.add_argument("--force", action="store_true",
                   help="run even points (or a sweep) estimated to take more than a day, or points whose "
                        "particles' min_time costs many times their escape target's work")


def run(args: argparse.Namespace) -> int:
    from ..sweep import load_spec, run_sweep

    sweep = load_spec(args.spec)  # validates every point before anything runs
    if args.only is not None:
        sweep = _only(sweep, args.only)
    if args.cost:
        from ..sweep._cost import cost_lines

        for line in cost_lines(sweep, "cuda" if args.device == "cuda" else "cpu"):
            say(line)
        return 0
    if args.out is None:
        raise ValueError("--out ARCHIVE.h5 is needed to run a sweep (only --cost runs without one)")
    from ..archive import check_writable
    from ..executors import make_executor

    if args.time_limit is not None:
        if not args.time_limit > 0:
            raise ValueError(f"--time-limit must be > 0 seconds, got {args.time_limit:g}")
        if args.executor not in (None, "inline") or args.scheduler is not None:
            raise ValueError("--time-limit needs the inline executor (points one after the other)")
    check_writable(args.out)  # before any worker starts
    _check_runnable(sweep, args)  # device, sizes and cost: before the archive exists
    executor = make_executor(args.executor, scheduler=args.scheduler, workers=args.workers,
                             device=args.device)
    try:
        report = run_sweep(sweep, args.out, device=args.device, resume=args.resume,
                           progress=not args.no_progress and progress_bars(), executor=executor,
                           time_limit=args.time_limit,
                           batch=True if args.batch else False if args.no_batch else None)
    except KeyboardInterrupt:
        print(f"escape: interrupted; finished points are kept in {args.out}: rerun with --resume "
              "to complete the sweep", file=sys.stderr)
        return 130
    except OSError as exc:  # ArchiveError (disk full, I/O error) and other OS-level failures
        msg = " ".join(str(exc).split()) or type(exc).__name__
        if str(args.out) not in msg:
            msg = f"{args.out}: {msg}"
        print(f"escape: error: {msg}; finished points are kept: rerun with --resume when fixed",
              file=sys.stderr)
        return 1
    finally:
        if executor is not None:
            executor.shutdown(wait=False, cancel_futures=True)
    say(f"sweep {sweep.name}: {len(report.ran)} point(s) run, {len(report.skipped)} already complete, "
          f"{report.wall_s:.1f} s -> {args.out}")
    if report.left:
        print(f"escape: time limit: {len(report.left)} point(s) not started (first {report.left[0]}); "
              f"finished points are kept in {args.out}: rerun with --resume", file=sys.stderr)
        return 3
    return 0


def _only(sweep, patterns: str):
    """``sweep`` restricted to the points whose group matches one of the patterns."""
    from fnmatch import fnmatchcase

    pats = [p.strip() for p in patterns.split(",") if p.strip()]
    if not pats:
        raise ValueError(f"--only: no group names in {patterns!r}")
    ids = [p.id for p in sweep.points if any(fnmatchcase(p.group or "", pat) for pat in pats)]
    if not ids:
        raise ValueError(f"--only {patterns!r}: no group of {sweep.source} matches "
                         f"(groups: {', '.join(sorted(sweep.groups)) or 'none'})")
    return sweep.subset(ids)


def _check_runnable(sweep, args) -> None:
    """``ValueError`` unless every point fits the device and the sweep can finish (or --force).

    Where the points run on this host (inline, processes, gpus), the device is resolved here
    (``--device cuda`` without a GPU fails now, not in a worker) and every point's particle
    count and escape target are checked against its memory. The cost check assumes the
    throughput of the device kind the points run on (CUDA when a scheduler is given and
    ``--device`` is not cpu).
    """
    from .common import quiet_warp

    quiet_warp()
    from ..simulate import DEFAULT_PARTICLES, check_run_size, resolve_device
    from ..sweep._cost import check_sweep

    remote = args.scheduler is not None or args.executor == "dask"
    if remote:
        kind = "cpu" if args.device == "cpu" else "cuda"
    else:
        dev = resolve_device("cuda" if args.executor == "gpus" and args.device == "auto" else args.device)
        kind = "cpu" if dev == "cpu" else "cuda"
        for p in sweep.points:
            try:
                check_run_size(p.particles or DEFAULT_PARTICLES[kind], p.events, dev)
            except ValueError as exc:  # the device's memory: named like every error of the spec
                raise ValueError(f"{sweep.source}: point {p.id}: {exc}") from None
    # the day bound and the start-up rule per point; notes: lowered counts, the wall time
    try:
        notes = check_sweep(sweep, kind, force=args.force, default_particles=DEFAULT_PARTICLES[kind])
    except ValueError as exc:  # named like every error of the spec
        raise ValueError(f"{sweep.source}: {exc}") from None
    for note in notes:
        print(f"escape: {note}", file=sys.stderr)
