"""Produce docs/wkb_table.md: WKB actions S_+/DeltaU, S_-/DeltaU (all cumulants and the
third-cumulant truncation) and Gamma_S along the paper's Fig. 3 and Fig. 5 scans.

    python scripts/wkb_table.py [--out docs/wkb_table.md] [--json FILE]

(a) Fig. 3: theta = 0.00042, lambda = 0.0084 (so lambda/theta = 20), shot share r = 0..1,
    I = r theta/lambda, Gaussian share 1 - r. Gamma_S = exp((S_+ - S_-)/theta) - 1 at that theta.
(b) Fig. 5: pure Poisson noise (D = 0), 1/I = 1..100 (lambda/theta = 1/I, so theta drops out of
    S); Gamma_S at DeltaU/theta = 4 (theta = DeltaU/4), stated in the table.
Each curve is computed with the one continuation rule of the analysis and the figures,
escape.wkb.ActionChain (each point solved alone, and where that finds no connection the last
orbit of the curve continued to it), on a fine grid; where the third-cumulant s = -1
connection ends, the end is located as the figures locate it (escape.analysis.theory_branch:
marched in steps of 0.1, then 0.01 in 1/I) and the grid points past it are not solved (each
failing continuation costs minutes).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np

from escape import wkb
from escape.analysis import theory_branch
from escape.fit import log1p_gamma_S
from escape.paper import LAM0, THETA0
from escape.potential import Cubic

THETA3 = THETA0  # Fig. 3: theta, and lambda so that lambda/theta = 20
LAM3 = LAM0


def fig3_rows():
    rs = np.round(np.linspace(0.0, 1.0, 21), 10)
    curves = {}
    for cum in ("all", "3"):
        for s in (1, -1):
            ps = [wkb.WKBParams.from_groups(THETA3, r, r * THETA3 / LAM3 if r > 0 else None, sign=s)
                  for r in rs]
            curves[(cum, s)] = _chain(ps, cum)
    rows = []
    for i, r in enumerate(rs):
        row = {"r": float(r), "I": float(r * THETA3 / LAM3)}
        for cum in ("all", "3"):
            sp, sm = curves[(cum, 1)][i], curves[(cum, -1)][i]
            row[f"Sp_{cum}"] = sp.S_over_dU
            row[f"Sm_{cum}"] = sm.S_over_dU
            row[f"G_{cum}"] = (math.expm1(float(log1p_gamma_S(sp.S, sm.S, THETA3)))
                                if sp.exists and sm.exists else math.nan)
        rows.append(row)
    return rows


def _chain(ps, cum):
    """Actions along ``ps`` in order by the one continuation rule (``wkb.ActionChain``)."""
    return [r for r, _ in wkb.along(ps, cum)]


def _missing(p):
    """Placeholder past the end of a connection (not recomputed): reported as none."""
    return wkb.ActionResult.failure(p, "3", wkb.STATUS_NO_CONNECTION, "skipped")


def fig5_rows():
    dU = Cubic().delta_U
    theta5 = dU / 4.0
    grid = np.arange(1.0, 100.0 + 1e-9, 0.5)
    curves = {}
    end = None
    for cum in ("all", "3"):
        for s in (1, -1):
            ps = [wkb.WKBParams.pure_poisson(1.0 / v, sign=s) for v in grid]
            if (cum, s) != ("3", -1):
                curves[(cum, s)] = _chain(ps, cum)
                continue
            # The rule of the figures: the chain up to the first point without a connection,
            # the end marched to 0.01 in 1/I, nothing solved past it.
            br = theory_branch(lambda v, sg: wkb.WKBParams.pure_poisson(1.0 / v, sign=sg), grid, -1, "3",
                               tol=math.inf)
            solved = dict(zip(br["x"], br["S"], strict=True))
            lim = br["end"][0] if br["end"] else math.inf
            ch = wkb.ActionChain(cum)
            k = int(np.sum(grid <= lim))  # the grid increases: the points up to the end come first
            # re-solved (cheap where it exists): status, T
            curves[(cum, s)] = [r for r, _ in wkb.along(ps[:k], chain=ch)] + [_missing(p) for p in ps[k:]]
            if br["end"]:
                g = ch.action(wkb.WKBParams.pure_poisson(1.0 / lim, sign=-1))[0]
                end = {"inv_I_last": float(lim), "inv_I_first_missing": float(br["end"][1]),
                       "S_over_dU_last": solved[lim], "T_last": g.info.get("T") if g.exists else None}
    rows = []
    for i, v in enumerate(grid):
        row = {"inv_I": float(v)}
        for cum in ("all", "3"):
            sp, sm = curves[(cum, 1)][i], curves[(cum, -1)][i]
            row[f"Sp_{cum}"] = sp.S_over_dU
            row[f"Sm_{cum}"] = sm.S_over_dU
            row[f"st_m_{cum}"] = sm.status
            row[f"G_{cum}"] = (math.expm1(float(log1p_gamma_S(sp.S, sm.S, theta5)))
                                if sp.exists and sm.exists else math.nan)
        rows.append(row)
    return rows, end, theta5


def _f(v, fmt="{:.6f}"):
    return "—" if v is None or not math.isfinite(v) else fmt.format(v)


def render(rows3, rows5, end, theta5, elapsed) -> str:
    dU = Cubic().delta_U
    out = ["# WKB actions along the paper's scans", "",
           "Produced by `python scripts/wkb_table.py` (escape.wkb, wkb.ActionChain along each scan; "
           f"{elapsed:.0f} s). Cubic potential a = 0.0093101, b = 0.4965 "
           f"(DeltaU = {dU:.7f}), alpha = 0.5. `S+`, `S-`: pulses towards / away from the barrier; "
           "`all`: all cumulants; `3`: third-cumulant truncation; `—`: no connection "
           "(status 1, S = nan).", "",
           "## (a) Fig. 3 scan: theta = 0.00042, lambda = 0.0084, shot share r = 0..1", "",
           "I = r theta/lambda; Gamma_S = exp((S+ - S-)/theta) - 1 at theta = 0.00042.", "",
           "| r | I | S+/dU all | S-/dU all | Gamma_S all | S+/dU 3 | S-/dU 3 | Gamma_S 3 |",
           "|---|---|---|---|---|---|---|---|"]
    for r in rows3:
        out.append(f"| {r['r']:.2f} | {r['I']:.4f} | {_f(r['Sp_all'])} | {_f(r['Sm_all'])} | "
                   f"{_f(r['G_all'], '{:.4g}')} | {_f(r['Sp_3'])} | {_f(r['Sm_3'])} | "
                   f"{_f(r['G_3'], '{:.4g}')} |")
    out += ["", "## (b) Fig. 5 scan: pure Poisson noise (D = 0), 1/I = 1..100", "",
            "For D = 0, lambda/theta = 1/I and S depends on I only. Gamma_S = exp((S+ - S-)/theta) - 1 "
            f"is evaluated at DeltaU/theta = 4 (theta = {theta5:.6g}). Computed on a grid of step 0.5 "
            "in 1/I; rows shown every 1 up to 10, then every 5 (and around the end of the "
            "third-cumulant S- connection).", ""]
    if end:
        out += [f"Third-cumulant s = -1 connection: exists up to 1/I = {end['inv_I_last']:.4f}, "
                f"not at 1/I = {end['inv_I_first_missing']:.4f} (marched in steps of 0.01); "
                "at the last point "
                f"S-/dU = {end['S_over_dU_last']:.5f}, orbit duration T = {end['T_last'] or math.nan:.1f} "
                "(T grows without bound towards the end: the orbit is caught by another "
                "fixed point of the Hamiltonian flow).", ""]
    sm = np.array([r["Sm_all"] for r in rows5])
    if np.all(np.isfinite(sm)):
        k = int(np.argmax(sm))
        mono = bool(np.all(np.diff(sm) > 0))
        if mono:
            msg = (f"All-cumulant S-/dU increases monotonically over the whole range; largest value "
                   f"{sm[k]:.5f} at 1/I = {rows5[k]['inv_I']:.1f} (no interior maximum).")
        else:
            msg = f"All-cumulant S-/dU: maximum {sm[k]:.5f} at 1/I = {rows5[k]['inv_I']:.1f}."
        out += [msg, ""]
    else:
        out += ["All-cumulant S-: no connection found at some points (see the table).", ""]
    out += ["| 1/I | S+/dU all | S-/dU all | Gamma_S all | S+/dU 3 | S-/dU 3 | Gamma_S 3 |",
            "|---|---|---|---|---|---|---|"]
    near = end["inv_I_last"] if end else -1
    for r in rows5:
        v = r["inv_I"]
        show = (v <= 10 and v == int(v)) or (v % 5 == 0) or (abs(v - near) <= 1.0)
        if show:
            out.append(f"| {v:g} | {_f(r['Sp_all'])} | {_f(r['Sm_all'])} | {_f(r['G_all'], '{:.4g}')} | "
                       f"{_f(r['Sp_3'])} | {_f(r['Sm_3'])} | {_f(r['G_3'], '{:.4g}')} |")
    out.append("")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/wkb_table.md")
    ap.add_argument("--json", default=None, help="also write the rows as JSON")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    rows3 = fig3_rows()
    print(f"fig 3 scan done ({time.perf_counter() - t0:.1f} s)", file=sys.stderr)
    rows5, end, theta5 = fig5_rows()
    elapsed = time.perf_counter() - t0
    print(f"fig 5 scan done ({elapsed:.1f} s); third-cumulant end: {end}", file=sys.stderr)
    text = render(rows3, rows5, end, theta5, elapsed)
    with open(args.out, "w") as fh:
        fh.write(text)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"fig3": rows3, "fig5": rows5, "third_cumulant_end": end, "theta_fig5": theta5},
                      fh, indent=1, default=float)
    return 0


if __name__ == "__main__":
    sys.exit(main())
