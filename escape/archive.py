"""HDF5 archive of escape runs, in the spirit of H5MD (layout documented in ``docs/archive.md``).

One file holds a sweep (or any collection of runs); a group per run::

    /                      attrs: format_version, creator
    /h5md                  attrs: version = [1, 1];  /h5md/creator {name, version}, /h5md/author {name}
    /parameters            attrs: versions, git commit, creation time; sweep spec, seed entropy, ...
    /runs/<id>/            attrs: the problem (JSON and flattened), scheme, dt, seed, device, particles,
                           created (UTC ISO 8601), format_version, versions, uuid, status
        escape_time        float64[n], chunked (~1 MiB), gzip + shuffle, maxshape (None,)
        event              int64[n] = 0..n-1, the dimension scale of escape_time
        summary/           attrs: mean_time, stderr, naive_mean, events, censored, particle_steps,
                           total_time, wall_s, result_status, info (JSON)
    /analysis/<name>/      fits, asymmetry factors, WKB actions (``write_analysis``; replaced on rerun)

Crash safety: a run is written into a temporary group ``/runs/.partial-...``, the file is flushed,
the group is renamed to its final name and only then marked ``status = "complete"`` (and flushed
again). Readers (``list_runs``, ``read_run``) skip anything else, so an interrupted write never
leaves a group that reads as complete. Appending creates one new group and touches no other.
Parallel workers write shard files (``write_shard``: a one-run archive written to ``.tmp`` and
moved into place with ``os.replace``) that a single writer merges (``merge_shard``).

Times are in the model's dimensionless time units (those of ``Problem.dt``).
"""

from __future__ import annotations

import errno
import json
import os
import platform
import re
import secrets
import shutil
import subprocess
import tempfile
import time
import uuid
from collections.abc import Mapping
from datetime import UTC, datetime
from functools import lru_cache
from pathlib import Path

import h5py
import numpy as np

from .problem import Problem
from .result import SimulationResult

__all__ = [
    "FORMAT_VERSION",
    "H5MD_VERSION",
    "ArchiveError",
    "check_writable",
    "append_run",
    "read_run",
    "list_runs",
    "run_attrs",
    "set_parameters",
    "get_parameters",
    "write_analysis",
    "read_analysis",
    "write_shard",
    "merge_shard",
    "repair",
]

#: Version of this layout; readers refuse other versions, writers refuse to append to them.
FORMAT_VERSION = 1
#: H5MD version the ``/h5md`` group declares.
H5MD_VERSION = (1, 1)
#: Elements per chunk of ``escape_time`` (and ``event``): 131072 * 8 bytes = 1 MiB.
CHUNK = 131072
#: Prefix of temporary group names; readers skip every name that starts with it.
PARTIAL_PREFIX = ".partial-"
#: Seconds to retry opening a file that another process holds locked.
LOCK_TIMEOUT_S = 30.0

_RUN_RESERVED = {
    "status", "format_version", "created", "uuid", "problem", "scheme", "dt", "seed", "device",
    "particles", "precision", "x_exit",
}


class ArchiveError(OSError):
    """Writing or reading an archive failed at the operating-system level (disk full, I/O error,
    locked file); the message is one line that names the file."""


# ------------------------------------------------------------------------------------ helpers
def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


#: Bytes reserved on top of the data for HDF5 metadata (group and attribute storage, B-trees).
METADATA_MARGIN = 1 << 20


def _run_bytes(n: int) -> int:
    """Upper bound on the bytes a run of ``n`` times adds: both datasets uncompressed, their
    last chunks stored in full, plus the metadata margin."""
    return 16 * int(n) + 2 * CHUNK * 8 + METADATA_MARGIN


