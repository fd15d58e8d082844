"""The analysis tabulated for drawing: per scan, one row per group (``ScanData``: the
straight-line and corrected actions, their p-values, the asymmetry factors), the group of Fig. 2,
the Gaussian-limit point of Fig. 3 and the local slopes of a sign. The figures (``escape.figures``)
only draw these."""

from __future__ import annotations

import math
from dataclasses import fields, make_dataclass

import numpy as np

from ..fit import local_slopes
from ..paper import FIG2_CURRENT, FIG2_RATIO
from ..potential import Cubic
from ._types import SIGN_KEYS, GroupAnalysis, SweepAnalysis

__all__ = ["ScanData", "SCAN_COLUMNS", "scan_data", "ratio_data", "poisson_data", "line_p_value",
           "corrected_value", "fig2_group", "fig2_zoom", "gauss_limit", "sign_slopes", "SLOPE_MIN_STEP",
           "barrier"]

_NAN = float("nan")


def line_p_value(b) -> float:
    """The straight line's chi-square p-value of a ``SignAnalysis`` (NaN without a line)."""
    return _NAN if b is None or b.line is None else float(b.line.p_value)


def corrected_value(b) -> tuple[float, float, float]:
    """``(S/DeltaU, error, p-value)`` of a ``SignAnalysis``'s corrected fit; NaN without one."""
    c = None if b is None else b.corrected
    if c is None:
        return _NAN, _NAN, _NAN
    return float(c.S_over_dU), float(c.S_over_dU_err), float(c.p_value)


#: The columns of ``ScanData``, in the order of ``ScanData.from_rows``: the scan variable ``x``
#: (ratio or ``1/I``); the straight-line ``S_pm/DeltaU`` and errors; the group's ``Asymmetry``
#: (``gamma_S_n``, ``gamma_T_n`` with errors, ``theta_ref``); the lines' chi-square p-values; the
#: same actions and p-values of the finite-barrier (corrected) fits (``Sc_*``, ``pc_*``).
SCAN_COLUMNS = ("x", "S_plus", "S_plus_err", "S_minus", "S_minus_err", "gamma_S_n", "gamma_S_n_err",
                "gamma_T_n", "gamma_T_n_err", "theta_ref", "p_plus", "p_minus", "Sc_plus", "Sc_plus_err",
                "Sc_minus", "Sc_minus_err", "pc_plus", "pc_minus")


class _ScanRows:
    """The methods of ``ScanData`` (its fields are ``SCAN_COLUMNS``)."""

    def __len__(self) -> int:
        return int(self.x.size)

    @classmethod
    def from_rows(cls, rows):
        """From tuples in the order of ``SCAN_COLUMNS``."""
        names = [f.name for f in fields(cls)]
        a = np.array(rows, dtype=float).reshape(-1, len(names))
        return cls(**{k: a[:, i] for i, k in enumerate(names)})

    def actions(self, s: int) -> tuple:
        """``(S, S_err, p, Sc, Sc_err, pc)`` of sign ``s``: straight line, then corrected fit."""
        k = SIGN_KEYS[s]
        return tuple(getattr(self, f) for f in (f"S_{k}", f"S_{k}_err", f"p_{k}", f"Sc_{k}", f"Sc_{k}_err",
                                                  f"pc_{k}"))


ScanData = make_dataclass("ScanData", [(c, np.ndarray) for c in SCAN_COLUMNS], bases=(_ScanRows,),
                          frozen=True, eq=False)
ScanData.__module__ = __name__
ScanData.__doc__ = """One entry per group of a scan with a straight line, sorted by the scan variable
``x``; every field (``SCAN_COLUMNS``) an array of shape ``(n,)``, NaN where missing."""


def scan_data(result: SweepAnalysis, scans, x_key: str) -> ScanData:
    """The ``ScanData`` of the groups of ``scans`` with a straight line; ``x = group.<x_key>``
    (``ratio`` or ``inv_current``)."""
    rows = []
    for g in result.of_scans(scans):
        (sp, ep), (sm, em) = (_NAN, _NAN), (_NAN, _NAN)
        if g.plus is not None:
            sp, ep = g.plus.line_S_over_dU()
        if g.minus is not None:
            sm, em = g.minus.line_S_over_dU()
        cp, cm = corrected_value(g.plus), corrected_value(g.minus)
        pp, pm = line_p_value(g.plus), line_p_value(g.minus)
        if not math.isfinite(sp) and not math.isfinite(sm):
            continue
        gm = g.gamma
        rows.append((getattr(g, x_key), sp, ep, sm, em, gm.gamma_S_n, gm.gamma_S_n_err, gm.gamma_T_n,
                     gm.gamma_T_n_err, gm.theta_ref, pp, pm, cp[0], cp[1], cm[0], cm[1], cp[2], cm[2]))
    rows.sort()
    return ScanData.from_rows(rows)


