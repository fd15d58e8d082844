"""The analysis of a sweep: its points grouped by the spec, the straight line and the
finite-barrier fit of each group and sign (its models weighed over the whole sweep), the WKB
theory (``_theory``) and the asymmetry factors (``analyze``, ``analyze_runs``)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np

from ..fit import fit_finite_barrier, fit_scaling, gamma_S, gamma_T, gamma_T_from_fits, pooled_model_weights
from . import _types as rt  # the result types
from ._store import _inputs_digest, load_sweep, store_analysis
from ._theory import sweep_theory, walk_order
from ._types import _NAN, FB_S_MIN, SIGN_KEYS

__all__ = ["analyze", "analyze_runs"]


def _points(pts, runs, dU) -> rt.Points:  # noqa: N803
    """The ``Points`` of one sign, sorted by ``1/theta``."""
    theta = np.array([p.problem.theta for p in pts])
    order = np.argsort(1.0 / theta)
    pts = [pts[i] for i in order]

    def col(k, dtype=float):
        return np.array([getattr(runs[p.id], k) for p in pts], dtype=dtype)

    return rt.Points(id=tuple(p.id for p in pts), theta=theta[order], T=col("mean_time"), T_err=col("stderr"),
                  naive_mean=col("naive_mean"), events=col("events", np.int64),
                  censored=col("censored", np.int64), particle_steps=col("particle_steps", np.int64),
                  wall_s=col("wall_s"), fit=np.array([p.fit for p in pts], dtype=bool), residual=None,
                  delta_U=float(dU))


def _fit_sign(pts: rt.Points):
    """``(points with residuals, line, FiniteBarrierFit or None, status)`` of one sign."""
    theta, T, err = pts.theta, pts.T, pts.T_err  # noqa: N806
    ok = pts.fit & np.isfinite(T) & (err > 0)
    if not (ok.sum() >= 2 and np.ptp(1.0 / theta[ok]) > 0):
        return pts, None, None, ""
    f = fit_scaling(theta[ok], T[ok], err[ok])
    # Residuals of every point (fitted or not) in standard errors: where scaling holds.
    pts = dataclasses.replace(pts, residual=(np.log(T) - f.log_T(theta)) / (err / T))
    try:
        # Every point with a time (not only the spec's fit points): the window is S/theta >= FB_S_MIN.
        usable = np.isfinite(T) & (err > 0)
        fb = fit_finite_barrier(theta[usable], T[usable], err[usable], s_min=FB_S_MIN, S_ref=f.S,
                                theta_unit=pts.delta_U)
        return pts, f, fb, ""
    except ValueError as exc:  # too few points in the window: the straight line only
        return pts, f, None, str(exc)


def _pooled(fbs: list) -> list:
    """Every scan's finite-barrier fit reweighed by the AICc pooled over all scans of the sweep."""
    try:
        w = pooled_model_weights(fbs)
    except ValueError:
        return fbs
    sel = f"AICc pooled over {sum(f.acceptable for f in fbs)} scans"
    return [fb.reweighted(w, sel) for fb in fbs]


def analyze(archive_path, *, write: bool = True, theory: bool = True) -> rt.SweepAnalysis:
    """Fit every constrained scan of a sweep archive and compute the asymmetry factors.

    Parameters
    ----------
    archive_path : str or os.PathLike
        Archive written by ``run_sweep`` (complete runs only are used; missing points are
        listed in ``missing``).
    write : bool
        Store the result in ``/analysis/sweep`` (replacing a previous analysis).
    theory : bool
        Compute the WKB actions (all cumulants and third cumulant) of every group and sign.

    Returns
    -------
    SweepAnalysis
        Per group of the spec (``groups``): the points of each sign, the straight line on the
        spec's fit points (``escape.fit.fit_scaling``), the finite-barrier fit on
        ``S/theta >= FB_S_MIN`` (``escape.fit.fit_finite_barrier``, its models weighed by the
        AICc pooled over every scan of the sweep), the WKB actions and the asymmetry factors.
    """
    from .. import archive

    sweep = load_sweep(archive_path)
    # the uuid and summary numbers of every complete run, in one opening (no escape times, none
    # of the other attributes: archive.read_summaries)
    summaries = archive.read_summaries(archive_path)
    runs = {p.id: summaries[p.id] for p in sweep.points if p.id in summaries}
    digest = _inputs_digest(archive_path, {rid: s.uuid for rid, s in summaries.items()},
                            sweep.text if sweep.text is not None else None)
    out = dataclasses.replace(analyze_runs(sweep, runs, theory=theory, source=str(archive_path)),
                              inputs=digest)
    if write:
        store_analysis(archive_path, out)
    return out