def _reserve(path, nbytes: int) -> None:
    """Make sure ``nbytes`` more can be written next to ``path`` before touching the file.

    HDF5 does not survive a write that fails half-way (a full disk can leave a file whose
    superblock points past its end), so the space is claimed first: a scratch file of
    ``nbytes`` is allocated in the same directory (``posix_fallocate``, which honours quotas)
    and removed again; the per-process file-size limit is checked too. Raises
    ``ArchiveError`` (one line naming ``path``) when the space is not there.
    """
    p = Path(path)
    d = p.parent if str(p.parent) else Path(".")
    size = p.stat().st_size if p.exists() else 0
    need = f"{nbytes / 2**20:.1f} MiB"
    try:
        import resource

        soft = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
        if soft != resource.RLIM_INFINITY and size + nbytes > soft:
            raise ArchiveError(f"{p}: writing {need} more would exceed the file-size limit "
                               f"({soft} bytes); nothing written")
    except ImportError:  # pragma: no cover - not on POSIX
        pass
    fallocate = getattr(os, "posix_fallocate", None)
    try:
        fd, scratch = tempfile.mkstemp(dir=d, prefix=".escape-reserve-")
    except OSError as exc:
        raise ArchiveError(f"{p}: no room to write {need}: {_one_line(exc)}; nothing written") from exc
    try:
        if fallocate is not None:
            fallocate(fd, 0, nbytes)
        elif shutil.disk_usage(d).free < nbytes:  # pragma: no cover - platforms without fallocate
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    except OSError as exc:
        if exc.errno in (errno.EOPNOTSUPP, errno.EINVAL, getattr(errno, "ENOTSUP", errno.EOPNOTSUPP)):
            if shutil.disk_usage(d).free >= nbytes:
                return
        raise ArchiveError(f"{p}: no room to write {need}: {_one_line(exc)}; nothing written") from exc
    finally:
        os.close(fd)
        os.remove(scratch)


def _io_error(exc: BaseException) -> bool:
    """An operating-system level failure: OSError, or the RuntimeError h5py raises when the
    HDF5 library's own writes fail (e.g. "Unable to flush file's cached information")."""
    return isinstance(exc, (OSError, RuntimeError)) and not isinstance(exc, ArchiveError)


def _abandon(f: h5py.File | None, group: h5py.Group | None, tmp: str | None, exc: BaseException) -> None:
    """Clean up after a failed write: remove the partial group unless the failure was an I/O
    error (then HDF5 is not asked to write anything more; readers skip the partial group)."""
    if f is None:
        return
    try:
        if not _io_error(exc) and group is not None and tmp is not None and tmp in group:
            del group[tmp]
        f.close()
    except Exception:  # noqa: BLE001 - the original error is the one to report
        pass


def _now_iso() -> str:
    return datetime.now(UTC).isoformat(timespec="microseconds")


@lru_cache(maxsize=1)
def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    from . import __version__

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


def _attr_value(value):
    """A value HDF5 can hold as an attribute; mappings, lists of mixed type and None become JSON."""
    if isinstance(value, (bool, np.bool_)):
        return np.bool_(value)
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        v = int(value)
        if -(2**63) <= v < 2**63:
            return np.int64(v)
        if 0 <= v < 2**64:
            return np.uint64(v)
        return str(v)
    if isinstance(value, (float, np.floating)):
        return np.float64(value)
    if isinstance(value, str):
        return value
    if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
        return value
    if isinstance(value, (list, tuple)) and value and all(isinstance(v, str) for v in value):
        return list(value)
    if isinstance(value, (list, tuple)) and value and all(
            isinstance(v, (int, float, np.number)) and not isinstance(v, bool) for v in value):
        return np.asarray(value)
    return json.dumps(_jsonable(value), sort_keys=True)


def _jsonable(o):
    if isinstance(o, Mapping):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return _jsonable(o.tolist())
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, (str, int, float, bool)) or o is None:
        return o
    return repr(o)


def _py(value):
    """An attribute as read by h5py, as a plain Python value."""
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "OSU":
            return [v.decode() if isinstance(v, bytes) else str(v) for v in value.tolist()]
        return value
    if isinstance(value, np.generic):
        return value.item()
    return value


