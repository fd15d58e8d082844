"""The groups the WKB action depends on (:class:`WKBParams`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from ..hamiltonian import Hamiltonian, NoiseTerm, parse_cumulants
from ..noise import Groups, Poisson
from ..potential import Cubic, Potential
from ..problem import parse_sign

#: Shooting is attempted only for ``alpha >= SHOOT_MIN_DAMPING * omega_0`` (weaker damping: the
#: orbits wind ~omega_0/alpha times and a scan grows slow); solve_bvp is tried at any alpha.
SHOOT_MIN_DAMPING = 0.07
#: The WKB problem is accepted for ``alpha >= WKB_MIN_DAMPING * omega_0``: below, the escape
#: path winds more than ~100 times round the well (the energy-diffusion regime), and the cost
#: and memory of integrating the Gaussian start path grow without bound as alpha -> 0.
WKB_MIN_DAMPING = 0.01


@dataclass(frozen=True)
class WKBParams:
    """The groups the action depends on.

    Parameters
    ----------
    potential : Potential
        ``Cubic()`` (default) or ``Washboard()``.
    alpha : float
        Damping (> 0).
    gauss_share : float
        ``g = alpha D / theta`` (>= 0).
    lam_over_theta : float
        ``l = lam / theta`` (>= 0).
    current : float
        ``I = lam Lambda`` (>= 0); ``theta Lambda = I / l``, shot share ``I l``.
    sign : int
        +1: pulses towards the barrier; -1: away from it.

    Notes
    -----
    With ``theta = alpha D + lam^2 Lambda`` (the package's definition) ``g + I l = 1``. Other
    values are allowed (``theta`` is then only a scale) and give ``S = 2 alpha DeltaU/(g + I l)``
    in the Gaussian limit.
    """

    potential: Potential = field(default_factory=Cubic)
    alpha: float = 0.5
    gauss_share: float = 1.0
    lam_over_theta: float = 0.0
    current: float = 0.0
    sign: int = 1

    def __post_init__(self):
        s = object.__setattr__
        for name in ("alpha", "gauss_share", "lam_over_theta", "current"):
            v = float(getattr(self, name))
            if not math.isfinite(v) or v < 0.0 or (name == "alpha" and v == 0.0):
                raise ValueError(f"{name} must be finite and {'> 0' if name == 'alpha' else '>= 0'}, "
                                 f"got {getattr(self, name)!r}")
            s(self, name, v)
        s(self, "sign", parse_sign(self.sign))
        if not isinstance(self.potential, Potential):
            raise ValueError(f"potential must be a Potential, got {self.potential!r}")
        if self.q <= 0.0:
            raise ValueError("gauss_share + current * lam_over_theta must be > 0 (no noise)")
        w0 = self.potential.omega0
        if self.alpha < WKB_MIN_DAMPING * w0:
            raise ValueError(f"alpha = {self.alpha:g} is below {WKB_MIN_DAMPING:g} omega_0 = "
                             f"{WKB_MIN_DAMPING * w0:.3g}: the WKB solvers do not cover such weak damping "
                             "(the escape path winds ~omega_0/alpha times round the well)")

    @property
    def ratio(self) -> float:
        """Shot share ``lam^2 Lambda / theta = I l``."""
        return self.current * self.lam_over_theta

    @property
    def q(self) -> float:
        """Second cumulant over ``theta``: ``g + I l``."""
        return self.gauss_share + self.current * self.lam_over_theta

    @property
    def delta_U(self) -> float:  # noqa: N802
        return self.potential.delta_U

    @classmethod
    def from_problem(cls, problem) -> WKBParams:
        """From an :class:`escape.problem.Problem` (its ``wkb_groups``)."""
        return cls(potential=problem.potential, **problem.wkb_groups)

    @classmethod
    def from_groups(cls, theta: float, ratio: float, current: float | None = None, *, sign,
                    alpha: float = 0.5, potential: Potential | None = None) -> WKBParams:
        """From ``(theta, ratio = lam^2 Lambda/theta, I)``: ``g = 1 - r``, ``l = r/I``
        (:meth:`escape.noise.Poisson.wkb_groups_from`).

        ``theta`` drops out of ``S`` (it is checked only); ``ratio = 0`` is Gaussian noise and
        sets the shot parameters to zero (``current`` is then ignored).
        """
        groups = Poisson.wkb_groups_from(Groups(theta, ratio, current))
        return cls(Cubic() if potential is None else potential, alpha, sign=sign, **groups)

    @classmethod
    def pure_poisson(cls, current: float, *, sign, alpha: float = 0.5,
                     potential: Potential | None = None) -> WKBParams:
        """Pure shot noise (``D = 0``): ``g = 0``, ``l = 1/I``."""
        return cls.from_groups(1.0, 1.0, current, sign=sign, alpha=alpha, potential=potential)

    @property
    def length(self) -> float:
        """``x_max - x_min``: the unit of the solvers' end distances."""
        return self.potential.x_max - self.potential.x_min

    def replace(self, **changes) -> WKBParams:
        return replace(self, **changes)

    def hamiltonian(self, cumulants="all") -> Hamiltonian:
        """The :class:`~escape.hamiltonian.Hamiltonian` for these groups."""
        noise = NoiseTerm(self.gauss_share, self.lam_over_theta, self.current, self.sign,
                          parse_cumulants(cumulants))
        return Hamiltonian(self.potential, self.alpha, noise)

    def to_dict(self) -> dict:
        return {"potential": self.potential.to_dict(), "alpha": self.alpha,
                "gauss_share": self.gauss_share, "lam_over_theta": self.lam_over_theta,
                "current": self.current, "sign": self.sign}

