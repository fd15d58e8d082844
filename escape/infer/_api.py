"""The inference as one call: :func:`infer` (estimates, model comparison, goodness of fit) and
:func:`draw` (synthetic counts from the forward model, for validation)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy import stats

from ._model import CHI2_95, MODELS, Inference
from ._tables import SHAPE_GRIDS, law_f3, shape_name

__all__ = ["infer", "draw", "asymmetry", "WKB_ERR", "S_THETA_MIN"]

#: Default relative error of the WKB action at finite barriers: the common offset of the
#: simulated actions from the all-cumulant WKB value, -0.9% (docs/results.md, item 1).
WKB_ERR = 0.01
#: From this median count of escapes a point on, ``infer`` without a finite-barrier term warns: the
#: GPU end-to-end run (6e5-1.7e7 a point) misses the truth by 2-4 half-widths without it, while the
#: sign dependence of the term (0.003-0.006 in log Z there) is below the statistical error of
#: ~1e4 escapes (docs/inference.md).
BARRIER_ESCAPES = 10**5
#: Below this S/theta the escape time is not an exponential in 1/theta to the WKB error
#: (docs/sweeps.md: the full fits start at S/theta = 4).
S_THETA_MIN = 4.0


def _interval(inf: Inference, fit, name, wkb_err=0.0):
    lo, hi, closed_lo, closed_hi = inf.interval(fit, name)
    v = fit.value(name)
    if name == "theta_scale":
        # a common relative error d of S is exactly c_2 -> c_2 / (1 + d): with a Gaussian prior of
        # width wkb_err its profile adds (1.96 wkb_err)^2 to the squared half-widths of log c_2
        z = math.sqrt(CHI2_95) * wkb_err
        lo, hi = v - math.hypot(v - lo, z), v + math.hypot(hi - v, z)
        v, lo, hi = math.exp(v), math.exp(lo), math.exp(hi)
    out = {"value": v, "lo": lo, "hi": hi}
    if not (closed_lo and closed_hi):
        out["open"] = [e for e, c in (("lo", closed_lo), ("hi", closed_hi)) if not c]
    return out


def _gof(inf: Inference, fit):
    dev = 2.0 * (fit.nll - inf.nll_saturated())
    dof = int(np.sum(inf.n >= 0)) - fit.k
    p = float(stats.chi2.sf(dev, dof)) if dof > 0 else None
    return {"deviance": max(dev, 0.0), "dof": dof, "p_value": p}


def asymmetry(inf: Inference, model: str, x, theta=None):
    """``log(T_-/T_+) = (S_- - S_+)/(c_2 theta)`` of the model at parameters ``x`` for each setup
    (with shot noise) at ``theta`` (default: its points' nominal values): ``{setup: array}``."""
    u, phi = inf._split(model, x)
    out = {}
    for st in inf.setups:
        S = {}
        for s in (1, -1):
            if model == "gaussian":
                S[s] = st.S_gauss
            elif model == "all" and inf.law in SHAPE_GRIDS:
                S[s] = inf.tables[(st, "all", s)](float(phi))
            else:
                S[s] = inf.tables[(st, model, 0)](float(s * phi))
        # the setup's own points (their ratio is rounded in the setup: match by cell, not by value)
        own = {float(inf.theta[i]) for i in range(len(inf.points)) if inf.cells[inf.cell[i]][0] == st}
        th = np.asarray(theta if theta is not None else sorted(own), float)
        out[st] = (S[-1] - S[1]) / (math.exp(u) * th)
    return out


def infer(points, *, prefactor="common", theta_known=False, z_asym_err=0.0, wkb_err=WKB_ERR,
          models=MODELS, estimate="all", cache=None, first_order=False, progress=None, tables=None,
          barrier="none") -> dict:
    """Estimates with 95% profile-likelihood intervals, the model comparison and the goodness of
    fit (the options: :class:`escape.infer.Inference`; ``estimate``: the model whose parameters
    are the estimates; ``wkb_err``: the relative error of the WKB action at the data's barriers,
    a Gaussian prior of a common factor ``1 + d`` of ``S`` that only ``theta_scale`` feels).

    Raises ``ValueError`` where the data cannot identify a parameter (its interval spans the
    whole range)."""
    if estimate not in models:
        raise ValueError(f"the estimate's model {estimate!r} is not among the models {models}")
    inf = Inference(points, prefactor=prefactor, theta_known=theta_known, z_asym_err=z_asym_err,
                    models=models, cache=cache, first_order=first_order, progress=progress, tables=tables,
                    barrier=barrier)
    res = {"law": inf.law, "points": len(inf.points), "escapes": int(inf.n.sum()), "prefactor": prefactor,
           "barrier": barrier,
           "theta_known": bool(theta_known), "z_asym_err": z_asym_err, "wkb_err": wkb_err, "models": {}}
    fits = {}
    for m in models:
        f = fits[m] = inf.fit(m)
        params = {n: _interval(inf, f, n, wkb_err) for n in f.names}
        for name in f.names:
            if "open" in params[name] and len(params[name]["open"]) == 2:
                raise ValueError(f"not identifiable: the {m} model's {name} is not bounded by the data "
                                 f"(the 95% interval spans the whole tabulated range "
                                 f"[{params[name]['lo']:.3g}, {params[name]['hi']:.3g}]): more escapes, "
                                 "a larger noise current or a lower theta")
        if m == "all" and inf.law in SHAPE_GRIDS:
            p = params[shape_name(inf.law)]
            f3 = sorted(law_f3(inf.law, v) for v in (p["lo"], p["hi"]))
            params["F3"] = {"value": law_f3(inf.law, p["value"]), "lo": f3[0], "hi": f3[1]}
        nuis = dict(zip(inf.nu_names, map(float, f.nu), strict=True))
        res["models"][m] = {"params": params, "nll": f.nll, "k": f.k, "nuisance": nuis, **_gof(inf, f)}
        res["models"][m]["aic"] = res["models"][m]["deviance"] + 2 * f.k
    est = dict(res["models"][estimate]["params"])
    thetas = {round(p.theta, 15) for p in inf.points}
    if len(thetas) == 1 and "theta_scale" in est:
        th = inf.points[0].theta
        est["theta"] = {k: (v * th if k in ("value", "lo", "hi") else v)
                        for k, v in est["theta_scale"].items()}
    res["estimates"] = est
    aic = {m: res["models"][m]["aic"] for m in models}
    best = min(aic, key=aic.get)
    # models within 2 of the best AIC are not told apart by the data (Burnham & Anderson's rule)
    tied = [m for m in models if aic[m] - aic[best] < 2.0]
    cmp = {"aic": aic, "delta_aic": {m: a - aic[best] for m, a in aic.items()}, "preferred": best,
           "not_told_apart": tied, "likelihood_ratio": {}}
    if "gaussian" in models:
        for m in models:
            if m != "gaussian":
                lr = 2.0 * (fits["gaussian"].nll - fits[m].nll)
                cmp["likelihood_ratio"][f"{m}_vs_gaussian"] = {
                    "statistic": lr, "dof": 1, "p_value": float(stats.chi2.sf(max(lr, 0.0), 1))}
    if "third" in models and "all" in models:
        cmp["likelihood_ratio"]["all_vs_third"] = {"statistic": 2.0 * (fits["third"].nll - fits["all"].nll),
                                                   "dof": 0, "p_value": None}
    res["model_comparison"] = cmp
    res["goodness_of_fit"] = {"model": estimate, **{k: res["models"][estimate][k]
                                                    for k in ("deviance", "dof", "p_value")}}
    res["systematics"] = _systematics(inf, fits.get(estimate))
    res["_inference"], res["_fits"] = inf, fits
    return res


def _systematics(inf: Inference, fit):
    """What the prefactor and the WKB accuracy do to the estimate (linearised at the fit)."""
    u, phi = inf._split(fit.model, fit.x)
    S_theta = inf.actions(fit.model, phi) / (math.exp(u) * inf.theta)
    low = int(np.sum(S_theta < S_THETA_MIN))
    out = {"S_over_theta": [float(min(S_theta)), float(max(S_theta))],
           "note": "a common relative error d of the WKB action goes into theta_scale (times 1/(1+d)); "
                   "an error e of log(Z+/Z-) shifts the shape as below"}
    if low:
        out["warning"] = (f"{low} point(s) at S/theta < {S_THETA_MIN:g}: there the time outside the "
                          "exponential (relaxation, the run to x_exit: ~25 time units of the cubic, 1.4% "
                          "of T at S/theta = 4) and the theta-dependence of Z bias the fit beyond the WKB "
                          "error (docs/sweeps.md)")
    median = int(np.median(inf.n[inf.shot]))
    if inf.barrier == "none" and median >= BARRIER_ESCAPES:
        out["warning_barrier"] = (
            f"{median:d} escapes a point (median): at this count the "
            "theta-dependence of the prefactor, which differs between the signs, is larger than the "
            "statistical error of the shape; fit it with --barrier per-sign (3+ theta a sign; "
            "docs/inference.md: the GPU end-to-end run misses the truth without it)")
    if fit is None or fit.model == "gaussian":
        return out
    name, phi = fit.names[-1], fit.x[-1]
    lo, hi = inf.shape_domain(fit.model)
    h = 1e-4 * max(1.0, abs(hi - lo))
    a = [np.mean(np.concatenate(list(asymmetry(inf, fit.model, np.r_[fit.x[:-1], v]).values())))
         for v in (max(phi - h, lo), min(phi + h, hi))]
    slope = (a[1] - a[0]) / (min(phi + h, hi) - max(phi - h, lo))
    out[f"d{name}_per_0.01_log_Z_ratio"] = float(0.01 / slope) if slope else None
    return out


def draw(inf: Inference, model: str, x, nu, rng, *, fixed: str = "escapes"):
    """Synthetic points: the inference's points with counts drawn from the model at parameters
    ``x`` and prefactor nuisances ``nu`` (``fixed="escapes"``: each point's escapes kept and the
    observed time ``Gamma(n, T)``; ``"time"``: the time kept and escapes ``Poisson(t/T)``)."""
    T = inf.expected_T(model, x, nu)
    out = []
    for p, Ti in zip(inf.points, T, strict=True):
        if fixed == "escapes":
            out.append(dataclasses.replace(p, total_time=float(rng.gamma(p.escapes, Ti))))
        else:
            out.append(dataclasses.replace(p, escapes=int(rng.poisson(p.total_time / Ti))))
    return out


