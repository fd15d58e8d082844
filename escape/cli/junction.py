"""``escape junction``: a junction in SI units, its dimensionless problem and its theory rates
(:mod:`escape.junction_theory`).

Map a current-biased Josephson junction (RCSJ: critical current Ic, capacitance C, shunt R or
quality factor Q0 = omega_p0 R C, temperature T, bias s = I_b/Ic) and a noise source (mean current
I_N, its law and sign) to the dimensionless problem that escape simulate and escape action take (the
washboard U = sin x - s x, time in units of 1/omega_p0, energy in E_J = hbar Ic/2e;
docs/junction.md), and print the theory: the escape rate in s^-1 for +I_N and -I_N (WKB action with
the Mel'nikov-Meshkov prefactor) and the mean switching current and histogram width of a bias ramp
(Fulton-Dunkleberger). The bias s is the whole mean current through the junction over Ic, the noise
source's included.
"""

from __future__ import annotations

import argparse
import sys

from .common import add_command, add_law_args, print_json, say


def register(sub) -> None:
    j = add_command(sub, "junction", "a current-biased Josephson junction in SI units: its problem and rates",
                    __doc__, run)
    g = j.add_argument_group("junction (SI units)")
    g.add_argument("--Ic", type=float, required=True, help="critical current (A)")
    g.add_argument("--C", type=float, required=True, help="capacitance (F)")
    d = g.add_mutually_exclusive_group(required=True)
    d.add_argument("--R", type=float, help="shunt resistance (Ohm)")
    d.add_argument("--Q", type=float, help="quality factor at zero bias, Q0 = omega_p0 R C (instead of --R)")
    g.add_argument("--T", type=float, required=True, help="temperature of the shunt (K)")
    g.add_argument("--bias", type=float, required=True,
                   help="s = I_b/Ic in (0, 1): the mean current through the junction over Ic")
    n = j.add_argument_group("noise source")
    n.add_argument("--noise-current", type=float, default=0.0, dest="noise_current",
                   help="its mean current I_N (A); 0 (default): the shunt's Johnson noise alone")
    add_law_args(n, raw=False)
    n.add_argument("--charge", type=float, default=1.0,
                   help="pulse charge in units of e (the mean charge for exponential; for poisson the "
                        "Fano factor) (default %(default)s: a tunnel junction)")
    n.add_argument("--sign", default="+",
                   help="+ (the noise current flows along the bias, default) or -")
    t = j.add_argument_group("theory")
    t.add_argument("--ramp", type=float, default=None,
                   help="bias ramp dI/dt (A/s) of the switching histogram (default: 100 Ic per second)")
    t.add_argument("--no-histogram", action="store_true", help="skip the ramp's histogram")
    t.add_argument("--cumulants", choices=("all", "3"), default="all",
                   help="WKB: all cumulants of the shot noise or the third-cumulant truncation")
    t.add_argument("--wkb-nodes", type=int, default=3,
                   help="WKB solves per sign across the histogram's window (default %(default)s)")
    j.add_argument("--json", action="store_true", help="print one JSON object")


def junction_from_args(args: argparse.Namespace):
    from ..junction import Junction

    kw = {k: getattr(args, k) for k in ("Ic", "C", "R", "Q", "T", "bias", "noise_current", "charge",
                                        "back_ratio", "transmission", "sign")}
    if args.noise is not None:
        kw["noise"] = args.noise
    return Junction(**kw)


def simulate_fields(problem) -> dict:
    """The problem as the options of ``escape simulate`` (their names without ``--``)."""
    d = {"potential": problem.potential.name, **{k: v for k, v in problem.potential.to_dict().items()
                                                 if k != "name"},
         "alpha": problem.alpha, "D": problem.D, "lam": problem.lam, "rate": problem.rate,
         "sign": "+" if problem.sign > 0 else "-"}
    if problem.law != "poisson":
        d["noise"] = problem.law
        if problem.law == "bipoisson":
            d["rate_back"] = problem.rate_back
        elif problem.law == "binomial":
            d["transmission"] = problem.transmission
    return d


def simulate_args(fields: dict) -> list[str]:
    """``fields`` as a command line of ``escape simulate`` (``--events`` left to the user)."""
    out = []
    for k, v in fields.items():
        if k in ("lam", "rate") and v == 0.0:
            continue
        out += ["--" + k.replace("_", "-"), v if isinstance(v, str) else repr(float(v))]
    return out


