"""What can be said of an archive without a sweep spec (``escape simulate --out``): its runs.

``escape.analysis`` fits the constrained scans a sweep spec defines. An archive written by
``escape simulate --out`` holds runs and no spec: one run per problem, in general. Then there is
no scan to fit, and what can be said is each run's ``T`` with its error beside the WKB action
``S`` of its problem and the prefactor that action implies, ``Z = T exp(-S/theta)``. Runs that
share every parameter but ``theta`` (the groups ``alpha D/theta``, ``lam/theta`` and ``I``, the
sign, the potential, the integrator) do form a constrained scan, and get the straight line
``log T = log Z + S/theta`` of ``escape.fit.fit_scaling`` (no finite-barrier fit: a handful of
runs cannot rank its models).

``brief(problem)`` is the one-line description of a problem that ``escape info`` prints too.
"""

from __future__ import annotations

import math

import numpy as np

from ..potential import Cubic
from ..problem import DEFAULT_ALPHA, DEFAULT_DT, Problem

__all__ = ["brief", "scan_key", "runs_analysis", "format_runs"]

_NAN = math.nan


def brief(problem: Problem, *, with_theta: bool = True) -> str:
    """``problem`` in one short line: potential, damping, law, the groups, sign, barrier, ``dt``.

    Defaults are left out (the paper's cubic, ``alpha = 0.5``, ``dt = 0.05``, the count scheme,
    float32); ``1/I`` is given for shot noise (``r > 0``), and ``theta`` with ``DeltaU/theta``
    unless ``with_theta`` is false (what the runs of a scan share).
    """
    pot = problem.potential
    if isinstance(pot, Cubic):
        parts = [] if pot == Cubic() else [f"cubic a={pot.a:.6g} b={pot.b:.6g}"]
    else:
        parts = [f"washboard tilt={pot.tilt:.6g}"]
    if problem.alpha != DEFAULT_ALPHA:
        parts.append(f"alpha={problem.alpha:.4g}")
    if problem.law != "poisson":
        shape = {"bipoisson": f" q={problem.rate_back / problem.rate:.3g}" if problem.rate else "",
                 "binomial": f" tau={problem.transmission:.3g}"}.get(problem.law, "")
        parts.append(problem.law + shape)
    if with_theta:
        parts.append(f"theta={problem.theta:.4g}")
    parts.append(f"r={problem.ratio:.3g}")
    if problem.ratio > 0:
        parts.append(f"1/I={1.0 / problem.current:.4g}" if problem.current > 0 else "I=0")
    parts.append(f"s={'+' if problem.sign > 0 else '-'}")
    if with_theta:
        parts.append(f"dU/theta={problem.delta_U / problem.theta:.3g}")
    if problem.dt != DEFAULT_DT:
        parts.append(f"dt={problem.dt:g}")
    for k, default in (("scheme", "count"), ("precision", "float32")):
        if getattr(problem, k) != default:
            parts.append(getattr(problem, k))
    return " ".join(parts)


def scan_key(problem: Problem) -> str:
    """What runs of one constrained scan share: every parameter but ``theta`` (the WKB groups,
    sign, potential, ``x_exit`` and the integrator), as a text (floats to 10 digits)."""
    groups = {k: (f"{v:.10g}" if isinstance(v, float) else v) for k, v in problem.wkb_groups.items()}
    rest = (repr(problem.potential), f"{problem.x_exit:.10g}", f"{problem.dt:.10g}", problem.scheme,
            problem.precision)
    return repr((sorted(groups.items()), rest))


