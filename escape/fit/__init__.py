"""Estimators and fits on escape times.

- ``censored_exponential_mle``: mean escape time from a renewal run stopped at a fixed budget.
- ``fit_scaling``: weighted least squares of ``log T`` against ``1/theta`` along a constrained
  scan, giving the action ``S``, the log prefactor ``log Z`` and a goodness of fit.
- ``fit_model``: the same with a model of ``log Z(theta)`` (finite-barrier corrections:
  ``c1 theta``, ``c1 theta + c2 theta^2``, ``b log theta``, or an additive time ``t0``).
- ``fit_finite_barrier``: those models on a window ``S/theta >= s_min``, weighted by their
  support (AICc), the chosen model's action and the spread of the others as a systematic error;
  ``pooled_model_weights`` for a choice shared by many scans.
- ``local_slopes``: ``d log T / d(1/theta)`` between neighbouring points, with errors.
- ``gamma_T``, ``gamma_S``, ``gamma_T_from_fits``: the asymmetry factors
  ``Gamma_T = T_+/T_- - 1`` and ``Gamma_S = exp((S_+ - S_-)/theta) - 1`` with propagated errors.

Modules (private; the public names are re-exported here): ``_estimator`` (the censored MLE),
``_line`` (``ScalingFit``, ``fit_scaling``), ``_models`` (``MODELS``, ``ModelFit``, ``fit_model``),
``_select`` (``FiniteBarrierFit``, ``fit_finite_barrier``, ``pooled_model_weights``), ``_slopes``
(``LocalSlopes``, ``local_slopes``) and ``_asymmetry`` (``gamma_T``, ``gamma_S``, ``z_ratio``, ...).
"""

from ._asymmetry import gamma_S, gamma_T, gamma_T_from_fits, log1p_gamma_S, z_ratio
from ._estimator import censored_exponential_mle
from ._line import ScalingFit, fit_scaling
from ._models import MODELS, ModelFit, fit_model
from ._select import (
    DEFAULT_MODELS,
    DEFAULT_S_MIN,
    P_ACCEPT,
    WINDOW_TOL,
    FiniteBarrierFit,
    fit_finite_barrier,
    pooled_model_weights,
)
from ._slopes import LocalSlopes, local_slopes

__all__ = [
    "censored_exponential_mle",
    "ScalingFit",
    "fit_scaling",
    "gamma_T",
    "gamma_S",
    "gamma_T_from_fits",
    "log1p_gamma_S",
    "z_ratio",
    "MODELS",
    "DEFAULT_MODELS",
    "DEFAULT_S_MIN",
    "P_ACCEPT",
    "WINDOW_TOL",
    "ModelFit",
    "fit_model",
    "FiniteBarrierFit",
    "fit_finite_barrier",
    "pooled_model_weights",
    "LocalSlopes",
    "local_slopes",
]
