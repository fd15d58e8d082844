"""Helpers several test modules share."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

#: ``escape`` as a subprocess, whatever console scripts the environment has.
ESCAPE_CMD = [sys.executable, "-c", "import sys; from escape.cli import main; sys.exit(main())"]

#: The small barrier of the sweep tests: Cubic(a=1, b=1) (x_min = -1, x_max = 1, DeltaU = 4/3),
#: alpha 0.5, half of theta from the pulses (ratio 0.5) at a mean current of 0.5.
CUBIC_DU = 4.0 / 3.0
CUBIC_DEFAULTS = {"potential": {"name": "cubic", "a": 1.0, "b": 1.0}, "alpha": 0.5, "ratio": 0.5,
                  "current": 0.5}


def spec_toml(name: str, seed: int, defaults: dict, points: list[dict]) -> str:
    """A sweep spec's TOML text, written by the package's own writer (``escape.sweep`` ``to_toml``)."""
    from escape.sweep._spec import to_toml

    return to_toml({"format": 1, "sweep": {"name": name, "seed": seed}, "defaults": defaults,
                    "points": points})


def cubic_point(pid: str, k: int, exponent: float, **extra) -> dict:
    """Point ``pid`` on the sweep tests' cubic at ``DeltaU/theta = exponent``; sign ``+`` for even
    ``k``, ``-`` for odd."""
    return {"id": pid, "sign": "+-"[k % 2], "theta": CUBIC_DU / exponent, **extra}


def launch_and_drain(sim, launches):
    """Step the ``EscapeSimulation`` ``sim`` by each launch length of ``launches``, draining its
    escapes after each; returns every ``(particle id, steps)`` escape of the launches, concatenated
    in the order drained."""
    import numpy as np

    pids, steps = [], []
    for n in launches:
        sim.step(n)
        p, s = sim.drain()
        pids.append(p)
        steps.append(s)
    return np.concatenate(pids), np.concatenate(steps)


def kill_once_a_run_is_archived(cmd: list, out, *, wait_s: float) -> subprocess.Popen:
    """Start ``cmd`` (a sweep writing archive ``out``), SIGKILL it as soon as ``out`` lists a
    complete run, and return the finished process (``returncode == -SIGKILL``). Fails the test
    if the sweep ends by itself first (its points are too small to be killed among)."""
    from escape import archive

    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    t0 = time.time()
    try:
        while time.time() - t0 < wait_s and proc.poll() is None:
            try:
                if out.exists() and archive.list_runs(out):
                    break
            except (OSError, ValueError):  # the file is being created or written
                pass
            time.sleep(0.02)
        assert proc.poll() is None, "the sweep finished before it could be killed: make points larger"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc
