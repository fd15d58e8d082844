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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

__all__ = [
    "censored_exponential_mle",
    "ScalingFit",
    "fit_scaling",
    "gamma_T",
    "gamma_S",
    "gamma_T_from_fits",
    "log1p_gamma_S",
    "MODELS",
    "DEFAULT_MODELS",
    "DEFAULT_S_MIN",
    "ModelFit",
    "fit_model",
    "FiniteBarrierFit",
    "fit_finite_barrier",
    "pooled_model_weights",
    "LocalSlopes",
    "local_slopes",
]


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
# The exponential scaling T = Z exp(S/theta) along a constrained scan, and the asymmetry
# factors Gamma_T and Gamma_S with propagated errors.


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


def _check_series(theta, T, T_err, n_min: int = 2):  # noqa: N803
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
    m = fit_model(theta, T, T_err, "line")
    cov = m.cov[np.ix_([1, 0], [1, 0])]  # (S, logZ) from (c0, S)
    return ScalingFit(S=m.S, S_err=m.S_err, logZ=float(m.coef[0]), logZ_err=float(math.sqrt(cov[1, 1])),
                      cov=cov, chi2=m.chi2, dof=m.dof, p_value=m.p_value, n=m.n, theta_min=m.theta_min,
                      theta_max=m.theta_max)


# ============================================================================ finite-barrier fits
# log T = c0 + S/theta + sum_k c_k f_k(theta/theta_unit): models of log Z(theta). Each term is
# (f(t), d f/d(1/theta) in units of theta_unit, i.e. -f'(t) t^2), t = theta/theta_unit.
_TERMS = {
    "theta": (lambda t: t, lambda t: -t * t),
    "theta2": (lambda t: t * t, lambda t: -2.0 * t**3),
    "log": (np.log, lambda t: -t),
}

#: The models of ``log T`` that ``fit_model`` knows, by name: the terms added to
#: ``c0 + S/theta`` (``t = theta/theta_unit``), or ``"t0"`` for the additive time of
#: ``T = t0 + exp(c0 + S/theta)``.
MODELS = {
    "line": (),  # log T = c0 + S/theta
    "theta": ("theta",),  # + c1 t: Kramers' finite-barrier series to first order
    "theta2": ("theta", "theta2"),  # + c1 t + c2 t^2: to second order
    "log": ("log",),  # + b log t: a power-law prefactor T ~ theta^b exp(S/theta)
    "t0": ("t0",),  # T = t0 + exp(c0 + S/theta): relaxation and run to x_exit
}
#: The models ``fit_finite_barrier`` weighs by default, chosen on the exact escape times of the
#: Gaussian control (``escape.mfpt``; docs/results.md, "Finite-barrier fit" and "Exact escape
#: times of the Gaussian control"): there ``theta`` and ``theta2`` recover the action from
#: ``S/theta = 4``, while ``line`` (the finite-barrier bias itself), ``log`` and ``t0`` do not.
DEFAULT_MODELS = ("theta", "theta2")
#: Smallest ``S/theta`` of ``fit_finite_barrier`` by default: from 3 the ``theta`` model is
#: biased on exact data (the ``theta^2`` term of the prefactor matters there).
DEFAULT_S_MIN = 4.0
#: A model whose chi-square p-value is below this gets no weight (it does not describe the data).
P_ACCEPT = 0.01
#: Relative tolerance of the window ``S_ref/theta >= s_min``: grids laid out at integer
#: ``S/theta`` of the theory keep their points when ``S_ref`` (a straight line) is ~1% low.
WINDOW_TOL = 0.02


def _aicc(chi2: float, k: int, n: int) -> float:
    """Akaike's criterion with the small-sample correction, ``chi2 + 2k + 2k(k+1)/(n-k-1)``."""
    return chi2 + 2 * k + (2 * k * (k + 1) / (n - k - 1) if n - k - 1 > 0 else math.inf)


