"""The bipoisson law: pulses ``+lam`` at ``rate`` and ``-lam`` at ``rate_back`` (both Poisson), and
its count kernel's tables of the net count (device side: ``kernels/laws/bipoisson.py``)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .._checks import check_number
from ._base import NEVER, PulseLaw, phi2, uses_ptrs, word_threshold

__all__ = ["BiPoisson", "skellam_pmf", "skellam_table", "skellam_wide_table", "bipoisson_regime",
           "SKELLAM_WIDE_TAIL"]


def skellam_pmf(m: int, mf: float, mb: float, emt: float) -> float:
    """``P(n_f - n_b = m)`` for Poisson counts of means ``mf, mb`` (``emt = exp(-mf) exp(-mb)``):
    the host twin of ``kernels.laws.bipoisson.skellam_pmf`` (the same series, the same order)."""
    a, b, am = (mf, mb, m) if m >= 0 else (mb, mf, -m)
    t = emt
    for i in range(am):
        t = t * a / float(i + 1)
    s = t
    ab = a * b
    j = 1
    while j < 1000 and t > 1.0e-17 * s:
        t = t * ab / (float(j) * float(j + am))
        s = s + t
        j += 1
    return s


def skellam_table(mf: float, mb: float) -> tuple[tuple[int, ...], float]:
    """Integer thresholds of the bipoisson 'count' scheme's net count ``m = n_f - n_b`` and the
    CDF at the table's end.

    The net counts in the order 0, +1, -1, ..., +6, -6 (``SKELLAM_TABLE`` of them,
    ``kernels.laws.bipoisson.skellam_value``): a word ``uw`` gives position ``i`` when ``thr_{i-1} <
    uw <= thr_i`` (as ``poisson_thresholds``), and the device sums the CDF on from the returned
    ``cdf`` past the last.
    """
    from ..kernels.params import SKELLAM_TABLE

    emt = math.exp(-mf) * math.exp(-mb)
    cdf = 0.0
    thr = []
    for i in range(SKELLAM_TABLE):
        m = 0 if i == 0 else ((i + 1) // 2 if i % 2 else -((i + 1) // 2))
        cdf = cdf + skellam_pmf(m, mf, mb, emt)
        thr.append(word_threshold(cdf))
    return tuple(thr), cdf


#: Largest probability per step that the net count of a bipoisson 'count' step falls outside
#: the 13-entry table around 0 (``skellam_table``) before the kernel switches to the wide table
#: around the mean (``bipoisson_regime``): beyond it the float64 series of the table's tail would
#: run in a noticeable fraction of the warps (docs/laws.md, "Speed of the laws in these runs").
SKELLAM_WIDE_TAIL = 1.0e-5


def bipoisson_regime(mf: float, mb: float) -> int:
    """The bipoisson law's count-scheme regime (its kernels' ``ptrs``) for means ``mf, mb`` per
    step: 1 (both counts by their own draws) from ``POISSON_PTRS_MIN`` pulses per step, else 0
    (the 13-entry table around 0) while it leaves at most ``SKELLAM_WIDE_TAIL`` outside, else 2
    (the wide table around the mean, ``skellam_wide_table``)."""
    if uses_ptrs(mf + mb):
        return 1
    return 0 if 1.0 - skellam_table(mf, mb)[1] <= SKELLAM_WIDE_TAIL else 2


def skellam_wide_table(mf: float, mb: float) -> tuple[tuple[int, ...], int, float, float]:
    """The bipoisson wide table: ``(thresholds, lo, F(lo), F(lo + SKELLAM_WIDE - 1))``.

    ``F`` is the net count's CDF; the thresholds are the word bounds ``floor(F(m) 2^32 - 1/2)``
    for ``m = lo, ..., lo + SKELLAM_WIDE - 1``, so that a word ``uw`` exceeding ``n`` of them
    (``0 < n < SKELLAM_WIDE``) is the net count ``lo + n``, the natural-order inversion of its
    uniform (``kernels.laws.bipoisson.skellam_wide``; ``n = 0``: ``m <= lo``, found by the series). ``lo`` is
    ``round(mf - mb) - 17``, or above it the first ``m`` whose ``F(m)`` some word's uniform
    reaches (``F(m) 2^32 >= 1/2``), so that no threshold stands for a CDF no word lies below.
    ``F(lo)`` sums the series of ``skellam_pmf`` from far below (terms below 1e-30 of the first
    are dropped)."""
    from ..kernels.params import SKELLAM_WIDE

    emt = math.exp(-mf) * math.exp(-mb)
    m0 = int(round(mf - mb)) - 17
    # the left tail at m0, summed upwards from where its terms vanish
    left, m = [], m0
    while True:
        t = skellam_pmf(m, mf, mb, emt)
        left.append(t)
        if t < 1.0e-300 or (len(left) > 1 and t < 1.0e-30 * left[0]):
            break
        m -= 1
    cdf = math.fsum(reversed(left))
    lo = m0
    while cdf * 2.0**32 < 0.5:
        lo += 1
        cdf = cdf + skellam_pmf(lo, mf, mb, emt)
    F = [cdf]  # noqa: N806
    for j in range(1, SKELLAM_WIDE):
        cdf = cdf + skellam_pmf(lo + j, mf, mb, emt)
        F.append(cdf)
    return tuple(word_threshold(f) for f in F), lo, F[0], F[-1]


@dataclass(frozen=True)
class BiPoisson(PulseLaw):
    """Gaussian noise plus pulses ``+lam`` at ``rate`` and ``-lam`` at ``rate_back`` (both Poisson).

    Parameters
    ----------
    D, lam : float
        As in :class:`~escape.laws.Poisson`.
    rate, rate_back : float
        The forward rate ``L_f`` (>= 0) and the backward rate ``L_b = q L_f``, with the back ratio
        ``q`` in ``[0, 1)`` (the mean current ``I = lam (L_f - L_b)`` is positive).

    Notes
    -----
    ``k(u) = e^u - 1 + q (e^-u - 1)`` per unit of ``L_f``: ``kappa_n = lam^n (L_f + (-1)^n L_b)``.
    """

    rate_back: float = 0.0

    name: ClassVar[str] = "bipoisson"
    shape_option: ClassVar[str | None] = "back_ratio"
    shape_range: ClassVar[str] = "[0, 1)"
    shape_bounds: ClassVar[dict] = {"lo": 0.0, "hi": 1.0, "hi_open": True}
    extra_fields: ClassVar[tuple] = ("rate_back",)
    raw_shape_field: ClassVar[str | None] = "rate_back"

    def __post_init__(self):
        super().__post_init__()
        object.__setattr__(self, "rate_back", check_number("rate_back", self.rate_back, lo=0.0))
        if self.rate_back > 0.0 and not self.rate_back < self.rate:
            raise ValueError(f"rate_back must be < rate (back ratio rate_back/rate < 1, a positive "
                             f"current), got rate_back = {self.rate_back!r}, rate = {self.rate!r}")

    @property
    def shape(self) -> float:
        """Back ratio ``q = L_b / L_f``."""
        return self.rate_back / self.rate if self.rate > 0.0 else 0.0

    @property
    def pulse_rate(self) -> float:
        return self.rate + self.rate_back

    @classmethod
    def raw_shape(cls, shape, rate):
        return {"rate_back": shape * rate}

    @classmethod
    def unit_cumulant(cls, n, q):
        return 1.0 + (-1.0) ** n * q

    @classmethod
    def unit_k2(cls, u, q):
        return phi2(u) + q * phi2(-np.asarray(u, dtype=float))

    @classmethod
    def unit_dk(cls, u, q):
        return np.expm1(u) - q * np.expm1(-np.asarray(u, dtype=float))

    @classmethod
    def unit_d2k(cls, u, q):
        return np.exp(u) + q * np.exp(-np.asarray(u, dtype=float))

    @classmethod
    def unit_dk_range(cls, q):
        return (-1.0, math.inf) if q == 0.0 else (-math.inf, math.inf)

    @classmethod
    def unit_dk_inverse(cls, w, q):
        # e^u - q e^-u = m := w + 1 - q, so e^u = (m + sqrt(m^2 + 4 q)) / 2 (the rational form
        # 2 q / (sqrt(m^2 + 4 q) - m) where m < 0 avoids the cancellation).
        m = np.asarray(w, dtype=float) + (1.0 - q)
        r = np.sqrt(m * m + 4.0 * q)
        with np.errstate(divide="ignore", invalid="ignore"):
            e = np.where(m >= 0.0, 0.5 * (m + r), 2.0 * q / (r - m))
            return np.log(e)

    def pulse_trains(self, sign):
        out = super().pulse_trains(sign)
        return out + [(self.rate_back, -sign * self.lam)] if out and self.rate_back > 0 else out

    def regime(self, dt):
        return bipoisson_regime(self.rate * dt, self.rate_back * dt)

    def law_fields(self, dt, sign, fields, *, state=float):
        """The net-count table (``ptrs = 0``: ``lt0..lt12``, ``cdf_tab``) or the wide table (``ptrs =
        2``: ``wt``, ``wlo``, ``wcdf_lo``, ``wcdf_hi``), the means ``mf, mb`` and the exact scheme's
        mark ``thr_mark`` (a pulse is backward when its mark word exceeds it)."""
        out = super().law_fields(dt, sign, fields, state=state)
        mf, mb = self.rate * dt, self.rate_back * dt
        out.update(mb=mb, emb=math.exp(-mb))
        if fields["ptrs"] == 0:
            thr, out["cdf_tab"] = skellam_table(mf, mb)
            out.update({f"lt{i}": w for i, w in enumerate(thr)})
        elif fields["ptrs"] == 2:
            out["wt"], out["wlo"], out["wcdf_lo"], out["wcdf_hi"] = skellam_wide_table(mf, mb)
        total = self.pulse_rate
        out["thr_mark"] = word_threshold(self.rate / total) if total > 0 else NEVER
        return out
