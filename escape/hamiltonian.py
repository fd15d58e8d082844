"""The WKB Hamiltonian of the escape problem, written once: ``H``, its gradient and Hessian,
Hamilton's equations and their Jacobian, for every potential of the package.

Derivation (summary; details in ``docs/wkb.md``). The Fokker-Planck equation of
``x'' + alpha x' + U'(x) = sqrt(alpha D) xi + s (zeta - I)`` for ``P(x, y)``, ``y = x'``, is::

    dP/dt = -d_x(y P) - d_y[(-alpha y - U' + s I) P] + (alpha D/2) d_y^2 P
            + Lambda [exp(-s lam d_y) - 1] P

(the paper's Eq. FPE omits the drift ``+ s I`` of the compensating bias; it is needed, and the
paper's Hamiltonian system contains it). With ``P ~ exp(phi/theta)``, ``p = grad phi`` and the
leading order in ``1/theta`` (``theta Lambda``, ``lam/theta`` held fixed) the stationary
equation is ``H(q, p) = 0`` with::

    H = y px - (alpha y + U'(x)) py - K(py)
    K(p) = (g/2) p^2 + (I/l) [exp(-s l p) - 1 + s l p]           (all cumulants)
    K3(p) = ((g + I l)/2) p^2 - s (I l^2/6) p^3                   (third-cumulant truncation)

in the groups ``g = alpha D/theta``, ``l = lam/theta``, ``I = lam Lambda`` (so ``theta Lambda
= I/l`` and the shot share is ``lam^2 Lambda/theta = I l``). ``K(p)`` is the cumulant
generating function of the noise force per unit time, in units of ``theta``:
``K(p) = sum_n kappa_n (-p)^n / (n! theta^(n-1))`` with ``kappa_2 = theta (g + I l)``,
``kappa_n = s^n Lambda lam^n``. Truncating the sum at ``n = N`` gives the ``N``-cumulant
Hamiltonian (``N = 3``: the paper's Eq. Ham_sys3).

Other laws (:mod:`escape.laws`). A pulse train with generating function ``K_z(v) = rate
k(lam v)`` per unit time (``k`` the law's unit function, ``kappa_n = rate lam^n c_n``) enters
the Fokker-Planck operator as ``K_z(-s d_y) P`` (for a jump ``s A`` of ``y``, ``P(y - s A) =
exp(-s A d_y) P``; the binomial clock, uniform over its phase, gives the same to the order
kept); the drift adds ``s I d_y P``. With ``P ~ exp(phi/theta)`` each ``d_y`` brings
``p_y/theta``, and the leading order is ``H = y px - (alpha y + U') py - K(py)`` with

    K(p) = (g/2) p^2 + theta [K_z(-s p/theta) - kappa_1 (-s p/theta)]
         = (g/2) p^2 + (I l / c_1) p^2 k2(-s l p),    k2(u) = (k(u) - c_1 u) / u^2,

``theta rate = I / (l c_1)`` (``theta`` drops out at fixed ``l``, ``I`` and shape). Poisson:
``c_1 = 1``, ``k2(u) = (e^u - 1 - u)/u^2``, the line above. ``K'(p) = g p - s (I/c_1)
(k'(u) - c_1)``, ``K''(p) = g + (I l/c_1) k''(u)`` at ``u = -s l p``; the series is
``sum_n kappa_n (-s)^n p^n / (n! theta^(n-1))`` with ``kappa_n / theta^(n-1) = I l^(n-1)
c_n/c_1``. The exponential law's ``k`` has a pole at ``u = 1``: ``K`` is finite for ``-s l p <
1`` only (:meth:`NoiseTerm.p_domain`).

Hamilton's equations ``q' = dH/dp``, ``p' = -dH/dq``::

    x'  = y
    y'  = -alpha y - U'(x) - K'(py)
    px' = U''(x) py                       (the paper prints px' = px U'': a misprint)
    py' = -px + alpha py

``K'(p) = g p + s I (1 - exp(-s l p))`` reproduces the paper's ``y'`` equation, and
``K3'`` its third-cumulant ``y'`` equation. ``p . q'`` along an orbit with ``H = 0`` is the
integrand of the paper's Eqs. (action), (action3); it is negative on the escape path, whose
momenta point down the quasi-potential (``py = -2 alpha y`` in the Gaussian limit), so the
barrier in ``T = Z exp(S/theta)`` is ``S = -integral p . dq > 0``.

State vectors are ``z = (x, y, px, py)`` of shape ``(4,)`` or ``(4, m)`` (``m`` points).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .laws import LAWS
from .potential import Potential

__all__ = ["NoiseTerm", "Hamiltonian", "parse_cumulants"]


def parse_cumulants(cumulants) -> int | None:
    """``"all"``/``None`` -> ``None`` (all cumulants); ``"3"``/``3`` (or any ``N >= 2``) -> ``N``."""
    if cumulants is None or (isinstance(cumulants, str) and cumulants.strip().lower() == "all"):
        return None
    try:
        n = int(cumulants)
    except (TypeError, ValueError):
        raise ValueError(f"cumulants must be 'all' or an integer >= 2, got {cumulants!r}") from None
    if n < 2 or str(n) != str(cumulants).strip():
        raise ValueError(f"cumulants must be 'all' or an integer >= 2, got {cumulants!r}")
    return n


@dataclass(frozen=True)
class NoiseTerm:
    """The noise part ``K(p)`` of the Hamiltonian and its derivatives (vectorised in ``p``).

    Parameters
    ----------
    g : float
        Gaussian share ``alpha D / theta`` (>= 0).
    ell : float
        ``lam / theta`` (>= 0). ``ell = 0``: no shot noise.
    current : float
        ``I = lam Lambda`` (>= 0).
    sign : int
        ``s = +1`` (pulses towards the barrier) or ``-1``.
    order : int or None
        ``None``: all cumulants; ``N >= 2``: the series of ``K`` truncated after ``p^N``.
    law : str
        A name of :data:`escape.laws.LAWS` (the unit function ``k`` comes from there).
    shape : float
        The law's shape (bipoisson ``q``, binomial ``tau``; 0 for the others).
    """

    g: float
    ell: float
    current: float
    sign: int
    order: int | None = None
    law: str = "poisson"
    shape: float = 0.0

    @property
    def _unit(self):
        return LAWS[self.law]

    def _c(self, n: int) -> float:
        return self._unit.unit_cumulant(n, self.shape)

    @property
    def q(self) -> float:
        """``K''(0) = kappa_2/theta = g + I ell c_2/c_1`` (1 when ``theta = alpha D + kappa_2``)."""
        return self.g + self.current * self.ell * (self._c(2) / self._c(1))

    def kappa_scaled(self, n: int) -> float:
        """``kappa_n / theta^(n-1)`` of the shot noise ``s zeta`` (n >= 2): ``s^n I l^(n-1) c_n/c_1``."""
        return self.sign**n * self.current * self.ell ** (n - 1) * (self._c(n) / self._c(1))

    def p_domain(self) -> tuple[float, float]:
        """Open interval of ``p`` where ``K`` is finite (a pole of the law's ``k`` at ``-s l p =
        u_pole``; the truncated series are finite everywhere)."""
        u = self._unit.unit_pole(self.shape)
        if self.order is not None or not math.isfinite(u) or self.current * self.ell == 0.0:
            return (-math.inf, math.inf)
        return (-u / self.ell, math.inf) if self.sign > 0 else (-math.inf, u / self.ell)

    def _coeffs(self) -> list[float]:
        """Coefficients ``c_j`` of ``sum_j c_j p^j``, ``j = 0..order`` (truncated case)."""
        n, s, ell, cur = self.order, self.sign, self.ell, self.current
        c = [0.0] * (n + 1)
        c[2] = 0.5 * self.g
        c1 = self._c(1)
        for j in range(2, n + 1):
            c[j] += cur * ell ** (j - 1) * (self._c(j) / c1) * (-s) ** j / math.factorial(j)
        return c

    def _poly(self, p, deriv: int):
        c = self._coeffs()
        out = np.zeros_like(p)
        for j in range(len(c) - 1, deriv - 1, -1):
            fac = math.factorial(j) / math.factorial(j - deriv)
            out = out + c[j] * fac * p ** (j - deriv)
        return out

    def K(self, p):  # noqa: N802
        """``K(p)``, same shape as ``p``."""
        p = np.asarray(p, dtype=float)
        if self.order is not None:
            return self._poly(p, 0)
        z = -self.sign * self.ell * p
        k2 = self._unit.unit_k2(z, self.shape)
        return 0.5 * self.g * p**2 + self.current * self.ell / self._c(1) * p**2 * k2

    def dK(self, p):  # noqa: N802
        """``K'(p)``."""
        p = np.asarray(p, dtype=float)
        if self.order is not None:
            return self._poly(p, 1)
        z = -self.sign * self.ell * p
        return self.g * p - self.sign * (self.current / self._c(1)) * self._unit.unit_dk(z, self.shape)

    def d2K(self, p):  # noqa: N802
        """``K''(p)``."""
        p = np.asarray(p, dtype=float)
        if self.order is not None:
            return self._poly(p, 2)
        z = -self.sign * self.ell * p
        return self.g + self.current * self.ell / self._c(1) * self._unit.unit_d2k(z, self.shape)

    def dK_range(self) -> tuple[float, float]:  # noqa: N802
        """Open interval of values of ``K'`` on the convex branch of ``K`` through ``p = 0``.

        All cumulants: ``K'' > 0`` everywhere; with ``g = 0`` the shot noise bounds ``K'`` on
        one side (Poisson ``s = -1``: ``K' > -I``; ``s = +1``: ``K' < I``), the bound of the
        noise force ``-K'`` (``I`` towards the barrier at ``s = -1``: no pulses), by the range of
        the law's ``k'`` (bipoisson with ``q > 0``: none; binomial: both sides). Truncation after
        ``p^N``: ``K''`` first vanishes at ``p*`` and the branch ends at ``K'(p*)`` (found
        numerically for ``N > 3``).
        """
        s, cur, ell = self.sign, self.current, self.ell
        if self.order is None:
            if self.g > 0.0 or cur * ell == 0.0:
                return (-math.inf, math.inf)
            lo, hi = self._unit.unit_dk_range(self.shape)
            f = cur / self._c(1)  # K' = -s f (k' - c_1)
            return (f * lo, f * hi) if s < 0 else (-f * hi, -f * lo)
        if cur * ell == 0.0:
            return (-math.inf, math.inf)
        # K''(p) = q - s I l^2 p + O(p^2): scan outwards from 0 for the first zero of K''.
        lo, hi = -math.inf, math.inf
        for direction in (-1.0, 1.0):
            ps = direction * np.geomspace(1e-6, 1e6, 2001) / ell
            k2 = self.d2K(ps)
            bad = np.nonzero(k2 <= 0.0)[0]
            if bad.size:
                from scipy.optimize import brentq

                j = int(bad[0])
                a = ps[j - 1] if j > 0 else 0.0
                pstar = brentq(lambda p: float(self.d2K(np.array(p))), a, ps[j], xtol=1e-14 / ell)
                v = float(self.dK(np.array(pstar)))
                if direction < 0:
                    lo = v
                else:
                    hi = v
        return (lo, hi)

    def dK_inverse(self, target, *, max_iter: int = 100):
        """The momentum ``p`` on the convex branch through 0 with ``K'(p) = target``.

        The inner Legendre problem of the geometric action: a noise force ``f`` needs
        ``p_y = (K')^(-1)(-f)``, and ``L(f) = -p f - K(p)`` is its cost per unit time.

        Parameters
        ----------
        target : array_like
            Values of ``K'``, any shape.
        max_iter : int
            Newton iterations (all cumulants with ``g > 0``, truncations).

        Returns
        -------
        ndarray, same shape as ``target``
            ``p``; ``nan`` where ``target`` lies outside :meth:`dK_range` (no such force).

        Notes
        -----
        Pure shot noise (``g = 0``, all cumulants): closed form through the inverse of the
        law's ``k'`` (Poisson: ``p = -(s/l) log(1 - s target/I)``). Poisson and the truncations:
        Newton from ``p0 = target/q``: ``K'`` is convex (``s = -1``) or concave (``s = +1``) on
        the branch and ``K'(p) >= q p`` (resp. ``<=``), so ``p0`` lies on the side from which
        Newton converges monotonically. The other laws (a third derivative of either sign, a
        pole): Newton safeguarded by bisection in the bracket between 0 and ``target/g``
        (``|K'(p)| >= g |p|``), cut to :meth:`p_domain`.
        """
        t = np.asarray(target, dtype=float)
        lo, hi = self.dK_range()
        ok = (t > lo) & (t < hi)
        s, cur, ell = self.sign, self.current, self.ell
        out = np.full(t.shape, np.nan)
        if cur * ell == 0.0:
            out[ok] = t[ok] / self.g
            return out
        if self.order is None and self.g == 0.0:
            out[ok] = -(s / ell) * self._unit.unit_dk_inverse(-s * t[ok] * self._c(1) / cur, self.shape)
            return out
        tt = t[ok]
        if self.order is None and self.law != "poisson":
            out[ok] = self._bracketed_newton(tt, max_iter=4 * max_iter)
            return out
        p = tt / self.q
        floor = 1e-14 / max(ell, 1.0)
        for _ in range(max_iter):
            step = (self.dK(p) - tt) / self.d2K(p)
            p = p - step
            if np.all(np.abs(step) <= 1e-13 * np.abs(p) + floor):
                break
        out[ok] = p
        return out

    def _bracketed_newton(self, t, *, max_iter: int):
        """``K'(p) = t`` (``g > 0``, all cumulants) by Newton steps kept inside a bisection
        bracket."""
        a = np.minimum(0.0, t / self.g)
        b = np.maximum(0.0, t / self.g)
        lo, hi = self.p_domain()
        a, b = np.maximum(a, lo), np.minimum(b, hi)
        p = np.clip(t / self.q, a, b)
        p = np.where((p > lo) & (p < hi), p, 0.5 * (a + b))
        floor = 1e-14 / max(self.ell, 1.0)
        with np.errstate(all="ignore"):
            for _ in range(max_iter):
                r = self.dK(p) - t
                a = np.where(r < 0, p, a)
                b = np.where(r > 0, p, b)
                pn = p - r / self.d2K(p)
                inside = (pn > a) & (pn < b) & np.isfinite(pn)
                pn = np.where(inside, pn, 0.5 * (a + b))
                done = np.abs(pn - p) <= 1e-13 * np.abs(pn) + floor
                p = pn
                if np.all(done):
                    break
        return p


