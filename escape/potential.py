"""Potentials U(x) of the detector (host side; the device twin is ``escape.kernels.potentials``).

Each potential is a small immutable class that carries its own facts: ``U``, ``dU``, ``d2U``
(NumPy-vectorised), the well bottom ``x_min``, the barrier top ``x_max`` and the barrier
height ``delta_U = U(x_max) - U(x_min)``. ``kind`` and ``params`` are what the Warp kernels
receive (see ``kernels/potentials.py``, which must implement the same formulas; the tests
compare both).

All quantities are dimensionless, as in the paper: the equation of motion is
``x'' + alpha x' + U'(x) = noise``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ._checks import check_number

__all__ = ["Potential", "Cubic", "Washboard", "potential_from_dict"]


def _finite_positive(name: str, value: float) -> float:
    return check_number(name, value, lo=0.0, lo_open=True)


def _check_geometry(pot: Potential, names: str) -> None:
    """Reject parameters whose extrema or barrier are not finite positive numbers."""
    try:
        ok = all(math.isfinite(v) for v in (pot.x_min, pot.x_max, pot.delta_U, pot.omega0, pot.omega_b))
        ok = ok and pot.delta_U > 0.0 and pot.x_max > pot.x_min
    except (OverflowError, ValueError, ZeroDivisionError):
        ok = False
    if not ok:
        raise ValueError(f"{names}: the potential has no finite barrier for these values ({pot!r}); "
                         "use moderate magnitudes (e.g. 1e-12 .. 1e12)")


@dataclass(frozen=True)
class Potential:
    """Base class: a one-well-and-barrier potential."""

    kind: ClassVar[int] = -1
    name: ClassVar[str] = ""

    # --- to be provided by subclasses -------------------------------------------------
    def U(self, x):  # noqa: N802 - physics notation
        raise NotImplementedError

    def dU(self, x):  # noqa: N802
        raise NotImplementedError

    def d2U(self, x):  # noqa: N802
        raise NotImplementedError

    def d3U(self, x):  # noqa: N802
        raise NotImplementedError

    @property
    def x_min(self) -> float:
        raise NotImplementedError

    @property
    def x_max(self) -> float:
        raise NotImplementedError

    @property
    def params(self) -> tuple[float, float]:
        """The two numbers the device code receives (see ``kernels/potentials.py``)."""
        raise NotImplementedError

    # --- derived ------------------------------------------------------------------------
    @property
    def delta_U(self) -> float:  # noqa: N802
        """Barrier height U(x_max) - U(x_min) > 0."""
        return float(self.U(self.x_max) - self.U(self.x_min))

    @property
    def omega0(self) -> float:
        """Angular frequency of small oscillations at the well bottom, sqrt(U''(x_min))."""
        return math.sqrt(float(self.d2U(self.x_min)))

    @property
    def omega_b(self) -> float:
        """Barrier frequency sqrt(-U''(x_max))."""
        return math.sqrt(-float(self.d2U(self.x_max)))

    def default_x_exit(self) -> float:
        """Exit point well past the barrier: x_max + (x_max - x_min)."""
        return 2.0 * self.x_max - self.x_min

    def to_dict(self) -> dict:
        raise NotImplementedError


@dataclass(frozen=True)
class Cubic(Potential):
    """Cubic potential ``U = a x - b x^3 / 3`` (paper's defaults ``a = 0.0093101, b = 0.4965``).

    Minimum at ``-sqrt(a/b)``, barrier top at ``+sqrt(a/b)``,
    ``delta_U = (4/3) sqrt(a^3 / b)``.
    """

    a: float = 0.0093101
    b: float = 0.4965
    kind: ClassVar[int] = 0
    name: ClassVar[str] = "cubic"

    def __post_init__(self):
        object.__setattr__(self, "a", _finite_positive("potential.a", self.a))
        object.__setattr__(self, "b", _finite_positive("potential.b", self.b))
        _check_geometry(self, "potential.a, potential.b")

    def U(self, x):  # noqa: N802
        x = np.asarray(x, dtype=float)
        return self.a * x - self.b * x**3 / 3.0

    def dU(self, x):  # noqa: N802
        x = np.asarray(x, dtype=float)
        return self.a - self.b * x**2

    def d2U(self, x):  # noqa: N802
        x = np.asarray(x, dtype=float)
        return -2.0 * self.b * x

    def d3U(self, x):  # noqa: N802
        x = np.asarray(x, dtype=float)
        return np.full_like(x, -2.0 * self.b)

    @property
    def x_min(self) -> float:
        return -math.sqrt(self.a / self.b)

    @property
    def x_max(self) -> float:
        return math.sqrt(self.a / self.b)

    @property
    def delta_U(self) -> float:  # noqa: N802
        return 4.0 / 3.0 * self.a * math.sqrt(self.a / self.b)

    @property
    def params(self) -> tuple[float, float]:
        return (self.a, self.b)

    def to_dict(self) -> dict:
        return {"name": self.name, "a": self.a, "b": self.b}


@dataclass(frozen=True)
class Washboard(Potential):
    """Tilted washboard ``U = sin x - tilt * x`` with ``0 < tilt < 1`` (paper: 0.99065).

    ``U' = cos x - tilt``: the well bottom is ``-arccos(tilt)``, the barrier top
    ``+arccos(tilt)``; ``delta_U = 2 (sqrt(1 - tilt^2) - tilt arccos(tilt))``.
    """

    tilt: float = 0.99065
    kind: ClassVar[int] = 1
    name: ClassVar[str] = "washboard"

    def __post_init__(self):
        try:
            tilt = float(self.tilt) if not isinstance(self.tilt, bool) else math.nan
        except (TypeError, ValueError, OverflowError):
            tilt = math.nan
        if not math.isfinite(tilt) or not (0.0 < tilt < 1.0):
            raise ValueError(
                f"potential.tilt must lie in (0, 1) for the washboard to have a barrier, got {self.tilt!r}"
            )
        object.__setattr__(self, "tilt", tilt)
        _check_geometry(self, "potential.tilt")

    def U(self, x):  # noqa: N802
        x = np.asarray(x, dtype=float)
        return np.sin(x) - self.tilt * x

    def dU(self, x):  # noqa: N802
        x = np.asarray(x, dtype=float)
        return np.cos(x) - self.tilt

    def d2U(self, x):  # noqa: N802
        x = np.asarray(x, dtype=float)
        return -np.sin(x)

    def d3U(self, x):  # noqa: N802
        x = np.asarray(x, dtype=float)
        return -np.cos(x)

    @property
    def x_min(self) -> float:
        return -math.acos(self.tilt)

    @property
    def x_max(self) -> float:
        return math.acos(self.tilt)

    @property
    def delta_U(self) -> float:  # noqa: N802
        c = math.acos(self.tilt)
        return 2.0 * (math.sqrt(1.0 - self.tilt**2) - self.tilt * c)

    @property
    def params(self) -> tuple[float, float]:
        return (self.tilt, 0.0)

    def to_dict(self) -> dict:
        return {"name": self.name, "tilt": self.tilt}


_BY_NAME = {"cubic": Cubic, "washboard": Washboard}


def potential_from_dict(d: dict) -> Potential:
    """Inverse of ``Potential.to_dict``."""
    d = dict(d)
    name = d.pop("name", None)
    if name not in _BY_NAME:
        raise ValueError(f"potential.name must be one of {sorted(_BY_NAME)}, got {name!r}")
    return _BY_NAME[name](**d)
