"""Model selection of the finite-barrier fit: the models of ``_models`` on a window
``S/theta >= s_min``, weighed by their AICc (``fit_finite_barrier``, ``FiniteBarrierFit``), and
weights pooled over many scans (``pooled_model_weights``)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._status import Status
from ._line import check_series, fit_scaling
from ._models import MODELS, ModelFit, fit_model

__all__ = ["DEFAULT_MODELS", "DEFAULT_S_MIN", "P_ACCEPT", "WINDOW_TOL", "FiniteBarrierFit",
           "fit_finite_barrier", "pooled_model_weights"]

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
# the status of a fit without an acceptable model states this bound (and archives store that text)
assert Status.NO_ACCEPTABLE_MODEL == f"no model with p >= {P_ACCEPT:g}"
#: Relative tolerance of the window ``S_ref/theta >= s_min``: grids laid out at integer
#: ``S/theta`` of the theory keep their points when ``S_ref`` (a straight line) is ~1% low.
WINDOW_TOL = 0.02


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
    th, t, e = check_series(theta, T, T_err)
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
