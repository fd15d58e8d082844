"""Crash safety of ``escape sweep``: SIGKILL at random moments, full disk, read-only paths, other
format versions. Everything goes through the command line in a subprocess.

The slow test kills the driver at least 20 times at seeded random moments (start-up, simulation,
archive writes, shard merges), resuming each time with ``--resume``: after every kill the archive
opens, the points finished before are bit-identical (escape times, run and summary attributes),
every finished point equals an uninterrupted reference run, and the last resume completes.
"""

from __future__ import annotations

import os
import random
import resource
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from helpers import CUBIC_DEFAULTS, ESCAPE_CMD, cubic_point, spec_toml

from escape import archive
from escape.sweep import parse_spec, run_sweep

CLI = ESCAPE_CMD


def spec_text(n: int, particles: int = 32, events: int = 300, big: int | None = None) -> str:
    """``n`` points on Cubic(a=1, b=1), DeltaU/theta from 1.5 to 2, both signs; every third
    point (from the third) with ``big`` particles (a few seconds on the CPU) if given.

    A point runs until every particle has run the start-up rule's minimum time (13,400 time
    units here), not only until its 300 escapes: with 32 particles that is 9.7e6 particle-steps,
    18,000 escapes and 94 kB of archive (0.4 s on the CPU); with 256 it was 8.9e7 (3.5 s)."""
    pts = [cubic_point(f"q{k:02d}", k, 1.5 + 0.5 * k / max(1, n - 1),
                       **({"particles": big} if big and k % 3 == 2 else {})) for k in range(n)]
    return spec_toml("crash", 99, {**CUBIC_DEFAULTS, "particles": particles, "events": events}, pts)


def snapshot(path) -> dict:
    """{run id: (escape_time bytes, run attrs, summary attrs)} of the complete runs."""
    out = {}
    with h5py.File(path, "r") as f:
        for rid in archive.list_runs(path):
            g = f["runs"][rid]
            attrs = {k: _plain(v) for k, v in g.attrs.items()}
            summ = {k: _plain(v) for k, v in g["summary"].attrs.items()}
            out[rid] = (g["escape_time"][()].tobytes(), attrs, summ)
    return out


def _plain(v):
    return (v.dtype.str, v.shape, v.tobytes()) if isinstance(v, np.ndarray) else v


def sweep_cmd(spec, out, *extra):
    return [*CLI, "sweep", str(spec), "--out", str(out), "--device", "cpu", "--no-progress", *extra]


def _children(pid: int) -> list[int]:
    # psutil is in the test extra: without it the orphan-worker check would pass vacuously
    import psutil

    try:
        return [c.pid for c in psutil.Process(pid).children(recursive=True)]
    except psutil.NoSuchProcess:
        return []


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is dead
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


