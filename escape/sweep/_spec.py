"""The sweep spec model: parse, validate and write TOML sweep specs.

A sweep spec (format documented in ``docs/sweeps.md``) is a list of *points*. Each point is a
full ``Problem`` (potential, damping, noise, sign, integrator), the escapes wanted, optionally
the particle count and a step budget, and its scan metadata: the *group* it belongs to, i.e. the
constrained ``theta`` scan (fixed ``alpha D/theta``, ``I``, ``lam/theta``) along which
``log T`` is fitted against ``1/theta`` for each sign, and whether it enters that fit.
Groups carry the *scan* they belong to (``"fig2"``, ``"ratio"``, ``"poisson"``, ``"gauss"``,
...) and the reference ``theta`` at which asymmetry factors are evaluated.

Every point gets a seed derived from the sweep seed and the point id alone
(``point_seed``), so a point reruns identically on its own, whatever else the sweep holds.

This module imports neither the simulator nor Warp.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..laws import EXTRA_FIELDS, GROUP_FIELDS, LAW_FIELDS, LAWS, RAW_FIELDS, noise_from_options
from ..potential import Cubic, Potential, potential_from_dict
from ..problem import DEFAULT_ALPHA, Problem, parse_sign
from ._junction_spec import JUNCTION, junction_problem, merge_junction

#: Version of the spec layout (the top-level ``format`` key).
SPEC_FORMAT = 1

_ID_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+=-]*$")
_PROBLEM_FIELDS = ("potential", "alpha", "sign", "dt", "x_exit", "scheme", "precision")
_RUN_FIELDS = ("events", "particles", "max_steps")
_POINT_FIELDS = frozenset(("id", "group", "fit") + _PROBLEM_FIELDS + RAW_FIELDS + GROUP_FIELDS
                          + LAW_FIELDS + _RUN_FIELDS + (JUNCTION,))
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
    """One point of a sweep: a validated problem, the run settings and the scan metadata (each
    field's meaning in the comment above it)."""

    #: Unique id; the archive group is ``/runs/<id>``.
    id: str
    problem: Problem
    #: Escapes wanted.
    events: int
    #: Parallel particles and particle-step budget (``None``: the simulator's defaults).
    particles: int | None
    max_steps: int | None
    #: ``point_seed(sweep seed, id)``.
    seed: int
    #: The constrained scan it belongs to (``None``: not part of a fit).
    group: str | None = None
    #: Whether it enters its group's scaling fit.
    fit: bool = True
    #: Position in the spec (0-based).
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


#: Largest particle count and escape target of a point: the simulator's ``MAX_PARTICLES`` and
#: ``MAX_EVENTS`` (Warp arrays use 32-bit indices; tests/cli/test_cli_robust.py checks they agree),
#: not imported from ``escape.simulate`` because spec work loads no Warp.
INDEX_MAX = 2**31 - 1


def _int_field(source, where, name, value, *, optional=False, hi=None):
    if value is None and optional:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
        raise _err(source, where, f"field '{name}' must be an integer > 0, got {value!r}")
    if hi is not None and value > hi:
        raise _err(source, where, f"field '{name}' must be an integer in [1, {hi}] (Warp arrays use "
                                  f"32-bit indices), got {value!r}")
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
    kw = {"potential": _potential(source, where, d.get("potential"))}
    for k in ("alpha", "dt", "x_exit", "scheme", "precision"):
        if k in d:
            kw[k] = d[k]
    if "sign" not in d:
        raise _err(source, where, "field 'sign' is missing (+ or -)")
    try:
        for k in ("alpha", "dt", "x_exit", *RAW_FIELDS, *GROUP_FIELDS, *LAW_FIELDS[1:]):
            if k in d and (isinstance(d[k], bool) or not isinstance(d[k], (int, float))):
                raise ValueError(f"{k} must be a number, got {d[k]!r}")
        if "noise" in d and not isinstance(d["noise"], str):
            raise ValueError(f"noise must be a law's name, got {d['noise']!r}")
        noise = noise_from_options(d, alpha=kw.get("alpha", DEFAULT_ALPHA))
        kw["sign"] = parse_sign(d["sign"])
        return Problem.from_noise(noise, **kw)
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
            for k in ("alpha", "gauss_share", "lam_over_theta", "current", "shape"):
                a, b = g0.get(k, 0.0), g.get(k, 0.0)  # shape: the law's (none for Poisson)
                if not math.isclose(a, b, rel_tol=_CONSTRAINT_RTOL, abs_tol=1e-300):
                    raise _err(source, f"group {gid!r}", f"not a constrained theta scan: {k} = {a!r} "
                               f"at point {first.id!r} but {b!r} at point {p.id!r}")
            for k in ("law", "potential", "dt", "scheme", "precision", "x_exit"):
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
    if isinstance(fmt, bool) or not isinstance(fmt, int) or fmt != SPEC_FORMAT:  # not true, not 1.0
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
        if any(k in pd for k in RAW_FIELDS):
            for k in GROUP_FIELDS:
                merged.pop(k, None)
        if any(k in pd for k in GROUP_FIELDS):
            for k in RAW_FIELDS:
                merged.pop(k, None)
        merged.update(pd)
        merge_junction(defaults, pd, merged)  # a junction table merges key by key
        problem = (junction_problem if JUNCTION in merged else _problem)(source, where, merged)
        if "events" not in merged:
            raise _err(source, where, "field 'events' is missing (escapes wanted, an integer > 0)")
        events = _int_field(source, where, "events", merged["events"], hi=INDEX_MAX)
        particles = _int_field(source, where, "particles", merged.get("particles"), optional=True,
                               hi=INDEX_MAX)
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


# ==================================================================================== writing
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
            prob = p.problem.to_dict()
            law = prob.pop("law", None)  # a Problem's law fields in the spec's spelling
            extra = {k: prob.pop(k, 0.0) for k in EXTRA_FIELDS}
            pd.update(prob)
            if law is not None:
                pd["noise"] = law
                pd.update({k: v for k, v in extra.items() if k in LAWS[law].extra_fields})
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

