"""A current-biased Josephson junction (RCSJ) and its noise source, in SI units, and the one map
between it and the dimensionless :class:`~escape.problem.Problem` (derivation: docs/junction.md).

The RCSJ model of a junction of critical current ``Ic``, capacitance ``C``, shunt ``R`` at
temperature ``T``, carrying the mean current ``s Ic`` and a noise current ``i_N(t)`` of mean
``sign * I_N``::

    (hbar C / 2e) phi'' + (hbar / 2e R) phi' + Ic sin(phi) = s Ic + [i_N(t) - sign I_N] + i_R(t)

(``i_R``: the shunt's Johnson noise, ``<i_R(t) i_R(t')> = (2 k_B T / R) delta(t - t')``). With
``tau = omega_p0 t``, ``omega_p0 = sqrt(2 e Ic / (hbar C))`` and ``x = phi - pi/2`` it is the
package's model ``x'' + alpha x' + U'(x) = sqrt(alpha D) xi + sign (zeta - I)`` with

- ``U = sin x - s x`` (:class:`~escape.potential.Washboard`, ``tilt = s``; energies in units of
  ``E_J = hbar Ic / 2e``), or near ``s -> 1`` the cubic ``(1 - s) x - x^3/6``
  (:class:`~escape.potential.Cubic`, ``a = 1 - s``, ``b = 1/2``), in the same units;
- ``alpha = 1/Q0``, ``Q0 = omega_p0 R C``;
- ``D = 2 k_B T / E_J`` (the temperature ``kT = D/2`` in units of ``E_J``);
- pulses of charge ``q = charge * e`` kick the velocity by ``lam = q omega_p0 / Ic``; their
  rate (the law's ``rate``) is set by the mean ``I = I_N / Ic = kappa_1`` of the law.

``s`` (``bias``) is the *whole* mean current through the junction over ``Ic``, the noise
source's mean included: the model's drift ``-sign I`` removes the pulses' mean, so the washboard
is tilted by the sum. A bias source in parallel with the noise source then delivers
``s Ic - sign I_N`` (:attr:`Junction.source_bias`). The noise current is assumed to flow through
the junction whole (no current divider).

Times map back as ``t = tau / omega_p0``, rates as ``Gamma = omega_p0 / T``, currents as ``I =
i Ic``. This module imports neither Warp nor the WKB solvers.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

from scipy import constants

from ._checks import check_number
from .laws import LAWS, check_law_options, law_class, noise_from_options
from .potential import Cubic, Potential, Washboard
from .problem import Problem, parse_sign

__all__ = ["Junction", "E_CHARGE", "HBAR", "K_B", "POTENTIALS", "josephson_energy", "plasma_frequency"]

#: The elementary charge (C), reduced Planck constant (J s) and Boltzmann constant (J/K), CODATA
#: through SciPy.
E_CHARGE, HBAR, K_B = constants.e, constants.hbar, constants.k
#: The potentials a junction maps to.
POTENTIALS = ("washboard", "cubic")
#: The cubic of the leading order about the washboard's inflection point: ``U = (1 - s) x - b x^3/3``.
CUBIC_B = 0.5


def josephson_energy(Ic: float) -> float:  # noqa: N803
    """``E_J = hbar Ic / 2e`` (J); ``E_J / k_B = 23.837 K`` per uA."""
    return HBAR * Ic / (2.0 * E_CHARGE)


def plasma_frequency(Ic: float, C: float) -> float:  # noqa: N803
    """``omega_p0 = sqrt(2 e Ic / (hbar C))`` (rad/s), the zero-bias plasma frequency."""
    return math.sqrt(2.0 * E_CHARGE * Ic / (HBAR * C))


def _label(name: str) -> str:
    """The junction's noise options as the user writes them (the law fields of escape.laws)."""
    return name


