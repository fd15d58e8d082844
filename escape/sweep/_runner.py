"""The sweep runner: every point of a spec into one HDF5 archive, in this process or through an
executor (one shard file per point, merged by this process alone), with resume.

The archive and the simulator (hence Warp) are imported only when a sweep runs.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

from . import _batch
from ._spec import SPEC_FORMAT, Sweep, SweepPoint, load_spec, to_toml


def _archive():
    from .. import archive

    return archive


def _simulate(point: SweepPoint, device: str, progress: bool):
    from ..simulate import simulate

    return simulate(point.problem, events=point.events, particles=point.particles,
                    max_steps=point.max_steps, device=device, seed=point.seed, progress=progress)


def _run_point_shard(point: SweepPoint, attrs: dict, shard_path: str, device: str) -> str:
    """Worker side of an executor: simulate one point and write it to a shard file.

    A worker pinned to a device (the ``gpus`` executor of ``escape.executors``) runs the point
    there, whatever ``device`` says.
    """
    from ..executors import worker_device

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
    left : list of str
        Point ids not started because they would not have finished within ``time_limit``
        (``run_sweep``); a rerun with ``resume`` runs them.
    wall_s : float
    """

    archive: str
    ran: list = field(default_factory=list)
    skipped: list = field(default_factory=list)
    left: list = field(default_factory=list)
    wall_s: float = 0.0


class _Deadline:
    """Which points of an inline sweep can still finish within ``limit`` seconds of ``t0``.

    A point's wall time is predicted from its estimated particle-steps (``estimate_cost``) and
    the seconds per estimated particle-step of the last point run in its group (else of the
    last point run at all; the first point always runs). Along a scan the points grow more
    expensive and fill the device better, so the previous point's rate errs on the long side.
    """

    def __init__(self, sweep: Sweep, limit: float, t0: float, device: str):
        from ..simulate import resolve_device
        from ..timescales import DEFAULT_PARTICLES
        from ._cost import estimate_cost

        self.limit, self.t0 = float(limit), t0
        # points without a particle count run with the default of the device they run on
        kind = "cpu" if resolve_device(device) == "cpu" else "cuda"
        self.cost = estimate_cost(sweep, default_particles=DEFAULT_PARTICLES[kind])["points"]
        self.per_step: dict = {}
        self.last = None

    def fits(self, p: SweepPoint) -> bool:
        k = self.per_step.get(p.group, self.last)
        if k is None:
            return time.perf_counter() - self.t0 < self.limit
        return time.perf_counter() - self.t0 + k * self.cost[p.id] <= self.limit

    def ran(self, p: SweepPoint, wall_s: float) -> None:
        if self.cost[p.id] > 0:
            self.last = self.per_step[p.group] = wall_s / self.cost[p.id]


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
              progress: bool = True, executor=None, time_limit: float | None = None,
              batch: bool | None = None) -> SweepReport:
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
        the archive. Default: in this process (``batch``: many points per launch).
    time_limit : float, optional
        Seconds from the call: a point is started only if it is predicted to finish by then
        (``_Deadline``: from the rate of the points already run); the others are listed in
        the report's ``left``. Inline runs only (no ``executor``). A point that runs longer
        than predicted is not stopped.
    batch : bool, optional
        Inline runs: advance many points per launch (``escape.batch``; each point's escape
        times are bit-identical to its run alone, and each is archived as it finishes) instead
        of one point after the other. Default (``_batch.batch_default``): on CUDA, not on the
        CPU (where it is not faster); ``ESCAPE_BATCH=1`` or ``0`` decides for both. A
        ``time_limit`` runs one point after the other.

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
    if time_limit is not None:
        if executor is not None:
            raise ValueError("a time limit needs the inline executor (points one after the other)")
        if not time_limit > 0:
            raise ValueError(f"time limit must be > 0 seconds, got {time_limit!r}")
    deadline = _Deadline(sweep, time_limit, t0, device) if time_limit is not None else None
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
        inline = executor is None and time_limit is None
        if inline and batch is None:
            from ..simulate import resolve_device

            batch = _batch.batch_default(resolve_device(device))
        if inline and batch:
            _batch.run_points(sweep, todo, archive_path, device, stale, report, bar)
        elif executor is None:
            for p in todo:
                if deadline is not None and not deadline.fits(p):
                    report.left.append(p.id)
                    continue
                if bar is not None:
                    bar.set_postfix_str(p.id)
                result = _simulate(p, device, progress)
                ar.append_run(archive_path, result, run_id=p.id, extra_attrs=p.archive_attrs(sweep),
                              replace=p.id in stale)
                report.ran.append(p.id)
                if deadline is not None:
                    deadline.ran(p, result.wall_s)
                if bar is not None:
                    bar.update(1)
        else:
            from concurrent.futures import as_completed

            from ..executors import recover_shards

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
