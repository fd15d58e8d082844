"""Theory of a junction's switching in SI units: escape rates at fixed bias (WKB action with the
Mel'nikov-Meshkov turnover prefactor) and the switching-current histogram of a bias ramp through
the Fulton-Dunkleberger relation.

The rate at bias ``s`` and noise sign ``+-`` is ``Gamma = omega_p0 / T``, ``T = Z exp(S/theta)``:

- ``S`` the WKB action of the mapped problem (:func:`escape.wkb.action`; Gaussian noise alone:
  ``S = 2 alpha DeltaU`` exactly, no solver);
- ``Z`` the *stated prefactor*: Mel'nikov-Meshkov's turnover prefactor
  (:func:`escape.rates.turnover_prefactor`) of Gaussian noise with the same second cumulant
  ``theta``, i.e. at the effective temperature ``kT_eff = theta / (2 alpha)``. For Gaussian noise
  it is the leading term in ``kT/DeltaU`` at any damping; with shot noise the true prefactor
  differs (the simulation's fit measures it), while the exponent is exact to leading order.

Fulton-Dunkleberger: a bias ramped at ``dI/dt`` switches at ``I`` with density ``P(I) =
Gamma(I)/I' exp(-int_0^I Gamma dI' / I')``; :func:`switching_histogram` returns its mean and
width from the cumulative hazard on a fine grid.
"""

from __future__ import annotations

import math

import numpy as np

from .junction import Junction
from .rates import turnover_prefactor
from .switching import piece_hazard

__all__ = ["PREFACTOR", "prefactor", "rate", "rates", "switching_histogram", "fulton_dunkleberger"]

#: How the output names the prefactor.
PREFACTOR = ("Mel'nikov-Meshkov turnover prefactor of Gaussian noise with the same second cumulant "
             "(kT_eff = theta / 2 alpha)")


def prefactor(problem) -> float:
    """``Z`` (model time) of ``T = Z exp(S/theta)``: the turnover prefactor at ``kT_eff = theta /
    (2 alpha)``."""
    return turnover_prefactor(problem.potential, problem.alpha, problem.theta / (2.0 * problem.alpha))


def _action(problem, cumulants="all", method="auto") -> tuple[float, str]:
    """``(S, note)``: exact ``2 alpha DeltaU`` without shot noise, else the WKB action."""
    if problem.rate == 0.0:
        return 2.0 * problem.alpha * problem.delta_U, "Gaussian: S = 2 alpha DeltaU"
    from . import wkb

    res = wkb.action(wkb.WKBParams.from_problem(problem), cumulants=cumulants, method=method)
    if not res.exists:
        return math.nan, f"WKB: {res.message} (status {res.status})"
    return float(res.S), f"WKB ({res.method})"


def rate(junction: Junction, *, sign: int | None = None, cumulants="all", method="auto") -> dict:
    """The escape rate (s^-1) of ``junction`` at its bias, for ``sign`` (default its own).

    Returns
    -------
    dict
        ``rate`` (s^-1), ``S_over_theta``, ``S_over_gauss`` (``S / (2 alpha DeltaU)``), ``Z``
        (model time), ``theta``, ``note`` (how ``S`` was found).
    """
    j = junction if sign is None else junction.replace(sign=sign)
    p = j.problem()
    S, note = _action(p, cumulants, method)  # noqa: N806
    z = prefactor(p)
    return {"rate": j.to_rate(1.0 / (z * math.exp(S / p.theta))) if math.isfinite(S) else math.nan,
            "S_over_theta": S / p.theta, "S_over_gauss": S / (2.0 * p.alpha * p.delta_U), "Z": z,
            "theta": p.theta, "note": note}