def analyze_runs(sweep, runs: Mapping, *, theory: bool = True, source: str = "") -> rt.SweepAnalysis:
    """The analysis of ``analyze`` from run summaries instead of an archive.

    ``runs`` maps point ids of ``sweep`` to objects with ``mean_time``, ``stderr``,
    ``naive_mean``, ``events``, ``censored``, ``particle_steps`` and ``wall_s`` (a
    ``SimulationResult``, or the per-run summaries ``SimulationResult.summary()`` exported from
    an archive that stayed elsewhere). Points without an entry are listed as missing.
    """
    missing = tuple(p.id for p in sweep.points if p.id not in runs)
    dUs = {p.problem.delta_U for p in sweep.points}
    parts: dict = {}  # gid -> (ref, group, {sign: [points, line, fb, status, theory]})

    walk = [(gid, sweep.groups[gid]) for gid in walk_order(sweep)]  # the Poisson scan in increasing 1/I
    # the WKB actions of every group and sign, once (kept in the user's cache: _theory)
    theory_of = sweep_theory(sweep, [gid for gid, _ in walk]) if theory else {}
    for gid, g in walk:
        allpts = [p for p in sweep.points if p.group == gid]
        if not allpts:
            continue
        ref = allpts[0].problem
        signs = {}
        for s in SIGN_KEYS:
            sall = [p for p in allpts if p.problem.sign == s]
            if not sall:
                continue
            spts = [p for p in sall if p.id in runs]
            part = list(_fit_sign(_points(spts, runs, ref.delta_U))) if spts else [None, None, None, ""]
            th = {m: rt.TheoryAction.from_dict(d) for m, d in theory_of.get(gid, {}).get(s, {}).items()}
            signs[s] = part + [th]
        parts[gid] = (ref, g, signs, sum(p.id in runs for p in allpts), len(allpts))
    fb_keys = [(gid, s) for gid, (_, _, signs, *_) in parts.items() for s, part in signs.items()
               if part[2] is not None]
    for (gid, s), fb in zip(fb_keys, _pooled([parts[gid][2][s][2] for gid, s in fb_keys]), strict=True):
        parts[gid][2][s][2] = fb
    groups = {}
    for gid in sweep.groups:
        if gid not in parts:
            continue
        ref, g, signs, done, total = parts[gid]
        dU = float(ref.delta_U)
        blocks = {s: rt.SignAnalysis(sign=s, delta_U=dU, points=pts, line=line,
                                     corrected=None if fb is None else rt.CorrectedFit.build(fb, pts),
                                     corrected_status=status, theory=th)
                  for s, (pts, line, fb, status, th) in signs.items()}
        wg = ref.wkb_groups
        groups[gid] = rt.GroupAnalysis(
            id=gid, scan=g.scan, theta_ref=g.theta_ref if g.theta_ref is not None else _NAN,
            description=g.description, ratio=float(ref.ratio), current=float(ref.current),
            lam_over_theta=float(wg["lam_over_theta"]), gauss_share=float(wg["gauss_share"]),
            alpha=float(ref.alpha), delta_U=dU, points_total=total, points_done=done,
            plus=blocks.get(1), minus=blocks.get(-1), gamma=_asymmetry(blocks, g.theta_ref))
    return rt.SweepAnalysis(archive=source, sweep=sweep.name, missing=missing, groups=groups,
                            delta_U=float(next(iter(dUs))) if len(dUs) == 1 else _NAN, theory=theory)


def _asymmetry(blocks: Mapping, theta_ref) -> rt.Asymmetry:
    """The ``Asymmetry`` of a group from its ``{sign: SignAnalysis}``."""
    if theta_ref is None:
        return rt.Asymmetry()
    gam: dict = {"theta_ref": float(theta_ref)}
    if 1 not in blocks or -1 not in blocks:
        return rt.Asymmetry(**gam)
    plus, minus = blocks[1], blocks[-1]
    if plus.line is not None and minus.line is not None:
        gam["gamma_S_n"], gam["gamma_S_n_err"] = gamma_S(plus.line.S, plus.line.S_err, minus.line.S,
                                                         minus.line.S_err, theta_ref)
        gam["gamma_T_fit"], gam["gamma_T_fit_err"] = gamma_T_from_fits(plus.line, minus.line, theta_ref)
    at = {}
    for s, b in blocks.items():
        if b.points is None:
            continue
        hit = [i for i, th in enumerate(b.points.theta) if math.isclose(th, theta_ref, rel_tol=1e-9)]
        if hit:
            at[s] = (b.points.T[hit[0]], b.points.T_err[hit[0]])
    if 1 in at and -1 in at:
        gam["gamma_T_n"], gam["gamma_T_n_err"] = gamma_T(*at[1], *at[-1])
        gam["gamma_T_n_source"] = "points"
    elif np.isfinite(gam.get("gamma_T_fit", _NAN)):
        gam["gamma_T_n"], gam["gamma_T_n_err"] = gam["gamma_T_fit"], gam["gamma_T_fit_err"]
        gam["gamma_T_n_source"] = "fits"
    for mode, key in (("all", "gamma_S_all"), ("3", "gamma_S_3")):
        tp, tm = plus.theory.get(mode), minus.theory.get(mode)
        if tp is not None and tm is not None and tp.exists and tm.exists:
            gam[key] = gamma_S(tp.S, 0.0, tm.S, 0.0, theta_ref)[0]
    return rt.Asymmetry(**gam)
