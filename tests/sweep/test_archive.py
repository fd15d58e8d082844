"""The HDF5 archive: round trip, append isolation, crash safety, errors, shards, storage layout.

The runs are ``SimulationResult`` objects built from synthetic data (exponential escape times
rounded to whole steps, as the kernel reports them), so these tests need no simulator.
"""

from __future__ import annotations

import dataclasses
import math
import os
import signal
import subprocess
import sys
import textwrap
import time

import h5py
import numpy as np
import pytest

from escape import archive
from escape.potential import Cubic, Washboard
from escape.problem import Problem
from escape.result import SimulationResult


def make_result(seed: int = 0, n: int = 1000, problem: Problem | None = None, **changes) -> SimulationResult:
    """A result with exponential times of mean 50 on the step grid of ``problem.dt``."""
    problem = problem or Problem(D=0.7, alpha=0.5, dt=0.02)
    rng = np.random.default_rng(seed)
    steps = np.round(rng.exponential(50.0, n) / problem.dt).astype(np.int64)
    times = steps * problem.dt
    particle_steps = int(steps.sum()) + 12345
    mean = particle_steps * problem.dt / n if n else math.inf
    stderr = mean / math.sqrt(n) if n else math.inf
    kw = dict(problem=problem, escape_times=times, mean_time=mean, stderr=stderr,
              naive_mean=float(times.mean()) if n else math.nan, events=n, censored=17,
              particle_steps=particle_steps, wall_s=1.25 + seed, device="cpu", seed=seed, particles=256,
              status="complete", info={"launches": 3, "steps_per_launch": 1000, "note": "synthetic"})
    kw.update(changes)
    return SimulationResult(**kw)


def assert_same_result(a: SimulationResult, b: SimulationResult) -> None:
    """Every field equal, exactly; the times array bit-identical (NaN == NaN)."""
    for f in dataclasses.fields(SimulationResult):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if f.name == "escape_times":
            assert vb.dtype == np.float64 and vb.shape == va.shape
            assert va.tobytes() == np.asarray(vb, dtype=np.float64).tobytes()
        elif isinstance(va, float) and math.isnan(va):
            assert isinstance(vb, float) and math.isnan(vb), f.name
        else:
            assert type(vb) is type(va), (f.name, type(va), type(vb))
            assert vb == va, f.name


def _canon(f: h5py.File, v):
    """An attribute value in a comparable form: bytes for numbers, names for object references."""
    if isinstance(v, h5py.Reference):
        return f[v].name if v else None
    if isinstance(v, np.ndarray):
        if v.dtype.kind in "OV":
            return ("array", v.dtype.str, v.shape, [_canon(f, x) for x in v.ravel().tolist()])
        return (v.dtype.str, v.shape, v.tobytes())
    if isinstance(v, (tuple, list, np.void)):
        return tuple(_canon(f, x) for x in v)
    if isinstance(v, np.generic):
        return (v.dtype.str, v.tobytes())
    return (type(v).__name__, v)


