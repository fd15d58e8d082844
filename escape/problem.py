"""The immutable, validated description of one escape simulation.

Model (dimensionless, as in the paper)::

    x'' + alpha x' + U'(x) = sqrt(alpha D) xi(t) + s eta(t),   s = +1 or -1
    eta(t) = zeta(t) - I,  zeta = sum_i lam delta(t - t_i),  pulses at rate Lambda,  I = lam Lambda

``xi`` is unit white Gaussian noise. ``s = +1``: pulses of ``+lam`` push towards the barrier
(at ``x_max > x_min``) against a constant drift ``-I``; ``s = -1`` is the mirror image.

Derived groups (the paper's): effective intensity ``theta = alpha D + lam^2 Lambda`` (second
cumulant of the total noise), shot-noise share ``ratio = lam^2 Lambda / theta``, bias
``current = I = lam Lambda``. Cumulants of the shot noise: ``kappa_n = s^n Lambda lam^n``
(n >= 2; the Gaussian part adds ``alpha D`` to n = 2).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field, replace

from .potential import Cubic, Potential, potential_from_dict

__all__ = ["Problem", "SCHEMES", "PRECISIONS", "parse_sign"]

SCHEMES = ("count", "exact")
PRECISIONS = ("float32", "float64")

#: Default time step (dimensionless time units), chosen from the dt study in docs/dt_study.md:
#: at the paper's scales (w0 = 0.369, alpha = 0.5) the weak error of the noise variance is
#: ~0.025 % (T biased < 0.4 % up to S/theta = 15); keep w0 * dt <~ 0.02 for faster potentials.
DEFAULT_DT = 0.05

#: Largest mean number of pulses per step ``rate * dt`` each scheme accepts. 'exact' costs one
#: sub-step per pulse; 'count' draws one Poisson count per step at any mean, but past ~1e6
#: pulses per step the float32 kick sum loses the drift it must cancel.
MAX_PULSES_PER_STEP = {"count": 1e6, "exact": 100.0}

#: Largest velocity kick of one step each state precision represents safely. The kick enters the
#: position as ``kick * dt`` and the cubic's force as ``b x^2``, so a float32 state overflows to
#: inf, and then to NaN (``inf - inf``), once the kick nears ``sqrt(3.4e38) ~ 2e19``; a NaN
#: particle never crosses ``x_exit`` and a run would never end. The bounds leave many orders of
#: magnitude of margin (every accepted problem escapes within a step long before them).
MAX_KICK = {"float32": 1e9, "float64": 1e70}


def step_kick(alpha: float, D: float, lam: float, rate: float, dt: float) -> float:  # noqa: N803
    """A generous bound of one step's velocity kick: 10 standard deviations of the Gaussian
    increment, the pulses of a step up to 10 standard deviations of their count, and the drift."""
    mu = rate * dt
    return 10.0 * math.sqrt(alpha * D * dt) + lam * (2.0 * mu + 10.0 * math.sqrt(mu) + 1.0)


def parse_sign(value) -> int:
    """Accept ``+1, -1, '+', '-', '+1', '-1', 'plus', 'minus'``; return +1 or -1."""
    table = {"+": 1, "+1": 1, "1": 1, "plus": 1, "-": -1, "-1": -1, "minus": -1}
    if isinstance(value, str):
        key = value.strip().lower()
        if key in table:
            return table[key]
    elif isinstance(value, (int, float)) and not isinstance(value, bool) and value in (1, -1):
        return int(value)
    raise ValueError(f"sign must be +1 or -1 ('+' or '-'), got {value!r}")


def _check(name: str, value, *, lo: float | None = None, lo_open: bool = False,
           hi: float | None = None, hi_open: bool = False) -> float:
    if isinstance(value, bool):
        raise ValueError(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name} must be a finite number, got {value!r}") from None
    lo_s = "-inf" if lo is None else f"{lo:g}"
    hi_s = "inf" if hi is None else f"{hi:g}"
    rng = f"{'(' if lo_open or lo is None else '['}{lo_s}, {hi_s}{')' if hi_open or hi is None else ']'}"
    ok = math.isfinite(v)
    if ok and lo is not None:
        ok = v > lo if lo_open else v >= lo
    if ok and hi is not None:
        ok = v < hi if hi_open else v <= hi
    if not ok:
        raise ValueError(f"{name} must be finite and in {rng}, got {value!r}")
    return v


@dataclass(frozen=True)
class Problem:
    """One simulation: potential, damping, noise, integrator settings.

    Parameters
    ----------
    potential : Potential
        ``Cubic(a, b)`` (default: the paper's) or ``Washboard(tilt)``.
    alpha : float
        Damping, > 0 (paper: 0.5).
    D : float
        Gaussian noise intensity, >= 0 (the Gaussian force is ``sqrt(alpha D) xi``).
    lam : float
        Pulse amplitude ``lambda`` >= 0 (a velocity kick).
    rate : float
        Pulse rate ``Lambda`` >= 0 (pulses per unit time). ``rate > 0`` needs ``lam > 0``.
    sign : int
        +1: pulses towards the barrier; -1: away from it.
    dt : float
        Time step, in (0, 0.5].
    x_exit : float or None
        Escape is the first crossing of ``x_exit`` (must lie past the barrier top);
        ``None`` picks ``x_max + (x_max - x_min)``.
    scheme : {"count", "exact"}
        Shot noise as a Poisson count per step (the paper's) or as pulses at their own times.
    precision : {"float32", "float64"}
        Floating-point type of the particle state on the device.
    """

    potential: Potential = field(default_factory=Cubic)
    alpha: float = 0.5
    D: float = 0.0
    lam: float = 0.0
    rate: float = 0.0
    sign: int = 1
    dt: float = DEFAULT_DT
    x_exit: float | None = None
    scheme: str = "count"
    precision: str = "float32"

    def __post_init__(self):
        if not isinstance(self.potential, Potential):
            raise ValueError(f"potential must be Cubic or Washboard, got {self.potential!r}")
        s = object.__setattr__
        s(self, "alpha", _check("alpha", self.alpha, lo=0.0, lo_open=True))
        s(self, "D", _check("D", self.D, lo=0.0))
        s(self, "lam", _check("lam", self.lam, lo=0.0))
        s(self, "rate", _check("rate", self.rate, lo=0.0))
        s(self, "sign", parse_sign(self.sign))
        s(self, "dt", _check("dt", self.dt, lo=0.0, lo_open=True, hi=0.5))
        if self.rate > 0.0 and self.lam == 0.0:
            raise ValueError("lam must be > 0 when rate > 0 (pulses without amplitude)")
        if not (math.isfinite(self.theta) and self.theta > 0.0):
            raise ValueError("theta = alpha*D + lam^2*rate must be finite and > 0: give D > 0 or "
                             f"lam, rate > 0 (got theta = {self.theta!r})")
        if self.scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {SCHEMES}, got {self.scheme!r}")
        lim = MAX_PULSES_PER_STEP[self.scheme]
        if self.rate * self.dt > lim:
            raise ValueError(f"rate*dt = {self.rate * self.dt:.3g} pulses per step exceeds {lim:g} for the "
                             f"'{self.scheme}' scheme: lower rate (or dt); such noise is Gaussian "
                             "for all purposes (use D)")
        xe = self.potential.default_x_exit() if self.x_exit is None else self.x_exit
        xe = _check("x_exit", xe, lo=self.potential.x_max, lo_open=True)
        s(self, "x_exit", xe)
        if self.scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {SCHEMES}, got {self.scheme!r}")
        if self.precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {PRECISIONS}, got {self.precision!r}")
        kick = step_kick(self.alpha, self.D, self.lam, self.rate, self.dt)
        if not kick <= MAX_KICK[self.precision]:
            raise ValueError(f"noise too strong for a {self.precision} state: one step's kick reaches "
                             f"~{kick:.3g} (alpha = {self.alpha:.3g}, D = {self.D:.3g}, "
                             f"lam = {self.lam:.3g}, rate = {self.rate:.3g}, dt = {self.dt:g}: "
                             f"theta = {self.theta:.3g}), beyond "
                             f"{MAX_KICK[self.precision]:g}; the state would overflow. Such noise escapes "
                             "within one step: use a theta of the barrier's scale"
                             + (" (or precision float64)" if self.precision == "float32" else ""))

    # ----------------------------------------------------------------- constructors
    @classmethod
    def from_groups(cls, theta: float, ratio: float, current: float | None = None,
                    **kwargs) -> Problem:
        """From the paper's groups: ``theta``, shot share ``ratio = lam^2 Lambda / theta``, ``I``.

        ``alpha D = (1 - ratio) theta``, ``lam = ratio theta / I``, ``Lambda = I^2 / (ratio theta)``.
        ``ratio = 0`` is pure Gaussian noise (``current`` is then ignored); ``ratio = 1`` is
        pure Poisson noise. Other keywords go to ``Problem``.
        """
        theta = _check("theta", theta, lo=0.0, lo_open=True)
        ratio = _check("ratio", ratio, lo=0.0, hi=1.0)
        alpha = _check("alpha", kwargs.pop("alpha", 0.5), lo=0.0, lo_open=True)
        D = (1.0 - ratio) * theta / alpha  # noqa: N806 - the paper's symbol
        if ratio < 1.0 and not (math.isfinite(D) and D >= sys.float_info.min):
            # overflow, or a subnormal D that no longer carries theta to full precision
            raise ValueError(f"alpha = {alpha!r} does not suit theta = {theta!r}: D = (1 - ratio) theta / "
                             f"alpha = {D!r} over- or underflows; use moderate magnitudes")
        if ratio == 0.0:
            return cls(alpha=alpha, D=D, lam=0.0, rate=0.0, **kwargs)
        if current is None:
            raise ValueError("current must be given (finite, > 0) when ratio > 0")
        current = _check("current", current, lo=0.0, lo_open=True)
        lam = ratio * theta / current
        shot = ratio * theta
        rate = current * current / shot if shot > 0.0 else math.inf
        for name, v in (("theta", lam), ("current", rate)):
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name}: theta = {theta!r}, ratio = {ratio!r}, current = {current!r} give "
                                 f"lam = {lam!r}, rate = {rate!r}; use moderate magnitudes")
        try:
            return cls(alpha=alpha, D=D, lam=lam, rate=rate, **kwargs)
        except ValueError as exc:
            if str(exc).startswith(("rate", "lam", "theta", "D ")):
                given = f"theta, ratio, current = {theta!r}, {ratio!r}, {current!r}"
                raise ValueError(f"{given}: {exc}") from None
            raise

    @classmethod
    def pure_poisson(cls, theta: float, current: float, **kwargs) -> Problem:
        """Pure shot noise (``D = 0``): ``lam = theta / I``, ``Lambda = I^2 / theta``."""
        return cls.from_groups(theta, 1.0, current, **kwargs)

    def replace(self, **changes) -> Problem:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    # ----------------------------------------------------------------- derived
    @property
    def theta(self) -> float:
        """Effective intensity ``alpha D + lam^2 Lambda``."""
        return self.alpha * self.D + self.lam * self.lam * self.rate

    @property
    def current(self) -> float:
        """Bias ``I = lam Lambda`` removed from the pulse train."""
        return self.lam * self.rate

    @property
    def ratio(self) -> float:
        """Shot-noise share ``lam^2 Lambda / theta`` in [0, 1]."""
        return self.lam * self.lam * self.rate / self.theta

    @property
    def x_min(self) -> float:
        return self.potential.x_min

    @property
    def x_max(self) -> float:
        return self.potential.x_max

    @property
    def delta_U(self) -> float:  # noqa: N802
        return self.potential.delta_U

    def cumulant(self, n: int) -> float:
        """n-th cumulant rate of the total noise force ``sqrt(alpha D) xi + s eta``.

        ``kappa_1 = 0``, ``kappa_2 = theta``, ``kappa_n = s^n Lambda lam^n`` for n >= 3.
        """
        if n < 1 or int(n) != n:
            raise ValueError(f"n must be an integer >= 1, got {n!r}")
        if n == 1:
            return 0.0
        if n == 2:
            return self.theta
        return float(self.sign**n) * self.rate * self.lam**n

    @property
    def wkb_groups(self) -> dict:
        """The groups the WKB action depends on: alpha, alpha D/theta, lam/theta, I, sign."""
        return {
            "alpha": self.alpha,
            "gauss_share": self.alpha * self.D / self.theta,
            "lam_over_theta": self.lam / self.theta,
            "current": self.current,
            "sign": self.sign,
        }

    # ----------------------------------------------------------------- (de)serialise
    def to_dict(self) -> dict:
        """Plain dict (JSON/HDF5-attribute friendly); ``Problem.from_dict`` inverts it."""
        return {
            "potential": self.potential.to_dict(),
            "alpha": self.alpha,
            "D": self.D,
            "lam": self.lam,
            "rate": self.rate,
            "sign": self.sign,
            "dt": self.dt,
            "x_exit": self.x_exit,
            "scheme": self.scheme,
            "precision": self.precision,
        }

    @classmethod
    def from_dict(cls, d: dict) -> Problem:
        d = dict(d)
        pot = d.pop("potential", None)
        pot = Cubic() if pot is None else (pot if isinstance(pot, Potential) else potential_from_dict(pot))
        unknown = set(d) - {f for f in cls.__dataclass_fields__ if f != "potential"}
        if unknown:
            raise ValueError(f"unknown problem field(s): {sorted(unknown)}")
        return cls(potential=pot, **d)