def ratio_data(result: SweepAnalysis) -> ScanData:
    """``scan_data`` of the ratio scan (``x``: the ratio ``r``)."""
    return scan_data(result, ("ratio",), "ratio")


def poisson_data(result: SweepAnalysis) -> ScanData:
    """``scan_data`` of the pure-Poisson scan (``x``: ``1/I``)."""
    return scan_data(result, ("poisson",), "inv_current")


def gauss_limit(result: SweepAnalysis) -> list[tuple]:
    """The groups of scan ``gauss`` (the Gaussian limit, sign-blind: one entry each, whatever
    sign was simulated): ``(ratio, S/DeltaU, error, which fit, p-value)`` of the more precise
    (smaller error) of their straight-line and finite-barrier actions."""
    out = []
    for g in result.of_scans(("gauss",)):
        fits = []
        for _, b in g.signs():
            S, e = b.line_S_over_dU()  # noqa: N806
            Sc, ec, pc = corrected_value(b)  # noqa: N806
            fits += [(e, S, "straight-line fit", line_p_value(b)), (ec, Sc, "finite-barrier fit", pc)]
        fits = [f for f in fits if math.isfinite(f[0]) and math.isfinite(f[1])]
        if fits:
            err, val, what, p = min(fits, key=lambda f: f[0])
            out.append((g.ratio, val, err, what, p))
    return out


def fig2_group(result: SweepAnalysis) -> GroupAnalysis | None:
    """The group of Fig. 2: the spec's ``fig2`` group with points, else the ratio group at Fig. 2's
    ``r = FIG2_RATIO``, ``I = FIG2_CURRENT`` with points; None without either."""
    gs = [g for g in result.of_scans(("fig2",)) if any(b.points is not None for _, b in g.signs())]
    if gs:
        return gs[0]
    for g in result.of_scans(("ratio",)):
        at = math.isclose(g.ratio, FIG2_RATIO, rel_tol=1e-9) and math.isclose(g.current, FIG2_CURRENT,
                                                                                rel_tol=1e-9)
        if at and any(b.points is not None for _, b in g.signs()):
            return g
    return None


def fig2_zoom(g: GroupAnalysis) -> float:
    """Upper end (in ``1/theta``) of Fig. 2(b): the large-``theta`` end, every unfitted point and
    the first half of the fitted ones (at least four per sign where there are). Where that
    leaves out less than a quarter of the ``1/theta`` range (few points: the quick run), the
    lower half of the range instead, with at least two points of each sign."""
    xs, fx = [], []
    for _, b in g.signs():
        if b.points is None:
            continue
        x = b.points.inv_theta
        xs.append(np.sort(x))
        fx.append(np.sort(x[b.points.fit]))
    allx = np.concatenate(xs)
    lo, span = float(allx.min()), float(np.ptp(allx))
    fitted = [f for f in fx if f.size]
    hi = max(float(f[min(len(f) - 1, max(3, (len(f) - 1) // 2))]) for f in fitted) if fitted else np.inf
    if hi <= lo + 0.75 * span:
        return hi
    return max([lo + 0.5 * span] + [float(x[min(1, x.size - 1)]) for x in xs])


def barrier(result: SweepAnalysis) -> float:  # noqa: N802
    """The barrier of every point of ``result``, else the paper's cubic's."""
    dU = result.delta_U or Cubic().delta_U
    return dU if math.isfinite(dU) else Cubic().delta_U


#: Neighbours closer than this in ``DeltaU/theta`` are not differenced (the reference point at
#: a reference point next to a grid point would give a slope with a much larger error); the
#: later one is dropped.
SLOPE_MIN_STEP = 0.25


def sign_slopes(b, dU):  # noqa: N803
    """``(LocalSlopes, norm)`` of one ``SignAnalysis`` (``escape.fit.local_slopes`` of its points
    with a time; ``norm``: the all-cumulant action, else the corrected one, else the straight
    line's), or None where fewer than two points ``SLOPE_MIN_STEP`` apart in ``DeltaU/theta``
    have a time."""
    p = b.points
    th_all = b.theory.get("all")
    norm = (th_all.S if th_all is not None and th_all.exists else b.corrected.S if b.corrected is not None
            else b.line.S if b.line is not None else _NAN)
    if p is None or not math.isfinite(norm):
        return None
    ok = np.isfinite(p.T) & (p.T_err > 0)
    th, T, e = p.theta[ok], p.T[ok], p.T_err[ok]  # noqa: N806
    keep, last = [], -np.inf
    for i in np.argsort(1.0 / th):
        if dU / th[i] - last >= SLOPE_MIN_STEP:
            keep.append(i)
            last = dU / th[i]
    if len(keep) < 2:
        return None
    keep = np.array(keep)
    return local_slopes(th[keep], T[keep], e[keep]), norm
