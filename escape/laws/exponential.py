"""The exponential law: Poisson pulses at ``rate`` with amplitudes ``Exp(mean lam)``, and its count
kernel's constants (device side: ``kernels/laws/exponential.py``)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ._base import PulseLaw, uses_ptrs
from .poisson import poisson_thresholds

__all__ = ["Exponential", "exponential_constants", "exponential_regime", "exponential_word_bound",
           "gamma2_inversion_pays", "EXPONENTIAL_MIN_WIDTH", "GAMMA2_INVERSION_COST"]


#: the fewest words of an interval whose position is a uniform for an exponential amplitude
#: (``exponential_constants``): 24 bits, a float32 uniform's resolution
EXPONENTIAL_MIN_WIDTH = 2**24

#: the cost of ``kernels.laws.exponential.gamma2_survival_inverse`` relative to the fresh-word path of
#: ``gamma_words`` (a Philox call: about 40-45 against 90 instructions, SASS sm_90 float32)
GAMMA2_INVERSION_COST = 0.5


def gamma2_inversion_pays(mu: float, warp: int = 32) -> bool:
    """Whether the exponential 'count' kernel should invert ``Gamma(2)`` for ``N = 2`` beside a
    partner step with pulses (``kernels.laws.exponential.gamma2_survival_inverse``) rather than draw fresh
    words, at ``mu`` pulses per step. A branch costs a warp when any of its ``warp`` threads
    takes it: per step the inversion is taken with ``a = 1 - (1 - p_i)^warp`` (``p_i = P(N = 2)
    P(N >= 1)``), fresh words then still with ``b`` (``N >= 3`` alone), against ``c`` (either)
    without it; the inversion pays when ``GAMMA2_INVERSION_COST a + b < c``, i.e. below about
    0.59 pulses per step (at 0.18, issue 14's benchmark, ``0.06 < 0.09``; at 1, ``1.42 > 1.00``:
    there nearly every warp holds an ``N >= 3`` as well, so the inversion would add to the
    Philox call instead of replacing it). ``exponential_regime`` then picks the kernel regime
    ``ptrs = 2`` (the inversion compiled in); measured on one H100 (docs/performance.md) the
    inversion gains 5-11% at 0.29-0.58 pulses per step and loses 2% at 0.67, 14-15% at 1-2."""
    if mu <= 0.0:
        return False
    p0 = math.exp(-mu)
    pi = p0 * mu * mu / 2.0 * (1.0 - p0)
    p3 = max(1.0 - p0 * (1.0 + mu + mu * mu / 2.0), 0.0)
    a, b, c = (1.0 - (1.0 - p) ** warp for p in (pi, p3, pi + p3))
    return GAMMA2_INVERSION_COST * a + b < c


def exponential_word_bound(thr0: int, thr1: int, thr2: int) -> int:
    """``ethr`` of ``exponential_constants``: the words up to which the exponential 'count' kernel
    takes a pulse's uniforms from the words' positions in their intervals (``[0, thr0]``,
    ``(thr0, thr1]``, ``(thr1, thr2]`` for ``N = 0, 1, 2``): ``thr2``, lowered to ``thr1`` unless
    the ``N = 2`` and ``N = 0`` intervals hold ``EXPONENTIAL_MIN_WIDTH`` words each, and to
    ``thr0`` unless the ``N = 1`` interval does."""
    if thr1 - thr0 < EXPONENTIAL_MIN_WIDTH:
        return thr0
    return thr2 if min(thr0 + 1, thr2 - thr1) >= EXPONENTIAL_MIN_WIDTH else thr1


def exponential_regime(mu: float, thr: tuple[int, ...]) -> int:
    """The exponential law's count-scheme regime (its kernels' ``ptrs``) at ``mu`` pulses per step
    with the Poisson thresholds ``thr`` (``poisson_thresholds(mu)``): 1 for the rejection sampler
    (``uses_ptrs``); 2 where ``N = 2`` beside a partner step with pulses inverts ``Gamma(2)``
    (``kernels.laws.exponential.gamma2_survival_inverse``): every interval holds a uniform's words
    (``exponential_word_bound`` is ``thr2``) and ``gamma2_inversion_pays(mu)``; 0 otherwise."""
    if uses_ptrs(mu):
        return 1
    return 2 if exponential_word_bound(*thr[:3]) == thr[2] and gamma2_inversion_pays(mu) else 0


def exponential_constants(kick: float, thr0: int, thr1: int, thr2: int,
                          drift: float = 0.0) -> tuple:
    """The exponential law's 'count' constants ``(ek, ec1, ec2, ew0, eh0, ew2h, eo1, eo2, e2w, ethr,
    ethr1)`` for a pulse ``kick``, the Poisson thresholds ``thr0..thr2`` (``poisson_thresholds``)
    and the step's ``drift`` (``kernels.laws.exponential.exponential_jump``).

    The words of ``N = 0, 1, 2`` pulses are ``[0, thr0]``, ``(thr0, thr1]``, ``(thr1, thr2]``, of
    ``W_0, W_1, W_2`` words. A word ``d`` words into the ``N = 1`` interval (``1 <= d <= W_1``)
    stands for the uniform ``u = (2d - 1)/(2 W_1)`` and the shot-noise part of its step ``kick (-ln
    u) - drift = ek log2(2d - 1) + ec1`` with ``ek = -kick ln 2`` and ``ec1 = kick ln(2 W_1) -
    drift``; the kernel forms ``2d - 1 = 2 uw + eo1`` in uint32 with ``eo1 = -(2 thr0 + 1) mod
    2^32`` (exact: ``2 W_1 < 2^32``). ``N = 2`` beside a partner step without pulses: ``-ln(u_2
    u_0)`` with ``u_2 = (2 d_2 - 1)/(2 W_2)`` (``eo2 = -(2 thr1 + 1) mod 2^32``, ``ec2 = kick ln(2
    W_2) - drift``) and the partner's ``u_0 = (up + 1/2)/W_0 = up ew0 + eh0`` (``ew0 = 1/W_0``,
    ``eh0 = ew0/2``). ``N = 2`` beside a partner with pulses: ``Gamma(2)`` by inverting its
    survival function at ``u_2`` (``kernels.laws.exponential.gamma2_survival_inverse``), from
    ``ms = 2 d_2 - 1`` and ``e2w - ms`` with ``e2w = 2 W_2``, ``ew2h = 1/(2 W_2)``. ``ec1``, ``ec2``
    are ``-drift`` (``ew2h`` 0) for an empty interval. ``ethr``
    (``exponential_word_bound``): the words up to which the kernel takes a pulse's uniforms from
    those positions (``N = 1`` from its own word, ``N = 2`` beside a partner step without pulses
    from the two words); above ``ethr`` the amplitudes come from fresh words; ``ethr1 = min(thr1,
    ethr)``. (``N = 2`` beside a partner with pulses inverts ``Gamma(2)`` in the kernel regime
    ``ptrs = 2``, which ``exponential_regime`` picks.)"""
    w0, w1, w2 = thr0 + 1, thr1 - thr0, thr2 - thr1
    ethr = exponential_word_bound(thr0, thr1, thr2)
    mod = 1 << 32
    ec1, ec2 = ((kick * math.log(2.0 * w) if w > 0 else 0.0) - drift for w in (w1, w2))
    return (-kick * math.log(2.0), ec1, ec2, 1.0 / w0, 0.5 / w0, 0.5 / w2 if w2 > 0 else 0.0,
            -(2 * thr0 + 1) % mod, -(2 * thr1 + 1) % mod, (2 * w2) % mod, ethr, min(thr1, ethr))



@dataclass(frozen=True)
class Exponential(PulseLaw):
    """Gaussian noise plus Poisson pulses at ``rate`` whose amplitudes are exponentially
    distributed with mean ``lam``.

    Notes
    -----
    ``k(u) = 1/(1 - u) - 1`` for ``u < 1`` (a pole at ``lam p = 1``): ``kappa_n = n! lam^n rate``.
    """

    name: ClassVar[str] = "exponential"
    #: exponential amplitudes exceed ``50 lam`` with probability ``e^-50``
    amplitude_bound: ClassVar[float] = 50.0
    no_pulse_trains: ClassVar[str | None] = "its pulse term integrates over every pulse size"

    @classmethod
    def unit_cumulant(cls, n, shape):
        return float(math.factorial(n))

    @staticmethod
    def _below_pole(u):
        u = np.asarray(u, dtype=float)
        return u, np.where(u < 1.0, 1.0 - u, np.nan)

    @classmethod
    def unit_k2(cls, u, shape):
        u, a = cls._below_pole(u)
        return 1.0 / a

    @classmethod
    def unit_dk(cls, u, shape):
        u, a = cls._below_pole(u)
        return u * (2.0 - u) / (a * a)

    @classmethod
    def unit_d2k(cls, u, shape):
        u, a = cls._below_pole(u)
        return 2.0 / a**3

    @classmethod
    def unit_dk_range(cls, shape):
        return (-1.0, math.inf)

    @classmethod
    def unit_dk_inverse(cls, w, shape):
        return 1.0 - 1.0 / np.sqrt(1.0 + np.asarray(w, dtype=float))

    @classmethod
    def unit_pole(cls, shape):
        return 1.0

    def count_thresholds(self, dt):
        return poisson_thresholds(self.pulse_rate * dt)

    def regime(self, dt):
        mu = self.pulse_rate * dt
        return exponential_regime(mu, poisson_thresholds(mu))

    def law_fields(self, dt, sign, fields, *, state=float):
        """The count kernel's constants of :func:`exponential_constants` (from the drift rounded to
        the state's type, as the kernel holds it)."""
        out = super().law_fields(dt, sign, fields, state=state)
        names = ("ek", "ec1", "ec2", "ew0", "eh0", "ew2h", "eo1", "eo2", "e2w", "ethr", "ethr1")
        out.update(zip(names, exponential_constants(sign * self.lam, fields["thr0"], fields["thr1"],
                                                    fields["thr2"], float(state(fields["drift"]))),
                       strict=True))
        return out
