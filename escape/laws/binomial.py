"""The binomial law: attempts on a regular clock of frequency ``rate``, each a pulse ``+lam`` with
probability ``transmission`` (device side: ``kernels/laws/binomial.py``)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ._base import PulseLaw, word_threshold

__all__ = ["Binomial", "binomial_mode_pmfs", "clock_regime", "bernoulli_cumulants"]


def bernoulli_cumulants(n_max: int) -> list:
    """Polynomials ``c_n(tau)``, ``n = 1..n_max``, of a Bernoulli(tau) variable: ``c_1 = tau``,
    ``c_{n+1} = tau (1 - tau) c_n'``."""
    P = np.polynomial.Polynomial  # noqa: N806
    out = [P([0.0, 1.0])]
    var = P([0.0, 1.0, -1.0])
    for _ in range(n_max - 1):
        out.append(var * out[-1].deriv())
    return out


_BERNOULLI = bernoulli_cumulants(24)


def binomial_mode_pmfs(attempts: float, tau: float) -> tuple[int, float, float]:
    """``(n0, P0, P1)`` for a binomial clock of ``attempts = f dt`` per step: a step holds ``n0``
    or ``n0 + 1`` attempts (``n0 = ceil(f dt) - 1``: with the next attempt ``t`` in ``(0, 1/f]``
    after the step's start, the attempts ``t + j/f < dt``), and ``P0``, ``P1`` are the
    probabilities of the modes ``floor((n + 1) tau)`` of ``Binomial(n, tau)`` for ``n = n0, n0 + 1``,
    where the kernel's inversion (``kernels.laws.binomial.binomial_inversion``) starts."""
    n0 = max(int(math.ceil(attempts)) - 1, 0)

    def mode_pmf(n: int) -> float:
        m0 = min(int(math.floor(float(n + 1) * tau)), n)
        return math.comb(n, m0) * tau**m0 * (1.0 - tau) ** (n - m0)

    return n0, mode_pmf(n0), mode_pmf(n0 + 1)


def clock_regime(rate: float, dt: float) -> int:
    """The binomial law's count-scheme regime (its kernels' ``ptrs``): 0 when the clock's period
    ``1/f`` exceeds the step (with a margin of 1e-9, so that ``floor((dt - tau) f)`` is 0 in
    float64 as well), so that a step holds at most one attempt; 1 otherwise."""
    return int(not (rate <= 0.0 or 1.0 / rate > dt * (1.0 + 1e-9)))


@dataclass(frozen=True)
class Binomial(PulseLaw):
    """Gaussian noise plus attempts on a regular clock of frequency ``rate``, each a pulse
    ``+lam`` with probability ``transmission``.

    Parameters
    ----------
    D, lam : float
        As in :class:`~escape.laws.Poisson`.
    rate : float
        Attempt frequency ``f`` (>= 0).
    transmission : float
        ``tau`` in ``(0, 1)``.

    Notes
    -----
    ``k(u) = log(1 - tau + tau e^u)`` per attempt: ``kappa_n = f lam^n c_n(tau)``, ``c_1 = tau``,
    ``c_2 = tau (1 - tau)``, ``c_3 = tau (1 - tau) (1 - 2 tau)``, ... (``c_{n+1} = tau (1 - tau)
    dc_n/dtau``). ``kappa_3`` changes sign at ``tau = 1/2``.
    """

    transmission: float | None = None

    name: ClassVar[str] = "binomial"
    shape_option: ClassVar[str | None] = "transmission"
    shape_range: ClassVar[str] = "(0, 1)"
    shape_bounds: ClassVar[dict] = {"lo": 0.0, "lo_open": True, "hi": 1.0, "hi_open": True}
    extra_fields: ClassVar[tuple] = ("transmission",)
    no_pulse_trains: ClassVar[str | None] = "its escape time depends on the attempt clock's phase too"

    def __post_init__(self):
        super().__post_init__()
        object.__setattr__(self, "transmission", self.check_shape(self.transmission))

    @property
    def shape(self) -> float:
        """Transmission ``tau``."""
        return self.transmission

    @classmethod
    def raw_shape(cls, shape, rate):
        return {"transmission": shape}

    @classmethod
    def unit_cumulant(cls, n, tau):
        if n > len(_BERNOULLI):
            raise ValueError(f"binomial cumulants are tabulated to n = {len(_BERNOULLI)}, got {n}")
        return float(_BERNOULLI[n - 1](tau))

    @classmethod
    def unit_k2(cls, u, tau):
        u = np.asarray(u, dtype=float)
        out = np.empty_like(u)
        small = np.abs(u) < 1e-3
        us = u[small]
        # Taylor series to u^6 (c_8): the first omitted term is below 1e-24 c_2 relative.
        acc = np.zeros_like(us)
        for n in range(8, 1, -1):
            acc = acc * us + cls.unit_cumulant(n, tau) / math.factorial(n)
        out[small] = acc
        ul = u[~small]
        with np.errstate(over="ignore"):
            # log(1 - tau + tau e^u) = u + log(tau + (1 - tau) e^-u) for u > 0 (no overflow)
            k = np.where(ul > 0, ul + np.log(tau + (1.0 - tau) * np.exp(-np.abs(ul))),
                         np.log1p(tau * np.expm1(-np.abs(ul))))
        out[~small] = (k - tau * ul) / ul**2
        return out

    @classmethod
    def unit_dk(cls, u, tau):
        u = np.asarray(u, dtype=float)
        x = tau * np.expm1(u)
        with np.errstate(over="ignore", invalid="ignore"):
            frac = np.where(np.isinf(x), 1.0, x / (1.0 + x))
        return (1.0 - tau) * frac

    @classmethod
    def unit_d2k(cls, u, tau):
        h = 0.5 * np.asarray(u, dtype=float)
        with np.errstate(over="ignore"):
            den = (1.0 - tau) * np.exp(-h) + tau * np.exp(h)
        return tau * (1.0 - tau) / (den * den)

    @classmethod
    def unit_dk_range(cls, tau):
        return (-tau, 1.0 - tau)

    @classmethod
    def unit_dk_inverse(cls, w, tau):
        w = np.asarray(w, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.log1p(w / tau) - np.log1p(-w / (1.0 - tau))

    def regime(self, dt):
        return clock_regime(self.rate, dt)

    def law_fields(self, dt, sign, fields, *, state=float):
        """The clock's ``period = 1/f``, ``tprob = tau``, the mark ``thr_mark`` (an attempt fires
        when its word exceeds it: probability ``tau``) and, where a step may hold several attempts,
        the modes' probabilities ``bn0, bp0, bp1`` (:func:`binomial_mode_pmfs`)."""
        out = super().law_fields(dt, sign, fields, state=state)
        tau = self.transmission
        out.update(period=1.0 / self.rate if self.rate > 0 else 1.0e300, tprob=tau,
                   thr_mark=word_threshold(1.0 - tau))
        if fields["ptrs"]:
            out["bn0"], out["bp0"], out["bp1"] = binomial_mode_pmfs(self.rate * dt, tau)
        return out
