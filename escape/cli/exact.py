"""``escape exact``: the exact mean escape time from the backward equation (``escape.mfpt``).

The mean escape time T(x_min, 0) of a renewal run (the simulation's T in the limit dt -> 0, without
sampling noise), from the backward (Pontryagin) equation of x'' + alpha x' + U'(x) = sqrt(alpha D)
xi + s (zeta - I) solved on three phase-space grids of --n points per thermal width and extrapolated
to zero spacing (second order, Richardson); T_err is the extrapolation's spread, widened where the
grids do not show second order. Range of validity: the poisson and bipoisson laws only (the
exponential law's pulse integral and the binomial law's attempt clock do not fit the grid). It
converges where the noise diffuses or the pulses are short against the thermal width sqrt(theta/(2
alpha)): mixed noise and moderate pulses, solved to DeltaU/theta = 13 (Gaussian), 12 (r = 0.3) and 8
(pure shot noise) in docs/results.md. Pure shot noise whose pulses span several thermal widths (s =
-, 1/I >= 90) did not converge on any grid that fits in 23 GB: there the order reported leaves
1.8-2.7 and T_err is wide. The cost grows like n^2 times the well's width in thermal widths; on a
2-core CPU at DeltaU/theta = 3 (Gaussian) --n 6,8,12 takes seconds (T to 0.1%), the default n 2-3
minutes (451,066 unknowns, T to 1e-5), and DeltaU/theta = 8 tens of minutes and 12-15 GB; a finest
grid of more than {max_unknowns:,} unknowns is refused unless --force. The integrator options of
'escape simulate' (--dt, --scheme, --precision) do not enter. T in model time units.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

from .common import add_command, add_problem_args, print_json, problem_from_args, say

#: The finest grid solved without --force: docs/results.md measured 663,366 unknowns at 12.2 GB
#: and 525 s on the 2-core CPU (the sparse LU's fill grows faster than the grid).
MAX_UNKNOWNS = 700_000


def register(sub) -> None:
    from ..mfpt import DEFAULT_K, DEFAULT_N

    e = add_command(sub, "exact",
                    "exact mean escape time T from the backward equation (no time step, no sampling)",
                    __doc__, run, max_unknowns=MAX_UNKNOWNS)
    add_problem_args(e, integrator=False, exit_point=True)
    g = e.add_argument_group("grids")
    g.add_argument("--n", default=",".join(map(str, DEFAULT_N)), metavar="N1,N2,N3",
                   help="points per thermal width of the three grids, increasing integers >= 4 "
                        "(default %(default)s)")
    g.add_argument("--K", type=float, default=DEFAULT_K,
                   help="the grid's reach, in units of theta/(2 alpha) of energy (default %(default)s)")
    g.add_argument("--force", action="store_true",
                   help=f"solve even where the finest grid exceeds {MAX_UNKNOWNS:,} unknowns")
    e.add_argument("--json", action="store_true", help="print one JSON object")


def _grid_points(text: str) -> tuple[int, int, int]:
    try:
        n = tuple(int(k) for k in str(text).split(","))
    except ValueError:
        n = ()
    if len(n) != 3 or not (4 <= n[0] < n[1] < n[2]):
        raise ValueError(f"--n must be three increasing integers >= 4 separated by commas, got {text!r}")
    return n


def run(args: argparse.Namespace) -> int:
    from .. import mfpt

    problem = problem_from_args(args, integrator=False)
    n = _grid_points(args.n)
    if not (math.isfinite(args.K) and args.K > 0):
        raise ValueError(f"--K must be finite and > 0, got {args.K:g}")
    if problem.law not in mfpt.LAWS:
        mfpt.mfpt(problem)  # raises the solver's one line: which laws, and why not this one
    size = math.prod(mfpt.make_grid(problem, n[2], args.K).shape)
    if size > MAX_UNKNOWNS and not args.force:
        raise ValueError(f"the finest grid (--n {n[2]}) has {size:,} unknowns, more than {MAX_UNKNOWNS:,} "
                         f"(DeltaU/theta = {problem.delta_U / problem.theta:.3g}), beyond what was measured "
                         "(663,366 unknowns: 525 s and 12.2 GB); lower --n or --K, or --force")
    print(f"escape: solving the backward equation on three grids, the finest {size:,} unknowns",
          file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    res = mfpt.mfpt(problem, n=n, K=args.K)
    wall = time.perf_counter() - t0
    second = mfpt.ORDER_BAND[0] <= res.order <= mfpt.ORDER_BAND[1]
    if args.json:
        print_json({**res.to_dict(), "second_order": bool(second), "wall_s": wall,
                    "theta": problem.theta, "delta_U_over_theta": problem.delta_U / problem.theta,
                    "problem": problem.to_dict()})
        return 0
    order = f"order {res.order:.2f}" + ("" if second else " (not second order: T_err widened)")
    say(f"T = {res.T:.8g} +/- {res.T_err:.2g}  (exact, dt -> 0: grids of "
        f"{', '.join(f'{k:.4g}' for k in res.n)} points per thermal width, {res.unknowns[-1]:,} unknowns "
        f"the finest, {order}, {wall:.1f} s)")
    return 0
