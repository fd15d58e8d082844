"""Helpers several test modules share."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

#: ``escape`` as a subprocess, whatever console scripts the environment has.
ESCAPE_CMD = [sys.executable, "-c", "import sys; from escape.cli import main; sys.exit(main())"]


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
