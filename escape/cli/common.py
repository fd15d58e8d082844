"""Pieces shared by the subcommands: problem arguments, JSON output."""

from __future__ import annotations

import argparse
import json

from ..laws import GROUP_FIELDS, LAW_FIELDS, LAW_NAMES, RAW_FIELDS, noise_from_options
from ..potential import Cubic, Washboard
from ..problem import DEFAULT_ALPHA, DEFAULT_DT, Problem, parse_sign

__all__ = ["add_command", "add_problem_args", "add_law_args", "problem_from_args", "positive_int",
           "print_json", "say", "results_to", "quiet_warp", "progress_bars", "one_line_errors"]

#: Where results go: the process's stdout while ``escape.cli.main`` sends everything else
#: (Warp's banner and module-load lines, library prints) to stderr.
_RESULTS = None


def results_to(stream) -> None:
    """Send results (``say``, ``print_json``) to ``stream``; ``None``: the current stdout."""
    global _RESULTS
    _RESULTS = stream


def quiet_warp() -> None:
    """Warp without its start-up banner and module-load lines (a command's stderr then holds
    only its own messages: progress, and one line on failure). ``ESCAPE_WARP_VERBOSE=1`` keeps
    them."""
    import os

    import warp as wp

    if os.environ.get("ESCAPE_WARP_VERBOSE", "") in ("", "0"):
        if hasattr(wp, "LOG_ERROR") and hasattr(wp.config, "log_level"):  # Warp >= 1.10
            wp.config.log_level = wp.LOG_ERROR
        wp.config.quiet = True  # older Warp


def progress_bars() -> bool:
    """Whether a command draws progress bars (tqdm, on stderr): only where stderr is a terminal.
    A log that stderr is redirected to gets the command's own lines, not thousands of bar
    updates."""
    import sys

    isatty = getattr(sys.stderr, "isatty", None)
    return bool(isatty is not None and isatty())


def one_line_errors(parser: argparse.ArgumentParser) -> None:
    """Make ``parser.error`` print one line, ``PROG: error: MESSAGE``, and exit with status 2 (no
    usage block: ``PROG --help`` has it). An invalid ``--noise`` also says how Gaussian noise is
    given, since it is no law of its own."""

    def error(message: str):
        text = " ".join(str(message).split())
        if "--noise" in text and "invalid choice" in text:
            text += " (Gaussian noise alone: --ratio 0, or --D without --lam and --rate)"
        parser.exit(2, f"{parser.prog}: error: {text}\n")

    parser.error = error


def add_command(sub, name: str, help: str, doc: str, run, **fields) -> argparse.ArgumentParser:
    """Add the subcommand ``name`` to the subparsers ``sub`` and return its parser: ``help`` is its
    line in ``escape --help``, ``run`` its handler ``(args) -> int``, and its description (``escape
    NAME --help``) is its module's docstring ``doc`` after the first paragraph (that paragraph, the
    command's headline, is for readers of the code), with ``str.format`` fields from ``fields``."""
    description = doc.split("\n\n", 1)[1]
    p = sub.add_parser(name, help=help, description=description.format(**fields) if fields else description)
    p.set_defaults(func=run)
    return p


def say(*parts) -> None:
    """Print a result line on the results stream (stdout of the command)."""
    import sys

    print(*parts, file=_RESULTS or sys.stdout, flush=True)


