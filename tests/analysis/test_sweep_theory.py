"""The theory shipped with the package (escape/data/sweep_theory.json), the parallel solve and
the fast summary reader of the analysis."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from escape import _cache, archive
from escape._jobs import run_jobs
from escape.analysis import sweep_theory, walk_order, wkb_actions
from escape.analysis._theory import (
    _entries,
    _from_json,
    _shipped_file,
    _solve,
    _to_json,
    shipped_entry,
    shipped_key,
)
from escape.sweep import load_spec, parse_spec

ROOT = Path(__file__).resolve().parents[2]
QUICK = ROOT / "scripts" / "paper_quick.toml"
#: The specs whose theory the package ships (scripts/sweep_theory.py writes the file).
SHIPPED = ("paper_quick.toml", "paper.toml", "precision.toml")


class _Broken:
    def __init__(self, *a, **k):
        raise AssertionError("solved")


@pytest.fixture
def no_solver(monkeypatch, tmp_path):
    """An empty user cache and a solver that fails if called (in forked workers too)."""
    from escape import wkb

    monkeypatch.setenv("ESCAPE_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(wkb, "ActionChain", _Broken)


@pytest.mark.data
@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_file_holds_the_committed_specs(name):
    """Each committed spec has its entry, under the key of its problems (a spec edited without
    rerunning scripts/sweep_theory.py fails here), with every group of the analysis's walk."""
    sweep = load_spec(ROOT / "scripts" / name)
    if name != "paper_quick.toml" and not any(e.get("sweep") == sweep.name for e in _shipped_file().values()):
        pytest.skip(f"{name}: not shipped yet (python scripts/sweep_theory.py scripts/{name})")
    order = walk_order(sweep)
    key = shipped_key(_entries(sweep, order))
    hits = [e for e in _shipped_file().values() if e["key"] == key]
    assert len(hits) == 1, f"{name}: rerun python scripts/sweep_theory.py scripts/{name}"
    assert list(hits[0]["theory"]) == order  # in the analysis's order, as solved
    for gid, th in hits[0]["theory"].items():
        signs = {int(s) for s in th}
        assert signs == {p.problem.sign for p in sweep.points if p.group == gid}, gid
        assert all(sorted(t) == ["3", "all"] for t in th.values())
    # in the order a solve gives (signs + then -, modes all then 3): the analysis's output order
    assert json.dumps(_to_json(_from_json(hits[0]["theory"]))) == json.dumps(hits[0]["theory"])


def test_shipped_theory_is_read_without_solving_and_equals_a_fresh_solve(no_solver, monkeypatch):
    """The quick spec's theory comes from the package (no solve, an empty user cache, nothing
    written there); its groups outside the Poisson scan are single solves, and a fresh
    ``wkb_actions`` of the r = 0.3 group gives the same floats."""
    sweep = load_spec(QUICK)
    got = sweep_theory(sweep, walk_order(sweep))
    assert sorted(got) == sorted(sweep.groups)
    assert not (Path(_cache.cache_dir()) / "sweep_theory").exists()
    # the r = 0.3, I = 0.015 actions of docs/results.md's precision table (all, third), 4 decimals
    r03 = got["ratio-r0.300"]
    assert [round(r03[s][m]["S_over_dU"], 4) for s in (1, -1) for m in ("all", "3")] == [
        0.9710, 0.9729, 1.0282, 1.0307]
    monkeypatch.undo()  # the real solver again
    for s in (1, -1):
        p = next(p for p in sweep.points if p.group == "ratio-r0.300" and p.problem.sign == s)
        fresh = wkb_actions(p.problem)
        for m in ("all", "3"):
            assert fresh[m]["S"] == r03[s][m]["S"] and fresh[m]["exists"] == r03[s][m]["exists"]
            assert str(fresh[m]["status"]) == r03[s][m]["status"]


@pytest.mark.parametrize("edit", [("alpha = 0.5", "alpha = 0.45"), ("b = 0.4965}", "b = 0.4966}"),
                                  ("current = 0.015\n", "current = 0.0151\n")])
def test_a_spec_of_other_problems_does_not_read_the_shipped_theory(no_solver, edit):
    """Another damping, potential or one group's noise changes the key: the shipped entry is not
    used, so the (failing) solver is called."""
    text = QUICK.read_text()
    assert edit[0] in text
    sweep = parse_spec(text.replace(edit[0], edit[1]))
    with pytest.raises(AssertionError, match="solved"):
        sweep_theory(sweep, walk_order(sweep), workers=1)


def test_the_shipped_key_names_the_theory_version(no_solver, monkeypatch):
    from escape.analysis import _theory

    sweep = load_spec(QUICK)
    monkeypatch.setattr(_theory, "THEORY_VERSION", _theory.THEORY_VERSION + 1)
    with pytest.raises(AssertionError, match="solved"):
        sweep_theory(sweep, walk_order(sweep), workers=1)