# ------------------------------------------------------------------------------ SIGKILL
@pytest.mark.slow
def test_random_sigkills_then_resume(tmp_path):
    rng = random.Random(20240606)
    # 10 points of ~1 s and 20 of ~0.2 s on 2 cores (so that kills also land in writes).
    n_points = 30
    text = spec_text(n_points, particles=256, big=1536)
    spec = tmp_path / "crash.toml"
    spec.write_text(text)
    ref_path = tmp_path / "ref.h5"
    run_sweep(parse_spec(text), ref_path, device="cpu", progress=False)
    ref = {rid: v[0] for rid, v in snapshot(ref_path).items()}
    assert len(ref) == n_points

    out = tmp_path / "a.h5"
    kills, during_work, orphans_checked = 0, 0, 0
    seen: dict = {}
    log = []
    for it in range(200):
        if kills >= 24:
            break
        # Every third run through spawned workers (shards merged by the driver), the rest inline.
        extra = ["--executor", "processes", "--workers", "2"] if it % 3 == 2 else []
        proc = subprocess.Popen(sweep_cmd(spec, out, "--resume", *extra), stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE)
        delay = rng.uniform(0.2, 3.0)
        t0 = time.monotonic()
        kids: list = []
        while time.monotonic() - t0 < delay and proc.poll() is None:
            kids = _children(proc.pid) or kids
            time.sleep(0.01)
        if proc.poll() is None:
            kids = _children(proc.pid) or kids
            proc.send_signal(signal.SIGKILL)
            proc.wait(timeout=30)
        if proc.returncode == -signal.SIGKILL:
            kills += 1
            before = len(seen)
        else:  # finished on its own (possibly in the instant before the kill)
            _, err = proc.communicate()
            assert proc.returncode == 0, err.decode()[-2000:]
            before = None
        # Spawned workers leave when their driver is gone.
        for pid in kids:
            deadline = time.monotonic() + 15
            while _alive(pid) and time.monotonic() < deadline:
                time.sleep(0.05)
            assert not _alive(pid), f"worker {pid} outlived its killed driver"
            orphans_checked += 1
        if out.exists() and out.stat().st_size > 0:
            now = snapshot(out)  # the archive opens after every kill
            for rid, v in seen.items():
                assert now[rid] == v, f"kill {kills}: finished point {rid} changed"
            for rid, v in now.items():
                assert v[0] == ref[rid], f"point {rid} differs from the uninterrupted run"
            assert archive.get_parameters(out)["sweep_digest"] == parse_spec(text).digest()
            seen = now
        if before is not None and len(seen) < n_points:
            during_work += 1
        log.append((round(delay, 2), "kill" if before is not None else "done", len(seen), extra != []))
    assert kills >= 20, log
    assert during_work >= 10, log  # most kills hit a sweep with work left
    r = subprocess.run(sweep_cmd(spec, out, "--resume"), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    final = snapshot(out)
    assert sorted(final) == sorted(ref)
    for rid, v in seen.items():
        assert final[rid] == v
    for rid, v in final.items():
        assert v[0] == ref[rid]
    print(f"\n{kills} kills ({during_work} with work left, {orphans_checked} workers checked gone); "
          f"log (delay, outcome, points done, spawned workers): {log}")


# ------------------------------------------------------------------------------ full disk
def _limit_fsize(limit: int):
    def pre():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # EFBIG from write(2), not a signal
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, resource.RLIM_INFINITY))
    return pre


def _one_line_error(r, path) -> str:
    """The error of a failed CLI run: one line naming ``path`` (Warp's own start-up warnings on a
    machine without a CUDA driver, "Warp CUDA warning: ...", are not the program's output)."""
    err = "\n".join(line for line in r.stderr.strip().splitlines() if not line.startswith("Warp "))
    assert r.returncode not in (0, None), r
    assert err.count("\n") == 0, err
    assert err.startswith("escape: error:") and str(path) in err, err
    assert "Traceback" not in err
    return err


