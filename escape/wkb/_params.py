"""The groups the WKB action depends on (:class:`WKBParams`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from ..hamiltonian import Hamiltonian, NoiseTerm, parse_cumulants
from ..laws import LAWS, Groups, law_class, law_field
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
    law : str
        The shot-noise law (a name of :data:`escape.laws.LAWS`).
    shape : float
        The law's shape (bipoisson: back ratio ``q``; binomial: transmission ``tau``; else 0).

    Notes
    -----
    With ``theta = alpha D + kappa_2`` (the package's definition) ``q = g + I l c_2/c_1 = 1``
    (Poisson: ``g + I l``). Other values are allowed (``theta`` is then only a scale) and give
    ``S = 2 alpha DeltaU/q`` in the Gaussian limit.
    """

    potential: Potential = field(default_factory=Cubic)
    alpha: float = 0.5
    gauss_share: float = 1.0
    lam_over_theta: float = 0.0
    current: float = 0.0
    sign: int = 1
    law: str = "poisson"
    shape: float = 0.0

    def __post_init__(self):
        s = object.__setattr__
        for name in ("alpha", "gauss_share", "lam_over_theta", "current"):
            v = float(getattr(self, name))
            if not math.isfinite(v) or v < 0.0 or (name == "alpha" and v == 0.0):
                raise ValueError(f"{name} must be finite and {'> 0' if name == 'alpha' else '>= 0'}, "
                                 f"got {getattr(self, name)!r}")
            s(self, name, v)
        s(self, "sign", parse_sign(self.sign))
        s(self, "shape", law_class(self.law, label=law_field).check_shape(self.shape))
        if not isinstance(self.potential, Potential):
            raise ValueError(f"potential must be a Potential, got {self.potential!r}")
        if self.q <= 0.0:
            raise ValueError("gauss_share + kappa_2/theta of the shot noise must be > 0 (no noise)")
        w0 = self.potential.omega0
        if self.alpha < WKB_MIN_DAMPING * w0:
            raise ValueError(f"alpha = {self.alpha:g} is below {WKB_MIN_DAMPING:g} omega_0 = "
                             f"{WKB_MIN_DAMPING * w0:.3g}: the WKB solvers do not cover such weak damping "
                             "(the escape path winds ~omega_0/alpha times round the well)")

    @property
    def ratio(self) -> float:
        """Shot share ``kappa_2 / theta = I l c_2/c_1`` (Poisson: ``I l``)."""
        return LAWS[self.law].shot_share(self.lam_over_theta, self.current, self.shape)

    @property
    def q(self) -> float:
        """Second cumulant over ``theta``: ``g + I l c_2/c_1``."""
        return self.gauss_share + self.ratio

    def kappa_scaled(self, n: int) -> float:
        """``kappa_n / theta^(n-1)`` of the shot noise ``s zeta`` (n >= 2), sign included."""
        return self.hamiltonian().noise.kappa_scaled(n)

    @property
    def delta_U(self) -> float:  # noqa: N802
        return self.potential.delta_U

    @classmethod
    def from_problem(cls, problem) -> WKBParams:
        """From an :class:`escape.problem.Problem` (its ``wkb_groups``)."""
        return cls(potential=problem.potential, **problem.wkb_groups)

    @classmethod
    def from_groups(cls, theta: float, ratio: float, current: float | None = None, *, sign,
                    alpha: float = 0.5, potential: Potential | None = None, law: str = "poisson",
                    shape: float | None = None) -> WKBParams:
        """From ``(theta, ratio = kappa_2/theta, I)`` and the law's shape: ``g = 1 - r``, ``l = r
        c_1/(I c_2)`` (the law's ``wkb_groups_from`` in :mod:`escape.laws`; Poisson ``l = r/I``).

        ``theta`` drops out of ``S`` (it is checked only); ``ratio = 0`` is Gaussian noise and
        sets the shot parameters to zero (``current`` is then ignored).
        """
        groups = law_class(law, label=law_field).wkb_groups_from(Groups(theta, ratio, current), shape)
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
                          parse_cumulants(cumulants), self.law, self.shape)
        return Hamiltonian(self.potential, self.alpha, noise)

    def to_dict(self) -> dict:
        d = {"potential": self.potential.to_dict(), "alpha": self.alpha,
             "gauss_share": self.gauss_share, "lam_over_theta": self.lam_over_theta,
             "current": self.current, "sign": self.sign}
        if self.law != "poisson":  # Poisson dicts (the --json output) as before the other laws
            d.update(law=self.law, shape=self.shape)
        return d

