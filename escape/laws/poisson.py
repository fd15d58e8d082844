"""The Poisson law: pulses ``+lam`` at ``rate`` (device side: ``kernels/laws/poisson.py``), and its
count scheme's tables: the integer thresholds of the counts 0-3 (``poisson_thresholds``) and, from
``POISSON_PTRS_MIN`` pulses per step, the wide table (``poisson_wide_table``, ``poisson_regime``;
device side ``kernels/poisson_table.py``)."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ._base import NEVER, Law, phi2, uses_ptrs, word_threshold

__all__ = ["Poisson", "poisson_thresholds", "poisson_regime", "poisson_wide_table", "poisson_table_count",
           "POISSON_TABLE_TAIL", "POISSON_TABLE_MAX_MU"]

#: Largest probability per step that a count of the Poisson law's wide table (count regime
#: ``ptrs = 2``, ``poisson_wide_table``) falls beyond either end of the table, where the kernel
#: sums the CDF on in float64 (``kernels.poisson_table.poisson_table_count``): with 64 steps per
#: warp and pair of steps, a warp takes that branch at most about once in 8 10^4 of its iterations.
POISSON_TABLE_TAIL = 1.0e-7

#: Largest Poisson mean per step of the wide table (``ptrs = 2``); beyond it the count scheme keeps
#: the rejection sampler PTRS (``ptrs = 1``). At this mean the table has 1024 entries
#: (``kernels.params.POISSON_TABLE_MAX``; about ``10.4 sqrt(mu)`` counts are needed).
POISSON_TABLE_MAX_MU = 8192.0

#: ``ESCAPE_POISSON_TABLE=0`` turns the wide table off: every count of a mean per step at or above
#: ``POISSON_PTRS_MIN`` from PTRS, as before the table (for A/B benchmarks,
#: ``benchmarks/point_rate.py --compare-table``; read by ``poisson_regime`` at each call, so a
#: process may switch it).
POISSON_TABLE = os.environ.get("ESCAPE_POISSON_TABLE", "1") != "0"

#: Smallest Poisson mean per step of the wide table (2, since 2026-12-24; 10, ``POISSON_PTRS_MIN``,
#: before). Below 10 the table replaces the integer thresholds, whose counts of 4 and more take
#: the float64 inversion loop (``rng.pulse_count``), where that loop costs more than the table's
#: binary search: ``benchmarks/point_rate.py scripts/paper.toml ... --compare-table``, thresholds
#: against the table, particle-steps/s, on one H200 (2026-12-24) 7.59e10 vs 1.26e11 at 2.41 pulses
#: per step and 4.39e10 vs 1.81e11 at 9.64; on the 2-core CPU (lanes kernel) 8.39e7 vs 6.68e7 at
#: 1.73, 5.71e7 vs 8.01e7 at 2.39, 2.70e7 vs 8.29e7 at 3.82 (docs/performance.md). Other draws
#: than the thresholds, the same law (the exact quantile of the step's word). ``ESCAPE_POISSON_TABLE_MIN``
#: moves it (A/B benchmarks); read at each call, as ``POISSON_TABLE``.
POISSON_TABLE_MIN_MU = float(os.environ.get("ESCAPE_POISSON_TABLE_MIN", "2.0"))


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


def poisson_regime(mu: float) -> int:
    """The Poisson law's count-scheme regime (its kernels' ``ptrs``) at ``mu`` pulses per step: 2
    (the wide table, ``poisson_wide_table``) from ``POISSON_TABLE_MIN_MU`` (2) to
    ``POISSON_TABLE_MAX_MU`` while ``POISSON_TABLE`` is on; else 0 (the integer thresholds of
    ``poisson_thresholds``) below ``POISSON_PTRS_MIN`` and 1 (PTRS rejection) from it."""
    if POISSON_TABLE and 0.0 < mu and POISSON_TABLE_MIN_MU <= mu <= POISSON_TABLE_MAX_MU:
        return 2
    return uses_ptrs(mu)


def poisson_wide_table(mu: float) -> tuple[np.ndarray, int, float, float, float, float]:
    """The wide table of the Poisson count at mean ``mu`` per step (``ptrs = 2``): ``(thr, lo,
    F(lo), F(hi), p(lo), p(hi))``, ``hi = lo + len(thr) - 1``.

    ``thr`` (uint32, a power-of-two length ``W <= kernels.params.POISSON_TABLE_MAX``) holds the word
    bounds ``thr_j = word_threshold(F(lo + j))`` of the CDF ``F`` at ``lo, lo + 1, ..., hi``, so a
    word ``uw`` exceeding ``c`` of them (``0 < c < W``) is the count ``lo + c``, the exact
    quantile ``F^{-1}(u)`` of its uniform ``u = (uw + 1/2) 2^-32`` (``kernels.poisson_table``;
    ``c = 0``: the count is ``<= lo``, ``c = W``: ``> hi``, found by summing the CDF on from
    ``F(lo)`` down or ``F(hi)`` up with the pmf's recurrence from ``p(lo)``, ``p(hi)``:
    ``poisson_table_count`` is that inversion on the host).

    ``F`` is SciPy's ``pdtr`` (the regularized incomplete gamma function) and ``p`` its
    ``poisson.pmf``, each rounded once to float64, so within the table the count is SciPy's
    ``poisson.ppf(u, mu)`` exactly; beyond it the float64 sums of the recurrence stand for ``F``
    (rounding of about 1e-16 against ``pdtr``; the device's sums are the same operations, in IEEE
    float64 on CPU and CUDA). The ends: ``F(lo) <= POISSON_TABLE_TAIL`` (or ``lo = 0``) and ``1 -
    F(hi) <= POISSON_TABLE_TAIL``, the spare entries of the power of two shared out on both sides,
    and ``lo`` no lower than the first count whose ``F`` some word's uniform reaches (``F 2^32 >=
    1/2``, so that no threshold is clipped to 0 and breaks ``uw <= thr_j <=> u <= F(lo + j)``).
    """
    from scipy.special import pdtr
    from scipy.stats import poisson

    from ..kernels.params import POISSON_TABLE_MAX

    if not (mu > 0.0 and math.isfinite(mu)):
        raise ValueError(f"the Poisson wide table needs a finite mean > 0, got {mu!r}")
    tail = POISSON_TABLE_TAIL
    a = int(poisson.ppf(tail, mu))  # F(a - 1) < tail
    b = int(poisson.ppf(1.0 - tail, mu))  # 1 - F(b) <= tail
    need = b - a + 2  # lo = a - 1 .. hi = b
    width = 1 << (need - 1).bit_length()
    if width > POISSON_TABLE_MAX:
        raise ValueError(f"the Poisson wide table at mean {mu!r} per step needs {width} entries "
                         f"(at most {POISSON_TABLE_MAX}: POISSON_TABLE_MAX_MU)")
    floor_ = 0  # the first count whose CDF a word's uniform reaches
    if pdtr(0, mu) * 2.0**32 < 0.5:
        floor_ = int(poisson.ppf(2.0**-33, mu))
        while pdtr(floor_, mu) * 2.0**32 < 0.5:
            floor_ += 1
        while floor_ > 0 and pdtr(floor_ - 1, mu) * 2.0**32 >= 0.5:
            floor_ -= 1
    lo = max(a - 1 - (width - need) // 2, floor_, 0)
    ms = np.arange(lo, lo + width)
    F = np.maximum.accumulate(pdtr(ms, mu))  # noqa: N806 - a CDF (guards against pdtr's rounding)
    thr = np.array([word_threshold(float(f)) for f in F], dtype=np.uint32)
    pmf = poisson.pmf([lo, lo + width - 1], mu)
    return thr, int(lo), float(F[0]), float(F[-1]), float(pmf[0]), float(pmf[1])


def poisson_table_count(uw: int, mu: float, table) -> int:
    """The count of word ``uw`` by the wide ``table`` (``poisson_wide_table(mu)``): the host twin of
    ``kernels.poisson_table.poisson_table_count`` (the same comparisons, the same float64 sums)."""
    thr, lo, cdf_lo, cdf_hi, p_lo, p_hi = table
    width = len(thr)
    c = int(np.searchsorted(thr, np.uint32(uw), side="left"))  # thresholds below uw
    if 0 < c < width:
        return lo + c
    u = (float(uw) + 0.5) * 2.0**-32
    if c == 0:
        # u <= F(lo): the largest m with F(m - 1) < u, going down
        m, cdf, p = lo, cdf_lo, p_lo
        while m > 0:
            below = cdf - p
            if u > below:
                break
            cdf = below
            p = p * float(m) / mu
            m -= 1
        return m
    # u > F(hi): the first m with u <= F(m), going up
    m, cdf, p = lo + width - 1, cdf_hi, p_hi
    for _ in range(100000):
        m += 1
        p = p * mu / float(m)
        cdf = cdf + p
        if u <= cdf:
            break
    return m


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

    def regime(self, dt):
        return poisson_regime(self.pulse_rate * dt)

    def count_thresholds(self, dt):
        return poisson_thresholds(self.pulse_rate * dt)
