#!/usr/bin/env python3
"""Each shot-noise law's simulated actions against its theory, and against the Poisson law's
(issue 14, item 6).

    python scripts/laws_check.py SPEC ANALYSIS.json [--json OUT.json] [--markdown]

ANALYSIS.json is the ``--precision-json`` of ``escape analyze`` or ``scripts/analyze_summaries.py``
(one row per group and sign: the fitted ``S/DeltaU``, the all-cumulant and third-cumulant WKB
values); SPEC names each group's law (``meta.law``, ``meta.back_ratio``, ``meta.transmission``).

For a row of law L at shot share r and sign s, with ``f = S_fit/S_all`` (the fitted action over
the law's all-cumulant action) and ``f_P`` the same for the Poisson group of the same r, I and s:

- ``S_fit`` is the finite-barrier fit's action where the row and its Poisson row both have one
  (``status`` ``"ok"``), otherwise both rows' straight lines (``model`` ``"line"``): a window
  with fewer than 5 points at ``S/theta >= 4`` has no finite-barrier fit;
- ``dev = f - 1``: the direct comparison, as good as the fit (a straight line on a window of
  ``S/theta <= 7`` sits about 1% low: docs/results.md, "Finite-barrier fit");
- ``rel = f / f_P``: the fit's bias cancels to the extent that it is the same for every law at
  equal ``(r, I)`` and the same exponent window. If the all-cumulant theory is right, ``rel = 1``;
  if the third-cumulant truncation were (for every law, Poisson included), ``rel = rel_3 =
  (S_3/S_all) / (S_3/S_all)_P``. ``z_all``, ``z_3``: ``rel`` from each, in standard errors (the
  two rows' errors in quadrature).

``--markdown`` prints instead the two tables of docs/laws.md: one line per row with a
finite-barrier fit (``status`` ``"ok"``) against its law's all-cumulant and third-cumulant
action, and per law the weighted mean of ``corrected/all - 1`` and the chi2 of the rows about
each theory (no free parameter).
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from escape._json import write_json


def _key(row: dict) -> tuple:
    """Rows compared with each other: the same ratio, current and sign."""
    current = row.get("current")
    return round(row["ratio"], 9), None if current is None else round(current, 12), row["sign"]


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x)


def check(spec_path, analysis_path) -> list[dict]:
    from escape.sweep import load_spec

    sweep = load_spec(spec_path)
    rows = json.load(open(analysis_path))["groups"]
    poisson = {}
    for r in rows:
        meta = sweep.groups[r["group"]].meta
        if meta.get("law", "poisson") == "poisson":
            poisson[_key(r)] = r
    out = []
    for r in rows:
        meta = sweep.groups[r["group"]].meta
        ref = poisson.get(_key(r))
        if ref is None or not r.get("S_over_dU_all"):
            continue
        # the corrected action where both rows have one, else both straight lines (like for like)
        corrected = r.get("status") == "ok" and ref.get("status") == "ok"
        if not corrected and not (_finite(r.get("S_over_dU_line")) and _finite(ref.get("S_over_dU_line"))):
            continue
        key, model = ("S_over_dU", r["model"]) if corrected else ("S_over_dU_line", "line")
        f, fe = r[key] / r["S_over_dU_all"], r[key + "_err"] / r["S_over_dU_all"]
        fp, fpe = ref[key] / ref["S_over_dU_all"], ref[key + "_err"] / ref["S_over_dU_all"]
        rel = f / fp
        rel_err = rel * math.hypot(fe / f, fpe / fp) if r is not ref else 0.0
        rel3 = (r["S_over_dU_3"] / r["S_over_dU_all"]) / (ref["S_over_dU_3"] / ref["S_over_dU_all"])
        row = {"group": r["group"], "law": meta.get("law", "poisson"),
               "shape": meta.get("back_ratio", meta.get("transmission")), "ratio": r["ratio"],
               "sign": r["sign"], "model": model, "S_over_dU": r[key],
               "S_over_dU_err": r[key + "_err"], "S_over_dU_all": r["S_over_dU_all"],
               "S_over_dU_3": r["S_over_dU_3"], "dev": f - 1, "dev_err": fe, "rel": rel,
               "rel_err": rel_err, "rel_3": rel3}
        if rel_err > 0:
            row["z_all"] = (rel - 1) / rel_err
            row["z_3"] = (rel - rel3) / rel_err
        out.append(row)
    return out


def _shape_name(meta: dict) -> str:
    law = meta.get("law", "poisson")
    if law == "bipoisson":
        return f"bipoisson q={meta['back_ratio']:g}"
    if law == "binomial":
        return f"binomial tau={meta['transmission']:g}"
    return law


def markdown(spec_path, analysis_path) -> str:
    """docs/laws.md's tables of the finite-barrier fits (``status`` ``"ok"``) against the theories."""
    from escape.sweep import load_spec

    sweep = load_spec(spec_path)
    lines = ["| law | r | sign | corrected `S/dU` | rel. error | all cumulants | corrected/all - 1 | "
             "third cumulant | corrected/third - 1 | chi2/dof |", "|---|---|---|---|---|---|---|---|---|---|"]
    per_law: dict[str, list[tuple[float, float, float, float]]] = {}
    for r in json.load(open(analysis_path))["groups"]:
        if r.get("status") != "ok" or not (_finite(r.get("S_over_dU_all")) and _finite(r.get("S_over_dU_3"))):
            continue
        meta = sweep.groups[r["group"]].meta
        s, e, s_all, s_3 = r["S_over_dU"], r["S_over_dU_err"], r["S_over_dU_all"], r["S_over_dU_3"]
        z_all, z_3 = (s - s_all) / e, (s - s_3) / e
        lines.append(f"| {_shape_name(meta)} | {r['ratio']:g} | {r['sign']} | {s:.4f} +- {e:.4f} | "
                     f"{100 * e / s:.3f}% | {s_all:.4f} | "
                     f"{100 * (s / s_all - 1):+.2f}% ({z_all:+.1f} err.) | "
                     f"{s_3:.4f} | {100 * (s / s_3 - 1):+.2f}% ({z_3:+.1f}) | {r['chi2']:.1f}/{r['dof']} |")
        per_law.setdefault(meta.get("law", "poisson"), []).append((s / s_all - 1, e / s_all, z_all, z_3))
    lines += ["", "| law | rows | mean of corrected/all - 1 | chi2 against all cumulants | "
              "chi2 against the third cumulant |", "|---|---|---|---|---|"]
    for law, v in per_law.items():
        w = [1.0 / de ** 2 for _, de, _, _ in v]
        mean = sum(wi * d for wi, (d, _, _, _) in zip(w, v, strict=True)) / sum(w)
        chi2_all, chi2_3 = sum(a * a for _, _, a, _ in v), sum(b * b for _, _, _, b in v)
        lines.append(f"| {law} | {len(v)} | {100 * mean:+.2f} +- {100 * sum(w) ** -0.5:.2f}% | "
                     f"{chi2_all:.1f}/{len(v)} | {chi2_3:.1f}/{len(v)} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("spec")
    ap.add_argument("analysis", help="the --precision-json of escape analyze / analyze_summaries.py")
    ap.add_argument("--json", default=None, help="write the rows here")
    ap.add_argument("--markdown", action="store_true",
                    help="print instead the tables of docs/laws.md (the fits against the theories)")
    a = ap.parse_args(argv)
    try:
        if a.markdown:
            print(markdown(a.spec, a.analysis))
            return 0
        rows = check(a.spec, a.analysis)
    except (ValueError, OSError, KeyError) as exc:
        print(f"laws_check.py: error: {exc}", file=sys.stderr)
        return 2
    if not rows:
        print("laws_check.py: error: no row with a Poisson group of the same ratio, current and sign",
              file=sys.stderr)
        return 2
    print(f"{'group':30s} sign  model  S/dU fit          S/dU all  S/dU 3rd  fit/all-1        "
          f"rel (to poisson)   rel if 3rd  z_all  z_3")
    for r in rows:
        z = (f"{r['z_all']:+6.1f} {r['z_3']:+6.1f}" if "z_all" in r else "     -      -")
        fit = f"{r['S_over_dU']:.4f}+-{r['S_over_dU_err']:.4f}"
        dev = f"{100 * r['dev']:+.2f}+-{100 * r['dev_err']:.2f}%"
        rel = f"{r['rel']:.4f}+-{r['rel_err']:.4f}"
        print(f"{r['group']:30s} {r['sign']:4s}  {r['model']:5s}  {fit}  {r['S_over_dU_all']:.4f}    "
              f"{r['S_over_dU_3']:.4f}    {dev}   {rel}    {r['rel_3']:.4f}    {z}")
    print("rel = (S_fit/S_all) / (S_fit/S_all of the Poisson group at the same ratio, current, sign); "
          "rel if 3rd: its value were the third-cumulant truncation right; z: standard errors from each")
    write_json(a.json, {"spec": a.spec, "analysis": a.analysis, "rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
