"""The analysis reads summaries without escape times, and keeps a sweep's theory in the cache."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from test_figures import SPEC, _points  # two groups, both signs, two points each

from escape import _cache, archive
from escape.analysis import sweep_theory
from escape.sweep import parse_spec, run_sweep


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    path = str(tmp_path_factory.mktemp("cache") / "small.h5")
    sweep = parse_spec(SPEC.format(points=_points()))
    run_sweep(sweep, path, device="cpu", progress=False)
    return sweep, path


def test_read_runs_without_times_equals_read_run(small):
    """``read_runs(times=False)``: every field of ``read_run`` but the escape times, in one open."""
    _, path = small
    ids = archive.list_runs(path)
    fast = archive.read_runs(path, times=False)
    assert list(fast) == ids
    for rid in ids:
        full = archive.read_run(path, rid)
        r = fast[rid]
        assert r.escape_times is None and len(full.escape_times) == full.events > 0
        for k in ("mean_time", "stderr", "naive_mean", "events", "censored", "particle_steps", "wall_s",
                  "device", "seed", "particles", "status", "info"):
            assert getattr(r, k) == getattr(full, k), k
        assert r.problem == full.problem
    both = archive.read_runs(path, ids[:1])
    np.testing.assert_array_equal(both[ids[0]].escape_times, archive.read_run(path, ids[0]).escape_times)


def test_sweep_theory_is_solved_once_then_read_from_the_cache(small, monkeypatch, tmp_path):
    """The second call solves nothing (the solver made to fail would show), returns the same
    numbers, and the entry names the theory's code: another code digest is a miss."""
    sweep, _ = small
    monkeypatch.setenv("ESCAPE_CACHE_DIR", str(tmp_path))
    order = sorted(sweep.groups)
    first = sweep_theory(sweep, order)
    files = list((tmp_path / "sweep_theory").glob("*.json"))
    assert len(files) == 1
    assert {g: sorted(d) for g, d in first.items()} == {g: [-1, 1] for g in order}
    # the r = 0.3, I = 0.015 actions of docs/results.md's precision table (all, third), 4 decimals
    r03 = first["ratio-r0.300"]
    got = [round(r03[s][m]["S_over_dU"], 4) for s in (1, -1) for m in ("all", "3")]
    assert got == [0.9710, 0.9729, 1.0282, 1.0307]

    from escape import wkb

    class Broken:
        def __init__(self, *a, **k):
            raise AssertionError("solved again")

    monkeypatch.setattr(wkb, "ActionChain", Broken)
    second = sweep_theory(sweep, order)
    assert json.dumps(second, sort_keys=True) == json.dumps(first, sort_keys=True)
    monkeypatch.setattr(_cache, "code_digest", lambda: "another code")
    with pytest.raises(AssertionError, match="solved again"):
        sweep_theory(sweep, order)


def test_cache_off_and_unwritable_cache_are_no_errors(small, monkeypatch, tmp_path):
    """``ESCAPE_CACHE_DIR=off`` stores nothing; a cache directory that is a file is skipped."""
    monkeypatch.setenv("ESCAPE_CACHE_DIR", "off")
    assert _cache.cache_dir() is None and _cache.load("k", "x") is None
    _cache.store("k", "x", 1)
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    monkeypatch.setenv("ESCAPE_CACHE_DIR", str(blocker))
    _cache.store("k", "x", {"S": math.nan})  # no exception
    assert _cache.load("k", "x") is None
    monkeypatch.setenv("ESCAPE_CACHE_DIR", str(tmp_path / "ok"))
    _cache.store("k", "x", {"S": math.nan, "n": 3})
    got = _cache.load("k", "x")
    assert math.isnan(got["S"]) and got["n"] == 3 and _cache.load("k", "y") is None
