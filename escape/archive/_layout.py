"""The layout of an archive: what each group, dataset and attribute holds (``docs/archive.md``).

Nothing here opens, locks or reserves a file (``_files``); these functions build and read
the groups of an open ``h5py.File``.
"""

from __future__ import annotations

import json
import os
import platform
import secrets
import subprocess
import uuid
from collections.abc import Mapping
from datetime import UTC, datetime
from functools import lru_cache
from pathlib import Path

import h5py
import numpy as np

from .._json import jsonable
from ..result import SimulationResult
from ._chunks import write_index, write_values
from ._codec import _attr_value, _py

#: Version of this layout; readers refuse other versions, writers refuse to append to them.
FORMAT_VERSION = 1


#: H5MD version the ``/h5md`` group declares.
H5MD_VERSION = (1, 1)


#: Elements per chunk of ``escape_time`` (and ``event``): 131072 * 8 bytes = 1 MiB.
CHUNK = 131072
#: Deflate level of both datasets (with HDF5's shuffle filter before it).
GZIP_LEVEL = 4


#: Prefix of temporary group names; readers skip every name that starts with it.
PARTIAL_PREFIX = ".partial-"
#: The numbers of a run's ``summary`` group that are ``SimulationResult`` fields, with their types
#: (the writer, ``read_run`` and ``read_summaries`` take them from here); the group also holds
#: ``total_time``, ``result_status`` and ``info``.
SUMMARY_NUMBERS = {"mean_time": float, "stderr": float, "naive_mean": float, "events": int, "censored": int,
                   "particle_steps": int, "wall_s": float}


_RUN_RESERVED = {
    "status", "format_version", "created", "uuid", "problem", "scheme", "dt", "seed", "device",
    "particles", "precision", "x_exit",
}


#: Bytes reserved on top of the data for HDF5 metadata (group and attribute storage, B-trees).
METADATA_MARGIN = 1 << 20


def _run_bytes(n: int) -> int:
    """Upper bound on the bytes a run of ``n`` times adds: both datasets uncompressed, their
    last chunks stored in full, plus the metadata margin."""
    return 16 * int(n) + 2 * CHUNK * 8 + METADATA_MARGIN


def _now_iso() -> str:
    return datetime.now(UTC).isoformat(timespec="microseconds")


@lru_cache(maxsize=1)
def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    from .. import __version__

    try:
        warp_version = version("warp-lang")
    except PackageNotFoundError:
        warp_version = "not installed"
    return {
        "escape": __version__,
        "warp": warp_version,
        "numpy": np.__version__,
        "h5py": h5py.__version__,
        "hdf5": h5py.version.hdf5_version,
        "python": platform.python_version(),
    }


@lru_cache(maxsize=1)
def _git_commit() -> str | None:
    """Commit of the source tree ``escape`` was imported from (``-dirty`` if modified), or None."""
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True,
                              text=True, timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return head + ("-dirty" if dirty else "") if head else None


def _check_format(f: h5py.File, path) -> None:
    if "format_version" not in f.attrs:
        raise ValueError(f"{path}: not an escape archive (no format_version attribute)")
    version = _py(f.attrs["format_version"])
    if version != FORMAT_VERSION:
        raise ValueError(f"{path}: archive format version {version}, this escape reads and writes "
                         f"version {FORMAT_VERSION}")


def _initialise(f: h5py.File) -> None:
    """Create the top-level layout in an empty file (no-op if present)."""
    if "format_version" in f.attrs:
        return
    versions = _versions()
    f.attrs["format_version"] = np.int64(FORMAT_VERSION)
    f.attrs["creator"] = f"escape {versions['escape']}"
    h5md = f.require_group("h5md")
    h5md.attrs["version"] = np.asarray(H5MD_VERSION, dtype=np.int32)
    creator = h5md.require_group("creator")
    creator.attrs["name"] = "escape"
    creator.attrs["version"] = versions["escape"]
    author = h5md.require_group("author")
    author.attrs["name"] = os.environ.get("ESCAPE_AUTHOR") or _user()
    params = f.require_group("parameters")
    params.attrs["created"] = _now_iso()
    for k, v in versions.items():
        params.attrs[f"version.{k}"] = v
    commit = _git_commit()
    if commit is not None:
        params.attrs["git_commit"] = commit
    f.require_group("runs")


