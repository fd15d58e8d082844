"""The summaries of an archive's complete runs, read fast (what the analysis of a sweep needs).

``read_summaries(path)`` opens the file once and reads, per complete run, only its ``uuid`` and
the seven numbers of its ``summary`` group that a fit uses: no escape time, no problem JSON and
none of the ~45 other run attributes (``read_runs(times=False)`` reads every one of them, and
HDF5 attribute reads, ~0.1 ms each, are what an analysis of a paper-size archive of hundreds of
runs spends its time on). The values are those ``read_runs`` gives (the same attributes, the
same conversions).
"""

from __future__ import annotations

from dataclasses import make_dataclass

from ._codec import _py
from ._files import _open
from ._layout import FORMAT_VERSION, PARTIAL_PREFIX, SUMMARY_NUMBERS, _check_format

__all__ = ["RunSummary", "read_summaries"]


#: One complete run's ``uuid`` and summary numbers (``SUMMARY_NUMBERS``: ``mean_time``, ``stderr``,
#: ``naive_mean`` in model time units, ``events``, ``censored``, ``particle_steps``, ``wall_s``), as
#: ``SimulationResult``'s fields of those names.
RunSummary = make_dataclass("RunSummary", [("uuid", str), *SUMMARY_NUMBERS.items()], frozen=True)
RunSummary.__module__ = __name__
RunSummary.__doc__ = "One complete run's ``uuid`` and summary numbers (``SUMMARY_NUMBERS``)."


def read_summaries(path) -> dict[str, RunSummary]:
    """``{run id: RunSummary}`` of every complete run of ``path``, sorted by id, in one opening.

    Complete: as ``list_runs`` (status ``complete``, this format version, both the
    ``escape_time`` dataset and the ``summary`` group present; ``.partial-*`` groups skipped).
    """
    out: dict[str, RunSummary] = {}
    with _open(path, "r") as f:
        _check_format(f, path)
        runs = f.get("runs")
        if runs is None:
            return out
        for name in sorted(runs):
            if name.startswith(PARTIAL_PREFIX):
                continue
            g = runs[name]
            a = g.attrs
            if (_py(a.get("status", "")) != "complete" or "escape_time" not in g or "summary" not in g
                    or _py(a.get("format_version", -1)) != FORMAT_VERSION):
                continue
            s = g["summary"].attrs
            out[name] = RunSummary(uuid=str(_py(a.get("uuid", ""))),
                                   **{k: t(_py(s[k])) for k, t in SUMMARY_NUMBERS.items()})
    return out
