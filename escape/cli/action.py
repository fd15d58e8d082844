"""``escape action``: the WKB action S in T = Z exp(S/theta).

The WKB action S of T = Z exp(S/theta): the heteroclinic orbit of the 4-D Hamiltonian system from
the well bottom to the barrier top, with all cumulants of the shot noise or their third-cumulant
truncation. S depends on alpha, alpha D/theta, lam/theta and I only; theta sets the scale (the
groups --theta --ratio --current, or --D --lam --rate). Prints S and S/DeltaU (DeltaU = U(x_max) -
U(x_min)); exit 0 for a connection or for none (a physical result), 1 when the solver failed, 2 for
bad input.
"""

from __future__ import annotations

import argparse
import sys

from .common import add_command, add_problem_args, print_json, problem_from_args, say


def register(sub) -> None:
    a = add_command(sub, "action", "WKB action S of the escape (T ~ Z exp(S/theta))", __doc__, run)
    add_problem_args(a, integrator=False)
    a.add_argument("--cumulants", choices=("all", "3"), default="all",
                   help="all cumulants of the shot noise, or the third-cumulant truncation "
                        "(default %(default)s)")
    a.add_argument("--method", choices=("auto", "bvp", "shoot", "gmam"), default="auto",
                   help="solver: auto (solve_bvp, shooting decides if it fails), bvp, shoot, or "
                        "gmam (geometric minimum action method) (default %(default)s)")
    a.add_argument("--nodes", type=int, default=200,
                   help="gmam: path segments N, even >= 20 (default %(default)s)")
    a.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    problem = problem_from_args(args, integrator=False)
    from .. import wkb

    if args.nodes < 20 or args.nodes % 2:
        raise ValueError(f"--nodes must be an even integer >= 20, got {args.nodes}")
    res = wkb.action(wkb.WKBParams.from_problem(problem), cumulants=args.cumulants,
                     method=args.method, gmam_nodes=args.nodes)
    failed = not res.exists and res.status != wkb.STATUS_NO_CONNECTION
    if args.json:
        print_json(res.to_dict())
    elif res.exists:
        err = f" +- {res.info['err'] / res.params.delta_U:.1e}" if "err" in res.info else ""  # gmam
        say(f"S = {res.S:.8g}  S/dU = {res.S_over_dU:.8g}{err}  max|H| = {res.H_max:.2e}  "
              f"({res.message})")
    elif not failed:
        say(f"{res.message} (status {res.status})")
    if failed:
        print(f"escape: {res.message} (status {res.status})", file=sys.stderr)
        return 1
    return 0