@dataclass(frozen=True)
class ModelFit:
    """Weighted least-squares fit of one model of ``log T`` along one constrained scan.

    Attributes
    ----------
    model : str
        Name in ``MODELS``.
    S, S_err : float
        Action (the coefficient of ``1/theta``) and its standard error.
    names : tuple of str
        Parameter names: ``("c0", "S", ...)``, then ``c1``, ``c2``, ``b`` or ``t0``.
    coef : ndarray, shape (k,)
        Parameter values in the order of ``names`` (terms in ``t = theta/theta_unit``).
    cov : ndarray, shape (k, k)
        Their covariance (absolute: the errors of ``T`` taken as known).
    chi2, dof, p_value : float, int, float
        Goodness of fit (``p_value`` NaN when ``dof = 0``).
    aicc : float
        ``chi2 + 2k + 2k(k+1)/(n-k-1)`` (infinite when ``n <= k + 1``).
    n : int
        Number of points.
    theta_min, theta_max, theta_unit : float
        Range fitted and the unit of ``theta`` in the terms.
    """

    model: str
    S: float
    S_err: float
    names: tuple
    coef: np.ndarray
    cov: np.ndarray
    chi2: float
    dof: int
    p_value: float
    aicc: float
    n: int
    theta_min: float
    theta_max: float
    theta_unit: float

    def param(self, name: str) -> tuple[float, float]:
        """``(value, standard error)`` of the parameter ``name``."""
        i = self.names.index(name)
        return float(self.coef[i]), float(math.sqrt(self.cov[i, i]))

    def log_T(self, theta):  # noqa: N802
        """Fitted ``log T`` at ``theta`` (array-like)."""
        th = np.asarray(theta, dtype=float)
        c = self.coef
        core = c[0] + c[1] / th
        if self.model == "t0":
            return np.log(c[2] + np.exp(core))
        t = th / self.theta_unit
        return core + sum(ck * _TERMS[term][0](t) for ck, term in zip(c[2:], MODELS[self.model], strict=True))

    def slope(self, theta):
        """The model's local slope ``d log T / d(1/theta)`` at ``theta``; it tends to ``S``."""
        th = np.asarray(theta, dtype=float)
        c = self.coef
        if self.model == "t0":
            return c[1] / (1.0 + c[2] * np.exp(-(c[0] + c[1] / th)))  # S E/(t0 + E), E = exp(c0 + S/theta)
        t = th / self.theta_unit
        return c[1] + self.theta_unit * sum(ck * _TERMS[term][1](t)
                                            for ck, term in zip(c[2:], MODELS[self.model], strict=True))

    def to_dict(self) -> dict:
        d = {"model": self.model, "S": self.S, "S_err": self.S_err, "chi2": self.chi2, "dof": self.dof,
             "p_value": self.p_value, "aicc": self.aicc, "n": self.n, "theta_min": self.theta_min,
             "theta_max": self.theta_max, "theta_unit": self.theta_unit}
        for name in self.names:
            d[name], d[name + "_err"] = self.param(name)
        return d


def _linear_fit(x, t, y, sig, terms):
    """``(coef, cov)`` of ``y = c0 + S x + sum c_k f_k(t)`` weighted by ``1/sig``: columns are
    centred and scaled for conditioning (``x = 1/theta ~ 1e3``), then mapped back."""
    cols = [x] + [_TERMS[term][0](t) for term in terms]
    k = len(cols) + 1
    mu = np.array([float(np.mean(c)) for c in cols])
    sc = np.array([float(np.ptp(c)) or 1.0 for c in cols])
    U = np.column_stack([np.ones_like(x)] + [(c - m) / s for c, m, s in zip(cols, mu, sc, strict=True)])  # noqa: N806
    A = U / sig[:, None]  # noqa: N806
    b, *_ = np.linalg.lstsq(A, y / sig, rcond=None)
    cov_b = np.linalg.pinv(A.T @ A)
    # c_j = b_j / sc_j (j >= 1), c0 = b0 - sum_j b_j mu_j / sc_j.
    J = np.zeros((k, k))  # noqa: N806
    J[0, 0] = 1.0
    J[0, 1:] = -mu / sc
    J[np.arange(1, k), np.arange(1, k)] = 1.0 / sc
    return J @ b, J @ cov_b @ J.T


