"""Stationary cumulants of the linear oscillator under Gaussian plus shot noise (Campbell's theorem).

``x'' + alpha x' + w^2 x = sqrt(alpha D) xi + s (zeta - I)``: the stationary cumulants are
``kappa_n = s^n Lambda lam^n int_0^inf h(t)^n dt`` (``h``: the impulse response of ``x`` or of
``y = x'``; the Gaussian part adds ``alpha D int h^2`` to ``n = 2``). ``closed_forms`` gives
them in closed form (derived with sympy in ``tests/test_integrator.py``); ``pooled_cumulants``
and ``cumulants_with_errors`` estimate them from per-particle averages of power sums (the
columns of ``escape.moments.stationary_moments``), with jackknife errors over groups of
particles. Used by the integrator tests and ``benchmarks/dt_study.py``.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["closed_forms", "pooled_cumulants", "cumulants_with_errors"]


def closed_forms(w2: float, alpha: float, D: float, lam: float, rate: float, sign: int) -> dict:  # noqa: N803
    """Exact stationary cumulants of the linear oscillator.

    Parameters
    ----------
    w2 : float
        ``w^2``, the spring constant (> 0).
    alpha, D : float
        Damping and Gaussian intensity (``alpha D`` enters).
    lam, rate : float
        Pulse amplitude and rate (``Lambda``).
    sign : {+1, -1}
        Sign ``s`` of the shot noise.

    Returns
    -------
    dict
        ``mean_x, var_x, k3_x, k4_x, var_y, k3_y, k4_y, cov_xy``.
    """
    a = alpha
    theta = a * D + lam**2 * rate
    return {
        "mean_x": 0.0,
        "var_x": theta / (2 * a * w2),
        "k3_x": sign * lam**3 * rate * 2 / (3 * w2 * (w2 + 2 * a * a)),
        "k4_x": 3 * lam**4 * rate / (4 * a * w2 * (3 * a * a + 4 * w2)),
        "var_y": theta / (2 * a),
        "k3_y": sign * lam**3 * rate * 2 * a / (3 * (w2 + 2 * a * a)),
        "k4_y": 3 * lam**4 * rate * (a * a + w2) / (4 * a * (3 * a * a + 4 * w2)),
        "cov_xy": 0.0,
    }


def pooled_cumulants(m: np.ndarray) -> dict:
    """Pooled cumulants from per-particle averages of power sums.

    ``m`` has shape ``(particles, 9)``: the averages of ``x, x^2, x^3, x^4, y, y^2, y^3, y^4,
    x y`` (the columns of ``stationary_moments``).
    """
    mx = m[:, 0:4].mean(axis=0)
    my = m[:, 4:8].mean(axis=0)
    mxy = m[:, 8].mean()

    def k(mo):
        m1, m2, m3, m4 = mo
        k2 = m2 - m1**2
        k3 = m3 - 3 * m1 * m2 + 2 * m1**3
        k4 = m4 - 4 * m3 * m1 - 3 * m2**2 + 12 * m2 * m1**2 - 6 * m1**4
        return m1, k2, k3, k4

    x1, x2, x3, x4 = k(mx)
    y1, y2, y3, y4 = k(my)
    return {"mean_x": x1, "var_x": x2, "k3_x": x3, "k4_x": x4, "mean_y": y1, "var_y": y2,
            "k3_y": y3, "k4_y": y4, "cov_xy": mxy - x1 * y1}


def cumulants_with_errors(m: np.ndarray, groups: int = 64) -> tuple[dict, dict]:
    """Cumulants and their jackknife standard errors over ``groups`` groups of particles."""
    full = pooled_cumulants(m)
    g = np.arange(len(m)) % groups
    loo = [pooled_cumulants(m[g != i]) for i in range(groups)]
    se = {}
    for key in full:
        v = np.array([d[key] for d in loo])
        se[key] = math.sqrt((groups - 1) / groups * ((v - v.mean()) ** 2).sum())
    return full, se