def snapshot(path) -> dict:
    """Every group and dataset of a file: attributes, data bytes, and where the chunks are stored."""
    out = {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            entry = {"attrs": {k: _canon(f, obj.attrs[k]) for k in obj.attrs}}
            if isinstance(obj, h5py.Dataset):
                entry["data"] = (obj.dtype.str, obj.shape, obj[()].tobytes())
                entry["chunks"] = [tuple(obj.id.get_chunk_info(i)) for i in range(obj.id.get_num_chunks())] \
                    if obj.chunks else obj.id.get_offset()
            out[name] = entry
        visit("/", f)
        f.visititems(visit)
    return out


# ------------------------------------------------------------------------------------ round trip
def test_round_trip_every_field(tmp_path):
    path = tmp_path / "a.h5"
    # Non-default everything: washboard, shot noise, s = -1, exact pulses, float64, a seed that
    # needs uint64, more times than one chunk (two chunks and a bit), nested info.
    p = Problem(potential=Washboard(0.98), alpha=0.4, D=1e-3, lam=0.01, rate=2.0, sign=-1, dt=0.005,
                x_exit=0.6, scheme="exact", precision="float64")
    r = make_result(seed=2**64 - 1, n=2 * archive.CHUNK + 17, problem=p, device="cuda:0",
                    particles=1 << 20, status="budget", wall_s=12.5,
                    info={"launches": 7, "nested": {"a": [1, 2.5, "x"], "b": None}, "flag": True})
    rid = archive.append_run(path, r)
    assert rid == "run-0000"
    back = archive.read_run(path, rid)
    assert_same_result(r, back)
    assert back.problem == p and back.problem.x_exit == 0.6
    assert back.info == {"launches": 7, "nested": {"a": [1, 2.5, "x"], "b": None}, "flag": True}

    # Zero events: mean and stderr are inf, naive mean NaN; still a faithful round trip.
    r0 = make_result(seed=3, n=0)
    assert math.isinf(r0.mean_time) and math.isnan(r0.naive_mean)
    assert_same_result(r0, archive.read_run(path, archive.append_run(path, r0)))


def test_attributes_are_readable_without_escape(tmp_path):
    path = tmp_path / "a.h5"
    r = make_result(seed=5, problem=Problem(potential=Cubic(1.0, 1.0), D=0.7, sign="-", dt=0.02))
    rid = archive.append_run(path, r, extra_attrs={"sweep_point": 4, "label": "cubic-", "grid": {"i": 1}})
    with h5py.File(path, "r") as f:
        assert f.attrs["format_version"] == archive.FORMAT_VERSION
        assert list(f["h5md"].attrs["version"]) == [1, 1]
        assert f["h5md/creator"].attrs["name"] == "escape"
        assert f["h5md/creator"].attrs["version"] == __import__("escape").__version__
        assert "name" in f["h5md/author"].attrs
        par = f["parameters"].attrs
        for k in ("escape", "warp", "numpy", "h5py", "python"):
            assert isinstance(par[f"version.{k}"], str) and par[f"version.{k}"]
        g = f["runs"][rid]
        a = g.attrs
        assert a["status"] == "complete" and a["format_version"] == archive.FORMAT_VERSION
        assert a["problem.potential.name"] == "cubic" and a["problem.potential.a"] == 1.0
        assert a["problem.sign"] == -1 and a["problem.D"] == 0.7 and a["problem.alpha"] == 0.5
        assert a["scheme"] == "count" and a["dt"] == 0.02 and a["seed"] == 5 and a["device"] == "cpu"
        assert a["particles"] == 256 and a["derived.theta"] == pytest.approx(0.35, rel=1e-15)
        assert a["sweep_point"] == 4 and a["label"] == "cubic-" and a["grid"] == '{"i": 1}'
        # creation time: UTC ISO 8601
        from datetime import datetime, timedelta
        created = datetime.fromisoformat(a["created"])
        assert created.utcoffset() == timedelta(0)
        s = g["summary"].attrs
        assert s["events"] == r.events and s["censored"] == 17 and s["particle_steps"] == r.particle_steps
        assert s["mean_time"] == r.mean_time and s["stderr"] == r.stderr and s["naive_mean"] == r.naive_mean
        assert s["wall_s"] == r.wall_s and s["total_time"] == r.particle_steps * 0.02
    with pytest.raises(ValueError, match="reserved"):
        archive.append_run(path, r, extra_attrs={"seed": 1})


def test_auto_ids_and_replace(tmp_path):
    path = tmp_path / "a.h5"
    r0, r1, r2 = make_result(0), make_result(1), make_result(2)
    assert [archive.append_run(path, r) for r in (r0, r1)] == ["run-0000", "run-0001"]
    assert archive.append_run(path, r2, run_id="theta-3") == "theta-3"
    assert archive.append_run(path, r2) == "run-0002"
    with pytest.raises(ValueError, match="exists already"):
        archive.append_run(path, r2, run_id="run-0000")
    assert_same_result(r0, archive.read_run(path, "run-0000"))
    assert archive.append_run(path, r2, run_id="run-0000", replace=True) == "run-0000"
    assert_same_result(r2, archive.read_run(path, "run-0000"))
    assert archive.list_runs(path) == ["run-0000", "run-0001", "run-0002", "theta-3"]
    for bad in ("", ".hidden", "a/b"):
        with pytest.raises(ValueError, match="run_id"):
            archive.append_run(path, r2, run_id=bad)
    with pytest.raises(ValueError, match="no run 'nope'"):
        archive.read_run(path, "nope")


# ------------------------------------------------------------------------------------ isolation
def test_append_leaves_every_other_object_bit_identical(tmp_path):
    path = tmp_path / "a.h5"
    archive.append_run(path, make_result(0, n=archive.CHUNK + 5))
    archive.append_run(path, make_result(1))
    archive.set_parameters(path, {"sweep_spec": "[sweep]\ntheta = [1, 2]\n", "seed_entropy": 2**70})
    archive.write_analysis(path, "fits/plus", {"S": 0.0018, "theta": np.linspace(1, 2, 5)})
    before = snapshot(path)
    rid = archive.append_run(path, make_result(2, n=3000))
    after = snapshot(path)
    new = {k for k in after if k == f"runs/{rid}" or k.startswith(f"runs/{rid}/")}
    assert new == {f"runs/{rid}", f"runs/{rid}/escape_time", f"runs/{rid}/event", f"runs/{rid}/summary"}
    assert set(after) - new == set(before)
    for k in before:
        assert after[k] == before[k], k


# ------------------------------------------------------------------------------------ interruption
def _fail_on_second_write(monkeypatch, exc):
    """The second chunk write of ``escape_time`` raises ``exc``: through HDF5's pipeline
    (``Dataset.__setitem__``) or filtered here (``_chunks.put_chunk``, hosts of 4+ cores)."""
    from escape.archive import _chunks

    orig, orig_put = h5py.Dataset.__setitem__, _chunks.put_chunk
    calls = {"n": 0}

    def count(ds):
        if ds.name.endswith("/escape_time"):
            calls["n"] += 1
            if calls["n"] == 2:
                raise exc

    def patched(self, key, value):
        count(self)
        return orig(self, key, value)

    def put(ds, start, blob):
        count(ds)
        return orig_put(ds, start, blob)

    monkeypatch.setattr(h5py.Dataset, "__setitem__", patched)
    monkeypatch.setattr(_chunks, "put_chunk", put)
    return calls


@pytest.fixture(params=["hdf5", "threads"])
def times_path(request, monkeypatch):
    """The escape times written through HDF5's pipeline, or filtered on _chunks' thread pool (the
    path of hosts of 4+ cores), whatever this host's cores."""
    from escape.archive import _chunks

    monkeypatch.setattr(_chunks, "PARALLEL_FROM_CORES", 10**9 if request.param == "hdf5" else 1)
    return request.param


@pytest.mark.parametrize("exc", [OSError(28, "No space left on device"),
                                 RuntimeError("Unable to flush file's cached information"),
                                 KeyboardInterrupt()])
def test_exception_mid_write_leaves_no_run(tmp_path, monkeypatch, exc, times_path):
    path = tmp_path / "a.h5"
    first = make_result(0)
    archive.append_run(path, first)
    before = snapshot(path)
    calls = _fail_on_second_write(monkeypatch, exc)
    io_error = not isinstance(exc, KeyboardInterrupt)
    with pytest.raises(archive.ArchiveError if io_error else KeyboardInterrupt) as info:
        archive.append_run(path, make_result(1, n=2 * archive.CHUNK))
    assert calls["n"] == 2  # the failure really happened between two chunk writes
    if io_error:  # h5py reports failed library writes as RuntimeError: also an I/O error
        msg = str(info.value)
        assert "\n" not in msg and str(path) in msg and str(exc) in msg
    monkeypatch.undo()
    assert archive.list_runs(path) == ["run-0000"]
    left = [n for n in archive.list_runs(path, complete_only=False) if n != "run-0000"]
    # After an I/O error nothing more is asked of HDF5 (the partial group stays, unread);
    # after an interruption the partial group is removed.
    assert all(n.startswith(archive.PARTIAL_PREFIX) for n in left) and len(left) <= int(io_error)
    after = snapshot(path)
    assert {k: after[k] for k in before} == before
    assert all(k.startswith(f"runs/{archive.PARTIAL_PREFIX}") for k in set(after) - set(before))
    assert_same_result(first, archive.read_run(path, "run-0000"))
    rid = archive.append_run(path, make_result(2))  # the file stays usable
    assert rid == ("run-0002" if left else "run-0001")  # the partial id is not reused
    assert archive.repair(path) == [f"removed /runs/{n}" for n in left]
    assert archive.list_runs(path, complete_only=False) == ["run-0000", rid]


def test_no_space_is_refused_before_writing(tmp_path, monkeypatch):
    path = tmp_path / "a.h5"
    archive.append_run(path, make_result(0))
    raw = path.read_bytes()
    asked = []

    def no_space(fd, offset, length):
        asked.append(length)
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "posix_fallocate", no_space)
    n = 3 * archive.CHUNK
    for call in (lambda: archive.append_run(path, make_result(1, n=n)),
                 lambda: archive.write_analysis(path, "x", {"a": np.zeros(10)}),
                 lambda: archive.set_parameters(path, {"k": 1})):
        with pytest.raises(archive.ArchiveError, match="No space left") as info:
            call()
        assert str(path) in str(info.value) and "\n" not in str(info.value)
    assert asked[0] >= 16 * n  # the reservation covers both datasets uncompressed
    assert path.read_bytes() == raw
    assert os.listdir(tmp_path) == ["a.h5"]  # no scratch file left behind


