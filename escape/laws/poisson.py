"""The Poisson law: pulses ``+lam`` at ``rate`` (device side: ``kernels/laws/poisson.py``)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ._base import NEVER, Law, phi2, uses_ptrs, word_threshold

__all__ = ["Poisson", "poisson_thresholds"]


def poisson_thresholds(mu: float) -> tuple[int, int, int, int]:
    """Integer inversion thresholds of the 'count' scheme for ``n ~ Poisson(mu)`` per step.

    The kernel draws one 32-bit word ``uw``; float64 inversion of ``u = (uw + 1/2) 2^-32``
    gives ``n <= j`` exactly when ``u <= F(j)``, i.e. ``uw <= floor(F(j) 2^32 - 1/2)``
    (``word_threshold``), with the CDF ``F`` summed as the device's sequential inversion sums it.
    Returns those bounds for ``j = 0..3`` as unsigned 32-bit values; ``(2^32 - 1,) * 4`` (never
    exceeded) when ``mu = 0`` (no pulse ever) and for ``mu >= POISSON_PTRS_MIN``, where every
    count comes from the rejection sampler and the thresholds are not used.
    """
    if mu <= 0.0 or uses_ptrs(mu):
        return (NEVER,) * 4
    p = cdf = math.exp(-mu)
    out = []
    for j in range(4):
        if j:
            p = p * mu / j
            cdf = cdf + p
        out.append(word_threshold(cdf))
    return tuple(out)


@dataclass(frozen=True)
class Poisson(Law):
    """Gaussian noise of intensity ``D`` plus Poisson pulses of amplitude ``lam`` at ``rate``.

    Parameters
    ----------
    D : float
        Gaussian intensity (>= 0); the Gaussian force is ``sqrt(alpha D) xi``.
    lam : float
        Pulse amplitude ``lambda`` (>= 0; a velocity kick).
    rate : float
        Pulse rate ``Lambda`` (>= 0; pulses per unit time). ``rate > 0`` needs ``lam > 0``.

    Notes
    -----
    ``k(u) = e^u - 1``, ``kappa_n = lam^n Lambda``; so ``theta = alpha D + lam^2 Lambda``,
    ``ratio = lam^2 Lambda / theta``, ``I = lam Lambda`` and, inverted, ``alpha D = (1 - ratio)
    theta``, ``lam = ratio theta / I``, ``Lambda = I^2 / (ratio theta)``.
    """

    name: ClassVar[str] = "poisson"

    @classmethod
    def _law_keys(cls, shape):
        return {}  # the Poisson WKB groups of before the other laws

    @classmethod
    def unit_cumulant(cls, n, shape):
        return 1.0

    @classmethod
    def unit_k2(cls, u, shape):
        return phi2(u)

    @classmethod
    def unit_dk(cls, u, shape):
        return np.expm1(u)

    @classmethod
    def unit_d2k(cls, u, shape):
        return np.exp(u)

    @classmethod
    def unit_dk_range(cls, shape):
        return (-1.0, math.inf)

    @classmethod
    def unit_dk_inverse(cls, w, shape):
        return np.log1p(w)

    def count_thresholds(self, dt):
        return poisson_thresholds(self.pulse_rate * dt)
