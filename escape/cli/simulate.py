"""``escape simulate``: one run; prints T (or one JSON object) and appends it to an archive."""

from __future__ import annotations

import argparse
import sys

from .common import add_problem_args, positive_int, print_json, problem_from_args, quiet_warp, say


def register(sub) -> None:
    s = sub.add_parser(
        "simulate", help="simulate escapes; print T and optionally archive them",
        description="Simulate independent particles of x'' + alpha x' + U'(x) = sqrt(alpha D) xi + "
                    "s (zeta - I) from the well bottom until each has crossed x_exit, restart them "
                    "there, and stop once the escape target is met and every particle has run past "
                    "the start-up transient. Prints the mean escape time T (model time units; the "
                    "censoring-aware estimate: total simulated time / escapes) with its standard "
                    "error; --out appends the run, with every escape time, to an HDF5 archive.")
    s.error = _one_line_error(s)
    add_problem_args(s, integrator=True)
    r = s.add_argument_group("run")
    r.add_argument("--events", type=int, required=True,
                   help="escapes to record at least (more are recorded while every particle runs "
                        "past the start-up transient)")
    r.add_argument("--particles", type=int, default=None,
                   help="parallel particles (default: 1024 on the CPU, 2^20 on CUDA)")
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
    r.add_argument("--force", action="store_true",
                   help="run even when the estimated cost exceeds a day on the device")
    s.set_defaults(func=run)


def _one_line_error(parser: argparse.ArgumentParser):
    """``parser.error`` that prints one line (no usage block) and exits with status 2."""

    def error(message: str):
        parser.exit(2, f"{parser.prog}: error: {' '.join(str(message).split())}\n")

    return error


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
    quiet_warp()
    from ..simulate import DEFAULT_PARTICLES, check_run_size, resolve_device, simulate
    from ..sweep import check_feasible, run_cost

    dev = resolve_device(args.device)
    kind = "cpu" if dev == "cpu" else "cuda"
    n = particles or DEFAULT_PARTICLES[kind]
    check_run_size(n, events, dev)
    if max_steps is None:  # a budget bounds the run anyway
        check_feasible(run_cost(problem, events, n), kind, "this run", force=args.force)
    # (escape.cli.main sends Warp's start-up and module-load messages to stderr)
    result = simulate(problem, events=events, particles=particles, max_steps=max_steps,
                      device=args.device, seed=args.seed, progress=not args.json and sys.stderr.isatty())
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
    return 0