_FSIZE_CHILD = textwrap.dedent("""
    import os, resource, signal, sys
    sys.path.insert(0, {tests!r})
    from test_archive import make_result
    from escape import archive
    if {bypass!r}:
        from escape.archive import _ops
        _ops._run_bytes = lambda n: 0  # defeat the reservation: the write itself fails
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # EFBIG from write(2) instead of a signal
    size = os.path.getsize({path!r})
    resource.setrlimit(resource.RLIMIT_FSIZE, (size + 200_000, resource.RLIM_INFINITY))
    try:
        archive.append_run({path!r}, make_result(1, n=400_000))
        print("written")
    except archive.ArchiveError as exc:
        print("ArchiveError:", exc)
    sys.stdout.flush()
    os._exit(0)  # skip h5py's teardown of a file whose writes failed
""")


@pytest.mark.parametrize("bypass", [False, True])
@pytest.mark.slow  # 7 s: a real full file system
def test_real_file_size_limit(tmp_path, bypass):
    # A real OS-level write failure (EFBIG from RLIMIT_FSIZE, the same code path as ENOSPC).
    # Normally the reservation refuses the run before the file is touched; with it bypassed
    # the HDF5 write fails half-way, and repair() gives back a file with the earlier run.
    path = tmp_path / "a.h5"
    first = make_result(0)
    archive.append_run(path, first)
    raw = path.read_bytes()
    code = _FSIZE_CHILD.format(tests=os.path.dirname(__file__), path=str(path), bypass=bypass)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ArchiveError:") and str(path) in lines[0], proc.stdout
    if not bypass:
        assert "file-size limit" in lines[0] and "nothing written" in lines[0]
        assert path.read_bytes() == raw
    else:
        assert "File too large" in lines[0] and "repair" in lines[0]
        archive.repair(path)
    assert archive.list_runs(path, complete_only=False) == ["run-0000"]
    assert_same_result(first, archive.read_run(path, "run-0000"))
    second = make_result(2)
    assert_same_result(second, archive.read_run(path, archive.append_run(path, second)))


