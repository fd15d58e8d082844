"""Batching changes nothing but time (issue 30): every run of a batch (``escape.batch``) is
bit-identical to the same run alone (``escape.simulate.simulate``, same seed, particles, device
and precision), for both schemes, both precisions and every noise law, including runs that
finish at different launches, runs that stop on a step budget and chunks whose event buffer
overflows; a batched sweep's archive equals the one-point-at-a-time sweep's run by run; a sweep
killed mid-batch resumes to the same archive.

Nothing here is statistical: the comparisons are of bits (tolerance zero). Each case takes the
``device`` fixture, so ``-m cuda`` runs it on a GPU (where a buffer overflow makes even two runs
alone differ, ``simulate``'s ``seed``: those runs are left out of the comparison there).
"""

from __future__ import annotations

import json
import subprocess

import h5py
import numpy as np
import pytest
from helpers import CUBIC_DEFAULTS, ESCAPE_CMD, cubic_point, kill_once_a_run_is_archived, spec_toml

from escape import archive
from escape.sweep import parse_spec, run_sweep


def spec_text(defaults: dict | None = None, *, particles=(16, 37, 64, 24), events=(60, 150, 300, 90),
              exponents=(1.5, 1.75, 2.0, 1.2), max_steps=(None, None, None, None), name="b") -> str:
    """Points on the cubic at DeltaU/theta = ``exponents``, alternating signs; each with its own
    particle count (partial lane groups and chunks), escape target and budget."""
    pts = [cubic_point(f"q{k:02d}", k, e, particles=n, events=ev, **({"max_steps": ms} if ms else {}))
           for k, (n, ev, e, ms) in enumerate(zip(particles, events, exponents, max_steps, strict=True))]
    return spec_toml(name, 5, {**CUBIC_DEFAULTS, **(defaults or {})}, pts)


#: DeltaU/theta of the four points. On CUDA (one chunk per run) the barriers are higher, so that
#: no run records more than its buffer's 1024 slots in a launch of 10^5 steps (T ~ 530 steps at
#: 1.5, ~ 3900 at 3.5): a buffer overflow makes even two CUDA runs alone differ.
EXPONENTS = {"cpu": (1.5, 1.75, 2.0, 1.2), "cuda": (3.5, 4.0, 4.5, 3.5)}


def _exponents(device: str) -> tuple:
    return EXPONENTS["cpu" if device == "cpu" else "cuda"]


def _info(res) -> dict:
    return {k: v for k, v in res.info.items() if k != "particle_steps_per_s"}  # a wall-time rate


def _same(a, b) -> None:
    assert a.escape_times.dtype == b.escape_times.dtype
    assert a.escape_times.tobytes() == b.escape_times.tobytes()
    for k in ("events", "censored", "particle_steps", "status", "mean_time", "stderr", "naive_mean",
              "seed", "particles", "device"):
        assert getattr(a, k) == getattr(b, k), k
    assert _info(a) == _info(b)


# law, scheme, precision and shape of each case (a spec's [defaults])
CASES = {
    "poisson-count-f32": {"scheme": "count", "precision": "float32"},  # the CPU lanes kernel
    "poisson-count-f64": {"scheme": "count", "precision": "float64"},
    "poisson-exact-f32": {"scheme": "exact", "precision": "float32"},
    "bipoisson-count-f32": {"scheme": "count", "noise": "bipoisson", "back_ratio": 0.5},
    "exponential-count-f64": {"scheme": "count", "precision": "float64", "noise": "exponential"},
    "binomial-exact-f32": {"scheme": "exact", "noise": "binomial", "transmission": 0.3},
}


#: Measured on one H100 (2026-12-23, docs/data/bench/cuda_batch_tests_h100_2026-12-23.log): on
#: CUDA the batched kernel's count-scheme float32 runs differ from the escape kernel's in some
#: escape times (CUDA fast math: docs/sweeps.md, "How points are scheduled"). Hence a run alone
#: on CUDA is a batch of one run (``escape.simulate.CUDA_ALONE_BATCHED``); with
#: ``ESCAPE_CUDA_ALONE=kernel`` (the escape kernel alone) these cases are strict xfails.
CUDA_F32_COUNT = ("poisson-count-f32", "bipoisson-count-f32")


