"""Stationary cumulants of the linear oscillator under Gaussian plus shot noise (Campbell's theorem).

``x'' + alpha x' + w^2 x = sqrt(alpha D) xi + s (zeta - I)``: the stationary cumulants are
``K_n = s^n kappa_n int_0^inf h(t)^n dt`` (``h``: the impulse response of ``x`` or of ``y =
x'``; ``kappa_n``: the n-th cumulant of the shot noise ``zeta`` per unit time, ``lam^n Lambda``
for Poisson pulses; the Gaussian part adds ``alpha D int h^2`` to ``n = 2``). This holds for
any compound Poisson law (marks independent of the times: bipoisson, exponential amplitudes).
For the binomial law's regular clock with a uniform random phase, the phase average of the
clock's Riemann sums is exactly ``f int h^n``, so ``K_n`` has the same form with ``kappa_n = f
lam^n c_n(tau)``, plus the phase's own spread (the mean of ``y`` given the phase is a sawtooth of
amplitude ``tau lam``): corrections of relative order ``alpha tau / (f c_2)`` for ``y`` and far
smaller for ``x`` (tests/kernels/test_law_kernels.py). ``closed_forms_kappa`` gives the ``K_n`` for
given ``kappa_n`` in closed form, ``closed_forms`` for the Poisson law (derived with sympy in
``tests/kernels/test_integrator.py``); ``pooled_cumulants``
and ``cumulants_with_errors`` estimate them from per-particle averages of power sums (the
columns of ``escape.moments.stationary_moments``), with jackknife errors over groups of
particles. Used by the integrator tests and ``benchmarks/dt_study.py``.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["closed_forms", "closed_forms_kappa", "clock_cumulants", "pooled_cumulants",
           "cumulants_with_errors"]


def closed_forms_kappa(w2: float, alpha: float, D: float, kappa: tuple[float, float, float],  # noqa: N803
                       sign: int) -> dict:
    """Exact stationary cumulants of the linear oscillator for shot noise of cumulants ``kappa``.

    Parameters
    ----------
    w2 : float
        ``w^2``, the spring constant (> 0).
    alpha, D : float
        Damping and Gaussian intensity (``alpha D`` enters).
    kappa : (float, float, float)
        ``kappa_2, kappa_3, kappa_4``: the shot noise's cumulants per unit time (of ``zeta``,
        before the sign; units amplitude^n / time).
    sign : {+1, -1}
        Sign ``s`` of the shot noise.

    Returns
    -------
    dict
        ``mean_x, var_x, k3_x, k4_x, var_y, k3_y, k4_y, cov_xy``.
    """
    a = alpha
    k2, k3, k4 = kappa
    theta = a * D + k2
    return {
        "mean_x": 0.0,
        "var_x": theta / (2 * a * w2),
        "k3_x": sign * k3 * 2 / (3 * w2 * (w2 + 2 * a * a)),
        "k4_x": 3 * k4 / (4 * a * w2 * (3 * a * a + 4 * w2)),
        "var_y": theta / (2 * a),
        "k3_y": sign * k3 * 2 * a / (3 * (w2 + 2 * a * a)),
        "k4_y": 3 * k4 * (a * a + w2) / (4 * a * (3 * a * a + 4 * w2)),
        "cov_xy": 0.0,
    }


def closed_forms(w2: float, alpha: float, D: float, lam: float, rate: float, sign: int) -> dict:  # noqa: N803
    """``closed_forms_kappa`` for Poisson pulses of amplitude ``lam`` at ``rate`` (``kappa_n =
    lam^n rate``)."""
    from .laws import Poisson

    pulses = Poisson(lam=lam, rate=rate)
    return closed_forms_kappa(w2, alpha, D, tuple(pulses.kappa(n) for n in (2, 3, 4)), sign)


def clock_cumulants(w2: float, alpha: float, D: float, lam: float, f: float, tau: float, sign: int,  # noqa: N803
                    n_phase: int = 4000) -> dict:
    """Exact stationary cumulants of the linear oscillator driven by the binomial law's clock.

    Attempts at ``t_j = (j + phi)/f`` (``phi`` uniform: the random phase), each a pulse ``s lam``
    with probability ``tau``, the mean ``I = f tau lam`` removed. Given the time ``u`` since the
    last attempt, the response is a sum of independent Bernoulli-marked terms, whose cumulants
    are ``K_1(u) = s tau lam S_1(u) - s I int h``, ``K_2(u) = lam^2 c_2 S_2(u) + alpha D int h^2``,
    ``K_n(u) = s^n lam^n c_n S_n(u)`` with ``S_n(u) = sum_j h(u + j/f)^n`` and ``c_n`` the Bernoulli
    cumulants; the stationary law is their mixture over ``u`` uniform in ``[0, 1/f)`` (midpoint
    rule on ``n_phase`` points). The phase average of ``S_n`` is ``f int h^n`` exactly, so the
    result is ``closed_forms_kappa`` with ``kappa_n = f lam^n c_n`` plus the spread over the phase.

    Parameters as ``closed_forms_kappa``; ``lam`` the pulse amplitude, ``f`` the attempt
    frequency, ``tau`` the probability of a pulse. Returns the same keys (``cov_xy``: 0, not
    computed).
    """
    a = alpha
    q = np.sqrt(complex(a * a / 4 - w2))
    r1, r2 = -a / 2 + q, -a / 2 - q
    period = 1.0 / f
    t_max = 60.0 / (a / 2)  # e^-60 of the response left
    j = np.arange(int(t_max * f) + 2)
    u = (np.arange(n_phase) + 0.5) / n_phase * period
    t = u[:, None] + j[None, :] * period
    e1, e2 = np.exp(r1 * t), np.exp(r2 * t)
    hx = ((e1 - e2) / (r1 - r2)).real
    hy = ((r1 * e1 - r2 * e2) / (r1 - r2)).real
    from .laws import Binomial

    c = tuple(Binomial.unit_cumulant(n, tau) for n in (1, 2, 3, 4))  # the Bernoulli cumulants c_n(tau)
    out = {}
    for name, h, int_h, int_h2 in (("x", hx, 1.0 / w2, 1.0 / (2 * a * w2)), ("y", hy, 0.0, 1.0 / (2 * a))):
        k1 = sign * (c[0] * lam * h.sum(axis=1) - f * c[0] * lam * int_h)
        k2 = lam**2 * c[1] * (h**2).sum(axis=1) + a * D * int_h2
        k3 = sign * lam**3 * c[2] * (h**3).sum(axis=1)
        k4 = lam**4 * c[3] * (h**4).sum(axis=1)
        m1 = k1.mean()
        m2 = (k2 + k1**2).mean()
        m3 = (k3 + 3 * k2 * k1 + k1**3).mean()
        m4 = (k4 + 4 * k3 * k1 + 3 * k2**2 + 6 * k2 * k1**2 + k1**4).mean()
        out[f"mean_{name}"] = m1
        out[f"var_{name}"] = m2 - m1**2
        out[f"k3_{name}"] = m3 - 3 * m1 * m2 + 2 * m1**3
        out[f"k4_{name}"] = m4 - 4 * m3 * m1 - 3 * m2**2 + 12 * m2 * m1**2 - 6 * m1**4
    out.pop("mean_y")
    out["cov_xy"] = 0.0
    return out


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