_CHILD = textwrap.dedent("""
    import os, signal, sys
    import h5py
    sys.path.insert(0, {tests!r})
    from test_archive import make_result
    from escape import archive
    where = {where!r}

    def die(objid):
        # Worst case: everything HDF5 holds in memory reached the disk just before the kill.
        h5py.h5f.flush(objid)
        os.kill(os.getpid(), signal.SIGKILL)

    from escape.archive import _chunks
    _chunks.PARALLEL_FROM_CORES = {from_cores!r}
    if where == "data":  # between two chunks of escape_time (HDF5's pipeline or _chunks')
        orig, orig_put = h5py.Dataset.__setitem__, _chunks.put_chunk
        n = [0]
        def count(ds):
            if ds.name.endswith("/escape_time"):
                n[0] += 1
                if n[0] == 2:
                    die(ds.id)
        def patched(self, key, value):
            count(self)
            return orig(self, key, value)
        def put(ds, start, blob):
            count(ds)
            return orig_put(ds, start, blob)
        h5py.Dataset.__setitem__ = patched
        _chunks.put_chunk = put
    elif where == "rename":  # data flushed, group not yet renamed
        h5py.Group.move = lambda self, a, b: die(self.id)
    elif where == "status":  # renamed, status not yet "complete"
        orig = h5py.AttributeManager.__setitem__
        def patched(self, key, value):
            if key == "status" and value == "complete":
                die(self._id)
            return orig(self, key, value)
        h5py.AttributeManager.__setitem__ = patched
    archive.append_run({path!r}, make_result(1, n=2 * archive.CHUNK + 3))
    print("not killed")
""")


