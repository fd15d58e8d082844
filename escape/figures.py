"""The paper's figures from a sweep archive: Fig. 1(b, c) and Figs. 2-6, as PNG and PDF.

``draw_all(archive, out_dir)`` reads the analysis stored in the archive when it is current
(``escape.analysis.stored_analysis``), else analyses it in memory (``escape.analysis.analyze``),
takes the WKB theory curves from ``escape.analysis.result_theory`` (the curves shipped with the
package when their key matches, else the user's cache, else solved and kept there) and the
tabulated analysis from ``escape.analysis.ratio_data``/``poisson_data`` (``ScanData``), and
draws (this module only draws)

- ``fig1b``: Poisson distributions (``Lambda = 4.5``, ``dt = 1``) of the centred count, initial
  and flipped, and a Gaussian of the same variance (no data needed);
- ``fig1c``: the washboard and cubic potentials with a labelled inset around the well (no data);
- ``fig2``: ``T_pm`` against ``1/theta`` (log scale) with the fitted lines, upper axis
  ``DeltaU/theta``, unfitted points faded; (b) zooms on the large-``theta`` end (every
  unfitted point and the first half of the fitted ones; with few points, the lower half of
  the ``1/theta`` range);
- ``fig3``: ``S_pm/DeltaU`` against the ratio ``r``, upper axis ``I``; the Gaussian limit
  (scan ``gauss``) one black star;
- ``fig4``: ``Gamma_S`` (theory), ``Gamma_S^n`` (+) and ``Gamma_T^n`` (x) against ``r``;
- ``fig5``: ``S_pm/DeltaU`` against ``1/I`` (pure Poisson), two panels: the data's range
  (the theory's without data) and ``1/I <= 10``;
- ``fig6``: (a) ``1 + Gamma`` against ``1/I`` on a log axis (``Gamma`` comes close to ``-1``;
  the range of Fig. 5(a)), (b) ``Z_+/Z_- = (1 + Gamma_T^n)/(1 + Gamma_S^n)``;
- ``slopes_fig2``, ``slopes_ratio``, ``slopes_poisson`` (``fig_slopes``): per group of the scan,
  the local slopes ``d log T / d(1/theta)`` against ``theta``, both in units of the
  all-cumulant action, with the straight line's action and, where the analysis has one, the
  finite-barrier fit's slope curve and its extrapolation to ``theta -> 0``; not written when
  no group has two points of a sign.

One convention everywhere: theory lines are solid for all cumulants and dashed for the
third-cumulant truncation (also for Fig. 5, where the paper has the reverse), and the legend
says so. Simulation is drawn as markers with error bars (``+``: circles, ``-``: squares); in
Figs. 3 and 5 these are the finite-barrier (corrected) actions ``fit_corrected`` where the
analysis has them, with the straight-line actions faint. A fit with a chi-square p-value
below ``REJECT_P`` is a cross in Figs. 2-6. ``Gamma_T^n = T_+/T_- - 1`` (simulated times at
``theta_ref``) and ``Gamma_S^n = exp((S_+ - S_-)/theta_ref) - 1`` (straight-line actions) are
defined in the legends. A figure whose scan is absent from the archive is drawn from theory
only (Figs. 3-6) or skipped (Fig. 2); ``draw_all`` says which (``escape figures``: what was
drawn on stdout, what was skipped on stderr).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .analysis import (
    SIGN_KEYS,
    GroupAnalysis,
    ScanData,
    SweepAnalysis,
    analyze,
    barrier,
    fig2_group,
    fig2_zoom,
    gauss_limit,
    on_common_grid,
    poisson_data,
    ratio_data,
    ratio_lam_over_theta,
    result_theory,
    scan_theta_ref,
    sign_slopes,
    stored_analysis,
)
from .fit import log1p_gamma_S, z_ratio
from .potential import Cubic, Washboard

__all__ = ["draw_all", "draw_result", "fig1b", "fig1c", "fig2", "fig3_4", "fig5_6", "fig_slopes", "REJECT_P"]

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


#: A fit whose chi-square p-value is below this is not an exponential (docs/results.md: the
#: ``s = -1`` end of the Poisson scan); its slope is drawn with a cross, not as a measured action.
REJECT_P = 1e-4


def _top_axis(ax, fwd, inv, label):
    sec = ax.secondary_xaxis("top", functions=(fwd, inv))
    sec.set_xlabel(label)
    return sec


def _S_points(ax, data: ScanData, sel=None):  # noqa: N802
    """The simulated ``S_pm/DeltaU`` of a scan (``ScanData``): the finite-barrier (corrected)
    action as open markers with error bars where the analysis has one, else the straight-line
    action; the straight-line actions faintly next to the corrected ones; a fit with
    p < REJECT_P as a cross."""
    x = data.x
    sel = np.ones(len(data), bool) if sel is None else sel
    for s in SIGN_KEYS:
        S, S_err, p_line, Sc, Sc_err, p_corr = data.actions(s)  # noqa: N806
        st = _STYLE[s]
        corr = np.isfinite(Sc)
        val = np.where(corr, Sc, S)
        err = np.where(corr, Sc_err, S_err)
        p = np.where(corr, p_corr, p_line)
        bad = sel & (p < REJECT_P)
        good = sel & ~bad & np.isfinite(val)
        have = corr[good]
        what = ("finite-barrier fit" if have.all() else "straight-line fit" if not have.any()
                else "finite-barrier fit, else straight line")
        ax.errorbar(x[good], val[good], yerr=err[good], ls="none", marker=st["marker"],
                    mfc="none", color=st["color"], ms=6, capsize=2,
                    label=f"$S_{st['label']}$ simulation ({what})")
        if bad.any():
            ax.plot(x[bad], val[bad], ls="none", marker="x", color=st["color"], ms=8, mew=1.5,
                    label=f"$S_{st['label']}$: fit rejected, not exponential (p < {REJECT_P:g})")
        faint = sel & corr & np.isfinite(S)
        if faint.any():
            lbad = faint & (p_line < REJECT_P)
            fl = faint & ~lbad
            ax.errorbar(x[fl], S[fl], yerr=S_err[fl], ls="none",
                        marker=st["marker"], ms=3.5, color=st["color"], alpha=0.35, capsize=0,
                        label=f"$S_{st['label']}$ straight-line fit (faint)")
            if lbad.any():
                ax.plot(x[lbad], S[lbad], ls="none", marker="x", color=st["color"], ms=5,
                        alpha=0.35)


def _curve_to(c: dict, xmax: float):
    """A theory curve's ``(x, S)`` up to ``xmax``, ending at ``xmax`` (interpolated) where the
    curve's solved range runs past it, so that it reaches the frame's edge and not beyond."""
    x, y = np.asarray(c["x"], float), np.asarray(c["S"], float)
    sel = x <= xmax
    if math.isfinite(xmax) and sel.any() and (x > xmax).any() and np.isfinite(y[x > xmax][0]):
        return np.r_[x[sel], xmax], np.r_[y[sel], np.interp(xmax, x, y)]
    return x[sel], y[sel]


def _theory_lines(ax, curves, xmax=np.inf):
    """``S_pm/DeltaU`` theory: all cumulants solid, third-cumulant truncation dashed (every figure)."""
    for s, key in SIGN_KEYS.items():
        st = _STYLE[s]
        for mode, ls, lw, lab in (("all", "-", 1.2, "all cumulants"), ("3", "--", 1.0, "third cumulant")):
            x, y = _curve_to(curves[f"{key}_{mode}"], xmax)
            sup = "" if mode == "all" else "^3"
            ax.plot(x, y, ls, color=st["color"], lw=lw,
                    label=f"$S{sup}_{st['label']}$ theory, {lab} ({'solid' if ls == '-' else 'dashed'})")


def _gamma_theory(curves, mode, dU, theta_ref):  # noqa: N803
    x, sp, sm = on_common_grid(curves, f"plus_{mode}", f"minus_{mode}")
    return x, log1p_gamma_S(sp, sm, theta_ref, unit=dU)  # log(1 + Gamma_S)


GAMMA_T_LABEL = r"$\Gamma_T^n = T_+/T_- - 1$ at $\theta_{\rm ref}$ (simulated)"
GAMMA_S_LABEL = r"$\Gamma_S^n = e^{(S_+ - S_-)/\theta_{\rm ref}} - 1$ (fitted straight-line $S_\pm$)"


def _gamma_rejected(data: ScanData):
    return (data.p_plus < REJECT_P) | (data.p_minus < REJECT_P)


def _gamma_points(ax, data: ScanData, log: bool = False) -> None:
    """The measured ``Gamma_S^n`` and ``Gamma_T^n`` of a scan against its variable ``x``,
    where finite (Figs. 4 and 6); ``log``: ``1 + Gamma``. ``Gamma_S^n`` from a rejected fit
    (either sign, p < REJECT_P) is a cross."""
    off = 1.0 if log else 0.0
    bad = _gamma_rejected(data)
    x = data.x
    for val, err, marker, ms, color, label in (
            (data.gamma_S_n, data.gamma_S_n_err, "+", 9, "tab:purple", GAMMA_S_LABEL),
            (data.gamma_T_n, data.gamma_T_n_err, "x", 7, "tab:orange", GAMMA_T_LABEL)):
        ok = np.isfinite(val) & (~bad if val is data.gamma_S_n else True)
        ax.errorbar(x[ok], val[ok] + off, yerr=err[ok], ls="none", marker=marker, ms=ms,
                    color=color, capsize=2, label=label)
    rb = bad & np.isfinite(data.gamma_S_n)
    if rb.any():
        ax.plot(x[rb], data.gamma_S_n[rb] + off, ls="none", marker="x", ms=11, mew=2, color="tab:purple",
                label=rf"$\Gamma_S^n$ from a rejected fit (p < {REJECT_P:g})")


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
    """The tilted washboard ``sin x - s x`` and the cubic ``a x - b x^3/3``, with an inset
    around the well (lower left, where neither curve runs)."""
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
    ins = ax.inset_axes([0.2, 0.15, 0.3, 0.28])
    xi = np.linspace(-0.3, 0.35, 300)
    ins.plot(xi, w.U(xi), "-", color="tab:blue")
    ins.plot(xi, c.U(xi), "--", color="tab:green")
    for xx in (c.x_min, c.x_max):
        ins.axvline(xx, color="0.7", lw=0.5)
    ins.set_xlabel("$x$", fontsize=7, labelpad=1)
    ins.set_ylabel("$U(x)$", fontsize=7, labelpad=1)
    ins.set_title(r"well: $x_{\min}$, $x_{\max}$ (grey)", fontsize=6, pad=2)
    ins.tick_params(labelsize=6)
    return _save(fig, out, "fig1c", formats)


# ==================================================================================== Fig. 2
def fig2(result: SweepAnalysis, out: Path, formats=("png", "pdf")):
    g = fig2_group(result)
    if g is None:
        return None, "skipped: no Fig. 2 scan (r = 0.3, I = 0.015) in the archive"
    plt = _plt()
    dU = g.delta_U
    fig, axes = plt.subplots(1, 2, figsize=(10.5, 4))
    fig.subplots_adjust(wspace=0.32)
    allx = np.concatenate([b.points.inv_theta for _, b in g.signs() if b.points is not None])
    zoom_hi = fig2_zoom(g)
    for ax, zoom in zip(axes, (False, True), strict=True):
        for s, b in g.signs():
            if b.points is None:
                continue
            pt = b.points
            x, T, e = pt.inv_theta, pt.T, pt.T_err  # noqa: N806
            sel = x <= zoom_hi * (1 + 1e-9) if zoom else np.ones_like(x, dtype=bool)
            fitted = pt.fit
            st = _STYLE[s]
            f = b.line
            rejected = f is not None and float(f.p_value) < REJECT_P
            m = sel & fitted
            if rejected:
                ax.plot(x[m], T[m], ls="none", marker="x", color=st["color"], ms=7,
                        label=f"$T_{st['label']}$ fitted, fit rejected (p < {REJECT_P:g})")
            else:
                ax.errorbar(x[m], T[m], yerr=e[m], ls="none", marker=st["marker"], mfc="none",
                            color=st["color"], ms=5, label=f"$T_{st['label']}$ (fitted)")
            if np.any(sel & ~fitted):
                m = sel & ~fitted
                ax.errorbar(x[m], T[m], yerr=e[m], ls="none", marker=st["marker"], mfc="none",
                            color=st["color"], ms=5, alpha=0.4, label=f"$T_{st['label']}$ not fitted (faded)")
            if f is not None:
                xx = np.linspace(allx.min(), zoom_hi if zoom else allx.max(), 50)
                S, S_err = b.line_S_over_dU()  # noqa: N806
                ax.plot(xx, f.T(1.0 / xx), "--" if rejected else "-", color=st["color"], lw=1,
                        label=rf"fit: $S_{st['label']}/\Delta U = {S:.3f}\pm{S_err:.3f}$, "
                        f"p = {f.p_value:.2g}")
        ax.set_yscale("log")
        ax.set_xlabel(r"$1/\theta$")
        ax.set_ylabel(r"$T_\pm$", labelpad=8)
        if zoom:
            ax.set_xlim(allx.min() - 0.04 * (zoom_hi - allx.min()), zoom_hi + 0.04 * (zoom_hi - allx.min()))
        _top_axis(ax, lambda v, dU=dU: v * dU, lambda v, dU=dU: v / dU, r"$\Delta U/\theta$")
        ax.set_title("(b) zoom on the large-$\\theta$ end" if zoom else "(a)", loc="left")
        ax.text(0.98, 0.03, rf"$\lambda^2\Lambda/\theta = {g.ratio:g}$, $I = {g.current:g}$",
                transform=ax.transAxes, ha="right", va="bottom", fontsize=8)
        ax.legend(frameon=False, fontsize=7, loc="upper left")
    return _save(fig, out, "fig2", formats), f"group {g.id}"


# ==================================================================================== Figs. 3-4
def _gauss_points(ax, result: SweepAnalysis) -> int:
    """The groups of scan ``gauss`` (the Gaussian limit, sign-blind: one point each, whatever
    sign was simulated) in Fig. 3: a black star at their ratio from the more precise (smaller
    error) of their straight-line and finite-barrier actions; a cross where that fit is
    rejected (p < REJECT_P). Returns the number of points drawn."""
    n = 0
    for ratio, val, err, what, p in gauss_limit(result):
        bad = p < REJECT_P
        ax.errorbar([ratio], [val], yerr=[err], ls="none", marker="x" if bad else "*", ms=11, mfc="none",
                    color="k", capsize=2, zorder=3,
                    label=None if n else f"Gaussian limit, simulation ({what}{', rejected' if bad else ''})")
        n += 1
    return n


def fig3_4(result: SweepAnalysis, out: Path, curves: dict | None, theta_ref: float, formats=("png", "pdf")):
    plt = _plt()
    data = ratio_data(result)
    lot = ratio_lam_over_theta(result)
    dU = barrier(result)
    notes = {}
    for name in ("fig3", "fig4"):
        if curves is None and not len(data) and not (name == "fig3" and result.of_scans(("gauss",))):
            notes[name] = "skipped: no ratio scan in the archive and no theory"
            continue
        fig, ax = plt.subplots(figsize=(5.5, 4.4))
        if curves is not None:
            if name == "fig3":
                _theory_lines(ax, curves)
            else:
                for mode, ls, color, lab in (("all", "-", "k", r"$\Gamma_S$ theory, all cumulants (solid)"),
                                             ("3", "--", "0.45",
                                              r"$\Gamma_S^3$ theory, third cumulant (dashed)")):
                    x, lg = _gamma_theory(curves, mode, dU, theta_ref)
                    ax.plot(x, np.expm1(lg), ls, color=color, lw=1.2 if mode == "all" else 1.0, label=lab)
        ng = _gauss_points(ax, result) if name == "fig3" else 0
        gauss = f" and {ng} of the Gaussian limit" if ng else ""
        if len(data):
            if name == "fig3":
                _S_points(ax, data)
            else:
                _gamma_points(ax, data)
            notes[name] = f"{len(data)} group(s) of the ratio scan{gauss}"
        else:
            notes[name] = f"theory only: no ratio scan in the archive{gauss}"
        ax.set_xlabel(r"$\lambda^2\Lambda/\theta$")
        ax.set_ylabel(r"$S_\pm/\Delta U$" if name == "fig3" else r"$\Gamma$")
        _top_axis(ax, lambda v, c=lot: v / c, lambda v, c=lot: v * c, "$I$")
        if name == "fig4":
            ax.text(0.03, 0.03, rf"$\theta = \theta_{{\rm ref}} = {theta_ref:g}$", transform=ax.transAxes,
                    fontsize=8, ha="left", va="bottom")
        ax.legend(frameon=False, fontsize=6.5, loc="best")
        notes[name] = (_save(fig, out, name, formats), notes[name])
    return notes


# ==================================================================================== Figs. 5-6
def _fig5_ylim(ax, data: ScanData) -> tuple[float, float]:
    """The y-range of Fig. 5(a): the data with their error bars and the theory lines drawn,
    but at most 1.15 times the largest action measured (``S_-`` diverges at the end of its
    connection)."""
    vals = np.column_stack([data.S_plus + data.S_plus_err, data.S_minus + data.S_minus_err,
                            data.Sc_plus + data.Sc_plus_err, data.Sc_minus + data.Sc_minus_err,
                            data.S_plus - data.S_plus_err, data.S_minus - data.S_minus_err,
                            data.Sc_plus - data.Sc_plus_err, data.Sc_minus - data.Sc_minus_err])
    th = [y for ln in ax.get_lines() for y in np.asarray(ln.get_ydata(), float)]
    top = 1.15 * np.nanmax(vals)
    lo, hi = np.nanmin([*th, np.nanmin(vals)]), min(top, np.nanmax([*th, np.nanmax(vals)]))
    return lo - 0.04 * (hi - lo), hi + 0.04 * (hi - lo)


def fig5_6(result: SweepAnalysis, out: Path, curves: dict | None, theta_ref: float, formats=("png", "pdf")):
    plt = _plt()
    data = poisson_data(result)
    dU = barrier(result)
    notes = {}
    if curves is None and not len(data):
        return {n: "skipped: no pure-Poisson scan in the archive and no theory" for n in ("fig5", "fig6")}
    note = (
        f"{len(data)} group(s) of the Poisson scan"
        if len(data)
        else "theory only: no pure-Poisson scan in the archive"
    )
    # Fig. 5: two panels, the data's range (the theory's without data) and 1/I <= 10.
    cx = [v for k, c in (curves or {}).items() if k != "key" for v in c["x"]]
    xmax = 1.04 * float(data.x.max()) if len(data) else max(cx)
    fig, axes = plt.subplots(1, 2, figsize=(10.5, 4.4))
    for ax, hi, tag in zip(axes, (xmax, min(10.0, xmax)), ("(a)", "(b)"), strict=True):
        if curves is not None:
            _theory_lines(ax, curves, hi)
        if len(data):
            _S_points(ax, data, data.x <= hi)
        ax.set_xlim(0.0, hi)
        if len(data) and tag == "(a)":
            ax.set_ylim(*_fig5_ylim(ax, data))
        ax.set_xlabel("$1/I$")
        ax.set_ylabel(r"$S_\pm/\Delta U$")
        ax.set_title(tag, loc="left")
        ax.legend(frameon=False, fontsize=6.5, loc="upper left")
    notes["fig5"] = (_save(fig, out, "fig5", formats), note)
    # Fig. 6: (a) 1 + Gamma on a log axis; (b) (1 + Gamma_T^n)/(1 + Gamma_S^n) = Z_+/Z_-.
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10.5, 4.4))
    fig.subplots_adjust(wspace=0.3)
    if curves is not None:
        for mode, ls, lab in (("all", "-", r"$1 + \Gamma_S$ theory, all cumulants (solid)"),
                              ("3", "--", r"$1 + \Gamma_S^3$ theory, third cumulant (dashed)")):
            gx, glg = _gamma_theory(curves, mode, dU, theta_ref)
            x, lg = _curve_to({"x": gx, "S": glg}, xmax)
            ax.plot(x, np.exp(lg), ls, color="k", lw=1.2 if mode == "all" else 1.0, label=lab)
    ax.set_xlim(0.0, xmax)  # as Fig. 5(a): the data's range
    if len(data):
        _gamma_points(ax, data, log=True)
        bad = _gamma_rejected(data)
        z, ze = z_ratio(data.gamma_T_n, data.gamma_T_n_err, data.gamma_S_n, data.gamma_S_n_err)
        ok = np.isfinite(z) & ~bad
        bx.errorbar(data.x[ok], z[ok], yerr=ze[ok], ls="none", marker="D", mfc="none", ms=5,
                    color="tab:green",
                    capsize=2, label=r"$(1 + \Gamma_T^n)/(1 + \Gamma_S^n) = Z_+/Z_-$")
        rb = np.isfinite(z) & bad
        if rb.any():
            bx.plot(data.x[rb], z[rb], ls="none", marker="x", ms=9, mew=1.5, color="tab:green",
                    label=rf"from a rejected fit (p < {REJECT_P:g})")
    bx.axhline(1.0, color="0.6", lw=0.8, label="$Z_+ = Z_-$")
    ax.set_yscale("log")
    if len(data):  # 1 + Gamma_S falls by many decades at the end of the S_- connection: clip below the data
        v = 1.0 + np.column_stack([data.gamma_S_n, data.gamma_T_n])
        ax.set_ylim(bottom=0.05 * np.nanmin(np.where(v > 0, v, np.nan)), top=3.0)
    ax.set_ylabel(r"$1 + \Gamma$")
    bx.set_ylabel(r"$Z_+/Z_-$")
    for a_, tag in ((ax, "(a)"), (bx, "(b)")):
        a_.set_xlabel("$1/I$")
        a_.set_title(tag, loc="left")
        a_.text(0.97, 0.97 if a_ is ax else 0.03, rf"$\theta_{{\rm ref}} = {theta_ref:g}$",
                transform=a_.transAxes,
                fontsize=8, ha="right", va="top" if a_ is ax else "bottom")
    ax.legend(frameon=False, fontsize=6.5, loc="lower left")
    bx.legend(frameon=False, fontsize=7, loc="upper left")
    notes["fig6"] = (_save(fig, out, "fig6", formats), note)
    return notes


# ==================================================================================== local slopes
def _slope_panel(ax, g: GroupAnalysis) -> list | None:
    """One group: local slopes of both signs over ``S_all``, the fits' slopes, theory = 1.
    Returns why a sign has no finite-barrier fit (``"+: status"``), or None where no sign
    has a local slope (nothing drawn but the reference line)."""
    dU = g.delta_U
    drawn, why = False, []
    for s, b in g.signs():
        got = sign_slopes(b, dU)
        if got is None:
            continue
        ls, norm = got
        c, st = b.corrected, _STYLE[s]
        inw = (ls.theta_a <= c.theta_max * (1 + 1e-9) if c is not None  # both ends in the window
               else np.ones(ls.slope.size, bool))
        for sel, alpha in ((inw, 1.0), (~inw, 0.35)):
            ax.errorbar(ls.theta_eff[sel] / norm, ls.slope[sel] / norm, yerr=ls.slope_err[sel] / norm,
                        ls="none", marker=st["marker"], mfc="none", color=st["color"], ms=4, capsize=2,
                        alpha=alpha)
        if b.line is not None:  # the straight line: one slope over its fit range
            ax.plot(np.array([b.line.theta_min, b.line.theta_max]) / norm, [b.line.S / norm] * 2, "--",
                    color=st["color"], lw=1)
        if c is not None:
            m = c.chosen_model()  # the stored coefficients of the chosen model
            if m is not None:
                xx = np.linspace(0.0, float(c.theta_max), 60)[1:]  # the window only
                ax.plot(np.r_[0.0, xx] / norm, np.r_[m.S, m.slope(xx)] / norm, "-", color=st["color"], lw=1)
            rejected = float(c.p_value) < REJECT_P  # not exponential: a cross, as in Figs. 2-6
            ax.errorbar([0.0], [c.S / norm], yerr=[c.S_err / norm], marker="x" if rejected else "D",
                        color=st["color"], ms=7 if rejected else 5, capsize=3, ls="none")
        elif b.corrected_status:
            why.append(f"{st['label']}: {b.corrected_status}")
        th3 = b.theory.get("3")
        if th3 is not None and th3.exists and b.theory.get("all") is not None and b.theory["all"].exists:
            ax.axhline(th3.S / norm, color=st["color"], ls=":", lw=0.8)
        drawn = True
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_title(g.id, fontsize=8)
    ax.tick_params(labelsize=7)
    ax.xaxis.get_major_locator().set_params(nbins=5)
    if drawn and why:
        ax.text(0.98, 0.03, f"no finite-barrier fit ({', '.join(w.split(':')[0] for w in why)})",
                transform=ax.transAxes, fontsize=6, ha="right", va="bottom", color="0.3")
    return why if drawn else None


def fig_slopes(result: SweepAnalysis, out: Path, scan: str, formats=("png", "pdf")):
    """Local slopes of every group of ``scan`` (``"fig2"``, ``"ratio"`` or ``"poisson"``) that
    has two points of a sign to difference.

    Each panel: ``d log T/d(1/theta)`` between neighbouring points (markers: circles ``+``,
    squares ``-``; faint: outside the finite-barrier window) against ``theta_eff =
    sqrt(theta_a theta_b)``, both divided by the all-cumulant action ``S_all`` of the sign (by
    the corrected action where there is no connection, by the straight line's without either),
    so that the theory is the line at 1 (third-cumulant truncation: dotted). Dashed: the
    straight line's action over its fit range. Solid: the slope of the chosen finite-barrier
    model, extrapolated to ``theta = 0``, where the diamond is the corrected action with its
    error; a group without a finite-barrier fit says why in its panel.

    Returns
    -------
    (list of str or None, str)
        The files written (None, and nothing written, when no group has a local slope) and a note.
    """
    scans = ("ratio", "gauss") if scan == "ratio" else (scan,)  # the Gaussian limit is r = 0
    gs = [g for gid, g in result.groups.items()
          if (gid == "fig2" if scan == "fig2" else (g.scan in scans and gid != "fig2"))]
    if not gs:
        return None, f"skipped: no group of scan {scan!r} in the archive"
    gs = [g for g in gs if any(sign_slopes(b, g.delta_U) is not None for _, b in g.signs())]
    if not gs:
        return None, f"skipped: no group of scan {scan!r} has two points of a sign to difference"
    plt = _plt()
    ncol = min(len(gs), 4)
    nrow = -(-len(gs) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.2 * ncol, 2.5 * nrow), squeeze=False)
    why = sorted({w.split(": ", 1)[1] for ax, g in zip(axes.flat, gs, strict=False)
                  for w in _slope_panel(ax, g)})
    for ax in axes.flat[len(gs):]:
        ax.set_visible(False)
    for ax in axes[-1, :]:
        ax.set_xlabel(r"$\theta/S_{\rm all}$", fontsize=8)
    for ax in axes[:, 0]:
        ax.set_ylabel(r"$(d\log T/d\theta^{-1})/S_{\rm all}$", fontsize=8)
    fig.suptitle("local slopes (o: +, s: -); dashed: straight-line fit; solid: finite-barrier fit and its "
                 f"extrapolation (diamond: corrected S; x: fit rejected, p < {REJECT_P:g});\ntheory all "
                 "cumulants = 1, dotted: 3rd cumulant", fontsize=9)
    if why:  # why the groups so marked have no finite-barrier fit
        fig.text(0.01, 0.0, "no finite-barrier fit: " + "; ".join(why), fontsize=7, ha="left", va="top",
                 color="0.3", wrap=True)
    fig.tight_layout()
    nfit = sum(any(b.corrected is not None for _, b in g.signs()) for g in gs)
    return _save(fig, out, f"slopes_{scan}", formats), f"{len(gs)} groups ({nfit} with a finite-barrier fit)"


# ==================================================================================== driver
def draw_all(archive_path, out_dir, *, theory: bool = True, formats=("png", "pdf"), curve_points: int = 21,
             workers: int | None = 1) -> dict:
    """Draw every figure of the paper from a sweep archive into ``out_dir``.

    Parameters
    ----------
    archive_path : str or os.PathLike
        Archive written by ``escape sweep``: its stored analysis (``escape analyze``) when that
        is current, else analysed here (nothing is written to it).
    out_dir : str or os.PathLike
        Created if missing; receives ``fig1b.png``, ``fig1c.png``, ``fig2.png`` ... ``fig6.png``
        and the same as PDF.
    theory : bool
        Draw the WKB lines (and compute the actions of the analysis).
    formats : sequence of str
        File types (matplotlib names).
    curve_points : int
        Points per theory curve (the ratio curve; the 1/I curve gets about 1.5 times as many).
    workers : int, optional
        Processes drawing the figures at once (``escape._jobs.run_jobs``; None: every core this
        process may use, as ``escape figures``; 1: one after the other, here). Same files.

    Returns
    -------
    dict
        Figure name -> what was drawn (the data used, "theory only: ...", or "skipped: ...").
    """
    result = stored_analysis(archive_path, theory=theory) or analyze(archive_path, write=False, theory=theory)
    return draw_result(result, out_dir, theory=theory, formats=formats, curve_points=curve_points,
                       workers=workers)


def _joined(files, note="drawn") -> str:
    return note if files is None else f"{note} ({', '.join(files)})"


def draw_result(result: SweepAnalysis, out_dir, *, theory: bool = True, formats=("png", "pdf"),
                curve_points: int = 21, workers: int | None = 1) -> dict:
    """``draw_all`` from an analysis result (``escape.analysis.analyze`` or ``analyze_runs``)."""
    from ._jobs import run_jobs

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    th = result_theory(result, curve_points=curve_points) if theory else {}  # kept in the user's cache
    th_r = th.get("theta_ratio", scan_theta_ref(result, ("ratio",)))
    th_p = th.get("theta_poisson", scan_theta_ref(result, ("poisson",)))
    _plt()  # matplotlib imported once, before the workers fork; the figures (independent) slowest first
    jobs = {"fig5_6": (fig5_6, (result, out, th.get("poisson"), th_p, formats)),
            **{f"slopes_{scan}": (fig_slopes, (result, out, scan, formats))
               for scan in ("ratio", "poisson", "fig2")},
            "fig3_4": (fig3_4, (result, out, th.get("ratio"), th_r, formats)),
            "fig2": (fig2, (result, out, formats)), "fig1b": (fig1b, (out, formats)),
            "fig1c": (fig1c, (out, formats))}
    done = dict(zip(jobs, run_jobs(list(jobs.values()), workers), strict=True))
    report = {"fig1b": _joined(done["fig1b"]), "fig1c": _joined(done["fig1c"]),
              "fig2": _joined(*done["fig2"])}
    for name, v in {**done["fig3_4"], **done["fig5_6"]}.items():
        report[name] = v if isinstance(v, str) else _joined(v[0], v[1])
    for scan in ("fig2", "ratio", "poisson"):
        report[f"slopes_{scan}"] = _joined(*done[f"slopes_{scan}"])
    return report