def _open(path, mode: str) -> h5py.File:
    """Open with HDF5 file locking where the file system supports it; retry while another
    process holds the lock (up to ``LOCK_TIMEOUT_S``)."""
    deadline = time.monotonic() + LOCK_TIMEOUT_S
    delay = 0.05
    while True:
        try:
            return h5py.File(path, mode, locking="best-effort")
        except OSError as exc:
            # HDF5: "unable to lock file, errno = 11, ..." (not "sblock->..." of other errors)
            if "unable to lock file" not in str(exc).lower() or time.monotonic() > deadline:
                raise
            time.sleep(delay)
            delay = min(2 * delay, 1.0)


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


# ------------------------------------------------------------------------------------ checks
def check_writable(path) -> None:
    """Raise ``ValueError`` (one line naming ``path``) unless a run can be appended to ``path``.

    Checks, without modifying anything: the directory exists and is writable; an existing
    file is writable, is HDF5, and is an empty file or an escape archive of ``FORMAT_VERSION``.

    Parameters
    ----------
    path : str or os.PathLike
        Archive file (created on the first append).
    """
    p = Path(path)
    d = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise ValueError(f"cannot write archive {p}: it is a directory")
    if not d.is_dir():
        raise ValueError(f"cannot write archive {p}: directory {d} does not exist")
    if not p.exists():
        if not os.access(d, os.W_OK | os.X_OK):
            raise ValueError(f"cannot write archive {p}: directory {d} is not writable")
        return
    if not os.access(p, os.W_OK):
        raise ValueError(f"cannot write archive {p}: the file is read-only")
    if p.stat().st_size == 0:
        raise ValueError(f"cannot write archive {p}: the file exists, is empty and is not HDF5")
    if not h5py.is_hdf5(p):
        raise ValueError(f"cannot write archive {p}: the file exists and is not HDF5")
    try:
        with _open(p, "r") as f:
            if len(f.attrs) == 0 and len(f) == 0:
                return
            _check_format(f, p)
    except OSError as exc:
        raise ValueError(f"cannot write archive {p}: {_one_line(exc)}") from None


def check_readable(path) -> None:
    """Raise ``ValueError`` (one line naming ``path``) unless ``path`` is a readable escape archive.

    Checks that it exists, is a file (not a directory), is readable, is HDF5 that opens (a
    truncated file does not) and carries this ``FORMAT_VERSION``.
    """
    p = Path(path)
    if p.is_dir():
        raise ValueError(f"cannot read archive {p}: it is a directory, not an archive file")
    if not p.exists():
        raise ValueError(f"cannot read archive {p}: no such file")
    if not os.access(p, os.R_OK):
        raise ValueError(f"cannot read archive {p}: permission denied")
    if p.stat().st_size == 0 or not h5py.is_hdf5(p):
        raise ValueError(f"cannot read archive {p}: not an HDF5 file (an escape archive is written by "
                         "'escape sweep' or 'escape simulate --out')")
    try:
        with _open(p, "r") as f:
            _check_format(f, p)
    except OSError as exc:
        raise ValueError(f"cannot read archive {p}: {_one_line(exc)} (truncated or damaged?)") from None


# ------------------------------------------------------------------------------------ runs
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
    summary = {
        "mean_time": float(result.mean_time),
        "stderr": float(result.stderr),
        "naive_mean": float(result.naive_mean),
        "events": int(result.events),
        "censored": int(result.censored),
        "particle_steps": int(result.particle_steps),
        "total_time": float(result.particle_steps * prob.dt),
        "wall_s": float(result.wall_s),
        "result_status": str(result.status),
        "info": json.dumps(_jsonable(result.info), sort_keys=True),
    }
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
    kw = dict(maxshape=(None,), chunks=(CHUNK,), compression="gzip", compression_opts=4, shuffle=True)
    ds = g.create_dataset("escape_time", shape=(n,), dtype=np.float64, **kw)
    for i in range(0, n, CHUNK):
        ds[i:i + CHUNK] = times[i:i + CHUNK]
    ds.attrs["units"] = "model time units (dimensionless, as Problem.dt)"
    ds.attrs["long_name"] = "first-passage time from (x_min, 0) to x_exit"
    ev = g.create_dataset("event", data=np.arange(n, dtype=np.int64), **kw)
    ev.attrs["long_name"] = "index of the escape event in the run (sorted by particle, then time)"
    ev.make_scale("event")
    ds.dims[0].attach_scale(ev)
    s = g.create_group("summary")
    for k, v in summary.items():
        s.attrs[k] = _attr_value(v)
    return g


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


