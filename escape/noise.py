"""The noise of the model and the one map between its raw parameters and the paper's groups.

The noise force is ``sqrt(alpha D) xi(t) + s (zeta(t) - I)``: unit white Gaussian noise ``xi``
and a shot-noise law ``zeta = sum_i A_i delta(t - t_i)`` whose mean ``kappa_1 = I`` the drift
``-s I`` removes (``kappa_n``: the n-th cumulant of ``zeta`` per unit time). In every law

    theta = alpha D + kappa_2,    ratio = kappa_2 / theta,    current = I = kappa_1

are the paper's groups (:class:`Groups`). The WKB action depends on the law in units of
``theta`` only (amplitudes over ``theta``, rates times ``theta``): the *WKB groups*, for the
Poisson law ``gauss_share = alpha D / theta``, ``lam_over_theta = lam / theta`` and ``current``
(the parameters of :class:`escape.hamiltonian.NoiseTerm`, whose ``K(p)`` is the law's cumulant
generating function in those units).

A law is a frozen dataclass of its raw parameters (the Gaussian intensity ``D`` included) with
validation, the map from and to the groups (:meth:`Poisson.from_groups`,
:meth:`Poisson.to_groups`), its cumulants (:meth:`Poisson.kappa`) and its WKB groups
(:meth:`Poisson.wkb_groups`, :meth:`Poisson.wkb_groups_from`). Today's law is
:class:`Poisson`. :func:`noise_from_options` reads a law from the options a user gave (the
CLI's flags, a spec's fields), raw or grouped.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import ClassVar

from ._checks import check_number

__all__ = ["Groups", "Poisson", "RAW_FIELDS", "GROUP_FIELDS", "noise_from_options"]

#: The raw noise options of the Poisson law: ``D``, pulse amplitude ``lam``, pulse rate.
RAW_FIELDS = ("D", "lam", "rate")
#: The grouped noise options (every law): ``theta``, ``ratio``, ``current``.
GROUP_FIELDS = ("theta", "ratio", "current")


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
class Poisson:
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
    Cumulants of ``zeta`` per unit time: ``kappa_n = lam^n Lambda``; so ``theta = alpha D +
    lam^2 Lambda``, ``ratio = lam^2 Lambda / theta``, ``I = lam Lambda`` and, inverted,
    ``alpha D = (1 - ratio) theta``, ``lam = ratio theta / I``, ``Lambda = I^2 / (ratio theta)``.
    """

    D: float = 0.0
    lam: float = 0.0
    rate: float = 0.0
    #: The law's name (the ``noise`` option of issue 14's laws).
    name: ClassVar[str] = "poisson"

    def __post_init__(self):
        s = object.__setattr__
        s(self, "D", check_number("D", self.D, lo=0.0))
        s(self, "lam", check_number("lam", self.lam, lo=0.0))
        s(self, "rate", check_number("rate", self.rate, lo=0.0))
        if self.rate > 0.0 and self.lam == 0.0:
            raise ValueError("lam must be > 0 when rate > 0 (pulses without amplitude)")

    # ------------------------------------------------------------------ groups
    @classmethod
    def from_groups(cls, groups: Groups, *, alpha: float) -> Poisson:
        """The raw parameters of ``groups`` at damping ``alpha`` (> 0).

        ``ValueError`` naming the raw parameter that over- or underflows, with the groups that
        give it.
        """
        alpha = check_number("alpha", alpha, lo=0.0, lo_open=True)
        theta, ratio, current = groups.theta, groups.ratio, groups.current
        D = (1.0 - ratio) * theta / alpha  # noqa: N806 - the paper's symbol
        if ratio < 1.0 and not (math.isfinite(D) and D >= sys.float_info.min):
            # overflow, or a subnormal D that no longer carries theta to full precision
            raise ValueError(f"D = (1 - ratio) theta / alpha = {D!r} over- or underflows (theta = {theta!r}, "
                             f"ratio = {ratio!r}, alpha = {alpha!r}): use moderate magnitudes")
        if ratio == 0.0:
            return cls(D=D)
        lam = ratio * theta / current
        shot = ratio * theta
        rate = current * current / shot if shot > 0.0 else math.inf
        for name, formula, v in (("lam", "ratio theta / current", lam),
                                 ("rate", "current^2 / (ratio theta)", rate)):
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name} = {formula} = {v!r} over- or underflows (theta = {theta!r}, "
                                 f"ratio = {ratio!r}, current = {current!r}): use moderate magnitudes")
        return cls(D=D, lam=lam, rate=rate)

    def theta(self, alpha: float) -> float:
        """Effective intensity ``alpha D + lam^2 Lambda``."""
        return alpha * self.D + self.lam * self.lam * self.rate

    def ratio(self, alpha: float) -> float:
        """Shot-noise share ``lam^2 Lambda / theta`` in ``[0, 1]``."""
        return self.lam * self.lam * self.rate / self.theta(alpha)

    @property
    def current(self) -> float:
        """Bias ``I = lam Lambda`` removed from the pulse train."""
        return self.lam * self.rate

    def to_groups(self, alpha: float) -> Groups:
        """The groups ``(theta, ratio, current)`` at damping ``alpha``."""
        return Groups(self.theta(alpha), self.ratio(alpha), self.current)

    def kappa(self, n: int) -> float:
        """``kappa_n = lam^n Lambda``: the n-th cumulant of ``zeta`` per unit time (n >= 1)."""
        if isinstance(n, bool) or n < 1 or int(n) != n:
            raise ValueError(f"n must be an integer >= 1, got {n!r}")
        return self.rate * self.lam**n

    # ------------------------------------------------------------------ WKB groups
    def wkb_groups(self, alpha: float) -> dict:
        """``gauss_share = alpha D / theta``, ``lam_over_theta = lam / theta``, ``current``."""
        theta = self.theta(alpha)
        return {"gauss_share": alpha * self.D / theta, "lam_over_theta": self.lam / theta,
                "current": self.current}

    @staticmethod
    def wkb_groups_from(groups: Groups) -> dict:
        """The WKB groups straight from the groups: ``g = 1 - ratio``, ``l = ratio / I``
        (``ratio = 0``: ``g = 1``, no shot noise)."""
        if groups.ratio == 0.0:
            return {"gauss_share": 1.0, "lam_over_theta": 0.0, "current": 0.0}
        return {"gauss_share": 1.0 - groups.ratio, "lam_over_theta": groups.ratio / groups.current,
                "current": groups.current}

    @staticmethod
    def current_from(ratio: float, lam_over_theta: float) -> float | None:
        """The current ``I = ratio / (lam/theta)`` of a ratio scan at fixed ``lam/theta``
        (``None`` at ``ratio = 0``, where it does not matter)."""
        return ratio / lam_over_theta if ratio > 0 else None


