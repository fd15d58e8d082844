"""Start-up-transient bias of the renewal estimator: ``T`` at three minimum run times per particle.

    python benchmarks/transient_bias.py [--device cuda] [--exponent 3] [--out OUT.json]

Every particle restarts at the well bottom, so ``T_hat = total time / escapes`` of a run whose
particles each run a time ``L`` is biased high by about ``t_lag / L`` (``escape.simulate``'s
docstring). The Gaussian point of the Fig. 3 scan at ``S/theta = 3`` (``T ~ 700``) runs at
``min_time = 100, 1000, 10000`` times ``transient_time`` (27.4), with the particle count chosen
so that ``min_time`` sets each particle's run length (a few million escapes each, so the
statistical error is ~0.05 %). The bias of the default (``TRANSIENT_FACTOR``) is measured
against the longest run, and the lag ``t_lag = (T_L / T_long - 1) L`` is inferred from the
shortest. The lag is also estimated directly, from the mean and variance of the longest run's
escape times (``c = (mu^2 - sigma^2) / (2 mu)``, the renewal count's constant term); that
needs far fewer escapes, so ``--escapes 4e5 --device cpu`` measures it on a CPU.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from escape._json import write_json


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda")
    ap.add_argument("--exponent", type=float, default=3.0, help="S/theta of the Gaussian point (default 3)")
    ap.add_argument("--escapes", type=float, default=4e6, help="escapes wanted per run (default 4e6)")
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    from escape.potential import potential_from_dict
    from escape.problem import Problem
    from escape.simulate import TRANSIENT_FACTOR, simulate, transient_time
    from escape.sweep import PAPER_DEFAULTS, estimate_T

    pot = potential_from_dict(dict(PAPER_DEFAULTS["potential"]))
    prob = Problem.from_groups(pot.delta_U / a.exponent, 0.0, None, potential=pot, alpha=0.5)
    t_est = estimate_T(prob)
    tt = transient_time(prob)
    rows = []
    for factor in (100.0, TRANSIENT_FACTOR, 10000.0):
        L = factor * tt
        n = int(2 ** max(10, min(22, round(math.log2(a.escapes * t_est / L)))))
        t0 = time.perf_counter()
        r = simulate(prob, events=1000, particles=n, device=a.device, seed=1234, progress=False, min_time=L)
        long_run = r
        rows.append({"factor": factor, "min_time": L, "particles": n, "T": r.mean_time, "T_err": r.stderr,
                     "events": r.events, "min_particle_time": r.info["min_particle_time"],
                     "max_particle_time": r.info["max_particle_time"], "wall_s": time.perf_counter() - t0})
        print(f"min_time {L:9.0f} ({factor:g} x {tt:.1f}), {n} particles: T = {r.mean_time:.6g} +- "
              f"{r.stderr:.2g} ({r.events} escapes, {rows[-1]['wall_s']:.1f} s)", flush=True)
    # The lag directly: for renewal intervals of mean mu and variance sigma^2 the expected count
    # in a run of length L is L/mu + (sigma^2 - mu^2)/(2 mu^2) + o(1), so T_hat is biased by
    # c/L with c = (mu^2 - sigma^2)/(2 mu); the longest run's completed intervals (censoring
    # touches one interval per particle in ~L/T) estimate mu and sigma^2. Error: delta method
    # with the sample's own fourth moment.
    x = long_run.escape_times
    m, v = float(x.mean()), float(x.var())
    c = (m * m - v) / (2.0 * m)
    k = x - m
    # var of (m^2 - v)/(2m) to first order: gradient wrt (m, v) = ((m^2 + v)/(2 m^2), -1/(2m))
    cov = np.cov(np.vstack([x, k * k]), ddof=1) / x.size
    grad = np.array([(m * m + v) / (2 * m * m), -1.0 / (2 * m)])
    c_err = float(math.sqrt(grad @ cov @ grad))
    print(f"direct: c = (mu^2 - sigma^2)/(2 mu) = {c:.2f} +- {c_err:.2f} time units from {x.size} "
          f"escapes (mu = {m:.5g}); default min_time {TRANSIENT_FACTOR * tt:.0f}: bias "
          f"{c / (TRANSIENT_FACTOR * tt):+.5f}")
    ref = rows[-1]
    for row in rows[:-1]:
        rel = row["T"] / ref["T"] - 1.0
        err = math.hypot(row["T_err"] / row["T"], ref["T_err"] / ref["T"])
        row["bias_vs_longest"], row["bias_err"] = rel, err
        row["t_lag_implied"] = rel * row["min_time"] / (1.0 - row["min_time"] / ref["min_time"])
        print(f"min_time {row['min_time']:9.0f}: T/T_longest - 1 = {rel:+.5f} +- {err:.5f}"
              f"  (implied t_lag {row['t_lag_implied']:.1f} +- {err * row['min_time']:.1f})")
    out = {"device": a.device, "exponent": a.exponent, "theta": prob.theta, "transient_time": tt,
           "transient_factor_default": TRANSIENT_FACTOR, "runs": rows,
           "direct": {"c": c, "c_err": c_err, "mu": m, "escapes": int(x.size),
                      "bias_default": c / (TRANSIENT_FACTOR * tt),
                      "bias_default_err": c_err / (TRANSIENT_FACTOR * tt)}}
    write_json(a.out, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
