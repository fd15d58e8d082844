"""Where an analysis is kept: the sweep spec an archive holds, the digest of what an analysis of
it depends on, the stored analysis when it is current, and the mappings ``archive.write_analysis``
takes."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping

import numpy as np

from ._types import ANALYSIS_VERSION, SweepAnalysis

__all__ = ["ANALYSIS_NAME", "load_sweep", "stored_analysis", "store_analysis"]

#: Name of the analysis group under ``/analysis``.
ANALYSIS_NAME = "sweep"


def load_sweep(archive_path):
    """The ``Sweep`` whose spec ``run_sweep`` stored in ``/parameters`` of the archive."""
    from .. import archive
    from ..sweep._spec import parse_spec

    try:
        params = archive.get_parameters(archive_path)
    except KeyError:
        params = {}
    text = params.get("sweep_spec")
    if not text:
        raise ValueError(f"{archive_path}: no sweep spec in /parameters (not written by 'escape sweep')")
    return parse_spec(text, source=f"{archive_path}:/parameters/sweep_spec")


def _inputs_digest(archive_path, uuids: Mapping | None = None, spec: str | None = None) -> str:
    """Digest of what an analysis of ``archive_path`` depends on: the stored spec text and the
    uuids of the complete runs (a run rewritten or added changes it). ``uuids`` (``{run id:
    uuid}`` of every complete run) and ``spec`` (the text of ``/parameters/sweep_spec``), where
    the caller has read them already, spare reading them again."""
    from .. import archive

    if spec is None:
        try:
            spec = archive.get_parameters(archive_path).get("sweep_spec", "")
        except KeyError:
            spec = ""
    runs = archive.run_uuids(archive_path) if uuids is None else dict(sorted(uuids.items()))
    body = json.dumps({"spec": spec, "runs": runs}, sort_keys=True)
    return hashlib.sha256(body.encode()).hexdigest()[:32]


def stored_analysis(archive_path, *, theory: bool = True) -> SweepAnalysis | None:
    """The analysis stored in ``/analysis/sweep`` if it is current, else None.

    Current: written by this ``ANALYSIS_VERSION``, with (``theory``) or without the WKB
    actions as asked, from the spec and complete runs the archive holds now (their digest).
    """
    from .. import archive

    try:
        d = archive.read_analysis(archive_path, ANALYSIS_NAME)
    except (ValueError, KeyError):
        return None
    if (int(d.get("analysis_version", 0)) != ANALYSIS_VERSION or bool(d.get("theory", not theory)) != theory
            or d.get("inputs") != _inputs_digest(archive_path)):
        return None
    return SweepAnalysis.from_dict(d)


def _storable(o):
    """Mappings of arrays, numbers and strings that ``archive.write_analysis`` accepts (a ``Status``
    as its plain text: HDF5 takes no ``str`` subclass)."""
    if isinstance(o, Mapping):
        return {str(k): _storable(v) for k, v in o.items() if v is not None}
    if isinstance(o, str):
        return str(o)
    if isinstance(o, list):
        if o and all(isinstance(v, str) for v in o):
            return [str(v) for v in o]
        if not o:
            return np.zeros(0)
        return np.asarray(o)
    return o


def store_analysis(archive_path, result: SweepAnalysis) -> None:
    """Write ``result`` to ``/analysis/sweep`` of the archive (replacing a previous analysis)."""
    from .. import archive

    archive.write_analysis(archive_path, ANALYSIS_NAME, _storable(result.to_dict()))