def _known_cuda_defect(request, device: str, case: str) -> None:
    from escape.simulate import CUDA_ALONE_BATCHED

    if device != "cpu" and case in CUDA_F32_COUNT and not CUDA_ALONE_BATCHED:
        request.applymarker(pytest.mark.xfail(
            strict=True, reason="CUDA escape kernel: batched count float32 differs from it (docs/sweeps.md)"))


@pytest.mark.parametrize("case", sorted(CASES))
def test_batched_runs_equal_runs_alone(request, device, case):
    from escape.batch import RunRequest, run_batched
    from escape.simulate import simulate

    _known_cuda_defect(request, device, case)

    # q03 stops on its step budget; on the CPU DeltaU/theta = 1.2 with 24 particles overflows a
    # chunk's buffer of 1024 slots in a launch of 10^5 steps (checked below)
    # on the CPU dt = 0.1 and few particles (8 and 24: partial lane groups; 21, 34: partial
    # chunks) keep the runs short: their start-up rule (min_time) is most of their steps. On CUDA
    # (2^34 particle-steps a launch) such runs all end in their first launch (H200, 2026-12-24),
    # so there the spec's own dt and 16-64 particles, whose runs end at different launches
    short = device == "cpu"
    sw = parse_spec(spec_text({**CASES[case], **({"dt": 0.1} if short else {})},
                              particles=(8, 21, 34, 24) if short else (16, 37, 64, 24),
                              max_steps=(None, None, None, 3_000_000), exponents=_exponents(device)))
    reqs = [RunRequest(p.problem, p.events, p.particles, p.max_steps, p.seed) for p in sw.points]
    finished = []
    batched = run_batched(reqs, device, on_done=lambda i, r: finished.append(i))
    alone = [simulate(r.problem, events=r.events, particles=r.particles, max_steps=r.max_steps, seed=r.seed,
                      device=device, progress=False) for r in reqs]
    assert sorted(finished) == list(range(len(reqs)))
    launches = {a.info["launches"] for a in alone}
    assert len(launches) > 1  # the runs finish at different launches of the batch
    assert alone[3].status == "budget" and alone[0].status == "complete"
    compared = 0
    for a, b in zip(alone, batched, strict=True):
        if device != "cpu" and a.info["buffer_overflows"]:
            continue  # which particles park is not fixed on CUDA, even alone
        _same(a, b)
        compared += 1
    assert compared >= 3
    if device == "cpu":
        assert any(a.info["buffer_overflows"] for a in alone)


@pytest.mark.parametrize("case,fill", [("poisson-count-f64", 16), ("poisson-exact-f32", 16),
                                       ("poisson-count-f32", 64)])
def test_a_pool_of_slots_admits_runs_as_others_finish(device, case, fill):
    """A batch of ``fill`` particle slots (two runs of 8 particles at a time; on the CPU lanes
    kernel a run's two chunks take a group of 16 slots each) admits the next run into the slots
    of one that finished: each run still equals its run alone."""
    from escape.batch import RunRequest, run_batched
    from escape.simulate import simulate

    sw = parse_spec(spec_text(CASES[case], particles=(8, 8, 8, 8), events=(20, 40, 30, 10),
                              exponents=_exponents(device)))
    reqs = [RunRequest(p.problem, p.events, p.particles, p.max_steps, p.seed) for p in sw.points]
    order = []
    batched = run_batched(reqs, device, fill=fill, on_done=lambda i, r: order.append(i))
    assert sorted(order) == [0, 1, 2, 3]
    compared = 0
    for r, b in zip(reqs, batched, strict=True):
        a = simulate(r.problem, events=r.events, particles=r.particles, seed=r.seed, device=device,
                     progress=False)
        if device == "cpu" or not a.info["buffer_overflows"]:
            _same(a, b)
            compared += 1
    assert compared >= 3