@dataclass(frozen=True)
class Hamiltonian:
    """``H = y px - (alpha y + U'(x)) py - K(py)`` for a potential and a noise term.

    All methods take ``z = (x, y, px, py)`` with shape ``(4,)`` or ``(4, m)``.
    """

    potential: Potential
    alpha: float
    noise: NoiseTerm

    # ------------------------------------------------------------------ H and derivatives
    def H(self, z):  # noqa: N802
        """Hamiltonian, shape ``z.shape[1:]``."""
        x, y, px, py = np.asarray(z, dtype=float)
        return y * px - (self.alpha * y + self.potential.dU(x)) * py - self.noise.K(py)

    def grad(self, z):
        """``(dH/dx, dH/dy, dH/dpx, dH/dpy)``, same shape as ``z``."""
        x, y, px, py = np.asarray(z, dtype=float)
        a = self.alpha
        return np.array([
            -self.potential.d2U(x) * py,
            px - a * py,
            y,
            -(a * y + self.potential.dU(x)) - self.noise.dK(py),
        ])

    def hess(self, z):
        """Hessian of ``H``, shape ``(4, 4) + z.shape[1:]``."""
        x, y, px, py = np.asarray(z, dtype=float)
        one = np.ones_like(x)
        zero = np.zeros_like(x)
        u2 = self.potential.d2U(x) * one
        hxx = -self.potential.d3U(x) * py
        return np.array([
            [hxx, zero, zero, -u2],
            [zero, zero, one, -self.alpha * one],
            [zero, one, zero, zero],
            [-u2, -self.alpha * one, zero, -self.noise.d2K(py) * one],
        ])

    # ------------------------------------------------------------------ Hamilton's equations
    def rhs(self, z):
        """Hamilton's equations ``z' = J grad H``, ``J = [[0, 1], [-1, 0]]``; shape of ``z``."""
        gr = self.grad(z)
        return np.array([gr[2], gr[3], -gr[0], -gr[1]])

    def jac(self, z):
        """Jacobian ``d rhs / dz = J Hess H``, shape ``(4, 4) + z.shape[1:]``."""
        h = self.hess(z)
        return np.array([h[2], h[3], -h[0], -h[1]])

    def lagrangian(self, z, velocity=None):
        """``p . q'`` (integrand of the paper's action; <= 0 along the flow on ``H = 0``).

        Parameters
        ----------
        z : array_like, shape (4,) or (4, m)
        velocity : array_like, shape (2 or 4,) + ``z.shape[1:]``, optional
            ``q'`` in its first two rows (further leading axes broadcast: a Jacobian
            ``d q'/dz`` of shape (4, 4, m) gives ``p . dq'/dz``). Default: Hamilton's
            equations, :meth:`rhs`.
        """
        z = np.asarray(z, dtype=float)
        v = self.rhs(z) if velocity is None else velocity
        return z[2] * v[0] + z[3] * v[1]

    # ------------------------------------------------------------------ fixed points
    def fixed_point(self, which: str) -> np.ndarray:
        """``(x_min, 0, 0, 0)`` (``which="min"``) or ``(x_max, 0, 0, 0)`` (``"max"``)."""
        x0 = self.potential.x_min if which == "min" else self.potential.x_max
        return np.array([x0, 0.0, 0.0, 0.0])

    def scale(self) -> float:
        """Typical size of ``|H|`` terms on the escape path: ``2 alpha DeltaU / q`` per unit time.

        Used to make ``max |H|`` dimensionless: ``y px ~ (2 alpha/q) |U'| |y|``.
        """
        pot = self.potential
        xs = np.linspace(pot.x_min, pot.x_max, 65)
        umax = float(np.max(np.abs(pot.dU(xs))))
        return 2.0 * self.alpha / self.noise.q * umax * math.sqrt(2.0 * pot.delta_U)
