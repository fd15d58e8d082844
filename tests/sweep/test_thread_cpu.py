"""benchmarks/thread_cpu.py: it charges kernel time to the thread that spends it, and names the
system call a thread waits in."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

CHILD = """
import os, threading, time
def reads():  # kernel time: 4 MiB reads of /dev/zero, the GIL released in each
    fd = os.open("/dev/zero", os.O_RDONLY)
    t = time.time()
    while time.time() - t < 1.2:
        os.read(fd, 1 << 22)
th = threading.Thread(target=reads)
th.start()
time.sleep(1.5)  # the main thread waits in a sleep system call
th.join()
"""


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_kernel_time_is_charged_to_the_reading_thread(tmp_path):
    spec = importlib.util.spec_from_file_location("thread_cpu", ROOT / "benchmarks" / "thread_cpu.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path / "t.json"
    assert mod.main(["--out", str(out), "--interval", "0.05", "--", sys.executable, "-c", CHILD]) == 0
    rep = json.loads(out.read_text())
    assert rep["exit_status"] == 0 and 1.4 < rep["wall_s"] < 10
    main, *others = sorted(rep["threads"], key=lambda r: int(r["tid"]))
    reader = max(others, key=lambda r: r.get("sys_s", 0.0))
    # copying 4 MiB pages of zeros is kernel work: most of the reader's second is system time
    assert reader["sys_s"] >= 0.3 and reader["sys_s"] >= reader["user_s"]
    assert rep["threads"][0]["tid"] == reader["tid"]  # sorted by system seconds
    assert main.get("sys_s", 0.0) < 0.2
    calls = main["calls"]
    assert max(calls, key=calls.get) in ("clock_nanosleep", "nanosleep", "select"), calls
    assert sum(reader["calls"].values()) >= 10
