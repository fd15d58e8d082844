"""``escape simulate``: one run; prints T (or one JSON object) and appends it to an archive.

Simulate independent particles of x'' + alpha x' + U'(x) = sqrt(alpha D) xi + s (zeta - I) from the
well bottom until each has crossed x_exit, restart them there, and stop once the escape target is
met and every particle has run past the start-up transient. Prints the mean escape time T (model
time units; the censoring-aware estimate: total simulated time / escapes) with its standard error;
--out appends the run, with every escape time, to an HDF5 archive.
"""

from __future__ import annotations

import argparse
import math
import sys

from .common import (
    add_command,
    add_problem_args,
    positive_int,
    print_json,
    problem_from_args,
    quiet_warp,
    say,
)


def register(sub) -> None:
    s = add_command(sub, "simulate", "simulate escapes; print T and optionally archive them", __doc__, run)
    add_problem_args(s, integrator=True)
    r = s.add_argument_group("run")
    r.add_argument("--events", type=int, required=True,
                   help="escapes to record at least (more are recorded while every particle runs "
                        "past the start-up transient)")
    r.add_argument("--particles", type=int, default=None,
                   help="parallel particles (default: 1024 on the CPU, 2^20 on CUDA, fewer where every "
                        "particle's min_time would cost more than 4x the escape target's work and more "
                        "than 10 s; a count given here that does so is refused unless --force)")
    r.add_argument("--min-time", type=float, default=None, dest="min_time",
                   help="time each particle runs at least (start-up rule; default 1000 start-up lags, "
                        "which keeps the bias of T, about lag/min_time, below 0.1%%)")
    r.add_argument("--max-steps", type=int, default=None,
                   help="budget of particle-steps, all particles together (default: unlimited)")
    r.add_argument("--device", choices=("auto", "cpu", "cuda"), default="auto",
                   help="where the particles run: auto (CUDA if a GPU is present, else the CPU), cpu "
                        "or cuda (default %(default)s)")
    r.add_argument("--seed", type=int, default=0,
                   help="seed in [0, 2^32) of the counter-based random streams; a seed and particle "
                        "count give the same escape times on any machine of the device type "
                        "(default %(default)s)")
    r.add_argument("--out", default=None, help="HDF5 archive to append the run to")
    r.add_argument("--json", action="store_true", help="print one JSON object")
    r.add_argument("--cost", action="store_true",
                   help="only print the estimated particle-steps and wall time on the device; run nothing")
    r.add_argument("--force", action="store_true",
                   help="run even when the estimated cost exceeds a day on the device, or when the "
                        "particles' min_time costs many times the escape target's work")


