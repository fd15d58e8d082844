"""The precision rows of an analysis (one per group and sign with a straight line) and their
JSON file."""

from __future__ import annotations

import json

from ._types import _NAN, FB_S_MIN, SweepAnalysis

__all__ = ["precision_rows", "write_precision_json"]


def precision_rows(result: SweepAnalysis) -> list[dict]:
    """One row per group and sign with a straight line: the corrected and straight-line action.

    Returns
    -------
    list of dict
        ``group``, ``sign`` (``"+"`` or ``"-"``), ``ratio``, ``current``, ``S_over_dU``
        (finite-barrier fit), ``S_over_dU_err`` (its statistical and model errors combined),
        ``S_over_dU_err_stat``, ``S_over_dU_err_sys``, ``S_over_dU_line`` and
        ``S_over_dU_line_err`` (the straight line on the spec's fit points),
        ``S_over_dU_all`` and ``S_over_dU_3`` (WKB; NaN without a connection),
        ``S_over_theta_max``, ``model``, ``chi2``, ``dof``, ``p_value``, ``escapes_min`` (of
        the corrected fit's window) and ``status``.
    """
    rows = []
    for gid, g in result.groups.items():
        for s, b in g.signs():
            if b.line is None:
                continue
            c = b.corrected
            cd = {} if c is None else c.to_dict()
            th = {m: t.S_over_dU for m, t in b.theory.items()}
            line, line_err = b.line_S_over_dU()
            rows.append({
                "group": gid, "sign": "+" if s > 0 else "-", "ratio": g.ratio, "current": g.current,
                "S_over_dU": cd.get("S_over_dU", _NAN), "S_over_dU_err": cd.get("S_over_dU_err", _NAN),
                "S_over_dU_err_stat": cd.get("S_over_dU_err_stat", _NAN),
                "S_over_dU_err_sys": cd.get("S_over_dU_err_sys", _NAN),
                "S_over_dU_line": line, "S_over_dU_line_err": line_err,
                "S_over_dU_all": th.get("all", _NAN), "S_over_dU_3": th.get("3", _NAN),
                "S_over_theta_max": cd.get("S_over_theta_max", _NAN),
                "model": c.model if c is not None else "none",
                "chi2": cd.get("chi2", _NAN), "dof": cd.get("dof", 0), "p_value": cd.get("p_value", _NAN),
                "escapes_min": cd.get("escapes_min", 0),
                "status": c.status if c is not None else (b.corrected_status or "no fit"),
            })
    return rows


def write_precision_json(result: SweepAnalysis, path) -> list[dict]:
    """Write ``{"source", "sweep", "s_min", "groups": precision_rows(result)}`` to ``path``
    (NaN as null)."""
    from ..archive import jsonable

    rows = precision_rows(result)
    doc = {"source": result.archive, "sweep": result.sweep, "s_min": FB_S_MIN, "groups": rows}
    with open(path, "w") as f:
        json.dump(jsonable(doc, nonfinite_as_null=True), f, indent=1)
        f.write("\n")
    return rows
