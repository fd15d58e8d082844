"""Analysis of a sweep archive: scaling fits per constrained scan, asymmetry factors, WKB theory.

``analyze(archive_path)`` reads the sweep spec from ``/parameters`` (what ``run_sweep``
stored), groups the complete runs by the spec's groups and signs, fits
``log T = S/theta + log Z`` for each (``escape.fit.fit_scaling``) and the finite-barrier
models of ``log Z(theta)`` (``escape.fit.fit_finite_barrier``), computes the WKB actions
(all cumulants and the third-cumulant truncation) and the asymmetry factors

- ``Gamma_T^n = T_+/T_- - 1`` from the simulated times at the group's reference ``theta``
  (from the two fitted lines there when no point sits exactly at it),
- ``Gamma_S^n = exp((S_+ - S_-)/theta_ref) - 1`` from the fitted actions,
- ``Gamma_S`` (all cumulants) and ``Gamma_S^3`` from the WKB actions,

and stores everything in ``/analysis/sweep`` (replaced on every rerun), with a digest of its
inputs (the spec and the uuids of the complete runs) so that ``stored_analysis`` tells a
current stored analysis from a stale one.

The result is a tree of frozen dataclasses: ``SweepAnalysis`` -> ``GroupAnalysis`` (one per
group of the spec) -> ``SignAnalysis`` (``plus``, ``minus``) with the ``Points``, the straight
line (``escape.fit.ScalingFit``), the ``CorrectedFit`` and the ``TheoryAction`` of each
cumulant mode; ``Asymmetry`` per group. ``to_dict``/``from_dict`` map each to the nested
mapping stored in the archive (layout: ``docs/archive.md``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from .analysis_theory import MODES, sweep_theory, wkb_actions
from .fit import (
    DEFAULT_S_MIN,
    P_ACCEPT,
    ScalingFit,
    fit_finite_barrier,
    fit_scaling,
    gamma_S,
    gamma_T,
    gamma_T_from_fits,
    pooled_model_weights,
)

__all__ = ["analyze", "analyze_runs", "stored_analysis", "load_sweep", "wkb_actions", "format_table",
           "precision_rows", "write_precision_json", "SweepAnalysis", "GroupAnalysis", "SignAnalysis",
           "Points", "CorrectedFit", "TheoryAction", "Asymmetry", "ANALYSIS_NAME", "ANALYSIS_VERSION",
           "SIGN_KEYS", "MODES", "FB_S_MIN"]

#: Name of the analysis group under ``/analysis``.
ANALYSIS_NAME = "sweep"
#: Version of what ``analyze`` computes; a stored analysis of another version is stale.
ANALYSIS_VERSION = 1
#: Keys of the two signs in the results.
SIGN_KEYS = {1: "plus", -1: "minus"}
#: The WKB cumulant modes: all cumulants, third-cumulant truncation.
_NAN = float("nan")
#: Smallest ``S/theta`` of the finite-barrier fit (``escape.fit.DEFAULT_S_MIN``).
FB_S_MIN = DEFAULT_S_MIN


# ==================================================================================== result types
def _same(a, b) -> bool:
    """Equality of the nested mappings of ``to_dict`` (arrays element-wise, NaN equal to NaN)."""
    if isinstance(a, Mapping) or isinstance(b, Mapping):
        return (isinstance(a, Mapping) and isinstance(b, Mapping) and a.keys() == b.keys()
                and all(_same(a[k], b[k]) for k in a))
    if isinstance(a, (np.ndarray, list, tuple)) or isinstance(b, (np.ndarray, list, tuple)):
        x, y = np.asarray(a), np.asarray(b)
        if x.shape != y.shape:
            return False
        if x.dtype.kind in "biuf" and y.dtype.kind in "biuf":
            return bool(np.array_equal(x, y, equal_nan=x.dtype.kind == "f" or y.dtype.kind == "f"))
        return x.tolist() == y.tolist()
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


class _Record:
    """Equality through ``to_dict`` (the dataclasses hold arrays)."""

    __hash__ = None

    def __eq__(self, other) -> bool:
        return type(self) is type(other) and _same(self.to_dict(), other.to_dict())


@dataclass(frozen=True, eq=False)
class Points(_Record):
    """The simulated points of one group and sign, in increasing ``1/theta``.

    Attributes
    ----------
    id : tuple of str, shape (n,)
        Point ids of the spec.
    theta : ndarray, shape (n,)
        Noise intensity (dimensionless).
    T, T_err : ndarray, shape (n,)
        Mean escape time and its standard error (model time units).
    naive_mean : ndarray, shape (n,)
        Mean of the recorded escape times (model time units).
    events, censored, particle_steps : ndarray of int64, shape (n,)
        Escapes, particles still in flight at the end, simulated particle-steps.
    wall_s : ndarray, shape (n,)
        Wall time of each run (s).
    fit : ndarray of bool, shape (n,)
        Whether the point is in the spec's fit window (the straight line).
    residual : ndarray, shape (n,), or None
        ``(log T - line)/(T_err/T)`` of every point (None without a line).
    delta_U : float
        Barrier height of the group.
    """

    id: tuple
    theta: np.ndarray
    T: np.ndarray
    T_err: np.ndarray
    naive_mean: np.ndarray
    events: np.ndarray
    censored: np.ndarray
    particle_steps: np.ndarray
    wall_s: np.ndarray
    fit: np.ndarray
    residual: np.ndarray | None
    delta_U: float

    @property
    def inv_theta(self) -> np.ndarray:
        """``1/theta``."""
        return 1.0 / self.theta

    @property
    def dU_over_theta(self) -> np.ndarray:  # noqa: N802
        """``DeltaU/theta``."""
        return self.delta_U / self.theta

    def to_dict(self) -> dict:
        d = {"id": list(self.id), "theta": self.theta, "inv_theta": self.inv_theta,
             "dU_over_theta": self.dU_over_theta, "T": self.T, "T_err": self.T_err,
             "naive_mean": self.naive_mean, "events": self.events, "censored": self.censored,
             "particle_steps": self.particle_steps, "wall_s": self.wall_s, "fit": self.fit}
        if self.residual is not None:
            d["residual"] = self.residual
        return d

    @classmethod
    def from_dict(cls, d: Mapping, delta_U: float) -> Points:  # noqa: N803
        def arr(k, dtype=float):
            return np.asarray(d[k], dtype=dtype).reshape(-1)

        ids = d["id"]
        ids = (ids,) if isinstance(ids, str) else tuple(str(i) for i in ids)
        return cls(id=ids, theta=arr("theta"), T=arr("T"), T_err=arr("T_err"), naive_mean=arr("naive_mean"),
                   events=arr("events", np.int64), censored=arr("censored", np.int64),
                   particle_steps=arr("particle_steps", np.int64), wall_s=arr("wall_s"),
                   fit=arr("fit", bool), residual=arr("residual") if "residual" in d else None,
                   delta_U=float(delta_U))


def _line_dict(f: ScalingFit, dU: float) -> dict:  # noqa: N803
    d = f.to_dict()
    d["S_over_dU"] = f.S / dU
    d["S_over_dU_err"] = f.S_err / dU
    d["cov_logZ_logZ"] = float(f.cov[1, 1])
    d["cov_S_S"] = float(f.cov[0, 0])
    return d


def _line_from_dict(d: Mapping) -> ScalingFit:
    c01 = float(d["cov_S_logZ"])
    cov = np.array([[float(d["cov_S_S"]), c01], [c01, float(d["cov_logZ_logZ"])]])
    return ScalingFit(S=float(d["S"]), S_err=float(d["S_err"]), logZ=float(d["logZ"]),
                      logZ_err=float(d["logZ_err"]), cov=cov, chi2=float(d["chi2"]), dof=int(d["dof"]),
                      p_value=float(d["p_value"]), n=int(d["n"]), theta_min=float(d["theta_min"]),
                      theta_max=float(d["theta_max"]))


@dataclass(frozen=True, eq=False)
class CorrectedFit(_Record):
    """The finite-barrier (corrected) action of one group and sign (``fit.FiniteBarrierFit``
    on ``S/theta >= FB_S_MIN``, its models weighed by the AICc pooled over the sweep's scans).

    Attributes
    ----------
    model : str
        The chosen model of ``log Z(theta)``.
    S, S_err, S_err_stat, S_err_sys : float
        Action, its total error and the statistical and model parts (as ``theta``).
    chi2, dof, p_value : float, int, float
        Goodness of the chosen model's fit.
    selection : str
        How the model weights were found.
    acceptable : bool
        Whether any model has ``p >= P_ACCEPT``.
    s_min, S_ref : float
        The window ``S_ref/theta >= s_min``.
    n : int
        Points in the window.
    theta_min, theta_max : float
        The window's ``theta`` range.
    weights : dict
        Model name -> weight.
    models : dict
        Model name -> ``ModelFit.to_dict()`` of every model on the window.
    escapes_min : int
        Fewest escapes of a point in the window.
    status : str
        ``"ok"``, or why no model is acceptable.
    delta_U : float
        Barrier height of the group.
    """

    model: str
    S: float
    S_err: float
    S_err_stat: float
    S_err_sys: float
    chi2: float
    dof: int
    p_value: float
    selection: str
    acceptable: bool
    s_min: float
    S_ref: float
    n: int
    theta_min: float
    theta_max: float
    weights: dict
    models: dict
    escapes_min: int
    status: str
    delta_U: float

    @property
    def S_over_dU(self) -> float:  # noqa: N802
        return self.S / self.delta_U

    @property
    def S_over_dU_err(self) -> float:  # noqa: N802
        return self.S_err / self.delta_U

    @property
    def S_over_theta_max(self) -> float:  # noqa: N802
        """The largest ``S/theta`` of the window."""
        return self.S / self.theta_min

    @classmethod
    def build(cls, fb, points: Points) -> CorrectedFit:
        """From a ``fit.FiniteBarrierFit`` and the points it was fitted on."""
        d = fb.to_dict()
        inw = (points.theta >= d["theta_min"]) & (points.theta <= d["theta_max"])
        return cls.from_dict(dict(d, escapes_min=int(np.min(points.events[inw])),
                                  status="ok" if fb.acceptable else f"no model with p >= {P_ACCEPT:g}"),
                             points.delta_U)

    def to_dict(self) -> dict:
        dU = self.delta_U
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "delta_U"}
        d["weights"], d["models"] = dict(self.weights), {k: dict(v) for k, v in self.models.items()}
        d.update(S_over_dU=self.S / dU, S_over_dU_err=self.S_err / dU,
                 S_over_dU_err_stat=self.S_err_stat / dU, S_over_dU_err_sys=self.S_err_sys / dU,
                 S_over_theta_max=self.S_over_theta_max)
        return d

    @classmethod
    def from_dict(cls, d: Mapping, delta_U: float) -> CorrectedFit:  # noqa: N803
        kinds = {"dof": int, "n": int, "escapes_min": int, "acceptable": bool, "model": str,
                 "selection": str, "status": str}
        kw = {f.name: kinds.get(f.name, float)(d[f.name]) for f in dataclasses.fields(cls)
              if f.name not in ("weights", "models", "delta_U")}
        return cls(**kw, weights={k: float(v) for k, v in d["weights"].items()},
                   models={k: dict(v) for k, v in d["models"].items()}, delta_U=float(delta_U))


@dataclass(frozen=True, eq=False)
class TheoryAction(_Record):
    """The WKB action of one problem and cumulant mode.

    Attributes
    ----------
    S, S_over_dU : float
        Action and ``S/DeltaU`` (NaN without a connection).
    exists : bool
        Whether a heteroclinic connection was found.
    status : str
        The solver's status, ``"continued"`` when found by continuation along the scan, or the
        error met.
    """

    S: float
    S_over_dU: float  # noqa: N815
    exists: bool
    status: str

    def to_dict(self) -> dict:
        return {"S": self.S, "S_over_dU": self.S_over_dU, "exists": self.exists, "status": self.status}

    @classmethod
    def from_dict(cls, d: Mapping) -> TheoryAction:
        return cls(S=float(d["S"]), S_over_dU=float(d["S_over_dU"]), exists=bool(d["exists"]),
                   status=str(d["status"]))


@dataclass(frozen=True, eq=False)
class SignAnalysis(_Record):
    """One group and sign: points, straight line, corrected fit and theory.

    Attributes
    ----------
    sign : int
        +1 or -1.
    delta_U : float
        Barrier height of the group.
    points : Points or None
        None when no point of this sign is complete.
    line : escape.fit.ScalingFit or None
        ``log T = S/theta + log Z`` on the spec's fit points (None with fewer than two).
    corrected : CorrectedFit or None
        The finite-barrier fit (None when there is no line or too few points in its window).
    corrected_status : str
        Why there is no corrected fit although there is a line (empty otherwise).
    theory : mapping
        Cumulant mode (``MODES``) -> ``TheoryAction`` (empty without theory).
    """

    sign: int
    delta_U: float
    points: Points | None = None
    line: ScalingFit | None = None
    corrected: CorrectedFit | None = None
    corrected_status: str = ""
    theory: Mapping = field(default_factory=dict)

    @property
    def escapes(self) -> int:
        return 0 if self.points is None else int(sum(self.points.events.tolist()))

    @property
    def wall_s(self) -> float:
        return 0.0 if self.points is None else float(sum(self.points.wall_s.tolist()))

    def line_S_over_dU(self) -> tuple[float, float]:  # noqa: N802
        """``(S/DeltaU, error)`` of the straight line; NaN without one."""
        f = self.line
        return (_NAN, _NAN) if f is None else (f.S / self.delta_U, f.S_err / self.delta_U)

    def theory_S(self, mode: str) -> TheoryAction | None:  # noqa: N802
        return self.theory.get(mode)

    def to_dict(self) -> dict:
        d: dict = {}
        if self.points is not None:
            d["points"] = self.points.to_dict()
        d["escapes"], d["wall_s"] = self.escapes, self.wall_s
        if self.line is not None:
            d["fit"] = _line_dict(self.line, self.delta_U)
        if self.corrected is not None:
            d["fit_corrected"] = self.corrected.to_dict()
        elif self.corrected_status:
            d["fit_corrected"] = {"model": "none", "status": self.corrected_status}
        if self.theory:
            d["theory"] = {m: t.to_dict() for m, t in self.theory.items()}
        return d

    @classmethod
    def from_dict(cls, d: Mapping, sign: int, delta_U: float) -> SignAnalysis:  # noqa: N803
        c = d.get("fit_corrected") or {}
        ok = "S" in c
        return cls(sign=int(sign), delta_U=float(delta_U),
                   points=Points.from_dict(d["points"], delta_U) if "points" in d else None,
                   line=_line_from_dict(d["fit"]) if "fit" in d else None,
                   corrected=CorrectedFit.from_dict(c, delta_U) if ok else None,
                   corrected_status="" if ok else str(c.get("status", "")),
                   theory={m: TheoryAction.from_dict(t) for m, t in (d.get("theory") or {}).items()})


@dataclass(frozen=True, eq=False)
class Asymmetry(_Record):
    """The asymmetry factors of one group at ``theta_ref`` (NaN where not computable).

    Attributes
    ----------
    gamma_T_n, gamma_T_n_err : float
        ``T_+/T_- - 1`` from the simulated times at ``theta_ref`` (or the fitted lines there:
        ``gamma_T_n_source``).
    gamma_T_fit, gamma_T_fit_err : float
        The same from the two fitted lines.
    gamma_S_n, gamma_S_n_err : float
        ``exp((S_+ - S_-)/theta_ref) - 1`` from the straight-line actions.
    gamma_S_all, gamma_S_3 : float
        The same from the WKB actions (all cumulants, third cumulant).
    theta_ref : float
        Reference noise intensity of the group.
    gamma_T_n_source : str
        ``"points"``, ``"fits"`` or ``"none"``.
    """

    gamma_T_n: float = _NAN
    gamma_T_n_err: float = _NAN
    gamma_T_fit: float = _NAN
    gamma_T_fit_err: float = _NAN
    gamma_S_n: float = _NAN
    gamma_S_n_err: float = _NAN
    gamma_S_all: float = _NAN
    gamma_S_3: float = _NAN
    theta_ref: float = _NAN
    gamma_T_n_source: str = "none"

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping) -> Asymmetry:
        return cls(**{f.name: (str if f.name == "gamma_T_n_source" else float)(d[f.name])
                      for f in dataclasses.fields(cls)})


_GROUP_SCALARS = ("scan", "theta_ref", "description", "ratio", "current", "lam_over_theta", "gauss_share",
                  "alpha", "delta_U", "points_total", "points_done")


@dataclass(frozen=True, eq=False)
class GroupAnalysis(_Record):
    """One group of the spec: its parameters, both signs and the asymmetry factors.

    Attributes
    ----------
    id, scan, description : str
        Group id, scan kind (``"gauss"``, ``"ratio"``, ``"poisson"``, ``"fig2"``, ...) and text.
    theta_ref : float
        Reference ``theta`` of the asymmetry factors (NaN if none).
    ratio, current, lam_over_theta, gauss_share, alpha, delta_U : float
        The group's noise ratio ``r``, ``I``, the WKB groups, the damping and the barrier.
    points_total, points_done : int
        Points of the spec and complete runs.
    plus, minus : SignAnalysis or None
        None when the spec has no point of that sign.
    gamma : Asymmetry
    """

    id: str
    scan: str
    theta_ref: float
    description: str
    ratio: float
    current: float
    lam_over_theta: float
    gauss_share: float
    alpha: float
    delta_U: float
    points_total: int
    points_done: int
    plus: SignAnalysis | None
    minus: SignAnalysis | None
    gamma: Asymmetry

    @property
    def inv_current(self) -> float:
        return 1.0 / self.current if self.current > 0 else _NAN

    def sign(self, s: int) -> SignAnalysis | None:
        """The ``SignAnalysis`` of ``s`` (+1 or -1)."""
        return self.plus if s > 0 else self.minus

    def signs(self):
        """``(sign, SignAnalysis)`` of the signs present, ``+1`` first."""
        return [(s, b) for s, b in ((1, self.plus), (-1, self.minus)) if b is not None]

    @property
    def escapes(self) -> int:
        return int(sum(b.escapes for _, b in self.signs()))

    @property
    def wall_s(self) -> float:
        return float(sum(b.wall_s for _, b in self.signs()))

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in _GROUP_SCALARS[:5]}
        d["inv_current"] = self.inv_current
        d.update({k: getattr(self, k) for k in _GROUP_SCALARS[5:]})
        for s, b in self.signs():
            d[SIGN_KEYS[s]] = b.to_dict()
        d["gamma"] = self.gamma.to_dict()
        d["escapes"], d["wall_s"] = self.escapes, self.wall_s
        return d

    @classmethod
    def from_dict(cls, gid: str, d: Mapping) -> GroupAnalysis:
        dU = float(d["delta_U"])
        kw = {k: (str if k in ("scan", "description") else int if k.startswith("points_") else float)(
            d.get(k, "")) for k in _GROUP_SCALARS}
        return cls(id=str(gid), **kw, gamma=Asymmetry.from_dict(d["gamma"]),
                   **{key: SignAnalysis.from_dict(d[key], s, dU) if key in d else None
                      for s, key in SIGN_KEYS.items()})


@dataclass(frozen=True, eq=False)
class SweepAnalysis(_Record):
    """The analysis of one sweep (what ``analyze`` returns and stores).

    Attributes
    ----------
    archive : str
        Where the runs came from.
    sweep : str
        The spec's name.
    delta_U : float
        The barrier of every point (NaN when they differ).
    missing : tuple of str
        Point ids of the spec without a complete run.
    groups : mapping
        Group id -> ``GroupAnalysis``, in the spec's order.
    theory : bool
        Whether the WKB actions were computed.
    inputs : str
        Digest of the spec and the complete runs' uuids (``""`` when not from an archive).
    version : int
        ``ANALYSIS_VERSION`` of the code that computed it.
    """

    archive: str
    sweep: str
    delta_U: float
    missing: tuple
    groups: Mapping
    theory: bool = True
    inputs: str = ""
    version: int = ANALYSIS_VERSION

    def of_scans(self, scans) -> list[GroupAnalysis]:
        """The groups whose ``scan`` is in ``scans``, in the spec's order."""
        return [g for g in self.groups.values() if g.scan in scans]

    def to_dict(self) -> dict:
        return {"archive": self.archive, "sweep": self.sweep, "missing": list(self.missing),
                "groups": {gid: g.to_dict() for gid, g in self.groups.items()},
                "group_order": list(self.groups), "delta_U": self.delta_U,
                "theory": self.theory, "inputs": self.inputs, "analysis_version": self.version}

    @classmethod
    def from_dict(cls, d: Mapping) -> SweepAnalysis:
        missing = d.get("missing", ())
        missing = (missing,) if isinstance(missing, str) else tuple(str(m) for m in missing)
        stored = d.get("groups") or {}
        order = d.get("group_order", list(stored))  # HDF5 lists groups by name: the spec's order
        order = [order] if isinstance(order, str) else list(order)
        groups = {gid: GroupAnalysis.from_dict(gid, stored[gid]) for gid in order}
        return cls(archive=str(d.get("archive", "")), sweep=str(d.get("sweep", "")),
                   delta_U=float(d["delta_U"]), missing=missing, groups=groups,
                   theory=bool(d.get("theory", True)), inputs=str(d.get("inputs", "")),
                   version=int(d.get("analysis_version", 0)))


# ==================================================================================== inputs
def load_sweep(archive_path):
    """The ``Sweep`` whose spec ``run_sweep`` stored in ``/parameters`` of the archive."""
    from . import archive
    from .sweep._spec import parse_spec

    try:
        params = archive.get_parameters(archive_path)
    except KeyError:
        params = {}
    text = params.get("sweep_spec")
    if not text:
        raise ValueError(f"{archive_path}: no sweep spec in /parameters (not written by 'escape sweep')")
    return parse_spec(text, source=f"{archive_path}:/parameters/sweep_spec")


def _inputs_digest(archive_path) -> str:
    """Digest of what an analysis of ``archive_path`` depends on: the stored spec text and the
    uuids of the complete runs (a run rewritten or added changes it)."""
    from . import archive

    try:
        spec = archive.get_parameters(archive_path).get("sweep_spec", "")
    except KeyError:
        spec = ""
    body = json.dumps({"spec": spec, "runs": archive.run_uuids(archive_path)}, sort_keys=True)
    return hashlib.sha256(body.encode()).hexdigest()[:32]


def stored_analysis(archive_path, *, theory: bool = True) -> SweepAnalysis | None:
    """The analysis stored in ``/analysis/sweep`` if it is current, else None.

    Current: written by this ``ANALYSIS_VERSION``, with (``theory``) or without the WKB
    actions as asked, from the spec and complete runs the archive holds now (their digest).
    """
    from . import archive

    try:
        d = archive.read_analysis(archive_path, ANALYSIS_NAME)
    except (ValueError, KeyError):
        return None
    if (int(d.get("analysis_version", 0)) != ANALYSIS_VERSION or bool(d.get("theory", not theory)) != theory
            or d.get("inputs") != _inputs_digest(archive_path)):
        return None
    return SweepAnalysis.from_dict(d)


# ==================================================================================== theory
# ==================================================================================== analysis
def _points(pts, runs, dU) -> Points:  # noqa: N803
    """The ``Points`` of one sign, sorted by ``1/theta``."""
    theta = np.array([p.problem.theta for p in pts])
    order = np.argsort(1.0 / theta)
    pts = [pts[i] for i in order]

    def col(k, dtype=float):
        return np.array([getattr(runs[p.id], k) for p in pts], dtype=dtype)

    return Points(id=tuple(p.id for p in pts), theta=theta[order], T=col("mean_time"), T_err=col("stderr"),
                  naive_mean=col("naive_mean"), events=col("events", np.int64),
                  censored=col("censored", np.int64), particle_steps=col("particle_steps", np.int64),
                  wall_s=col("wall_s"), fit=np.array([p.fit for p in pts], dtype=bool), residual=None,
                  delta_U=float(dU))


def _fit_sign(pts: Points):
    """``(points with residuals, line, FiniteBarrierFit or None, status)`` of one sign."""
    theta, T, err = pts.theta, pts.T, pts.T_err  # noqa: N806
    ok = pts.fit & np.isfinite(T) & (err > 0)
    if not (ok.sum() >= 2 and np.ptp(1.0 / theta[ok]) > 0):
        return pts, None, None, ""
    f = fit_scaling(theta[ok], T[ok], err[ok])
    # Residuals of every point (fitted or not) in standard errors: where scaling holds.
    pts = dataclasses.replace(pts, residual=(np.log(T) - f.log_T(theta)) / (err / T))
    try:
        # Every point with a time (not only the spec's fit points): the window is S/theta >= FB_S_MIN.
        usable = np.isfinite(T) & (err > 0)
        fb = fit_finite_barrier(theta[usable], T[usable], err[usable], s_min=FB_S_MIN, S_ref=f.S,
                                theta_unit=pts.delta_U)
        return pts, f, fb, ""
    except ValueError as exc:  # too few points in the window: the straight line only
        return pts, f, None, str(exc)


def _pooled(fbs: list) -> list:
    """Every scan's finite-barrier fit reweighed by the AICc pooled over all scans of the sweep."""
    try:
        w = pooled_model_weights(fbs)
    except ValueError:
        return fbs
    sel = f"AICc pooled over {sum(f.acceptable for f in fbs)} scans"
    return [fb.reweighted(w, sel) for fb in fbs]


def analyze(archive_path, *, write: bool = True, theory: bool = True) -> SweepAnalysis:
    """Fit every constrained scan of a sweep archive and compute the asymmetry factors.

    Parameters
    ----------
    archive_path : str or os.PathLike
        Archive written by ``run_sweep`` (complete runs only are used; missing points are
        listed in ``missing``).
    write : bool
        Store the result in ``/analysis/sweep`` (replacing a previous analysis).
    theory : bool
        Compute the WKB actions (all cumulants and third cumulant) of every group and sign.

    Returns
    -------
    SweepAnalysis
        Per group of the spec (``groups``): the points of each sign, the straight line on the
        spec's fit points (``escape.fit.fit_scaling``), the finite-barrier fit on
        ``S/theta >= FB_S_MIN`` (``escape.fit.fit_finite_barrier``, its models weighed by the
        AICc pooled over every scan of the sweep), the WKB actions and the asymmetry factors.
    """
    from . import archive

    sweep = load_sweep(archive_path)
    complete = set(archive.list_runs(archive_path))
    runs = archive.read_runs(archive_path, [p.id for p in sweep.points if p.id in complete],
                             times=False)  # the summaries alone: no escape times read
    out = dataclasses.replace(analyze_runs(sweep, runs, theory=theory, source=str(archive_path)),
                              inputs=_inputs_digest(archive_path))
    if write:
        archive.write_analysis(archive_path, ANALYSIS_NAME, _storable(out.to_dict()))
    return out


def analyze_runs(sweep, runs: Mapping, *, theory: bool = True, source: str = "") -> SweepAnalysis:
    """The analysis of ``analyze`` from run summaries instead of an archive.

    ``runs`` maps point ids of ``sweep`` to objects with ``mean_time``, ``stderr``,
    ``naive_mean``, ``events``, ``censored``, ``particle_steps`` and ``wall_s`` (a
    ``SimulationResult``, or the per-run summaries ``SimulationResult.summary()`` exported from
    an archive that stayed elsewhere). Points without an entry are listed as missing.
    """
    missing = tuple(p.id for p in sweep.points if p.id not in runs)
    dUs = {p.problem.delta_U for p in sweep.points}
    parts: dict = {}  # gid -> (ref, group, {sign: [points, line, fb, status, theory]})

    def order(item):  # the Poisson scan in increasing 1/I, so that continuation follows it
        gid, g = item
        ref = next((p.problem for p in sweep.points if p.group == gid), None)
        return (g.scan != "poisson", 1.0 / ref.current if ref is not None and ref.current > 0 else 0.0)

    walk = [(gid, g) for gid, g in sorted(sweep.groups.items(), key=order)
            if any(p.group == gid for p in sweep.points)]
    # the WKB actions of every group and sign, once (kept in the user's cache: analysis_theory)
    theory_of = sweep_theory(sweep, [gid for gid, _ in walk]) if theory else {}
    for gid, g in walk:
        allpts = [p for p in sweep.points if p.group == gid]
        if not allpts:
            continue
        ref = allpts[0].problem
        signs = {}
        for s in SIGN_KEYS:
            sall = [p for p in allpts if p.problem.sign == s]
            if not sall:
                continue
            spts = [p for p in sall if p.id in runs]
            part = list(_fit_sign(_points(spts, runs, ref.delta_U))) if spts else [None, None, None, ""]
            th = {m: TheoryAction.from_dict(d) for m, d in theory_of.get(gid, {}).get(s, {}).items()}
            signs[s] = part + [th]
        parts[gid] = (ref, g, signs, sum(p.id in runs for p in allpts), len(allpts))
    fb_keys = [(gid, s) for gid, (_, _, signs, *_) in parts.items() for s, part in signs.items()
               if part[2] is not None]
    for (gid, s), fb in zip(fb_keys, _pooled([parts[gid][2][s][2] for gid, s in fb_keys]), strict=True):
        parts[gid][2][s][2] = fb
    groups = {}
    for gid in sweep.groups:
        if gid not in parts:
            continue
        ref, g, signs, done, total = parts[gid]
        dU = float(ref.delta_U)
        blocks = {s: SignAnalysis(sign=s, delta_U=dU, points=pts, line=line,
                                  corrected=None if fb is None else CorrectedFit.build(fb, pts),
                                  corrected_status=status, theory=th)
                  for s, (pts, line, fb, status, th) in signs.items()}
        wg = ref.wkb_groups
        groups[gid] = GroupAnalysis(
            id=gid, scan=g.scan, theta_ref=g.theta_ref if g.theta_ref is not None else _NAN,
            description=g.description, ratio=float(ref.ratio), current=float(ref.current),
            lam_over_theta=float(wg["lam_over_theta"]), gauss_share=float(wg["gauss_share"]),
            alpha=float(ref.alpha), delta_U=dU, points_total=total, points_done=done,
            plus=blocks.get(1), minus=blocks.get(-1), gamma=_asymmetry(blocks, g.theta_ref))
    return SweepAnalysis(archive=source, sweep=sweep.name, missing=missing, groups=groups,
                         delta_U=float(next(iter(dUs))) if len(dUs) == 1 else _NAN, theory=theory)


def _asymmetry(blocks: Mapping, theta_ref) -> Asymmetry:
    """The ``Asymmetry`` of a group from its ``{sign: SignAnalysis}``."""
    if theta_ref is None:
        return Asymmetry()
    gam: dict = {"theta_ref": float(theta_ref)}
    if 1 not in blocks or -1 not in blocks:
        return Asymmetry(**gam)
    plus, minus = blocks[1], blocks[-1]
    if plus.line is not None and minus.line is not None:
        gam["gamma_S_n"], gam["gamma_S_n_err"] = gamma_S(plus.line.S, plus.line.S_err, minus.line.S,
                                                         minus.line.S_err, theta_ref)
        gam["gamma_T_fit"], gam["gamma_T_fit_err"] = gamma_T_from_fits(plus.line, minus.line, theta_ref)
    at = {}
    for s, b in blocks.items():
        if b.points is None:
            continue
        hit = [i for i, th in enumerate(b.points.theta) if math.isclose(th, theta_ref, rel_tol=1e-9)]
        if hit:
            at[s] = (b.points.T[hit[0]], b.points.T_err[hit[0]])
    if 1 in at and -1 in at:
        gam["gamma_T_n"], gam["gamma_T_n_err"] = gamma_T(*at[1], *at[-1])
        gam["gamma_T_n_source"] = "points"
    elif np.isfinite(gam.get("gamma_T_fit", _NAN)):
        gam["gamma_T_n"], gam["gamma_T_n_err"] = gam["gamma_T_fit"], gam["gamma_T_fit_err"]
        gam["gamma_T_n_source"] = "fits"
    for mode, key in (("all", "gamma_S_all"), ("3", "gamma_S_3")):
        tp, tm = plus.theory.get(mode), minus.theory.get(mode)
        if tp is not None and tm is not None and tp.exists and tm.exists:
            gam[key] = gamma_S(tp.S, 0.0, tm.S, 0.0, theta_ref)[0]
    return Asymmetry(**gam)


def _storable(o):
    """Mappings of arrays, numbers and strings that ``archive.write_analysis`` accepts."""
    if isinstance(o, Mapping):
        return {str(k): _storable(v) for k, v in o.items() if v is not None}
    if isinstance(o, list):
        if o and all(isinstance(v, str) for v in o):
            return o
        if not o:
            return np.zeros(0)
        return np.asarray(o)
    return o


# ==================================================================================== precision rows
def precision_rows(result: SweepAnalysis) -> list[dict]:
    """One row per group and sign with a straight line: the corrected and straight-line action.

    Returns
    -------
    list of dict
        ``group``, ``sign`` (``"+"`` or ``"-"``), ``ratio``, ``current``, ``S_over_dU``
        (finite-barrier fit), ``S_over_dU_err`` (its statistical and model errors combined),
        ``S_over_dU_err_stat``, ``S_over_dU_err_sys``, ``S_over_dU_line`` and
        ``S_over_dU_line_err`` (the straight line on the spec's fit points),
        ``S_over_dU_all`` and ``S_over_dU_3`` (WKB; NaN without a connection),
        ``S_over_theta_max``, ``model``, ``chi2``, ``dof``, ``p_value``, ``escapes_min`` (of
        the corrected fit's window) and ``status``.
    """
    rows = []
    for gid, g in result.groups.items():
        for s, b in g.signs():
            if b.line is None:
                continue
            c = b.corrected
            cd = {} if c is None else c.to_dict()
            th = {m: t.S_over_dU for m, t in b.theory.items()}
            line, line_err = b.line_S_over_dU()
            rows.append({
                "group": gid, "sign": "+" if s > 0 else "-", "ratio": g.ratio, "current": g.current,
                "S_over_dU": cd.get("S_over_dU", _NAN), "S_over_dU_err": cd.get("S_over_dU_err", _NAN),
                "S_over_dU_err_stat": cd.get("S_over_dU_err_stat", _NAN),
                "S_over_dU_err_sys": cd.get("S_over_dU_err_sys", _NAN),
                "S_over_dU_line": line, "S_over_dU_line_err": line_err,
                "S_over_dU_all": th.get("all", _NAN), "S_over_dU_3": th.get("3", _NAN),
                "S_over_theta_max": cd.get("S_over_theta_max", _NAN),
                "model": c.model if c is not None else "none",
                "chi2": cd.get("chi2", _NAN), "dof": cd.get("dof", 0), "p_value": cd.get("p_value", _NAN),
                "escapes_min": cd.get("escapes_min", 0),
                "status": c.status if c is not None else (b.corrected_status or "no fit"),
            })
    return rows


def write_precision_json(result: SweepAnalysis, path) -> list[dict]:
    """Write ``{"source", "sweep", "s_min", "groups": precision_rows(result)}`` to ``path``
    (NaN as null)."""
    from .archive import jsonable

    rows = precision_rows(result)
    doc = {"source": result.archive, "sweep": result.sweep, "s_min": FB_S_MIN, "groups": rows}
    with open(path, "w") as f:
        json.dump(jsonable(doc, nonfinite_as_null=True), f, indent=1)
        f.write("\n")
    return rows


# ==================================================================================== printing
def _fmt(v, err=None, digits=4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if err is None or not math.isfinite(err):
        return f"{v:.{digits}g}"
    return f"{v:.{digits}g}+-{err:.2g}"


def _fix(v, err=None, decimals=4) -> str:
    """``v`` (and ``+-err``) with a fixed number of decimals; ``-`` when missing."""
    if v is None or not math.isfinite(float(v)):
        return "-"
    if err is None or not math.isfinite(float(err)):
        return f"{v:.{decimals}f}"
    return f"{v:.{decimals}f}+-{err:.{decimals}f}"


def _fix_gamma(v, err=None) -> str:
    """A ``Gamma`` as ``_fix``; within 0.01 of -1 as ``-1+d`` (``d`` in 3 significant digits)."""
    if v is None or not math.isfinite(float(v)) or 1.0 + v >= 0.01:
        return _fix(v, err)
    e = "" if err is None or not math.isfinite(float(err)) else f"+-{err:.2e}"
    return f"-1+{1.0 + v:.2e}{e}"


LEGEND = ("S/dU line: straight line log T = log Z + S/theta on the spec's fit points (paper spec: "
          "S/theta 4..8); S/dU corr: finite-barrier fit on S/theta >= {s_min:g} (escape.fit."
          "fit_finite_barrier), its error statistical and model spread combined, 'model' the model of "
          "log Z chosen; theory: all = all cumulants, 3rd = third-cumulant truncation; '-' = none "
          "(no fit, or no WKB connection)")


def format_table(result: SweepAnalysis) -> str:
    """The analysis as a plain-text table (what ``escape analyze`` prints)."""
    lines = [f"archive {result.archive}  sweep {result.sweep}  DeltaU = {_fmt(result.delta_U)}"]
    if result.missing:
        lines.append(f"missing points ({len(result.missing)}): {', '.join(result.missing[:8])}"
                     + (" ..." if len(result.missing) > 8 else ""))
    hdr = (f"{'group':<18} {'sign':<4} {'r':>5} {'1/I':>6} {'pts':>4} {'escapes':>9} "
           f"{'S/dU line':>16} {'chi2/dof':>9} {'p':>6} {'S/dU corr':>16} {'model':>6} {'chi2/dof':>9} "
           f"{'S/dU all':>8} {'S/dU 3rd':>8}")
    lines += ["", hdr, "-" * len(hdr)]
    for gid, g in result.groups.items():
        for s, b in g.signs():
            f, c = b.line, b.corrected
            th = {m: t.S_over_dU for m, t in b.theory.items()}
            npts = 0 if b.points is None else len(b.points.theta)
            chi = f"{f.chi2:.2f}/{f.dof}" if f is not None else "-"
            chic = f"{c.chi2:.2f}/{c.dof}" if c is not None else "-"
            model = c.model if c is not None else "none" if b.corrected_status else "-"
            line = b.line_S_over_dU() if f is not None else (None, None)
            corr = (c.S_over_dU, c.S_over_dU_err) if c is not None else (None, None)
            lines.append(
                f"{gid:<18} {'+' if s > 0 else '-':<4} {g.ratio:>5.2f} {_fix(g.inv_current, decimals=1):>6} "
                f"{npts:>4} {b.escapes:>9} "
                f"{_fix(*line):>16} {chi:>9} "
                f"{_fix(None if f is None else f.p_value, decimals=3):>6} "
                f"{_fix(*corr):>16} {model:>6} {chic:>9} "
                f"{_fix(th.get('all')):>8} {_fix(th.get('3')):>8}")
    lines.append(LEGEND.format(s_min=FB_S_MIN))
    sels = {b.corrected.selection for g in result.groups.values() for _, b in g.signs()
            if b.corrected is not None}
    if sels:
        lines.append("model weights: " + "; ".join(sorted(sels)))
    hdr = (f"{'group':<18} {'theta_ref':>9} {'Gamma_T^n':>20} {'Gamma_S^n':>20} "
           f"{'Gamma_S all':>12} {'Gamma_S 3rd':>12}")
    lines += ["", hdr, "-" * len(hdr)]
    for gid, g in result.groups.items():
        gm = g.gamma
        if not math.isfinite(gm.theta_ref) or g.plus is None or g.minus is None:
            continue
        lines.append(f"{gid:<18} {gm.theta_ref:>9.3e} "
                     f"{_fix_gamma(gm.gamma_T_n, gm.gamma_T_n_err):>20} "
                     f"{_fix_gamma(gm.gamma_S_n, gm.gamma_S_n_err):>20} "
                     f"{_fix_gamma(gm.gamma_S_all):>12} {_fix_gamma(gm.gamma_S_3):>12}")
    lines.append("Gamma_T^n = T+/T- - 1 (simulated T at theta_ref), Gamma_S^n = exp((S+ - S-)/theta_ref) - 1 "
                 "(straight-line actions); Gamma_S all / 3rd: from the WKB actions (all cumulants / "
                 "third-cumulant truncation); -1+d: Gamma within 0.01 of -1")
    return "\n".join(lines)