def run(args: argparse.Namespace) -> int:
    problem = problem_from_args(args)
    if problem.law != "poisson":
        from ..kernels import params as kparams

        if not hasattr(kparams, "LAW_BIPOISSON"):  # a build whose kernels draw Poisson pulses only
            raise ValueError(f"--noise {problem.law}: the kernels of this build simulate the poisson "
                             "law only")
    events = positive_int("--events", args.events)
    particles = positive_int("--particles", args.particles)
    max_steps = positive_int("--max-steps", args.max_steps)
    if args.seed < 0:
        raise ValueError(f"--seed must be an integer >= 0, got {args.seed}")
    from .. import archive

    if args.out is not None:
        archive.check_writable(args.out)
    if args.min_time is not None and not (math.isfinite(args.min_time) and args.min_time >= 0):
        raise ValueError(f"--min-time must be finite and >= 0, got {args.min_time:g}")
    quiet_warp()
    from ..kernels.cpu_lanes import LANES_OFF
    from ..simulate import SimulationInterrupted, check_run_size, cpu_lanes_mode, resolve_device, simulate
    from ..sweep._cost import NOTICE_SECONDS, check_feasible, size_run

    dev = resolve_device(args.device)
    kind = "cpu" if dev == "cpu" else "cuda"
    check_run_size(particles or 1, events, dev)
    size = size_run(problem, events, particles, kind, min_time=args.min_time, max_steps=max_steps,
                    lanes=cpu_lanes_mode(problem, dev) != LANES_OFF)
    check_run_size(size.particles, events, dev)
    if args.cost:
        return _print_cost(size, json_out=args.json)
    if max_steps is None:  # a budget bounds the run anyway
        check_feasible(size.steps(), kind, "this run", force=args.force, size=size)
    if particles is not None and not args.force and size.excessive():
        raise ValueError(size.refusal())
    if size.lowered:
        print(f"escape: {size.lowered_note()}", file=sys.stderr)
    if size.seconds() > NOTICE_SECONDS:
        print(f"escape: {size.estimate_note()}", file=sys.stderr)
    # (escape.cli.main sends Warp's start-up and module-load messages to stderr)
    interrupted = False
    rule = {} if args.min_time is None else {"min_time": args.min_time}
    try:
        result = simulate(problem, events=events, particles=particles, max_steps=max_steps,
                          device=args.device, seed=args.seed,
                          progress=not args.json and sys.stderr.isatty(), **rule)
    except SimulationInterrupted as exc:  # Ctrl-C: the run up to the last launch
        result, interrupted = exc.result, True
    run_id = None
    if args.out is not None:
        try:
            run_id = archive.append_run(args.out, result)
        except archive.ArchiveError as exc:
            print(f"escape: error: run not archived: {exc}", file=sys.stderr)
            return 1
    summary = result.summary()
    if run_id is not None:
        summary["archive"] = {"file": str(args.out), "run": run_id}
    if args.json:
        print_json(summary)
    else:
        say(f"T = {result.mean_time:.6g} +/- {result.stderr:.3g}  "
              f"({result.events} escapes, {result.censored} censored, naive mean "
              f"{result.naive_mean:.6g}, {result.particle_steps:.3e} particle-steps in "
              f"{result.wall_s:.2f} s on {result.device})")
        if run_id is not None:
            say(f"written to {args.out} as {run_id}")
    if interrupted:
        print(f"escape: {_interrupted_note(result, args.out, run_id)}", file=sys.stderr)
        return 130
    return 0


def _print_cost(size, *, json_out: bool) -> int:
    """``--cost``: the estimate of the run, nothing run."""
    from ..sweep._cost import MAX_RUN_SECONDS, THROUGHPUT

    day_time = MAX_RUN_SECONDS * THROUGHPUT[size.kind] * size.problem.dt
    none_expected = not size.T < day_time
    if json_out:
        print_json({"particle_steps": size.steps(), "seconds": size.seconds(), "device": size.kind,
                    "particles": size.particles, "T_estimate": size.T, "log10_T_estimate": size.log10_T,
                    "min_time": size.min_time, "escape_expected_within_a_day": not none_expected})
        return 0
    if none_expected:
        du = size.problem.delta_U / size.problem.theta
        say(f"no escape expected within a day on {size.kind}: estimated T ~10^{size.log10_T:.0f} time units "
            f"(DeltaU/theta = {du:.4g}), a day simulates ~{day_time:.2g} time units")
        return 0
    say(f"{size.steps():.3e} particle-steps, ~{size.seconds():.3g} s on {size.kind} "
        f"({size.particles} particles at ~{size.rate():.2g} particle-steps/s; T~{size.T:.4g} estimated, "
        f"min_time {size.min_time:.4g} per particle)")
    if size.requested is not None and size.excessive():
        say(f"(refused without --force: {size.refusal()})")
    return 0


def _interrupted_note(result, out, run_id) -> str:
    """One line on what Ctrl-C kept."""
    L = result.total_time / result.particles  # noqa: N806 - every particle ran this long
    lag = result.info.get("transient_time", float("nan"))
    what = (f"{result.events} escapes and the censored time of {result.particles} particles give "
            f"T = {result.mean_time:.6g} +/- {result.stderr:.3g}" if result.events else
            f"no escape yet in {result.total_time:.3g} time units (T > {result.total_time:.3g})")
    bias = (f"; each particle ran {L:.3g} of min_time {result.info.get('min_time', 0):.3g}, so T may be "
            f"biased high by ~t_lag/{L:.3g} = {lag / L:.2%}" if L > 0 else "")
    where = (f"the run so far is kept in {out} as {run_id} (status interrupted)" if run_id is not None
             else "not archived (no --out)")
    return f"interrupted: {where}: {what}{bias}"