def _store(path, attrs: Mapping, summary: Mapping, times: np.ndarray, run_id: str | None,
           replace: bool, same_uuid_ok: bool = False) -> str:
    """The crash-safe write of one run group into ``path`` (see the module docstring)."""
    check_writable(path)
    if run_id is not None:
        run_id = _valid_id(run_id)
    _reserve(path, _run_bytes(times.size))
    tmp = None
    f = None
    runs = None
    try:
        f = _open(path, "a")
        _initialise(f)
        _check_format(f, path)
        runs = f.require_group("runs")
        if run_id is None:
            run_id = _next_id(runs)
        if run_id in runs:
            old = runs[run_id]
            if same_uuid_ok and _py(old.attrs.get("uuid", "")) == attrs.get("uuid") \
                    and _py(old.attrs.get("status", "")) == "complete":
                f.close()
                f = None
                return run_id
            if not replace:
                raise ValueError(f"{path}: run {run_id!r} exists already (pass replace=True to overwrite)")
        tmp = f"{PARTIAL_PREFIX}{run_id}-{os.getpid()}-{secrets.token_hex(4)}"
        _write_group(runs, tmp, attrs, summary, times)
        f.flush()
        if run_id in runs:
            del runs[run_id]
        runs.move(tmp, run_id)
        tmp = None
        runs[run_id].attrs["status"] = "complete"
        f.flush()
        f.close()
        f = None
        return run_id
    except BaseException as exc:
        _abandon(f, runs, tmp, exc)
        if _io_error(exc):
            raise ArchiveError(f"{path}: cannot write run {run_id or ''}: {_one_line(exc)} "
                               f"(earlier runs are kept; if the file no longer opens, "
                               f"escape.archive.repair() restores it)") from exc
        raise


def append_run(path, result: SimulationResult, *, run_id: str | None = None,
               extra_attrs: Mapping | None = None, replace: bool = False) -> str:
    """Append one run to the archive ``path`` (created if missing) and return its id.

    Parameters
    ----------
    path : str or os.PathLike
        Archive file.
    result : SimulationResult
        The run; every field is stored (``read_run`` gives it back).
    run_id : str, optional
        Group name under ``/runs``; default the next free ``run-NNNN``. It must be new unless
        ``replace`` is true.
    extra_attrs : mapping, optional
        More attributes of the run group (e.g. the sweep point); names of the standard
        attributes are refused. Mappings, None and mixed lists are stored as JSON text.
    replace : bool
        Overwrite an existing run of that id (the old group is deleted only after the new one
        is flushed).

    Returns
    -------
    str
        The run id.

    Raises
    ------
    ValueError
        ``check_writable`` fails, or the id exists and ``replace`` is false.
    ArchiveError
        An OS-level error while writing (disk full, ...). Groups already written are untouched;
        the partial group is removed if possible and is never reported as a run.
    """
    attrs, summary, times = _result_payload(result, extra_attrs)
    return _store(path, attrs, summary, times, run_id, replace)


def _complete(g: h5py.Group) -> bool:
    return (_py(g.attrs.get("status", "")) == "complete" and "escape_time" in g and "summary" in g
            and _py(g.attrs.get("format_version", -1)) == FORMAT_VERSION)


