"""``escape infer DATA``: the noise's cumulants from measured escape rates (``escape.infer``).

Fit measured escape counts (escapes in an observed time, both signs of the noise current) with T = Z
exp(S/(theta_scale theta)): the Poisson likelihood of the counts, WKB actions S of three noise
models (gaussian; third: the third-cumulant truncation with a free F3 = kappa_1 kappa_3/kappa_2^2;
all: every cumulant of the law, its shape q or tau, or F3 for poisson and exponential), the
prefactors Z profiled out. Prints the estimates with 95% profile-likelihood intervals, the model
comparison (likelihood ratio, AIC) and the goodness of fit. DATA: a CSV file (format in
docs/inference.md) or an escape archive. The WKB tables take ~10 s per setup; --tables keeps them.
Exit status: 0 with the estimates; 2 for bad input (a missing column, negative counts, one sign
only, a setup that cannot identify a parameter), with one line and nothing written.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from .common import add_command, print_json, say


def register(sub) -> None:
    a = add_command(sub, "infer",
                    "the noise's 2nd and 3rd cumulants (or its law's shape) from measured escape rates",
                    __doc__, run)
    a.add_argument("data", help="CSV file (docs/inference.md) or archive written by 'escape sweep'")
    a.add_argument("--prefactor", choices=("common", "per-sign", "given"), default="common",
                   help="common: one free log Z for every point (default); per-sign: one per sign (the "
                        "asymmetry from the slopes only); given: the points' log_Z, log_Z_err columns")
    a.add_argument("--barrier", choices=("none", "common", "per-sign"), default="none",
                   help="finite-barrier term c theta/DeltaU in log Z: none (default), one free c, or a "
                        "free c per sign (the systematic at 10^6+ escapes a point; needs 3+ theta a sign)")
    a.add_argument("--theta-known", action="store_true",
                   help="the nominal theta is the effective temperature (theta_scale = 1 fixed)")
    a.add_argument("--z-asym-err", type=float, default=0.0, metavar="E",
                   help="prefactor common: prior width of log(Z+/Z-) (default 0: Z+ = Z-)")
    a.add_argument("--wkb-err", type=float, default=None, metavar="D",
                   help="relative error of the WKB action at the data's barriers, added to theta_scale "
                        "(default 0.01, the -0.9%% finite-barrier offset of docs/results.md)")
    a.add_argument("--model", choices=("all", "third"), default="all",
                   help="the model whose parameters are the estimates (default %(default)s)")
    a.add_argument("--first-order", action="store_true",
                   help="the third model from first-order perturbation theory (no WKB solves)")
    a.add_argument("--f3-max", type=float, default=None, help="tabulated |F3| range (default 2.5)")
    a.add_argument("--tables", default=None, metavar="JSON",
                   help="cache of the WKB tables: read, and updated after a successful fit")
    a.add_argument("--plot", default=None, metavar="OUT.png", help="figure of the data against the fits")
    a.add_argument("--json", action="store_true",
                   help="print one JSON object: estimates, model_comparison, goodness_of_fit, models, ...")


def _read(path: str):
    from ..infer import read_archive, read_csv

    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{path}: no such file" + (" (a directory)" if p.is_dir() else ""))
    with open(p, "rb") as fh:
        head = fh.read(8)
    if head == b"\x89HDF\r\n\x1a\n":
        return read_archive(path)
    return read_csv(path)


def _fmt(v):
    return "nan" if v is None or not math.isfinite(v) else f"{v:.5g}"


def _interval_text(e):
    opened = e.get("open", [])
    lo = ("<=" if "lo" in opened else "") + _fmt(e["lo"])
    hi = ("(edge) " if "hi" in opened else "") + _fmt(e["hi"])
    return f"{_fmt(e['value'])}  [{lo}, {hi}]"


def format_result(res: dict) -> str:
    """The text report of :func:`escape.infer.infer`."""
    lines = [f"{res['points']} points, law {res['law']}, {res['escapes']} escapes; "
             f"prefactor {res['prefactor']}" + (" (theta known)" if res["theta_known"] else "")
             + (f", barrier term {res['barrier']}" if res.get("barrier", "none") != "none" else "")]
    est_model = res["goodness_of_fit"]["model"]
    lines.append(f"estimates ({est_model} model, 95% profile-likelihood intervals):")
    for k, e in res["estimates"].items():
        lines.append(f"  {k:12s} {_interval_text(e)}")
    lines.append("models:      k  deviance  dof  p_fit     AIC   dAIC  parameters")
    cmp = res["model_comparison"]
    for m, r in res["models"].items():
        par = ", ".join(f"{k} {_fmt(v['value'])}" for k, v in r["params"].items())
        p = "-" if r["p_value"] is None else f"{r['p_value']:.3g}"
        lines.append(f"  {m:9s} {r['k']:2d} {r['deviance']:9.3f} {r['dof']:4d}  {p:7s} {r['aic']:8.2f} "
                     f"{cmp['delta_aic'][m]:6.2f}  {par}")
    for k, v in cmp["likelihood_ratio"].items():
        p = " (not nested: the AIC decides)" if v["p_value"] is None else f", p = {v['p_value']:.3g}"
        lines.append(f"likelihood ratio {k.replace('_', ' ')}: {v['statistic']:.3f}{p}")
    tied = cmp["not_told_apart"]
    lines.append(f"preferred by AIC: {cmp['preferred']}" + (
        f" (not told apart, dAIC < 2: {', '.join(tied)})" if len(tied) > 1 else ""))
    g = res["goodness_of_fit"]
    pg = "no dof left" if g["p_value"] is None else f"p = {g['p_value']:.3g}"
    lines.append(f"goodness of fit ({g['model']}): deviance {g['deviance']:.3f} on {g['dof']} dof, {pg}")
    sy = res["systematics"]
    extra = "".join(f"; {k} = {_fmt(v)}" for k, v in sy.items() if k.startswith("d"))
    lines.append(f"systematics: S/theta {sy['S_over_theta'][0]:.3g}-{sy['S_over_theta'][1]:.3g}{extra}; "
                 f"WKB error {100 * res['wkb_err']:g}% in theta_scale")
    for k in ("warning", "warning_barrier"):
        if k in sy:
            lines.append(f"warning: {sy[k]}")
    return "\n".join(lines)


def plot(res: dict, out: str) -> None:
    """``log T`` against ``1/theta`` per sign: the data (1/sqrt(n) errors) and the fitted models."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    inf, fits = res["_inference"], res["_fits"]
    dU = inf.points[0].potential.delta_U
    fig, (ax, ar) = plt.subplots(1, 2, figsize=(10, 4.2))
    x = dU / inf.theta
    pos = inf.n > 0
    logT = np.where(pos, np.log(inf.t / np.maximum(inf.n, 1)), np.nan)
    err = 1.0 / np.sqrt(np.maximum(inf.n, 1))
    colors = {1: "C3", -1: "C0", 0: "0.4"}
    for s, lab in ((1, "s = +1"), (-1, "s = -1"), (0, "Gaussian control")):
        sel = (inf.sign == s) & pos
        if sel.any():
            ax.errorbar(x[sel], logT[sel], err[sel], fmt="o", color=colors[s], label=lab, ms=4)
    styles = {"all": "-", "third": "--", "gaussian": ":"}
    order = np.argsort(x)
    for m, f in fits.items():
        T = inf.expected_T(m, f.x, f.nu)
        for s in (1, -1, 0):
            sel = order[inf.sign[order] == s]
            if sel.size:
                ax.plot(x[sel], np.log(T[sel]), styles[m], color=colors[s], lw=1,
                        label=f"{m} model" if s == 1 else None)
        ar.plot(x[pos], (logT[pos] - np.log(T[pos])) / err[pos], ls="none",
                marker={"all": "o", "third": "s", "gaussian": "x"}[m], label=m, ms=4)
    ax.set_xlabel("DeltaU / theta (nominal)")
    ax.set_ylabel("log T (model time units)")
    ax.legend(fontsize=8)
    ar.axhline(0, color="k", lw=0.5)
    ar.set_xlabel("DeltaU / theta (nominal)")
    ar.set_ylabel("(log T_data - log T_model) / (1/sqrt(n))")
    ar.legend(fontsize=8)
    e = res["estimates"]
    ax.set_title(", ".join(f"{k} = {v['value']:.4g}" for k, v in e.items()), fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    from ..infer import TableCache, infer
    from ..infer._api import WKB_ERR

    for name in ("plot", "tables"):
        path = getattr(args, name)
        if path is not None and not Path(path).resolve().parent.is_dir():
            raise ValueError(f"--{name}: folder of {path} does not exist")
    if args.plot is not None and not args.plot.lower().endswith(".png"):
        raise ValueError(f"--plot must name a .png file, got {args.plot}")
    wkb_err = WKB_ERR if args.wkb_err is None else args.wkb_err
    for name, v in (("--z-asym-err", args.z_asym_err), ("--wkb-err", wkb_err)):
        if not (math.isfinite(v) and v >= 0):
            raise ValueError(f"{name} must be finite and >= 0, got {v}")
    f3 = {}
    if args.f3_max is not None:
        if not (math.isfinite(args.f3_max) and args.f3_max > 0):
            raise ValueError(f"--f3-max must be > 0, got {args.f3_max}")
        f3["f3_max"] = args.f3_max
    points = _read(args.data)
    cache = TableCache(args.tables)
    from ..infer import Inference

    inf = Inference(points, prefactor=args.prefactor, theta_known=args.theta_known,
                    z_asym_err=args.z_asym_err, cache=cache, first_order=args.first_order,
                    barrier=args.barrier, **f3)
    res = infer(points, prefactor=args.prefactor, theta_known=args.theta_known, z_asym_err=args.z_asym_err,
                wkb_err=wkb_err, estimate=args.model, tables=inf.tables, barrier=args.barrier)
    if args.plot is not None:
        plot(res, args.plot)
    cache.save()
    if args.json:
        print_json({k: v for k, v in res.items() if not k.startswith("_")})
    else:
        say(format_result(res))
    return 0
