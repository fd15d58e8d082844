"""Sweeps: many escape simulations described by one TOML spec, run into one archive.

A sweep spec (format documented in ``docs/sweeps.md``) is a list of *points*. Each point is a
full ``Problem`` (potential, damping, noise, sign, integrator), the escapes wanted, optionally
the particle count and a step budget, and its scan metadata: the *group* it belongs to, i.e. the
constrained ``theta`` scan (fixed ``alpha D/theta``, ``I``, ``lam/theta``) along which
``log T`` is fitted against ``1/theta`` for each sign, and whether it enters that fit.
Groups carry the *scan* they belong to (``"fig2"``, ``"ratio"``, ``"poisson"``, ``"gauss"``,
...) and the reference ``theta`` at which asymmetry factors are evaluated.

Every point gets a seed derived from the sweep seed and the point id alone
(``point_seed``), so a point reruns identically on its own, whatever else the sweep holds.

Public functions::

    parse_spec(text) / load_spec(path) -> Sweep    validate everything before anything runs
    run_sweep(spec, archive_path, ...)             run the points into /runs/<point id>
    constrained_scan, fig2_scan, ratio_scan,       generators of the paper's scans
    poisson_scan, gauss_scan, paper_spec, paper_quick_spec
    estimate_cost(sweep)                           particle-steps per point (a rough model)
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import time
import tomllib
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .potential import Cubic, Potential, potential_from_dict
from .problem import DEFAULT_DT, Problem, parse_sign
from .timescales import DEFAULT_PARTICLES, default_min_time, kramers_prefactor

__all__ = [
    "SPEC_FORMAT",
    "ScanGroup",
    "SweepPoint",
    "Sweep",
    "point_seed",
    "parse_spec",
    "load_spec",
    "spec_from_dict",
    "run_sweep",
    "estimate_cost",
    "kramers_prefactor",
    "constrained_scan",
    "fig2_scan",
    "ratio_scan",
    "poisson_scan",
    "gauss_scan",
    "ChainedAction",
    "FALLBACK_FACTOR",
    "REF_EXPONENT_MAX",
    "build_spec",
    "paper_spec",
    "paper_quick_spec",
    "to_toml",
]

#: Version of the spec layout (the top-level ``format`` key).
SPEC_FORMAT = 1

#: The paper's reference intensity (Fig. 3: "theta = 0.00042 was used in theoretical
#: estimations") and pulse amplitude of the ratio scan (lam = 0.0084 at theta0, so
#: lam/theta = 20 and I = r theta0 / lam = r / 20).
THETA0 = 0.00042
LAM0 = 0.0084

_ID_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+=-]*$")
_PROBLEM_FIELDS = ("potential", "alpha", "sign", "dt", "x_exit", "scheme", "precision")
_RAW_NOISE = ("D", "lam", "rate")
_GROUP_NOISE = ("theta", "ratio", "current")
_RUN_FIELDS = ("events", "particles", "max_steps")
_POINT_FIELDS = frozenset(("id", "group", "fit") + _PROBLEM_FIELDS + _RAW_NOISE + _GROUP_NOISE
                          + _RUN_FIELDS)
_DEFAULT_FIELDS = _POINT_FIELDS - {"id"}
_GROUP_FIELDS = frozenset(("scan", "theta_ref", "description", "meta"))
_SWEEP_FIELDS = frozenset(("name", "seed", "description"))
_TOP_FIELDS = frozenset(("format", "sweep", "defaults", "groups", "points"))
#: Relative tolerance of the constancy check of a constrained scan's groups.
_CONSTRAINT_RTOL = 1e-9


# ==================================================================================== model
@dataclass(frozen=True)
class ScanGroup:
    """A constrained ``theta`` scan: the points fitted together (per sign).

    Attributes
    ----------
    id : str
        Group id (the spec's ``[groups.<id>]`` key).
    scan : str
        The scan (figure family) it belongs to: ``"fig2"``, ``"ratio"``, ``"poisson"``, ...
    theta_ref : float or None
        Reference ``theta`` of the asymmetry factors ``Gamma`` (a point of each sign should sit
        there for ``Gamma_T^n``).
    description : str
    meta : dict
        Free-form numbers and strings (e.g. ``{"inv_current": 20.0}``) for labels.
    """

    id: str
    scan: str
    theta_ref: float | None = None
    description: str = ""
    meta: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        d: dict = {"scan": self.scan}
        if self.theta_ref is not None:
            d["theta_ref"] = self.theta_ref
        if self.description:
            d["description"] = self.description
        if self.meta:
            d["meta"] = dict(self.meta)
        return d


@dataclass(frozen=True)
class SweepPoint:
    """One point of a sweep: a validated problem, the run settings and the scan metadata.

    Attributes
    ----------
    id : str
        Unique id; the archive group is ``/runs/<id>``.
    problem : Problem
    events : int
        Escapes wanted.
    particles, max_steps : int or None
        Parallel particles and particle-step budget (``None``: the simulator's defaults).
    seed : int
        ``point_seed(sweep seed, id)``.
    group : str or None
        The constrained scan it belongs to (``None``: not part of a fit).
    fit : bool
        Whether it enters its group's scaling fit.
    index : int
        Position in the spec (0-based).
    """

    id: str
    problem: Problem
    events: int
    particles: int | None
    max_steps: int | None
    seed: int
    group: str | None = None
    fit: bool = True
    index: int = 0

    def canonical(self) -> dict:
        """Everything that determines the run, as plain data (for digests and shards)."""
        return {"id": self.id, "problem": self.problem.to_dict(), "events": self.events,
                "particles": self.particles, "max_steps": self.max_steps, "seed": self.seed,
                "group": self.group, "fit": self.fit}

    def archive_attrs(self, sweep: Sweep) -> dict:
        """Scan metadata stored as attributes of the run group."""
        g = sweep.groups.get(self.group) if self.group is not None else None
        return {"sweep.name": sweep.name, "sweep.point": self.id, "sweep.index": self.index,
                "sweep.group": self.group or "", "sweep.scan": g.scan if g else "",
                "sweep.fit": bool(self.fit), "sweep.events_wanted": int(self.events)}


@dataclass(frozen=True)
class Sweep:
    """A validated sweep spec.

    Attributes
    ----------
    name : str
    seed : int
        Sweep seed (entropy of every point's seed).
    points : tuple of SweepPoint
    groups : dict of str to ScanGroup
    description : str
    text : str or None
        The TOML text it was parsed from (stored verbatim in the archive).
    source : str
        File name or ``"<string>"`` (used in error messages).
    """

    name: str
    seed: int
    points: tuple[SweepPoint, ...]
    groups: dict
    description: str = ""
    text: str | None = None
    source: str = "<string>"

    def __len__(self) -> int:
        return len(self.points)

    def point(self, point_id: str) -> SweepPoint:
        for p in self.points:
            if p.id == point_id:
                return p
        raise KeyError(point_id)

    def ids(self) -> list[str]:
        return [p.id for p in self.points]

    def digest(self) -> str:
        """SHA-256 of the canonical content (points, groups, seed), independent of formatting."""
        body = {"name": self.name, "seed": self.seed,
                "groups": {k: v.to_dict() for k, v in sorted(self.groups.items())},
                "points": [p.canonical() for p in self.points]}
        return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()

    def subset(self, ids: Iterable[str]) -> Sweep:
        """The same sweep restricted to some points (same seeds: they do not depend on the rest)."""
        want = set(ids)
        missing = want - set(self.ids())
        if missing:
            raise ValueError(f"{self.source}: no point(s) {sorted(missing)}")
        pts = tuple(p for p in self.points if p.id in want)
        used = {p.group for p in pts}
        groups = {k: v for k, v in self.groups.items() if k in used}
        return Sweep(self.name, self.seed, pts, groups, self.description, None, self.source)


# ==================================================================================== seeds
def point_seed(sweep_seed: int, point_id: str) -> int:
    """Seed (uint32) of a point: ``SeedSequence(sweep_seed, spawn_key=hash(point_id))``.

    The spawn key is the BLAKE2b-128 digest of the id as four 32-bit words, so the seed depends
    on the sweep seed and the id only: a point reruns identically alone or in any other sweep
    with the same seed, and distinct ids give independent seeds.
    """
    if isinstance(sweep_seed, bool) or not isinstance(sweep_seed, (int, np.integer)) or sweep_seed < 0:
        raise ValueError(f"sweep seed must be an integer >= 0, got {sweep_seed!r}")
    digest = hashlib.blake2b(str(point_id).encode(), digest_size=16).digest()
    key = tuple(int.from_bytes(digest[i:i + 4], "little") for i in range(0, 16, 4))
    ss = np.random.SeedSequence(int(sweep_seed), spawn_key=key)
    return int(ss.generate_state(1, np.uint32)[0])


# ==================================================================================== parsing
def _err(source: str, where: str, msg: str) -> ValueError:
    return ValueError(f"{source}: {where}: {msg}")


def _check_table(source: str, where: str, value, allowed) -> None:
    """``value`` must be a TOML table whose keys are all in ``allowed``."""
    if not isinstance(value, Mapping):
        raise _err(source, where, "must be a table")
    unknown = set(value) - allowed
    if unknown:
        raise _err(source, where, f"unknown field(s) {sorted(unknown)} (allowed: {sorted(allowed)})")


def _int_field(source, where, name, value, *, optional=False):
    if value is None and optional:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
        raise _err(source, where, f"field '{name}' must be an integer > 0, got {value!r}")
    return int(value)


def _potential(source, where, value) -> Potential:
    if value is None:
        return Cubic()
    if isinstance(value, str):
        value = {"name": value}
    if not isinstance(value, Mapping):
        raise _err(source, where, f"field 'potential' must be a table like "
                                  f"{{name = \"cubic\", a = ..., b = ...}}, got {value!r}")
    try:
        return potential_from_dict(dict(value))
    except TypeError as exc:
        raise _err(source, where, f"field 'potential': {exc}") from None
    except ValueError as exc:
        raise _err(source, where, f"field 'potential': {exc}") from None


def _problem(source, where, d: Mapping) -> Problem:
    raw = {k: d[k] for k in _RAW_NOISE if k in d}
    grp = {k: d[k] for k in _GROUP_NOISE if k in d}
    if raw and grp:
        raise _err(source, where, f"give the noise either as D/lam/rate or as theta/ratio/current, "
                                  f"not both (got {sorted(raw) + sorted(grp)})")
    if not raw and not grp:
        raise _err(source, where, "no noise given: fields D/lam/rate or theta/ratio/current")
    kw = {"potential": _potential(source, where, d.get("potential"))}
    for k in ("alpha", "dt", "x_exit", "scheme", "precision"):
        if k in d:
            kw[k] = d[k]
    if "sign" not in d:
        raise _err(source, where, "field 'sign' is missing (+ or -)")
    try:
        kw["sign"] = parse_sign(d["sign"])
        for k, v in list(kw.items()) + list(raw.items()) + list(grp.items()):
            if k in ("alpha", "dt", "x_exit", *_RAW_NOISE, *_GROUP_NOISE) and (
                    isinstance(v, bool) or not isinstance(v, (int, float))):
                raise ValueError(f"{k} must be a number, got {v!r}")
        if grp:
            if "theta" not in grp or "ratio" not in grp:
                raise ValueError("theta and ratio are both needed (and current when ratio > 0)")
            return Problem.from_groups(grp["theta"], grp["ratio"], grp.get("current"), **kw)
        return Problem(D=raw.get("D", 0.0), lam=raw.get("lam", 0.0), rate=raw.get("rate", 0.0), **kw)
    except ValueError as exc:
        msg = str(exc)
        name = msg.split(" ", 1)[0].split(".", 1)[0]
        if name in _POINT_FIELDS:
            msg = f"field '{name}': {msg}"
        raise _err(source, where, msg) from None


def _check_groups_constrained(source, points: Sequence[SweepPoint]) -> None:
    """Every group must be a constrained scan: its WKB groups and integrator settings fixed."""
    by_group: dict = {}
    for p in points:
        if p.group is not None:
            by_group.setdefault(p.group, []).append(p)
    for gid, pts in by_group.items():
        first = pts[0]
        g0 = first.problem.wkb_groups
        for p in pts[1:]:
            g = p.problem.wkb_groups
            for k in ("alpha", "gauss_share", "lam_over_theta", "current"):
                a, b = g0[k], g[k]
                if not math.isclose(a, b, rel_tol=_CONSTRAINT_RTOL, abs_tol=1e-300):
                    raise _err(source, f"group {gid!r}", f"not a constrained theta scan: {k} = {a!r} "
                               f"at point {first.id!r} but {b!r} at point {p.id!r}")
            for k in ("potential", "dt", "scheme", "precision", "x_exit"):
                if getattr(p.problem, k) != getattr(first.problem, k):
                    raise _err(source, f"group {gid!r}", f"{k} differs between points {first.id!r} "
                               f"and {p.id!r}")


def spec_from_dict(d: Mapping, *, text: str | None = None, source: str = "<string>") -> Sweep:
    """Validate a spec given as nested mappings (the parsed TOML) and build the ``Sweep``.

    Raises
    ------
    ValueError
        One line naming the file, the point (id and position) or group, and the field.
    """
    if not isinstance(d, Mapping):
        raise ValueError(f"{source}: a sweep spec is a table, got {type(d).__name__}")
    unknown = set(d) - _TOP_FIELDS
    if unknown:
        raise _err(source, "top level", f"unknown key(s) {sorted(unknown)} (allowed: {sorted(_TOP_FIELDS)})")
    fmt = d.get("format", SPEC_FORMAT)
    if fmt != SPEC_FORMAT:
        raise _err(source, "top level", f"format must be {SPEC_FORMAT}, got {fmt!r}")
    sw = d.get("sweep", {})
    _check_table(source, "[sweep]", sw, _SWEEP_FIELDS)
    name = sw.get("name", Path(source).stem if source != "<string>" else "sweep")
    if not isinstance(name, str) or not name:
        raise _err(source, "[sweep]", f"field 'name' must be a non-empty string, got {name!r}")
    if "seed" not in sw:
        raise _err(source, "[sweep]", "field 'seed' is missing (an integer >= 0)")
    seed = sw["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise _err(source, "[sweep]", f"field 'seed' must be an integer >= 0, got {seed!r}")
    description = sw.get("description", "")
    if not isinstance(description, str):
        raise _err(source, "[sweep]", "field 'description' must be a string")

    defaults = d.get("defaults", {})
    _check_table(source, "[defaults]", defaults, _DEFAULT_FIELDS)

    groups: dict = {}
    graw = d.get("groups", {})
    if not isinstance(graw, Mapping):
        raise _err(source, "[groups]", "must be a table of tables")
    for gid, gd in graw.items():
        where = f"group {gid!r}"
        if not _ID_RE.match(gid):
            raise _err(source, where, "a group id is letters, digits and _.+=- (no '/', no spaces)")
        _check_table(source, where, gd, _GROUP_FIELDS)
        scan = gd.get("scan")
        if not isinstance(scan, str) or not _ID_RE.match(scan):
            raise _err(source, where, f"field 'scan' must be a name (letters, digits, _.+=-), got {scan!r}")
        tref = gd.get("theta_ref")
        if tref is not None and (isinstance(tref, bool) or not isinstance(tref, (int, float))
                                 or not math.isfinite(tref) or tref <= 0):
            raise _err(source, where, f"field 'theta_ref' must be a number > 0, got {tref!r}")
        meta = gd.get("meta", {})
        if not isinstance(meta, Mapping):
            raise _err(source, where, "field 'meta' must be a table")
        groups[gid] = ScanGroup(gid, scan, None if tref is None else float(tref),
                                str(gd.get("description", "")), dict(meta))

    pts_raw = d.get("points")
    if not isinstance(pts_raw, list) or not pts_raw:
        raise _err(source, "top level", "no points: add [[points]] tables")
    points: list[SweepPoint] = []
    seen: dict = {}
    for i, pd in enumerate(pts_raw):
        if not isinstance(pd, Mapping):
            raise _err(source, f"point #{i + 1}", "must be a table")
        pid = pd.get("id")
        where = f"point #{i + 1}" if not isinstance(pid, str) else f"point {pid!r} (#{i + 1})"
        if not isinstance(pid, str) or not _ID_RE.match(pid):
            raise _err(source, where, f"field 'id' must be a name of letters, digits and _.+=- "
                                      f"(it names the archive group), got {pid!r}")
        if pid in seen:
            raise _err(source, where, f"field 'id': duplicate of point #{seen[pid] + 1}")
        seen[pid] = i
        _check_table(source, where, pd, _POINT_FIELDS)
        merged = dict(defaults)
        # Noise written in one form (D/lam/rate or theta/ratio/current) at the point drops the
        # defaults' noise of the other form; within one form the keys merge.
        if any(k in pd for k in _RAW_NOISE):
            for k in _GROUP_NOISE:
                merged.pop(k, None)
        if any(k in pd for k in _GROUP_NOISE):
            for k in _RAW_NOISE:
                merged.pop(k, None)
        merged.update(pd)
        problem = _problem(source, where, merged)
        if "events" not in merged:
            raise _err(source, where, "field 'events' is missing (escapes wanted, an integer > 0)")
        events = _int_field(source, where, "events", merged["events"])
        particles = _int_field(source, where, "particles", merged.get("particles"), optional=True)
        max_steps = _int_field(source, where, "max_steps", merged.get("max_steps"), optional=True)
        fit = merged.get("fit", True)
        if not isinstance(fit, bool):
            raise _err(source, where, f"field 'fit' must be true or false, got {fit!r}")
        group = merged.get("group")
        if group is not None:
            if not isinstance(group, str) or group not in groups:
                raise _err(source, where, f"field 'group': {group!r} is not declared in [groups] "
                                          f"(declared: {sorted(groups)})")
        points.append(SweepPoint(pid, problem, events, particles, max_steps, point_seed(seed, pid),
                                 group, fit, i))
    _check_groups_constrained(source, points)
    return Sweep(name, int(seed), tuple(points), groups, description, text, source)


def parse_spec(text: str, *, source: str = "<string>") -> Sweep:
    """Parse and validate a TOML sweep spec.

    Raises
    ------
    ValueError
        TOML syntax errors (with line and column) or any invalid point, group or field.
    """
    try:
        d = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{source}: TOML syntax error: {exc}") from None
    return spec_from_dict(d, text=text, source=source)


def load_spec(path) -> Sweep:
    """Read, parse and validate the TOML sweep spec at ``path``."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"cannot read sweep spec {p}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ValueError(f"sweep spec {p} is not UTF-8 text (byte {exc.start}): a TOML spec is expected "
                         "(docs/sweeps.md)") from None
    return parse_spec(text, source=str(p))


# ==================================================================================== cost
#: Rough time (time units) from a (re)start at the well bottom to the exit beyond the barrier
#: that the exponential part does not include (relaxation plus the run to x_exit; DESIGN.md).
T_LAG = 25.0


def _wkb_S(problem: Problem) -> float | None:
    """All-cumulant WKB action of a problem, or None (no solution or no WKB module)."""
    try:
        from . import wkb
    except ImportError:
        return None
    res = wkb.action(wkb.WKBParams.from_problem(problem), cumulants="all")
    return float(res.S) if res.exists else None


#: A scan point without a WKB action gets ``FALLBACK_FACTOR`` times the last action found along
#: its scan (same sign) for its ``theta`` grid. An over-estimate is the safe side: the grid then
#: probes smaller exponents ``S/theta`` than planned (``T`` stays in reach, the fit is still
#: in the exponential regime), whereas an under-estimate puts ``T`` out of reach. Measured in the
#: full run (docs/results.md): ``s = -1``, ``1/I = 120``: ``S/dU = 5.85``, against 3.82 at 100.
FALLBACK_FACTOR = 2.0


#: A reference point (``theta_ref``) is simulated only where its exponent ``S/theta_ref`` is at
#: most this: ``T ~ 32 e^12 ~ 5e6`` time units, 20,000 escapes ~ 2e12 particle-steps at
#: ``dt = 0.05``. Beyond it (``s = -1`` at ``1/I >= 100``: 15.5 and more) the group's meta
#: records the exponent as ``ref_skipped_plus/minus``, and the analysis takes ``Gamma_T`` at
#: ``theta_ref`` from the two fits instead of measured times.
REF_EXPONENT_MAX = 12.0


class ChainedAction:
    """The WKB action of problems along a scan, as ``constrained_scan``'s ``action``: an
    ``escape.wkb.ActionChain`` (single-point solve, else continuation of the last orbit of the
    same sign), called on problems in scan order (``poisson_scan``: increasing ``1/I``).
    Returns None where neither finds a connection."""

    def __init__(self, cumulants="all"):
        self.cumulants = cumulants
        self.chain = None

    def __call__(self, problem: Problem) -> float | None:
        try:
            from . import wkb
        except ImportError:
            return None
        if self.chain is None:
            self.chain = wkb.ActionChain(self.cumulants)
        res, _ = self.chain.action(wkb.WKBParams.from_problem(problem))
        return float(res.S) if res.exists else None


def estimate_T(problem: Problem, S: float | None = None) -> float:
    """Rough mean escape time ``Z_Kramers exp(S/theta) + T_LAG`` (``S`` default ``2 alpha dU``)."""
    if S is None:
        S = 2 * problem.alpha * problem.delta_U
    x = S / problem.theta
    if x > 700.0:  # exp overflows: far beyond any feasible run
        return math.inf
    return kramers_prefactor(problem.potential, problem.alpha) * math.exp(x) + T_LAG




def estimate_cost(sweep: Sweep, *, action: Callable[[Problem], float | None] | None = None,
                  default_particles: int | None = None) -> dict:
    """Estimated particle-steps per point: ``max(events * T_est, particles * min_time) / dt``.

    ``T_est = estimate_T(problem, S)``; ``min_time`` is the simulator's start-up-transient
    rule (every particle runs at least that long), ``particles`` the point's or
    ``default_particles`` (default: the simulator's CPU default).

    Parameters
    ----------
    sweep : Sweep
    action : callable, optional
        ``problem -> S``. Default: the action a generator recorded in the group's
        ``meta.S_grid_plus``/``S_grid_minus``, else the WKB action where it exists, else
        ``2 alpha dU``. Along a constrained scan ``S`` is the same for every point: it is
        computed once per group and sign.

    Returns
    -------
    dict
        ``{"points": {id: steps}, "groups": {group: steps}, "total": steps}``.
    """
    cache: dict = {}
    if action is None:
        # The generators record the action they built each grid from (meta.S_grid_plus/minus).
        for gid, g in sweep.groups.items():
            for s, k in ((1, "S_grid_plus"), (-1, "S_grid_minus")):
                v = g.meta.get(k)
                if isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0:
                    cache[(gid, s)] = float(v)
    action = action or _wkb_S
    default_particles = default_particles or DEFAULT_PARTICLES["cpu"]
    out: dict = {"points": {}, "groups": {}, "total": 0.0}
    for p in sweep.points:
        key = (p.group, p.problem.sign) if p.group is not None else (p.id,)
        if key not in cache:
            cache[key] = action(p.problem)
        steps = run_cost(p.problem, p.events, p.particles or default_particles, cache[key])
        out["points"][p.id] = steps
        out["groups"][p.group] = out["groups"].get(p.group, 0.0) + steps
        out["total"] += steps
    return out


#: Particle-steps per second assumed by ``check_feasible`` (docs/performance.md: the lanes
#: kernel on a 2-core CPU ~4.5e8, one H100 or H200 ~3e11): optimistic, so that only runs that
#: cannot finish are refused.
THROUGHPUT = {"cpu": 4.5e8, "cuda": 3e11}
#: A run (a point, or a whole sweep) estimated to take longer than this is refused unless forced.
MAX_RUN_SECONDS = 86400.0


def _duration(seconds: float) -> str:
    for unit, size in (("years", 3.15e7), ("days", 86400.0), ("hours", 3600.0), ("minutes", 60.0)):
        if seconds >= size:
            return f"{seconds / size:.3g} {unit}"
    return f"{seconds:.3g} s"


def check_feasible(steps: float, device_kind: str, what: str, *, force: bool = False) -> float:
    """Estimated seconds of a run of ``steps`` particle-steps on ``device_kind`` ("cpu" or
    "cuda"); ``ValueError`` naming ``what`` and the estimate when that exceeds
    ``MAX_RUN_SECONDS`` (one day) unless ``force``."""
    secs = float(steps) / THROUGHPUT[device_kind]
    if not force and not secs <= MAX_RUN_SECONDS:
        raise ValueError(f"{what}: estimated {steps:.3g} particle-steps, ~{_duration(secs)} on {device_kind} "
                         f"at {THROUGHPUT[device_kind]:.2g} particle-steps/s, more than a day: not started "
                         "(check theta and the escape count; --force runs it anyway)")
    return secs


def run_cost(problem: Problem, events: int, particles: int, S: float | None = None) -> float:
    """Estimated particle-steps of one run: ``max(events T_est, particles min_time) / dt``."""
    return max(events * estimate_T(problem, S), particles * default_min_time(problem)) / problem.dt


# ==================================================================================== running
def _archive():
    from . import archive

    return archive


def _simulate(point: SweepPoint, device: str, progress: bool):
    from .simulate import simulate

    return simulate(point.problem, events=point.events, particles=point.particles,
                    max_steps=point.max_steps, device=device, seed=point.seed, progress=progress)


def _run_point_shard(point: SweepPoint, attrs: dict, shard_path: str, device: str) -> str:
    """Worker side of an executor: simulate one point and write it to a shard file.

    A worker pinned to a device (the ``gpus`` executor of ``escape.executors``) runs the point
    there, whatever ``device`` says.
    """
    from .executors import worker_device

    result = _simulate(point, worker_device(device), False)
    _archive().write_shard(shard_path, result, point.id, extra_attrs=attrs)
    return shard_path


@dataclass
class SweepReport:
    """What ``run_sweep`` did.

    Attributes
    ----------
    archive : str
    ran, skipped : list of str
        Point ids simulated now, and those found complete (``resume``) and left alone.
    wall_s : float
    """

    archive: str
    ran: list = field(default_factory=list)
    skipped: list = field(default_factory=list)
    wall_s: float = 0.0


def _prepare_archive(sweep: Sweep, archive_path, resume: bool) -> tuple[set, set]:
    """Check the archive and return (complete ids, present-but-incomplete ids)."""
    ar = _archive()
    ar.check_writable(archive_path)
    p = Path(archive_path)
    if not p.exists() or p.stat().st_size == 0:
        return set(), set()
    complete = set(ar.list_runs(p))
    present = {n for n in ar.list_runs(p, complete_only=False) if not n.startswith(".")}
    if not resume:
        if present:
            raise ValueError(f"archive {p} already holds {len(present)} run(s); pass --resume "
                             f"(resume=True) to complete the sweep it holds, or choose a new file")
        return set(), set()
    try:
        params = ar.get_parameters(p)
    except (KeyError, ValueError):
        params = {}
    old = params.get("sweep_digest")
    if present and old is None:
        raise ValueError(f"archive {p} holds runs but no sweep spec: it was not written by "
                         f"'escape sweep' and cannot be resumed")
    if old is not None and old != sweep.digest():
        raise ValueError(f"archive {p} was written by another sweep spec "
                         f"({params.get('sweep_name', '?')!r}, digest {old[:12]}...): cannot resume "
                         f"it with {sweep.source} (digest {sweep.digest()[:12]}...)")
    ids = set(sweep.ids())
    foreign = present - ids
    if foreign:
        raise ValueError(f"archive {p} holds run(s) that are not points of the spec: {sorted(foreign)[:5]}")
    return complete & ids, (present - complete) & ids


def run_sweep(spec, archive_path, *, device: str = "auto", resume: bool = False,
              progress: bool = True, executor=None) -> SweepReport:
    """Run every point of a sweep into one archive, a group ``/runs/<point id>`` each.

    Parameters
    ----------
    spec : Sweep or str or os.PathLike
        A validated ``Sweep`` or the path of a TOML spec (validated entirely before anything
        runs or is written).
    archive_path : str or os.PathLike
        HDF5 archive (created if missing). ``/parameters`` receives the spec verbatim
        (``sweep_spec``), its digest, name and seed.
    device : {"auto", "cpu", "cuda"}
        Passed to ``escape.simulate.simulate``.
    resume : bool
        Complete the sweep an existing archive holds: skip points already complete, run the
        rest (a point interrupted mid-way has no complete run and is run again). Without it an
        archive that already holds runs is refused (``ValueError``), never overwritten.
    progress : bool
        A tqdm bar over points (and the simulator's bar over escapes).
    executor : concurrent.futures.Executor, optional
        Run points through ``executor.submit`` (e.g. a ``ProcessPoolExecutor``): each worker
        writes a shard file ``<archive>.shards/<id>.h5``, this process alone merges them into
        the archive. Default: in this process, one point after the other.

    Returns
    -------
    SweepReport

    Raises
    ------
    ValueError
        Invalid spec, archive not writable, archive holds runs and ``resume`` is false, or the
        archive was written by a different spec.
    """
    t0 = time.perf_counter()
    sweep = spec if isinstance(spec, Sweep) else load_spec(spec)
    if device not in ("auto", "cpu", "cuda") and not str(device).startswith("cuda:"):
        raise ValueError(f"device must be auto, cpu or cuda, got {device!r}")
    ar = _archive()
    archive_path = os.fspath(archive_path)
    done, stale = _prepare_archive(sweep, archive_path, resume)
    text = sweep.text if sweep.text is not None else to_toml(sweep)
    ar.set_parameters(archive_path, {"sweep_spec": text, "sweep_spec_format": SPEC_FORMAT,
                                     "sweep_name": sweep.name, "sweep_seed": sweep.seed,
                                     "sweep_digest": sweep.digest(), "sweep_source": str(sweep.source)})
    report = SweepReport(archive=archive_path)
    todo = [p for p in sweep.points if p.id not in done]
    report.skipped = [p.id for p in sweep.points if p.id in done]
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(sweep.points), initial=len(done), desc=f"sweep {sweep.name}",
                   unit="point", position=0)
    try:
        if executor is None:
            for p in todo:
                if bar is not None:
                    bar.set_postfix_str(p.id)
                result = _simulate(p, device, progress)
                ar.append_run(archive_path, result, run_id=p.id, extra_attrs=p.archive_attrs(sweep),
                              replace=p.id in stale)
                report.ran.append(p.id)
                if bar is not None:
                    bar.update(1)
        else:
            from concurrent.futures import as_completed

            from .executors import recover_shards

            shard_dir = Path(archive_path + ".shards")
            shard_dir.mkdir(exist_ok=True)
            # Shards finished before a crash of the driver are merged, not run again.
            recovered = recover_shards(archive_path, shard_dir, [p.id for p in todo], done=done,
                                       stale=stale)
            report.ran += recovered
            if bar is not None:
                bar.update(len(recovered))
            todo = [p for p in todo if p.id not in recovered]
            futures = {executor.submit(_run_point_shard, p, p.archive_attrs(sweep),
                                       str(shard_dir / f"{p.id}.h5"), device): p for p in todo}
            for fut in as_completed(futures):
                p = futures[fut]
                shard = fut.result()
                ar.merge_shard(archive_path, shard, replace=p.id in stale)
                report.ran.append(p.id)
                if bar is not None:
                    bar.set_postfix_str(p.id)
                    bar.update(1)
            try:
                shard_dir.rmdir()
            except OSError:
                pass
    finally:
        if bar is not None:
            bar.close()
    report.wall_s = time.perf_counter() - t0
    return report


# ==================================================================================== generators
def _tidy(x: float) -> float:
    """Round to 12 significant digits (``0.3 * 0.00042 / 0.0084`` is written as 0.015)."""
    return float(f"{x:.12g}")


def _sign_tag(sign: int) -> str:
    return "p" if sign > 0 else "m"


def constrained_scan(group: str, scan: str, *, ratio: float, current: float | None,
                     exponents: Sequence[float], events: int, signs: Sequence[int] = (1, -1),
                     theta_ref: float | None = None, action: Callable[[Problem], float | None] | None = None,
                     particles: int | str | None = None, max_steps: int | None = None,
                     budget_factor: float | None = None, fallback: dict | None = None,
                     min_dU_over_theta: float | None = None, fit_from: float | None = None,
                     problem_kw: Mapping | None = None, meta: Mapping | None = None,
                     description: str = "") -> tuple[dict, list[dict]]:
    """A constrained ``theta`` scan at fixed ``(ratio, I)`` (so fixed ``lam/theta = ratio/I``).

    Along it ``alpha D = (1 - r) theta``, ``lam = (r/I) theta``, ``Lambda = I^2 / (r theta)``:
    the paper's constants ``alpha D/theta``, ``lam Lambda``, ``lam/theta``, ``theta Lambda``
    stay fixed (its Eqs. 21-22) and only ``theta`` varies.

    Parameters
    ----------
    group, scan : str
        Group id and scan name.
    ratio, current : float
        ``r = lam^2 Lambda / theta`` and ``I`` (ignored when ``ratio = 0``).
    exponents : sequence of float
        Values of ``S_s/theta`` to place points at, for each sign ``s`` (``S_s`` from
        ``action``): the grid covers the same range of the exponent for both signs, hence of
        ``log T``, whatever their actions.
    events : int
        Escapes per point.
    signs : sequence of {+1, -1}
    theta_ref : float, optional
        Reference ``theta``: a point of each sign is added there (``fit`` true only when its
        exponent lies within ``exponents``' range) unless the grid already has it or its
        exponent exceeds ``REF_EXPONENT_MAX`` (recorded as ``meta.ref_skipped_plus/minus``).
    action : callable, optional
        ``problem -> S`` (None: unknown). Default: the WKB action, else ``2 alpha dU``.
    particles : int or "gpu", optional
        Parallel particles of every point; ``"gpu"``: per point, the power of two nearest to
        ``events * T_est / min_time`` within ``[2^14, 2^20]`` (so that the start-up-transient
        rule does not multiply the work, while a GPU stays full).
    max_steps : int, optional
        Particle-step budget of every point.
    budget_factor : float, optional
        Instead: a budget of ``budget_factor`` times the point's estimated cost (a guard
        against a runaway point whose action the estimate gets wrong).
    fallback : dict, optional
        ``sign -> S`` of the last action found along the scan, updated with every action found
        (``poisson_scan`` chains it along increasing ``1/I``); where ``action`` has no solution
        the grid uses ``FALLBACK_FACTOR`` times it (an over-estimate; without one, ``2 alpha
        dU``).
    min_dU_over_theta, fit_from : float, optional
        Keep the fit window at ``theta <= dU / min_dU_over_theta``: where the exponent
        ``fit_from`` (the first fitted one) would put a point at a larger ``theta`` (a large
        action: ``S/dU > fit_from / min_dU_over_theta``), the sign's whole grid moves to larger
        exponents by the shift that puts it at ``dU/theta = min_dU_over_theta`` (recorded as
        ``meta.exponent_shift_plus/minus``; ``_mark_fit_window`` adds it). Near ``theta = dU``
        ``T`` is no longer ``Z exp(S/theta)`` (docs/results.md, item 4), so a fixed exponent
        window would test the exponential scaling outside its regime.
    problem_kw : mapping, optional
        Other ``Problem`` fields (potential as a dict, alpha, dt, scheme, precision, x_exit).
    meta : mapping, optional
        Stored in the group's ``meta`` table.

    Returns
    -------
    (dict, list of dict)
        The group table and the point tables, as written into the TOML spec.
    """
    action = action or _wkb_S
    problem_kw = dict(problem_kw or {})
    pot = problem_kw.get("potential")
    kw = dict(problem_kw)
    kw["potential"] = _potential("generator", group, pot)
    lo, hi = min(exponents), max(exponents)
    g = {"scan": scan}
    if theta_ref is not None:
        g["theta_ref"] = float(theta_ref)
    if description:
        g["description"] = description
    g["meta"] = {"ratio": float(ratio), **({"current": float(current)} if ratio > 0 else {}),
                 **dict(meta or {})}
    points: list[dict] = []

    def point(pid, theta, sign, fit, S):
        d = {"id": pid, "group": group, "sign": "+" if sign > 0 else "-", "theta": float(theta),
             "ratio": float(ratio)}
        if ratio > 0:
            d["current"] = float(current)
        d["events"] = int(events)
        prob = Problem.from_groups(theta, ratio, current if ratio > 0 else None, sign=sign, **kw)
        t_est = estimate_T(prob, S)
        n = particles
        if particles == "gpu":
            want = events * t_est / default_min_time(prob)
            n = int(2 ** min(20, max(14, round(math.log2(max(want, 1.0))))))
        if n is not None:
            d["particles"] = int(n)
        budget = max_steps
        if budget_factor is not None:
            steps = run_cost(prob, events, n or DEFAULT_PARTICLES["cpu"], S)
            budget = int(math.ceil(budget_factor * steps))
        if budget is not None:
            d["max_steps"] = int(budget)
        if not fit:
            d["fit"] = False
        for k, v in problem_kw.items():
            d[k] = v
        return d

    for s in signs:
        probe = Problem.from_groups(theta_ref or THETA0, ratio, current if ratio > 0 else None,
                                    sign=s, **{k: v for k, v in kw.items() if k != "x_exit"})
        S = action(probe)
        source = "action"
        if S is None or not (S > 0):
            last = (fallback or {}).get(s)
            S = FALLBACK_FACTOR * last if last is not None else 2 * probe.alpha * probe.delta_U
            source = "fallback"
        elif fallback is not None:
            fallback[s] = S
        tag = "plus" if s > 0 else "minus"
        g["meta"][f"S_grid_{tag}"] = float(S)
        g["meta"][f"S_grid_{tag}_source"] = source
        shift = 0.0
        if min_dU_over_theta is not None and fit_from is not None:
            shift = max(0.0, min_dU_over_theta * S / probe.delta_U - fit_from)
            if shift > 0:
                g["meta"][f"exponent_shift_{tag}"] = float(shift)
        thetas = [S / (e + shift) for e in exponents]
        for k, th in enumerate(thetas):
            points.append(point(f"{group}-{_sign_tag(s)}{k:02d}", th, s, True, S))
        if theta_ref is not None and not any(math.isclose(th, theta_ref, rel_tol=1e-9) for th in thetas):
            e_ref = S / theta_ref
            if e_ref <= REF_EXPONENT_MAX:
                points.append(point(f"{group}-{_sign_tag(s)}ref", theta_ref, s,
                                    lo + shift - 1e-9 <= e_ref <= hi + shift + 1e-9, S))
            else:
                g["meta"][f"ref_skipped_{'plus' if s > 0 else 'minus'}"] = float(e_ref)
    return g, points


def fig2_scan(*, events: int, exponents: Sequence[float], ratio: float = 0.3, current: float = 0.015,
              **kw) -> tuple[dict, dict]:
    """The Fig. 2 scan: ``T_pm`` against ``1/theta`` at ``r = 0.3``, ``I = 0.015``, both signs."""
    g, pts = constrained_scan("fig2", "fig2", ratio=ratio, current=current, exponents=exponents,
                              events=events, theta_ref=kw.pop("theta_ref", THETA0),
                              description="Fig. 2: T_pm vs 1/theta at r = 0.3, I = 0.015", **kw)
    return {"fig2": g}, pts


def ratio_scan(*, events: int, exponents: Sequence[float],
               ratios: Sequence[float] = tuple(round(0.1 * k, 12) for k in range(11)),
               lam0: float = LAM0, theta0: float = THETA0, gauss_signs: Sequence[int] = (1, -1),
               **kw) -> tuple[dict, list]:
    """The ratio scan of Figs. 3-4: for each ``r`` a constrained scan at ``I = r theta0 / lam0``.

    ``lam/theta = lam0/theta0`` (= 20 for the paper's ``lam0 = 0.0084``, ``theta0 = 0.00042``)
    is the same for every ``r``; ``theta_ref = theta0``. At ``r = 0`` (Gaussian) the signs are
    equivalent; ``gauss_signs`` chooses which are simulated.
    """
    groups, points = {}, []
    for r in ratios:
        r = float(r)
        gid = f"ratio-r{r:.3f}"
        current = _tidy(r * theta0 / lam0)
        g, pts = constrained_scan(gid, "ratio", ratio=r, current=current if r > 0 else None,
                                  exponents=exponents, events=events, theta_ref=theta0,
                                  signs=gauss_signs if r == 0 else (1, -1),
                                  meta={"lam_over_theta": _tidy(lam0 / theta0)}, **kw)
        groups[gid] = g
        points += pts
    return groups, points


def poisson_scan(*, events: int, exponents: Sequence[float], inv_currents: Sequence[float],
                 theta_ref: float = THETA0, **kw) -> tuple[dict, list]:
    """The pure-Poisson scan of Figs. 5-6: for each ``1/I`` a constrained scan at ``r = 1``.

    ``D = 0``, ``lam/theta = 1/I``, ``Lambda theta = I^2``. The default ``action`` is the WKB
    action continued along increasing ``1/I`` (``ChainedAction``); where it fails too, the grid
    uses ``FALLBACK_FACTOR`` times the last action found.
    """
    groups, points = {}, []
    fallback: dict = {}
    if kw.get("action") is None:
        kw["action"] = ChainedAction()
    for inv in sorted(float(v) for v in inv_currents):
        gid = f"poisson-invI{inv:g}"
        g, pts = constrained_scan(gid, "poisson", ratio=1.0, current=1.0 / inv, exponents=exponents,
                                  events=events, theta_ref=theta_ref, meta={"inv_current": inv},
                                  fallback=fallback, **kw)
        groups[gid] = g
        points += pts
    return groups, points


def gauss_scan(*, events: int, exponents: Sequence[float], signs: Sequence[int] = (1,),
               theta_ref: float | None = THETA0, group: str = "gauss", **kw) -> tuple[dict, list]:
    """A Gaussian constrained scan (``r = 0``): its fitted ``S`` must equal ``2 alpha dU``."""
    g, pts = constrained_scan(group, "gauss", ratio=0.0, current=None, exponents=exponents,
                              events=events, signs=signs, theta_ref=theta_ref,
                              description="Gaussian limit: S = 2 alpha DeltaU", **kw)
    return {group: g}, pts


def build_spec(name: str, seed: int, parts: Iterable[tuple[dict, list]], *, description: str = "",
               defaults: Mapping | None = None) -> dict:
    """Assemble generator outputs into a spec mapping (``to_toml`` writes it)."""
    groups, points = {}, []
    for g, pts in parts:
        dup = set(g) & set(groups)
        if dup:
            raise ValueError(f"group(s) {sorted(dup)} generated twice")
        groups.update(g)
        points += pts
    d = {"format": SPEC_FORMAT, "sweep": {"name": name, "seed": int(seed)}}
    if description:
        d["sweep"]["description"] = description
    if defaults:
        d["defaults"] = dict(defaults)
    d["groups"] = groups
    d["points"] = points
    return d


#: Common problem settings of the paper's sweeps: cubic well, alpha = 0.5, the count scheme
#: (the paper's), the package's default time step (0.05: docs/dt_study.md), written into the
#: spec so that the spec does not change meaning if the default does.
PAPER_DEFAULTS = {"potential": {"name": "cubic", "a": 0.0093101, "b": 0.4965}, "alpha": 0.5,
                  "dt": DEFAULT_DT, "scheme": "count", "precision": "float32"}

#: 1/I values of the pure-Poisson scan (Fig. 5: "1/I < 5" for panel b, the third cumulant's
#: end near 32, the loss of scaling for s = -1 beyond about 90).
PAPER_INV_CURRENTS = (1.0, 2.0, 3.0, 5.0, 8.0, 12.0, 16.0, 20.0, 25.0, 32.0, 40.0, 50.0, 65.0, 80.0,
                      90.0, 100.0, 120.0)


def paper_spec(*, events: int = 20000, seed: int = 20120417, action=None) -> dict:
    """The full reproduction: Fig. 2, ratio (Figs. 3-4) and pure-Poisson (Figs. 5-6) scans.

    ``S_s/theta`` = 2, 3, ..., 8 for every group and sign (Fig. 2: 1 to 8 in steps of 0.5),
    fitted from 4 (the points below show where the scaling ends), a point of each sign at
    ``theta_ref = 0.00042``, ``events`` escapes per point (the paper: more than 20,000),
    particles sized for a GPU and a step budget of 20 times the estimated cost per point.
    Where ``S_s/dU > 8/3`` (``s = -1`` at ``1/I >= 100``) the sign's grid moves to larger
    exponents, so that its fitted points keep ``dU/theta >= 1.5`` (``constrained_scan``'s
    ``min_dU_over_theta``).
    """
    kw = {"action": action, "particles": "gpu", "budget_factor": 20.0, "min_dU_over_theta": 1.5,
          "fit_from": 4.0}
    grid = (2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0)
    fig2 = fig2_scan(events=events, exponents=tuple(np.arange(1.0, 8.01, 0.5)), **kw)
    ratio = ratio_scan(events=events, exponents=grid, **kw)
    poisson = poisson_scan(events=events, exponents=grid, inv_currents=PAPER_INV_CURRENTS, **kw)
    spec = build_spec("paper", seed, [fig2, ratio, poisson], defaults=PAPER_DEFAULTS,
                      description="Full reproduction of Figs. 2-6 (>= 20,000 escapes per point)")
    # Below S/theta = 4 the points are shown (with their residuals) but not fitted: the ~25
    # time units of relaxation and exit run in T are 1.4 % of T at S/theta = 4 and 10 % at 2,
    # against a statistical error of 0.7 % (20,000 escapes).
    for gid in spec["groups"]:
        _mark_fit_window(spec, gid, 4.0)
    return spec


def _mark_fit_window(spec: dict, group: str, e_min: float) -> None:
    """Set ``fit = false`` on the points of ``group`` whose exponent ``S/theta`` is below ``e_min``
    (``S`` as the generator chose the grid: the group's ``meta.S_grid_*``) plus the sign's
    ``meta.exponent_shift_*``."""
    defaults = spec.get("defaults", {})
    meta = spec["groups"][group]["meta"]
    for p in spec["points"]:
        if p.get("group") != group:
            continue
        prob = _problem("generator", p["id"], {**defaults, **p})
        tag = "plus" if prob.sign > 0 else "minus"
        S = meta[f"S_grid_{tag}"]
        if S / prob.theta < e_min + meta.get(f"exponent_shift_{tag}", 0.0) - 1e-9:
            p["fit"] = False


def paper_quick_spec(*, seed: int = 20120417, action=None) -> dict:
    """The quick reproduction (the README's example, a ~30 s sweep on a 2-core CPU): small
    barriers, few escapes.

    - a Gaussian scan (``r = 0``, one sign: they are equivalent) at ``S/theta`` = 5 ... 7 with
      1500 escapes per point: its ``S`` must equal ``2 alpha dU``. Lower barriers bias the
      fitted ``S`` low: ``T`` holds parts that do not grow as ``exp(S/theta)`` (relaxation in
      the well and the run from the barrier to ``x_exit``, about 25 time units, and the
      finite-barrier corrections of the prefactor, ``O(theta/S)``); measured over
      ``S/theta`` = 3 ... 5 and 4 ... 6 with 2500-3000 escapes per point and six seeds or kernel
      versions: ``S/dU = 0.967 ... 0.992`` (mean 0.980, each +- 0.011-0.013);
    - the ratio scan at ``r = 0.3`` (Fig. 2's parameters), 0.6 and 1 and the pure-Poisson scan
      at ``1/I = 2, 8, 32``, both signs, at ``S_s/theta = 2, 3, 4`` plus ``theta_ref = 0.00042``,
      1500 escapes per point.

    64 particles per point (so each runs far past the start-up transient).
    """
    kw = {"action": action, "particles": 64}
    gauss = gauss_scan(events=1500, exponents=(5.0, 5.5, 6.0, 6.5, 7.0), theta_ref=None, **kw)
    ratio = ratio_scan(events=1500, exponents=(2.0, 3.0, 4.0), ratios=(0.3, 0.6, 1.0), **kw)
    poisson = poisson_scan(events=1500, exponents=(2.0, 3.0, 4.0), inv_currents=(2.0, 8.0, 32.0), **kw)
    return build_spec("paper_quick", seed, [gauss, ratio, poisson], defaults=PAPER_DEFAULTS,
                      description="Quick reproduction on a 2-core CPU: small barriers, few escapes")


# ==================================================================================== TOML output
_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    return k if _BARE_KEY.match(k) else json.dumps(k)


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if not math.isfinite(v):
            raise ValueError(f"cannot write a non-finite number {v!r} into a spec")
        r = repr(v)
        return r if any(c in r for c in ".en") else r + ".0"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, Mapping):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise ValueError(f"cannot write {type(v).__name__} {v!r} into a spec")


def to_toml(spec, *, header: str = "", comments: Mapping[str, str] | None = None) -> str:
    """Write a spec (a mapping from the generators, or a ``Sweep``) as TOML text.

    ``comments`` maps point ids to a comment line written above the point.
    """
    if isinstance(spec, Sweep):
        d = {"format": SPEC_FORMAT, "sweep": {"name": spec.name, "seed": spec.seed}}
        if spec.description:
            d["sweep"]["description"] = spec.description
        d["groups"] = {k: v.to_dict() for k, v in spec.groups.items()}
        pts = []
        for p in spec.points:
            pd = {"id": p.id}
            if p.group is not None:
                pd["group"] = p.group
            pd.update(p.problem.to_dict())
            pd["events"] = p.events
            for k in ("particles", "max_steps"):
                if getattr(p, k) is not None:
                    pd[k] = getattr(p, k)
            if not p.fit:
                pd["fit"] = False
            pts.append(pd)
        d["points"] = pts
        spec = d
    comments = comments or {}
    out = []
    if header:
        out += [f"# {line}".rstrip() for line in header.splitlines()]
        out.append("")
    out.append(f"format = {_value(spec.get('format', SPEC_FORMAT))}")
    out.append("")
    out.append("[sweep]")
    for k, v in spec["sweep"].items():
        out.append(f"{_key(k)} = {_value(v)}")
    if spec.get("defaults"):
        out.append("")
        out.append("[defaults]")
        for k, v in spec["defaults"].items():
            out.append(f"{_key(k)} = {_value(v)}")
    for gid, g in spec.get("groups", {}).items():
        out.append("")
        out.append(f"[groups.{_key(gid)}]")
        for k, v in g.items():
            out.append(f"{_key(k)} = {_value(v)}")
    for p in spec["points"]:
        out.append("")
        if p["id"] in comments:
            out.append(f"# {comments[p['id']]}")
        out.append("[[points]]")
        for k, v in p.items():
            out.append(f"{_key(k)} = {_value(v)}")
    return "\n".join(out) + "\n"