def list_runs(path, *, complete_only: bool = True) -> list[str]:
    """Run ids in ``path``, sorted by name.

    Parameters
    ----------
    path : str or os.PathLike
        Archive file.
    complete_only : bool
        Only runs marked complete (the default); otherwise every group under ``/runs``,
        temporary ``.partial-*`` groups of interrupted writes included.

    Returns
    -------
    list of str
    """
    with _open(path, "r") as f:
        _check_format(f, path)
        if "runs" not in f:
            return []
        runs = f["runs"]
        names = sorted(runs)
        if not complete_only:
            return names
        return [n for n in names if not n.startswith(PARTIAL_PREFIX) and _complete(runs[n])]


def run_attrs(path, run_id: str) -> dict:
    """Attributes of ``/runs/<run_id>`` as plain Python values (``status`` included).

    Parameters
    ----------
    path : str or os.PathLike
        Archive file.
    run_id : str
        Group name under ``/runs`` (complete or not).

    Returns
    -------
    dict
        Attribute name to value (str, int, float, bool or ndarray).
    """
    with _open(path, "r") as f:
        _check_format(f, path)
        return {k: _py(v) for k, v in _run_group(f, path, run_id, complete=False).attrs.items()}


def _run_group(f: h5py.File, path, run_id: str, complete: bool = True) -> h5py.Group:
    runs = f.get("runs")
    if runs is None or run_id not in runs:
        raise ValueError(f"{path}: no run {run_id!r}")
    g = runs[run_id]
    if complete and (run_id.startswith(PARTIAL_PREFIX) or not _complete(g)):
        raise ValueError(f"{path}: run {run_id!r} is incomplete (status "
                         f"{_py(g.attrs.get('status', 'missing'))!r}); it was not written to the end")
    return g


def read_run(path, run_id: str) -> SimulationResult:
    """Read ``/runs/<run_id>`` back as the ``SimulationResult`` that was appended.

    Parameters
    ----------
    path : str or os.PathLike
        Archive file.
    run_id : str
        Group name under ``/runs``.

    Returns
    -------
    SimulationResult
        Every field equal to the one given to ``append_run``; ``escape_times`` float64 of shape
        ``(events,)``; ``info`` as JSON gives it back (tuples become lists).

    Raises
    ------
    ValueError
        No such run, or the run is not marked complete, or the file has another format version.
    """
    with _open(path, "r") as f:
        _check_format(f, path)
        g = _run_group(f, path, run_id)
        a = {k: _py(v) for k, v in g.attrs.items()}
        s = {k: _py(v) for k, v in g["summary"].attrs.items()}
        times = np.asarray(g["escape_time"][()], dtype=np.float64)
    return SimulationResult(
        problem=Problem.from_dict(json.loads(a["problem"])),
        escape_times=times,
        mean_time=float(s["mean_time"]),
        stderr=float(s["stderr"]),
        naive_mean=float(s["naive_mean"]),
        events=int(s["events"]),
        censored=int(s["censored"]),
        particle_steps=int(s["particle_steps"]),
        wall_s=float(s["wall_s"]),
        device=str(a["device"]),
        seed=int(a["seed"]),
        particles=int(a["particles"]),
        status=str(s["result_status"]),
        info=json.loads(s["info"]),
    )


# ------------------------------------------------------------------------------------ parameters
def set_parameters(path, mapping: Mapping) -> None:
    """Set attributes of ``/parameters`` (sweep spec verbatim, seed entropy, ...).

    Parameters
    ----------
    path : str or os.PathLike
        Archive file (created if missing).
    mapping : mapping
        Attribute name to value. Existing keys are overwritten, others kept. Strings, numbers,
        booleans and numeric arrays are stored as they are; mappings, None, mixed lists and
        integers wider than 64 bits as (JSON) text.

    Raises
    ------
    ValueError
        ``check_writable`` fails.
    ArchiveError
        Not enough space, or an I/O error.
    """
    check_writable(path)
    values = {str(k): _attr_value(v) for k, v in mapping.items()}
    _reserve(path, METADATA_MARGIN + sum(len(v) if isinstance(v, str) else np.asarray(v).nbytes
                                         for v in values.values()))
    try:
        with _open(path, "a") as f:
            _initialise(f)
            _check_format(f, path)
            p = f.require_group("parameters")
            for k, v in values.items():
                p.attrs[k] = v
    except (OSError, RuntimeError) as exc:
        if not _io_error(exc):
            raise
        raise ArchiveError(f"{path}: cannot write parameters: {_one_line(exc)}") from exc