def add_problem_args(p: argparse.ArgumentParser, *, integrator: bool, exit_point: bool | None = None) -> None:
    """The problem's options: potential, damping, noise (both forms), sign; with ``integrator``
    the time step, scheme and precision too; ``exit_point`` (default: ``integrator``) adds
    ``--x-exit``, which the exact solver needs without the integrator."""
    g = p.add_argument_group("potential and damping")
    g.add_argument("--potential", choices=("cubic", "washboard"), default="cubic",
                   help="cubic U = a x - b x^3/3 (default) or washboard U = sin x - tilt x")
    g.add_argument("--a", type=float, default=Cubic.a, help="cubic: a (default %(default)s)")
    g.add_argument("--b", type=float, default=Cubic.b, help="cubic: b (default %(default)s)")
    g.add_argument("--tilt", type=float, default=Washboard.tilt,
                   help="washboard: tilt in (0, 1) (default %(default)s)")
    g.add_argument("--alpha", type=float, default=DEFAULT_ALPHA, help="damping (default %(default)s)")
    n = p.add_argument_group(
        "noise: either (--D, --lam, --rate) or (--theta, --ratio, --current)")
    n.add_argument("--D", type=float, help="Gaussian intensity D (force sqrt(alpha D) xi)")
    n.add_argument("--lam", type=float, help="pulse amplitude lambda (a velocity kick)")
    n.add_argument("--rate", type=float, help="pulse rate Lambda (pulses per unit model time)")
    n.add_argument("--theta", type=float, help="effective intensity alpha D + lambda^2 Lambda")
    n.add_argument("--ratio", type=float, help="shot-noise share lambda^2 Lambda / theta in [0,1]")
    n.add_argument("--current", type=float, help="bias I = kappa_1 (Poisson: lambda Lambda)")
    add_law_args(n)
    n.add_argument("--sign", required=True, help="+ (pulses towards the barrier) or -")
    i = p.add_argument_group("integrator") if integrator else None
    if i is not None:
        i.add_argument("--dt", type=float, default=DEFAULT_DT,
                       help="time step in model time units (default %(default)s)")
    if integrator if exit_point is None else exit_point:
        (i or p.add_argument_group("exit")).add_argument(
            "--x-exit", type=float, default=None,
            help="exit point past the barrier (default x_max + (x_max - x_min))")
    if i is not None:
        i.add_argument("--scheme", choices=("count", "exact"), default="count",
                       help="shot noise: Poisson count per step (the paper's) or exact pulse times "
                            "(default %(default)s)")
        i.add_argument("--precision", choices=("float32", "float64"), default="float32",
                       help="floating-point type of the particle state; time is an integer step "
                            "count either way (default %(default)s)")


def add_law_args(n, *, raw: bool = True) -> None:
    """The law options ``--noise``, ``--back-ratio``, ``--transmission`` (and, with ``raw``,
    ``--rate-back``) on the argument group ``n``."""
    n.add_argument("--noise", choices=LAW_NAMES, default=None,
                   help="shot-noise law: poisson (default), bipoisson (pulses +lam at --rate and -lam "
                        "at --rate-back), exponential (amplitudes Exp(mean --lam)), binomial (attempts "
                        "at frequency --rate, each a pulse with probability --transmission)")
    n.add_argument("--back-ratio", type=float, dest="back_ratio",
                   help="bipoisson: back ratio q = rate_back/rate in [0, 1)")
    n.add_argument("--transmission", type=float, help="binomial: transmission tau in (0, 1)")
    if raw:
        n.add_argument("--rate-back", type=float, dest="rate_back",
                       help="bipoisson, raw form: rate of the pulses -lam (< --rate)")


def problem_from_args(args: argparse.Namespace, *, integrator: bool = True) -> Problem:
    """Build (and so validate) the ``Problem`` the arguments describe; ``ValueError`` if bad."""
    if args.potential == "cubic":
        potential = Cubic(a=args.a, b=args.b)
    else:
        potential = Washboard(tilt=args.tilt)
    options = {k: getattr(args, k) for k in RAW_FIELDS + GROUP_FIELDS + LAW_FIELDS}
    noise = noise_from_options(options, alpha=args.alpha, label=lambda k: "--" + k.replace("_", "-"))
    kw = {"potential": potential, "alpha": args.alpha, "sign": parse_sign(args.sign)}
    if integrator:
        kw.update(dt=args.dt, scheme=args.scheme, precision=args.precision)
    if getattr(args, "x_exit", None) is not None:
        kw["x_exit"] = args.x_exit
    return Problem.from_noise(noise, **kw)


def positive_int(name: str, value) -> int:
    if value is None:
        return None
    if value <= 0:
        raise ValueError(f"{name} must be an integer > 0, got {value}")
    return value


def print_json(obj) -> None:
    """Print one JSON object (NumPy scalars as numbers, non-finite floats as null)."""
    from .._json import jsonable

    say(json.dumps(jsonable(obj, nonfinite_as_null=True)))
