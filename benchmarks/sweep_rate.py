"""A sweep's wall time against its kernel-time bound, broken down per point.

    python benchmarks/sweep_rate.py SPEC --device cuda --out F.json
        [--only GROUPS] [--archive A.h5] [--point-rates ID,...] [--skip-analysis]

Phases, all in this one call on one device:

1. the standard benchmark (``benchmarks/throughput.py``'s Fig. 2 point, count float32, 2^23
   particles x 2000 steps on CUDA, 2^14 x 400 on the CPU, median of 5 launches): its
   particle-steps/s is the rate the kernel-time bound divides by;
2. ``escape.sweep.run_sweep`` of the spec (inline executor, as ``escape sweep`` runs it: the
   batch engine, or with ``--no-batch`` one point after the other), timed whole (``wall_s``)
   and per point: ``startup_s`` (``EscapeSimulation`` construction: step parameters, module
   load, allocation, the init kernel), ``launch_s`` (``step()``: the kernel launches and the
   event-count read that waits for them), ``drain_s`` (``drain()``: the escape times copied to
   the host), ``archive_s`` (``archive.append_run``), ``other_s`` (the rest of the point: the
   stopping rule, the result, progress); batched, a point's start-up, launch and drain times
   are its share of its batch's (by its particle-steps in each launch), and ``point_s`` its
   result's wall time; ``kernel_bound_s`` of a point is its particle-steps over the standard
   rate;
3. ``escape analyze ARCHIVE`` and ``escape figures ARCHIVE --out DIR`` as a user runs them
   (subprocesses on this machine's CPU): ``analyze_s``, ``figures_s``;
4. with ``--point-rates``: the particle-steps/s of the named points at the spec's own particle
   count against 2^23 (CUDA) particles (``benchmarks/point_rate.py``'s measurement).

JSON keys: ``spec``, ``device_name``, ``engine`` (``batch`` or ``one-point``), ``points``,
``particle_steps``, ``wall_s``, ``kernel_bound_s``, ``standard_rate``, ``wall_over_bound``,
``analyze_s``, ``figures_s``, ``breakdown`` (the per-point sums), ``per_point`` (one row per point),
``point_rates``, ``rounds`` (each launch round of the batch engine: ``escape.batch.ROUNDS``) and
``rounds_summary`` (per kernel variant: rounds, seconds, particle-steps, fraction of the standard
rate), ``rounds_timeline`` (the wall time in rounds, before the first, between and after the
last), and ``interrupted`` (true where a SIGINT or SIGTERM, e.g. ``timeout``, ended the
sweep: the report then holds the points finished so far and no analysis).
A failed phase (an ``escape`` command's exit status) is reported with its status and stderr
tail, and the script exits 1 after writing what it has.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


class _Timers:
    """Per-point time accumulators, filled by wrappers around the simulator and the archive."""

    def __init__(self):
        self.rows: dict[str, dict] = {}
        self.current: str | None = None

    def add(self, key: str, dt: float) -> None:
        if self.current is not None:
            row = self.rows[self.current]
            row[key] = row.get(key, 0.0) + dt


def _wrap(owner, name: str, timers: _Timers, key: str):
    orig = getattr(owner, name)

    def timed(*args, **kw):
        t0 = time.perf_counter()
        try:
            return orig(*args, **kw)
        finally:
            timers.add(key, time.perf_counter() - t0)

    setattr(owner, name, timed)
    return orig


def standard_rate(device: str) -> dict:
    """The standard benchmark's count float32 rate on ``device`` (``throughput.bench_warp``)."""
    from _common import CPU_SHAPE, CUDA_SHAPE
    from throughput import bench_warp, fig2_problem

    n, steps = CUDA_SHAPE if device != "cpu" else CPU_SHAPE
    r = bench_warp(fig2_problem("count", "float32"), device, n, steps, 5)
    return {"particles": n, "steps_per_launch": steps, "particle_steps_per_s": r["steps_per_s"],
            "min": r["steps_per_s_min"], "max": r["steps_per_s_max"]}