@pytest.mark.parametrize("where,from_cores", [("data", 10**9), ("data", 1), ("rename", 1), ("status", 1)])
def test_sigkill_mid_write_leaves_no_complete_group(tmp_path, where, from_cores):
    """``from_cores``: the escape times through HDF5's pipeline (10^9) or _chunks' threads (1)."""
    path = tmp_path / "a.h5"
    first = make_result(0)
    archive.append_run(path, first)
    code = _CHILD.format(tests=os.path.dirname(__file__), where=where, path=str(path), from_cores=from_cores)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    assert archive.list_runs(path) == ["run-0000"]
    left = [n for n in archive.list_runs(path, complete_only=False) if n != "run-0000"]
    # What the killed writer left on disk: a temporary group, or (killed after the rename) the
    # final name without status "complete". Either way it is there, and no reader accepts it.
    assert len(left) == 1
    assert left[0].startswith(archive.PARTIAL_PREFIX) if where != "status" else left[0] == "run-0001"
    with pytest.raises(ValueError, match="incomplete"):
        archive.read_run(path, left[0])
    with pytest.raises(ValueError, match="no run 'run-0001'|incomplete"):
        archive.read_run(path, "run-0001")
    assert_same_result(first, archive.read_run(path, "run-0000"))
    second = make_result(2)
    rid = archive.append_run(path, second)
    assert archive.list_runs(path) == ["run-0000", rid]
    assert_same_result(second, archive.read_run(path, rid))


def test_incomplete_group_is_never_read(tmp_path):
    # A group under its final name whose status is not "complete" (e.g. written by a buggy tool).
    path = tmp_path / "a.h5"
    archive.append_run(path, make_result(0))
    with h5py.File(path, "a") as f:
        f["runs/run-0000"].attrs["status"] = "writing"
    assert archive.list_runs(path) == []
    assert archive.list_runs(path, complete_only=False) == ["run-0000"]
    with pytest.raises(ValueError, match="incomplete"):
        archive.read_run(path, "run-0000")


# ------------------------------------------------------------------------------------ errors
def test_format_version_mismatch(tmp_path):
    path = tmp_path / "a.h5"
    archive.append_run(path, make_result(0))
    with h5py.File(path, "a") as f:
        f.attrs["format_version"] = archive.FORMAT_VERSION + 1
    raw = path.read_bytes()
    for call in (lambda: archive.check_writable(path), lambda: archive.append_run(path, make_result(1)),
                 lambda: archive.read_run(path, "run-0000"), lambda: archive.list_runs(path)):
        with pytest.raises(ValueError, match="format version") as info:
            call()
        msg = str(info.value)
        assert str(path) in msg and "\n" not in msg
    assert path.read_bytes() == raw