def _t0_fit(x, y, sig):
    """``(coef, cov)`` of ``y = log(t0 + exp(c0 + S x))`` (``scipy.optimize.least_squares``,
    started from the straight line and ``t0 = 0``)."""
    from scipy.optimize import least_squares

    x0, xs = float(np.mean(x)), float(np.ptp(x))
    u = (x - x0) / xs
    lin, _ = _linear_fit(u, u, y, sig, ())
    scale = float(np.exp(np.min(y)))  # t0 in units of the smallest T

    def res(q):
        e = np.exp(q[0] + q[1] * u)
        return (np.log(q[2] * scale + e) - y) / sig

    r = least_squares(res, [lin[0], lin[1], 0.0], method="lm", x_scale="jac")
    q = r.x
    cov_q = np.linalg.pinv(r.jac.T @ r.jac)
    # c0 = q0 - q1 x0/xs, S = q1/xs, t0 = q2 scale.
    J = np.array([[1.0, -x0 / xs, 0.0], [0.0, 1.0 / xs, 0.0], [0.0, 0.0, scale]])  # noqa: N806
    return J @ q, J @ cov_q @ J.T


def fit_model(theta, T, T_err, model: str = "theta", *, theta_unit: float | None = None) -> ModelFit:  # noqa: N803
    """Fit one model of ``log T(theta)`` along a constrained scan by weighted least squares.

    Models (``MODELS``), with ``t = theta / theta_unit``:

    - ``"line"``: ``log T = c0 + S/theta`` (as ``fit_scaling``);
    - ``"theta"``: ``+ c1 t``, the first finite-barrier correction of the prefactor (Kramers'
      rate is a series in ``theta/DeltaU``);
    - ``"theta2"``: ``+ c1 t + c2 t^2``;
    - ``"log"``: ``+ b log t``, a power-law prefactor;
    - ``"t0"``: ``T = t0 + exp(c0 + S/theta)``, an additive time (non-linear,
      ``scipy.optimize.least_squares``).

    Parameters
    ----------
    theta, T, T_err : array_like, shape (n,)
        As ``fit_scaling``; ``n`` must exceed the number of parameters.
    model : str
        A key of ``MODELS``.
    theta_unit : float, optional
        Unit of ``theta`` in the terms (e.g. ``DeltaU``, so that ``c1`` is the coefficient of
        ``theta/DeltaU``). Default: ``1/mean(1/theta)``.

    Returns
    -------
    ModelFit

    Raises
    ------
    ValueError
        Unknown model, too few points, or the checks of ``fit_scaling``.
    """
    from scipy.special import chdtrc  # the chi-square survival function (scipy.stats' chi2.sf)

    if model not in MODELS:
        raise ValueError(f"unknown model {model!r}; known: {', '.join(MODELS)}")
    k = 2 + len(MODELS[model])
    th, t, e = _check_series(theta, T, T_err, n_min=k)
    x = 1.0 / th
    unit = float(theta_unit) if theta_unit is not None else float(1.0 / np.mean(x))
    if not (unit > 0 and math.isfinite(unit)):
        raise ValueError(f"theta_unit must be finite and > 0, got {theta_unit!r}")
    y, sig = np.log(t), e / t
    if model == "t0":
        coef, cov = _t0_fit(x, y, sig)
        names = ("c0", "S", "t0")
    else:
        coef, cov = _linear_fit(x, th / unit, y, sig, MODELS[model])
        names = ("c0", "S") + {"theta": ("c1",), "theta2": ("c1", "c2"), "log": ("b",), "line": ()}[model]
    m = ModelFit(model=model, S=float(coef[1]), S_err=float(math.sqrt(cov[1, 1])), names=names, coef=coef,
                 cov=cov, chi2=0.0, dof=int(th.size - k), p_value=math.nan, aicc=math.nan, n=int(th.size),
                 theta_min=float(th.min()), theta_max=float(th.max()), theta_unit=unit)
    r = (y - m.log_T(th)) / sig
    chi2 = float(r @ r)
    p = float(chdtrc(m.dof, chi2)) if m.dof > 0 else math.nan
    return replace(m, chi2=chi2, p_value=p, aicc=_aicc(chi2, k, m.n))


