"""The straight line ``log T = S/theta + log Z`` along a constrained scan (``ScalingFit``) and
the checks every fit of a series ``(theta, T, T_err)`` makes."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["ScalingFit", "fit_scaling", "check_series"]


@dataclass(frozen=True)
class ScalingFit:
    """Weighted least-squares fit ``log T = S / theta + log Z`` along one constrained scan.

    Attributes
    ----------
    S, S_err : float
        Action (slope against ``1/theta``) and its standard error.
    logZ, logZ_err : float
        Log prefactor (intercept) and its standard error.
    cov : ndarray, shape (2, 2)
        Covariance of ``(S, logZ)`` from the stated errors of ``T`` (``absolute_sigma``:
        not rescaled by the reduced chi-square).
    chi2 : float
        Sum of squared normalised residuals.
    dof : int
        Degrees of freedom, ``n - 2``.
    p_value : float
        ``P(chi2_dof >= chi2)``; NaN when ``dof = 0``.
    n : int
        Number of points.
    theta_min, theta_max : float
        Range of ``theta`` fitted.
    """

    S: float
    S_err: float
    logZ: float  # noqa: N815 - physics notation
    logZ_err: float  # noqa: N815
    cov: np.ndarray
    chi2: float
    dof: int
    p_value: float
    n: int
    theta_min: float
    theta_max: float

    @property
    def Z(self) -> float:  # noqa: N802
        """Prefactor ``exp(logZ)``."""
        return math.exp(self.logZ)

    def log_T(self, theta):  # noqa: N802
        """Fitted ``log T`` at ``theta`` (array-like)."""
        return self.S / np.asarray(theta, dtype=float) + self.logZ

    def log_T_err(self, theta):  # noqa: N802
        """Standard error of the fitted ``log T`` at ``theta`` (from ``cov``)."""
        x = 1.0 / np.asarray(theta, dtype=float)
        c = self.cov
        return np.sqrt(c[0, 0] * x * x + 2.0 * c[0, 1] * x + c[1, 1])

    def T(self, theta):  # noqa: N802
        """Fitted mean escape time ``Z exp(S/theta)``."""
        return np.exp(self.log_T(theta))

    def to_dict(self) -> dict:
        return {
            "S": self.S, "S_err": self.S_err, "logZ": self.logZ, "logZ_err": self.logZ_err,
            "cov_S_logZ": float(self.cov[0, 1]), "chi2": self.chi2, "dof": self.dof,
            "p_value": self.p_value, "n": self.n, "theta_min": self.theta_min,
            "theta_max": self.theta_max,
        }


def check_series(theta, T, T_err, n_min: int = 2):  # noqa: N803
    """``(theta, T, T_err)`` as float arrays after the checks every fit makes."""
    th = np.asarray(theta, dtype=float)
    t = np.asarray(T, dtype=float)
    e = np.asarray(T_err, dtype=float)
    if not (th.ndim == t.ndim == e.ndim == 1 and th.shape == t.shape == e.shape):
        raise ValueError(f"theta, T, T_err must be 1-D of one length, got {th.shape}, {t.shape}, {e.shape}")
    if th.size < n_min:
        raise ValueError(f"a scaling fit needs at least {n_min} points, got {th.size}")
    for name, arr in (("theta", th), ("T", t), ("T_err", e)):
        if not np.all(np.isfinite(arr)) or not np.all(arr > 0):
            raise ValueError(f"{name} must be finite and > 0, got {arr.tolist()}")
    if np.ptp(1.0 / th) == 0.0:
        raise ValueError("all theta are equal: the slope S is undetermined")
    return th, t, e


def fit_scaling(theta, T, T_err) -> ScalingFit:  # noqa: N803
    """Fit ``log T = S (1/theta) + log Z`` by weighted least squares.

    The straight line is the model ``"line"`` of ``fit_model``; this returns it as a
    ``ScalingFit``.

    Parameters
    ----------
    theta : array_like, shape (n,)
        Effective noise intensities (> 0) along a constrained scan (fixed ``alpha D/theta``,
        ``I``, ``lam/theta``: only there is ``log T`` linear in ``1/theta``).
    T, T_err : array_like, shape (n,)
        Mean escape times and their standard errors (> 0). The error of ``log T`` is
        ``T_err / T`` (``1/sqrt(escapes)`` for the censored exponential MLE).

    Returns
    -------
    ScalingFit
        ``S``, ``log Z``, their covariance (absolute: the errors of ``T`` are taken as
        known), chi-square, degrees of freedom and p-value.

    Raises
    ------
    ValueError
        Fewer than two points, mismatched shapes, non-positive or non-finite values, or all
        ``theta`` equal.
    """
    from ._models import fit_model  # the straight line is one of the models (imported here: no cycle)

    m = fit_model(theta, T, T_err, "line")
    cov = m.cov[np.ix_([1, 0], [1, 0])]  # (S, logZ) from (c0, S)
    return ScalingFit(S=m.S, S_err=m.S_err, logZ=float(m.coef[0]), logZ_err=float(math.sqrt(cov[1, 1])),
                      cov=cov, chi2=m.chi2, dof=m.dof, p_value=m.p_value, n=m.n, theta_min=m.theta_min,
                      theta_max=m.theta_max)
