"""The asymmetry factors ``Gamma_T = T_+/T_- - 1`` and ``Gamma_S = exp((S_+ - S_-)/theta) - 1``
with propagated errors."""

from __future__ import annotations

import math

import numpy as np

from ._line import ScalingFit

__all__ = ["gamma_T", "gamma_S", "log1p_gamma_S", "gamma_T_from_fits", "z_ratio"]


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
    g = math.exp(float(log1p_gamma_S(S_plus, S_minus, theta)))
    var = err_plus**2 + err_minus**2 - 2.0 * cov_pm
    return g - 1.0, g * math.sqrt(max(var, 0.0)) / theta


def log1p_gamma_S(S_plus, S_minus, theta, *, unit: float = 1.0):  # noqa: N802, N803
    """``log(1 + Gamma_S) = (S_+ - S_-) unit / theta`` (array-like; the one formula of ``Gamma_S``).

    ``unit``: the unit of the actions (e.g. ``DeltaU`` for actions given as ``S/DeltaU``), in
    which ``theta`` is not.
    """
    return (np.asarray(S_plus, dtype=float) - np.asarray(S_minus, dtype=float)) * unit / theta


def gamma_T_from_fits(fit_plus: ScalingFit, fit_minus: ScalingFit, theta: float) -> tuple[float, float]:  # noqa: N802
    """``Gamma_T`` from the two fitted lines at ``theta``: ``Z_+/Z_- exp((S_+ - S_-)/theta) - 1``.

    The error propagates each fit's full covariance (the two fits are independent).
    """
    d = float(fit_plus.log_T(theta) - fit_minus.log_T(theta))
    s = math.hypot(float(fit_plus.log_T_err(theta)), float(fit_minus.log_T_err(theta)))
    g = math.exp(d)
    return g - 1.0, g * s


def z_ratio(gamma_T_n, gamma_T_n_err, gamma_S_n, gamma_S_n_err):  # noqa: N803
    """``Z_+/Z_- = (1 + Gamma_T)/(1 + Gamma_S)`` and its error (array-like; NaN propagates).

    ``T_pm = Z_pm exp(S_pm/theta)`` at one ``theta``: the ratio of the prefactors is what is left
    of ``T_+/T_-`` once the actions' part ``exp((S_+ - S_-)/theta)`` is divided out. The error
    adds the two relative errors in quadrature (``Gamma_T`` from times, ``Gamma_S`` from fits:
    independent).
    """
    gt, gs = np.asarray(gamma_T_n, dtype=float), np.asarray(gamma_S_n, dtype=float)
    z = (1.0 + gt) / (1.0 + gs)
    return z, z * np.hypot(np.asarray(gamma_T_n_err, dtype=float) / (1.0 + gt),
                           np.asarray(gamma_S_n_err, dtype=float) / (1.0 + gs))