@dataclass(frozen=True)
class FiniteBarrierFit:
    """The action of one scan from models of ``log Z(theta)``, weighed by their support.

    Every model of ``fits`` gets the weight ``w_m ~ exp(-AICc_m/2)`` (of this scan, or pooled
    over many scans: ``pooled_model_weights``), and none where its chi-square p-value is below
    ``P_ACCEPT``. The chosen model has the largest weight; the systematic error is the weighted
    spread of the others about it, ``S_err_sys^2 = sum_m w_m (S_m - S)^2``, and
    ``S_err^2 = S_err_stat^2 + S_err_sys^2``.

    Attributes
    ----------
    model : str
        The chosen model.
    S, S_err, S_err_stat, S_err_sys : float
        Its action, the total error and its two parts.
    fits : dict
        Model name -> ``ModelFit`` on the window.
    weights : dict
        Model name -> weight (summing to 1).
    base_weights : dict
        The weights before the p-value cut (from this scan's AICc, or given).
    selection : str
        How the weights were found (``"AICc of this scan"``, or what the caller said).
    acceptable : bool
        Whether any model has ``p >= P_ACCEPT`` (otherwise the base weights are used as they are).
    s_min, S_ref : float
        The window ``S_ref/theta >= s_min (1 - WINDOW_TOL)``.
    n_window : int
        Points in the window.
    """

    model: str
    S: float
    S_err: float
    S_err_stat: float
    S_err_sys: float
    fits: dict
    weights: dict
    base_weights: dict
    selection: str
    acceptable: bool
    s_min: float
    S_ref: float
    n_window: int

    @property
    def chosen(self) -> ModelFit:
        """The ``ModelFit`` of the chosen model."""
        return self.fits[self.model]

    def reweighted(self, base_weights: dict, selection: str) -> FiniteBarrierFit:
        """The same fits, weighed by ``base_weights`` (e.g. ``pooled_model_weights``)."""
        return _combine(self.fits, base_weights, selection, s_min=self.s_min, S_ref=self.S_ref,
                        n_window=self.n_window)

    def to_dict(self) -> dict:
        c = self.chosen
        return {"model": self.model, "S": self.S, "S_err": self.S_err, "S_err_stat": self.S_err_stat,
                "S_err_sys": self.S_err_sys, "chi2": c.chi2, "dof": c.dof, "p_value": c.p_value,
                "selection": self.selection, "acceptable": self.acceptable, "s_min": self.s_min,
                "S_ref": self.S_ref, "n": self.n_window, "theta_min": c.theta_min, "theta_max": c.theta_max,
                "weights": dict(self.weights), "models": {k: f.to_dict() for k, f in self.fits.items()}}


def _aicc_weights(aicc: dict) -> dict:
    """``exp(-(AICc - min)/2)`` normalised; models with infinite AICc get 0."""
    best = min(aicc.values(), default=math.inf)
    if not math.isfinite(best):
        raise ValueError(f"no model has a finite AICc (too few points for every model): {sorted(aicc)}")
    w = {k: (math.exp(-(a - best) / 2.0) if math.isfinite(a) else 0.0) for k, a in aicc.items()}
    tot = sum(w.values())
    return {k: v / tot for k, v in w.items()}


def _combine(fits: dict, base_weights: dict, selection: str, *, s_min, S_ref, n_window) -> FiniteBarrierFit:  # noqa: N803
    base = {k: float(base_weights.get(k, 0.0)) for k in fits}
    w = {k: (b if fits[k].dof > 0 and fits[k].p_value >= P_ACCEPT else 0.0) for k, b in base.items()}
    acceptable = sum(w.values()) > 0
    if not acceptable:
        w = dict(base)
    tot = sum(w.values())
    if not tot > 0:
        raise ValueError(f"no model has a weight: {base_weights!r} for the models {sorted(fits)}")
    w = {k: v / tot for k, v in w.items()}
    model = max(w, key=w.get)
    S = fits[model].S  # noqa: N806
    sys = math.sqrt(sum(wk * (fits[k].S - S) ** 2 for k, wk in w.items()))
    stat = fits[model].S_err
    return FiniteBarrierFit(model=model, S=S, S_err=math.hypot(stat, sys), S_err_stat=stat, S_err_sys=sys,
                            fits=dict(fits), weights=w, base_weights=base, selection=selection,
                            acceptable=acceptable, s_min=float(s_min), S_ref=float(S_ref),
                            n_window=int(n_window))


