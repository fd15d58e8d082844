"""The typed analysis result: a tree of frozen dataclasses and their nested-mapping form.

``SweepAnalysis`` -> ``GroupAnalysis`` (one per group of the spec) -> ``SignAnalysis`` (``plus``,
``minus``) with the ``Points``, the straight line (``escape.fit.ScalingFit``), the ``CorrectedFit`` and
the ``TheoryAction`` of each cumulant mode; ``Asymmetry`` per group. ``to_dict``/``from_dict`` map
each to the nested mapping stored in the archive (layout: ``docs/archive.md``); equality goes
through ``to_dict`` (arrays element-wise, NaN equal to NaN).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from .._status import Status
from ..fit import DEFAULT_S_MIN, ModelFit, ScalingFit, z_ratio

__all__ = ["SweepAnalysis", "GroupAnalysis", "SignAnalysis", "Points", "CorrectedFit", "TheoryAction",
           "Asymmetry", "ANALYSIS_VERSION", "SIGN_KEYS", "FB_S_MIN"]

#: Version of what ``analyze`` computes; a stored analysis of another version is stale.
ANALYSIS_VERSION = 1
#: Keys of the two signs in the results.
SIGN_KEYS = {1: "plus", -1: "minus"}
_NAN = float("nan")
#: Smallest ``S/theta`` of the finite-barrier fit (``escape.fit.DEFAULT_S_MIN``).
FB_S_MIN = DEFAULT_S_MIN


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
        Whether any model has ``p >= escape.fit.P_ACCEPT``.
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
    status : Status
        ``Status.OK``, or ``Status.NO_ACCEPTABLE_MODEL``.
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
    status: Status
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

    def chosen_model(self) -> ModelFit | None:
        """The chosen model's fit from its stored coefficients (``ModelFit.from_dict``: the same
        ``log_T`` and ``slope`` as the fit itself), or None where ``models`` does not hold it."""
        d = self.models.get(self.model)
        return None if d is None else ModelFit.from_dict(d)

    @classmethod
    def build(cls, fb, points: Points) -> CorrectedFit:
        """From a ``fit.FiniteBarrierFit`` and the points it was fitted on."""
        d = fb.to_dict()
        inw = (points.theta >= d["theta_min"]) & (points.theta <= d["theta_max"])
        return cls.from_dict(dict(d, escapes_min=int(np.min(points.events[inw])),
                                  status=Status.OK if fb.acceptable else Status.NO_ACCEPTABLE_MODEL),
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
                 "selection": str, "status": Status}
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
    status : Status
        The solver's outcome (``Status.of_action`` of its code), ``Status.CONTINUED`` when found
        by continuation along the scan, or ``Status.ERROR`` where the solver raised.
    detail : str
        With ``Status.ERROR``: the exception (``"ValueError: ..."``); empty otherwise.
    """

    S: float
    S_over_dU: float  # noqa: N815
    exists: bool
    status: Status
    detail: str = ""

    def to_dict(self) -> dict:
        d = {"S": self.S, "S_over_dU": self.S_over_dU, "exists": self.exists, "status": self.status}
        if self.detail:
            d["detail"] = self.detail
        return d

    @classmethod
    def from_dict(cls, d: Mapping) -> TheoryAction:
        status, detail = str(d["status"]), str(d.get("detail", ""))
        if status.startswith(Status.ERROR + ": "):  # as analyses before the enum wrote an error
            status, detail = Status.ERROR, status[len(Status.ERROR) + 2:]
        return cls(S=float(d["S"]), S_over_dU=float(d["S_over_dU"]), exists=bool(d["exists"]),
                   status=Status(status), detail=detail)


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

    @property
    def Z_ratio(self) -> tuple[float, float]:  # noqa: N802
        """``(Z_+/Z_-, error)`` at ``theta_ref``: ``(1 + Gamma_T^n)/(1 + Gamma_S^n)``
        (``escape.fit.z_ratio``); NaN where either factor is."""
        z, err = z_ratio(self.gamma_T_n, self.gamma_T_n_err, self.gamma_S_n, self.gamma_S_n_err)
        return float(z), float(err)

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
