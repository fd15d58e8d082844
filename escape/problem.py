"""The immutable, validated description of one escape simulation.

Model (dimensionless, as in the paper)::

    x'' + alpha x' + U'(x) = sqrt(alpha D) xi(t) + s eta(t),   s = +1 or -1
    eta(t) = zeta(t) - I,  zeta = sum_i lam delta(t - t_i),  pulses at rate Lambda,  I = lam Lambda

``xi`` is unit white Gaussian noise. ``s = +1``: pulses of ``+lam`` push towards the barrier
(at ``x_max > x_min``) against a constant drift ``-I``; ``s = -1`` is the mirror image.

The noise (its law, raw parameters ``D, lam, rate`` and the law's ``rate_back`` or
``transmission``, the map to and from the paper's groups ``theta, ratio, current`` and the law's
shape, the cumulants) is described by :mod:`escape.laws`; a ``Problem`` holds its law object
(:attr:`Problem.noise`, built and validated once) and stores the law's raw fields, flat; other
laws than Poisson change the pulses (``law``), never ``sign`` (which multiplies every amplitude) or
the drift (which removes ``kappa_1``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from ._checks import check_number as _check
from .laws import EXTRA_FIELDS, check_law_options, law_class, law_field, noise_from_options
from .potential import Cubic, Potential, potential_from_dict

__all__ = ["Problem", "SCHEMES", "PRECISIONS", "DEFAULT_ALPHA", "DEFAULT_DT", "parse_sign"]

SCHEMES = ("count", "exact")
PRECISIONS = ("float32", "float64")

#: Default damping (the paper's).
DEFAULT_ALPHA = 0.5
#: Default time step (dimensionless time units), chosen from the dt study in docs/dt_study.md
#: (its weak error at the paper's scales is there); keep ``w0 * dt`` as small for faster
#: potentials.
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
    increment, the pulses of a step up to 10 standard deviations of their count, and the drift.

    ``lam`` is the largest amplitude of a pulse (for random amplitudes a bound that holds with
    overwhelming probability), ``rate`` the events per unit time."""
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