def fit_finite_barrier(theta, T, T_err, *, s_min: float = DEFAULT_S_MIN, S_ref: float | None = None,  # noqa: N803
                       models=DEFAULT_MODELS, theta_unit: float | None = None) -> FiniteBarrierFit:
    """The action of a scan from the models of ``log Z(theta)`` on the window ``S/theta >= s_min``.

    Fits every model of ``models`` (``fit_model``) to the points with
    ``S_ref/theta >= s_min (1 - WINDOW_TOL)`` and weighs them by this scan's AICc
    (``FiniteBarrierFit``). For one choice shared by many scans, reweigh the results with
    ``pooled_model_weights``.

    Parameters
    ----------
    theta, T, T_err : array_like, shape (n,)
        As ``fit_scaling``.
    s_min : float
        Smallest barrier ``S/theta`` fitted (default ``DEFAULT_S_MIN``).
    S_ref : float, optional
        The action that places the window. Default: the straight line through all points.
    models : sequence of str
        Keys of ``MODELS``; a model with more parameters than the window has points is skipped.
    theta_unit : float, optional
        As ``fit_model`` (the same for every model).

    Returns
    -------
    FiniteBarrierFit

    Raises
    ------
    ValueError
        Fewer points in the window than the smallest model needs to be ranked (``k + 2`` for
        ``k`` parameters: 5 for ``theta``, 4 for ``line``), an unknown model, or the checks of
        ``fit_model``.
    """
    th, t, e = _check_series(theta, T, T_err)
    if not (s_min >= 0 and math.isfinite(s_min)):
        raise ValueError(f"s_min must be finite and >= 0, got {s_min!r}")
    if S_ref is None:
        S_ref = fit_scaling(th, t, e).S  # noqa: N806
    unknown = [m for m in models if m not in MODELS]
    if unknown:
        raise ValueError(f"unknown model(s) {unknown!r} (known: {sorted(MODELS)})")
    if not models:
        raise ValueError("no models given")
    sel = S_ref / th >= s_min * (1.0 - WINDOW_TOL)
    # AICc ranks a model of k parameters from k + 2 points (n - k - 1 > 0): the smallest model decides
    need = min(4 + len(MODELS[m]) for m in models)
    if sel.sum() < need:
        raise ValueError(f"{int(sel.sum())} points with S/theta >= {s_min:g}: a finite-barrier fit of "
                         f"{'/'.join(models)} needs {need}")
    unit = float(theta_unit) if theta_unit is not None else float(1.0 / np.mean(1.0 / th[sel]))
    fits = {m: fit_model(th[sel], t[sel], e[sel], m, theta_unit=unit) for m in models
            if sel.sum() > 2 + len(MODELS[m])}
    return _combine(fits, _aicc_weights({k: f.aicc for k, f in fits.items()}), "AICc of this scan",
                    s_min=s_min, S_ref=S_ref, n_window=int(sel.sum()))


def pooled_model_weights(fbfits) -> dict:
    """Model weights ``exp(-sum AICc/2)`` from many scans that share the physics.

    One scan of 6-8 points cannot tell a 1% curvature from noise, many can: the AICc summed over
    the scans (models fitted in all of them) picks the model of ``log Z`` for all. Pass the
    result to ``FiniteBarrierFit.reweighted``.

    Parameters
    ----------
    fbfits : iterable of FiniteBarrierFit
        Scans that no model describes (``acceptable`` false, e.g. the end of the ``s = -1`` branch,
        which is not an exponential) are left out: they would vote with chi-squares of hundreds.

    Returns
    -------
    dict
        Model name -> weight (summing to 1); models missing from a scan are left out.
    """
    fbfits = [f for f in fbfits if f.acceptable]
    if not fbfits:
        raise ValueError("no acceptable fits to pool")
    common = set.intersection(*(set(f.fits) for f in fbfits))
    tot = {m: sum(f.fits[m].aicc for f in fbfits) for m in common}
    if not tot or not any(math.isfinite(v) for v in tot.values()):
        raise ValueError("no model has a finite AICc in every scan")
    return _aicc_weights(tot)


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
    th, t, e = _check_series(theta, T, T_err)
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
