"""The third-cumulant signature in lab terms (issue 31 item 4; docs/junction.md, "The
third-cumulant signature in lab terms").

One junction, ``Ic = 1 uA``, ``C = 1 pF``, ``R = 100 Ohm``, ``T = 50 mK``, with a tunnel-junction
noise source (Poisson, charge ``e``) carrying ``I_N = 1 uA`` along (+) or against (-) the bias.
For both signs:

1. switching-current histograms under a linear bias ramp (``escape.switching.switching``, each
   ramp from rest in the well at ``s0``, no renewal);
2. fixed-bias escape rates ``Gamma_+-(s)`` at a grid of biases across the histograms (renewal
   runs, ``escape.simulate.simulate``: ``Gamma = 1 / mean_time``, the censoring-aware estimate,
   relative error ``1/sqrt(events)``);
3. the theory: WKB action (all cumulants) times the Mel'nikov-Meshkov prefactor
   (``escape.junction_theory.rate``), times a constant ``c_+-`` per sign fitted to the simulated
   rates (weighted mean of ``log Gamma_sim/Gamma_WKB``); the theory histograms from it by
   Fulton-Dunkleberger, and the FD histograms of the simulated rates themselves;
4. one JSON of everything, 5. the figure (histograms; ``Gamma(-I_N)/Gamma(+I_N) - 1`` against
   the bias).

    python scripts/junction_signature.py --small --json sig.json --figure sig.png     # CPU, ~4 min
    python scripts/junction_signature.py --device cuda --json $OUT/junction_signature.json \\
        --figure $OUT/junction_signature.png                                          # one H100
    python scripts/junction_signature.py --replot sig.json --figure sig.png           # redraw

The bias window comes from the Gaussian-equivalent junction (the shunt at the noise's effective
temperature ``kT_eff = theta/(2 alpha)``, ``junction_theory.switching_histogram``): the ramp runs
from ``s0 = m - 6 sd`` to ``m + 8 sd``, the fixed-bias grid spans ``m - 2 sd`` to ``m + 2.5 sd``.
The detection lag (docs/junction.md, "Bias ramps and switching": ~10 time units) moves the
histograms by ``r lag``, below 2e-4 in ``s`` at the ramps used here, and is not corrected.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np

#: The parameter set (SI): a tunnel-junction source (Poisson, charge e) of I_N of order Ic.
BASE = {"Ic": 1e-6, "C": 1e-12, "R": 100.0, "T": 0.05, "noise_current": 1e-6}

#: Run sizes: ramp (A/s), ramp particles per sign, escapes per fixed bias, biases in the grid.
SIZES = {
    # 1e-2 A/s sweeps the switching region (6 widths, ~130 nA) in ~13 us (experiments: 1e-4 to
    # 1e-1 A/s); 40000 ramps give the means to 0.5% of a width, 5000 escapes the rates to 1.4%.
    # Estimated 1.55e12 particle-steps (ramps 1.16e12, renewal runs 3.9e11: estimate_cost).
    "full": {"ramp": 1e-2, "particles": 40000, "events": 5000, "biases": 7},
    # the CPU test size: a ramp 100 times faster (the switching moves up by ~0.07 Ic)
    "small": {"ramp": 1.0, "particles": 300, "events": 400, "biases": 4},
}

SIGNS = {"plus": 1, "minus": -1}


class _Error(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise _Error(message)


def _junction(noise_current):
    from escape.junction import Junction

    return Junction(**{**BASE, "noise_current": noise_current}, bias=0.5)


def window(j, ramp):
    """``(m, sd)`` of the switching bias of the Gaussian-equivalent junction (the shunt at
    ``T_eff = kT_eff E_J / k_B``, no shot noise) under ``ramp`` (A/s)."""
    from escape.junction_theory import switching_histogram

    p = j.problem()
    t_eff = p.theta / (2.0 * p.alpha) * j.E_J_over_k
    h = switching_histogram(j.replace(T=t_eff, noise_current=0.0), ramp)["plus"]
    return h["mean_bias"], h["std_bias"]


def moments(x):
    """Mean, std and their standard errors of a sample (std's by the delta method,
    ``var(s^2) = (m4 - s^4)/n``)."""
    x = np.asarray(x, dtype=float)
    n = x.size
    m, sd = float(x.mean()), float(x.std(ddof=1))
    m4 = float(np.mean((x - m) ** 4))
    return {"n": n, "mean": m, "mean_err": sd / math.sqrt(n), "std": sd,
            "std_err": math.sqrt(max(m4 - sd**4, 0.0) / n) / (2.0 * sd)}


def fit_prefactor(log_ratio, rel_err):
    """The constant ``log c`` of ``log Gamma_sim - log Gamma_WKB`` (weighted mean, weights
    ``1/rel_err^2``), its error, ``chi2`` and ``dof``; ``log_c_err_scaled`` inflates the error by
    ``sqrt(chi2/dof)`` where that exceeds 1 (Birge)."""
    y = np.asarray(log_ratio, dtype=float)
    w = 1.0 / np.asarray(rel_err, dtype=float) ** 2
    c = float(np.sum(w * y) / np.sum(w))
    err = 1.0 / math.sqrt(float(np.sum(w)))
    chi2 = float(np.sum(w * (y - c) ** 2))
    dof = y.size - 1
    scale = max(1.0, math.sqrt(chi2 / dof)) if dof > 0 else 1.0
    return {"log_c": c, "c": math.exp(c), "log_c_err": err, "log_c_err_scaled": err * scale,
            "chi2": chi2, "dof": dof}


def fd_of_rates(tilts, gammas, rel_err, fine, ramp_per_s):
    """Mean and std (units of ``Ic``) of the Fulton-Dunkleberger distribution of measured rates:
    ``log Gamma`` fitted by a quadratic in ``s`` (weights ``1/rel_err^2``; the barrier's ``(1 -
    s)^(3/2)`` makes ``log Gamma`` concave, which a straight extrapolation past the grid would
    miss in the histogram's low tail), on the grid ``fine`` from the ramp's start
    (``escape.junction_theory.fulton_dunkleberger``, the one FD integral)."""
    from escape.junction_theory import fulton_dunkleberger

    s = np.asarray(tilts, dtype=float)
    poly = np.polynomial.Polynomial.fit(s, np.log(np.asarray(gammas, dtype=float)), min(2, s.size - 1),
                                        w=1.0 / np.asarray(rel_err, dtype=float))
    fd = fulton_dunkleberger(fine, poly(np.asarray(fine, dtype=float)), ramp_per_s)
    return fd["mean"], fd["std"], fd["survival_end"]


class WKBTheory:
    """``log Gamma`` (s^-1) of WKB with the Mel'nikov-Meshkov prefactor on any grid of ``s``
    inside a window, for one sign: ``S/(2 alpha DeltaU)`` from the solves at the grid biases
    (a quadratic in ``s``: it varies by a few per cent across a histogram), the prefactor on a
    coarse grid (interpolated in log)."""

    def __init__(self, j, sign, biases, s_over_gauss, lo, hi):
        from escape.junction_theory import prefactor

        self.j = j.replace(sign=sign)
        p = self.j.problem()
        self.c = 2.0 * p.alpha / p.theta
        b = np.asarray(biases, dtype=float)
        self.poly = np.polynomial.Polynomial.fit(b, np.asarray(s_over_gauss, dtype=float), min(2, b.size - 1))
        self.zs = np.linspace(lo, hi, 40)
        zs = [prefactor(self.j.replace(bias=float(x)).problem()) for x in self.zs]
        self.log_w = np.log(self.j.to_rate(1.0 / np.array(zs)))

    def log_rate(self, s):
        from escape.junction_theory import _barrier

        s = np.asarray(s, dtype=float)
        return np.interp(s, self.zs, self.log_w) - self.c * _barrier(s) * self.poly(s)


def estimate_cost(j, ramp, size, m, sd):
    """Particle-steps of a run, from the Gaussian-equivalent rates (the shot noise's own rates
    differ by a factor of order 1): the ramps until the mean switching bias, the renewal runs
    ``events / Gamma`` per bias and sign."""
    from escape.junction_theory import rate

    p = j.problem()
    t_eff = p.theta / (2.0 * p.alpha) * j.E_J_over_k
    jg = j.replace(T=t_eff, noise_current=0.0)
    dt = p.dt
    r = ramp / j.Ic * j.time_unit
    ramp_steps = 2 * size["particles"] * (6.0 * sd / r) / dt
    grid = np.linspace(m - 2.0 * sd, m + 2.5 * sd, size["biases"])
    per = [size["events"] / (rate(jg.replace(bias=float(s)))["rate"] * j.time_unit) / dt for s in grid]
    rates = 2.0 * float(np.sum(per))
    return {"ramp": ramp_steps, "rates": rates, "total": ramp_steps + rates}


def run(size, *, device, seed, noise_current, log=print):
    from escape import switching as sw
    from escape.junction_theory import PREFACTOR, fulton_dunkleberger
    from escape.junction_theory import rate as wkb_rate
    from escape.simulate import simulate

    t_start = time.time()
    j = _junction(noise_current)
    ramp = size["ramp"]
    m, sd = window(j, ramp)
    s0, s_end = m - 6.0 * sd, m + 8.0 * sd
    grid = np.linspace(m - 2.0 * sd, m + 2.5 * sd, size["biases"])
    r = ramp / j.Ic * j.time_unit  # ds/dt per time unit 1/omega_p0
    cost = estimate_cost(j, ramp, size, m, sd)
    log(f"window: Gaussian-equivalent mean s = {m:.5f}, sd = {sd:.5f}; ramp {s0:.4f} -> {s_end:.4f} at "
        f"{ramp:g} A/s (ds/dt = {r:.4g} per time unit); estimated cost {cost['total']:.3g} particle-steps")
    out = {"parameters": {"junction": j.replace(bias=m).to_dict(),
                          "noise": "poisson (tunnel junction, charge e)",
                          "ramp_A_per_s": ramp, "ramp_per_time_unit": r, "tilt0": s0, "tilt_end": s_end,
                          "sweep_time_s": (s_end - s0) * j.Ic / ramp, "window_gauss": [m, sd],
                          "time_unit_s": j.time_unit, "dt": j.problem().dt, "device": device, "seed": seed,
                          **size},
           "prefactor": PREFACTOR + ", times a constant per sign fitted to the simulated rates",
           "cost": {"estimate": cost}}
    # the WKB solves (seconds to minutes each, CPU) in worker processes while the simulations run
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    workers = max(1, min(2 * grid.size, os.cpu_count() or 1))
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"))
    futures = {(i, name): pool.submit(wkb_rate, j.replace(bias=float(s), sign=sg))
               for i, s in enumerate(grid) for name, sg in SIGNS.items()}
    # (1) the ramps
    hist, steps_ramp = {}, 0
    for k, (name, sg) in enumerate(SIGNS.items()):
        t = time.time()
        prob = j.replace(bias=s0, sign=sg).problem()
        res = sw.switching(prob, rate=r, tilt_end=s_end, particles=size["particles"], seed=seed + 1 + k,
                           device=device)
        mo = moments(res.tilts * j.Ic)
        hist[name] = {"n": mo["n"], "censored": res.censored, "mean_A": mo["mean"],
                      "mean_A_err": mo["mean_err"], "std_A": mo["std"], "std_A_err": mo["std_err"],
                      "switching_A": (res.tilts * j.Ic).tolist(),
                      "particle_steps": res.particle_steps, "wall_s": res.wall_s}
        steps_ramp += res.particle_steps
        log(f"ramp {name}: {mo['n']} switched ({res.censored} censored), mean {mo['mean'] * 1e9:.2f} "
            f"+- {mo['mean_err'] * 1e9:.2f} nA, sd {mo['std'] * 1e9:.2f} nA ({time.time() - t:.0f} s)")
    hist["shift_A"] = hist["minus"]["mean_A"] - hist["plus"]["mean_A"]
    hist["shift_A_err"] = math.hypot(hist["minus"]["mean_A_err"], hist["plus"]["mean_A_err"])
    out["histograms"] = hist
    # (2) fixed-bias rates, (3) WKB at the same biases
    # renewal runs with few enough particles that each runs >= 5000 time units (CPU: 64, each
    # ~6/Gamma), so the start from rest (a lag of ~10 time units) biases the rate by < 0.2%; the
    # default min_time rule would make every particle run ~3/Gamma
    from escape.junction_theory import rate as _rate

    t_eff = j.problem().theta / (2.0 * j.problem().alpha) * j.E_J_over_k
    jg = j.replace(T=t_eff, noise_current=0.0)

    def n_particles(s):
        if not device.startswith("cuda"):
            return 64
        t_gauss = 1.0 / (_rate(jg.replace(bias=float(s)))["rate"] * j.time_unit)
        return int(min(2**16, max(64, size["events"] * t_gauss / 5000.0)))
    rows, steps_rates = [], 0
    for i, s in enumerate(grid):
        row = {"bias": float(s), "I_b_A": float(s) * j.Ic}
        for k, (name, sg) in enumerate(SIGNS.items()):
            t = time.time()
            jj = j.replace(bias=float(s), sign=sg)
            res = simulate(jj.problem(), events=size["events"], device=device, seed=seed + 100 + 2 * i + k,
                           progress=False, particles=n_particles(s), min_time=0.0)
            steps_rates += res.particle_steps
            p = jj.problem()
            row.update({f"rate_{name}": jj.to_rate(1.0 / res.mean_time),
                        f"rate_{name}_rel_err": res.stderr / res.mean_time, f"events_{name}": res.events,
                        f"gauss_exponent_{name}": 2.0 * p.alpha * p.delta_U / p.theta})
            log(f"s = {s:.4f} {name}: Gamma = {row[f'rate_{name}']:.4g} s^-1 "
                f"+- {100 * row[f'rate_{name}_rel_err']:.1f}% ({res.events} escapes, "
                f"{time.time() - t:.0f} s)")
        rows.append(row)
    t = time.time()
    for (i, name), fut in futures.items():
        th = fut.result()
        rows[i].update({f"wkb_rate_{name}": th["rate"], f"S_over_gauss_{name}": th["S_over_gauss"],
                        f"Z_{name}": th["Z"], f"wkb_note_{name}": th["note"]})
    pool.shutdown()
    log(f"WKB solves: {time.time() - t:.0f} s after the simulations")
    # where the solver failed at a bias, S/(2 alpha DeltaU) from a quadratic through the others
    # (smooth in s: a few per cent across the grid), flagged wkb_interpolated_*
    for name in SIGNS:
        ok = [i for i, rw in enumerate(rows) if math.isfinite(rw[f"S_over_gauss_{name}"])]
        if len(ok) < 2:
            raise ValueError(f"the WKB action has a solution at {len(ok)} of the {len(rows)} biases ({name})")
        poly = np.polynomial.Polynomial.fit([rows[i]["bias"] for i in ok],
                                            [rows[i][f"S_over_gauss_{name}"] for i in ok],
                                            min(2, len(ok) - 1))
        for i, rw in enumerate(rows):
            rw[f"wkb_interpolated_{name}"] = i not in ok
            if i not in ok:
                rw[f"S_over_gauss_{name}"] = float(poly(rw["bias"]))
                rw[f"wkb_rate_{name}"] = j.to_rate(1.0 / (rw[f"Z_{name}"] * math.exp(
                    rw[f"S_over_gauss_{name}"] * rw[f"gauss_exponent_{name}"])))
                log(f"WKB failed at s = {rw['bias']:.4f} ({name}): {rw[f'wkb_note_{name}']}; interpolated")
    for rw in rows:
        e = math.hypot(rw["rate_plus_rel_err"], rw["rate_minus_rel_err"])
        rw["asymmetry"] = rw["rate_minus"] / rw["rate_plus"] - 1.0
        rw["asymmetry_err"] = (1.0 + rw["asymmetry"]) * e
        # WKB with one prefactor (Mel'nikov-Meshkov's, the same for both signs)
        rw["asymmetry_wkb"] = rw["wkb_rate_minus"] / rw["wkb_rate_plus"] - 1.0
    # (3) the prefactor fit and the theory
    fit = {name: fit_prefactor([math.log(rw[f"rate_{name}"] / rw[f"wkb_rate_{name}"]) for rw in rows],
                               [rw[f"rate_{name}_rel_err"] for rw in rows]) for name in SIGNS}
    dlc = fit["minus"]["log_c"] - fit["plus"]["log_c"]
    dlc_err = math.hypot(fit["minus"]["log_c_err_scaled"], fit["plus"]["log_c_err_scaled"])
    for rw in rows:
        for name in SIGNS:
            rw[f"theory_rate_{name}"] = fit[name]["c"] * rw[f"wkb_rate_{name}"]
        rw["asymmetry_theory"] = math.exp(dlc) * (1.0 + rw["asymmetry_wkb"]) - 1.0
        rw["asymmetry_theory_err"] = (1.0 + rw["asymmetry_theory"]) * dlc_err
    out["rates"] = rows
    out["prefactor_fit"] = fit
    # the theory's grid: from the ramp's start to 6 widths past the mean (survival ~0 there;
    # the ramp itself may run past s = 1, where the washboard has no barrier)
    s_hi = min(m + 6.0 * sd, 0.999)
    fine = np.linspace(s0, s_hi, 3001)
    every = 5  # the JSON keeps every 5th point of the theory's grid (601 points)
    theory = {"bias": fine[::every].tolist()}
    fd_sim = {}
    rng = np.random.default_rng(seed)
    for name, sg in SIGNS.items():
        wk = WKBTheory(j, sg, grid, [rw[f"S_over_gauss_{name}"] for rw in rows], s0, s_hi)
        lw = wk.log_rate(fine)
        res = {}
        lc, lc_err = fit[name]["log_c"], fit[name]["log_c_err_scaled"]
        for tag, c in (("", lc), ("_hi", lc + lc_err)):
            res[tag] = fulton_dunkleberger(fine, lw + c, ramp / j.Ic)
        fd = res[""]
        theory[name] = {"mean_A": fd["mean"] * j.Ic, "std_A": fd["std"] * j.Ic,
                        "mean_A_err": abs(res["_hi"]["mean"] - fd["mean"]) * j.Ic,
                        "survival_end": fd["survival_end"],
                        "density_per_A": (fd["density"][::every] / j.Ic).tolist(),
                        "log_rate": (lw + lc)[::every].tolist()}
        # FD of the simulated rates themselves (a quadratic fit of log Gamma), its error from
        # the rates' (100 Gaussian draws)
        g = np.array([rw[f"rate_{name}"] for rw in rows])
        eg = np.array([rw[f"rate_{name}_rel_err"] for rw in rows])
        mm, ss, surv = fd_of_rates(grid, g, eg, fine, ramp / j.Ic)
        draws = [fd_of_rates(grid, g * np.exp(eg * rng.standard_normal(g.size)), eg, fine, ramp / j.Ic)[0]
                 for _ in range(100)]
        fd_sim[name] = {"mean_A": mm * j.Ic, "mean_A_err": float(np.std(draws, ddof=1)) * j.Ic,
                        "std_A": ss * j.Ic,
                        "survival_end": surv, "draws_mean_A": [d * j.Ic for d in draws]}
    theory["shift_A"] = theory["minus"]["mean_A"] - theory["plus"]["mean_A"]
    theory["shift_A_err"] = math.hypot(theory["minus"]["mean_A_err"], theory["plus"]["mean_A_err"])
    d_log = np.array(theory["minus"]["log_rate"]) - np.array(theory["plus"]["log_rate"])
    theory["asymmetry"] = np.expm1(d_log).tolist()
    fd_sim["shift_A"] = fd_sim["minus"]["mean_A"] - fd_sim["plus"]["mean_A"]
    # the shift's error from the draws (the two signs' rates are independent)
    fd_sim["shift_A_err"] = float(np.std(np.array(fd_sim["minus"].pop("draws_mean_A"))
                                         - np.array(fd_sim["plus"].pop("draws_mean_A")), ddof=1))
    out["theory"] = theory
    out["fd_of_simulated_rates"] = fd_sim
    out["cost"].update({"particle_steps_ramp": steps_ramp, "particle_steps_rates": steps_rates,
                        "particle_steps": steps_ramp + steps_rates, "wall_s": time.time() - t_start})
    log(f"shift of the means (-I_N minus +I_N): sim {hist['shift_A'] * 1e9:.2f} "
        f"+- {hist['shift_A_err'] * 1e9:.2f} nA, "
        f"FD of the sim rates {fd_sim['shift_A'] * 1e9:.2f} +- {fd_sim['shift_A_err'] * 1e9:.2f}, "
        f"theory {theory['shift_A'] * 1e9:.2f} +- {theory['shift_A_err'] * 1e9:.2f}; "
        f"{out['cost']['particle_steps']:.3g} particle-steps, {out['cost']['wall_s']:.0f} s")
    return out


def draw(out, path):
    """The figure: (a) the histograms for +-I_N (bars) and the theory (lines); (b) the rate
    asymmetry against the bias (points: simulation; line: WKB with the fitted prefactors,
    band its error; dashed: WKB with one prefactor for both signs)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p = out["parameters"]
    h, th = out["histograms"], out["theory"]
    nA = 1e9  # noqa: N806
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4))
    allx = np.concatenate([h["plus"]["switching_A"], h["minus"]["switching_A"]]) * nA
    edges = np.linspace(allx.min(), allx.max(), 41 if allx.size > 5000 else 16)
    fine = np.array(th["bias"]) * p["junction"]["Ic"] * nA
    for name, col, lab in (("plus", "C0", "+I_N"), ("minus", "C3", "-I_N")):
        x = np.array(h[name]["switching_A"]) * nA
        ax.hist(x, bins=edges, density=True, histtype="step", color=col, lw=1.2,
                label=f"{lab}: sim, mean {h[name]['mean_A'] * nA:.1f} nA")
        ax.plot(fine, np.array(th[name]["density_per_A"]) / nA, color=col, lw=1.8, alpha=0.7,
                label=f"{lab}: WKB x fitted prefactor (FD)")
    ax.set_xlim(edges[0] - 2 * (edges[1] - edges[0]), edges[-1] + 2 * (edges[1] - edges[0]))
    ax.set_xlabel("switching current I_sw (nA)")
    ax.set_ylabel("P(I_sw) (1/nA)")
    ax.set_title(f"(a) ramp {p['ramp_A_per_s']:g} A/s, I_N = {p['junction']['noise_current'] * 1e6:g} uA",
                 fontsize=10)
    ax.legend(fontsize=7)
    rows = out["rates"]
    ib = np.array([r["I_b_A"] for r in rows]) * nA
    asym = np.array([r["asymmetry"] for r in rows])
    bx.errorbar(ib, asym, yerr=[r["asymmetry_err"] for r in rows], fmt="o", color="k", ms=4, capsize=2,
                label="simulation (renewal rates)")
    a_th = np.array(th["asymmetry"])
    sel = (fine >= ib.min() - 0.5 * (ib[1] - ib[0])) & (fine <= ib.max() + 0.5 * (ib[1] - ib[0]))
    bx.plot(fine[sel], a_th[sel], color="C2", label="WKB x fitted prefactors")
    f = out["prefactor_fit"]
    de = math.hypot(f["minus"]["log_c_err_scaled"], f["plus"]["log_c_err_scaled"])
    bx.fill_between(fine[sel], (1 + a_th[sel]) * math.exp(-de) - 1, (1 + a_th[sel]) * math.exp(de) - 1,
                    color="C2", alpha=0.25, lw=0)
    bx.plot(ib, [r["asymmetry_wkb"] for r in rows], "--", color="C1",
            label="WKB, one prefactor for both signs")
    bx.axhline(0.0, color="0.6", lw=0.8)
    bx.set_xlabel("bias current I_b (nA)")
    bx.set_ylabel("Gamma(-I_N)/Gamma(+I_N) - 1")
    bx.set_title("(b) rate asymmetry (third cumulant)", fontsize=10)
    bx.legend(fontsize=7)
    fig.suptitle(f"Ic = 1 uA, C = 1 pF, R = 100 Ohm, T = 50 mK, tunnel-junction source; {p['device']}",
                 fontsize=9)
    fig.tight_layout()
    tmp = path + ".tmp.png"
    fig.savefig(tmp, dpi=130)
    plt.close(fig)
    os.replace(tmp, path)


