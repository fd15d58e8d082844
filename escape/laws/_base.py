"""What every noise law has: the groups, the base class :class:`Law` (raw fields, validation, the
map to and from the groups, cumulants, the generating function, the WKB groups, and what the
simulator takes: ``regime(dt)``, ``kernel_fields(dt, sign)``) and the word thresholds of the
kernels' inversions.

A law is a train of pulses of amplitude ``lam`` times a random factor at a rate ``rate``, whose
generating function per unit time is ``K(p) = rate k(lam p)`` with a dimensionless *unit function*
``k(u; shape)`` (``k(0) = 0``) and ``kappa_n = rate lam^n c_n``, ``c_n = k^(n)(0)``. A subclass
provides the unit function (the class methods ``unit_*`` of ``(u, shape)``) and its simulator
fields; everything else is here, written once for every law (the package docstring,
:mod:`escape.laws`, lists what a new law provides).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, fields
from typing import ClassVar

import numpy as np

from .._checks import check_number

__all__ = ["Groups", "Law", "NEVER", "word_threshold", "uses_ptrs", "phi2"]

#: The largest 32-bit word: a threshold no word exceeds (an inversion branch never taken).
NEVER = (1 << 32) - 1


def word_threshold(p: float) -> int:
    """``floor(p 2^32 - 1/2)`` clipped to ``[0, 2^32 - 1]``: the largest word ``w`` with ``(w + 1/2)
    2^-32 <= p`` (the uniform of a word, ``kernels.rng.word_uniform``), so that a word ``uw <= w``
    has probability ``p`` (to 2^-32); the integer form of every float64 inversion on a word."""
    return max(0, min(int(math.floor(p * 2.0**32 - 0.5)), NEVER))


def uses_ptrs(mu: float) -> int:
    """1 when the count scheme's Poisson mean per step needs the rejection sampler, else 0."""
    from ..kernels.rng import POISSON_PTRS_MIN

    return int(mu >= float(POISSON_PTRS_MIN))


def phi2(z):
    """``(exp(z) - 1 - z) / z^2``, accurate for all ``z`` (series near 0)."""
    z = np.asarray(z, dtype=float)
    out = np.empty_like(z)
    small = np.abs(z) < 1e-2
    zs = z[small]
    # Taylor series to z^6: the first omitted term is z^7/9! < 3e-20 for |z| < 1e-2.
    out[small] = 0.5 + zs * (1 / 6 + zs * (1 / 24 + zs * (1 / 120 + zs * (1 / 720 + zs * (
        1 / 5040 + zs / 40320)))))
    zl = z[~small]
    out[~small] = (np.expm1(zl) - zl) / zl**2
    return out


def _check_n(n) -> int:
    if isinstance(n, bool) or n < 1 or int(n) != n:
        raise ValueError(f"n must be an integer >= 1, got {n!r}")
    return int(n)


@dataclass(frozen=True)
class Groups:
    """The paper's groups of the noise (validated).

    Parameters
    ----------
    theta : float
        Effective intensity ``alpha D + kappa_2`` (> 0), the scale of ``S`` in ``exp(S/theta)``.
    ratio : float
        Shot-noise share ``kappa_2 / theta`` in ``[0, 1]``; 0 is pure Gaussian noise.
    current : float or None
        Bias ``I = kappa_1`` (> 0), needed when ``ratio > 0``; ignored (stored as ``None``)
        when ``ratio = 0``.
    """

    theta: float
    ratio: float
    current: float | None = None

    def __post_init__(self):
        s = object.__setattr__
        s(self, "theta", check_number("theta", self.theta, lo=0.0, lo_open=True))
        s(self, "ratio", check_number("ratio", self.ratio, lo=0.0, hi=1.0))
        if self.ratio == 0.0:
            s(self, "current", None)
            return
        if self.current is None:
            raise ValueError("current must be given (finite, > 0) when ratio > 0")
        s(self, "current", check_number("current", self.current, lo=0.0, lo_open=True))


