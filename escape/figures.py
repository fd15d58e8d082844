"""The paper's figures from a sweep archive: Fig. 1(b, c) and Figs. 2-6, as PNG and PDF.

``draw_all(archive, out_dir)`` analyses the archive (``escape.analysis.analyze``, in memory),
computes the WKB theory curves (cached in ``out_dir/.theory-cache.json``) and draws

- ``fig1b``: Poisson distributions (``Lambda = 4.5``, ``dt = 1``) of the centred count, initial
  and flipped, and a Gaussian of the same variance (no data needed);
- ``fig1c``: the washboard and cubic potentials with an inset around the well (no data);
- ``fig2``: ``T_pm`` against ``1/theta`` (log scale) with the fitted lines, upper axis
  ``DeltaU/theta``; (b) zooms on the large-``theta`` end;
- ``fig3``: ``S_pm/DeltaU`` against the ratio ``r``, theory lines (all cumulants solid, third
  cumulant dashed), upper axis ``I``;
- ``fig4``: ``Gamma_S`` (theory line), ``Gamma_S^n`` (+) and ``Gamma_T^n`` (x) against ``r``;
- ``fig5``: ``S_pm/DeltaU`` against ``1/I`` (pure Poisson), two panels for two ranges; dashed
  all-cumulant and solid third-cumulant lines (the paper's choice for this figure);
- ``fig6``: the ``Gamma`` factors against ``1/I``;
- ``slopes_fig2``, ``slopes_ratio``, ``slopes_poisson`` (``fig_slopes``): per group of the scan,
  the local slopes ``d log T / d(1/theta)`` against ``theta``, both in units of the
  all-cumulant action, with the finite-barrier fit's slope curve and its extrapolation to
  ``theta -> 0``.

Simulation is drawn as markers with error bars (``+``: circles, ``-``: squares), theory as
lines. A figure whose scan is absent from the archive is drawn from theory only (Figs. 3-6) or
skipped (Fig. 2); ``draw_all`` says which.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np

from .analysis import SIGN_KEYS, analyze
from .potential import Cubic, Washboard

__all__ = ["draw_all", "theory_curves", "fig1b", "fig1c", "fig_slopes"]

_STYLE = {1: dict(color="tab:blue", marker="o", label="+"), -1: dict(color="tab:red", marker="s", label="-")}
_NAN = float("nan")


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, out: Path, name: str, formats) -> list[str]:
    files = []
    for ext in formats:
        p = out / f"{name}.{ext}"
        fig.savefig(p, dpi=150, bbox_inches="tight")
        files.append(str(p))
    _plt().close(fig)
    return files


# ==================================================================================== theory curves
def theory_curves(
    kind: str,
    xs,
    *,
    theta: float,
    alpha: float = 0.5,
    potential=None,
    lam_over_theta: float = 20.0,
    cache: Path | None = None,
) -> dict:
    """WKB actions along the ratio scan (``kind="ratio"``, ``xs`` = r) or the pure-Poisson scan
    (``kind="poisson"``, ``xs`` = 1/I), both signs, all cumulants and third cumulant.

    Ratio scan: ``I = r / lam_over_theta`` (so ``lam/theta`` fixed). Solved along ``xs`` with
    continuation (``wkb.action_scan``, ``solve_bvp`` only: a point without a converged orbit
    is NaN; a failure ends a branch for the larger ``xs`` of the Poisson scan, where the
    third-cumulant orbit of ``s = -1`` ceases to exist).

    Returns
    -------
    dict
        ``{"x": xs, "plus_all": S/dU, "plus_3": ..., "minus_all": ..., "minus_3": ...}``.
    """
    from . import wkb

    potential = potential or Cubic()
    xs = [float(x) for x in xs]
    key = json.dumps([kind, xs, theta, alpha, potential.to_dict(), lam_over_theta], sort_keys=True)
    digest = hashlib.sha256(key.encode()).hexdigest()[:16]
    store = {}
    if cache is not None and cache.is_file():
        try:
            store = json.loads(cache.read_text())
        except (OSError, ValueError):
            store = {}
        if digest in store:
            return {k: np.asarray(v, dtype=float) for k, v in store[digest].items()}
    out = {"x": np.asarray(xs)}
    for s, skey in SIGN_KEYS.items():
        params = []
        for x in xs:
            if kind == "ratio":
                params.append(
                    wkb.WKBParams.from_groups(
                        theta,
                        x,
                        x / lam_over_theta if x > 0 else None,
                        sign=s,
                        alpha=alpha,
                        potential=potential,
                    )
                )
            else:
                params.append(
                    wkb.WKBParams.from_groups(theta, 1.0, 1.0 / x, sign=s, alpha=alpha, potential=potential)
                )
        for mode in ("all", "3"):
            vals = []
            last = None
            failed = 0
            for p in params:
                if kind == "poisson" and failed >= 1:
                    vals.append(_NAN)
                    continue
                r = wkb.action(p, cumulants=mode, guess=last, method="bvp")
                if r.exists:
                    vals.append(float(r.S_over_dU))
                    last = r
                    failed = 0
                else:
                    vals.append(_NAN)
                    failed += 1
            out[f"{skey}_{mode}"] = np.asarray(vals)
    if cache is not None:
        store[digest] = {k: np.asarray(v).tolist() for k, v in out.items()}
        try:
            cache.write_text(json.dumps(store, allow_nan=True))
        except OSError:
            pass
    return out


# ==================================================================================== helpers
def _groups_of(result: dict, scans) -> list[dict]:
    gs = [dict(g, id=gid) for gid, g in result["groups"].items() if g["scan"] in scans]
    return gs


def _fit_value(g: dict, skey: str, name: str = "S_over_dU"):
    b = g.get(skey, {})
    f = b.get("fit")
    if not f:
        return _NAN, _NAN
    return f[name], f[name + "_err"]


#: A fit whose chi-square p-value is below this is not an exponential (e.g. ``s = -1`` at
#: ``1/I = 120``: p = 2e-72); its slope is drawn with a cross, not as a measured action.
REJECT_P = 1e-4


def _fit_p(g: dict, skey: str) -> float:
    f = g.get(skey, {}).get("fit")
    return float(f.get("p_value", _NAN)) if f else _NAN


def _S_points(ax, data, sel=None):  # noqa: N802
    """The simulated ``S_pm/DeltaU`` of ``_scan_rows`` (columns 1-4), fits with p >= REJECT_P as
    open markers with error bars, rejected ones (columns 10-11) as crosses."""
    sel = np.ones(len(data), bool) if sel is None else sel
    for s, (ci, ce, cp) in {1: (1, 2, 10), -1: (3, 4, 11)}.items():
        st = _STYLE[s]
        bad = sel & (data[:, cp] < REJECT_P)
        good = sel & ~bad
        ax.errorbar(data[good, 0], data[good, ci], yerr=data[good, ce], ls="none", marker=st["marker"],
                    mfc="none", color=st["color"], ms=6, capsize=2, label=f"$S_{st['label']}$ simulation")
        if bad.any():
            ax.plot(data[bad, 0], data[bad, ci], ls="none", marker="x", color=st["color"], ms=7,
                    label=f"$S_{st['label']}$: not exponential (fit p < {REJECT_P:g})")


def _gamma(S_p, S_m, theta):
    return np.exp((np.asarray(S_p) - np.asarray(S_m)) / theta) - 1.0


def _top_axis(ax, fwd, inv, label):
    sec = ax.secondary_xaxis("top", functions=(fwd, inv))
    sec.set_xlabel(label)
    return sec


# ==================================================================================== Fig. 1
def fig1b(out: Path, formats=("png", "pdf"), rate: float = 4.5, dt: float = 1.0) -> list[str]:
    """Poisson distributions of the count in ``dt`` (centred, initial and flipped) and a Gaussian.

    The paper's caption says the Gaussian has standard deviation ``Lambda``; drawn here with
    variance ``Lambda dt`` (that of the Poisson count) so the asymmetry is what differs.
    """
    from scipy import stats

    plt = _plt()
    mu = rate * dt
    n = np.arange(0, 16)
    p = stats.poisson.pmf(n, mu)
    fig, ax = plt.subplots(figsize=(5, 3.6))
    ax.plot(n - mu, p, "-o", color="tab:blue", ms=4, label="Poisson, initial")
    ax.plot(-(n - mu), p, "-o", color="tab:green", ms=4, label="Poisson, flipped")
    x = np.linspace(-10, 10, 400)
    ax.plot(x, stats.norm.pdf(x, 0.0, math.sqrt(mu)), "--", color="tab:red", label="Gaussian")
    ax.set_xlabel(r"$n - \Lambda\Delta t$")
    ax.set_ylabel(r"$p(n)$")
    ax.set_title(rf"(b) $\Lambda = {rate:g}$, $\Delta t = {dt:g}$")
    ax.legend(frameon=False, fontsize=8)
    return _save(fig, out, "fig1b", formats)


def fig1c(out: Path, formats=("png", "pdf")) -> list[str]:
    """The tilted washboard ``sin x - s x`` and the cubic ``a x - b x^3/3``, with an inset."""
    plt = _plt()
    w, c = Washboard(), Cubic()
    fig, ax = plt.subplots(figsize=(5, 3.6))
    x = np.linspace(-12, 6, 1500)
    ax.plot(x, w.U(x), "-", color="tab:blue", label=rf"$\sin x - {w.tilt:g}\,x$")
    xc = np.linspace(-3.2, 3.2, 400)
    ax.plot(xc, c.U(xc), "--", color="tab:green", label=rf"$a x - b x^3/3$ ($a={c.a:g}$, $b={c.b:g}$)")
    ax.set_ylim(-6, 12)
    ax.set_xlabel("$x$")
    ax.set_ylabel("$U(x)$")
    ax.set_title("(c)")
    ax.legend(frameon=False, fontsize=8, loc="upper right")
    ins = ax.inset_axes([0.1, 0.55, 0.35, 0.35])
    xi = np.linspace(-0.3, 0.35, 300)
    ins.plot(xi, w.U(xi), "-", color="tab:blue")
    ins.plot(xi, c.U(xi), "--", color="tab:green")
    for xx in (c.x_min, c.x_max):
        ins.axvline(xx, color="0.7", lw=0.5)
    ins.tick_params(labelsize=6)
    return _save(fig, out, "fig1c", formats)


# ==================================================================================== Fig. 2
def _fig2_group(result: dict):
    gs = _groups_of(result, ("fig2",))
    gs = [g for g in gs if any("points" in g.get(k, {}) for k in SIGN_KEYS.values())]
    if gs:
        return gs[0]
    for g in _groups_of(result, ("ratio",)):
        if math.isclose(g["ratio"], 0.3, rel_tol=1e-9) and math.isclose(g["current"], 0.015, rel_tol=1e-9):
            if any("points" in g.get(k, {}) for k in SIGN_KEYS.values()):
                return g
    return None


def fig2(result: dict, out: Path, formats=("png", "pdf")):
    g = _fig2_group(result)
    if g is None:
        return None, "skipped: no Fig. 2 scan (r = 0.3, I = 0.015) in the archive"
    plt = _plt()
    dU = g["delta_U"]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    allx = np.concatenate(
        [np.asarray(g[k]["points"]["inv_theta"]) for k in SIGN_KEYS.values() if "points" in g.get(k, {})]
    )
    zoom_hi = allx.min() + 0.5 * np.ptp(allx) if allx.size > 1 else allx.max()
    for ax, zoom in zip(axes, (False, True), strict=True):
        for s, key in SIGN_KEYS.items():
            b = g.get(key, {})
            if "points" not in b:
                continue
            pt = b["points"]
            x = np.asarray(pt["inv_theta"])
            T, e = np.asarray(pt["T"]), np.asarray(pt["T_err"])  # noqa: N806
            sel = x <= zoom_hi * (1 + 1e-12) if zoom else np.ones_like(x, dtype=bool)
            fitted = np.asarray(pt["fit"], dtype=bool)
            st = _STYLE[s]
            ax.errorbar(
                x[sel & fitted],
                T[sel & fitted],
                yerr=e[sel & fitted],
                ls="none",
                marker=st["marker"],
                mfc="none",
                color=st["color"],
                ms=5,
                label=f"$T_{st['label']}$",
            )
            if np.any(sel & ~fitted):
                ax.errorbar(
                    x[sel & ~fitted],
                    T[sel & ~fitted],
                    yerr=e[sel & ~fitted],
                    ls="none",
                    marker=st["marker"],
                    mfc="none",
                    color=st["color"],
                    ms=5,
                    alpha=0.4,
                )
            f = b.get("fit")
            if f:
                xx = np.linspace(allx.min(), zoom_hi if zoom else allx.max(), 50)
                ax.plot(
                    xx,
                    np.exp(f["S"] * xx + f["logZ"]),
                    "-",
                    color=st["color"],
                    lw=1,
                    label=rf"fit: $S_{st['label']}/\Delta U = "
                    rf"{f['S_over_dU']:.3f}\pm{f['S_over_dU_err']:.3f}$",
                )
        ax.set_yscale("log")
        ax.set_xlabel(r"$1/\theta$")
        ax.set_ylabel(r"$T_\pm$")
        _top_axis(ax, lambda v, dU=dU: v * dU, lambda v, dU=dU: v / dU, r"$\Delta U/\theta$")
        ax.set_title("(b) zoom" if zoom else "(a)", loc="left")
        ax.text(0.98, 0.03, rf"$\lambda^2\Lambda/\theta = {g['ratio']:g}$, $I = {g['current']:g}$",
                transform=ax.transAxes, ha="right", va="bottom", fontsize=8)
        ax.legend(frameon=False, fontsize=7)
    return _save(fig, out, "fig2", formats), f"group {g['id']}"


# ==================================================================================== Figs. 3-4
def _scan_rows(result, scans, x_key: str):
    """One row per group of ``scans`` with a fit: ``(x, S+/dU, err, S-/dU, err, Gamma_S^n,
    err, Gamma_T^n, err, theta_ref, p+, p-)`` (``p``: the fits' chi-square p-values), sorted by
    ``x = group[x_key]`` (ratio or 1/I)."""
    rows = []
    for g in _groups_of(result, scans):
        sp, ep = _fit_value(g, "plus")
        sm, em = _fit_value(g, "minus")
        if g["scan"] == "gauss" and not math.isfinite(sm):
            sm, em = sp, ep  # the Gaussian limit is sign-blind
        if not math.isfinite(sp) and not math.isfinite(sm):
            continue
        gm = g["gamma"]
        pp, pm = _fit_p(g, "plus"), _fit_p(g, "minus")
        if g["scan"] == "gauss" and not math.isfinite(pm):
            pm = pp
        rows.append((g[x_key], sp, ep, sm, em)
                    + tuple(gm.get(k, _NAN) for k in ("gamma_S_n", "gamma_S_n_err", "gamma_T_n",
                                                      "gamma_T_n_err", "theta_ref"))
                    + (pp, pm))
    rows.sort()
    return np.array(rows, dtype=float).reshape(-1, 12)


def _ratio_data(result):
    return _scan_rows(result, ("ratio", "gauss"), "ratio")


def _lam_over_theta(result, default=20.0):
    for g in _groups_of(result, ("ratio",)):
        if g["ratio"] > 0:
            return float(g["lam_over_theta"])
    return default


def fig3_4(result: dict, out: Path, curves: dict | None, theta_ref: float, formats=("png", "pdf")):
    plt = _plt()
    data = _ratio_data(result)
    lot = _lam_over_theta(result)
    notes = {}
    for name in ("fig3", "fig4"):
        fig, ax = plt.subplots(figsize=(5.5, 4))
        if curves is not None:
            x = curves["x"]
            if name == "fig3":
                for s, key in SIGN_KEYS.items():
                    st = _STYLE[s]
                    ax.plot(
                        x,
                        curves[f"{key}_all"],
                        "-",
                        color=st["color"],
                        lw=1.2,
                        label=f"$S_{st['label']}$ all cumulants",
                    )
                    ax.plot(
                        x,
                        curves[f"{key}_3"],
                        "--",
                        color=st["color"],
                        lw=1,
                        label=f"$S^3_{st['label']}$ third cumulant",
                    )
            else:
                dS = curves["plus_all"] - curves["minus_all"]
                ax.plot(
                    x,
                    np.expm1(dS * (result.get("delta_U") or Cubic().delta_U) / theta_ref),
                    "-",
                    color="k",
                    lw=1.2,
                    label=r"$\Gamma_S$ (theory, all cumulants)",
                )
                dS3 = curves["plus_3"] - curves["minus_3"]
                ax.plot(
                    x,
                    np.expm1(dS3 * (result.get("delta_U") or Cubic().delta_U) / theta_ref),
                    "--",
                    color="0.5",
                    lw=1,
                    label=r"$\Gamma_S^3$ (theory, third cumulant)",
                )
        if data.size:
            if name == "fig3":
                _S_points(ax, data)
            else:
                _gamma_points(ax, data)
            notes[name] = f"{len(data)} group(s) of the ratio scan"
        else:
            notes[name] = "theory only: no ratio scan in the archive"
        if curves is None and not data.size:
            _plt().close(fig)
            notes[name] = "skipped: no ratio scan in the archive and no theory"
            continue
        ax.set_xlabel(r"$\lambda^2\Lambda/\theta$")
        ax.set_ylabel(r"$S_\pm/\Delta U$" if name == "fig3" else r"$\Gamma$")
        _top_axis(ax, lambda v, c=lot: v / c, lambda v, c=lot: v * c, "$I$")
        if name == "fig4":
            ax.set_title(rf"$\theta = {theta_ref:g}$", fontsize=9)
        ax.legend(frameon=False, fontsize=7)
        notes[name] = (_save(fig, out, name, formats), notes[name])
    return notes


# ==================================================================================== Figs. 5-6
def _poisson_data(result):
    return _scan_rows(result, ("poisson",), "inv_current")


def fig5_6(result: dict, out: Path, curves: dict | None, theta_ref: float, formats=("png", "pdf")):
    plt = _plt()
    data = _poisson_data(result)
    dU = result.get("delta_U") or Cubic().delta_U
    if not math.isfinite(dU):
        dU = Cubic().delta_U
    notes = {}
    if curves is None and not data.size:
        return {n: "skipped: no pure-Poisson scan in the archive and no theory" for n in ("fig5", "fig6")}
    note = (
        f"{len(data)} group(s) of the Poisson scan"
        if data.size
        else "theory only: no pure-Poisson scan in the archive"
    )
    # Fig. 5: two panels, the full range and 1/I <= 10.
    xmax = max([*(curves["x"] if curves is not None else []), *(data[:, 0] if data.size else [])])
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, (lo, hi), tag in zip(
        axes, ((0.0, xmax * 1.02), (0.0, min(10.0, xmax * 1.02))), ("(a)", "(b)"), strict=True
    ):
        if curves is not None:
            x = curves["x"]
            sel = x <= hi
            for s, key in SIGN_KEYS.items():
                st = _STYLE[s]
                ax.plot(
                    x[sel],
                    curves[f"{key}_all"][sel],
                    "--",
                    color=st["color"],
                    lw=1.2,
                    label=f"$S_{st['label']}$ all cumulants",
                )
                ax.plot(
                    x[sel],
                    curves[f"{key}_3"][sel],
                    "-",
                    color=st["color"],
                    lw=1,
                    label=f"$S^3_{st['label']}$ third cumulant",
                )
        if data.size:
            _S_points(ax, data, data[:, 0] <= hi)
        ax.set_xlim(lo, hi)
        ax.set_xlabel("$1/I$")
        ax.set_ylabel(r"$S_\pm/\Delta U$")
        ax.set_title(tag, loc="left")
        ax.legend(frameon=False, fontsize=7)
    notes["fig5"] = (_save(fig, out, "fig5", formats), note)
    # Fig. 6
    fig, ax = plt.subplots(figsize=(5.5, 4))
    if curves is not None:
        x = curves["x"]
        ax.plot(
            x,
            np.expm1((curves["plus_3"] - curves["minus_3"]) * dU / theta_ref),
            "-",
            color="k",
            lw=1,
            label=r"$\Gamma_S^3$ (third cumulant)",
        )
        ax.plot(
            x,
            np.expm1((curves["plus_all"] - curves["minus_all"]) * dU / theta_ref),
            "--",
            color="k",
            lw=1.2,
            label=r"$\Gamma_S$ (all cumulants)",
        )
    if data.size:
        _gamma_points(ax, data)
    ax.set_xlabel("$1/I$")
    ax.set_ylabel(r"$\Gamma$")
    ax.set_title(rf"$\theta = {theta_ref:g}$", fontsize=9)
    ax.legend(frameon=False, fontsize=7)
    notes["fig6"] = (_save(fig, out, "fig6", formats), note)
    return notes


def _gamma_points(ax, data) -> None:
    """The measured ``Gamma_S^n`` (columns 5, 6) and ``Gamma_T^n`` (7, 8) of a scan's rows
    (column 0: the scan variable), where finite (Figs. 4 and 6)."""
    for col, marker, ms, color, label in ((5, "+", 9, "tab:purple", r"$\Gamma_S^n$"),
                                          (7, "x", 7, "tab:orange", r"$\Gamma_T^n$")):
        ok = np.isfinite(data[:, col])
        ax.errorbar(data[ok, 0], data[ok, col], yerr=data[ok, col + 1], ls="none", marker=marker, ms=ms,
                    color=color, capsize=2, label=label)


# ==================================================================================== local slopes
#: Neighbours closer than this in ``DeltaU/theta`` are not differenced (the reference point at
#: 4.05 next to 4.00 would give a slope with a 17x larger error); the later one is dropped.
SLOPE_MIN_STEP = 0.25


def _slope_panel(ax, g: dict) -> bool:
    """One group: local slopes of both signs over ``S_all``, the fit's slope curve, theory = 1."""
    from .fit import MODELS, fit_model, local_slopes

    dU = g["delta_U"]
    drawn = False
    for s, key in SIGN_KEYS.items():
        b = g.get(key, {})
        p, c = b.get("points"), b.get("fit_corrected", {})
        if p is None or "S" not in c:
            continue
        st = _STYLE[s]
        th_all = b.get("theory", {}).get("all", {})
        norm = th_all["S"] if th_all.get("exists") else c["S"]  # no theory: the corrected action
        th, T, e = (np.asarray(p[k], float) for k in ("theta", "T", "T_err"))  # noqa: N806
        ok = np.isfinite(T) & (e > 0)
        th, T, e = th[ok], T[ok], e[ok]  # noqa: N806
        order = np.argsort(1.0 / th)
        keep, last = [], -np.inf
        for i in order:
            if dU / th[i] - last >= SLOPE_MIN_STEP:
                keep.append(i)
                last = dU / th[i]
        keep = np.array(keep)
        if keep.size < 2:
            continue
        ls = local_slopes(th[keep], T[keep], e[keep])
        inw = ls.theta_a <= c["theta_max"] * (1 + 1e-9)  # both ends in the window (theta_b < theta_a)
        for sel, alpha in ((inw, 1.0), (~inw, 0.35)):
            ax.errorbar(ls.theta_eff[sel] / norm, ls.slope[sel] / norm, yerr=ls.slope_err[sel] / norm,
                        ls="none", marker=st["marker"], mfc="none", color=st["color"], ms=4, capsize=2,
                        alpha=alpha)
        win = (th >= c["theta_min"] * (1 - 1e-9)) & (th <= c["theta_max"] * (1 + 1e-9))
        model = c["model"]
        if model in MODELS and win.sum() > 2 + len(MODELS[model]):
            m = fit_model(th[win], T[win], e[win], model, theta_unit=c.get("theta_unit", dU))
            xx = np.linspace(0.0, float(c["theta_max"]), 60)[1:]  # the window only
            ax.plot(np.r_[0.0, xx] / norm, np.r_[m.S, m.slope(xx)] / norm, "-", color=st["color"], lw=1)
        ax.errorbar([0.0], [c["S"] / norm], yerr=[c["S_err"] / norm], marker="D", color=st["color"], ms=5,
                    capsize=3, ls="none")
        if th_all.get("exists"):
            th3 = b.get("theory", {}).get("3", {})
            if th3.get("exists"):
                ax.axhline(th3["S"] / norm, color=st["color"], ls=":", lw=0.8)
        drawn = True
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_title(g["id"], fontsize=8)
    ax.tick_params(labelsize=7)
    return drawn


def fig_slopes(result: dict, out: Path, scan: str, formats=("png", "pdf")):
    """Local slopes of every group of ``scan`` (``"fig2"``, ``"ratio"`` or ``"poisson"``).

    Each panel: ``d log T/d(1/theta)`` between neighbouring points (markers: circles ``+``,
    squares ``-``; faint: outside the finite-barrier window) against ``theta_eff =
    sqrt(theta_a theta_b)``, both divided by the all-cumulant action ``S_all`` of the sign (by
    the corrected action where there is no connection), so that the theory is the line at 1
    (third-cumulant truncation: dotted). Lines: the slope of the chosen finite-barrier model,
    extrapolated to ``theta = 0``, where the diamond is the corrected action with its error.

    Returns
    -------
    (list of str or None, str)
        The files written (None when the scan has no fitted group) and a note.
    """
    gs = [dict(g, id=gid) for gid, g in result["groups"].items()
          if (gid == "fig2" if scan == "fig2" else (g["scan"] == scan and gid != "fig2"))]
    gs = [g for g in gs if any("fit_corrected" in g.get(k, {}) for k in SIGN_KEYS.values())]
    if not gs:
        return None, f"skipped: no finite-barrier fit in scan {scan!r}"
    plt = _plt()
    ncol = min(len(gs), 4)
    nrow = -(-len(gs) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.2 * ncol, 2.5 * nrow), squeeze=False)
    for ax, g in zip(axes.flat, gs, strict=False):
        _slope_panel(ax, g)
    for ax in axes.flat[len(gs):]:
        ax.set_visible(False)
    for ax in axes[-1, :]:
        ax.set_xlabel(r"$\theta/S_{\rm all}$", fontsize=8)
    for ax in axes[:, 0]:
        ax.set_ylabel(r"$(d\log T/d\theta^{-1})/S_{\rm all}$", fontsize=8)
    fig.suptitle("local slopes (o: +, s: -), finite-barrier fit and its extrapolation (diamond: corrected S);"
                 " theory all cumulants = 1, dotted: 3rd cumulant", fontsize=9)
    fig.tight_layout()
    name = f"slopes_{scan}"
    return _save(fig, out, name, formats), f"{len(gs)} groups"