def _double(x):
    return 2 * x


def _fail(x):
    raise ValueError(f"bad {x}")


def test_run_jobs_keeps_the_order_and_raises_a_jobs_error():
    jobs = [(_double, (i,)) for i in range(7)]
    assert run_jobs(jobs, 3) == run_jobs(jobs, 1) == [2 * i for i in range(7)]
    with pytest.raises(ValueError, match="bad 2"):
        run_jobs([(_double, (1,)), (_fail, (2,))], 2)


def _nested(n):
    return run_jobs([(_double, (i,)) for i in range(n)], 2)


def test_run_jobs_inside_a_pool_worker_runs_serially():
    """A worker of a process pool (daemonic: no children allowed) gets its results too."""
    import multiprocessing

    with multiprocessing.get_context("fork").Pool(1) as pool:
        assert pool.apply(_nested, (3,)) == [0, 2, 4]


def _tiny_figure(out):
    """A small figure through the figures' own save (PNG), with mathtext as theirs have."""
    import escape.figures as F  # noqa: N812

    fig, ax = F._plt().subplots(figsize=(2, 1.5))
    ax.plot([0, 1, 2], [1, 0.5, 2], "-o", label=r"$S_+/\Delta U$")
    ax.legend()
    return F._save(fig, out, "tiny", ("png",))


def test_a_figure_drawn_in_a_worker_is_the_same_file(tmp_path):
    """A figure drawn by forked workers (as ``draw_result`` draws them) and here: the same PNG."""
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    _tiny_figure(tmp_path)  # matplotlib imported here first, as draw_result does before forking
    run_jobs([(_tiny_figure, (a,)), (_tiny_figure, (b,))], 2)
    here = (tmp_path / "tiny.png").read_bytes()
    assert (a / "tiny.png").read_bytes() == (b / "tiny.png").read_bytes() == here


def test_read_summaries_equals_read_runs(tmp_path):
    """``read_summaries``: the uuid (``run_uuids``) and the summary numbers (``read_runs``) of
    every complete run, and nothing of an incomplete one."""
    from escape.result import SimulationResult

    path = str(tmp_path / "a.h5")
    points = load_spec(QUICK).points
    for i, n in enumerate((3, 5)):
        t = np.arange(1.0, n + 1.0)
        r = SimulationResult(problem=points[i].problem, escape_times=t, mean_time=float(t.mean()) + i,
                             stderr=0.25 + i, naive_mean=float(t.mean()), events=n, censored=2 + i,
                             particle_steps=1000 * (i + 1), wall_s=0.5 * i, device="cpu", seed=i, particles=4)
        archive.append_run(path, r, run_id=f"p{i}")
    import h5py

    with h5py.File(path, "a") as f:  # a run whose write never finished
        f["runs"].copy("p0", "p2")
        f["runs/p2"].attrs["status"] = "writing"
    got = archive.read_summaries(path)
    assert list(got) == archive.list_runs(path) == ["p0", "p1"]
    full = archive.read_runs(path, times=False)
    uuids = archive.run_uuids(path)
    for rid, s in got.items():
        assert s.uuid == uuids[rid]
        for k in ("mean_time", "stderr", "naive_mean", "events", "censored", "particle_steps", "wall_s"):
            v, w = getattr(s, k), getattr(full[rid], k)
            assert v == w and type(v) is type(w), k


@pytest.mark.slow
@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_theory_equals_a_fresh_parallel_solve(name):
    """Every shipped entry is what the code solves now (the file is stale otherwise: rerun
    scripts/sweep_theory.py); solved by two workers, so the parallel solve is checked too (quick
    spec ~15 s of CPU; the paper spec minutes)."""
    sweep = load_spec(ROOT / "scripts" / name)
    digest, entry = shipped_entry(sweep, walk_order(sweep), workers=2)
    shipped = _shipped_file().get(digest)
    if shipped is None and name != "paper_quick.toml":
        pytest.skip(f"{name}: not shipped yet")
    assert shipped["key"] == entry["key"]
    assert json.dumps(shipped["theory"]) == json.dumps(entry["theory"])


def test_parallel_and_serial_solves_agree_on_a_small_spec():
    """``_solve`` by two workers (one per mode) and here: the same numbers (the first group of the
    quick spec's Poisson scan, s = +1; the slow test above checks whole specs)."""
    sweep = load_spec(QUICK)
    order = [g for g in walk_order(sweep) if g.startswith("poisson-")][:1]
    entries = [e for e in _entries(sweep, order) if e[1] == 1]
    assert json.dumps(_solve(entries, 2), default=str) == json.dumps(_solve(entries, 1), default=str)
