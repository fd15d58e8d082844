"""Estimators and fits on escape times.

- ``censored_exponential_mle``: mean escape time from a renewal run stopped at a fixed budget.
- ``fit_scaling``: weighted least squares of ``log T`` against ``1/theta`` along a constrained
  scan, giving the action ``S``, the log prefactor ``log Z`` and a goodness of fit.
- ``gamma_T``, ``gamma_S``, ``gamma_T_from_fits``: the asymmetry factors
  ``Gamma_T = T_+/T_- - 1`` and ``Gamma_S = exp((S_+ - S_-)/theta) - 1`` with propagated errors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["censored_exponential_mle", "ScalingFit", "fit_scaling", "gamma_T", "gamma_S",
           "gamma_T_from_fits"]


def censored_exponential_mle(total_time: float, events: int) -> tuple[float, float]:
    """Maximum-likelihood mean of exponential escape times under censoring.

    With renewal (every escaped particle restarts) and a stop at a fixed budget, the
    likelihood of exponential times with mean ``T`` is ``T^-n exp(-total_time / T)``, where
    ``total_time`` is the simulated time of all particles (completed and in-flight) and ``n``
    the number of escapes. Its maximum is ``T_hat = total_time / n`` with asymptotic standard
    error ``T_hat / sqrt(n)``.

    Returns ``(T_hat, stderr)``; ``(inf, inf)`` when no escape was seen.
    """
    if not (total_time >= 0.0) or not math.isfinite(total_time):
        raise ValueError(f"total_time must be finite and >= 0, got {total_time!r}")
    if events < 0:
        raise ValueError(f"events must be >= 0, got {events!r}")
    if events == 0:
        return math.inf, math.inf
    t_hat = total_time / events
    return t_hat, t_hat / math.sqrt(events)


# ============================================================================ scaling fits
# Appended for the sweep/analysis layer: the exponential scaling T = Z exp(S/theta) along a
# constrained scan, and the asymmetry factors Gamma_T and Gamma_S with propagated errors.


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


def fit_scaling(theta, T, T_err) -> ScalingFit:  # noqa: N803
    """Fit ``log T = S (1/theta) + log Z`` by weighted least squares.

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
    from scipy import stats

    th = np.asarray(theta, dtype=float)
    t = np.asarray(T, dtype=float)
    e = np.asarray(T_err, dtype=float)
    if not (th.ndim == t.ndim == e.ndim == 1 and th.shape == t.shape == e.shape):
        raise ValueError(f"theta, T, T_err must be 1-D of one length, got {th.shape}, {t.shape}, {e.shape}")
    if th.size < 2:
        raise ValueError(f"a scaling fit needs at least 2 points, got {th.size}")
    for name, arr in (("theta", th), ("T", t), ("T_err", e)):
        if not np.all(np.isfinite(arr)) or not np.all(arr > 0):
            raise ValueError(f"{name} must be finite and > 0, got {arr.tolist()}")
    x = 1.0 / th
    if np.ptp(x) == 0.0:
        raise ValueError("all theta are equal: the slope S is undetermined")
    y = np.log(t)
    sig = e / t
    # Centre and scale x for conditioning (1/theta ~ 1e3), then whiten the rows.
    x0, xs = float(np.mean(x)), float(np.ptp(x))
    u = (x - x0) / xs
    A = np.column_stack([u, np.ones_like(u)]) / sig[:, None]  # noqa: N806
    b = y / sig
    coef, *_ = np.linalg.lstsq(A, b, rcond=None)
    cov_u = np.linalg.inv(A.T @ A)
    # Back to (S, logZ): S = c0/xs, logZ = c1 - c0 x0/xs.
    J = np.array([[1.0 / xs, 0.0], [-x0 / xs, 1.0]])  # noqa: N806
    S, logZ = J @ coef  # noqa: N806
    cov = J @ cov_u @ J.T
    resid = (y - (S * x + logZ)) / sig
    chi2 = float(resid @ resid)
    dof = int(th.size - 2)
    p = float(stats.chi2.sf(chi2, dof)) if dof > 0 else math.nan
    return ScalingFit(S=float(S), S_err=float(math.sqrt(cov[0, 0])), logZ=float(logZ),
                      logZ_err=float(math.sqrt(cov[1, 1])), cov=cov, chi2=chi2, dof=dof,
                      p_value=p, n=int(th.size), theta_min=float(th.min()), theta_max=float(th.max()))


def gamma_T(T_plus: float, err_plus: float, T_minus: float, err_minus: float) -> tuple[float, float]:  # noqa: N802, N803
    """Asymmetry factor from escape times, ``Gamma_T = T_+ / T_- - 1``, and its standard error.

    First-order propagation for independent ``T_+`` and ``T_-``:
    ``sigma = (T_+/T_-) sqrt((err_+/T_+)^2 + (err_-/T_-)^2)``.
    """
    q = T_plus / T_minus
    return q - 1.0, abs(q) * math.hypot(err_plus / T_plus, err_minus / T_minus)


def gamma_S(S_plus: float, err_plus: float, S_minus: float, err_minus: float,  # noqa: N802, N803
            theta: float, *, cov_pm: float = 0.0) -> tuple[float, float]:
    """Asymmetry factor from actions, ``Gamma_S = exp((S_+ - S_-)/theta) - 1``, and its error.

    ``sigma = exp((S_+ - S_-)/theta) sqrt(err_+^2 + err_-^2 - 2 cov_pm) / theta`` (first
    order); ``cov_pm`` is the covariance of ``S_+`` and ``S_-`` (0 for independent fits).
    Theoretical actions (no error) give ``err_+ = err_- = 0``.
    """
    g = math.exp((S_plus - S_minus) / theta)
    var = err_plus**2 + err_minus**2 - 2.0 * cov_pm
    return g - 1.0, g * math.sqrt(max(var, 0.0)) / theta


def gamma_T_from_fits(fit_plus: ScalingFit, fit_minus: ScalingFit, theta: float) -> tuple[float, float]:  # noqa: N802
    """``Gamma_T`` from the two fitted lines at ``theta``: ``Z_+/Z_- exp((S_+ - S_-)/theta) - 1``.

    The error propagates each fit's full covariance (the two fits are independent).
    """
    d = float(fit_plus.log_T(theta) - fit_minus.log_T(theta))
    s = math.hypot(float(fit_plus.log_T_err(theta)), float(fit_minus.log_T_err(theta)))
    g = math.exp(d)
    return g - 1.0, g * s