def get_parameters(path) -> dict:
    """Attributes of ``/parameters`` as plain Python values.

    Parameters
    ----------
    path : str or os.PathLike
        Archive file.

    Returns
    -------
    dict
        Versions, git commit, creation time and whatever ``set_parameters`` stored.
    """
    with _open(path, "r") as f:
        _check_format(f, path)
        return {k: _py(v) for k, v in f["parameters"].attrs.items()}


# ------------------------------------------------------------------------------------ analysis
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


def write_analysis(path, name: str, mapping: Mapping) -> None:
    """Write ``/analysis/<name>`` from a mapping, replacing a previous group of that name.

    Numeric arrays (and numeric lists) become datasets, scalars and strings attributes,
    nested mappings subgroups. The new group is written under a temporary name and moved into
    place after a flush, so a crash leaves the old version (or none), never half of the new.

    Parameters
    ----------
    path : str or os.PathLike
        Archive file.
    name : str
        Group name under ``/analysis`` (``"a/b"`` nests).
    mapping : mapping
        Contents; ``read_analysis`` returns an equal mapping.
    """
    name = _analysis_name(name)
    check_writable(path)
    _reserve(path, METADATA_MARGIN + _mapping_bytes(mapping))
    f = None
    tmp = None
    ana = None
    try:
        f = _open(path, "a")
        _initialise(f)
        _check_format(f, path)
        ana = f.require_group("analysis")
        tmp = f"{PARTIAL_PREFIX}{name.replace('/', '.')}-{os.getpid()}-{secrets.token_hex(4)}"
        _write_mapping(ana.create_group(tmp), mapping, name)
        f.flush()
        if name in ana:
            del ana[name]
        parent = name.rpartition("/")[0]
        if parent:
            ana.require_group(parent)
        ana.move(tmp, name)
        tmp = None
        f.flush()
        f.close()
        f = None
    except BaseException as exc:
        _abandon(f, ana, tmp, exc)
        if _io_error(exc):
            raise ArchiveError(f"{path}: cannot write analysis {name}: {_one_line(exc)}") from exc
        raise


def read_analysis(path, name: str) -> dict:
    """Contents of ``/analysis/<name>`` as written by ``write_analysis``.

    Parameters
    ----------
    path : str or os.PathLike
        Archive file.
    name : str
        Group name under ``/analysis``.

    Returns
    -------
    dict
        Datasets as ndarrays, attributes as Python scalars, strings or lists of strings,
        subgroups as nested dicts.
    """
    name = _analysis_name(name)
    with _open(path, "r") as f:
        _check_format(f, path)
        if "analysis" not in f or name not in f["analysis"]:
            raise ValueError(f"{path}: no analysis {name!r}")
        return _read_mapping(f["analysis"][name])


# ------------------------------------------------------------------------------------ shards
def write_shard(shard_path, result: SimulationResult, run_id: str, *,
                extra_attrs: Mapping | None = None) -> str:
    """Write a one-run archive to ``shard_path`` atomically (``.tmp`` then ``os.replace``).

    For worker processes of a sweep: each writes its own shard, the driver merges them with
    ``merge_shard`` (one writer of the main file). A crash leaves at most ``<shard>.tmp``,
    never a shard that looks finished.

    Parameters
    ----------
    shard_path : str or os.PathLike
        Final shard file; ``shard_path + ".tmp"`` is the scratch name.
    result : SimulationResult
        The run.
    run_id : str
        Its id in the shard and, after merging, in the main archive.
    extra_attrs : mapping, optional
        As for ``append_run``.

    Returns
    -------
    str
        ``shard_path``.
    """
    shard_path = os.fspath(shard_path)
    tmp = shard_path + ".tmp"
    if os.path.exists(tmp):
        os.remove(tmp)
    try:
        append_run(tmp, result, run_id=run_id, extra_attrs=extra_attrs)
        os.replace(tmp, shard_path)
    except BaseException as exc:
        try:
            os.remove(tmp)
        except OSError:
            pass
        if _io_error(exc):
            raise ArchiveError(f"{shard_path}: cannot write shard: {_one_line(exc)}") from exc
        raise
    return shard_path