def _write_json(out, path):
    from escape._json import jsonable

    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(jsonable(out, nonfinite_as_null=True), fh, indent=1)
        fh.write("\n")
    os.replace(tmp, path)


def main(argv=None) -> int:
    ap = _Parser(prog="junction_signature.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--small", action="store_true",
                    help="the CPU test size (a 1 A/s ramp, 300 ramps per sign)")
    ap.add_argument("--device", default="cpu", help="cpu, cuda or cuda:N (default cpu)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--ramp", type=float, help="bias ramp dI/dt (A/s); default by size")
    ap.add_argument("--particles", type=int, help="ramps per sign")
    ap.add_argument("--events", type=int, help="escapes per fixed bias and sign")
    ap.add_argument("--biases", type=int, help="biases in the fixed-bias grid")
    ap.add_argument("--noise-current", type=float, default=BASE["noise_current"], help="I_N (A)")
    ap.add_argument("--json", help="write the JSON here")
    ap.add_argument("--figure", help="write the PNG here")
    ap.add_argument("--replot", metavar="JSON",
                    help="draw --figure from a JSON of an earlier run, no simulation")
    ap.add_argument("--quiet", action="store_true")
    try:
        a = ap.parse_args(argv)
        for path in (a.json, a.figure):
            if path and not os.path.isdir(os.path.dirname(os.path.abspath(path))):
                raise _Error(f"no such directory for {path!r}")
        if a.replot:
            if not a.figure:
                raise _Error("--replot needs --figure")
            try:
                with open(a.replot) as fh:
                    out = json.load(fh)
                _ = out["parameters"], out["histograms"], out["rates"], out["theory"]
            except (OSError, ValueError, KeyError) as exc:
                raise _Error(f"cannot read {a.replot!r} as a junction_signature JSON ({exc})") from None
            draw(out, a.figure)
            return 0
        size = dict(SIZES["small" if a.small else "full"])
        for key in ("ramp", "particles", "events", "biases"):
            if getattr(a, key) is not None:
                size[key] = getattr(a, key)
        if not (math.isfinite(size["ramp"]) and size["ramp"] > 0):
            raise _Error(f"--ramp must be > 0 (A/s), got {size['ramp']!r}")
        if size["particles"] < 10 or size["events"] < 10 or size["biases"] < 3:
            raise _Error("need --particles >= 10, --events >= 10, --biases >= 3")
        if not (math.isfinite(a.noise_current) and a.noise_current > 0):
            raise _Error(f"--noise-current must be > 0 (A), got {a.noise_current!r}")
        if not (a.device == "cpu" or a.device == "cuda" or a.device.startswith("cuda:")):
            raise _Error(f"--device must be cpu, cuda or cuda:N, got {a.device!r}")
        log = (lambda *x, **k: None) if a.quiet else (lambda msg: print(msg, file=sys.stderr, flush=True))
        out = run(size, device=a.device, seed=a.seed, noise_current=a.noise_current, log=log)
    except (_Error, ValueError) as exc:
        print(f"escape: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("escape: error: interrupted, nothing written", file=sys.stderr)
        return 130
    if a.json:
        _write_json(out, a.json)
    if a.figure:
        draw(out, a.figure)
    if not a.json:
        summary = {k: out[k] for k in ("parameters", "prefactor_fit", "cost")}
        print(json.dumps(summary, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
