#!/usr/bin/env python3
"""WKB theory of the shot-noise laws (issue 14, item 6, theory half): writes
docs/data/laws_theory.json and docs/figures/laws/*.png (docs/laws.md describes them).

    python scripts/laws_theory.py [--out docs/data/laws_theory.json] [--fig-dir docs/figures/laws]
        [--workers 2] [--replot]

Three parts, all at the paper's Fig. 3 constraint (cubic potential, alpha = 0.5, theta = 0.00042
for Gamma_S, I = 0.05 r: lam/theta = 20 for the Poisson law; every law takes the same groups
(theta, ratio, current), so its mean current and second cumulant are Poisson's):

1. ``ratio``: S+/DeltaU, S-/DeltaU (all cumulants and the third-cumulant truncation) and Gamma_S =
   exp((S+ - S-)/theta) - 1 against r in [0, 1] for poisson, bipoisson (q = 0.5), exponential,
   binomial (tau = 0.3, 0.7).
2. ``shape``: the same against q in [0, 0.9] (bipoisson) and tau in (0, 1) (binomial) at r = 0.6
   and 1, with the first-order (perturbation in kappa_3) actions.
3. ``matched``: laws with equal kappa_1..kappa_3 (the raw parameters solved with escape.noise):
   how much the higher cumulants move S+- and Gamma_S.

Every scan runs along one ``wkb.ActionChain`` per law, sign and cumulant mode (continuation from
the last orbit where a single solve fails; ``end_at_failure``: a branch ends at its first point
without a connection, recorded with its status, never plotted). Grids are coarse (stated in the
JSON's ``grids``); the shape scans run in ``--workers`` processes.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from escape import wkb
from escape.fit import log1p_gamma_S
from escape.noise import LAWS, BiPoisson, Groups, Poisson
from escape.paper import LAM_OVER_THETA0, THETA0

ROOT = Path(__file__).resolve().parents[1]
THETA = THETA0  # the paper's theta_ref of Fig. 3
ALPHA = 0.5
LAM0_OVER_THETA = LAM_OVER_THETA0  # Poisson lam/theta of Fig. 3: I = r / 20
MODES = ("all", "3")
SIGNS = (1, -1)

RATIOS = [round(0.05 * k, 10) for k in range(21)]
Q_GRID = [round(0.05 * k, 10) for k in range(19)]  # 0 .. 0.9
TAU_GRID = [0.01, 0.02, 0.05] + [round(0.05 * k, 10) for k in range(2, 20)]  # 0.01 .. 0.95
SHAPE_RATIOS = (0.6, 1.0)
MATCH_TAUS = [0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45]

#: The targets of the matched-cumulant table: (label, law, shape).
MATCH_TARGETS = [("binomial tau=0.3", "binomial", 0.3), ("binomial tau=0.1", "binomial", 0.1),
                 ("binomial tau=0.7", "binomial", 0.7), ("bipoisson q=0.5", "bipoisson", 0.5),
                 ("exponential", "exponential", None)]

#: The laws of the ratio scan: (label, law, shape).
RATIO_LAWS = [("poisson", "poisson", None), ("bipoisson q=0.5", "bipoisson", 0.5),
              ("exponential", "exponential", None), ("binomial tau=0.3", "binomial", 0.3),
              ("binomial tau=0.7", "binomial", 0.7)]


def current(r: float) -> float | None:
    return r / LAM0_OVER_THETA if r > 0 else None


def params(r: float, sign: int, law: str = "poisson", shape=None) -> wkb.WKBParams:
    return wkb.WKBParams.from_groups(THETA, r, current(r), sign=sign, alpha=ALPHA, law=law, shape=shape)


def _f(x):
    """A float for the JSON (``None`` where there is no value)."""
    return None if x is None or not math.isfinite(x) else float(x)


def gamma_S(S_plus: float, S_minus: float) -> float:  # noqa: N802, N803
    """``Gamma_S = exp((S+ - S-)/theta) - 1`` at ``THETA`` (``S`` in energy units)."""
    return float(np.expm1(log1p_gamma_S(S_plus, S_minus, THETA)))


def chain_scan(xs, make) -> dict:
    """Actions along ``xs`` (in the given order) for both signs and cumulant modes.

    ``make(x, sign)`` -> WKBParams. Returns ``{"x", "S_plus_all", "S_minus_all", "S_plus_3",
    "S_minus_3"}`` (``S/DeltaU``, None without a connection), the statuses and whether
    continuation found the point, and ``Gamma_all``, ``Gamma_3`` (None unless both signs exist).
    """
    out: dict = {"x": [float(x) for x in xs]}
    raw: dict = {}
    for mode in MODES:
        for s in SIGNS:
            key = f"{'plus' if s > 0 else 'minus'}_{mode}"
            S, st, cont = [], [], []
            for res, c in wkb.along((make(x, s) for x in xs), mode, end_at_failure=True):
                S.append(res.S if res.exists else math.nan)
                st.append(int(res.status))
                cont.append(bool(c))
            raw[key] = S
            dU = make(xs[0], s).delta_U
            out[f"S_{key}"] = [_f(v / dU) for v in S]
            out[f"status_{key}"] = st
            out[f"continued_{key}"] = cont
    for mode in MODES:
        out[f"Gamma_{mode}"] = [_f(gamma_S(a, b)) if math.isfinite(a) and math.isfinite(b) else None
                                for a, b in zip(raw[f"plus_{mode}"], raw[f"minus_{mode}"], strict=True)]
    return out


def perturbation(xs, make) -> dict:
    """First-order actions in kappa_3 (``wkb.perturbation_action``) along ``xs``."""
    J = wkb.perturbation_J(make(xs[0], 1).potential, ALPHA)
    d = {}
    for s in SIGNS:
        d[f"S_{'plus' if s > 0 else 'minus'}"] = [wkb.perturbation_action(make(x, s), J) / make(x, s).delta_U
                                                  for x in xs]
    dU = make(xs[0], 1).delta_U
    d["Gamma"] = [gamma_S(a * dU, b * dU) for a, b in zip(d["S_plus"], d["S_minus"], strict=True)]
    return d


def shape_scan(law: str, r: float, grid) -> dict:
    """The scan against the shape of ``law`` at ratio ``r`` (a process of its own)."""
    def make(x, s):
        return params(r, s, law, x)

    d = chain_scan(grid, make)
    d["first_order"] = perturbation(grid, make)
    d["ratio"], d["current"] = r, current(r)
    d["kappa3_scaled"] = [make(x, 1).kappa_scaled(3) for x in grid]
    d["kappa4_scaled"] = [make(x, 1).kappa_scaled(4) for x in grid]
    return d


# ------------------------------------------------------------------ matched cumulants
def target_law(law: str, shape, r: float):
    return LAWS[law].from_groups(Groups(THETA, r, current(r)), alpha=ALPHA, shape=shape)


def match(target, kind: str):
    """A law with the first three cumulants of ``target`` and the same ``theta``.

    ``kind = "poisson"``: Poisson pulses plus a Gaussian share (kappa_1, the total kappa_2 and
    kappa_3 matched: ``lam^2 = kappa_3/kappa_1``, ``rate = kappa_1/lam``, ``alpha D = theta -
    rate lam^2``). ``kind = "bipoisson"``: kappa_1, the shot kappa_2 and kappa_3 and ``D``
    matched (``lam^2 = kappa_3/kappa_1``, ``L_f -+ L_b = kappa_1/lam, kappa_2/lam^2``).
    Returns ``(law, None)`` or ``(None, why)`` where no such law exists.
    """
    k1, k2, k3 = (target.kappa(n) for n in (1, 2, 3))
    theta = target.theta(ALPHA)
    if not k3 > 0:
        return None, f"kappa_3 = {k3:.3g} <= 0: pulses of one sign cannot give it with kappa_1 > 0"
    lam = math.sqrt(k3 / k1)
    if kind == "poisson":
        rate = k1 / lam
        aD = theta - rate * lam * lam
        if aD < -1e-12 * theta:
            return None, ("the Poisson law needs kappa_2 = sqrt(kappa_1 kappa_3) = "
                          f"{rate * lam * lam / theta:.4f} theta > theta (no room for a Gaussian share)")
        return Poisson(D=max(aD, 0.0) / ALPHA, lam=lam, rate=rate), ""
    lf_minus_lb, lf_plus_lb = k1 / lam, k2 / lam**2
    lb = 0.5 * (lf_plus_lb - lf_minus_lb)
    if lb < 0:
        return None, ("the bipoisson law needs kappa_2^2 >= kappa_1 kappa_3 (here "
                      f"kappa_2^2/(kappa_1 kappa_3) = {k2 * k2 / (k1 * k3):.4f})")
    return BiPoisson(D=target.D, lam=lam, rate=0.5 * (lf_plus_lb + lf_minus_lb), rate_back=lb), ""


def scaled_kappas(law, theta: float, n_max: int = 5) -> list[float]:
    """``kappa_n / theta^(n-1)``, ``n = 1..n_max``."""
    return [law.kappa(n) / theta ** (n - 1) for n in range(1, n_max + 1)]


def solve_pair(tp: wkb.WKBParams, mp: wkb.WKBParams) -> dict:
    """S+-/DeltaU of a target and its match (the match seeded by the target's orbit)."""
    out = {}
    for mode in MODES:
        for s in SIGNS:
            key = f"{'plus' if s > 0 else 'minus'}_{mode}"
            rt, _ = wkb.ActionChain(mode).action(tp.replace(sign=s))
            if rt.exists:
                rm, _ = wkb.ActionChain(mode, start=rt).action(mp.replace(sign=s))
            else:
                rm, _ = wkb.ActionChain(mode).action(mp.replace(sign=s))
            out[key] = (rt, rm)
    return out


def matched_row(label: str, law: str, shape, r: float, kind: str) -> dict:
    t = target_law(law, shape, r)
    theta = t.theta(ALPHA)
    row = {"target": label, "law": law, "shape": shape, "ratio": r, "current": current(r), "match": kind}
    m, why = match(t, kind)
    if m is None:
        row.update(feasible=False, why=why)
        return row
    kt, km = scaled_kappas(t, theta), scaled_kappas(m, theta)
    # kappa_1, kappa_3 and the total second cumulant theta always; the shot kappa_2 for bipoisson
    err = max(abs(km[i] - kt[i]) / abs(kt[i]) for i in ((0, 1, 2) if kind == "bipoisson" else (0, 2)))
    assert err < 1e-10 and abs(m.theta(ALPHA) - theta) < 1e-12 * theta, (label, kind, err)
    tp = wkb.WKBParams(potential=wkb.WKBParams().potential, alpha=ALPHA, sign=1, **t.wkb_groups(ALPHA))
    mp = wkb.WKBParams(potential=tp.potential, alpha=ALPHA, sign=1, **m.wkb_groups(ALPHA))
    res = solve_pair(tp, mp)
    dU = tp.delta_U
    row.update(feasible=True, match_raw=m.raw(), match_gauss_share=mp.gauss_share,
               match_shape=mp.shape, kappa_target=kt, kappa_match=km, kappa_max_rel_err_1_3=err,
               kappa4_rel_diff=(km[3] - kt[3]) / kt[3], kappa5_rel_diff=(km[4] - kt[4]) / kt[4])
    for mode in MODES:
        ok = all(res[f"{k}_{mode}"][i].exists for k in ("plus", "minus") for i in (0, 1))
        if not ok:
            row[f"status_{mode}"] = {k: [int(res[f"{k}_{mode}"][i].status) for i in (0, 1)]
                                     for k in ("plus", "minus")}
            continue
        (tpl, mpl), (tmi, mmi) = res[f"plus_{mode}"], res[f"minus_{mode}"]
        gt, gm = gamma_S(tpl.S, tmi.S), gamma_S(mpl.S, mmi.S)
        row[mode] = {"S_plus_target": tpl.S / dU, "S_plus_match": mpl.S / dU,
                     "S_minus_target": tmi.S / dU, "S_minus_match": mmi.S / dU,
                     "rel_S_plus": (mpl.S - tpl.S) / tpl.S, "rel_S_minus": (mmi.S - tmi.S) / tmi.S,
                     "Gamma_target": gt, "Gamma_match": gm, "rel_Gamma": (gm - gt) / abs(gt),
                     "dlog1p_Gamma": float(log1p_gamma_S(mpl.S, mmi.S, THETA)
                                           - log1p_gamma_S(tpl.S, tmi.S, THETA))}
    return row


def checks(data: dict) -> dict:
    """Limits and symmetries: tau = 1/2, q = 0, tau -> 0 against Poisson, the zero of S+ - S-."""
    ck: dict = {}
    pois = data["ratio"]["poisson"]
    for r in SHAPE_RATIOS:
        b = data["shape"][f"binomial r={r:g}"]
        i = b["x"].index(0.5)
        ck[f"binomial_tau0.5_r{r:g}_S_plus_minus_S_minus"] = {
            m: b[f"S_plus_{m}"][i] - b[f"S_minus_{m}"][i] for m in MODES}
        q = data["shape"][f"bipoisson r={r:g}"]
        k = pois["x"].index(r)
        keys = [(sg, m) for sg in ("plus", "minus") for m in MODES]
        ck[f"bipoisson_q0_minus_poisson_r{r:g}"] = {
            f"{sg}_{m}": q[f"S_{sg}_{m}"][0] - pois[f"S_{sg}_{m}"][k] for sg, m in keys}
        ck[f"binomial_tau{b['x'][0]:g}_minus_poisson_r{r:g}"] = {
            f"{sg}_{m}": b[f"S_{sg}_{m}"][0] - pois[f"S_{sg}_{m}"][k] for sg, m in keys}
        # sign change of the asymmetry: where S+ - S- crosses zero (linear interpolation on the grid)
        d = np.array([np.nan if (u is None or v is None) else u - v
                      for u, v in zip(b["S_plus_all"], b["S_minus_all"], strict=True)])
        xs = np.array(b["x"])
        cross = [float(xs[j] - d[j] * (xs[j + 1] - xs[j]) / (d[j + 1] - d[j]))
                 for j in range(len(d) - 1) if d[j] * d[j + 1] < 0]
        cross += [float(xs[j]) for j in range(1, len(d) - 1) if d[j] == 0 and d[j - 1] * d[j + 1] < 0]
        ck[f"binomial_r{r:g}_zero_of_S_plus_minus_S_minus"] = sorted(set(round(c, 6) for c in cross))
    return ck


# ------------------------------------------------------------------ figures
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _line(ax, x, y, **kw):
    """Plot the points with a value; mark the last one where a branch ends early."""
    x, y = np.asarray(x, float), np.array([np.nan if v is None else v for v in y], float)
    ok = np.isfinite(y)
    ax.plot(x[ok], y[ok], **kw)
    if ok.any() and not ok.all():
        last = np.flatnonzero(ok)[-1]
        ax.plot(x[last], y[last], "x", color=kw.get("color"), ms=8)
    return int((~ok).sum())


COLORS = {1: "tab:red", -1: "tab:blue"}


def _s_panel(ax, d, xlab, title, pert=None):
    missing = []
    for s in SIGNS:
        tag = "plus" if s > 0 else "minus"
        for mode, ls in (("all", "-"), ("3", "--")):
            n = _line(ax, d["x"], d[f"S_{tag}_{mode}"], color=COLORS[s], ls=ls,
                      label=f"S{'+' if s > 0 else '-'} {'all' if mode == 'all' else '3rd cum.'}")
            if n:
                missing.append(f"S{'+' if s > 0 else '-'} {mode}: {n} pts")
        if pert is not None:
            ax.plot(d["x"], pert[f"S_{tag}"], ":", color=COLORS[s], lw=1,
                    label=f"S{'+' if s > 0 else '-'} 1st order")
    ax.set_xlabel(xlab)
    ax.set_ylabel("S / DeltaU")
    ax.set_title(title, fontsize=10)
    if missing:
        ax.text(0.02, 0.02, "no connection (x: last point):\n" + "\n".join(missing), transform=ax.transAxes,
                fontsize=7, va="bottom")
    ax.grid(alpha=0.3)


def _g_panel(ax, d, xlab, pert=None):
    _line(ax, d["x"], d["Gamma_all"], color="k", ls="-", label="all cumulants")
    _line(ax, d["x"], d["Gamma_3"], color="k", ls="--", label="3rd cumulant")
    if pert is not None:
        ax.plot(d["x"], pert["Gamma"], ":", color="k", lw=1, label="1st order in kappa_3")
    ax.axhline(0, color="0.6", lw=0.8)
    ax.set_xlabel(xlab)
    ax.set_ylabel(f"Gamma_S  (theta = {THETA:g})")
    ax.grid(alpha=0.3)


def fig_ratio(data, out: Path) -> Path:
    plt = _plt()
    n = len(RATIO_LAWS)
    fig, axs = plt.subplots(2, n, figsize=(3.6 * n, 7), sharey="row")
    for j, (label, _, _) in enumerate(RATIO_LAWS):
        d = data["ratio"][label]
        _s_panel(axs[0, j], d, "shot share r", label)
        _g_panel(axs[1, j], d, "shot share r")
    axs[0, 0].legend(fontsize=7, loc="upper left")
    axs[1, 0].legend(fontsize=7, loc="lower left")
    fig.suptitle("Fig. 3-like ratio scan, I = 0.05 r (Poisson lam/theta = 20), alpha = 0.5, cubic",
                 fontsize=11)
    fig.tight_layout()
    p = out / "ratio_scan.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


def fig_shape(data, law: str, out: Path) -> Path:
    plt = _plt()
    fig, axs = plt.subplots(2, len(SHAPE_RATIOS), figsize=(11, 7.5), sharex=True)
    xlab = "back ratio q" if law == "bipoisson" else "transmission tau"
    for j, r in enumerate(SHAPE_RATIOS):
        d = data["shape"][f"{law} r={r:g}"]
        pert = d["first_order"]
        _s_panel(axs[0, j], d, xlab, f"{law}, r = {r:g}, I = {current(r):g}", pert)
        _g_panel(axs[1, j], d, xlab, pert)
        if law == "binomial":
            for ax in axs[:, j]:
                ax.axvline(0.5, color="0.5", lw=0.8, ls="-.")
            axs[1, j].set_yscale("symlog", linthresh=0.1)  # Gamma from -0.5 to O(100): the sign change
            top = max(v for k in ("Gamma_all", "Gamma_3") for v in d[k] if v is not None)
            axs[1, j].set_ylim(-1.0, 3 * top)  # the first-order line runs on off the top
    axs[0, 0].legend(fontsize=7, loc="best")
    axs[1, 0].legend(fontsize=7, loc="best")
    fig.tight_layout()
    p = out / f"shape_{law}.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


def fig_matched(data, out: Path) -> Path:
    plt = _plt()
    fig, axs = plt.subplots(2, len(SHAPE_RATIOS), figsize=(11, 7.5), sharex=True)
    styles = {"poisson": ("tab:green", "Poisson + Gaussian share"), "bipoisson": ("tab:purple", "bipoisson")}
    for j, r in enumerate(SHAPE_RATIOS):
        sc = data["matched_scan"][f"r={r:g}"]
        for kind, (c, lab) in styles.items():
            d = sc[kind]
            for s, mk in ((1, "o"), (-1, "s")):
                tag = "plus" if s > 0 else "minus"
                _line(axs[0, j], sc["tau"], [None if v is None else 100 * v for v in d[f"rel_S_{tag}"]],
                      color=c, marker=mk, ms=3, ls="-" if s > 0 else "--",
                      label=f"{lab}: S{'+' if s > 0 else '-'}")
            _line(axs[1, j], sc["tau"], d["dlog1p_Gamma"], color=c, marker="o", ms=3, label=lab)
        axs[0, j].set_title(f"matched kappa_1..kappa_3 to binomial(tau), r = {r:g}", fontsize=10)
        axs[0, j].set_ylabel("(S_match - S_binomial) / S_binomial  [%]")
        axs[1, j].set_ylabel("log(1+Gamma_match) - log(1+Gamma_binomial)")
        axs[1, j].set_xlabel("transmission tau of the binomial law")
        for ax in axs[:, j]:
            ax.axhline(0, color="0.6", lw=0.8)
            ax.grid(alpha=0.3)
    axs[0, 0].legend(fontsize=7)
    axs[1, 0].legend(fontsize=7)
    fig.tight_layout()
    p = out / "matched.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


# ------------------------------------------------------------------ main
def _commit() -> str:
    try:
        return subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "data" / "laws_theory.json"))
    ap.add_argument("--fig-dir", default=str(ROOT / "docs" / "figures" / "laws"))
    ap.add_argument("--workers", type=int, default=2, help="processes for the shape scans")
    ap.add_argument("--replot", action="store_true", help="only redo the checks and figures from --out")
    a = ap.parse_args(argv)
    if a.replot:
        data = json.loads(Path(a.out).read_text())
        data["checks"] = checks(data)
        Path(a.out).write_text(json.dumps(data, indent=1, allow_nan=False) + "\n")
        fig_dir = Path(a.fig_dir)
        fig_dir.mkdir(parents=True, exist_ok=True)
        for f in (fig_ratio(data, fig_dir), fig_shape(data, "bipoisson", fig_dir),
                  fig_shape(data, "binomial", fig_dir), fig_matched(data, fig_dir)):
            print(f"wrote {f}")
        return 0
    t0 = time.perf_counter()
    data: dict = {"meta": {"theta": THETA, "alpha": ALPHA, "potential": wkb.WKBParams().potential.to_dict(),
                           "constraint": "I = 0.05 r (Poisson lam/theta = 20); every law at the same "
                                         "(theta, ratio, current)",
                           "grids": {"ratio": RATIOS, "q": Q_GRID, "tau": TAU_GRID,
                                     "shape_ratios": list(SHAPE_RATIOS), "matched_tau": MATCH_TAUS},
                           "commit": _commit(), "command": "python scripts/laws_theory.py --workers 2",
                           "S": "S/DeltaU (None: no connection; see status_*: escape.wkb.MESSAGES)",
                           "Gamma": "exp((S+ - S-)/theta) - 1 at theta"}}
    data["ratio"] = {}
    for label, law, shape in RATIO_LAWS:
        scan = chain_scan(RATIOS, lambda r, s, law=law, shape=shape: params(r, s, law, shape))
        data["ratio"][label] = {"law": law, "shape": shape, **scan}
        print(f"ratio scan {label}: {time.perf_counter() - t0:.0f} s", flush=True)
    data["shape"] = {}
    jobs = [(law, r, grid) for law, grid in (("bipoisson", Q_GRID), ("binomial", TAU_GRID))
            for r in SHAPE_RATIOS]
    with ProcessPoolExecutor(max_workers=a.workers) as pool:
        results = pool.map(shape_scan, *zip(*jobs, strict=True))
        for (law, r, _), d in zip(jobs, results, strict=True):
            data["shape"][f"{law} r={r:g}"] = d
            print(f"shape scan {law} r={r:g}: {time.perf_counter() - t0:.0f} s", flush=True)
    # matched cumulants: the table
    rows = []
    for r in SHAPE_RATIOS:
        for label, law, shape in MATCH_TARGETS:
            for kind in ("poisson", "bipoisson"):
                if law == "bipoisson" and kind == "bipoisson":
                    continue
                rows.append(matched_row(label, law, shape, r, kind))
    data["matched"] = rows
    print(f"matched table: {time.perf_counter() - t0:.0f} s", flush=True)
    # matched cumulants: binomial(tau) against its matches along tau
    data["matched_scan"] = {}
    for r in SHAPE_RATIOS:
        sc = {"tau": MATCH_TAUS}
        for kind in ("poisson", "bipoisson"):
            rr = [matched_row(f"binomial tau={t:g}", "binomial", t, r, kind) for t in MATCH_TAUS]
            sc[kind] = {k: [row["all"][k] if row.get("all") else None for row in rr]
                        for k in ("rel_S_plus", "rel_S_minus", "rel_Gamma", "dlog1p_Gamma")}
            sc[kind]["kappa4_rel_diff"] = [row.get("kappa4_rel_diff") for row in rr]
            sc[kind]["S3_rel_diff"] = [max(abs(row["3"]["rel_S_plus"]), abs(row["3"]["rel_S_minus"]))
                                       if row.get("3") else None for row in rr]
        data["matched_scan"][f"r={r:g}"] = sc
    print(f"matched scan: {time.perf_counter() - t0:.0f} s", flush=True)
    data["checks"] = checks(data)
    fig_dir = Path(a.fig_dir)
    fig_dir.mkdir(parents=True, exist_ok=True)
    files = [fig_ratio(data, fig_dir), fig_shape(data, "bipoisson", fig_dir),
             fig_shape(data, "binomial", fig_dir), fig_matched(data, fig_dir)]
    data["meta"]["figures"] = [str(p.relative_to(ROOT)) if p.is_relative_to(ROOT) else str(p) for p in files]
    data["meta"]["runtime_s"] = round(time.perf_counter() - t0, 1)
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    with open(a.out, "w") as f:
        json.dump(data, f, indent=1, allow_nan=False)
        f.write("\n")
    print(f"wrote {a.out} and {len(files)} figures in {data['meta']['runtime_s']} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
