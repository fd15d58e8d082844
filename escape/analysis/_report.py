"""The analysis as the plain-text table ``escape analyze`` prints (``format_table``)."""

from __future__ import annotations

import math

from ._types import FB_S_MIN, SweepAnalysis

__all__ = ["format_table", "LEGEND"]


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


def format_table(result: SweepAnalysis) -> str:
    """The analysis as a plain-text table (what ``escape analyze`` prints)."""
    lines = [f"archive {result.archive}  sweep {result.sweep}  DeltaU = {_fmt(result.delta_U)}"]
    if result.missing:
        lines.append(f"missing points ({len(result.missing)}): {', '.join(result.missing[:8])}"
                     + (" ..." if len(result.missing) > 8 else ""))
    hdr = (f"{'group':<18} {'sign':<4} {'r':>5} {'1/I':>6} {'pts':>4} {'escapes':>9} "
           f"{'S/dU line':>16} {'chi2/dof':>9} {'p':>6} {'S/dU corr':>16} {'model':>6} {'chi2/dof':>9} "
           f"{'S/dU all':>8} {'S/dU 3rd':>8}")
    lines += ["", hdr, "-" * len(hdr)]
    for gid, g in result.groups.items():
        for s, b in g.signs():
            f, c = b.line, b.corrected
            th = {m: t.S_over_dU for m, t in b.theory.items()}
            npts = 0 if b.points is None else len(b.points.theta)
            chi = f"{f.chi2:.2f}/{f.dof}" if f is not None else "-"
            chic = f"{c.chi2:.2f}/{c.dof}" if c is not None else "-"
            model = c.model if c is not None else "none" if b.corrected_status else "-"
            line = b.line_S_over_dU() if f is not None else (None, None)
            corr = (c.S_over_dU, c.S_over_dU_err) if c is not None else (None, None)
            lines.append(
                f"{gid:<18} {'+' if s > 0 else '-':<4} {g.ratio:>5.2f} {_fix(g.inv_current, decimals=1):>6} "
                f"{npts:>4} {b.escapes:>9} "
                f"{_fix(*line):>16} {chi:>9} "
                f"{_fix(None if f is None else f.p_value, decimals=3):>6} "
                f"{_fix(*corr):>16} {model:>6} {chic:>9} "
                f"{_fix(th.get('all')):>8} {_fix(th.get('3')):>8}")
    lines.append(LEGEND.format(s_min=FB_S_MIN))
    sels = {b.corrected.selection for g in result.groups.values() for _, b in g.signs()
            if b.corrected is not None}
    if sels:
        lines.append("model weights: " + "; ".join(sorted(sels)))
    hdr = (f"{'group':<18} {'theta_ref':>9} {'Gamma_T^n':>20} {'Gamma_S^n':>20} "
           f"{'Gamma_S all':>12} {'Gamma_S 3rd':>12}")
    lines += ["", hdr, "-" * len(hdr)]
    for gid, g in result.groups.items():
        gm = g.gamma
        if not math.isfinite(gm.theta_ref) or g.plus is None or g.minus is None:
            continue
        lines.append(f"{gid:<18} {gm.theta_ref:>9.3e} "
                     f"{_fix_gamma(gm.gamma_T_n, gm.gamma_T_n_err):>20} "
                     f"{_fix_gamma(gm.gamma_S_n, gm.gamma_S_n_err):>20} "
                     f"{_fix_gamma(gm.gamma_S_all):>12} {_fix_gamma(gm.gamma_S_3):>12}")
    lines.append("Gamma_T^n = T+/T- - 1 (simulated T at theta_ref), Gamma_S^n = exp((S+ - S-)/theta_ref) - 1 "
                 "(straight-line actions); Gamma_S all / 3rd: from the WKB actions (all cumulants / "
                 "third-cumulant truncation); -1+d: Gamma within 0.01 of -1")
    return "\n".join(lines)