def runs_analysis(archive_path, *, theory: bool = True) -> dict:
    """The runs of an archive with their WKB actions, and a straight line per scan.

    Parameters
    ----------
    archive_path : str or os.PathLike
        Any escape archive (complete runs only are read; ``escape.archive``).
    theory : bool
        Compute the WKB action of each scan's problem (both cumulant modes; seconds each).

    Returns
    -------
    dict
        ``archive``; ``runs``: one dict per run (``id``, ``brief``, ``theta``, ``dU_over_theta``,
        ``problem`` (``Problem.to_dict``), ``T``, ``T_err``, ``events``, ``status``, ``device``,
        ``scan``: the index of its scan);
        ``scans``: one dict per set of runs sharing ``scan_key`` (``runs``, ``delta_U``,
        ``theory``: ``{mode: S/dU}`` (NaN without a connection), ``Z_theory``: per run
        ``T exp(-S_all/theta)``, and where its runs have two or more ``theta``, ``line``: the
        straight-line fit as ``S_over_dU``, ``S_over_dU_err``, ``logZ``, ``chi2``, ``dof``).
    """
    from .. import archive
    from ..fit import fit_scaling
    from ._theory import wkb_actions

    ids = archive.list_runs(archive_path)
    results = archive.read_runs(archive_path, ids, times=False)  # summaries: no escape times read
    keys: dict[str, int] = {}
    runs = []
    for rid, r in results.items():
        p = r.problem
        scan = keys.setdefault(scan_key(p), len(keys))
        runs.append({"id": rid, "brief": brief(p), "problem": p.to_dict(), "theta": p.theta,
                     "dU_over_theta": p.delta_U / p.theta, "T": r.mean_time, "T_err": r.stderr,
                     "events": r.events, "status": r.status, "device": r.device, "scan": scan})
    scans = []
    for i in range(len(keys)):
        members = [row for row in runs if row["scan"] == i]
        problem = results[members[0]["id"]].problem
        dU = float(problem.delta_U)  # noqa: N806
        s: dict = {"runs": [row["id"] for row in members], "delta_U": dU,
                   "brief": brief(problem, with_theta=False)}
        if theory:
            th = wkb_actions(problem)
            s["theory"] = {m: float(d["S_over_dU"]) for m, d in th.items()}
            S = s["theory"].get("all", _NAN) * dU  # noqa: N806
            s["Z_theory"] = [row["T"] * math.exp(-S / row["theta"]) if math.isfinite(S) else _NAN
                             for row in members]
        theta = np.array([row["theta"] for row in members])
        T = np.array([row["T"] for row in members])  # noqa: N806
        err = np.array([row["T_err"] for row in members])
        ok = np.isfinite(T) & np.isfinite(err) & (err > 0)
        if ok.sum() >= 2 and np.ptp(1.0 / theta[ok]) > 0:
            f = fit_scaling(theta[ok], T[ok], err[ok])
            s["line"] = {"S_over_dU": f.S / dU, "S_over_dU_err": f.S_err / dU, "logZ": f.logZ,
                         "chi2": f.chi2, "dof": f.dof, "n": f.n}
        scans.append(s)
    return {"archive": str(archive_path), "runs": runs, "scans": scans}


def _num(v, fmt: str) -> str:
    return "-" if v is None or not math.isfinite(v) else format(v, fmt)


def format_runs(result: dict) -> str:
    """``runs_analysis`` as the plain text ``escape analyze`` prints for an archive without a spec."""
    runs, scans = result["runs"], result["scans"]
    fitted = [s for s in scans if "line" in s]
    lines = [f"archive {result['archive']}: {len(runs)} run(s) and no sweep spec (written by 'escape "
             f"simulate --out'): {len(scans)} problem(s) apart from theta, "
             + (f"{len(fitted)} with runs at two or more theta (a straight-line fit)" if fitted
                else "none with runs at two or more theta, so no scan fit")]
    if not runs:
        return lines[0]
    has_theory = any("theory" in s for s in scans)
    hdr = (f"{'run':<14} {'T +- err':>22} {'escapes':>9} {'dU/theta':>8}"
           + (f" {'S/dU all':>8} {'S/dU 3rd':>8} {'Z(all)':>10}" if has_theory else "") + "  problem")
    lines += ["", hdr, "-" * len(hdr)]
    for s in scans:
        for j, rid in enumerate(s["runs"]):
            row = next(r for r in runs if r["id"] == rid)
            text = (f"{rid:<14} {_num(row['T'], '.6g') + ' +- ' + _num(row['T_err'], '.3g'):>22} "
                    f"{row['events']:>9} {row['dU_over_theta']:>8.3f}")
            if has_theory:
                th = s.get("theory", {})
                z = s.get("Z_theory", [_NAN] * len(s["runs"]))[j]
                text += f" {_num(th.get('all'), '.4f'):>8} {_num(th.get('3'), '.4f'):>8} {_num(z, '.4g'):>10}"
            lines.append(text + f"  {row['brief']}" + ("" if row["status"] == "complete"
                                                       else f" [{row['status']}]"))
    for s in fitted:
        f = s["line"]
        th = s.get("theory", {}).get("all")
        lines.append(f"straight line log T = log Z + S/theta over {f['n']} runs ({s['brief']}, theta "
                     f"varied): S/dU = {f['S_over_dU']:.4f} +- {f['S_over_dU_err']:.4f}, "
                     f"chi2/dof = {f['chi2']:.2f}/{f['dof']}"
                     + (f"; WKB (all cumulants) {th:.4f}" if th is not None and math.isfinite(th) else ""))
    if has_theory:
        lines.append("S/dU all / 3rd: WKB action over DeltaU (all cumulants / third-cumulant truncation), "
                     "'-' = no connection; Z(all) = T exp(-S_all/theta), the prefactor that action implies. "
                     "T: mean escape time (model time units; total simulated time / escapes)")
    return "\n".join(lines)
