"""Analysis of a sweep archive: scaling fits per constrained scan, asymmetry factors, WKB theory.

``analyze(archive_path)`` reads the sweep spec from ``/parameters`` (what ``run_sweep``
stored), groups the complete runs by the spec's groups and signs, fits
``log T = S/theta + log Z`` for each (``escape.fit.fit_scaling``), computes the WKB actions
(all cumulants and the third-cumulant truncation) and the asymmetry factors

- ``Gamma_T^n = T_+/T_- - 1`` from the simulated times at the group's reference ``theta``
  (from the two fitted lines there when no point sits exactly at it),
- ``Gamma_S^n = exp((S_+ - S_-)/theta_ref) - 1`` from the fitted actions,
- ``Gamma_S`` (all cumulants) and ``Gamma_S^3`` from the WKB actions,

and stores everything in ``/analysis/sweep`` (replaced on every rerun).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from .fit import (
    P_ACCEPT,
    fit_finite_barrier,
    fit_scaling,
    gamma_S,
    gamma_T,
    gamma_T_from_fits,
    pooled_model_weights,
)
from .problem import Problem

__all__ = ["analyze", "load_sweep", "wkb_actions", "format_table", "precision_rows", "write_precision_json",
           "ANALYSIS_NAME", "SIGN_KEYS", "FB_S_MIN"]

#: Name of the analysis group under ``/analysis``.
ANALYSIS_NAME = "sweep"
#: Keys of the two signs in the results.
SIGN_KEYS = {1: "plus", -1: "minus"}
_NAN = float("nan")
#: Smallest ``S/theta`` of the finite-barrier fit (``escape.fit.fit_finite_barrier``).
FB_S_MIN = 3.0


def load_sweep(archive_path):
    """The ``Sweep`` whose spec ``run_sweep`` stored in ``/parameters`` of the archive."""
    from . import archive
    from .sweep._spec import parse_spec

    try:
        params = archive.get_parameters(archive_path)
    except KeyError:
        params = {}
    text = params.get("sweep_spec")
    if not text:
        raise ValueError(f"{archive_path}: no sweep spec in /parameters (not written by 'escape sweep')")
    return parse_spec(text, source=f"{archive_path}:/parameters/sweep_spec")


def wkb_actions(problem: Problem, chain=None) -> dict:
    """WKB actions of ``problem`` for both cumulant modes.

    ``chain``: the ``escape.wkb.ActionChain`` (all cumulants) the caller keeps along a scan of
    nearby problems, or a mapping ``{"all": chain, "3": chain}`` (what ``analyze_runs`` keeps
    along the Poisson scan in increasing ``1/I``, with ``end_at_failure``: the one continuation
    rule of the analysis, the figures' theory curves and ``scripts/wkb_table.py``). A mode with
    a chain takes its action from it, so that where the single-point solve finds no connection
    the last orbit of the chain with that sign is continued. That finds the ``s = -1``
    connection at ``1/I = 100`` (3.822) that the single-point solve misses, and none at 120.
    The third-cumulant ``s = -1`` branch ends at 40.28 (docs/wkb.md): its chain fails once
    (at the first group past it, a failing continuation of ~2 min) and solves nothing after.

    Returns
    -------
    dict
        ``{"all": {...}, "3": {...}}``, each with ``S``, ``S_over_dU`` (NaN without a
        solution), ``exists`` and ``status`` (a message if the WKB module is missing or fails;
        ``"continued"`` when found by continuation).
    """
    out = {}
    try:
        from . import wkb
    except ImportError as exc:  # the theory module is optional for the simulation side
        return {m: {"S": _NAN, "S_over_dU": _NAN, "exists": False, "status": f"no wkb module: {exc}"}
                for m in ("all", "3")}
    params = wkb.WKBParams.from_problem(problem)
    chains = chain if isinstance(chain, Mapping) else ({} if chain is None else {"all": chain})
    for mode in ("all", "3"):
        try:
            if mode in chains:
                r, continued = chains[mode].action(params)
            else:
                r, continued = wkb.action(params, cumulants=mode), False
            status = "continued" if continued else str(getattr(r, "status", ""))
            ok = bool(r.exists)
            out[mode] = {"S": float(r.S) if ok else _NAN, "S_over_dU": float(r.S_over_dU) if ok else _NAN,
                         "exists": ok, "status": status}
        except Exception as exc:  # noqa: BLE001 - report, don't abort the whole analysis
            out[mode] = {"S": _NAN, "S_over_dU": _NAN, "exists": False,
                         "status": f"error: {type(exc).__name__}: {exc}"}
    return out


def _sign_block(pts, runs, dU):
    theta = np.array([p.problem.theta for p in pts])
    T = np.array([runs[p.id].mean_time for p in pts])  # noqa: N806
    err = np.array([runs[p.id].stderr for p in pts])
    order = np.argsort(1.0 / theta)
    pts = [pts[i] for i in order]
    theta, T, err = theta[order], T[order], err[order]  # noqa: N806
    fit_mask = np.array([p.fit for p in pts], dtype=bool)
    block = {
        "points": {
            "id": [p.id for p in pts],
            "theta": theta,
            "inv_theta": 1.0 / theta,
            "dU_over_theta": dU / theta,
            "T": T,
            "T_err": err,
            "naive_mean": np.array([runs[p.id].naive_mean for p in pts]),
            "events": np.array([runs[p.id].events for p in pts], dtype=np.int64),
            "censored": np.array([runs[p.id].censored for p in pts], dtype=np.int64),
            "particle_steps": np.array([runs[p.id].particle_steps for p in pts], dtype=np.int64),
            "wall_s": np.array([runs[p.id].wall_s for p in pts]),
            "fit": fit_mask,
        },
        "escapes": int(sum(runs[p.id].events for p in pts)),
        "wall_s": float(sum(runs[p.id].wall_s for p in pts)),
    }
    ok = fit_mask & np.isfinite(T) & (err > 0)
    if ok.sum() >= 2 and np.ptp(1.0 / theta[ok]) > 0:
        f = fit_scaling(theta[ok], T[ok], err[ok])
        fd = f.to_dict()
        fd["S_over_dU"] = f.S / dU
        fd["S_over_dU_err"] = f.S_err / dU
        fd["cov_logZ_logZ"] = float(f.cov[1, 1])
        fd["cov_S_S"] = float(f.cov[0, 0])
        # Residuals of every point (fitted or not) in standard errors: where scaling holds.
        block["points"]["residual"] = (np.log(T) - f.log_T(theta)) / (err / T)
        block["fit"] = fd
        block["_fit"] = f
        try:
            # Every point with a time (not only the spec's fit points): the window is S/theta >= FB_S_MIN.
            usable = np.isfinite(T) & (err > 0)
            block["_fb"] = fit_finite_barrier(theta[usable], T[usable], err[usable], s_min=FB_S_MIN,
                                              S_ref=f.S, theta_unit=dU)
        except ValueError as exc:  # too few points in the window: the straight line only
            block["fit_corrected"] = {"model": "none", "status": str(exc)}
    return block


def _corrected_dict(fb, block, dU) -> dict:
    """``FiniteBarrierFit.to_dict`` with ``S/DeltaU`` and the window's barrier and escape counts."""
    d = fb.to_dict()
    d["S_over_dU"], d["S_over_dU_err"] = fb.S / dU, fb.S_err / dU
    d["S_over_dU_err_stat"], d["S_over_dU_err_sys"] = fb.S_err_stat / dU, fb.S_err_sys / dU
    d["S_over_theta_max"] = fb.S / d["theta_min"]
    p = block["points"]
    inw = (np.asarray(p["theta"]) >= d["theta_min"]) & (np.asarray(p["theta"]) <= d["theta_max"])
    d["escapes_min"] = int(np.min(np.asarray(p["events"])[inw]))
    d["status"] = "ok" if fb.acceptable else f"no model with p >= {P_ACCEPT:g}"
    return d


def _pool_corrected(blocks: list, dU_of: list) -> None:  # noqa: N803
    """Reweigh every scan's finite-barrier fit by the AICc pooled over all scans of the sweep."""
    fbs = [b["_fb"] for b in blocks]
    try:
        w = pooled_model_weights(fbs)
        sel = f"AICc pooled over {sum(f.acceptable for f in fbs)} scans"
    except ValueError:
        w, sel = None, None
    for b, dU in zip(blocks, dU_of, strict=True):
        fb = b.pop("_fb")
        if w is not None:
            fb = fb.reweighted(w, sel)
        b["fit_corrected"] = _corrected_dict(fb, b, dU)


def analyze(archive_path, *, write: bool = True, theory: bool = True) -> dict:
    """Fit every constrained scan of a sweep archive and compute the asymmetry factors.

    Parameters
    ----------
    archive_path : str or os.PathLike
        Archive written by ``run_sweep`` (complete runs only are used; missing points are
        listed under ``"missing"``).
    write : bool
        Store the results in ``/analysis/sweep`` (replacing a previous analysis).
    theory : bool
        Compute the WKB actions (all cumulants and third cumulant) of every group and sign.

    Returns
    -------
    dict
        ``{"archive", "sweep", "delta_U", "missing", "groups": {group id: {...}}}``; each group
        holds ``scan``, ``theta_ref``, the WKB groups (``ratio``, ``current``,
        ``lam_over_theta``, ``gauss_share``, ``alpha``), per sign (``"plus"``, ``"minus"``) the
        points (``theta``, ``T``, ``T_err``, ...), the fit (``S``, ``S_err``, ``logZ``,
        ``S_over_dU``, ``chi2``, ``dof``, ``p_value``, ...: the straight line on the spec's fit
        points), ``fit_corrected`` (the finite-barrier fit on ``S/theta >= FB_S_MIN``,
        ``escape.fit.fit_finite_barrier``, its models weighed by the AICc pooled over every scan
        of the sweep: ``model``, ``S``, ``S_err`` = statistical and model spread combined,
        ``S_err_stat``, ``S_err_sys``, ``S_over_dU`` and errors, ``chi2``, ``dof``,
        ``weights``, ``models``, ``S_over_theta_max``, ``escapes_min``) and the theory, and ``gamma``
        (``gamma_T_n``, ``gamma_T_fit``, ``gamma_S_n`` with ``_err``, ``gamma_S_all``,
        ``gamma_S_3``).
    """
    from . import archive

    sweep = load_sweep(archive_path)
    complete = set(archive.list_runs(archive_path))
    runs = {p.id: archive.read_run(archive_path, p.id) for p in sweep.points if p.id in complete}
    out = analyze_runs(sweep, runs, theory=theory, source=str(archive_path))
    if write:
        archive.write_analysis(archive_path, ANALYSIS_NAME, _storable(out))
    return out


def analyze_runs(sweep, runs: Mapping, *, theory: bool = True, source: str = "") -> dict:
    """The analysis of ``analyze`` from run summaries instead of an archive.

    ``runs`` maps point ids of ``sweep`` to objects with ``mean_time``, ``stderr``,
    ``naive_mean``, ``events``, ``censored``, ``particle_steps`` and ``wall_s`` (a
    ``SimulationResult``, or the per-run summaries ``SimulationResult.summary()`` exported from
    an archive that stayed elsewhere). Points without an entry are listed as missing.
    """
    missing = [p.id for p in sweep.points if p.id not in runs]
    out: dict = {"archive": source, "sweep": sweep.name, "missing": missing, "groups": {}}
    dUs = {p.problem.delta_U for p in sweep.points}
    out["delta_U"] = float(next(iter(dUs))) if len(dUs) == 1 else _NAN
    chains: dict = {}  # per (potential, alpha): the WKB chains (both modes) along the Poisson scan
    fb_blocks, fb_dU = [], []  # the finite-barrier fits, reweighed together at the end

    def order(item):  # the Poisson scan in increasing 1/I, so that continuation follows it
        gid, g = item
        ref = next((p.problem for p in sweep.points if p.group == gid), None)
        return (g.scan != "poisson", 1.0 / ref.current if ref is not None and ref.current > 0 else 0.0)

    for gid, g in sorted(sweep.groups.items(), key=order):
        gpts = [p for p in sweep.points if p.group == gid and p.id in runs]
        allpts = [p for p in sweep.points if p.group == gid]
        if not allpts:
            continue
        ref = allpts[0].problem
        dU = ref.delta_U
        wg = ref.wkb_groups
        res: dict = {"scan": g.scan, "theta_ref": g.theta_ref if g.theta_ref is not None else _NAN,
                     "description": g.description, "ratio": float(ref.ratio), "current": float(ref.current),
                     "inv_current": 1.0 / ref.current if ref.current > 0 else _NAN,
                     "lam_over_theta": float(wg["lam_over_theta"]), "gauss_share": float(wg["gauss_share"]),
                     "alpha": float(ref.alpha), "delta_U": float(dU),
                     "points_total": len(allpts), "points_done": len(gpts)}
        fits = {}
        for s, key in SIGN_KEYS.items():
            spts = [p for p in gpts if p.problem.sign == s]
            sall = [p for p in allpts if p.problem.sign == s]
            if not sall:
                continue
            block = _sign_block(spts, runs, dU) if spts else {"escapes": 0, "wall_s": 0.0}
            if "_fit" in block:
                fits[s] = block.pop("_fit")
            if "_fb" in block:
                fb_blocks.append(block)
                fb_dU.append(dU)
            if theory:
                chain = None
                if g.scan == "poisson":
                    from .wkb import ActionChain

                    chain = chains.setdefault((repr(ref.potential), ref.alpha),
                                              {m: ActionChain(m, end_at_failure=True) for m in ("all", "3")})
                block["theory"] = wkb_actions(sall[0].problem, chain)
            res[key] = block
        res["gamma"] = _gammas(res, fits, g.theta_ref, ref)
        res["escapes"] = int(sum(res[k].get("escapes", 0) for k in SIGN_KEYS.values() if k in res))
        res["wall_s"] = float(sum(res[k].get("wall_s", 0.0) for k in SIGN_KEYS.values() if k in res))
        out["groups"][gid] = res
    _pool_corrected(fb_blocks, fb_dU)
    out["groups"] = {gid: out["groups"][gid] for gid in sweep.groups if gid in out["groups"]}
    return out


def _gammas(res: dict, fits: dict, theta_ref, ref: Problem) -> dict:
    gam = {k: _NAN for k in ("gamma_T_n", "gamma_T_n_err", "gamma_T_fit", "gamma_T_fit_err",
                             "gamma_S_n", "gamma_S_n_err", "gamma_S_all", "gamma_S_3")}
    gam["theta_ref"] = _NAN if theta_ref is None else float(theta_ref)
    gam["gamma_T_n_source"] = "none"
    if theta_ref is None or "plus" not in res or "minus" not in res:
        return gam
    if 1 in fits and -1 in fits:
        gam["gamma_S_n"], gam["gamma_S_n_err"] = gamma_S(fits[1].S, fits[1].S_err, fits[-1].S,
                                                         fits[-1].S_err, theta_ref)
        gam["gamma_T_fit"], gam["gamma_T_fit_err"] = gamma_T_from_fits(fits[1], fits[-1], theta_ref)
    at = {}
    for s, key in SIGN_KEYS.items():
        p = res[key].get("points")
        if p is None:
            continue
        hit = [i for i, th in enumerate(p["theta"]) if math.isclose(th, theta_ref, rel_tol=1e-9)]
        if hit:
            at[s] = (p["T"][hit[0]], p["T_err"][hit[0]])
    if 1 in at and -1 in at:
        gam["gamma_T_n"], gam["gamma_T_n_err"] = gamma_T(*at[1], *at[-1])
        gam["gamma_T_n_source"] = "points"
    elif np.isfinite(gam["gamma_T_fit"]):
        gam["gamma_T_n"], gam["gamma_T_n_err"] = gam["gamma_T_fit"], gam["gamma_T_fit_err"]
        gam["gamma_T_n_source"] = "fits"
    th = {}
    for mode in ("all", "3"):
        tp = res["plus"].get("theory", {}).get(mode, {})
        tm = res["minus"].get("theory", {}).get(mode, {})
        if tp.get("exists") and tm.get("exists"):
            th[mode] = math.exp((tp["S"] - tm["S"]) / theta_ref) - 1.0
        else:
            th[mode] = _NAN
    gam["gamma_S_all"], gam["gamma_S_3"] = th["all"], th["3"]
    return gam


def _storable(o):
    """Mappings of arrays, numbers and strings that ``archive.write_analysis`` accepts."""
    if isinstance(o, Mapping):
        return {str(k): _storable(v) for k, v in o.items() if v is not None}
    if isinstance(o, list):
        if o and all(isinstance(v, str) for v in o):
            return o
        if not o:
            return np.zeros(0)
        return np.asarray(o)
    return o


# ==================================================================================== precision rows
def precision_rows(result: Mapping) -> list[dict]:
    """One row per group and sign: the corrected and the straight-line action, for machines.

    Returns
    -------
    list of dict
        ``group``, ``sign`` (``"+"`` or ``"-"``), ``ratio``, ``current``, ``S_over_dU``
        (finite-barrier fit), ``S_over_dU_err`` (its statistical and model errors combined),
        ``S_over_dU_err_stat``, ``S_over_dU_err_sys``, ``S_over_dU_line`` and
        ``S_over_dU_line_err`` (the straight line on the spec's fit points, ``S/theta`` 4..8 in
        the paper's spec), ``S_over_dU_all`` and ``S_over_dU_3`` (WKB; NaN without a
        connection), ``S_over_theta_max``, ``model``, ``chi2``, ``dof``, ``p_value``,
        ``escapes_min`` (of the corrected fit's window) and ``status``.
    """
    rows = []
    for gid, g in result["groups"].items():
        for key, sign in (("plus", "+"), ("minus", "-")):
            b = g.get(key)
            if b is None or "fit" not in b:
                continue
            c = b.get("fit_corrected", {})
            th = b.get("theory", {})
            rows.append({
                "group": gid, "sign": sign, "ratio": g["ratio"], "current": g["current"],
                "S_over_dU": c.get("S_over_dU", _NAN), "S_over_dU_err": c.get("S_over_dU_err", _NAN),
                "S_over_dU_err_stat": c.get("S_over_dU_err_stat", _NAN),
                "S_over_dU_err_sys": c.get("S_over_dU_err_sys", _NAN),
                "S_over_dU_line": b["fit"]["S_over_dU"], "S_over_dU_line_err": b["fit"]["S_over_dU_err"],
                "S_over_dU_all": th.get("all", {}).get("S_over_dU", _NAN),
                "S_over_dU_3": th.get("3", {}).get("S_over_dU", _NAN),
                "S_over_theta_max": c.get("S_over_theta_max", _NAN), "model": c.get("model", "none"),
                "chi2": c.get("chi2", _NAN), "dof": c.get("dof", 0), "p_value": c.get("p_value", _NAN),
                "escapes_min": c.get("escapes_min", 0), "status": c.get("status", "no fit"),
            })
    return rows


def write_precision_json(result: Mapping, path) -> list[dict]:
    """Write ``{"source", "s_min", "groups": precision_rows(result)}`` to ``path`` (NaN as null)."""
    import json

    rows = precision_rows(result)

    def clean(v):
        return None if isinstance(v, float) and not math.isfinite(v) else v

    doc = {"source": result.get("archive", ""), "sweep": result.get("sweep", ""), "s_min": FB_S_MIN,
           "groups": [{k: clean(v) for k, v in r.items()} for r in rows]}
    with open(path, "w") as f:
        json.dump(doc, f, indent=1, default=lambda o: o.item() if hasattr(o, "item") else str(o))
        f.write("\n")
    return rows


# ==================================================================================== printing
def _fmt(v, err=None, digits=4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if err is None or not math.isfinite(err):
        return f"{v:.{digits}g}"
    return f"{v:.{digits}g}+-{err:.2g}"


def _fix(v, err=None, decimals=4) -> str:
    """``v`` (and ``+-err``) with a fixed number of decimals; ``-`` when missing."""
    if v is None or not math.isfinite(float(v)):
        return "-"
    if err is None or not math.isfinite(float(err)):
        return f"{v:.{decimals}f}"
    return f"{v:.{decimals}f}+-{err:.{decimals}f}"


def _fix_gamma(v, err=None) -> str:
    """A ``Gamma`` as ``_fix``; within 0.01 of -1 as ``-1+d`` (``d`` in 3 significant digits)."""
    if v is None or not math.isfinite(float(v)) or 1.0 + v >= 0.01:
        return _fix(v, err)
    e = "" if err is None or not math.isfinite(float(err)) else f"+-{err:.2e}"
    return f"-1+{1.0 + v:.2e}{e}"


LEGEND = ("S/dU line: straight line log T = log Z + S/theta on the spec's fit points (paper spec: "
          "S/theta 4..8); S/dU corr: finite-barrier fit on S/theta >= {s_min:g} (escape.fit."
          "fit_finite_barrier), its error statistical and model spread combined, 'model' the model of "
          "log Z chosen; theory: all = all cumulants, 3rd = third-cumulant truncation; '-' = none "
          "(no fit, or no WKB connection)")


def format_table(result: Mapping) -> str:
    """The analysis as a plain-text table (what ``escape analyze`` prints)."""
    lines = [f"archive {result['archive']}  sweep {result['sweep']}  DeltaU = {_fmt(result['delta_U'])}"]
    if result.get("missing"):
        lines.append(f"missing points ({len(result['missing'])}): {', '.join(result['missing'][:8])}"
                     + (" ..." if len(result["missing"]) > 8 else ""))
    hdr = (f"{'group':<18} {'sign':<4} {'r':>5} {'1/I':>6} {'pts':>4} {'escapes':>9} "
           f"{'S/dU line':>16} {'chi2/dof':>9} {'p':>6} {'S/dU corr':>16} {'model':>6} {'chi2/dof':>9} "
           f"{'S/dU all':>8} {'S/dU 3rd':>8}")
    lines += ["", hdr, "-" * len(hdr)]
    for gid, g in result["groups"].items():
        for key in ("plus", "minus"):
            b = g.get(key)
            if b is None:
                continue
            f = b.get("fit", {})
            c = b.get("fit_corrected", {})
            th = b.get("theory", {})
            npts = len(b["points"]["theta"]) if "points" in b else 0
            chi = f"{f['chi2']:.2f}/{f['dof']}" if f else "-"
            chic = f"{c['chi2']:.2f}/{c['dof']}" if "chi2" in c else "-"
            sign = "+" if key == "plus" else "-"
            lines.append(
                f"{gid:<18} {sign:<4} {g['ratio']:>5.2f} {_fix(g['inv_current'], decimals=1):>6} "
                f"{npts:>4} {b.get('escapes', 0):>9} "
                f"{_fix(f.get('S_over_dU'), f.get('S_over_dU_err')):>16} {chi:>9} "
                f"{_fix(f.get('p_value'), decimals=3):>6} "
                f"{_fix(c.get('S_over_dU'), c.get('S_over_dU_err')):>16} {c.get('model', '-'):>6} {chic:>9} "
                f"{_fix(th.get('all', {}).get('S_over_dU')):>8} {_fix(th.get('3', {}).get('S_over_dU')):>8}")
    lines.append(LEGEND.format(s_min=FB_S_MIN))
    sels = {b.get("fit_corrected", {}).get("selection") for g in result["groups"].values()
            for b in (g.get("plus"), g.get("minus")) if b}
    sels.discard(None)
    if sels:
        lines.append("model weights: " + "; ".join(sorted(sels)))
    hdr = (f"{'group':<18} {'theta_ref':>9} {'Gamma_T^n':>20} {'Gamma_S^n':>20} "
           f"{'Gamma_S all':>12} {'Gamma_S 3rd':>12}")
    lines += ["", hdr, "-" * len(hdr)]
    for gid, g in result["groups"].items():
        gm = g["gamma"]
        if not math.isfinite(gm.get("theta_ref", _NAN)) or "plus" not in g or "minus" not in g:
            continue
        lines.append(f"{gid:<18} {gm['theta_ref']:>9.3e} "
                     f"{_fix_gamma(gm['gamma_T_n'], gm['gamma_T_n_err']):>20} "
                     f"{_fix_gamma(gm['gamma_S_n'], gm['gamma_S_n_err']):>20} "
                     f"{_fix_gamma(gm['gamma_S_all']):>12} {_fix_gamma(gm['gamma_S_3']):>12}")
    lines.append("Gamma_T^n = T+/T- - 1 (simulated T at theta_ref), Gamma_S^n = exp((S+ - S-)/theta_ref) - 1 "
                 "(straight-line actions); Gamma_S all / 3rd: from the WKB actions (all cumulants / "
                 "third-cumulant truncation); -1+d: Gamma within 0.01 of -1")
    return "\n".join(lines)