def _snapshot(path) -> dict:
    """{run id: (escape_time bytes, run attrs, summary attrs)} without what differs between
    two runs of the same point: its uuid, creation time, wall time and particle-steps per second."""
    out = {}
    with h5py.File(path, "r") as f:
        for rid in archive.list_runs(path):
            g = f["runs"][rid]
            attrs = {k: _plain(v) for k, v in g.attrs.items() if k not in ("uuid", "created")}
            summ = {k: _plain(v) for k, v in g["summary"].attrs.items() if k != "wall_s"}
            info = json.loads(summ.pop("info"))
            info.pop("particle_steps_per_s")
            ev = g["event"]
            ev = {k: ev[k][()].tobytes() for k in ev} if isinstance(ev, h5py.Group) else ev[()].tobytes()
            out[rid] = (g["escape_time"][()].tobytes(), ev, attrs, summ, info)
    return out


def _plain(v):
    return (v.dtype.str, v.shape, v.tobytes()) if isinstance(v, np.ndarray) else v


def test_batched_sweep_archive_equals_the_one_point_path(request, tmp_path, device):
    _known_cuda_defect(request, device, "poisson-count-f32")
    text = spec_text(CASES["poisson-count-f32"], exponents=_exponents(device))
    sw = parse_spec(text)
    one, many = tmp_path / "one.h5", tmp_path / "many.h5"
    dev = "cpu" if device == "cpu" else "cuda"
    rep1 = run_sweep(sw, one, device=dev, progress=False, batch=False)
    rep2 = run_sweep(sw, many, device=dev, progress=False, batch=True)
    assert rep1.ran == rep2.ran == [p.id for p in sw.points]
    a, b = _snapshot(one), _snapshot(many)
    assert sorted(a) == sorted(b) == sorted(rep1.ran)
    compared = 0
    for rid in a:
        if dev == "cuda" and a[rid][4]["buffer_overflows"]:
            continue  # which particles park is not fixed on CUDA
        assert a[rid] == b[rid], rid
        compared += 1
    assert compared >= 3
    assert archive.get_parameters(one)["sweep_digest"] == archive.get_parameters(many)["sweep_digest"]


def test_the_batch_engine_is_the_default_on_cuda_and_escape_batch_decides(monkeypatch):
    from escape.sweep._batch import batch_default

    monkeypatch.delenv("ESCAPE_BATCH", raising=False)
    assert (batch_default("cpu"), batch_default("cuda:0")) == (False, True)
    monkeypatch.setenv("ESCAPE_BATCH", "1")
    assert (batch_default("cpu"), batch_default("cuda:0")) == (True, True)
    monkeypatch.setenv("ESCAPE_BATCH", "0")
    assert (batch_default("cpu"), batch_default("cuda:0")) == (False, False)


def test_the_rounds_hook_accounts_for_every_particle_step(monkeypatch):
    """``escape.batch.ROUNDS`` (benchmarks/sweep_rate.py): the rounds' particle-steps add up to the
    runs' (no buffer overflows here: each particle takes all its launched steps)."""
    from escape import batch
    from escape.batch import RunRequest, run_batched

    rounds: list = []
    monkeypatch.setattr(batch, "ROUNDS", rounds)
    sw = parse_spec(spec_text(CASES["poisson-count-f64"], particles=(8, 8, 8, 8), events=(20, 40, 30, 10),
                              exponents=EXPONENTS["cuda"]))
    reqs = [RunRequest(p.problem, p.events, p.particles, p.max_steps, p.seed) for p in sw.points]
    res = run_batched(reqs, "cpu")
    assert not any(r.info["buffer_overflows"] for r in res)
    assert sum(r["particle_steps"] for r in rounds) == sum(r.particle_steps for r in res)
    assert max(r["runs"] for r in rounds) == 4 and min(r["runs"] for r in rounds) >= 1
    assert len(rounds) == max(r.info["launches"] for r in res)  # one batch: a round per launch of the longest
    # rounds follow each other on the one thread that launches: each starts after the last ended
    ends = [r["t0"] + r["wall_s"] for r in rounds]
    assert all(b["t0"] >= e for b, e in zip(rounds[1:], ends, strict=False))


