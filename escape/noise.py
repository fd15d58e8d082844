"""The noise of the model: the shot-noise laws and the one map between their raw parameters and
the paper's groups.

The noise force is ``sqrt(alpha D) xi(t) + s (zeta(t) - I)``: unit white Gaussian noise ``xi``
and a shot-noise law ``zeta = sum_i A_i delta(t - t_i)`` whose mean ``kappa_1 = I`` the drift
``-s I`` removes (``kappa_n``: the n-th cumulant of ``zeta`` per unit time, ``K(p) = log E[exp(p
Z_t)] / t`` its cumulant generating function per unit time). In every law

    theta = alpha D + kappa_2,    ratio = kappa_2 / theta,    current = I = kappa_1

are the paper's groups (:class:`Groups`); a law may have one more, its *shape*.

Every law here is a train of pulses of amplitude ``lam`` times a random factor, at a rate
``rate``, whose generating function is ``K(p) = rate k(lam p)`` with a dimensionless *unit
function* ``k(u; shape)`` (``k(0) = 0``) and ``kappa_n = rate lam^n c_n``, ``c_n = k^(n)(0)``:

=============== =========================================== ================================
law             pulses                                       ``k(u)``
=============== =========================================== ================================
``poisson``     ``+lam`` at ``rate``                         ``e^u - 1``
``bipoisson``   ``+lam`` at ``rate``, ``-lam`` at            ``e^u - 1 + q (e^-u - 1)``
                ``rate_back = q rate``, ``0 <= q < 1``
``exponential`` amplitudes ``Exp(mean lam)`` at ``rate``     ``1/(1 - u) - 1`` (``u < 1``)
``binomial``    attempts at frequency ``rate`` (a clock),    ``log(1 - tau + tau e^u)``
                each ``+lam`` with probability ``tau``
=============== =========================================== ================================

From ``kappa_1 = rate lam c_1 = I`` and ``kappa_2 = rate lam^2 c_2 = ratio theta`` the map from
the groups is the same for every law: ``lam = ratio theta c_1 / (I c_2)``, ``rate = I^2 c_2 /
(ratio theta c_1^2)``, ``alpha D = (1 - ratio) theta``.

The WKB action depends on the law in units of ``theta`` only (amplitudes over ``theta``, rates
times ``theta``): the *WKB groups* ``gauss_share = alpha D / theta``, ``lam_over_theta = lam /
theta``, ``current`` and, for the laws other than Poisson, ``law`` and ``shape`` (the parameters of
:class:`escape.hamiltonian.NoiseTerm`, which takes the law's unit function from here).

A law is a frozen dataclass of its raw parameters (the Gaussian intensity ``D`` included) with
validation, the map from and to the groups (``from_groups``, ``to_groups``), its cumulants
(``kappa``), its generating function (``cgf``) and its WKB groups (``wkb_groups``,
``wkb_groups_from``). :data:`LAWS` maps the names to the classes; :func:`noise_from_options`
reads a law from the options a user gave (the CLI's flags, a spec's fields), raw or grouped.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, fields
from typing import ClassVar

import numpy as np

from ._checks import check_number

__all__ = ["Groups", "Poisson", "BiPoisson", "Exponential", "Binomial", "LAWS", "LAW_NAMES",
           "SHAPE_OPTIONS", "LAW_OPTIONS", "RAW_FIELDS", "GROUP_FIELDS", "LAW_FIELDS", "law_class",
           "law_field", "check_law_options", "noise_from_options"]

#: The raw noise options common to every law: ``D``, pulse amplitude ``lam``, pulse rate.
RAW_FIELDS = ("D", "lam", "rate")
#: The grouped noise options (every law): ``theta``, ``ratio``, ``current``.
GROUP_FIELDS = ("theta", "ratio", "current")
#: The law options: its name ``noise``, the shapes ``back_ratio`` (bipoisson) and
#: ``transmission`` (binomial), the raw backward rate ``rate_back`` (bipoisson).
LAW_FIELDS = ("noise", "back_ratio", "transmission", "rate_back")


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


def _phi2(z):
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
class _Law:
    """What every law has: ``D``, ``lam``, ``rate`` and the maps built on its unit function.

    A subclass defines the unit function (``_c``, ``_k2``, ``_dk``, ``_d2k``, ``_dk_range``,
    ``_dk_inverse``, ``_pole``: class methods of ``(u, shape)``), its ``shape`` and how a shape
    enters the raw fields (``_shape_fields``).
    """

    D: float = 0.0
    lam: float = 0.0
    rate: float = 0.0

    #: The law's name (the ``noise`` option).
    name: ClassVar[str] = ""
    #: The name of the shape option (``None``: the law has none).
    shape_option: ClassVar[str | None] = None
    #: Raw fields beyond ``D``, ``lam``, ``rate`` (the :class:`escape.problem.Problem` fields).
    extra_fields: ClassVar[tuple] = ()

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
    def _c(cls, n: int, shape: float) -> float:
        """``c_n = k^(n)(0)``: the n-th cumulant of one unit of rate and amplitude."""
        raise NotImplementedError

    @classmethod
    def _k2(cls, u, shape):
        """``(k(u) - c_1 u) / u^2`` (accurate near 0), ``nan`` past a pole."""
        raise NotImplementedError

    @classmethod
    def _dk(cls, u, shape):
        """``k'(u) - c_1``."""
        raise NotImplementedError

    @classmethod
    def _d2k(cls, u, shape):
        """``k''(u)`` (> 0)."""
        raise NotImplementedError

    @classmethod
    def _dk_range(cls, shape) -> tuple[float, float]:
        """Open interval of ``k'(u) - c_1`` over the domain of ``k``."""
        raise NotImplementedError

    @classmethod
    def _dk_inverse(cls, w, shape):
        """``u`` with ``k'(u) - c_1 = w`` (``w`` inside :meth:`_dk_range`)."""
        raise NotImplementedError

    @classmethod
    def _pole(cls, shape) -> float:
        """``u`` at which ``k`` has a pole (``k`` is finite for ``u`` below it); ``inf``: none."""
        return math.inf

    @classmethod
    def _raw_shape(cls, shape: float, rate: float) -> dict:
        """The raw fields beyond ``D, lam, rate`` that a shape gives (at pulse rate ``rate``)."""
        return {}

    @classmethod
    def check_shape(cls, shape) -> float:
        """The shape, validated (a law without a shape accepts 0 only)."""
        if cls.shape_option is None:
            if shape not in (None, 0, 0.0):
                raise ValueError(f"the {cls.name} law has no shape parameter, got {shape!r}")
            return 0.0
        return float(shape)

    # ------------------------------------------------------------------ cumulants and K
    def kappa(self, n: int) -> float:
        """``kappa_n = rate lam^n c_n``: the n-th cumulant of ``zeta`` per unit time (n >= 1)."""
        n = _check_n(n)
        return self.rate * self.lam**n * self._c(n, self.shape)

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
        c1 = self._c(1, sh)
        with np.errstate(all="ignore"):
            if deriv == 0:
                return self.rate * (c1 * u + u * u * self._k2(u, sh))
            if deriv == 1:
                return self.rate * self.lam * (self._dk(u, sh) + c1)
            if deriv == 2:
                return self.rate * self.lam**2 * self._d2k(u, sh)
        raise ValueError(f"deriv must be 0, 1 or 2, got {deriv!r}")

    def theta(self, alpha: float) -> float:
        """Effective intensity ``alpha D + kappa_2``."""
        return alpha * self.D + self.lam * self.lam * self.rate * self._c(2, self.shape)

    def ratio(self, alpha: float) -> float:
        """Shot-noise share ``kappa_2 / theta`` in ``[0, 1]``."""
        return self.lam * self.lam * self.rate * self._c(2, self.shape) / self.theta(alpha)

    @property
    def current(self) -> float:
        """Bias ``I = kappa_1`` removed from the pulse train."""
        return self.lam * self.rate * self._c(1, self.shape)

    @property
    def pulse_rate(self) -> float:
        """Events per unit time that a simulation draws (pulses, or clock attempts)."""
        return self.rate

    def to_groups(self, alpha: float) -> Groups:
        """The groups ``(theta, ratio, current)`` at damping ``alpha``."""
        return Groups(self.theta(alpha), self.ratio(alpha), self.current)

    def raw(self) -> dict:
        """The raw fields (those of :class:`escape.problem.Problem`) of this law."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    # ------------------------------------------------------------------ groups
    @classmethod
    def from_groups(cls, groups: Groups, *, alpha: float, shape: float | None = None) -> _Law:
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
            return cls(D=D, **cls._raw_shape(shape, 0.0))
        c1, c2 = cls._c(1, shape), cls._c(2, shape)
        shot = ratio * theta
        lam = shot * c1 / (current * c2)
        rate = current * current * c2 / (shot * c1 * c1) if shot > 0.0 else math.inf
        for name, formula, v in (("lam", "ratio theta c_1 / (current c_2)", lam),
                                 ("rate", "current^2 c_2 / (ratio theta c_1^2)", rate)):
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name} = {formula} = {v!r} over- or underflows (theta = {theta!r}, "
                                 f"ratio = {ratio!r}, current = {current!r}): use moderate magnitudes")
        return cls(D=D, lam=lam, rate=rate, **cls._raw_shape(shape, rate))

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
        c1, c2 = cls._c(1, shape), cls._c(2, shape)
        return {"gauss_share": 1.0 - groups.ratio,
                "lam_over_theta": groups.ratio * c1 / (groups.current * c2),
                "current": groups.current, **cls._law_keys(shape)}

    @classmethod
    def shot_share(cls, lam_over_theta: float, current: float, shape: float) -> float:
        """``kappa_2 / theta = I l c_2 / c_1`` from the WKB groups."""
        return current * lam_over_theta * (cls._c(2, shape) / cls._c(1, shape))

    @classmethod
    def current_from(cls, ratio: float, lam_over_theta: float, shape: float | None = None) -> float | None:
        """The current ``I = ratio c_1 / (c_2 lam/theta)`` of a ratio scan at fixed ``lam/theta``
        (``None`` at ``ratio = 0``, where it does not matter)."""
        shape = cls.check_shape(shape)
        return ratio / lam_over_theta * (cls._c(1, shape) / cls._c(2, shape)) if ratio > 0 else None


@dataclass(frozen=True)
class Poisson(_Law):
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
    def _c(cls, n, shape):
        return 1.0

    @classmethod
    def _k2(cls, u, shape):
        return _phi2(u)

    @classmethod
    def _dk(cls, u, shape):
        return np.expm1(u)

    @classmethod
    def _d2k(cls, u, shape):
        return np.exp(u)

    @classmethod
    def _dk_range(cls, shape):
        return (-1.0, math.inf)

    @classmethod
    def _dk_inverse(cls, w, shape):
        return np.log1p(w)


@dataclass(frozen=True)
class BiPoisson(_Law):
    """Gaussian noise plus pulses ``+lam`` at ``rate`` and ``-lam`` at ``rate_back`` (both Poisson).

    Parameters
    ----------
    D, lam : float
        As in :class:`Poisson`.
    rate : float
        Forward rate ``L_f`` (>= 0).
    rate_back : float
        Backward rate ``L_b = q L_f`` with the back ratio ``q`` in ``[0, 1)`` (the mean current
        ``I = lam (L_f - L_b)`` is positive).

    Notes
    -----
    ``k(u) = e^u - 1 + q (e^-u - 1)`` per unit of ``L_f``: ``kappa_n = lam^n (L_f + (-1)^n L_b)``.
    """

    rate_back: float = 0.0

    name: ClassVar[str] = "bipoisson"
    shape_option: ClassVar[str | None] = "back_ratio"
    extra_fields: ClassVar[tuple] = ("rate_back",)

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
    def check_shape(cls, shape):
        if shape is None:
            raise ValueError("back_ratio must be given for the bipoisson law (in [0, 1))")
        return check_number("back_ratio", shape, lo=0.0, hi=1.0, hi_open=True)

    @classmethod
    def _raw_shape(cls, shape, rate):
        return {"rate_back": shape * rate}

    @classmethod
    def _c(cls, n, q):
        return 1.0 + (-1.0) ** n * q

    @classmethod
    def _k2(cls, u, q):
        return _phi2(u) + q * _phi2(-np.asarray(u, dtype=float))

    @classmethod
    def _dk(cls, u, q):
        return np.expm1(u) - q * np.expm1(-np.asarray(u, dtype=float))

    @classmethod
    def _d2k(cls, u, q):
        return np.exp(u) + q * np.exp(-np.asarray(u, dtype=float))

    @classmethod
    def _dk_range(cls, q):
        return (-1.0, math.inf) if q == 0.0 else (-math.inf, math.inf)

    @classmethod
    def _dk_inverse(cls, w, q):
        # e^u - q e^-u = m := w + 1 - q, so e^u = (m + sqrt(m^2 + 4 q)) / 2 (the rational form
        # 2 q / (sqrt(m^2 + 4 q) - m) where m < 0 avoids the cancellation).
        m = np.asarray(w, dtype=float) + (1.0 - q)
        r = np.sqrt(m * m + 4.0 * q)
        with np.errstate(divide="ignore", invalid="ignore"):
            e = np.where(m >= 0.0, 0.5 * (m + r), 2.0 * q / (r - m))
            return np.log(e)


@dataclass(frozen=True)
class Exponential(_Law):
    """Gaussian noise plus Poisson pulses at ``rate`` whose amplitudes are exponentially
    distributed with mean ``lam``.

    Notes
    -----
    ``k(u) = 1/(1 - u) - 1`` for ``u < 1`` (a pole at ``lam p = 1``): ``kappa_n = n! lam^n rate``.
    """

    name: ClassVar[str] = "exponential"

    @classmethod
    def _c(cls, n, shape):
        return float(math.factorial(n))

    @staticmethod
    def _below_pole(u):
        u = np.asarray(u, dtype=float)
        return u, np.where(u < 1.0, 1.0 - u, np.nan)

    @classmethod
    def _k2(cls, u, shape):
        u, a = cls._below_pole(u)
        return 1.0 / a

    @classmethod
    def _dk(cls, u, shape):
        u, a = cls._below_pole(u)
        return u * (2.0 - u) / (a * a)

    @classmethod
    def _d2k(cls, u, shape):
        u, a = cls._below_pole(u)
        return 2.0 / a**3

    @classmethod
    def _dk_range(cls, shape):
        return (-1.0, math.inf)

    @classmethod
    def _dk_inverse(cls, w, shape):
        return 1.0 - 1.0 / np.sqrt(1.0 + np.asarray(w, dtype=float))

    @classmethod
    def _pole(cls, shape):
        return 1.0


def _bernoulli_cumulants(n_max: int) -> list:
    """Polynomials ``c_n(tau)``, ``n = 1..n_max``, of a Bernoulli(tau) variable: ``c_1 = tau``,
    ``c_{n+1} = tau (1 - tau) c_n'``."""
    P = np.polynomial.Polynomial
    out = [P([0.0, 1.0])]
    var = P([0.0, 1.0, -1.0])
    for _ in range(n_max - 1):
        out.append(var * out[-1].deriv())
    return out