@pytest.mark.slow  # 4.6 s
def test_full_disk_from_the_start_is_one_line_and_writes_nothing(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(spec_text(2))
    out = tmp_path / "a.h5"
    r = subprocess.run(sweep_cmd(spec, out), capture_output=True, text=True, timeout=120,
                       preexec_fn=_limit_fsize(32 * 1024))  # a point's runs take ~94 kB
    err = _one_line_error(r, out)
    assert r.returncode == 1 and "file-size limit" in err and "nothing written" in err
    assert not out.exists() or out.stat().st_size == 0
    assert sorted(os.listdir(tmp_path)) == ["s.toml"] or sorted(os.listdir(tmp_path)) == ["a.h5", "s.toml"]


_FILL_AFTER_FIRST = textwrap.dedent("""
    import os, resource, signal, sys
    from escape import archive
    orig = archive.append_run
    def append_then_fill(path, *a, **kw):
        rid = orig(path, *a, **kw)
        # The disk fills up after the first point: no file may grow by more than 20 kB (a
        # point's runs take ~94 kB).
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        size = os.path.getsize(path)
        resource.setrlimit(resource.RLIMIT_FSIZE, (size + 20_000, resource.RLIM_INFINITY))
        return rid
    archive.append_run = append_then_fill
    from escape.cli import main
    code = main(sys.argv[1:])
    sys.stdout.flush(); sys.stderr.flush()
    os._exit(code)
""")


@pytest.mark.slow  # 21 s: a sweep on a small file system, resumed
def test_disk_full_mid_sweep_keeps_finished_points_and_resumes(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(spec_text(3))
    out = tmp_path / "a.h5"
    args = ["sweep", str(spec), "--out", str(out), "--device", "cpu", "--no-progress"]
    r = subprocess.run([sys.executable, "-c", _FILL_AFTER_FIRST, *args], capture_output=True, text=True,
                       timeout=120)
    err = _one_line_error(r, out)
    assert r.returncode == 1 and ("file-size limit" in err or "No space" in err or "too large" in err), err
    first = snapshot(out)
    assert sorted(first) == ["q00"]
    ref = tmp_path / "ref.h5"
    run_sweep(parse_spec(spec.read_text()), ref, device="cpu", progress=False)
    assert first["q00"][0] == snapshot(ref)["q00"][0]
    r = subprocess.run(sweep_cmd(spec, out, "--resume"), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "2 point(s) run, 1 already complete" in r.stdout
    final = snapshot(out)
    assert final["q00"] == first["q00"]  # the same group, untouched
    assert {k: v[0] for k, v in final.items()} == {k: v[0] for k, v in snapshot(ref).items()}


# ------------------------------------------------------------------------------ read-only, other version
def _make_read_only(path: Path) -> bool:
    """chmod a-w (or, as root, who ignores modes: chattr +i); False if neither is possible."""
    if os.geteuid() != 0:
        path.chmod(path.stat().st_mode & ~0o222)
        return True
    return subprocess.run(["chattr", "+i", str(path)], capture_output=True).returncode == 0


def _undo_read_only(path: Path) -> None:
    if os.geteuid() == 0:
        subprocess.run(["chattr", "-i", str(path)], capture_output=True)
    else:
        path.chmod(path.stat().st_mode | 0o200)


@pytest.fixture
def finished(tmp_path):
    """A spec and an archive holding its first point only (the rest to be resumed)."""
    text = spec_text(2)
    spec = tmp_path / "s.toml"
    spec.write_text(text)
    out = tmp_path / "a.h5"
    sw = parse_spec(text, source=str(spec))
    run_sweep(sw, out, device="cpu", progress=False)
    with h5py.File(out, "a") as f:  # as if killed before the second point was archived
        del f["runs/q01"]
    return spec, out


def test_read_only_archive_is_one_line_and_untouched(finished):
    spec, out = finished
    raw = out.read_bytes()
    if not _make_read_only(out):
        pytest.skip("cannot make a file read-only here")
    try:
        r = subprocess.run(sweep_cmd(spec, out, "--resume"), capture_output=True, text=True, timeout=120)
    finally:
        _undo_read_only(out)
    err = _one_line_error(r, out)
    assert r.returncode == 2 and "read-only" in err
    assert out.read_bytes() == raw


def test_read_only_directory_is_one_line(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(spec_text(1))
    d = tmp_path / "ro"
    d.mkdir()
    if not _make_read_only(d):
        pytest.skip("cannot make a directory read-only here")
    try:
        r = subprocess.run(sweep_cmd(spec, d / "a.h5"), capture_output=True, text=True, timeout=120)
        assert os.listdir(d) == []
    finally:
        _undo_read_only(d)
    err = _one_line_error(r, d / "a.h5")
    assert r.returncode == 2 and "not writable" in err


def test_archive_of_another_format_version_is_one_line_and_untouched(finished):
    spec, out = finished
    with h5py.File(out, "a") as f:
        f.attrs["format_version"] = np.int64(archive.FORMAT_VERSION + 1)
    raw = out.read_bytes()
    r = subprocess.run(sweep_cmd(spec, out, "--resume"), capture_output=True, text=True, timeout=120)
    err = _one_line_error(r, out)
    assert r.returncode == 2 and f"format version {archive.FORMAT_VERSION + 1}" in err
    assert out.read_bytes() == raw


# ------------------------------------------------------------------------------ Ctrl-C
# ``escape simulate`` with a marker file touched after every launch, so that SIGINT lands in a
# run that has recorded escapes (and the test waits for that, not for a guessed delay).
# The child takes Python's default SIGINT handler first: a pytest that a non-interactive shell
# started in the background ignores SIGINT, and an ignored signal is inherited across exec.
_MARK_LAUNCHES = textwrap.dedent("""
    import importlib, os, signal, sys
    signal.signal(signal.SIGINT, signal.default_int_handler)
    sim = importlib.import_module("escape.simulate")
    step = sim.EscapeSimulation.step
    def marked(self, *a, **kw):
        out = step(self, *a, **kw)
        open(os.environ["ESCAPE_TEST_MARK"], "a").close()
        return out
    sim.EscapeSimulation.step = marked
    from escape.cli import main
    sys.exit(main(sys.argv[1:]))
""")


@pytest.mark.slow  # 7 s: a subprocess run to interrupt
def test_ctrl_c_keeps_the_run_of_escape_simulate(tmp_path):
    """SIGINT during ``escape simulate --out``: exit 130, one line saying what was kept, and the
    archive holds the run (status interrupted) whose escapes and censored time give T. Its escape
    times are bit for bit those of the same seed and particles stopped by a budget at the same
    particle-steps (nothing lost, nothing invented)."""
    from escape.problem import Problem
    from escape.simulate import simulate

    out, mark = tmp_path / "o.h5", tmp_path / "mark"
    # 10^8 escapes at T ~ 530: ~2300 s (the estimate line is printed); stopped after a launch
    args = ["simulate", "--theta", "0.0006", "--ratio", "0.3", "--current", "0.015", "--sign", "+",
            "--events", "100000000", "--particles", "64", "--device", "cpu", "--seed", "3", "--out", str(out)]
    proc = subprocess.Popen([sys.executable, "-c", _MARK_LAUNCHES, *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "ESCAPE_TEST_MARK": str(mark)})
    t0 = time.monotonic()
    while not mark.exists() and proc.poll() is None and time.monotonic() - t0 < 120:
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr[-2000:]
    err = [ln for ln in stderr.replace("\r", "\n").splitlines()
           if ln.strip() and not ln.startswith(("Warp ", "escapes:"))]
    assert err[0].startswith("escape: estimated wall time ~") and len(err) == 2, err
    assert err[1].startswith(f"escape: interrupted: the run so far is kept in {out} as run-0000 "
                             "(status interrupted)"), err
    r = archive.read_run(out, "run-0000")
    assert r.status == "interrupted" and r.events > 0 and r.censored == 64
    assert f"{r.events} escapes" in err[1] and f"T = {r.mean_time:.6g}" in err[1]
    # T = total simulated time / escapes, the censoring-aware estimate; the completed times fit in it
    assert r.mean_time == pytest.approx(r.particle_steps * r.problem.dt / r.events, rel=1e-12)
    assert r.escape_times.sum() < r.particle_steps * r.problem.dt
    assert r.particle_steps % 64 == 0  # whole launches only: every particle ran the same steps
    problem = Problem.from_groups(0.0006, 0.3, 0.015, sign=1)
    ref = simulate(problem, events=10**8, particles=64, device="cpu", seed=3, progress=False,
                   max_steps=r.particle_steps)
    assert ref.status == "budget" and ref.particle_steps == r.particle_steps
    assert np.array_equal(ref.escape_times, r.escape_times)
    assert "T = " in stdout and "written to" in stdout