def test_cuda_runs_of_up_to_2_20_particles_take_equal_steps_per_launch():
    """So that a launch of a CUDA batch does not wait on a few runs' threads (the steps a run
    takes per launch are those of its run alone)."""
    from escape.simulate import _default_steps_per_launch as spl

    assert {spl("cuda:0", n) for n in (1, 16, 4096, 2**14, 2**17, 2**20)} == {2**14}
    assert spl("cuda:0", 2**22) == 2**12 and spl("cuda:0", 2**30) == 100  # 2^34 particle-steps, at least 100
    assert (spl("cpu", 16), spl("cpu", 1024), spl("cpu", 2**20)) == (100_000, 2**14, 100)


def test_a_failed_archive_write_stops_the_batch_and_keeps_the_points_written(tmp_path, monkeypatch):
    """The batched sweep writes on a writer thread: the write of the second finished point fails
    (a full disk, say); the error reaches the caller, the batch stops at the next finished point,
    and the archive holds the points whose writes completed, each equal to the one-point-at-a-time
    sweep's run, and not the failed one."""
    from escape import archive as ar

    sw = parse_spec(spec_text(CASES["poisson-count-f64"], particles=(8, 8, 8, 8), events=(20, 40, 30, 10),
                              exponents=(1.5, 1.6, 1.7, 1.2)))
    ref = tmp_path / "ref.h5"
    run_sweep(sw, ref, device="cpu", progress=False, batch=False)
    real, calls = ar.append_run, []

    def failing(path, result, **kw):
        calls.append(kw["run_id"])
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        return real(path, result, **kw)

    monkeypatch.setattr(ar, "append_run", failing)
    out = tmp_path / "b.h5"
    with pytest.raises(OSError, match="No space left"):
        run_sweep(sw, out, device="cpu", progress=False, batch=True)
    monkeypatch.setattr(ar, "append_run", real)
    kept, want = _snapshot(out), _snapshot(ref)
    # the failed point is not there; every other write that was queued completed (finished
    # points are kept), each equal to the one-point path's run
    assert calls[1] not in kept and calls[0] in kept and sorted(kept) == sorted(set(calls) - {calls[1]})
    for rid in kept:
        assert kept[rid] == want[rid], rid


@pytest.mark.slow
def test_sweep_killed_mid_batch_resumes_to_the_same_archive(tmp_path):
    """SIGKILL once the batch's first point is archived (the others in flight): the archive holds
    the finished points, --resume runs the rest (batched), and every run equals the
    uninterrupted one-point-at-a-time sweep's. (~10 s alone on 2 cores: slow, as
    tests/sweep/test_sweep.py's kill-and-resume test of the one-point path.)"""
    # q00 finishes in a fraction of the others' launches
    text = spec_text(CASES["poisson-count-f32"], particles=(8, 32, 32, 32), events=(40, 20000, 20000, 20000),
                     exponents=(1.5, 2.0, 2.0, 1.8))
    spec = tmp_path / "k.toml"
    spec.write_text(text)
    ref = tmp_path / "ref.h5"
    run_sweep(parse_spec(text), ref, device="cpu", progress=False, batch=False)
    out = tmp_path / "k.h5"
    cmd = [*ESCAPE_CMD, "sweep", str(spec), "--out", str(out), "--device", "cpu", "--no-progress", "--batch"]
    kill_once_a_run_is_archived(cmd, out, wait_s=300)
    before = {rid: v for rid, v in _snapshot(out).items()}
    assert 1 <= len(before) < 4 and "q00" in before
    r = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert f"{4 - len(before)} point(s) run, {len(before)} already complete" in r.stdout
    after, reference = _snapshot(out), _snapshot(ref)
    assert sorted(after) == sorted(reference) == ["q00", "q01", "q02", "q03"]
    for rid in before:
        assert after[rid] == before[rid]
    for rid in reference:
        assert after[rid] == reference[rid], rid