# ==================================================================================== driver
def _theta_ref(result: dict, scans, default: float = 0.00042) -> float:
    for g in _groups_of(result, scans):
        t = g.get("theta_ref", _NAN)
        if t is not None and math.isfinite(t):
            return float(t)
    return default


def draw_all(
    archive_path, out_dir, *, theory: bool = True, formats=("png", "pdf"), curve_points: int = 21
) -> dict:
    """Draw every figure of the paper from a sweep archive into ``out_dir``.

    Parameters
    ----------
    archive_path : str or os.PathLike
        Archive written by ``escape sweep`` (analysed here, nothing is written to it).
    out_dir : str or os.PathLike
        Created if missing; receives ``fig1b.png``, ``fig1c.png``, ``fig2.png`` ... ``fig6.png``
        and the same as PDF.
    theory : bool
        Draw the WKB lines (and compute the actions of the analysis).
    formats : sequence of str
        File types (matplotlib names).
    curve_points : int
        Points per theory curve (the ratio curve; the 1/I curve gets about 1.5 times as many).

    Returns
    -------
    dict
        Figure name -> what was drawn (the data used, "theory only: ...", or "skipped: ...").
    """
    result = analyze(archive_path, write=False, theory=theory)
    return draw_result(result, out_dir, theory=theory, formats=formats, curve_points=curve_points)