class _LawGroup:
    """A read-only group of a ``Problem`` that its noise law computes: ``problem.noise.<name>``,
    called with the problem's ``alpha`` where the group depends on the Gaussian part
    (``with_alpha``). One definition for ``theta``, ``current``, ``ratio`` and ``shape``."""

    def __init__(self, doc: str, *, with_alpha: bool = False):
        self.__doc__ = doc
        self.with_alpha = with_alpha

    def __set_name__(self, owner, name):
        self.name = name

    def __get__(self, obj, objtype=None) -> float:
        if obj is None:
            return self
        value = getattr(obj.noise, self.name)
        return value(obj.alpha) if self.with_alpha else value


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
    law : {"poisson", "bipoisson", "exponential", "binomial"}
        The shot-noise law (:data:`escape.laws.LAWS`): ``lam`` is the pulse amplitude (the mean
        amplitude for ``exponential``), ``rate`` the pulse rate (the forward rate ``L_f`` for
        ``bipoisson``, the attempt frequency ``f`` for ``binomial``).
    rate_back : float
        ``bipoisson`` only (else 0): the backward rate ``L_b`` of pulses ``-lam``, ``< rate``.
    transmission : float
        ``binomial`` only (else 0): the probability ``tau`` in ``(0, 1)`` of a pulse per attempt.
    """

    potential: Potential = field(default_factory=Cubic)
    alpha: float = DEFAULT_ALPHA
    D: float = 0.0
    lam: float = 0.0
    rate: float = 0.0
    sign: int = 1
    dt: float = DEFAULT_DT
    x_exit: float | None = None
    scheme: str = "count"
    precision: str = "float32"
    law: str = "poisson"
    rate_back: float = 0.0
    transmission: float = 0.0

    def __post_init__(self):
        if not isinstance(self.potential, Potential):
            raise ValueError(f"potential must be Cubic or Washboard, got {self.potential!r}")
        s = object.__setattr__
        s(self, "alpha", _check("alpha", self.alpha, lo=0.0, lo_open=True))
        cls = law_class(self.law, label=law_field)
        check_law_options(cls.name, [k for k in EXTRA_FIELDS if getattr(self, k) != 0.0], label=law_field)
        noise = self._make_noise(cls)
        for name, v in noise.raw().items():
            s(self, name, v)
        s(self, "_noise", noise)  # the law object, once (not a field: to_dict stays flat)
        s(self, "sign", parse_sign(self.sign))
        s(self, "dt", _check("dt", self.dt, lo=0.0, lo_open=True, hi=0.5))
        if not (math.isfinite(self.theta) and self.theta > 0.0):
            raise ValueError("theta = alpha*D + lam^2*rate must be finite and > 0: give D > 0 or "
                             f"lam, rate > 0 (got {self._noise_text()})")
        if self.scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {SCHEMES}, got {self.scheme!r}")
        lim = MAX_PULSES_PER_STEP[self.scheme]
        if noise.pulse_rate * self.dt > lim:
            raise ValueError(f"rate*dt = {noise.pulse_rate * self.dt:.3g} pulses per step exceeds {lim:g} "
                             "for the "
                             f"'{self.scheme}' scheme ({self._noise_text()}): lower rate (or dt); such "
                             "noise is Gaussian for all purposes (use D)")
        xe = self.potential.default_x_exit() if self.x_exit is None else self.x_exit
        xe = _check("x_exit", xe, lo=self.potential.x_max, lo_open=True)
        s(self, "x_exit", xe)
        if self.precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {PRECISIONS}, got {self.precision!r}")
        kick = step_kick(self.alpha, self.D, self.lam * noise.amplitude_bound,
                         noise.pulse_rate, self.dt)
        if not kick <= MAX_KICK[self.precision]:
            raise ValueError(f"noise too strong for a {self.precision} state: one step's kick reaches "
                             f"~{kick:.3g} (alpha = {self.alpha:.3g}, dt = {self.dt:g}, "
                             f"{self._noise_text()}), beyond "
                             f"{MAX_KICK[self.precision]:g}; the state would overflow. Such noise escapes "
                             "within one step: use a theta of the barrier's scale"
                             + (" (or precision float64)" if self.precision == "float32" else ""))

    def _noise_text(self) -> str:
        """The noise in both forms (raw and grouped), for messages."""
        theta = self.theta
        ratio = self.ratio if theta > 0.0 else math.nan
        law = "" if self.law == "poisson" else f"law {self.law}, "
        extra = "".join(f", {k} = {getattr(self, k):.3g}" for k in self._noise.extra_fields)
        return (f"{law}D = {self.D:.3g}, lam = {self.lam:.3g}, rate = {self.rate:.3g}{extra}: "
                f"theta = {theta:.3g}, ratio = {ratio:.3g}, current = {self.current:.3g}")

    def _make_noise(self, cls):
        return cls(self.D, self.lam, self.rate, **{k: getattr(self, k) for k in cls.extra_fields})

    # ----------------------------------------------------------------- constructors
    @classmethod
    def from_noise(cls, noise, **kwargs) -> Problem:
        """From a noise law (:mod:`escape.laws`: ``Poisson``, ``BiPoisson``, ``Exponential``,
        ``Binomial``); other keywords go to ``Problem``."""
        law = {} if noise.name == "poisson" else {"law": noise.name}
        return cls(**noise.raw(), **law, **kwargs)

    @classmethod
    def from_groups(cls, theta: float, ratio: float, current: float | None = None, *,
                    law: str = "poisson", back_ratio: float | None = None,
                    transmission: float | None = None, **kwargs) -> Problem:
        """From the paper's groups: ``theta``, shot share ``ratio = kappa_2 / theta``, ``I =
        kappa_1`` and the law's shape (the map is the law's ``from_groups`` in :mod:`escape.laws`).

        ``ratio = 0`` is pure Gaussian noise (``current`` is then ignored); ``ratio = 1`` is
        pure shot noise. ``back_ratio`` (``q = L_b/L_f`` in ``[0, 1)``) is the shape of
        ``law="bipoisson"``, ``transmission`` (``tau`` in ``(0, 1)``) that of ``"binomial"``.
        Other keywords go to ``Problem``.
        """
        alpha = kwargs.pop("alpha", DEFAULT_ALPHA)
        options = {"noise": law, "theta": theta, "ratio": ratio, "current": current,
                   "back_ratio": back_ratio, "transmission": transmission}
        noise = noise_from_options(options, alpha=alpha, label=law_field)
        return cls.from_noise(noise, alpha=alpha, **kwargs)

    @classmethod
    def pure_poisson(cls, theta: float, current: float, **kwargs) -> Problem:
        """Pure shot noise (``D = 0``): ``lam = theta / I``, ``Lambda = I^2 / theta``."""
        return cls.from_groups(theta, 1.0, current, **kwargs)

    def replace(self, **changes) -> Problem:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    # ----------------------------------------------------------------- derived
    @property
    def noise(self):
        """The noise law (``Poisson``, ``BiPoisson``, ...: :mod:`escape.laws`) with this problem's
        raw fields, built and validated once by the constructor."""
        return self._noise

    theta = _LawGroup("Effective intensity ``alpha D + kappa_2``.", with_alpha=True)
    current = _LawGroup("Bias ``I = kappa_1`` removed from the pulse train.")
    ratio = _LawGroup("Shot-noise share ``kappa_2 / theta`` in [0, 1].", with_alpha=True)
    shape = _LawGroup("The law's shape: ``q = rate_back/rate`` (bipoisson), ``tau`` (binomial), else 0.")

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

        ``kappa_1 = 0``, ``kappa_2 = theta``, ``kappa_n = s^n kappa_n(zeta)`` for n >= 3 (the law's
        cumulants, :mod:`escape.laws`).
        """
        if n < 1 or int(n) != n:
            raise ValueError(f"n must be an integer >= 1, got {n!r}")
        if n == 1:
            return 0.0
        if n == 2:
            return self.theta
        return float(self.sign**n) * self.noise.kappa(n)

    @property
    def wkb_groups(self) -> dict:
        """The groups the WKB action depends on: alpha, alpha D/theta, lam/theta, I, sign (and
        law, shape for the laws other than Poisson)."""
        return {"alpha": self.alpha, **self.noise.wkb_groups(self.alpha), "sign": self.sign}

    # ----------------------------------------------------------------- (de)serialise
    def to_dict(self) -> dict:
        """Plain dict (JSON/HDF5-attribute friendly); ``Problem.from_dict`` inverts it."""
        d = {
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
        if self.law != "poisson":  # Poisson dicts (and archives) as before the other laws
            d.update(law=self.law, rate_back=self.rate_back, transmission=self.transmission)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> Problem:
        d = dict(d)
        pot = d.pop("potential", None)
        pot = Cubic() if pot is None else (pot if isinstance(pot, Potential) else potential_from_dict(pot))
        unknown = set(d) - {f for f in cls.__dataclass_fields__ if f != "potential"}
        if unknown:
            raise ValueError(f"unknown problem field(s): {sorted(unknown)}")
        return cls(potential=pot, **d)