def timed_sweep(spec_path: str, archive: str, device: str, only: str | None,
                batch: bool = True) -> tuple[dict, float, bool, list, float]:
    """Run the sweep with per-point timers; ``(rows by point id, wall seconds of run_sweep,
    interrupted, the batch engine's launch rounds, the sweep's start)`` (``escape.batch.ROUNDS``,
    ``time.perf_counter()``). A SIGINT or
    SIGTERM (``timeout``) ends the sweep early: the rows are then those of the points finished so
    far and ``interrupted`` is true.

    ``batch``: through the batch engine (``escape.batch``, the inline default), whose per-point
    rows are each point's share of its batch's start-up, launches and event reads
    (``escape.sweep._batch.PROFILE``); else one point after the other (``--no-batch``)."""
    from escape import archive as ar
    from escape import simulate as sim_mod
    from escape.sweep import _batch, _runner, load_spec

    sweep = load_spec(spec_path)
    if only:
        from escape.cli.sweep import _only

        sweep = _only(sweep, only)
    timers = _Timers()
    orig_simulate = _runner._simulate

    def point(p, dev, progress):
        timers.current = p.id
        timers.rows[p.id] = {"group": p.group}
        t0 = time.perf_counter()
        try:
            res = orig_simulate(p, dev, progress)
        finally:
            timers.rows[p.id]["point_s"] = time.perf_counter() - t0
        r = timers.rows[p.id]
        r.update(particles=res.particles, particle_steps=int(res.particle_steps), escapes=int(res.events),
                 sim_wall_s=res.wall_s)
        return res

    es = sim_mod.EscapeSimulation
    saved = [(es, "__init__", _wrap(es, "__init__", timers, "startup_s")),
             (es, "step", _wrap(es, "step", timers, "launch_s")),
             (es, "drain", _wrap(es, "drain", timers, "drain_s")),
             (ar, "append_run", _wrap(ar, "append_run", timers, "archive_s"))]
    _runner._simulate = point
    profile: dict = {}
    _batch.PROFILE = profile
    from escape import batch as batch_mod

    rounds: list = []
    batch_mod.ROUNDS = rounds
    interrupted = False
    t0 = time.perf_counter()
    try:
        _runner.run_sweep(sweep, archive, device=device, progress=False, batch=batch)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        wall = time.perf_counter() - t0
        _runner._simulate = orig_simulate
        _batch.PROFILE = None
        batch_mod.ROUNDS = None
        for owner, name, orig in saved:
            setattr(owner, name, orig)
    timers.rows.update(profile)
    for r in timers.rows.values():
        parts = sum(r.get(k, 0.0) for k in ("startup_s", "launch_s", "drain_s"))
        r["other_s"] = max(0.0, r.get("point_s", 0.0) - parts)
    if interrupted:  # rows of points that had started but not finished carry no counts
        timers.rows = {k: r for k, r in timers.rows.items() if "particle_steps" in r}
    return timers.rows, wall, interrupted, rounds, t0


def _rounds_timeline(rounds: list, t_start: float, wall: float) -> dict:
    """Where the sweep's wall time went between launch rounds: ``rounds_s`` (the rounds
    themselves: launches and event reads), ``rounds_gpu_s`` (their launches' GPU time, CUDA
    events; None on the CPU), ``before_s`` (from the sweep's start to the first
    round: specs, plans, the first batch's set-up), ``between_s`` (between rounds: the stopping
    rule's step-count reads, admissions, batch set-ups) and ``after_s`` (from the last round to
    the sweep's end: the last results built and archive writes waited for)."""
    if not rounds:
        return {"rounds_s": 0.0, "rounds_gpu_s": None, "before_s": wall, "between_s": 0.0, "after_s": 0.0}
    rs = sorted(rounds, key=lambda r: r["t0"])
    inside = sum(r["wall_s"] for r in rs)
    gpu = [r.get("gpu_s") for r in rs]
    first, last_end = rs[0]["t0"], rs[-1]["t0"] + rs[-1]["wall_s"]
    return {"rounds_s": inside, "rounds_gpu_s": sum(gpu) if None not in gpu else None,
            "before_s": first - t_start, "between_s": (last_end - first) - inside,
            "after_s": t_start + wall - last_end}


def _rounds_summary(rounds: list, rate: float) -> dict:
    """Per kernel variant: launch rounds, their wall seconds, particle-steps and the fraction of
    the standard rate they reached (a round lasts as long as its longest run's threads)."""
    out: dict = {}
    for r in rounds:
        key = ",".join(str(x) for x in r["variant"])
        v = out.setdefault(key, {"rounds": 0, "wall_s": 0.0, "gpu_s": 0.0, "particle_steps": 0})
        v["rounds"] += 1
        v["wall_s"] += r["wall_s"]
        v["gpu_s"] = None if v["gpu_s"] is None or r.get("gpu_s") is None else v["gpu_s"] + r["gpu_s"]
        v["particle_steps"] += r["particle_steps"]
    for v in out.values():
        v["of_standard_rate"] = v["particle_steps"] / v["wall_s"] / rate if v["wall_s"] > 0 else None
        v["gpu_of_standard_rate"] = v["particle_steps"] / v["gpu_s"] / rate if v["gpu_s"] else None
    return out


def _terminate(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def _escape_cli(args: list[str]) -> tuple[float, int, str]:
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "escape", *args], capture_output=True, text=True)
    return time.perf_counter() - t0, proc.returncode, proc.stderr[-2000:]


