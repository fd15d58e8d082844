"""The operations on an archive: runs, parameters, analyses and shards.

``path`` is the archive file (``str`` or ``os.PathLike``) in every function here.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping

import numpy as np

from ..problem import Problem
from ..result import SimulationResult
from ._codec import _attr_value, _py
from ._files import ArchiveError, _abandon, _io_error, _one_line, _open, _reserve, check_writable
from ._layout import (
    METADATA_MARGIN,
    PARTIAL_PREFIX,
    SUMMARY_NUMBERS,
    _analysis_name,
    _check_format,
    _complete,
    _initialise,
    _mapping_bytes,
    _next_id,
    _partial_name,
    _read_mapping,
    _result_payload,
    _run_bytes,
    _run_group,
    _valid_id,
    _write_group,
    _write_mapping,
)


def _open_for_write(path, top: str):
    """``(file, group)``: ``path`` opened for appending (laid out if new, its format checked) and
    its top-level group ``top`` (created if missing); the file is closed again if a check fails."""
    f = _open(path, "a")
    try:
        _initialise(f)
        _check_format(f, path)
        return f, f.require_group(top)
    except BaseException as exc:
        _abandon(f, None, None, exc)  # closes it (its own errors do not hide this one)
        raise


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
        f, runs = _open_for_write(path, "runs")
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
        tmp = _partial_name(run_id)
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


def list_runs(path, *, complete_only: bool = True) -> list[str]:
    """Run ids in ``path``, sorted by name: the runs marked complete (``complete_only``, the
    default), else every group under ``/runs``, temporary ``.partial-*`` groups of interrupted
    writes included."""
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
    """Attributes of ``/runs/<run_id>`` (complete or not) as plain Python values, ``status``
    included: ``{name: str, int, float, bool or ndarray}``."""
    with _open(path, "r") as f:
        _check_format(f, path)
        return {k: _py(v) for k, v in _run_group(f, path, run_id, complete=False).attrs.items()}


def read_run(path, run_id: str) -> SimulationResult:
    """Read ``/runs/<run_id>`` back as the ``SimulationResult`` that was appended: every field
    equal to the one given to ``append_run``, ``escape_times`` float64 of shape ``(events,)``,
    ``info`` as JSON gives it back (tuples become lists). ``ValueError`` where there is no such
    run, the run is not marked complete, or the file has another format version."""
    with _open(path, "r") as f:
        _check_format(f, path)
        return _result_of(_run_group(f, path, run_id), times=True)


def read_runs(path, run_ids=None, *, times: bool = True) -> dict:
    """Several runs of ``path`` in one opening of the file: ``{run id: SimulationResult}``.

    Parameters
    ----------
    run_ids : iterable of str, optional
        Runs to read (each must be complete, as ``read_run``); default every complete run.
    times : bool
        Read the escape-time datasets too (default). ``False`` reads the attributes alone, the
        summaries and problems that the analysis needs: each result's ``escape_times`` is then
        ``None`` (not read), and a paper-size archive reads in a second instead of the time
        its hundreds of megabytes of escape times take.

    Returns
    -------
    dict
        In the order of ``run_ids`` (default: sorted by name).
    """
    with _open(path, "r") as f:
        _check_format(f, path)
        if run_ids is None:
            runs = f["runs"] if "runs" in f else {}
            run_ids = [n for n in sorted(runs) if not n.startswith(PARTIAL_PREFIX) and _complete(runs[n])]
        return {rid: _result_of(_run_group(f, path, rid), times=times) for rid in run_ids}


def _result_of(g, *, times: bool) -> SimulationResult:
    a = {k: _py(v) for k, v in g.attrs.items()}
    s = {k: _py(v) for k, v in g["summary"].attrs.items()}
    escape_times = np.asarray(g["escape_time"][()], dtype=np.float64) if times else None
    return SimulationResult(
        problem=Problem.from_dict(json.loads(a["problem"])),
        escape_times=escape_times,
        **{k: t(s[k]) for k, t in SUMMARY_NUMBERS.items()},
        device=str(a["device"]),
        seed=int(a["seed"]),
        particles=int(a["particles"]),
        status=str(s["result_status"]),
        info=json.loads(s["info"]),
    )


def set_parameters(path, mapping: Mapping) -> None:
    """Set attributes of ``/parameters`` (sweep spec verbatim, seed entropy, ...) of ``path``
    (created if missing).

    Parameters
    ----------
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
    """Attributes of ``/parameters`` as plain Python values: versions, git commit, creation time
    and whatever ``set_parameters`` stored."""
    with _open(path, "r") as f:
        _check_format(f, path)
        return {k: _py(v) for k, v in f["parameters"].attrs.items()}


def write_analysis(path, name: str, mapping: Mapping) -> None:
    """Write ``/analysis/<name>`` from a mapping, replacing a previous group of that name.

    Numeric arrays (and numeric lists) become datasets, scalars and strings attributes,
    nested mappings subgroups. The new group is written under a temporary name and moved into
    place after a flush, so a crash leaves the old version (or none), never half of the new.

    Parameters
    ----------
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
        f, ana = _open_for_write(path, "analysis")
        tmp = _partial_name(name.replace("/", "."))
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
    """Contents of ``/analysis/<name>`` as ``write_analysis`` wrote them: datasets as ndarrays,
    attributes as Python scalars, strings or lists of strings, subgroups as nested dicts."""
    name = _analysis_name(name)
    with _open(path, "r") as f:
        _check_format(f, path)
        if "analysis" not in f or name not in f["analysis"]:
            raise ValueError(f"{path}: no analysis {name!r}")
        return _read_mapping(f["analysis"][name])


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



def run_uuids(path) -> dict[str, str]:
    """``{run id: uuid}`` of the complete runs of ``path``, sorted by id (no data read).

    A run's ``uuid`` is drawn when it is written, so this mapping changes whenever a run is
    added, replaced or removed (what ``escape.analysis`` hashes to tell a stored analysis
    current from a stale one).
    """
    with _open(path, "r") as f:
        _check_format(f, path)
        runs = f.get("runs")
        if runs is None:
            return {}
        return {n: str(_py(runs[n].attrs.get("uuid", ""))) for n in sorted(runs)
                if not n.startswith(PARTIAL_PREFIX) and _complete(runs[n])}