def run(args: argparse.Namespace) -> int:
    junction = junction_from_args(args)
    if args.wkb_nodes < 2:
        raise ValueError(f"--wkb-nodes must be an integer >= 2, got {args.wkb_nodes}")
    ramp = 100.0 * junction.Ic if args.ramp is None else args.ramp
    if not (ramp > 0 and ramp < float("inf")):
        raise ValueError(f"--ramp must be finite and > 0 (A/s), got {args.ramp}")
    from .. import junction_theory as th

    out = {**junction.describe(), "junction": junction.to_dict()}
    prob = simulate_fields(junction.problem())
    out["problem"] = prob
    out["simulate_args"] = simulate_args(prob)
    out["problem_cubic"] = simulate_fields(junction.problem("cubic"))
    shot = junction.noise_current > 0
    if shot:
        p = junction.problem()
        out["delta_U_over_kT_eff"] = 2 * p.alpha * p.delta_U / p.theta
        out["kT_eff_over_E_J"] = p.theta / (2 * p.alpha)
    out["prefactor"] = th.PREFACTOR
    if shot and not args.json:
        print("escape junction: solving the WKB actions (seconds to minutes) ...", file=sys.stderr)
    signs = (1, -1) if shot else (1,)
    for sg in signs:
        r = th.rate(junction, sign=sg, cumulants=args.cumulants)
        key = "plus" if sg > 0 else "minus"
        out[f"rate_{key}"] = r["rate"]
        out[f"S_over_theta_{key}"] = r["S_over_theta"]
        out[f"action_{key}"] = r["note"]
    if not shot:
        out["rate_minus"] = out["rate_plus"]
        out["rate"] = out["rate_plus"]
    hist = None
    if not args.no_histogram:
        hist = th.switching_histogram(junction, ramp, signs=signs, nodes=args.wkb_nodes,
                                      cumulants=args.cumulants)
        out["histogram"] = hist
    notes = []
    if junction.bias < junction.retrapping_bias:
        notes.append(f"s = {junction.bias:g} < 4/(pi Q0) = {junction.retrapping_bias:.3g}: an escaped "
                     "junction is retrapped (phase diffusion); the rate is an escape rate, not a "
                     "switching rate")
    out["notes"] = notes
    if args.json:
        print_json(out)
        return 0
    _print(junction, out, hist, shot)
    return 0


def _si(v: float, unit: str) -> str:
    """``v`` with an SI prefix."""
    import math

    if v == 0 or not math.isfinite(v):
        return f"{v:g} {unit}"
    for f, p in ((1e9, "G"), (1e6, "M"), (1e3, "k"), (1.0, ""), (1e-3, "m"), (1e-6, "u"), (1e-9, "n"),
                 (1e-12, "p"), (1e-15, "f")):
        if abs(v) >= f:
            return f"{v / f:.4g} {p}{unit}"
    return f"{v:.4g} {unit}"


def _print(j, out, hist, shot) -> None:
    say(f"junction: Ic = {_si(j.Ic, 'A')}, C = {_si(j.C, 'F')}, R = {_si(j.resistance, 'Ohm')}, "
        f"T = {_si(j.T, 'K')}, bias s = {j.bias:g} (I = {_si(j.bias * j.Ic, 'A')})")
    if shot:
        law = j.noise + (f", back_ratio {j.back_ratio:g}" if j.back_ratio is not None else "") + \
            (f", transmission {j.transmission:g}" if j.transmission is not None else "")
        say(f"noise source: I_N = {_si(j.noise_current, 'A')} ({law}, charge {j.charge:g} e, sign "
            f"{'+' if j.sign > 0 else '-'}); a bias source beside it delivers {_si(j.source_bias, 'A')}")
    say(f"scales: omega_p0 = {j.omega_p0:.4g} rad/s, omega_p(s) = {j.omega_p:.4g} rad/s "
        f"(f_p = {_si(out['f_p'], 'Hz')}), Q0 = {j.Q0:.4g}, Q(s) = {j.Q_bias:.4g}, "
        f"E_J/k_B = {j.E_J_over_k:.4g} K, time unit 1/omega_p0 = {_si(j.time_unit, 's')}")
    say(f"barrier: DeltaU/kT = {out['delta_U_over_kT']:.4g} (washboard), {out['delta_U_cubic_over_kT']:.4g} "
        f"(cubic, leading order)" + (f"; over kT_eff = theta/(2 alpha): {out['delta_U_over_kT_eff']:.4g}"
                                      if shot else ""))
    say("problem: escape simulate " + " ".join(out["simulate_args"]) + " --events N")
    if shot:
        rp, rm = out["rate_plus"], out["rate_minus"]
        say(f"rate: Gamma(+I_N) = {rp:.4g} s^-1, Gamma(-I_N) = {rm:.4g} s^-1, "
            f"Gamma(-)/Gamma(+) - 1 = {rm / rp - 1:.4g}  ({out['action_plus']})")
    else:
        say(f"rate: Gamma = {out['rate_plus']:.4g} s^-1 (mean time {1 / out['rate_plus']:.4g} s; "
            "S = 2 alpha DeltaU)")
    say(f"  prefactor: {out['prefactor']}")
    if hist is not None:
        say(f"ramp dI/dt = {hist['ramp_A_per_s']:.4g} A/s (Fulton-Dunkleberger with these rates):")
        for key, label in (("plus", "+I_N"), ("minus", "-I_N")) if shot else (("plus", ""),):
            h = hist[key]
            if h is None:
                say(f"  {label}: no WKB action across the window")
                continue
            say(f"  {label + ': ' if label else ''}mean switching current {_si(h['mean_A'], 'A')} "
                f"(s = {h['mean_bias']:.5g}), width (std) {_si(h['std_A'], 'A')}, DeltaU/kT_eff there "
                f"{h['delta_U_over_kT_eff']:.3g}")
    for note in out["notes"]:
        say("note: " + note)