def point_rates(spec_path: str, ids: str, device: str, spec_particles: dict) -> dict:
    """Particle-steps/s of each point at the spec's own particle count and at 2^23 (CUDA)."""
    import point_rate

    out = {}
    big = 1 << 23 if device != "cpu" else 1 << 16
    for n_label, n in (("spec", None), ("large", big)):
        for pid in ids.split(","):
            n_use = n if n is not None else spec_particles.get(pid)
            if not n_use:
                continue
            with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as f:
                tmp = f.name
            try:
                rc = point_rate.main([spec_path, pid, "--device", device, "--particles", str(n_use),
                                      "--launches", "3", "--out", tmp])
                if rc == 0:
                    row = json.loads(Path(tmp).read_text())["points"][pid]
                    out.setdefault(pid, {})[f"{n_label}_particles"] = n_use
                    out[pid][f"{n_label}_rate"] = row["particle_steps_per_s"]
                    out[pid]["events_per_step"] = row["events_per_step"]
                    out[pid]["kernel_ptrs"] = row["kernel_ptrs"]
            finally:
                os.unlink(tmp)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("spec")
    ap.add_argument("--device", default="cuda")
    ap.add_argument("--out", required=True, help="write the JSON report here")
    ap.add_argument("--only", default=None, help="comma-separated groups (as escape sweep --only)")
    ap.add_argument("--archive", default=None, help="archive path (default: a temporary file, removed)")
    ap.add_argument("--point-rates", default=None, help="comma-separated point ids for phase 4")
    ap.add_argument("--skip-analysis", action="store_true", help="no analyze/figures phase")
    ap.add_argument("--no-batch", action="store_true",
                    help="time the one-point-at-a-time path (escape sweep --no-batch), not the batch engine")
    a = ap.parse_args(argv)

    import warp as wp

    from escape.simulate import resolve_device

    wp.config.quiet = True
    device = resolve_device(a.device)
    tmpdir = tempfile.mkdtemp(prefix="sweep_rate_")
    archive = a.archive or os.path.join(tmpdir, "sweep.h5")
    if os.path.exists(archive):
        print(f"sweep_rate: {archive} exists; give a new --archive", file=sys.stderr)
        return 2
    given = argv if argv is not None else sys.argv[1:]
    report: dict = {"spec": a.spec, "device": device, "only": a.only,
                    "device_name": wp.get_device(device).name if device != "cpu" else "cpu",
                    "command": " ".join(["benchmarks/sweep_rate.py", *given])}
    failed = False
    try:
        report["standard"] = std = standard_rate(device)
        report["engine"] = "one-point" if a.no_batch else "batch"
        signal.signal(signal.SIGTERM, _terminate)
        rows, wall, interrupted, rounds, t_start = timed_sweep(a.spec, archive, device, a.only,
                                                               batch=not a.no_batch)
        report["rounds"] = rounds
        report["rounds_summary"] = _rounds_summary(rounds, std["particle_steps_per_s"])
        report["rounds_timeline"] = tl = _rounds_timeline(rounds, t_start, wall)
        print("timeline: " + ", ".join(f"{k} {v:.1f}" for k, v in tl.items() if v is not None), flush=True)
        if interrupted:
            failed = True
            report["interrupted"] = True
            print(f"sweep interrupted after {wall:.1f} s: {len(rows)} points finished", flush=True)
        steps = sum(r.get("particle_steps", 0) for r in rows.values())
        rate = std["particle_steps_per_s"]
        for r in rows.values():
            r["kernel_bound_s"] = r.get("particle_steps", 0) / rate
        keys = ("startup_s", "launch_s", "drain_s", "archive_s", "other_s", "kernel_bound_s")
        report.update(points=len(rows), particle_steps=steps, wall_s=wall, standard_rate=rate,
                      kernel_bound_s=steps / rate, wall_over_bound=wall / (steps / rate) if steps else None,
                      breakdown={k: sum(r.get(k, 0.0) for r in rows.values()) for k in keys},
                      per_point=rows)
        bound = steps / rate
        print(f"{len(rows)} points, {steps:.3e} particle-steps: wall {wall:.1f} s, kernel bound "
              f"{bound:.1f} s at {rate:.3e} particle-steps/s ({wall / bound:.1f}x)", flush=True)
        print("breakdown: " + ", ".join(f"{k} {v:.1f}" for k, v in report["breakdown"].items()), flush=True)
        if not a.skip_analysis and not interrupted:
            t, rc, err = _escape_cli(["analyze", archive])
            report["analyze_s"] = t
            report["analyze_rc"] = rc
            t2, rc2, err2 = _escape_cli(["figures", archive, "--out", os.path.join(tmpdir, "figures")])
            report["figures_s"] = t2
            report["figures_rc"] = rc2
            if rc or rc2:
                failed = True
                report["analysis_stderr"] = (err + err2)[-2000:]
            print(f"analyze {t:.1f} s (exit {rc}), figures {t2:.1f} s (exit {rc2})", flush=True)
        if a.point_rates and not interrupted:
            report["point_rates"] = point_rates(a.spec, a.point_rates, device,
                                                {k: r["particles"] for k, r in rows.items()})
    finally:
        Path(a.out).write_text(json.dumps(report, indent=1))
        if a.archive is None:
            import shutil

            shutil.rmtree(tmpdir, ignore_errors=True)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