def rates(junction: Junction, biases, *, signs=(1, -1), cumulants="all", method="auto") -> dict:
    """Escape rates (s^-1) at a list of biases ``s = I_b/Ic`` for each noise sign.

    Returns ``{"bias": array, "rate_plus": array, "rate_minus": array}`` (keys for the signs
    asked for; without a noise source both signs are the same problem, solved once).
    """
    b = np.asarray(biases, dtype=float).ravel()
    out = {"bias": b}
    cache = {}
    for sg in signs:
        key = "rate_plus" if sg > 0 else "rate_minus"
        vals = []
        for s in b:
            k = (float(s), sg if junction.noise_current > 0 else 0)
            if k not in cache:
                cache[k] = rate(junction.replace(bias=float(s)), sign=sg, cumulants=cumulants,
                                method=method)["rate"]
            vals.append(cache[k])
        out[key] = np.array(vals)
    return out


def fulton_dunkleberger(bias, log_rate, ramp_per_s: float) -> dict:
    """Switching statistics of a ramp ``ds/dt = ramp_per_s`` (s^-1: the ramp over ``Ic``).

    Parameters
    ----------
    bias : increasing array
        A fine grid of ``s``, from where the hazard is negligible to where survival is ~0.
    log_rate : array
        ``log Gamma(s)`` (``Gamma`` in s^-1) on it (a log: rates of ~1e-300 stay exact).

    Returns
    -------
    dict
        ``mean``, ``std`` (units of ``Ic``), ``survival_end`` (the survival at the grid's end),
        ``hazard_start`` (the cumulative hazard of the grid's first cell), and the arrays
        ``bias``, ``density`` (``P(s)``, per unit ``s``), ``survival``.
    """
    from scipy.integrate import trapezoid

    s = np.asarray(bias, dtype=float)
    lg = np.asarray(log_rate, dtype=float) - math.log(ramp_per_s)
    g = np.exp(lg)
    # cumulative hazard: each cell's integral with log Gamma linear across it (exact;
    # escape.switching.piece_hazard, the formula's one definition)
    ds = np.diff(s)
    cell = piece_hazard(lg[:-1], np.diff(lg) / ds, ds)
    h = np.concatenate([[0.0], np.cumsum(cell)])
    w = np.exp(-h)
    # moments of the density P = Gamma/I' W (smooth and peaked: the trapezoids are accurate to
    # (ds/width)^2), normalised by its integral 1 - W_end
    p = g * w
    norm = trapezoid(p, s)
    mean = trapezoid(s * p, s) / norm
    var = trapezoid((s - mean) ** 2 * p, s) / norm
    return {"mean": mean, "std": math.sqrt(var), "survival_end": float(w[-1]),
            "hazard_start": float(cell[0]) if cell.size else 0.0, "bias": s, "density": g * w, "survival": w}


def _barrier(s):
    """The washboard's barrier ``2 [sqrt(1 - s^2) - s arccos s]`` (units of ``E_J``), vectorised
    (the formula of :class:`escape.potential.Washboard`, checked against it in the tests)."""
    s = np.asarray(s, dtype=float)
    return 2.0 * (np.sqrt(1.0 - s * s) - s * np.arccos(s))


class _Theory:
    """``log Gamma(s)`` (s^-1) of a junction on grids of ``s``: the prefactor on a coarse grid
    (interpolated in ``log``), the exponent ``2 alpha DeltaU(s)/theta`` (``theta`` does not
    depend on the bias) times ``S/(2 alpha DeltaU)`` (1 for Gaussian noise)."""

    def __init__(self, junction: Junction, lo: float, hi: float, n: int = 60):
        self.j = junction
        p = junction.problem()
        self.c = 2.0 * p.alpha / p.theta
        self.s = np.linspace(lo, hi, n) if hi - lo < 0.2 else 1.0 - np.geomspace(1.0 - lo, 1.0 - hi, n)
        self.log_w = np.array([math.log(junction.to_rate(1.0 / prefactor(junction.replace(bias=float(b))
                                                                               .problem()))) for b in self.s])

    def log_rate(self, s, ratio=1.0):
        s = np.asarray(s, dtype=float)
        return np.interp(s, self.s, self.log_w) - self.c * _barrier(s) * ratio


