"""``escape action``: the WKB action S in T = Z exp(S/theta)."""

from __future__ import annotations

import argparse

from .common import add_problem_args, print_json, problem_from_args


def register(sub) -> None:
    a = sub.add_parser("action", help="WKB action S of the escape (T ~ Z exp(S/theta))")
    add_problem_args(a, integrator=False)
    a.add_argument("--cumulants", choices=("all", "3"), default="all",
                   help="all cumulants of the shot noise, or the third-cumulant truncation")
    a.add_argument("--method", choices=("auto", "bvp", "shoot", "gmam"), default="auto",
                   help="solver: auto (solve_bvp, shooting decides if it fails), bvp, shoot, or "
                        "gmam (geometric minimum action method)")
    a.add_argument("--nodes", type=int, default=200,
                   help="gmam: path segments N, even >= 20 (default %(default)s)")
    a.add_argument("--json", action="store_true", help="print one JSON object")
    a.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    problem = problem_from_args(args, integrator=False)
    from .. import wkb

    if args.nodes < 20 or args.nodes % 2:
        raise ValueError(f"--nodes must be an even integer >= 20, got {args.nodes}")
    res = wkb.action(wkb.WKBParams.from_problem(problem), cumulants=args.cumulants,
                     method=args.method, gmam_nodes=args.nodes)
    if args.json:
        print_json(res.to_dict())
    elif res.exists:
        print(f"S = {res.S:.8g}  S/dU = {res.S_over_dU:.8g}  max|H| = {res.H_max:.2e}  "
              f"({res.message})")
    else:
        print(f"no connection: {res.message} (status {res.status})")
    return 0
