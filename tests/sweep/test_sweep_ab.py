"""benchmarks/sweep_ab.py's thread sampler: it sees where a thread waits."""

from __future__ import annotations

import importlib.util
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _module():
    spec = importlib.util.spec_from_file_location("sweep_ab", ROOT / "benchmarks" / "sweep_ab.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_sampler_finds_a_thread_in_the_function_it_waits_in():
    done = threading.Event()

    def waits_here():
        done.wait(5.0)

    t = threading.Thread(target=waits_here, name="probe_0")
    t.start()
    sampler = _module()._Sampler(0.02)
    time.sleep(0.5)
    done.set()
    t.join()
    out = sampler.summary()
    assert out["samples"] >= 10
    probe = out["threads"]["probe"]  # the pool-style suffix _0 dropped
    frames = dict(probe["inner"])
    assert sum(frames.values()) >= out["samples"] - 2  # in every sample but the last ones
    # threading.Event.wait -> Condition.wait: the innermost frame is the stdlib's
    assert max(frames, key=frames.get).startswith("threading.py:")