def test_non_hdf5_and_foreign_files(tmp_path):
    text = tmp_path / "notes.h5"
    text.write_text("not hdf5\n")
    empty = tmp_path / "empty.h5"
    empty.write_bytes(b"")
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = np.arange(3)
    for path, what in ((text, "not HDF5"), (empty, "not HDF5"), (foreign, "not an escape archive")):
        raw = path.read_bytes()
        with pytest.raises(ValueError, match=what) as info:
            archive.check_writable(path)
        assert str(path) in str(info.value) and "\n" not in str(info.value)
        with pytest.raises(ValueError, match=what):
            archive.append_run(path, make_result(0))
        assert path.read_bytes() == raw
    # An empty HDF5 file (no objects, no attributes) is adopted.
    blank = tmp_path / "blank.h5"
    h5py.File(blank, "w").close()
    archive.check_writable(blank)
    assert archive.append_run(blank, make_result(0)) == "run-0000"


def test_missing_directory(tmp_path):
    path = tmp_path / "nope" / "a.h5"
    with pytest.raises(ValueError, match="does not exist") as info:
        archive.check_writable(path)
    assert str(path) in str(info.value)
    assert not path.parent.exists()


def _deny_write(monkeypatch, target):
    real = os.access

    def access(p, mode, *a, **k):
        if os.fspath(p) == os.fspath(target) and mode & os.W_OK:
            return False
        return real(p, mode, *a, **k)

    monkeypatch.setattr(os, "access", access)


def test_read_only_directory_and_file(tmp_path, monkeypatch):
    ro = tmp_path / "ro"
    ro.mkdir()
    path = ro / "a.h5"
    # Tests run as root here, where chmod does not stop writing: emulate the permission check.
    _deny_write(monkeypatch, ro)
    with pytest.raises(ValueError, match="not writable") as info:
        archive.check_writable(path)
    assert str(path) in str(info.value)
    with pytest.raises(ValueError, match="not writable"):
        archive.append_run(path, make_result(0))
    assert not path.exists()
    monkeypatch.undo()
    archive.append_run(path, make_result(0))
    _deny_write(monkeypatch, path)
    with pytest.raises(ValueError, match="read-only"):
        archive.check_writable(path)