@dataclass(frozen=True, kw_only=True)
class Junction:
    """A current-biased junction and its noise source (SI units), validated.

    Parameters
    ----------
    Ic : float
        Critical current (A), > 0.
    C : float
        Capacitance (F), > 0.
    T : float
        Temperature of the shunt (K), >= 0 (its Johnson noise is the Gaussian noise ``D``).
    bias : float
        ``s``: the mean current through the junction over ``Ic``, in ``(0, 1)`` (the noise
        source's mean included: module docstring).
    R : float or None
        Shunt resistance (Ohm), > 0; give ``R`` or ``Q``, not both.
    Q : float or None
        Quality factor ``Q0 = omega_p0 R C`` at zero bias, > 0 (``Q(s) = Q0 (1 - s^2)^(1/4)``).
    noise_current : float
        ``I_N`` (A), >= 0: the mean current of the noise source (0: no noise source).
    noise : str
        Its law (:data:`escape.laws.LAWS`): ``poisson`` (a tunnel junction: electrons at
        random, Fano factor ``charge``), ``bipoisson`` (pulses of both signs, ``back_ratio`` =
        backward/forward rate), ``exponential`` (charges exponentially distributed with mean
        ``charge``), ``binomial`` (a channel of transmission ``transmission``: attempts on a
        clock, each passing a charge with that probability).
    charge : float
        The pulse charge in units of ``e`` (the mean charge for ``exponential``), > 0.
    back_ratio : float or None
        ``bipoisson``: ``q`` in ``[0, 1)``.
    transmission : float or None
        ``binomial``: ``tau`` in ``(0, 1)``.
    sign : int
        +1: the noise current flows along the bias (towards the barrier); -1: against it.
    """

    Ic: float
    C: float
    T: float
    bias: float
    R: float | None = None
    Q: float | None = None
    noise_current: float = 0.0
    noise: str = "poisson"
    charge: float = 1.0
    back_ratio: float | None = None
    transmission: float | None = None
    sign: int = 1

    def __post_init__(self):
        s = object.__setattr__
        s(self, "Ic", check_number("Ic (A)", self.Ic, lo=0.0, lo_open=True))
        s(self, "C", check_number("C (F)", self.C, lo=0.0, lo_open=True))
        s(self, "T", check_number("T (K)", self.T, lo=0.0))
        s(self, "bias", check_number("bias = I_b/Ic", self.bias, lo=0.0, lo_open=True, hi=1.0, hi_open=True))
        if (self.R is None) == (self.Q is None):
            raise ValueError("give the damping as R (Ohm) or as Q (= omega_p0 R C), one of them")
        for name, unit in (("R", "Ohm"), ("Q", "")):
            if getattr(self, name) is not None:
                s(self, name, check_number(f"{name}{f' ({unit})' if unit else ''}", getattr(self, name),
                                           lo=0.0, lo_open=True))
        s(self, "noise_current", check_number("noise_current (A)", self.noise_current, lo=0.0))
        law_class(self.noise, label=_label)
        given = [k for k in ("back_ratio", "transmission") if getattr(self, k) is not None]
        check_law_options(self.noise, given, label=_label)
        s(self, "charge", check_number("charge (e)", self.charge, lo=0.0, lo_open=True))
        s(self, "sign", parse_sign(self.sign))
        if self.T == 0.0 and self.noise_current == 0.0:
            raise ValueError("no noise: give T > 0 or a noise_current > 0")
        for k in ("omega_p0", "Q0", "resistance", "lam") + (("kT",) if self.T > 0 else ()):
            if not (math.isfinite(getattr(self, k)) and getattr(self, k) > 0):
                raise ValueError(f"{k} = {getattr(self, k)!r} over- or underflows for {self!r}: "
                                 "use physical magnitudes")
        try:
            self.problem()  # the noise law's own checks, and the simulator's
        except ValueError as exc:
            raise ValueError(f"the junction's dimensionless problem is refused: {exc}") from None

    # ---------------------------------------------------------------- scales
    @property
    def omega_p0(self) -> float:
        """Plasma frequency at zero bias (rad/s): the unit of inverse model time."""
        return plasma_frequency(self.Ic, self.C)

    @property
    def time_unit(self) -> float:
        """``1 / omega_p0`` (s): one unit of model time."""
        return 1.0 / self.omega_p0

    @property
    def E_J(self) -> float:  # noqa: N802
        """Josephson energy ``hbar Ic / 2e`` (J): the unit of energy."""
        return josephson_energy(self.Ic)

    @property
    def E_J_over_k(self) -> float:  # noqa: N802
        """``E_J / k_B`` (K)."""
        return self.E_J / K_B

    @property
    def Q0(self) -> float:  # noqa: N802
        """Quality factor at zero bias, ``omega_p0 R C``."""
        return self.Q if self.Q is not None else self.omega_p0 * self.R * self.C

    @property
    def resistance(self) -> float:
        """Shunt resistance (Ohm), given or from ``Q``."""
        return self.R if self.R is not None else self.Q / (self.omega_p0 * self.C)

    @property
    def omega_p(self) -> float:
        """Plasma frequency at the bias, ``omega_p0 (1 - s^2)^(1/4)`` (rad/s)."""
        return self.omega_p0 * (1.0 - self.bias**2) ** 0.25

    @property
    def Q_bias(self) -> float:  # noqa: N802
        """Quality factor at the bias, ``omega_p R C = Q0 (1 - s^2)^(1/4)``."""
        return self.Q0 * (1.0 - self.bias**2) ** 0.25

    @property
    def alpha(self) -> float:
        """Damping of the model, ``1/Q0``."""
        return 1.0 / self.Q0

    @property
    def kT(self) -> float:  # noqa: N802
        """``k_B T / E_J``: the temperature in model units (``D/2``)."""
        return K_B * self.T / self.E_J

    @property
    def D(self) -> float:  # noqa: N802
        """The Gaussian intensity ``2 k_B T / E_J``."""
        return 2.0 * self.kT

    @property
    def delta_U(self) -> float:  # noqa: N802
        """The washboard's barrier ``2 E_J [sqrt(1 - s^2) - s arccos s]`` (J)."""
        return self.E_J * self.washboard().delta_U

    @property
    def delta_U_cubic(self) -> float:  # noqa: N802
        """The cubic's barrier ``(4 sqrt(2)/3) E_J (1 - s)^(3/2)`` (J), the leading order of
        :attr:`delta_U` (relative error ``(1 - s)/20``)."""
        return self.E_J * self.cubic().delta_U

    @property
    def delta_U_over_kT(self) -> float:  # noqa: N802
        """``DeltaU / k_B T`` of the washboard (``inf`` at ``T = 0``)."""
        return self.delta_U / (K_B * self.T) if self.T > 0 else math.inf

    @property
    def delta_U_cubic_over_kT(self) -> float:  # noqa: N802
        return self.delta_U_cubic / (K_B * self.T) if self.T > 0 else math.inf

    @property
    def source_bias(self) -> float:
        """The current (A) a bias source beside the noise source delivers: ``s Ic - sign I_N``."""
        return self.bias * self.Ic - self.sign * self.noise_current

    @property
    def retrapping_bias(self) -> float:
        """``4 / (pi Q0)``: below this bias a junction that escaped is retrapped (the running
        state's dissipation exceeds the drive; Stewart-McCumber, valid for ``Q0 >> 1``), and an
        escape is not a switch."""
        return 4.0 / (math.pi * self.Q0)

    # ---------------------------------------------------------------- the map
    def washboard(self) -> Washboard:
        return Washboard(tilt=self.bias)

    def cubic(self) -> Cubic:
        """The cubic of the leading order about the inflection point (``a = 1 - s``, ``b = 1/2``)."""
        return Cubic(a=1.0 - self.bias, b=CUBIC_B)

    def potential(self, name: str = "washboard") -> Potential:
        if name not in POTENTIALS:
            raise ValueError(f"potential must be one of {POTENTIALS}, got {name!r}")
        return self.washboard() if name == "washboard" else self.cubic()

    @property
    def lam(self) -> float:
        """Velocity kick of one pulse, ``charge e omega_p0 / Ic``."""
        return self.charge * E_CHARGE * self.omega_p0 / self.Ic

    def noise_law(self):
        """The noise of the model (``Poisson``, ``BiPoisson``, ...): ``D`` and the pulses."""
        if self.noise_current == 0.0:
            return LAWS["poisson"](D=self.D)
        opts = {"noise": self.noise, "back_ratio": self.back_ratio, "transmission": self.transmission}
        unit = noise_from_options({**opts, "lam": self.lam, "rate": 1.0}, alpha=self.alpha, label=_label)
        rate = (self.noise_current / self.Ic) / unit.current  # kappa_1 = lam rate c_1 = I_N / Ic
        return noise_from_options({**opts, "D": self.D, "lam": self.lam, "rate": rate}, alpha=self.alpha,
                                  label=_label)

    def problem(self, potential: str = "washboard", **kwargs) -> Problem:
        """The dimensionless problem (washboard or cubic); ``kwargs``: the integrator's fields
        (``dt``, ``x_exit``, ``scheme``, ``precision``)."""
        return Problem.from_noise(self.noise_law(), potential=self.potential(potential), alpha=self.alpha,
                                  sign=self.sign, **kwargs)

    @classmethod
    def from_problem(cls, problem: Problem, *, Ic: float, C: float) -> Junction:  # noqa: N803
        """The junction of ``Ic`` and ``C`` whose :meth:`problem` is ``problem`` (a washboard, or
        a cubic with ``b = 1/2``): the inverse map (the damping comes back as ``Q``)."""
        pot = problem.potential
        if isinstance(pot, Washboard):
            s = pot.tilt
        elif isinstance(pot, Cubic) and pot.b == CUBIC_B:
            s = 1.0 - pot.a
        else:
            raise ValueError(f"a junction maps to a washboard or a cubic with b = {CUBIC_B}, got {pot!r}")
        ic = check_number("Ic (A)", Ic, lo=0.0, lo_open=True)
        w = plasma_frequency(ic, check_number("C (F)", C, lo=0.0, lo_open=True))
        e_j = josephson_energy(ic)
        kw = {"Ic": ic, "C": C, "bias": s, "Q": 1.0 / problem.alpha, "T": problem.D * e_j / (2.0 * K_B),
              "sign": problem.sign}
        if problem.rate > 0:
            kw.update(noise_current=problem.current * ic, charge=problem.lam * ic / (E_CHARGE * w))
            if problem.law != "poisson":
                kw["noise"] = problem.law
                opt = LAWS[problem.law].shape_option
                if opt:
                    kw[opt] = problem.shape
        return cls(**kw)

    # ---------------------------------------------------------------- units back
    def to_seconds(self, t):
        """Model time to seconds: ``t / omega_p0``."""
        return t / self.omega_p0

    def to_rate(self, rate):
        """A rate per model time unit (``1/T``) to s^-1: ``rate omega_p0``."""
        return rate * self.omega_p0

    def to_amperes(self, current):
        """A current in units of ``Ic`` (a bias, the model's ``current``) to A."""
        return current * self.Ic

    # ---------------------------------------------------------------- (de)serialise
    def replace(self, **changes) -> Junction:
        """A copy with some fields changed (validated again); ``R`` drops ``Q`` and vice versa."""
        if "R" in changes and "Q" not in changes:
            changes["Q"] = None
        elif "Q" in changes and "R" not in changes:
            changes["R"] = None
        return replace(self, **changes)

    def to_dict(self) -> dict:
        """The fields given (``R`` or ``Q``; the law's options only for its law); ``from_dict``
        inverts it exactly."""
        d = {k: v for k, v in asdict(self).items() if v is not None}
        if self.noise == "poisson":
            d.pop("noise")
        return d

    @classmethod
    def from_dict(cls, d) -> Junction:
        d = dict(d)
        unknown = set(d) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f"unknown junction field(s) {sorted(unknown)} (allowed: "
                             f"{sorted(cls.__dataclass_fields__)})")
        missing = [k for k in ("Ic", "C", "T", "bias") if k not in d]
        if missing:
            raise ValueError(f"junction field(s) {missing} missing (Ic in A, C in F, T in K, bias = I_b/Ic)")
        return cls(**d)

    def describe(self) -> dict:
        """The scales and the barrier, in SI units and in units of ``E_J`` (for output)."""
        return {"omega_p0": self.omega_p0, "omega_p": self.omega_p, "f_p": self.omega_p / (2.0 * math.pi),
                "time_unit_s": self.time_unit, "Q0": self.Q0, "Q": self.Q_bias, "R": self.resistance,
                "E_J": self.E_J, "E_J_over_k": self.E_J_over_k, "kT_over_E_J": self.kT,
                "delta_U_over_E_J": self.washboard().delta_U, "delta_U_over_kT": self.delta_U_over_kT,
                "delta_U_cubic_over_kT": self.delta_U_cubic_over_kT, "source_bias": self.source_bias,
                "retrapping_bias": self.retrapping_bias}
