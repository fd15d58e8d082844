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

Modules: ``_layout`` (what each group holds), ``_files`` (reservation, locking, checks,
repair), ``_codec`` (the JSON codec and attribute values), ``_ops`` (the operations above),
``_summaries`` (``read_summaries``: the uuid and summary numbers of every complete run, the
least an analysis reads).
"""

from .._json import jsonable
from ._files import LOCK_TIMEOUT_S, ArchiveError, check_readable, check_writable, repair
from ._layout import CHUNK, FORMAT_VERSION, H5MD_VERSION, METADATA_MARGIN, PARTIAL_PREFIX
from ._ops import (
    append_run,
    get_parameters,
    list_runs,
    merge_shard,
    read_analysis,
    read_run,
    read_runs,
    run_attrs,
    run_uuids,
    set_parameters,
    write_analysis,
    write_shard,
)
from ._summaries import RunSummary, read_summaries

__all__ = [
    "FORMAT_VERSION",
    "H5MD_VERSION",
    "CHUNK",
    "PARTIAL_PREFIX",
    "METADATA_MARGIN",
    "LOCK_TIMEOUT_S",
    "ArchiveError",
    "check_writable",
    "check_readable",
    "append_run",
    "read_run",
    "read_runs",
    "read_summaries",
    "RunSummary",
    "list_runs",
    "run_attrs",
    "run_uuids",
    "set_parameters",
    "get_parameters",
    "write_analysis",
    "read_analysis",
    "write_shard",
    "merge_shard",
    "repair",
    "jsonable",
]
