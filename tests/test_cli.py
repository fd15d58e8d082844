"""``escape simulate`` from the command line: bad input and an end-to-end run into an archive."""

from __future__ import annotations

import importlib.util
import json
import math
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from escape import archive
from escape.cli import main
from escape.potential import Cubic
from escape.problem import Problem

GOOD = ["--D", "0.7", "--sign", "+", "--events", "10"]


def run_cli(argv: list[str]) -> int:
    """``main(argv)`` with argparse's ``SystemExit`` turned into the exit status."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


@pytest.mark.parametrize(
    "args, field",
    [
        (["--alpha", "-0.5", *GOOD], "alpha"),
        (["--D", "nan", "--sign", "+", "--events", "10"], "D"),
        (["--theta", "0.001", "--ratio", "1.5", "--current", "0.01", "--sign", "+", "--events", "10"],
         "ratio"),
        (["--x-exit", "0.0", *GOOD], "x_exit"),  # barrier top of the default cubic: +0.137
        (["--potential", "washboard", "--tilt", "1.0", *GOOD], "tilt"),
        (["--lam", "0", "--rate", "2", "--sign", "+", "--events", "10"], "lam"),
        (["--D", "0.7", "--events", "10"], "--sign"),
        (["--D", "0.7", "--theta", "0.1", "--ratio", "0.5", "--current", "0.1", "--sign", "+",
          "--events", "10"], "--theta"),
        (["--D", "0.7", "--sign", "0", "--events", "10"], "sign"),
        (["--D", "0.7", "--sign", "+", "--events", "0"], "--events"),
        (["--D", "0.7", "--sign", "+", "--events", "10", "--seed", "-1"], "--seed"),
        (["--D", "abc", "--sign", "+", "--events", "10"], "--D"),
        (["--dt", "0", *GOOD], "dt"),
    ],
)
def test_bad_input_exit_2_one_line_nothing_written(tmp_path, capsys, args, field):
    out = tmp_path / "out.h5"
    status = run_cli(["simulate", *args, "--out", str(out)])
    captured = capsys.readouterr()
    assert status == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("escape") and "error" in lines[0]
    # The field is named as a word (so "D" is not found inside "Dt" or "dU").
    assert re.search(rf"(?<![\w-]){re.escape(field)}(?![\w-])", lines[0]), lines[0]
    assert captured.out == ""
    assert not out.exists() and os.listdir(tmp_path) == []


@pytest.mark.parametrize("kind", ["missing directory", "not HDF5", "other format"])
def test_bad_archive_path_exit_2_before_simulating(tmp_path, capsys, kind):
    if kind == "missing directory":
        out = tmp_path / "no" / "out.h5"
    else:
        out = tmp_path / "out.h5"
        out.write_bytes(b"plain text\n")
        if kind == "other format":
            import h5py

            out.unlink()
            with h5py.File(out, "w") as f:
                f.attrs["format_version"] = archive.FORMAT_VERSION + 1
    before = out.read_bytes() if out.exists() else None
    status = run_cli(["simulate", *GOOD, "--out", str(out), "--json"])
    captured = capsys.readouterr()
    assert status == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and str(out) in lines[0], captured.err
    assert captured.out == ""  # no JSON: nothing ran
    assert (out.read_bytes() if out.exists() else None) == before


_HAVE_SIMULATE = importlib.util.find_spec("escape.simulate") is not None


@pytest.mark.skipif(not _HAVE_SIMULATE, reason="escape.simulate not available")
def test_end_to_end_json_and_archive(tmp_path):
    out = tmp_path / "run.h5"
    argv = ["simulate", "--potential", "cubic", "--a", "1", "--b", "1", "--alpha", "0.5", "--D", "0.7",
            "--sign", "+", "--events", "200", "--dt", "0.02", "--particles", "256", "--device", "cpu",
            "--seed", "3", "--json", "--out", str(out)]
    env = dict(os.environ)
    env.setdefault("WARP_CACHE_PATH", "/tmp/warpcache-archive")
    proc = subprocess.run([sys.executable, "-c", "import sys; from escape.cli import main; sys.exit(main())",
                           *argv], capture_output=True, text=True, timeout=600, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads(proc.stdout)  # stdout is exactly one JSON object
    for key in ("mean_time", "stderr", "events", "censored", "particle_steps", "wall_s", "device"):
        assert key in summary, key
    assert summary["device"] == "cpu" and summary["particles"] == 256 and summary["seed"] == 3
    assert summary["events"] >= 200 and 0 <= summary["censored"] <= 256
    # The reported T is the censored MLE: total simulated time / escapes, stderr T / sqrt(n).
    assert summary["mean_time"] == pytest.approx(summary["particle_steps"] * 0.02 / summary["events"],
                                                 rel=1e-12)
    assert summary["stderr"] == pytest.approx(summary["mean_time"] / math.sqrt(summary["events"]), rel=1e-12)
    assert summary["naive_mean"] < summary["mean_time"]  # completed times only: biased low
    assert summary["wall_s"] > 0

    rid = summary["archive"]["run"]
    assert summary["archive"]["file"] == str(out)
    assert archive.list_runs(out) == [rid]
    back = archive.read_run(out, rid)
    assert back.problem == Problem(potential=Cubic(1.0, 1.0), alpha=0.5, D=0.7, sign=1, dt=0.02)
    for key in ("mean_time", "stderr", "naive_mean", "events", "censored", "particle_steps", "wall_s",
                "device", "seed", "particles", "status"):
        assert getattr(back, key) == summary[key], key  # JSON floats are exact (repr round trip)
    assert back.escape_times.shape == (summary["events"],)
    assert np.all(back.escape_times > 0)
    # Times are whole steps: t / dt is an integer (to float64 rounding of t = k dt).
    k = back.escape_times / 0.02
    assert np.max(np.abs(k - np.round(k))) < 1e-6
    assert float(back.escape_times.mean()) == pytest.approx(summary["naive_mean"], rel=1e-12)
    assert float(back.escape_times.sum()) <= summary["particle_steps"] * 0.02


@pytest.fixture
def fake_simulate(monkeypatch):
    """Replace the Warp driver by one that returns a synthetic result and chats on stdout."""
    pytest.importorskip("escape.simulate")
    import escape.simulate as sim
    from escape.result import SimulationResult

    def fake(problem, *, events, particles, max_steps, device, seed, progress):
        print("Warp 1.x initialized (a message on stdout)")
        t = np.arange(1, events + 1) * problem.dt
        steps = int(round(t.sum() / problem.dt)) + 100
        T = steps * problem.dt / events
        return SimulationResult(problem=problem, escape_times=t, mean_time=T, stderr=T / math.sqrt(events),
                                naive_mean=float(t.mean()), events=events, censored=4, particle_steps=steps,
                                wall_s=0.5, device="cpu", seed=seed, particles=particles or 4)

    monkeypatch.setattr(sim, "simulate", fake)


def test_json_stdout_is_one_object_and_archive_matches(tmp_path, capsys, fake_simulate):
    out = tmp_path / "a.h5"
    assert run_cli(["simulate", *GOOD, "--json", "--out", str(out), "--seed", "9"]) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert "initialized" in captured.err  # the driver's chatter went to stderr
    back = archive.read_run(out, summary["archive"]["run"])
    assert back.seed == 9 and back.events == 10 and back.mean_time == summary["mean_time"]


def test_archive_os_error_is_one_line_exit_1(tmp_path, capsys, fake_simulate, monkeypatch):
    out = tmp_path / "a.h5"

    def full(path, result, **kw):
        raise archive.ArchiveError(f"{path}: cannot write run run-0000: [Errno 28] No space left on device")

    monkeypatch.setattr(archive, "append_run", full)
    assert run_cli(["simulate", *GOOD, "--json", "--out", str(out)]) == 1
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 2 and "initialized" in lines[0]
    assert "No space left" in lines[1] and str(out) in lines[1]