@pytest.mark.skipif(os.geteuid() == 0, reason="root ignores directory permissions")
def test_read_only_directory_real_permissions(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        with pytest.raises(ValueError, match="not writable"):
            archive.check_writable(ro / "a.h5")
    finally:
        ro.chmod(0o755)


# ------------------------------------------------------------------------------------ shards
def test_shard_write_and_merge(tmp_path):
    main, shard = tmp_path / "main.h5", tmp_path / "point-3.h5"
    base = make_result(0)
    archive.append_run(main, base)
    before = snapshot(main)
    r = make_result(7, n=archive.CHUNK + 100)
    assert archive.write_shard(shard, r, "point-3") == str(shard)
    assert shard.exists() and not os.path.exists(str(shard) + ".tmp")
    assert archive.list_runs(shard) == ["point-3"]
    shard_attrs = archive.run_attrs(shard, "point-3")
    assert archive.merge_shard(main, shard) == "point-3"
    assert not shard.exists()
    assert archive.list_runs(main) == ["point-3", "run-0000"]
    assert_same_result(r, archive.read_run(main, "point-3"))
    merged = archive.run_attrs(main, "point-3")
    for k, v in shard_attrs.items():  # creation time, uuid, versions: the shard's, verbatim
        assert np.array_equal(merged[k], v) if isinstance(v, np.ndarray) else merged[k] == v, k
    after = snapshot(main)
    assert all(after[k] == v for k, v in before.items())
    with h5py.File(main, "r") as f:
        ds = f["runs/point-3/escape_time"]
        assert ds.dims[0][0].name == "/runs/point-3/event"
        assert ds.chunks == (archive.CHUNK,) and ds.compression == "gzip" and ds.shuffle


def test_merge_is_idempotent_and_refuses_a_different_run_of_the_same_id(tmp_path):
    main, shard, other = tmp_path / "main.h5", tmp_path / "s.h5", tmp_path / "t.h5"
    r = make_result(1)
    archive.write_shard(shard, r, "p")
    archive.merge_shard(main, shard, remove=False)
    before = snapshot(main)
    # A driver that crashed after copying but before deleting the shard merges it again.
    assert archive.merge_shard(main, shard) == "p" and not shard.exists()
    assert snapshot(main) == before
    archive.write_shard(other, make_result(2), "p")
    with pytest.raises(ValueError, match="exists already"):
        archive.merge_shard(main, other)
    assert other.exists()
    assert_same_result(r, archive.read_run(main, "p"))


def test_failed_shard_write_leaves_no_files(tmp_path, monkeypatch, times_path):
    shard = tmp_path / "s.h5"
    _fail_on_second_write(monkeypatch, OSError(28, "No space left on device"))
    with pytest.raises(archive.ArchiveError, match="No space left"):
        archive.write_shard(shard, make_result(1, n=2 * archive.CHUNK), "p")
    assert sorted(os.listdir(tmp_path)) == []


# ------------------------------------------------------------------------------------ storage
def test_chunking_compression_and_dimension_scale(tmp_path):
    path = tmp_path / "a.h5"
    n = 3 * archive.CHUNK
    r = make_result(4, n=n)
    rid = archive.append_run(path, r)
    with h5py.File(path, "r") as f:
        g = f["runs"][rid]
        ds = g["escape_time"]
        assert ds.dtype == np.float64 and ds.shape == (n,) and ds.maxshape == (None,)
        assert ds.chunks == (131072,) and ds.chunks[0] * ds.dtype.itemsize == 2**20  # 1 MiB
        plist = ds.id.get_create_plist()
        filters = [plist.get_filter(i)[0] for i in range(plist.get_nfilters())]
        assert filters == [h5py.h5z.FILTER_SHUFFLE, h5py.h5z.FILTER_DEFLATE]  # shuffle, then gzip
        # Times are whole steps times dt, as the kernel reports them: shuffle + gzip must save
        # at least 20 % (measured ~45 %); random float64 mantissas would not compress at all.
        assert ds.id.get_storage_size() < 0.8 * n * 8
        ev = g["event"]
        assert h5py.h5ds.is_scale(ev.id) and ev.attrs["NAME"] == b"event"
        assert h5py.h5ds.is_attached(ds.id, ev.id, 0)
        assert len(ds.dims[0]) == 1 and ds.dims[0][0].name == ev.name
        assert np.array_equal(ev[()], np.arange(n))
        assert "units" in ds.attrs


def test_xarray_opens_a_run_group(tmp_path):
    xr = pytest.importorskip("xarray")
    pytest.importorskip("h5netcdf")
    path = tmp_path / "a.h5"
    r = make_result(0, n=500)
    rid = archive.append_run(path, r)
    with xr.open_dataset(path, engine="h5netcdf", group=f"runs/{rid}") as ds:
        assert ds["escape_time"].dims == ("event",)
        np.testing.assert_array_equal(ds["escape_time"].values, r.escape_times)
        np.testing.assert_array_equal(ds["event"].values, np.arange(500))
        assert ds.attrs["seed"] == 0 and ds.attrs["problem.D"] == 0.7
    with xr.open_dataset(path, engine="h5netcdf", group=f"runs/{rid}/summary") as s:
        assert s.attrs["events"] == 500 and s.attrs["mean_time"] == r.mean_time


# ------------------------------------------------------------------------------------ analysis, parameters
def test_analysis_replaces_and_touches_no_run(tmp_path):
    path = tmp_path / "a.h5"
    archive.append_run(path, make_result(0))
    first = {"S": 0.00187, "Z": 30.5, "theta": np.linspace(1e-4, 5e-4, 7), "cov": np.eye(2),
             "labels": ["plus", "minus"], "fit": {"chi2": 3.2, "dof": 5, "converged": True}}
    archive.write_analysis(path, "scaling/plus", first)
    got = archive.read_analysis(path, "scaling/plus")
    assert set(got) == set(first)
    assert got["S"] == 0.00187 and got["Z"] == 30.5 and got["labels"] == ["plus", "minus"]
    assert got["fit"] == {"chi2": 3.2, "dof": 5, "converged": True}
    np.testing.assert_array_equal(got["theta"], first["theta"])
    np.testing.assert_array_equal(got["cov"], np.eye(2))
    runs_before = {k: v for k, v in snapshot(path).items() if k.startswith("runs")}
    archive.write_analysis(path, "scaling/plus", {"S": 0.0019})
    assert archive.read_analysis(path, "scaling/plus") == {"S": 0.0019}  # old keys gone
    assert {k: v for k, v in snapshot(path).items() if k.startswith("runs")} == runs_before
    assert archive.list_runs(path) == ["run-0000"]
    with h5py.File(path, "r") as f:
        assert not [n for n in f["analysis"] if n.startswith(".")]
    with pytest.raises(ValueError, match="no analysis"):
        archive.read_analysis(path, "scaling/minus")
    with pytest.raises(ValueError, match="cannot store"):
        archive.write_analysis(path, "bad", {"x": object()})
    assert archive.read_analysis(path, "scaling/plus") == {"S": 0.0019}


def test_parameters(tmp_path):
    path = tmp_path / "a.h5"
    spec = '[sweep]\ntheta = [1e-4, 2e-4]  # verbatim, comments kept\n'
    archive.set_parameters(path, {"sweep_spec": spec, "seed_entropy": 2**100 + 7, "workers": 4})
    p = archive.get_parameters(path)
    assert p["sweep_spec"] == spec and p["workers"] == 4
    assert int(p["seed_entropy"]) == 2**100 + 7  # too wide for an integer attribute: kept as text
    assert p["version.h5py"] == h5py.__version__
    archive.append_run(path, make_result(0))
    assert archive.get_parameters(path)["sweep_spec"] == spec


_WRITER = textwrap.dedent("""
    import sys
    sys.path.insert(0, {tests!r})
    from test_archive import make_result
    from escape import archive
    for i in range(6):
        archive.append_run({path!r}, make_result({base} + i, n=20000), run_id=f"w{base}-{{i}}")
""")


def test_two_writers_at_once_lose_nothing(tmp_path):
    # Two processes append to one file at the same time: HDF5's file lock serialises them
    # (the loser of each race retries), and every run of both arrives complete and intact.
    path = tmp_path / "a.h5"
    archive.append_run(path, make_result(0))
    procs = [subprocess.Popen([sys.executable, "-c", _WRITER.format(tests=os.path.dirname(__file__),
                                                                    path=str(path), base=base)],
                              stderr=subprocess.PIPE, text=True) for base in (100, 200)]
    for p in procs:
        _, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
    expected = ["run-0000"] + [f"w{b}-{i}" for b in (100, 200) for i in range(6)]
    assert archive.list_runs(path) == sorted(expected)
    assert archive.list_runs(path, complete_only=False) == sorted(expected)
    for b in (100, 200):
        for i in range(6):
            assert_same_result(make_result(b + i, n=20000), archive.read_run(path, f"w{b}-{i}"))


def test_append_waits_for_a_lock_held_by_another_process(tmp_path):
    path = tmp_path / "a.h5"
    archive.append_run(path, make_result(0))
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time, h5py\n"
         f"f = h5py.File({str(path)!r}, 'a')\nprint('locked', flush=True)\ntime.sleep(1.5)\nf.close()"],
        stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "locked"
    with pytest.raises(OSError, match="lock"):  # a plain open fails while the lock is held ...
        h5py.File(path, "r").close()
    t0 = time.monotonic()
    rid = archive.append_run(path, make_result(1))  # ... append_run waits for it
    waited = time.monotonic() - t0
    holder.wait(timeout=30)
    assert waited > 0.5, waited
    assert archive.list_runs(path) == ["run-0000", rid]


def test_one_json_codec():
    """``archive.jsonable``: NumPy values as plain JSON, non-finite floats kept or as null, unknown
    objects as their repr (what the run ``info`` and the precision JSON go through)."""
    import json

    v = {"a": np.arange(3), 1: (np.float64(0.5), np.bool_(True)), "n": float("nan"), "o": object}
    assert json.dumps(archive.jsonable(v)) == ('{"a": [0, 1, 2], "1": [0.5, true], "n": NaN, '
                                               '"o": "<class \'object\'>"}')
    assert archive.jsonable([np.inf, np.int64(2**62)], nonfinite_as_null=True) == [None, 2**62]
    assert type(archive.jsonable(np.int64(3))) is int