def _user() -> str:
    try:
        import getpass

        return getpass.getuser()
    except Exception:  # noqa: BLE001 - any failure: no user name known
        return "unknown"


def _result_payload(result: SimulationResult, extra_attrs: Mapping | None):
    """(run attrs, summary attrs, times) of a result, before the write-status attributes."""
    prob = result.problem
    pd = prob.to_dict()
    attrs: dict = {
        "format_version": np.int64(FORMAT_VERSION),
        "created": _now_iso(),
        "uuid": uuid.uuid4().hex,
        "problem": json.dumps(pd, sort_keys=True),
        "scheme": prob.scheme,
        "dt": float(prob.dt),
        "seed": result.seed,
        "device": str(result.device),
        "particles": int(result.particles),
        "precision": prob.precision,
        "x_exit": float(prob.x_exit),
    }
    for k, v in pd.items():
        if isinstance(v, Mapping):
            for kk, vv in v.items():
                attrs[f"problem.{k}.{kk}"] = vv
        else:
            attrs[f"problem.{k}"] = v
    for k in ("theta", "ratio", "current", "x_min", "x_max", "delta_U"):
        attrs[f"derived.{k}"] = float(getattr(prob, k))
    for k, v in _versions().items():
        attrs[f"version.{k}"] = v
    commit = _git_commit()
    if commit is not None:
        attrs["git_commit"] = commit
    for k, v in (extra_attrs or {}).items():
        if k in _RUN_RESERVED or k.startswith(("problem.", "derived.")):
            raise ValueError(f"extra_attrs: {k!r} is a reserved run attribute")
        attrs[str(k)] = v
    summary = {k: t(getattr(result, k)) for k, t in SUMMARY_NUMBERS.items()}
    summary.update(total_time=float(result.particle_steps * prob.dt), result_status=str(result.status),
                   info=json.dumps(jsonable(result.info), sort_keys=True))
    times = np.ascontiguousarray(result.escape_times, dtype=np.float64).reshape(-1)
    return attrs, summary, times


def _write_group(parent: h5py.Group, name: str, attrs: Mapping, summary: Mapping,
                 times: np.ndarray) -> h5py.Group:
    """Create ``parent[name]`` holding one run, with ``status = "writing"``."""
    g = parent.create_group(name)
    g.attrs["status"] = "writing"
    for k, v in attrs.items():
        if k != "status":
            g.attrs[k] = _attr_value(v)
    n = int(times.size)
    kw = dict(maxshape=(None,), chunks=(CHUNK,), compression="gzip", compression_opts=GZIP_LEVEL,
              shuffle=True)
    ds = g.create_dataset("escape_time", shape=(n,), dtype=np.float64, **kw)
    write_values(ds, times, CHUNK, GZIP_LEVEL)  # _chunks: on a thread pool where that is faster
    ds.attrs["units"] = "model time units (dimensionless, as Problem.dt)"
    ds.attrs["long_name"] = "first-passage time from (x_min, 0) to x_exit"
    ev = g.create_dataset("event", shape=(n,), dtype=np.int64, **kw)
    write_index(ev, n, CHUNK, GZIP_LEVEL)  # its full chunks filtered once per process
    ev.attrs["long_name"] = "index of the escape event in the run (sorted by particle, then time)"
    ev.make_scale("event")
    ds.dims[0].attach_scale(ev)
    s = g.create_group("summary")
    for k, v in summary.items():
        s.attrs[k] = _attr_value(v)
    return g


