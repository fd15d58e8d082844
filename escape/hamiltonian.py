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
    """

    g: float
    ell: float
    current: float
    sign: int
    order: int | None = None

    @property
    def q(self) -> float:
        """``K''(0) = kappa_2/theta = g + I ell`` (1 when ``theta = alpha D + lam^2 Lambda``)."""
        return self.g + self.current * self.ell

    def _coeffs(self) -> list[float]:
        """Coefficients ``c_j`` of ``sum_j c_j p^j``, ``j = 0..order`` (truncated case)."""
        n, s, ell, cur = self.order, self.sign, self.ell, self.current
        c = [0.0] * (n + 1)
        c[2] = 0.5 * self.g
        for j in range(2, n + 1):
            c[j] += cur * ell ** (j - 1) * (-s) ** j / math.factorial(j)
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
        return 0.5 * self.g * p**2 + self.current * self.ell * p**2 * _phi2(z)

    def dK(self, p):  # noqa: N802
        """``K'(p)``."""
        p = np.asarray(p, dtype=float)
        if self.order is not None:
            return self._poly(p, 1)
        return self.g * p - self.sign * self.current * np.expm1(-self.sign * self.ell * p)

    def d2K(self, p):  # noqa: N802
        """``K''(p)``."""
        p = np.asarray(p, dtype=float)
        if self.order is not None:
            return self._poly(p, 2)
        return self.g + self.current * self.ell * np.exp(-self.sign * self.ell * p)

    def dK_range(self) -> tuple[float, float]:  # noqa: N802
        """Open interval of values of ``K'`` on the convex branch of ``K`` through ``p = 0``.

        All cumulants: ``K'' > 0`` everywhere; with ``g = 0`` the shot noise bounds ``K'`` on
        one side (``s = -1``: ``K' > -I``; ``s = +1``: ``K' < I``), the bound of the noise
        force ``-K'`` (``I`` towards the barrier at ``s = -1``: no pulses). Truncation after
        ``p^N``: ``K''`` first vanishes at ``p*`` and the branch ends at ``K'(p*)`` (found
        numerically for ``N > 3``).
        """
        s, cur, ell = self.sign, self.current, self.ell
        if self.order is None:
            if self.g > 0.0 or cur * ell == 0.0:
                return (-math.inf, math.inf)
            return (-cur, math.inf) if s < 0 else (-math.inf, cur)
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
        Pure shot noise (``g = 0``, all cumulants): closed form
        ``p = -(s/l) log(1 - s target/I)``. Otherwise Newton from ``p0 = target/q``: ``K'`` is
        convex (``s = -1``) or concave (``s = +1``) on the branch and ``K'(p) >= q p``
        (resp. ``<=``), so ``p0`` lies on the side from which Newton converges monotonically.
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
            out[ok] = -(s / ell) * np.log1p(-s * t[ok] / cur)
            return out
        tt = t[ok]
        p = tt / self.q
        floor = 1e-14 / max(ell, 1.0)
        for _ in range(max_iter):
            step = (self.dK(p) - tt) / self.d2K(p)
            p = p - step
            if np.all(np.abs(step) <= 1e-13 * np.abs(p) + floor):
                break
        out[ok] = p
        return out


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
