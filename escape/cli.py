"""Command line: ``escape simulate``, ``escape action`` (and more as they land).

Every input is validated into a ``Problem`` before anything runs or is written; a bad value
prints one line ``escape: error: ...`` and exits with status 2.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from .potential import Cubic, Washboard
from .problem import DEFAULT_DT, Problem, parse_sign

__all__ = ["main", "build_parser", "problem_from_args"]


class _Fail(Exception):
    """A usage error to report in one line (exit status 2)."""


def _add_problem_args(p: argparse.ArgumentParser, *, integrator: bool) -> None:
    g = p.add_argument_group("potential and damping")
    g.add_argument("--potential", choices=("cubic", "washboard"), default="cubic",
                   help="cubic U = a x - b x^3/3 (default) or washboard U = sin x - tilt x")
    g.add_argument("--a", type=float, default=Cubic.a, help="cubic: a (default %(default)s)")
    g.add_argument("--b", type=float, default=Cubic.b, help="cubic: b (default %(default)s)")
    g.add_argument("--tilt", type=float, default=Washboard.tilt,
                   help="washboard: tilt in (0, 1) (default %(default)s)")
    g.add_argument("--alpha", type=float, default=0.5, help="damping (default %(default)s)")
    n = p.add_argument_group(
        "noise: either (--D, --lam, --rate) or (--theta, --ratio, --current)")
    n.add_argument("--D", type=float, help="Gaussian intensity D (force sqrt(alpha D) xi)")
    n.add_argument("--lam", type=float, help="pulse amplitude lambda")
    n.add_argument("--rate", type=float, help="pulse rate Lambda")
    n.add_argument("--theta", type=float, help="effective intensity alpha D + lambda^2 Lambda")
    n.add_argument("--ratio", type=float, help="shot-noise share lambda^2 Lambda / theta in [0,1]")
    n.add_argument("--current", type=float, help="bias I = lambda Lambda")
    n.add_argument("--sign", required=True, help="+ (pulses towards the barrier) or -")
    if integrator:
        i = p.add_argument_group("integrator")
        i.add_argument("--dt", type=float, default=DEFAULT_DT, help="time step (default %(default)s)")
        i.add_argument("--x-exit", type=float, default=None,
                       help="exit point past the barrier (default x_max + (x_max - x_min))")
        i.add_argument("--scheme", choices=("count", "exact"), default="count",
                       help="shot noise: Poisson count per step (paper) or exact pulse times")
        i.add_argument("--precision", choices=("float32", "float64"), default="float32")


def problem_from_args(args: argparse.Namespace, *, integrator: bool = True) -> Problem:
    """Build (and so validate) the ``Problem`` the arguments describe; ``ValueError`` if bad."""
    if args.potential == "cubic":
        potential = Cubic(a=args.a, b=args.b)
    else:
        potential = Washboard(tilt=args.tilt)
    raw = {"D": args.D, "lam": args.lam, "rate": args.rate}
    grp = {"theta": args.theta, "ratio": args.ratio, "current": args.current}
    have_raw = any(v is not None for v in raw.values())
    have_grp = any(v is not None for v in grp.values())
    if have_raw and have_grp:
        raise ValueError("give the noise either as --D/--lam/--rate or as --theta/--ratio/--current")
    if not (have_raw or have_grp):
        raise ValueError("no noise given: use --D/--lam/--rate or --theta/--ratio/--current")
    kw = {"potential": potential, "alpha": args.alpha, "sign": parse_sign(args.sign)}
    if integrator:
        kw.update(dt=args.dt, x_exit=args.x_exit, scheme=args.scheme, precision=args.precision)
    if have_grp:
        if args.theta is None or args.ratio is None:
            raise ValueError("--theta and --ratio are both needed (and --current when ratio > 0)")
        return Problem.from_groups(args.theta, args.ratio, args.current, **kw)
    return Problem(D=args.D or 0.0, lam=args.lam or 0.0, rate=args.rate or 0.0, **kw)


def _positive_int(name: str, value) -> int:
    if value is None:
        return None
    if value <= 0:
        raise ValueError(f"{name} must be an integer > 0, got {value}")
    return value


# --------------------------------------------------------------------------- simulate
def _cmd_simulate(args: argparse.Namespace) -> int:
    problem = problem_from_args(args)
    events = _positive_int("--events", args.events)
    particles = _positive_int("--particles", args.particles)
    max_steps = _positive_int("--max-steps", args.max_steps)
    if args.seed is not None and args.seed < 0:
        raise ValueError(f"--seed must be an integer >= 0, got {args.seed}")
    from . import archive
    from .simulate import simulate

    if args.out is not None:
        archive.check_writable(args.out)
    result = simulate(problem, events=events, particles=particles, max_steps=max_steps,
                      device=args.device, seed=args.seed, progress=not args.json)
    run_id = None
    if args.out is not None:
        run_id = archive.append_run(args.out, result)
    summary = result.summary()
    if run_id is not None:
        summary["archive"] = {"file": str(args.out), "run": run_id}
    if args.json:
        print(json.dumps(summary, default=_json_default))
    else:
        print(f"T = {result.mean_time:.6g} +/- {result.stderr:.3g}  "
              f"({result.events} escapes, {result.censored} censored, naive mean "
              f"{result.naive_mean:.6g}, {result.particle_steps:.3e} particle-steps in "
              f"{result.wall_s:.2f} s on {result.device})")
        if run_id is not None:
            print(f"written to {args.out} as {run_id}")
    return 0


# --------------------------------------------------------------------------- action
def _cmd_action(args: argparse.Namespace) -> int:
    problem = problem_from_args(args, integrator=False)
    from . import wkb

    res = wkb.action(wkb.WKBParams.from_problem(problem), cumulants=args.cumulants)
    out = res.to_dict()
    if args.json:
        print(json.dumps(out, default=_json_default))
    else:
        if res.exists:
            print(f"S = {res.S:.8g}  S/dU = {res.S_over_dU:.8g}  max|H| = {res.H_max:.2e}  "
                  f"({res.message})")
        else:
            print(f"no connection: {res.message} (status {res.status})")
    return 0


def _json_default(o):
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, float) and not math.isfinite(o):
        return None
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="escape",
        description="Noise-induced escape under Poisson shot noise: simulation and WKB theory.")
    sub = parser.add_subparsers(dest="command", required=True)

    s = sub.add_parser("simulate", help="simulate escapes; print T and optionally archive them")
    _add_problem_args(s, integrator=True)
    r = s.add_argument_group("run")
    r.add_argument("--events", type=int, required=True, help="escapes to record")
    r.add_argument("--particles", type=int, default=None,
                   help="parallel particles (default: chosen for the device)")
    r.add_argument("--max-steps", type=int, default=None,
                   help="budget of particle-steps (default: unlimited)")
    r.add_argument("--device", choices=("auto", "cpu", "cuda"), default="auto")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--out", default=None, help="HDF5 archive to append the run to")
    r.add_argument("--json", action="store_true", help="print one JSON object")
    s.set_defaults(func=_cmd_simulate)

    a = sub.add_parser("action", help="WKB action S of the escape (T ~ Z exp(S/theta))")
    _add_problem_args(a, integrator=False)
    a.add_argument("--cumulants", choices=("all", "3"), default="all",
                   help="all cumulants of the shot noise, or the third-cumulant truncation")
    a.add_argument("--json", action="store_true", help="print one JSON object")
    a.set_defaults(func=_cmd_action)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ValueError as exc:
        print(f"escape: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("escape: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