def noise_from_options(options: Mapping, *, alpha: float,
                       label: Callable[[str], str] = str) -> Poisson:
    """The noise a user gave, either raw (``D``, ``lam``, ``rate``) or grouped (``theta``,
    ``ratio``, ``current``).

    Parameters
    ----------
    options : mapping
        The user's options by field name (:data:`RAW_FIELDS`, :data:`GROUP_FIELDS`); other keys
        are ignored, a value ``None`` counts as not given. Raw fields not given are 0.
    alpha : float
        Damping (needed to turn ``theta`` into ``D``).
    label : callable
        How a field is written to the user in messages (the CLI: ``lambda k: "--" + k``).

    Returns
    -------
    Poisson

    Raises
    ------
    ValueError
        Both forms or neither given, ``theta`` or ``ratio`` missing, or a value out of range;
        the message names the field.
    """
    raw = {k: options[k] for k in RAW_FIELDS if options.get(k) is not None}
    grp = {k: options[k] for k in GROUP_FIELDS if options.get(k) is not None}
    forms = f"{'/'.join(map(label, RAW_FIELDS))} or {'/'.join(map(label, GROUP_FIELDS))}"
    if raw and grp:
        given = [label(k) for k in sorted(raw) + sorted(grp)]
        raise ValueError(f"give the noise either as {forms.replace(' or ', ' or as ')}, not both "
                         f"(got {given})")
    if not (raw or grp):
        raise ValueError(f"no noise given: use {forms}")
    if grp:
        if "theta" not in grp or "ratio" not in grp:
            raise ValueError(f"{label('theta')} and {label('ratio')} are both needed (and "
                             f"{label('current')} when ratio > 0)")
        return Poisson.from_groups(Groups(grp["theta"], grp["ratio"], grp.get("current")), alpha=alpha)
    return Poisson(**raw)