def merge_shard(archive_path, shard_path, *, replace: bool = False, remove: bool = True) -> str:
    """Copy the run of a shard file into ``archive_path`` (crash-safe) and delete the shard.

    The run keeps its id and every attribute (creation time, uuid, versions). Merging the same
    shard twice (e.g. after a crash between the copy and the deletion) is a no-op that only
    deletes the shard; another run of the same id is refused unless ``replace``.

    Parameters
    ----------
    archive_path : str or os.PathLike
        Main archive (created if missing); only this process should write it.
    shard_path : str or os.PathLike
        Shard written by ``write_shard``.
    replace : bool
        Overwrite a run of the same id in the main archive.
    remove : bool
        Delete the shard after the merge.

    Returns
    -------
    str
        The run id.
    """
    with _open(shard_path, "r") as f:
        _check_format(f, shard_path)
        runs = f.get("runs")
        ids = [] if runs is None else [n for n in runs if not n.startswith(PARTIAL_PREFIX)
                                       and _complete(runs[n])]
        if len(ids) != 1:
            raise ValueError(f"{shard_path}: a shard holds exactly one complete run, found {len(ids)}")
        run_id = ids[0]
        g = runs[run_id]
        attrs = {k: _py(v) for k, v in g.attrs.items() if k != "status"}
        summary = {k: _py(v) for k, v in g["summary"].attrs.items()}
        times = np.asarray(g["escape_time"][()], dtype=np.float64)
    _store(archive_path, attrs, summary, times, run_id, replace, same_uuid_ok=True)
    if remove:
        os.remove(shard_path)
    return run_id


# ------------------------------------------------------------------------------------ repair
_TRUNCATED = re.compile(r"truncated file: eof = (\d+).*?stored_eof = (\d+)")


def repair(path, *, drop_partial: bool = True) -> list[str]:
    """Make an archive usable again after a write that failed half-way; return what was done.

    - A write that failed for lack of space can leave the file shorter than its superblock
      says (HDF5 then refuses to open it: "truncated file"). The missing tail only ever held
      the unfinished run, so the file is extended with zeros to the recorded length; the runs
      written before are untouched.
    - With ``drop_partial``, the ``.partial-*`` groups of interrupted writes are deleted
      (their space is reclaimed only by ``h5repack``).

    Parameters
    ----------
    path : str or os.PathLike
        Archive file.
    drop_partial : bool
        Delete temporary groups left by interrupted writes.

    Returns
    -------
    list of str
        One line per action taken (empty if the file was fine).
    """
    done: list[str] = []
    try:
        _open(path, "r").close()
    except OSError as exc:
        m = _TRUNCATED.search(" ".join(str(exc).split()))
        if m is None:
            raise ValueError(f"{path}: cannot be repaired: {_one_line(exc)}") from None
        eof, stored = int(m.group(1)), int(m.group(2))
        if stored <= eof or eof != os.path.getsize(path):
            raise ValueError(f"{path}: cannot be repaired: {_one_line(exc)}") from None
        os.truncate(path, stored)
        done.append(f"extended {path} from {eof} to {stored} bytes (the length HDF5 recorded)")
    if drop_partial:
        with _open(path, "a") as f:
            for top in ("runs", "analysis"):
                if top in f:
                    for name in [n for n in f[top] if n.startswith(PARTIAL_PREFIX)]:
                        del f[top][name]
                        done.append(f"removed /{top}/{name}")
    return done