@dataclass(frozen=True)
class Law:
    """What every law has: ``D``, ``lam``, ``rate`` and the maps built on its unit function.

    A subclass defines the unit function (``unit_cumulant``, ``unit_k2``, ``unit_dk``,
    ``unit_d2k``, ``unit_dk_range``, ``unit_dk_inverse`` and, with a pole, ``unit_pole``: class
    methods of ``(u, shape)``), its ``shape``, how a shape enters the raw fields (``raw_shape``)
    and its simulator fields (``regime``, ``kernel_fields``).
    """

    D: float = 0.0
    lam: float = 0.0
    rate: float = 0.0

    #: The law's name (the ``noise`` option; the kernels' ``LAW_*`` of the same name).
    name: ClassVar[str] = ""
    #: The name of the shape option (``None``: the law has none).
    shape_option: ClassVar[str | None] = None
    #: The interval of the shape option, as messages write it, and as ``check_number`` takes it.
    shape_range: ClassVar[str] = ""
    shape_bounds: ClassVar[dict] = {}
    #: Raw fields beyond ``D``, ``lam``, ``rate`` (the :class:`escape.problem.Problem` fields).
    extra_fields: ClassVar[tuple] = ()
    #: A raw option that gives the shape instead of the shape option (bipoisson: ``rate_back``).
    raw_shape_field: ClassVar[str | None] = None
    #: Amplitude bound of one pulse in units of ``lam`` (random amplitudes: one that holds with
    #: overwhelming probability), for the kick bound of ``escape.problem.step_kick``.
    amplitude_bound: ClassVar[float] = 1.0
    #: Why the backward equation of ``escape.mfpt`` cannot take the law (``None``: it can, from
    #: :meth:`pulse_trains`).
    no_pulse_trains: ClassVar[str | None] = None

    def __post_init__(self):
        s = object.__setattr__
        s(self, "D", check_number("D", self.D, lo=0.0))
        s(self, "lam", check_number("lam", self.lam, lo=0.0))
        s(self, "rate", check_number("rate", self.rate, lo=0.0))
        if self.rate > 0.0 and self.lam == 0.0:
            raise ValueError("lam must be > 0 when rate > 0 (pulses without amplitude)")

    # ------------------------------------------------------------------ unit function
    @property
    def shape(self) -> float:
        """The shape parameter (0 for a law without one)."""
        return 0.0

    @classmethod
    def unit_cumulant(cls, n: int, shape: float) -> float:
        """``c_n = k^(n)(0)``: the n-th cumulant of one unit of rate and amplitude."""
        raise NotImplementedError

    @classmethod
    def unit_k2(cls, u, shape):
        """``(k(u) - c_1 u) / u^2`` (accurate near 0), ``nan`` past a pole."""
        raise NotImplementedError

    @classmethod
    def unit_dk(cls, u, shape):
        """``k'(u) - c_1``."""
        raise NotImplementedError

    @classmethod
    def unit_d2k(cls, u, shape):
        """``k''(u)`` (> 0)."""
        raise NotImplementedError

    @classmethod
    def unit_dk_range(cls, shape) -> tuple[float, float]:
        """Open interval of ``k'(u) - c_1`` over the domain of ``k``."""
        raise NotImplementedError

    @classmethod
    def unit_dk_inverse(cls, w, shape):
        """``u`` with ``k'(u) - c_1 = w`` (``w`` inside :meth:`unit_dk_range`)."""
        raise NotImplementedError

    @classmethod
    def unit_pole(cls, shape) -> float:
        """``u`` at which ``k`` has a pole (``k`` is finite for ``u`` below it); ``inf``: none."""
        return math.inf

    @classmethod
    def raw_shape(cls, shape: float, rate: float) -> dict:
        """The raw fields beyond ``D, lam, rate`` that a shape gives (at pulse rate ``rate``)."""
        return {}

    @classmethod
    def check_shape(cls, shape) -> float:
        """The shape, validated: inside :attr:`shape_bounds` (the keywords of ``check_number``); a
        law without a shape accepts 0 only."""
        if cls.shape_option is None:
            if shape not in (None, 0, 0.0):
                raise ValueError(f"the {cls.name} law has no shape parameter, got {shape!r}")
            return 0.0
        if shape is None:
            raise ValueError(f"{cls.shape_option} must be given for the {cls.name} law "
                             f"(in {cls.shape_range})")
        return check_number(cls.shape_option, shape, **cls.shape_bounds)

    @classmethod
    def from_raw(cls, D: float = 0.0, lam: float = 0.0, rate: float = 0.0, **extra) -> Law:  # noqa: N803
        """The law of raw fields; of ``extra`` (``rate_back``, ``transmission``, ...) only the
        law's own (:attr:`extra_fields`) are read."""
        return cls(D=D, lam=lam, rate=rate, **{k: extra[k] for k in cls.extra_fields if k in extra})

    # ------------------------------------------------------------------ cumulants and K
    def kappa(self, n: int) -> float:
        """``kappa_n = rate lam^n c_n``: the n-th cumulant of ``zeta`` per unit time (n >= 1)."""
        n = _check_n(n)
        return self.rate * self.lam**n * self.unit_cumulant(n, self.shape)

    def cgf(self, p, deriv: int = 0):
        """``K(p) = rate k(lam p)`` per unit time and its first two derivatives (vectorised).

        Parameters
        ----------
        p : array_like
            Argument (inverse amplitude units).
        deriv : {0, 1, 2}

        Returns
        -------
        ndarray, shape of ``p``; ``nan`` past a pole of ``K``.
        """
        p = np.asarray(p, dtype=float)
        u = self.lam * p
        sh = self.shape
        c1 = self.unit_cumulant(1, sh)
        with np.errstate(all="ignore"):
            if deriv == 0:
                return self.rate * (c1 * u + u * u * self.unit_k2(u, sh))
            if deriv == 1:
                return self.rate * self.lam * (self.unit_dk(u, sh) + c1)
            if deriv == 2:
                return self.rate * self.lam**2 * self.unit_d2k(u, sh)
        raise ValueError(f"deriv must be 0, 1 or 2, got {deriv!r}")

    def theta(self, alpha: float) -> float:
        """Effective intensity ``alpha D + kappa_2``."""
        return alpha * self.D + self.lam * self.lam * self.rate * self.unit_cumulant(2, self.shape)

    def ratio(self, alpha: float) -> float:
        """Shot-noise share ``kappa_2 / theta`` in ``[0, 1]``."""
        return self.lam * self.lam * self.rate * self.unit_cumulant(2, self.shape) / self.theta(alpha)

    @property
    def current(self) -> float:
        """Bias ``I = kappa_1`` removed from the pulse train."""
        return self.lam * self.rate * self.unit_cumulant(1, self.shape)

    @property
    def pulse_rate(self) -> float:
        """Events per unit time that a simulation draws (pulses, or clock attempts)."""
        return self.rate

    def pulse_trains(self, sign: int) -> list[tuple[float, float]]:
        """``(rate, jump of the velocity)`` of each train of pulses of one fixed amplitude (the
        pulse term of the backward equation, ``escape.mfpt``); ``ValueError`` for a law whose
        pulses are not such trains (:attr:`no_pulse_trains` says why)."""
        if self.no_pulse_trains is not None:
            raise ValueError(f"the {self.name} law is no sum of fixed-amplitude pulse trains: "
                             f"{self.no_pulse_trains}")
        return [(self.rate, sign * self.lam)] if self.rate > 0 and self.lam > 0 else []

    def to_groups(self, alpha: float) -> Groups:
        """The groups ``(theta, ratio, current)`` at damping ``alpha``."""
        return Groups(self.theta(alpha), self.ratio(alpha), self.current)

    def raw(self) -> dict:
        """The raw fields (those of :class:`escape.problem.Problem`) of this law."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    # ------------------------------------------------------------------ groups
    @classmethod
    def from_groups(cls, groups: Groups, *, alpha: float, shape: float | None = None) -> Law:
        """The raw parameters of ``groups`` (and the law's ``shape``) at damping ``alpha`` (> 0).

        ``ValueError`` naming the raw parameter that over- or underflows, with the groups that
        give it, or the shape option when it is out of range.
        """
        alpha = check_number("alpha", alpha, lo=0.0, lo_open=True)
        shape = cls.check_shape(shape)
        theta, ratio, current = groups.theta, groups.ratio, groups.current
        D = (1.0 - ratio) * theta / alpha  # noqa: N806 - the paper's symbol
        if ratio < 1.0 and not (math.isfinite(D) and D >= sys.float_info.min):
            # overflow, or a subnormal D that no longer carries theta to full precision
            raise ValueError(f"D = (1 - ratio) theta / alpha = {D!r} over- or underflows (theta = {theta!r}, "
                             f"ratio = {ratio!r}, alpha = {alpha!r}): use moderate magnitudes")
        if ratio == 0.0:
            return cls(D=D, **cls.raw_shape(shape, 0.0))
        c1, c2 = cls.unit_cumulant(1, shape), cls.unit_cumulant(2, shape)
        shot = ratio * theta
        lam = shot * c1 / (current * c2)
        rate = current * current * c2 / (shot * c1 * c1) if shot > 0.0 else math.inf
        for name, formula, v in (("lam", "ratio theta c_1 / (current c_2)", lam),
                                 ("rate", "current^2 c_2 / (ratio theta c_1^2)", rate)):
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name} = {formula} = {v!r} over- or underflows (theta = {theta!r}, "
                                 f"ratio = {ratio!r}, current = {current!r}): use moderate magnitudes")
        return cls(D=D, lam=lam, rate=rate, **cls.raw_shape(shape, rate))

    # ------------------------------------------------------------------ WKB groups
    def wkb_groups(self, alpha: float) -> dict:
        """``gauss_share = alpha D / theta``, ``lam_over_theta = lam / theta``, ``current`` (and
        ``law``, ``shape`` for the laws other than Poisson)."""
        theta = self.theta(alpha)
        return {"gauss_share": alpha * self.D / theta, "lam_over_theta": self.lam / theta,
                "current": self.current, **self._law_keys(self.shape)}

    @classmethod
    def _law_keys(cls, shape: float) -> dict:
        return {"law": cls.name, "shape": shape}

    @classmethod
    def wkb_groups_from(cls, groups: Groups, shape: float | None = None) -> dict:
        """The WKB groups straight from the groups: ``g = 1 - ratio``, ``l = ratio c_1 / (I c_2)``
        (``ratio = 0``: ``g = 1``, no shot noise)."""
        shape = cls.check_shape(shape)
        if groups.ratio == 0.0:
            return {"gauss_share": 1.0, "lam_over_theta": 0.0, "current": 0.0, **cls._law_keys(shape)}
        c1, c2 = cls.unit_cumulant(1, shape), cls.unit_cumulant(2, shape)
        return {"gauss_share": 1.0 - groups.ratio,
                "lam_over_theta": groups.ratio * c1 / (groups.current * c2),
                "current": groups.current, **cls._law_keys(shape)}

    @classmethod
    def shot_share(cls, lam_over_theta: float, current: float, shape: float) -> float:
        """``kappa_2 / theta = I l c_2 / c_1`` from the WKB groups."""
        return current * lam_over_theta * (cls.unit_cumulant(2, shape) / cls.unit_cumulant(1, shape))

    @classmethod
    def current_from(cls, ratio: float, lam_over_theta: float, shape: float | None = None) -> float | None:
        """The current ``I = ratio c_1 / (c_2 lam/theta)`` of a ratio scan at fixed ``lam/theta``
        (``None`` at ``ratio = 0``, where it does not matter)."""
        shape = cls.check_shape(shape)
        c1, c2 = cls.unit_cumulant(1, shape), cls.unit_cumulant(2, shape)
        return ratio / lam_over_theta * (c1 / c2) if ratio > 0 else None

    # ------------------------------------------------------------------ the simulator
    def regime(self, dt: float) -> int:
        """The count scheme's kernel regime (the step parameters' ``ptrs``, a compile-time constant
        of the escape kernels) at time step ``dt``: 1 where the pulses per step need the large-mean
        samplers, 0 otherwise; a law may have more (``kernels.params.step_params_fields``)."""
        return uses_ptrs(self.pulse_rate * dt)

    def kernel_fields(self, dt: float, sign: int, *, state=float) -> dict:
        """The step-parameter fields of the shot noise (``kernels.params.step_params_fields``) at
        time step ``dt`` and sign ``s``, computed in float64 (``state``: the state's float type,
        e.g. ``numpy.float32``, for the fields whose rounded value a later field depends on).

        Every law's: ``ptrs`` (:meth:`regime`), ``kick = s lam``, ``drift = s I dt``, ``jump_j = s
        (lam j - I dt)``, ``mu``, ``emu``, ``sdrift``, ``rate`` (events per step and unit time),
        ``thr0..thr3`` (:meth:`count_thresholds`); a law beyond Poisson adds its own
        (:meth:`law_fields`)."""
        cur, total, lam = self.current, self.pulse_rate, self.lam
        mu = total * dt  # events per step (Poisson mean of the count scheme)
        out = {"ptrs": self.regime(dt), "kick": sign * lam, "drift": sign * cur * dt}
        # shot-noise velocity increment of a count step with j = 1, 2, 3 pulses
        out.update(zip(("jump1", "jump2", "jump3"), (sign * (lam * j - cur * dt) for j in (1, 2, 3)),
                       strict=True))
        out.update(mu=mu, emu=math.exp(-mu), sdrift=sign * cur, rate=total)
        out.update(zip(("thr0", "thr1", "thr2", "thr3"), self.count_thresholds(dt), strict=True))
        return out

    def count_thresholds(self, dt: float) -> tuple[int, int, int, int]:
        """The Poisson count's integer inversion thresholds ``thr0..thr3`` (``NEVER`` where the law
        draws no Poisson count of its events)."""
        return (NEVER,) * 4

    def law_fields(self, dt: float, sign: int, fields: dict, *, state=float) -> dict:
        """The fields of the laws beyond Poisson (``kernels/laws/``) at their neutral values, from
        the common ``fields`` of :meth:`kernel_fields`: the net-count jumps ``jm_j = s (-lam j -
        I dt)``, no table (``lt*``, ``wt``: ``NEVER``), no mark (``thr_mark``), the forward and
        backward means ``mf = rate dt``, ``mb = 0``, no clock (``period = 1e300``), no exponential
        constants. A law overrides what it uses (``super().law_fields(...)`` first)."""
        from ..kernels.params import SKELLAM_TABLE, SKELLAM_WIDE

        cur = self.current
        out = dict(zip(("jm1", "jm2", "jm3"), (sign * (-self.lam * j - cur * dt) for j in (1, 2, 3)),
                       strict=True))
        out.update({f"lt{i}": NEVER for i in range(SKELLAM_TABLE)})
        out.update(thr_mark=NEVER, cdf_tab=1.0, mf=self.rate * dt, mb=0.0)
        out.update(emf=math.exp(-out["mf"]), emb=1.0, wlo=0, wcdf_lo=0.0, wcdf_hi=1.0,
                   wt=(NEVER,) * SKELLAM_WIDE, period=1.0e300, tprob=0.0, bn0=0, bp0=0.0, bp1=0.0)
        out.update(zip(("ek", "ec1", "ec2", "ew0", "eh0", "ew2h", "eo1", "eo2", "e2w", "ethr", "ethr1"),
                       (0.0,) * 6 + (0, 0, 0, NEVER, NEVER), strict=True))
        return out


class PulseLaw(Law):
    """A law beyond Poisson: :meth:`kernel_fields` with :meth:`law_fields` (the full step-parameter
    struct, ``kernels.params.STEP_PARAMS``)."""

    def kernel_fields(self, dt: float, sign: int, *, state=float) -> dict:
        out = super().kernel_fields(dt, sign, state=state)
        out.update(self.law_fields(dt, sign, out, state=state))
        return out
