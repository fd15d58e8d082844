"""Models of ``log T(theta)`` with finite-barrier corrections of ``log Z`` (``fit_model``,
``ModelFit``): ``c1 theta``, ``c1 theta + c2 theta^2``, ``b log theta`` or an additive time ``t0``."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ._line import check_series

__all__ = ["MODELS", "ModelFit", "fit_model"]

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

#: The parameters each model adds to ``("c0", "S")``, by name.
_PARAMS = {"line": (), "theta": ("c1",), "theta2": ("c1", "c2"), "log": ("b",), "t0": ("t0",)}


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

    @classmethod
    def from_dict(cls, d) -> ModelFit:
        """From ``to_dict`` (an analysis stores it per model): the same ``coef`` and goodness of fit,
        so the same ``log_T`` and ``slope``; of ``cov`` only the diagonal (the stored errors)."""
        model = str(d["model"])
        names = ("c0", "S") + _PARAMS[model]
        return cls(model=model, S=float(d["S"]), S_err=float(d["S_err"]), names=names,
                   coef=np.array([float(d[k]) for k in names]),
                   cov=np.diag([float(d[k + "_err"]) ** 2 for k in names]), chi2=float(d["chi2"]),
                   dof=int(d["dof"]), p_value=float(d["p_value"]), aicc=float(d["aicc"]), n=int(d["n"]),
                   theta_min=float(d["theta_min"]), theta_max=float(d["theta_max"]),
                   theta_unit=float(d["theta_unit"]))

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
    th, t, e = check_series(theta, T, T_err, n_min=k)
    x = 1.0 / th
    unit = float(theta_unit) if theta_unit is not None else float(1.0 / np.mean(x))
    if not (unit > 0 and math.isfinite(unit)):
        raise ValueError(f"theta_unit must be finite and > 0, got {theta_unit!r}")
    y, sig = np.log(t), e / t
    if model == "t0":
        coef, cov = _t0_fit(x, y, sig)
    else:
        coef, cov = _linear_fit(x, th / unit, y, sig, MODELS[model])
    names = ("c0", "S") + _PARAMS[model]
    m = ModelFit(model=model, S=float(coef[1]), S_err=float(math.sqrt(cov[1, 1])), names=names, coef=coef,
                 cov=cov, chi2=0.0, dof=int(th.size - k), p_value=math.nan, aicc=math.nan, n=int(th.size),
                 theta_min=float(th.min()), theta_max=float(th.max()), theta_unit=unit)
    r = (y - m.log_T(th)) / sig
    chi2 = float(r @ r)
    p = float(chdtrc(m.dof, chi2)) if m.dof > 0 else math.nan
    return replace(m, chi2=chi2, p_value=p, aicc=_aicc(chi2, k, m.n))