def _window(bias, log_rate, ramp_per_s, lo=1e-7, hi=40.0):
    """The interval of ``s`` where the cumulative hazard goes from ``lo`` to ``hi``."""
    fd = fulton_dunkleberger(bias, log_rate, ramp_per_s)
    h = -np.log(np.maximum(fd["survival"], 1e-300))
    i0 = max(0, int(np.searchsorted(h, lo)) - 1)
    i1 = min(len(bias) - 1, int(np.searchsorted(h, hi)) + 1)
    return float(bias[i0]), float(bias[i1]), float(h[-1])


#: Bias grid of the window search: ``1 - s`` from 0.999 down to 1e-6, log-spaced.
_S_MAX = 1.0 - 1e-6


def switching_histogram(junction: Junction, ramp: float, *, signs=(1, -1), nodes: int = 3,
                        cumulants="all", method="auto", points: int = 2001) -> dict:
    """Mean and width of the switching-current histogram of a ramp ``dI/dt = ramp`` (A/s).

    The window is found with the Gaussian-equivalent rate; with a noise source the WKB action is
    solved at ``nodes`` Chebyshev points of the window and ``S / (2 alpha DeltaU)`` interpolated
    between them (a smooth function of ``s``: it varies by a few per cent across a histogram).

    Returns
    -------
    dict
        Per sign (``"plus"``, ``"minus"``): ``mean_A``, ``std_A``, ``mean_bias``, ``std_bias``,
        ``delta_U_over_kT_eff`` at the mean; and ``ramp_A_per_s``, ``window`` (``s``).

    Raises
    ------
    ValueError
        ``ramp <= 0``, or a ramp so fast that the junction reaches ``Ic`` before the theory's
        rates switch it.
    """
    ramp = float(ramp)
    if not (math.isfinite(ramp) and ramp > 0):
        raise ValueError(f"ramp must be finite and > 0 (A/s), got {ramp!r}")
    rs = ramp / junction.Ic
    coarse = _Theory(junction, 0.001, _S_MAX, 80)
    grid = 1.0 - np.geomspace(0.999, 1.0 - _S_MAX, 2000)
    s0, s1, h_end = _window(grid, coarse.log_rate(grid), rs)
    if h_end < 5.0:
        raise ValueError(f"the ramp ({ramp:g} A/s) reaches Ic before the junction switches (hazard "
                         f"{h_end:.2g} at s = {_S_MAX}): the theory's rates cannot switch it; ramp slower")
    pad = 0.25 * (s1 - s0)
    s0, s1 = max(0.001, s0 - pad), min(_S_MAX, s1 + pad)
    theory = _Theory(junction, s0, s1, 40)
    fine = np.linspace(s0, s1, points)
    shot = junction.noise_current > 0
    out = {"ramp_A_per_s": ramp, "window": [s0, s1]}
    if shot:
        x = 0.5 * (s0 + s1) + 0.5 * (s1 - s0) * np.cos(np.pi * (np.arange(nodes) + 0.5) / nodes)
    for sg in signs:
        ratio = 1.0
        if shot:
            r = np.array([rate(junction.replace(bias=float(b)), sign=sg, cumulants=cumulants,
                               method=method)["S_over_gauss"] for b in x])
            if not np.all(np.isfinite(r)):
                out["plus" if sg > 0 else "minus"] = None
                continue
            ratio = np.polynomial.Chebyshev.fit(x, r, nodes - 1, domain=[s0, s1])(fine)
        fd = fulton_dunkleberger(fine, theory.log_rate(fine, ratio), rs)
        m = float(fd["mean"])
        r_m = float(np.interp(m, fine, np.broadcast_to(ratio, fine.shape)))
        out["plus" if sg > 0 else "minus"] = {
            "mean_A": m * junction.Ic, "std_A": fd["std"] * junction.Ic, "mean_bias": m,
            "std_bias": fd["std"], "delta_U_over_kT_eff": theory.c * float(_barrier(m)) * r_m,
            "survival_end": fd["survival_end"], "hazard_start": fd["hazard_start"]}
        if not shot:
            out["minus"] = out["plus"]
            break
    return out