_BERNOULLI = _bernoulli_cumulants(24)


@dataclass(frozen=True)
class Binomial(_Law):
    """Gaussian noise plus attempts on a regular clock of frequency ``rate``, each a pulse
    ``+lam`` with probability ``transmission``.

    Parameters
    ----------
    D, lam : float
        As in :class:`Poisson`.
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
    extra_fields: ClassVar[tuple] = ("transmission",)

    def __post_init__(self):
        super().__post_init__()
        object.__setattr__(self, "transmission", self.check_shape(self.transmission))

    @property
    def shape(self) -> float:
        """Transmission ``tau``."""
        return self.transmission

    @classmethod
    def check_shape(cls, shape):
        if shape is None:
            raise ValueError("transmission must be given for the binomial law (in (0, 1))")
        return check_number("transmission", shape, lo=0.0, lo_open=True, hi=1.0, hi_open=True)

    @classmethod
    def _raw_shape(cls, shape, rate):
        return {"transmission": shape}

    @classmethod
    def _c(cls, n, tau):
        if n > len(_BERNOULLI):
            raise ValueError(f"binomial cumulants are tabulated to n = {len(_BERNOULLI)}, got {n}")
        return float(_BERNOULLI[n - 1](tau))

    @classmethod
    def _k2(cls, u, tau):
        u = np.asarray(u, dtype=float)
        out = np.empty_like(u)
        small = np.abs(u) < 1e-3
        us = u[small]
        # Taylor series to u^6 (c_8): the first omitted term is below 1e-24 c_2 relative.
        acc = np.zeros_like(us)
        for n in range(8, 1, -1):
            acc = acc * us + cls._c(n, tau) / math.factorial(n)
        out[small] = acc
        ul = u[~small]
        with np.errstate(over="ignore"):
            # log(1 - tau + tau e^u) = u + log(tau + (1 - tau) e^-u) for u > 0 (no overflow)
            k = np.where(ul > 0, ul + np.log(tau + (1.0 - tau) * np.exp(-np.abs(ul))),
                         np.log1p(tau * np.expm1(-np.abs(ul))))
        out[~small] = (k - tau * ul) / ul**2
        return out

    @classmethod
    def _dk(cls, u, tau):
        u = np.asarray(u, dtype=float)
        x = tau * np.expm1(u)
        with np.errstate(over="ignore", invalid="ignore"):
            frac = np.where(np.isinf(x), 1.0, x / (1.0 + x))
        return (1.0 - tau) * frac

    @classmethod
    def _d2k(cls, u, tau):
        h = 0.5 * np.asarray(u, dtype=float)
        with np.errstate(over="ignore"):
            den = (1.0 - tau) * np.exp(-h) + tau * np.exp(h)
        return tau * (1.0 - tau) / (den * den)

    @classmethod
    def _dk_range(cls, tau):
        return (-tau, 1.0 - tau)

    @classmethod
    def _dk_inverse(cls, w, tau):
        w = np.asarray(w, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.log1p(w / tau) - np.log1p(-w / (1.0 - tau))


#: The laws by name.
LAWS: dict = {c.name: c for c in (Poisson, BiPoisson, Exponential, Binomial)}
#: The law names, in the order of the kernels' law constants.
LAW_NAMES = tuple(LAWS)
#: Each shape option and the law it belongs to.
SHAPE_OPTIONS = {c.shape_option: c.name for c in LAWS.values() if c.shape_option}
#: Every option that only one law takes (its shape; bipoisson's raw ``rate_back``) and that law.
LAW_OPTIONS = {**SHAPE_OPTIONS, "rate_back": "bipoisson"}


def law_field(name: str) -> str:
    """A noise option as a field of :class:`~escape.problem.Problem` and of the scan plans, whose
    law is ``law`` (the specs' and the CLI's ``noise``): a ``label`` for the functions here."""
    return "law" if name == "noise" else name


def check_law_options(law: str, given: Iterable[str], *, label: Callable[[str], str] = str) -> None:
    """``ValueError`` if an option of ``given`` (the names the user set) belongs to a law other
    than ``law``: "X belongs to noise L (got noise M)", the names written by ``label`` (the one
    wording of the CLI, the specs, :class:`~escape.problem.Problem` and the scan plans)."""
    for opt in given:
        owner = LAW_OPTIONS.get(opt)
        if owner is not None and owner != law:
            raise ValueError(f"{label(opt)} belongs to {label('noise')} {owner} "
                             f"(got {label('noise')} {law})")


def law_class(name: str, *, label: Callable[[str], str] = str) -> type:
    """The law class of a name (``ValueError`` naming the ``noise`` option otherwise)."""
    try:
        return LAWS[name]
    except (KeyError, TypeError):
        raise ValueError(f"{label('noise')} must be one of {', '.join(LAW_NAMES)}, got {name!r}") from None


def noise_from_options(options: Mapping, *, alpha: float,
                       label: Callable[[str], str] = str) -> _Law:
    """The noise a user gave, either raw (``D``, ``lam``, ``rate``) or grouped (``theta``,
    ``ratio``, ``current``), with its law.

    Parameters
    ----------
    options : mapping
        The user's options by field name (:data:`RAW_FIELDS`, :data:`GROUP_FIELDS`, ``noise``
        (a name of :data:`LAWS`, default ``"poisson"``), the shape options ``back_ratio``
        (bipoisson) and ``transmission`` (binomial), and the raw ``rate_back`` (bipoisson));
        other keys are ignored, a value ``None`` counts as not given. Raw fields not given are 0.
    alpha : float
        Damping (needed to turn ``theta`` into ``D``).
    label : callable
        How a field is written to the user in messages (the CLI: ``lambda k: "--" + k``).

    Returns
    -------
    Poisson, BiPoisson, Exponential or Binomial

    Raises
    ------
    ValueError
        Both forms or neither given, ``theta`` or ``ratio`` missing, a shape option without its
        law, or a value out of range; the message names the field.
    """
    name = options.get("noise")
    cls = law_class("poisson" if name is None else name, label=label)
    check_law_options(cls.name, [k for k in LAW_OPTIONS if options.get(k) is not None], label=label)
    raw = {k: options[k] for k in RAW_FIELDS if options.get(k) is not None}
    grp = {k: options[k] for k in GROUP_FIELDS if options.get(k) is not None}
    shape = options.get(cls.shape_option) if cls.shape_option else None
    forms = f"{'/'.join(map(label, RAW_FIELDS))} or {'/'.join(map(label, GROUP_FIELDS))}"
    if raw and grp:
        given = [label(k) for k in sorted(raw) + sorted(grp)]
        raise ValueError(f"give the noise either as {forms.replace(' or ', ' or as ')}, not both "
                         f"(got {given})")
    if not (raw or grp):
        raise ValueError(f"no noise given: use {forms}")
    if cls.shape_option and shape is None and not (cls is BiPoisson and (raw and "rate_back" in options
                                                                       and options["rate_back"] is not None)):
        rng = "[0, 1)" if cls is BiPoisson else "(0, 1)"
        alt = f" (or {label('rate_back')} with the raw form)" if cls is BiPoisson else ""
        raise ValueError(f"{label('noise')} {cls.name} needs {label(cls.shape_option)} in {rng}{alt}")
    if shape is not None:
        try:
            shape = cls.check_shape(shape)
        except ValueError as exc:  # the shape option in the caller's spelling
            raise ValueError(label(cls.shape_option) + str(exc)[len(cls.shape_option):]) from None
    if grp:
        if "theta" not in grp or "ratio" not in grp:
            raise ValueError(f"{label('theta')} and {label('ratio')} are both needed (and "
                             f"{label('current')} when ratio > 0)")
        return cls.from_groups(Groups(grp["theta"], grp["ratio"], grp.get("current")), alpha=alpha,
                               shape=shape)
    if cls is BiPoisson:
        if options.get("rate_back") is not None and shape is not None:
            raise ValueError(f"give {label('rate_back')} or {label('back_ratio')}, not both")
        if shape is not None:
            raw["rate_back"] = shape * float(raw.get("rate", 0.0))  # shape checked above
        else:
            raw["rate_back"] = options["rate_back"]
    elif cls is Binomial:
        raw["transmission"] = shape
    return cls(**raw)
