"""Local slopes ``d log T / d(1/theta)`` between neighbouring points of a scan, with their
covariance, and their extrapolation to ``theta -> 0``."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._line import check_series
from ._models import _TERMS, MODELS

__all__ = ["LocalSlopes", "local_slopes"]


@dataclass(frozen=True)
class LocalSlopes:
    """Local slopes ``d log T / d(1/theta)`` between neighbouring points of a scan.

    Attributes
    ----------
    theta_a, theta_b : ndarray, shape (n - 1,)
        The two points of each slope (sorted by ``1/theta``).
    theta_eff : ndarray, shape (n - 1,)
        ``sqrt(theta_a theta_b)``: where the slope of ``c0 + S/theta + c1 theta`` (``S - c1
        theta_a theta_b``, exactly) equals its derivative.
    slope, slope_err : ndarray, shape (n - 1,)
        ``(log T_b - log T_a) / (1/theta_b - 1/theta_a)`` and its standard error.
    cov : ndarray, shape (n - 1, n - 1)
        Their covariance: neighbours share a point, so it is tridiagonal with negative
        off-diagonal ``-sig_b^2 / (dx_a dx_b)``.
    """

    theta_a: np.ndarray
    theta_b: np.ndarray
    theta_eff: np.ndarray
    slope: np.ndarray
    slope_err: np.ndarray
    cov: np.ndarray

    def extrapolate(self, model: str = "theta", theta_unit: float | None = None) -> tuple:
        """``(S, S_err, chi2)``: generalised least squares of the slopes on the model's terms.

        The slope of ``log T = c0 + S/theta + sum c_k f_k`` between two points is ``S + sum c_k
        (f_k(b) - f_k(a))/(x_b - x_a)``: this extrapolates the slopes to ``theta -> 0`` with
        their full covariance. It is ``fit_model`` with ``c0`` eliminated, and gives its ``S``.
        """
        if model not in MODELS or model == "t0":
            raise ValueError(f"slopes extrapolate a model linear in its parameters, not {model!r}")
        xa, xb = 1.0 / self.theta_a, 1.0 / self.theta_b
        unit = float(theta_unit) if theta_unit is not None else float(np.mean(self.theta_eff))
        f = [_TERMS[term][0] for term in MODELS[model]]
        cols = [np.ones_like(xa)] + [(fk(self.theta_b / unit) - fk(self.theta_a / unit)) / (xb - xa)
                                     for fk in f]
        X = np.column_stack(cols)  # noqa: N806
        L = np.linalg.cholesky(self.cov)  # noqa: N806
        A = np.linalg.solve(L, X)  # noqa: N806
        b = np.linalg.solve(L, self.slope)
        coef, *_ = np.linalg.lstsq(A, b, rcond=None)
        cov = np.linalg.pinv(A.T @ A)
        r = A @ coef - b
        return float(coef[0]), float(math.sqrt(cov[0, 0])), float(r @ r)

    def to_dict(self) -> dict:
        return {"theta_a": self.theta_a, "theta_b": self.theta_b, "theta_eff": self.theta_eff,
                "slope": self.slope, "slope_err": self.slope_err}


def local_slopes(theta, T, T_err) -> LocalSlopes:  # noqa: N803
    """``d log T / d(1/theta)`` between neighbouring points (in increasing ``1/theta``).

    Parameters
    ----------
    theta, T, T_err : array_like, shape (n,)
        As ``fit_scaling``; no two ``theta`` equal.

    Returns
    -------
    LocalSlopes
    """
    th, t, e = check_series(theta, T, T_err)
    order = np.argsort(1.0 / th)
    th, t, e = th[order], t[order], e[order]
    x, y, sig = 1.0 / th, np.log(t), e / t
    dx = np.diff(x)
    if np.any(dx <= 0):
        raise ValueError("two points share a theta: their local slope is undefined")
    slope = np.diff(y) / dx
    n = slope.size
    cov = np.zeros((n, n))
    cov[np.arange(n), np.arange(n)] = (sig[:-1] ** 2 + sig[1:] ** 2) / dx**2
    if n > 1:
        off = -sig[1:-1] ** 2 / (dx[:-1] * dx[1:])
        cov[np.arange(n - 1), np.arange(1, n)] = off
        cov[np.arange(1, n), np.arange(n - 1)] = off
    return LocalSlopes(theta_a=th[:-1], theta_b=th[1:], theta_eff=np.sqrt(th[:-1] * th[1:]), slope=slope,
                       slope_err=np.sqrt(np.diag(cov)), cov=cov)