def _partial_name(base: str) -> str:
    """The temporary name a group is written under before it is moved to ``base`` (readers skip
    it, ``_next_id`` reads ``base`` back): ``PARTIAL_PREFIX``, ``base``, this process's id and a
    random tag."""
    return f"{PARTIAL_PREFIX}{base}-{os.getpid()}-{secrets.token_hex(4)}"


def _next_id(runs: h5py.Group) -> str:
    top = -1
    for name in runs:
        base = name[len(PARTIAL_PREFIX):].rsplit("-", 2)[0] if name.startswith(PARTIAL_PREFIX) else name
        if base.startswith("run-") and base[4:].isdigit():
            top = max(top, int(base[4:]))
    return f"run-{top + 1:04d}"


def _valid_id(run_id: str) -> str:
    run_id = str(run_id)
    if not run_id or run_id.startswith(".") or "/" in run_id or run_id != run_id.strip():
        raise ValueError(f"run_id must be a non-empty name without '/' or a leading '.', got {run_id!r}")
    return run_id


def _complete(g: h5py.Group) -> bool:
    return (_py(g.attrs.get("status", "")) == "complete" and "escape_time" in g and "summary" in g
            and _py(g.attrs.get("format_version", -1)) == FORMAT_VERSION)


def _run_group(f: h5py.File, path, run_id: str, complete: bool = True) -> h5py.Group:
    runs = f.get("runs")
    if runs is None or run_id not in runs:
        raise ValueError(f"{path}: no run {run_id!r}")
    g = runs[run_id]
    if complete and (run_id.startswith(PARTIAL_PREFIX) or not _complete(g)):
        raise ValueError(f"{path}: run {run_id!r} is incomplete (status "
                         f"{_py(g.attrs.get('status', 'missing'))!r}); it was not written to the end")
    return g


def _write_mapping(g: h5py.Group, mapping: Mapping, where: str) -> None:
    for key, value in mapping.items():
        key = str(key)
        if not key or "/" in key or key.startswith("."):
            raise ValueError(f"analysis {where}: bad key {key!r} (non-empty, no '/', no leading '.')")
        if isinstance(value, Mapping):
            _write_mapping(g.create_group(key), value, f"{where}/{key}")
            continue
        if isinstance(value, (list, tuple)) and value and all(isinstance(v, str) for v in value):
            g.attrs[key] = list(value)
            continue
        if isinstance(value, (np.ndarray, list, tuple)):
            arr = np.asarray(value)
            if arr.dtype.kind not in "biufc":
                raise ValueError(f"analysis {where}/{key}: arrays must be numeric, got {arr.dtype}")
            kw = dict(compression="gzip", shuffle=True) if arr.size >= 1024 and arr.ndim >= 1 else {}
            g.create_dataset(key, data=arr, **kw)
            continue
        if isinstance(value, (str, bool, int, float, np.generic)):
            g.attrs[key] = _attr_value(value)
            continue
        raise ValueError(f"analysis {where}/{key}: cannot store a {type(value).__name__} "
                         "(use arrays, numbers, strings or mappings)")


def _mapping_bytes(mapping) -> int:
    total = 0
    for v in mapping.values():
        if isinstance(v, Mapping):
            total += _mapping_bytes(v) + 4096
        elif isinstance(v, (np.ndarray, list, tuple)):
            try:
                total += np.asarray(v).nbytes + 4096
            except (TypeError, ValueError):
                total += 4096
        else:
            total += 4096
    return total


def _read_mapping(g: h5py.Group) -> dict:
    out: dict = {k: _py(v) for k, v in g.attrs.items()}
    for k, item in g.items():
        out[k] = _read_mapping(item) if isinstance(item, h5py.Group) else item[()]
    return out


def _analysis_name(name: str) -> str:
    parts = str(name).strip("/").split("/")
    if not all(parts) or any(p.startswith(".") for p in parts):
        raise ValueError(f"analysis name must be a path of non-empty parts without a leading '.', "
                         f"got {name!r}")
    return "/".join(parts)