def draw_result(result: dict, out_dir, *, theory: bool = True, formats=("png", "pdf"),
                curve_points: int = 21) -> dict:
    """``draw_all`` from an analysis result (``escape.analysis.analyze`` or ``analyze_runs``)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    report = {}
    report["fig1b"] = f"drawn ({', '.join(fig1b(out, formats))})"
    report["fig1c"] = f"drawn ({', '.join(fig1c(out, formats))})"
    files, note = fig2(result, out, formats)
    report["fig2"] = note if files is None else f"{note} ({', '.join(files)})"
    cache = out / ".theory-cache.json"
    alpha = next((g["alpha"] for g in result["groups"].values()), 0.5)
    # Ratio scan theory (Figs. 3-4).
    th_r = _theta_ref(result, ("ratio",))
    curves_r = None
    if theory:
        rs = np.linspace(0.0, 1.0, max(curve_points, 2))
        curves_r = theory_curves(
            "ratio", rs, theta=th_r, alpha=alpha, lam_over_theta=_lam_over_theta(result), cache=cache
        )
    for name, v in fig3_4(result, out, curves_r, th_r, formats).items():
        report[name] = v if isinstance(v, str) else f"{v[1]} ({', '.join(v[0])})"
    # Poisson scan theory (Figs. 5-6).
    th_p = _theta_ref(result, ("poisson",))
    curves_p = None
    if theory:
        data = _poisson_data(result)
        top = max(40.0, float(data[:, 0].max()) * 1.1 if data.size else 40.0)
        n = max(curve_points, 4)
        xs = np.unique(np.concatenate([np.linspace(1.0, 10.0, n // 2), np.linspace(10.0, top, n)]))
        curves_p = theory_curves("poisson", xs, theta=th_p, alpha=alpha, cache=cache)
    for name, v in fig5_6(result, out, curves_p, th_p, formats).items():
        report[name] = v if isinstance(v, str) else f"{v[1]} ({', '.join(v[0])})"
    for scan in ("fig2", "ratio", "poisson"):
        files, note = fig_slopes(result, out, scan, formats)
        report[f"slopes_{scan}"] = note if files is None else f"{note} ({', '.join(files)})"
    return report
