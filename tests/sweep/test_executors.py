"""Executors of sweeps: the same first-passage times in-process, in spawned processes and on Dask.

The "gpus" executor cannot run here (no GPU): its device assignment is tested with fake device
lists, its spawn-and-pin path with fake device names, and the run itself through the
"processes" kind, which shares the spawned pool and the worker side.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import h5py
import numpy as np
import pytest
from helpers import CUBIC_DEFAULTS, cubic_point, spec_toml

from escape import archive, executors
from escape.executors import gpu_devices, make_executor, pinned_pool, worker_device
from escape.sweep import parse_spec, run_sweep

CLI = [sys.executable, "-c", "import sys; from escape.cli import main; sys.exit(main())"]

#: Cubic(a=1, b=1): x_min = -1, x_max = 1, DeltaU = 4/3; DeltaU/theta = 1.5 and 2. 32 particles:
#: a point runs until each has run the start-up rule's minimum time (~13,400 time units), not
#: only to its 300 escapes, so its cost is proportional to the particles (0.4 s; 3.5 s at 256).
SPEC = spec_toml("exec", 7, {**CUBIC_DEFAULTS, "particles": 32, "events": 300},
                 [cubic_point("p0", 0, 1.5), cubic_point("p1", 1, 2.0), cubic_point("p2", 2, 2.0)])


def _runs(path) -> dict:
    """{id: (escape_time bytes, dtype, shape, problem attrs, seed)} of every run."""
    out = {}
    with h5py.File(path, "r") as f:
        for rid, g in f["runs"].items():
            t = g["escape_time"][()]
            prob = {k: g.attrs[k] for k in g.attrs if k.startswith("problem") or k in
                    ("scheme", "dt", "seed", "particles", "precision", "x_exit")}
            out[rid] = (t.tobytes(), t.dtype, t.shape, prob, archive.read_run(path, rid).problem)
    return out


def _assert_same(a: dict, b: dict) -> None:
    assert sorted(a) == sorted(b) == ["p0", "p1", "p2"]
    for rid in a:
        ta, tb = a[rid], b[rid]
        assert ta[1] == tb[1] == np.float64 and ta[2] == tb[2] and ta[2][0] >= 300, rid
        assert ta[0] == tb[0], f"{rid}: escape times differ"  # bit-identical
        assert sorted(ta[3]) == sorted(tb[3]) and len(ta[3]) >= 6
        for k in ta[3]:
            assert np.array_equal(np.asarray(ta[3][k]), np.asarray(tb[3][k])), (rid, k)
        assert ta[4] == tb[4]


# ------------------------------------------------------------------------------ device assignment
def test_gpu_devices_from_fake_device_counts():
    assert gpu_devices(None, available=4) == ["cuda:0", "cuda:1", "cuda:2", "cuda:3"]
    assert gpu_devices(2, available=4) == ["cuda:0", "cuda:1"]
    assert gpu_devices([3, 1], available=4) == ["cuda:3", "cuda:1"]
    for bad, match in [(None, "no CUDA device"), (0, "gpus = 0"), (5, "gpus = 5"), ([4], "ordinal 4"),
                       ([1, 1], "twice"), (True, "gpus must be"), ("0", "gpus must be"), ([0.5], "ordinal")]:
        with pytest.raises(ValueError, match=match):
            gpu_devices(bad, available=0 if bad is None else 4)


def _probe(delay: float):
    time.sleep(delay)
    return worker_device("requested"), os.getpid()


@pytest.mark.slow  # 5.7 s: a process pool
def test_pinned_pool_spawns_one_worker_per_device_each_pinned():
    assert worker_device("cpu") == "cpu"  # not pinned in the driver
    devices = ["fake:0", "fake:1"]
    with pinned_pool(devices) as pool:
        assert pool._mp_context.get_start_method() == "spawn"
        # Two slow tasks at once occupy both workers; later ones reuse them.
        got = [f.result(timeout=120) for f in [pool.submit(_probe, 1.5) for _ in range(2)]]
        more = [pool.submit(_probe, 0.0).result(timeout=60) for _ in range(4)]
    by_pid = {}
    for dev, pid in got + more:
        by_pid.setdefault(pid, set()).add(dev)
    assert sorted(d for d, _ in got) == devices  # each device taken by exactly one worker
    assert len(by_pid) == 2 and all(len(v) == 1 for v in by_pid.values())  # pinned for life
    assert os.getpid() not in by_pid


def test_make_executor_rejects_bad_arguments():
    assert make_executor(None) is None and make_executor("inline") is None
    for kw, match in [({"kind": "threads"}, "executor must be one of"),
                      ({"kind": "processes", "workers": 0}, "workers must be"),
                      ({"kind": "processes", "workers": 1.5}, "workers must be"),
                      ({"kind": "processes", "scheduler": "tcp://x:1"}, "scheduler"),
                      ({"kind": None, "workers": 2}, "workers"),
                      ({"kind": "dask", "scheduler": ""}, "scheduler must be")]:
        with pytest.raises(ValueError, match=match):
            make_executor(**kw)
    if not _cuda():
        with pytest.raises(ValueError, match="no CUDA device"):
            make_executor("gpus")
    with pytest.raises(ValueError, match="one worker per GPU"):
        executors._check_gpu_workers(["cuda:0", "cuda:1"], 3)


def _cuda() -> bool:
    import warp as wp

    wp.init()
    return bool(wp.is_cuda_available())


# ------------------------------------------------------------------------------ identical results
@pytest.fixture(scope="module")
def inline_runs(tmp_path_factory):
    """The spec run in-process: the reference of every executor."""
    sw = parse_spec(SPEC, source="exec.toml")
    inline = tmp_path_factory.mktemp("inline") / "inline.h5"
    rep = run_sweep(sw, inline, device="cpu", progress=False)
    assert rep.ran == ["p0", "p1", "p2"]
    return sw, inline, _runs(inline)


@pytest.mark.slow  # 11 s: a process pool
def test_same_escape_times_inline_and_processes(tmp_path, inline_runs):
    sw, _, ref = inline_runs
    spawned = tmp_path / "spawned.h5"
    with make_executor("processes", workers=2) as ex:
        rep = run_sweep(sw, spawned, device="cpu", progress=False, executor=ex)
    assert sorted(rep.ran) == ["p0", "p1", "p2"]
    _assert_same(ref, _runs(spawned))


@pytest.mark.slow  # a LocalCluster of two workers: 12 s; the CLI test below runs Dask by default
def test_same_escape_times_inline_and_dask(tmp_path, inline_runs):
    pytest.importorskip("dask.distributed")
    from dask.distributed import Client, LocalCluster

    sw, inline, ref = inline_runs
    dask = tmp_path / "dask.h5"
    executors.warm_kernel_cache("cpu")
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl, \
            Client(cl) as client:
        ex = client.get_executor(pure=False)
        rep = run_sweep(sw, dask, device="cpu", progress=False, executor=ex)
        assert len(client.scheduler_info()["workers"]) == 2
    assert sorted(rep.ran) == ["p0", "p1", "p2"]
    _assert_same(ref, _runs(dask))
    assert not Path(str(dask) + ".shards").exists()
    # The archives differ only where they must: run uuids and creation times.
    with h5py.File(inline, "r") as a, h5py.File(dask, "r") as b:
        assert a["runs/p1"].attrs["uuid"] != b["runs/p1"].attrs["uuid"]
        assert a["runs/p1"].attrs["sweep.point"] == b["runs/p1"].attrs["sweep.point"] == "p1"


@pytest.mark.slow  # 30 s: a Dask LocalCluster
def test_make_executor_dask_local_cluster_through_the_cli(tmp_path, inline_runs):
    """``escape sweep --executor dask --workers 2`` (a LocalCluster) gives the inline times."""
    pytest.importorskip("dask.distributed")
    spec = tmp_path / "exec.toml"
    spec.write_text(SPEC)
    out = tmp_path / "cli.h5"
    cmd = [*CLI, "sweep", str(spec), "--out", str(out), "--device", "cpu", "--no-progress",
           "--executor", "dask", "--workers", "2"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "3 point(s) run" in r.stdout
    assert archive.list_runs(out) == ["p0", "p1", "p2"]
    _assert_same(inline_runs[2], _runs(out))  # every point bit-identical to the inline run


# ------------------------------------------------------------------------------ shards after a crash
def test_shards_left_by_a_killed_driver_are_merged_not_rerun(tmp_path):
    from escape.simulate import simulate

    sw = parse_spec(SPEC)
    out = tmp_path / "s.h5"
    shards = Path(str(out) + ".shards")
    shards.mkdir()
    p = sw.point("p2")
    res = simulate(p.problem, events=p.events, particles=p.particles, device="cpu", seed=p.seed,
                   progress=False)
    archive.write_shard(shards / "p2.h5", res, "p2", extra_attrs=p.archive_attrs(sw))
    with h5py.File(shards / "p2.h5", "r") as f:
        uid = f["runs/p2"].attrs["uuid"]
    (shards / "p0.h5.tmp").write_bytes(b"half a shard")  # a worker killed mid-write
    (shards / "p1.h5").write_bytes(b"not hdf5")  # garbage: the point runs again
    calls = []

    class Counting(ThreadPoolExecutor):
        def submit(self, fn, *args, **kw):
            calls.append(args[0].id)
            return super().submit(fn, *args, **kw)

    with Counting(max_workers=1) as ex:
        rep = run_sweep(sw, out, device="cpu", progress=False, executor=ex)
    assert sorted(calls) == ["p0", "p1"]  # p2 came from its shard
    assert sorted(rep.ran) == ["p0", "p1", "p2"]
    assert archive.list_runs(out) == ["p0", "p1", "p2"]
    with h5py.File(out, "r") as f:
        assert f["runs/p2"].attrs["uuid"] == uid
        assert f["runs/p2/escape_time"][()].tobytes() == res.escape_times.tobytes()
    assert not shards.exists()
