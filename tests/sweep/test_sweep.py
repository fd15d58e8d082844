"""Sweep specs (validation, generators, seeds) and the sweep runner on the real simulator (CPU)."""

import json
import math
import signal
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from helpers import ESCAPE_CMD, kill_once_a_run_is_archived

from escape import archive
from escape.analysis import analyze
from escape.problem import Problem
from escape.sweep import (
    FALLBACK_FACTOR,
    REF_EXPONENT_MAX,
    THETA0,
    ChainedAction,
    ScanPlan,
    build_spec,
    estimate_cost,
    estimate_T,
    fig2_scan,
    gauss_scan,
    gpu_particles,
    load_spec,
    paper_quick_spec,
    paper_spec,
    parse_spec,
    point_seed,
    poisson_scan,
    ratio_scan,
    run_sweep,
    spec_from_dict,
    to_toml,
)
from escape.timescales import default_min_time

DU = 0.0017


def fake_action(p: Problem) -> float:
    """A sign- and ratio-dependent stand-in for the WKB action (grids differ per sign)."""
    return 2 * p.alpha * p.delta_U * (1.0 - 0.2 * p.sign * p.ratio)


# ------------------------------------------------------------------------------ generators
def _constants(p: Problem) -> tuple:
    """The paper's constants C1..C4 (its Eq. 21): alpha D/theta, lam Lambda, lam/theta, theta Lambda."""
    return (p.alpha * p.D / p.theta, p.lam * p.rate, p.lam / p.theta, p.theta * p.rate)


@pytest.mark.parametrize("which", ["fig2", "ratio", "poisson", "gauss"])
def test_generated_scans_are_constrained(which):
    if which == "fig2":
        parts = fig2_scan(events=100, exponents=(1.0, 2.0, 4.0, 8.0), action=fake_action)
    elif which == "ratio":
        parts = ratio_scan(events=100, exponents=(2.0, 3.5, 5.0), action=fake_action)
    elif which == "poisson":
        parts = poisson_scan(events=100, exponents=(2.0, 3.5, 5.0), inv_currents=(1.0, 20.0, 100.0),
                             action=fake_action)
    else:
        parts = gauss_scan(events=100, exponents=(2.0, 3.0, 4.0), action=fake_action)
    sweep = spec_from_dict(build_spec("t", 1, [parts]))
    # Through TOML and back: the problems are the same to the last bit.
    again = parse_spec(to_toml(build_spec("t", 1, [parts])))
    assert [p.problem for p in again.points] == [p.problem for p in sweep.points]
    by = {}
    for p in sweep.points:
        by.setdefault((p.group, p.problem.sign), []).append(p.problem)
    assert len(by) >= 2 if which != "gauss" else len(by) == 1
    for (gid, _sign), probs in by.items():
        assert len(probs) >= 3
        c0 = _constants(probs[0])
        thetas = [q.theta for q in probs]
        assert max(thetas) / min(thetas) > 1.4  # theta really varies
        for q in probs[1:]:
            for a, b in zip(c0, _constants(q), strict=True):
                assert a == pytest.approx(b, rel=1e-12, abs=1e-300)
        # The exponents S_s/theta of the grid are the requested ones (reference point aside).
        S = fake_action(probs[0])
        e = sorted(S / q.theta for q in probs)
        if which == "ratio":
            g = sweep.groups[gid]
            assert g.theta_ref == 0.00042
            # I = r theta0 / lam0, lam/theta = 0.0084/0.00042 = 20 for every r.
            assert probs[0].current == pytest.approx(probs[0].ratio / 20, rel=1e-12)
            if probs[0].ratio > 0:
                assert probs[0].lam / probs[0].theta == pytest.approx(20.0, rel=1e-12)
            assert e[0] == pytest.approx(2.0, rel=1e-12) and e[-1] == pytest.approx(5.0, rel=1e-12)
        if which == "poisson":
            assert probs[0].ratio == 1.0 and probs[0].D == 0.0
            inv = sweep.groups[gid].meta["inv_current"]
            assert probs[0].lam / probs[0].theta == pytest.approx(inv, rel=1e-12)
        if which == "fig2":
            assert probs[0].ratio == pytest.approx(0.3, rel=1e-12)
            assert probs[0].current == pytest.approx(0.015, rel=1e-12)


def test_reference_points_sit_at_theta_ref_for_both_signs():
    groups, pts = ratio_scan(events=10, exponents=(2.0, 3.0), ratios=(0.5,), action=fake_action)
    sw = spec_from_dict(build_spec("t", 1, [(groups, pts)]))
    refs = [p for p in sw.points if math.isclose(p.problem.theta, 0.00042, rel_tol=1e-12)]
    assert sorted(p.problem.sign for p in refs) == [-1, 1]
    # Reference exponents S/theta_ref = 4.05 * (1 -+ 0.1) lie outside [2, 3]: shown, not fitted.
    assert not any(p.fit for p in refs)


def test_scan_without_action_over_estimates_from_the_last_action_found():
    # A stand-in action with no solution for s = -1 beyond 1/I = 50: those groups' grids use
    # FALLBACK_FACTOR times the 1/I = 50 action (an over-estimate), recorded as the source.
    def action(p):
        if p.sign < 0 and p.lam / p.theta > 50.5:
            return None
        return fake_action(p) * (1 + p.lam / p.theta / 100)

    groups, pts = poisson_scan(events=10, exponents=(2.0, 4.0), inv_currents=(20.0, 50.0, 100.0, 120.0),
                               action=action)
    s50 = groups["poisson-invI50"]["meta"]["S_grid_minus"]
    assert groups["poisson-invI50"]["meta"]["S_grid_minus_source"] == "action"
    for inv in (100, 120):
        meta = groups[f"poisson-invI{inv}"]["meta"]
        assert meta["S_grid_minus_source"] == "fallback"
        assert meta["S_grid_minus"] == FALLBACK_FACTOR * s50
        assert meta["S_grid_plus_source"] == "action"
    assert FALLBACK_FACTOR > 1  # over-estimate, never under
    # Reference points only where T at theta_ref is in reach (S/theta_ref <= REF_EXPONENT_MAX).
    ids = {p["id"] for p in pts}
    for gid, g in groups.items():
        e_ref = g["meta"]["S_grid_minus"] / 0.00042
        assert (f"{gid}-mref" in ids) == (e_ref <= REF_EXPONENT_MAX)
        assert ("ref_skipped_minus" in g["meta"]) == (e_ref > REF_EXPONENT_MAX)
    assert "poisson-invI120-mref" not in ids and "poisson-invI20-mref" in ids


def test_large_action_grid_moves_to_keep_the_fit_window_below_theta_dU():
    # S-/dU = 4 > fit_from / min_dU_over_theta = 8/3: the s = -1 grid moves up by
    # 1.5 * 4 - 4 = 2 in S/theta, so its first fitted point sits at dU/theta = 1.5; the s = +1
    # grid (S+/dU = 0.9) is unchanged.
    from escape.sweep._plans import _mark_fit_window

    def action(p):
        return (4.0 if p.sign < 0 else 0.9) * p.delta_U

    grid = (2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0)
    spec = build_spec("t", 1, [poisson_scan(events=10, exponents=grid, inv_currents=(50.0,), action=action,
                                            min_dU_over_theta=1.5, fit_from=4.0)])
    _mark_fit_window(spec, "poisson-invI50", 4.0)
    sw = spec_from_dict(spec)
    meta = sw.groups["poisson-invI50"].meta
    assert meta["exponent_shift_minus"] == pytest.approx(2.0, rel=1e-12)
    assert "exponent_shift_plus" not in meta
    for sign, S_dU, shift in ((-1, 4.0, 2.0), (1, 0.9, 0.0)):
        pts = [p for p in sw.points if p.problem.sign == sign and not p.id.endswith("ref")]
        e = sorted(S_dU * p.problem.delta_U / p.problem.theta for p in pts)
        assert e == pytest.approx([x + shift for x in grid], rel=1e-12)
        fitted = [p.problem.delta_U / p.problem.theta for p in pts if p.fit]
        assert len(fitted) == 5
        assert min(fitted) == pytest.approx(1.5 if sign < 0 else 4.0 / 0.9, rel=1e-12)


@pytest.mark.slow  # 23 s: a WKB continuation
def test_chained_action_continues_the_orbit_where_the_single_point_solve_fails():
    # s = -1, pure Poisson: the single-point WKB solve finds no connection at 1/I = 100; the
    # chained action continues the 1/I = 90 orbit there. Its S/(2 alpha dU) = 3.82 lies within
    # 2 % of the full GPU run's fit, 3.86 (docs/results.md), and the 1/I = 90 value is unchanged.
    from escape import wkb

    def problem(inv):
        return Problem.from_groups(0.00042, 1.0, 1.0 / inv, sign=-1, alpha=0.5)  # the paper's cubic

    assert not wkb.action(wkb.WKBParams.from_problem(problem(100.0)), cumulants="all").exists
    chain = ChainedAction()
    s90, s100 = chain(problem(90.0)), chain(problem(100.0))
    du2 = 2 * 0.5 * problem(90.0).delta_U
    assert s90 == pytest.approx(wkb.action(wkb.WKBParams.from_problem(problem(90.0))).S, rel=1e-12)
    assert s90 / du2 == pytest.approx(2.447, abs=0.01)
    assert s100 / du2 == pytest.approx(3.86, rel=0.02)


@pytest.mark.data
def test_paper_specs_on_disk_match_generators_and_cost():
    root = Path(__file__).resolve().parents[2] / "scripts"
    full, quick = load_spec(root / "paper.toml"), load_spec(root / "paper_quick.toml")
    assert min(p.events for p in full.points) >= 20000
    assert min(p.particles for p in full.points) == 2**12  # paper_spec's floor (batched on a GPU)
    assert {g.scan for g in full.groups.values()} == {"fig2", "ratio", "poisson"}
    assert "gauss" in {g.scan for g in quick.groups.values()}
    # All seeds distinct (uint32 collisions among ~400 ids would have probability ~2e-5).
    for sw in (full, quick):
        seeds = [p.seed for p in sw.points]
        assert len(set(seeds)) == len(seeds)
    # The quick spec's estimated cost fits the 10-minute CPU budget at a pessimistic 1e7 steps/s.
    assert estimate_cost(quick)["total"] < 600 * 1e7


@pytest.mark.data
def test_transition_spec_on_disk_is_its_generator_and_matches_the_committed_runs():
    import importlib.util

    root = Path(__file__).resolve().parents[2]
    mod_spec = importlib.util.spec_from_file_location("make_specs", root / "scripts" / "make_specs.py")
    make_specs = importlib.util.module_from_spec(mod_spec)
    mod_spec.loader.exec_module(make_specs)
    disk = load_spec(root / "scripts" / "transition_s_minus.toml")
    gen = spec_from_dict(make_specs.transition_spec())
    assert [(p.id, p.problem, p.seed, p.events) for p in disk.points] == \
        [(p.id, p.problem, p.seed, p.events) for p in gen.points]
    # the exported runs of docs/results.md item 5 are runs of these points (problem and seed)
    runs = json.load(open(root / "docs" / "data" / "transition_s_minus.json"))["runs"]
    assert set(runs) == {p.id for p in disk.points}
    for p in disk.points:
        assert Problem.from_dict(runs[p.id]["problem"]) == p.problem and runs[p.id]["seed"] == p.seed
        assert runs[p.id]["events"] >= p.events
    dU_theta = sorted({round(p.problem.delta_U / p.problem.theta, 9) for p in disk.points})
    assert dU_theta == pytest.approx([0.8, 0.9, 1.0, 1.1, 1.2, 1.3], rel=1e-6)


@pytest.mark.data
@pytest.mark.parametrize(("parent", "summaries"), [("precision", "precision_gpu_summaries.json"),
                                                   ("precision_dt", "precision_dt_gpu_summaries.json"),
                                                   ("laws_gpu", "laws_gpu_summaries.json")])
def test_rest_specs_are_the_points_their_gpu_run_missed(parent, summaries):
    """scripts/<parent>_rest.toml holds the points of scripts/<parent>.toml that a GPU run
    (2026-12-21 for the precision specs, 2026-12-22 for the laws) did not reach, unchanged (ids,
    seeds, problems, targets, budgets: the runs are the ones the full spec would have made), and
    with the committed summaries it covers the spec (true also once the rest's summaries are
    merged into them)."""
    root = Path(__file__).resolve().parents[2]
    full = load_spec(root / "scripts" / f"{parent}.toml")
    rest = load_spec(root / "scripts" / f"{parent}_rest.toml")
    done = set(json.loads((root / "docs" / "data" / summaries).read_text())["runs"])
    by_id = {p.id: p for p in full.points}
    assert (rest.name, rest.seed) == (full.name, full.seed)
    assert rest.points and all(p.canonical() == by_id[p.id].canonical() for p in rest.points)
    assert {p.id for p in rest.points} | done >= set(by_id)
    assert {g for g in rest.groups} <= set(full.groups)


@pytest.mark.data
def test_laws_core_spec_is_the_cheap_part_of_the_laws_spec():
    """scripts/laws_gpu_core.toml is scripts/laws_gpu.toml's reference points and S/theta <= 11
    (indices 00-08 of each sign), unchanged, r = 0.6 first; the indices it leaves out are the two
    most expensive of every sign and cost more than twice what it keeps."""
    import re

    from escape.sweep import estimate_cost

    root = Path(__file__).resolve().parents[2]
    full = load_spec(root / "scripts" / "laws_gpu.toml")
    core = load_spec(root / "scripts" / "laws_gpu_core.toml")
    by_id = {p.id: p for p in full.points}
    assert (core.name, core.seed) == (full.name, full.seed)
    assert all(p.canonical() == by_id[p.id].canonical() for p in core.points)
    index = {i: re.search(r"-[pm](\d\d)$", i) for i in by_id}
    kept = {i for i, m in index.items() if m is None or int(m.group(1)) <= 8}
    assert {p.id for p in core.points} == kept and len(kept) == 200
    r = [float(p.group.rsplit("-r", 1)[1]) for p in core.points]
    assert r == sorted(r) and r[0] == 0.6 and r[-1] == 1.0
    assert estimate_cost(full)["total"] > 3 * estimate_cost(core)["total"]


@pytest.mark.data
@pytest.mark.parametrize("name", ["precision", "precision_dt", "transition_s_minus_gpu", "laws_gpu",
                                  "laws_cpu"])
@pytest.mark.slow  # 17 s: each spec's generator with its WKB actions
def test_gpu_specs_on_disk_are_their_generators(name):
    """The GPU specs of the precision and transition issues are what scripts/make_specs.py writes
    (ids, problems, seeds, escape targets, particles, budgets), and their windows are as stated."""
    import importlib.util

    root = Path(__file__).resolve().parents[2]
    mod_spec = importlib.util.spec_from_file_location("make_specs", root / "scripts" / "make_specs.py")
    make_specs = importlib.util.module_from_spec(mod_spec)
    mod_spec.loader.exec_module(make_specs)
    disk = load_spec(root / "scripts" / f"{name}.toml")
    gen = spec_from_dict(make_specs.SPECS[name][0]())
    key = [(p.id, p.seed, p.events, p.particles) for p in disk.points]
    assert key == [(p.id, p.seed, p.events, p.particles) for p in gen.points]
    # The problems agree to rounding: their noise comes through WKB actions (solve_bvp, LAPACK),
    # whose last bits depend on the CPU that runs them (an AMD host regenerates some D, lam and
    # rate 1-2 ulp apart from the committed files). Names, law and sign are exact.
    for d, g in zip(disk.points, gen.points, strict=True):
        dd, gd = d.problem.to_dict(), g.problem.to_dict()
        assert {k: v for k, v in dd.items() if not isinstance(v, float)} == \
            {k: v for k, v in gd.items() if not isinstance(v, float)}, d.id
        assert {k: v for k, v in dd.items() if isinstance(v, float)} == \
            pytest.approx({k: v for k, v in gd.items() if isinstance(v, float)}, rel=1e-13, abs=0.0), d.id
    # The step budgets (20-30 times the estimated cost, guards against runaway points) were
    # written with the cost model's former start-up lag of 25 time units; the model now takes
    # escape.timescales.transient_time (27.4 for the paper's cubic), which raises them by at
    # most 2.5e-5 (relative). The committed files are kept (their digests name their archives).
    assert [p.max_steps for p in disk.points] == pytest.approx([p.max_steps for p in gen.points], rel=1e-4)
    # (never lower than the model's, to the rounding of the actions above)
    assert all(d.max_steps <= g.max_steps * (1 + 1e-12) for d, g in zip(disk.points, gen.points, strict=True))
    if name == "precision":
        for gid, g in disk.groups.items():
            for sign, tag in ((1, "plus"), (-1, "minus")):
                pts = [p for p in disk.points if p.group == gid and p.problem.sign == sign
                       and not p.id.endswith("ref")]
                expo = sorted(g.meta[f"S_grid_{tag}"] / p.problem.theta for p in pts)
                assert expo == pytest.approx(list(range(3, 14)), rel=1e-9), (gid, sign)
                assert all(p.events >= (50000 if p.problem.theta * 12.000001 >= g.meta[f"S_grid_{tag}"]
                                        else 10000) for p in pts)
    if name == "transition_s_minus_gpu":
        window = sorted({round(p.problem.delta_U / p.problem.theta, 9) for p in disk.points})
        assert window == pytest.approx([1.5 + 0.125 * k for k in range(7)], rel=1e-6)
        assert {p.problem.sign for p in disk.points} == {-1} and min(p.events for p in disk.points) >= 20000
    if name == "laws_gpu":
        # Each law of LAWS_GPU at (r, I) = (0.6, 0.03) and (1, 0.05), both signs, S/theta = 3..13
        # of the law's own all-cumulant action, the law and shape in every point and group meta.
        from escape import wkb

        assert len(disk.groups) == 10 and len(disk) == 240
        seen = set()
        for gid, g in disk.groups.items():
            law = g.meta.get("law", "poisson")
            shape = g.meta.get("back_ratio", g.meta.get("transmission", 0.0))
            seen.add((law, shape, g.meta["ratio"], g.meta["current"]))
            for sign, tag in ((1, "plus"), (-1, "minus")):
                pts = [p for p in disk.points if p.group == gid and p.problem.sign == sign]
                assert {(p.problem.law, p.problem.noise.shape) for p in pts} == {(law, shape)}
                prob = next(p.problem for p in pts if p.id.endswith("ref"))
                assert prob.theta == pytest.approx(THETA0, rel=1e-12)
                S = wkb.action(wkb.WKBParams.from_problem(prob), cumulants="all").S
                assert g.meta[f"S_grid_{tag}"] == pytest.approx(S, rel=1e-6)
                expo = sorted(S / p.problem.theta for p in pts if not p.id.endswith("ref"))
                assert expo == pytest.approx(list(range(3, 14)), rel=1e-6), (gid, sign)
        assert seen == {(law, shape, r, i) for law, shape in (("poisson", 0.0), ("bipoisson", 0.5),
                                                               ("exponential", 0.0), ("binomial", 0.3),
                                                               ("binomial", 0.7))
                        for r, i in ((0.6, 0.03), (1.0, 0.05))}
    if name == "laws_cpu":
        # the same laws at (r, I) = (1, 0.05), both signs, S/theta = 3..7 of each law's own action
        from escape import wkb

        assert len(disk.groups) == 5 and len(disk) == 50 and min(p.events for p in disk.points) == 20000
        for gid, g in disk.groups.items():
            for sign, tag in ((1, "plus"), (-1, "minus")):
                pts = [p for p in disk.points if p.group == gid and p.problem.sign == sign]
                S = wkb.action(wkb.WKBParams.from_problem(pts[0].problem), cumulants="all").S
                assert g.meta[f"S_grid_{tag}"] == pytest.approx(S, rel=1e-6)
                assert sorted(S / p.problem.theta for p in pts) == pytest.approx([3, 4, 5, 6, 7], rel=1e-6)


def test_scan_plan_normalises_its_fields_and_refuses_conflicts():
    p = ScanPlan("g", "gauss", 0.0, 0.5, np.array([2, 3]), 10)
    assert p.current is None and p.exponents == (2.0, 3.0) and p.signs == (1, -1)
    assert all(type(e) is float for e in p.exponents)
    with pytest.raises(ValueError, match="not both"):
        ScanPlan("g", "gauss", 0.0, None, (2.0,), 10, max_steps=100, budget_factor=2.0)
    with pytest.raises(ValueError, match="particles"):
        ScanPlan("g", "gauss", 0.0, None, (2.0,), 10, particles="cpu")
    with pytest.raises(ValueError, match="no exponents"):
        ScanPlan("g", "gauss", 0.0, None, (), 10)


@pytest.mark.parametrize("law, shape, raw", [
    ("bipoisson", {"back_ratio": 0.5}, {"rate_back"}),
    ("exponential", {}, set()),
    ("binomial", {"transmission": 0.3}, {"transmission"}),
])
def test_scan_plan_with_a_law_round_trips_through_the_spec(law, shape, raw):
    from escape.noise import LAWS

    plan = ScanPlan("g", "laws", 0.6, 0.03, (3.0, 4.0), 10, theta_ref=THETA0, law=law, **shape)
    g, pts = plan.generate(action=lambda q: q.delta_U)
    assert g["meta"]["law"] == law and all(g["meta"][k] == v for k, v in shape.items())
    assert all(p["noise"] == law and all(p[k] == v for k, v in shape.items()) for p in pts)
    text = to_toml(build_spec("x", 7, [({"g": g}, pts)]))
    assert f'noise = "{law}"' in text
    for k, v in shape.items():
        assert f"{k} = {v!r}" in text
    sweep = parse_spec(text)
    assert [p.id for p in sweep.points] == ["g-p00", "g-p01", "g-pref", "g-m00", "g-m01", "g-mref"]
    for sp, d in zip(sweep.points, pts, strict=True):
        prob = sp.problem
        assert prob == Problem.from_groups(d["theta"], 0.6, 0.03, sign=prob.sign, law=law, **shape)
        assert prob.law == law and prob.theta == pytest.approx(d["theta"], rel=1e-12)
        assert prob.ratio == pytest.approx(0.6, rel=1e-12) and prob.current == pytest.approx(0.03, rel=1e-12)
        assert prob.rate_back == (0.5 * prob.rate if "rate_back" in raw else 0.0)
        assert prob.transmission == (0.3 if "transmission" in raw else 0.0)
    # The law and its shape are in the WKB groups (so the cost model's action is the law's).
    ref = sweep.point("g-pref").problem
    assert ref.wkb_groups["law"] == law and ref.wkb_groups["shape"] == shape.get(LAWS[law].shape_option, 0.0)


def test_scan_plan_poisson_writes_no_law():
    """``law="poisson"`` given or not: the same tables as before the laws (no noise, no shape)."""
    a = ScanPlan("g", "ratio", 0.3, 0.015, (2.0, 3.0), 10, theta_ref=THETA0)
    b = ScanPlan("g", "ratio", 0.3, 0.015, (2.0, 3.0), 10, theta_ref=THETA0, law="poisson")
    ga, pa = a.generate(action=lambda q: q.delta_U)
    assert (ga, pa) == b.generate(action=lambda q: q.delta_U)
    assert "law" not in ga["meta"] and not any({"noise", "back_ratio", "transmission"} & set(p) for p in pa)


@pytest.mark.parametrize("kw, msg", [
    ({"law": "gamma"},
     r"^scan 'g': law must be one of poisson, bipoisson, exponential, binomial, got 'gamma'$"),
    ({"law": "binomial"}, r"^scan 'g': law 'binomial': transmission must be given for the binomial law"),
    ({"law": "binomial", "transmission": 1.0}, r"^scan 'g': law 'binomial': transmission must be"),
    ({"law": "binomial", "transmission": 0.0}, r"^scan 'g': law 'binomial': transmission must be"),
    ({"law": "bipoisson"}, r"^scan 'g': law 'bipoisson': back_ratio must be given"),
    ({"law": "bipoisson", "back_ratio": 1.0}, r"^scan 'g': law 'bipoisson': back_ratio must be"),
    ({"law": "bipoisson", "back_ratio": -0.1}, r"^scan 'g': law 'bipoisson': back_ratio must be"),
    ({"transmission": 0.3}, r"^scan 'g': transmission belongs to law binomial \(got law poisson\)$"),
    ({"law": "bipoisson", "back_ratio": 0.5, "transmission": 0.3},
     r"^scan 'g': transmission belongs to law binomial \(got law bipoisson\)$"),
    ({"law": "exponential", "back_ratio": 0.5},
     r"^scan 'g': back_ratio belongs to law bipoisson \(got law exponential\)$"),
    ({"problem_fields": {"noise": "binomial", "transmission": 0.3}},
     r"^scan 'g': problem_fields \['noise', 'transmission'\] set the noise"),
    ({"problem_fields": {"law": "binomial"}}, r"^scan 'g': problem_fields \['law'\] set the noise"),
])
def test_scan_plan_refuses_bad_laws_and_shapes(kw, msg):
    with pytest.raises(ValueError, match=msg) as exc:
        ScanPlan("g", "laws", 0.6, 0.03, (3.0,), 10, **kw)
    assert "\n" not in str(exc.value)


def test_cost_model_takes_the_law_action():
    """``wkb_action`` and ``estimate_cost`` (a spec without ``meta.S_grid_*``) use the law's
    all-cumulant action, not Poisson's."""
    from escape import wkb
    from escape.sweep import wkb_action

    plan = ScanPlan("g", "laws", 1.0, 0.05, (6.0,), 1000, signs=(1,), particles=64, law="binomial",
                    transmission=0.7)
    g, pts = plan.generate()
    S = wkb.action(wkb.WKBParams.from_groups(THETA0, 1.0, 0.05, sign=1, law="binomial", shape=0.7),
                   cumulants="all").S
    S_poisson = wkb.action(wkb.WKBParams.from_groups(THETA0, 1.0, 0.05, sign=1), cumulants="all").S
    assert g["meta"]["S_grid_plus"] == pytest.approx(S, rel=1e-9) and abs(S / S_poisson - 1) > 0.1
    sweep = spec_from_dict(build_spec("x", 1, [({"g": g}, pts)]))
    assert wkb_action(sweep.points[0].problem) == pytest.approx(S, rel=1e-9)
    del g["meta"]["S_grid_plus"]  # the cost model must then solve the law's action itself
    bare = spec_from_dict(build_spec("x", 1, [({"g": g}, pts)]))
    with_meta = estimate_cost(sweep)["total"]
    assert estimate_cost(bare)["total"] == pytest.approx(with_meta, rel=1e-9)
    prob = sweep.points[0].problem
    assert with_meta == pytest.approx(1000 * estimate_T(prob, S) / prob.dt, rel=1e-9)


def test_scan_plan_places_its_grid_at_the_exponents_of_each_sign():
    # Action DeltaU: the grid is in DeltaU/theta; the reference point at theta_ref = 0.00042
    # (DeltaU/theta_ref = 4.05, outside [2, 3]) is shown, not fitted.
    plan = ScanPlan("g", "ratio", 0.3, 0.015, (2.0, 3.0), 10, theta_ref=THETA0, particles=8, max_steps=999,
                    problem_fields={"dt": 0.025}, meta={"note": "x"})
    g, pts = plan.generate(action=lambda q: q.delta_U)
    du = Problem.from_groups(THETA0, 0.3, 0.015).delta_U
    assert [p["id"] for p in pts] == ["g-p00", "g-p01", "g-pref", "g-m00", "g-m01", "g-mref"]
    assert [p["theta"] for p in pts] == [du / 2.0, du / 3.0, THETA0] * 2
    assert [p.get("fit", True) for p in pts] == [True, True, False] * 2
    assert all(p["particles"] == 8 and p["max_steps"] == 999 and p["dt"] == 0.025 and p["current"] == 0.015
               for p in pts)
    assert g["meta"] == {"ratio": 0.3, "current": 0.015, "note": "x", "S_grid_plus": du,
                         "S_grid_plus_source": "action", "S_grid_minus": du, "S_grid_minus_source": "action"}
    # The same plan twice gives the same tables (a plan is a value; generate keeps no state).
    assert plan.generate(action=lambda q: q.delta_U) == (g, pts)


def test_gpu_particles_is_the_nearest_power_of_two_within_bounds():
    p = Problem.from_groups(DU / 3.0, 0.0)  # the paper's cubic, Gaussian, DeltaU/theta = 3
    want = 2000 * estimate_T(p) / default_min_time(p)
    assert 32 < want < 64 and math.log2(want) > 5.5  # nearest power of two: 64
    assert gpu_particles(p, 2000, min_log2=0) == 64
    assert gpu_particles(p, 2000) == 2**14  # the lower bound
    assert gpu_particles(p, 2000 * 2**20) == 2**20  # the upper bound
    # a scan's floor: the paper spec's 2^12 (ScanPlan.particles_min_log2), the default 2^14
    for floor, want_n in ((12, 2**12), (14, 2**14)):
        plan = ScanPlan("g", "ratio", 0.0, None, (3.0,), 2000, signs=(1,), particles="gpu",
                        particles_min_log2=floor)
        assert plan.generate(action=lambda q: q.delta_U)[1][0]["particles"] == want_n


def test_generators_are_deterministic():
    a = to_toml(paper_quick_spec(action=fake_action))
    b = to_toml(paper_quick_spec(action=fake_action))
    assert a == b
    full = spec_from_dict(paper_spec(action=fake_action))
    assert len(full) > 100


# ------------------------------------------------------------------------------ validation
GOOD = """format = 1
[sweep]
name = "v"
seed = 3
[defaults]
events = 100
ratio = 0.3
current = 0.015
[groups.g]
scan = "fig2"
theta_ref = 0.0012
[[points]]
id = "a"
group = "g"
sign = "+"
theta = 0.0017
[[points]]
id = "b"
group = "g"
sign = "-"
theta = 0.0012
"""


def test_good_spec_parses():
    sw = parse_spec(GOOD)
    assert sw.ids() == ["a", "b"] and sw.seed == 3
    a = sw.point("a").problem
    assert (a.theta, a.ratio, a.current, a.sign) == pytest.approx((0.0017, 0.3, 0.015, 1), rel=1e-14)


@pytest.mark.parametrize("old,new,match", [
    ('theta = 0.0017', 'theta = 0.0017 x', r"TOML syntax error.*line 16"),
    ('theta = 0.0017', 'thetaa = 0.0017', r"point 'a' \(#1\): unknown field.*'thetaa'"),
    ('theta = 0.0017', 'theta = -0.0017', r"point 'a' \(#1\): field 'theta'"),
    ('theta = 0.0017', 'theta = "big"', r"point 'a' \(#1\): field 'theta'"),
    ('theta = 0.0012', 'theta = 0.0012\nratio = 1.5', r"point 'b' \(#2\): field 'ratio'"),
    ('sign = "+"', 'sign = "up"', r"point 'a' \(#1\): field 'sign'"),
    ('sign = "+"\n', '', r"point 'a' \(#1\): field 'sign' is missing"),
    ('events = 100', 'events = 0', r"point 'a' \(#1\): field 'events'"),
    ('events = 100', 'events = 2.5', r"field 'events' must be an integer"),
    ('id = "b"', 'id = "a"', r"point 'a' \(#2\): field 'id': duplicate"),
    ('id = "b"', 'id = "x/y"', r"field 'id'"),
    ('group = "g"\nsign = "-"', 'group = "h"\nsign = "-"', r"point 'b' \(#2\): field 'group': 'h'"),
    ('theta = 0.0012', 'theta = 0.0012\ncurrent = 0.02', r"group 'g'.*not a constrained theta scan: "
                                                        r"lam_over_theta"),
    ('theta = 0.0012', 'theta = 0.0012\nnoise = "bipoisson"\nback_ratio = 0.5',
     r"group 'g'.*not a constrained theta scan"),  # one law per group
    ('theta = 0.0012', 'theta = 0.0012\nD = 1.0', r"point 'b' \(#2\): give the noise either"),
    ('theta = 0.0012', 'theta = 0.0012\npotential = {name = "quartic"}', r"field 'potential'"),
    ('theta = 0.0012', 'theta = 0.0012\npotential = {name = "cubic", c = 1}', r"field 'potential'"),
    ('theta = 0.0012', 'theta = 0.0012\ndt = 0.9', r"point 'b' \(#2\): field 'dt'"),
    ('theta = 0.0012', 'theta = 0.0012\nparticles = -4', r"field 'particles'"),
    ('theta = 0.0012', 'theta = 0.0012\nfit = "yes"', r"field 'fit'"),
    ('theta = 0.0012', 'theta = 0.0012\nscheme = "euler"', r"field 'scheme'"),
    ('seed = 3', 'seed = -3', r"\[sweep\]: field 'seed'"),
    ('scan = "fig2"', 'scan = 4', r"group 'g': field 'scan'"),
    ('theta_ref = 0.0012', 'theta_ref = 0', r"group 'g': field 'theta_ref'"),
    ('events = 100', 'events = 100\nbogus = 1', r"\[defaults\]: unknown field.*'bogus'"),
])
def test_validation_errors_name_the_point_and_field(old, new, match):
    assert old in GOOD
    with pytest.raises(ValueError, match=match):
        parse_spec(GOOD.replace(old, new, 1), source="s.toml")


def test_validation_error_names_the_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text(GOOD.replace("events = 100", "events = 0"))
    with pytest.raises(ValueError, match=r"bad\.toml: point 'a'"):
        load_spec(p)


# ------------------------------------------------------------------------------ seeds
def test_point_seeds_are_stable_distinct_and_local():
    # Regression values: changing the derivation would silently change every archived sweep.
    assert point_seed(0, "a") == 3327331908
    assert point_seed(20120417, "gauss-p00") == 4194827464
    assert point_seed(1, "a") != point_seed(0, "a")
    ids = [f"p{k:04d}" for k in range(2000)]
    seeds = {point_seed(5, i) for i in ids}
    assert len(seeds) == len(ids)
    assert all(0 <= s < 2**32 for s in seeds)
    sw = parse_spec(GOOD)
    # A point's seed depends on the sweep seed and its id only: not on the other points.
    assert sw.subset(["b"]).point("b").seed == sw.point("b").seed == point_seed(3, "b")
    other = parse_spec(GOOD.replace('id = "a"', 'id = "zz"'))
    assert other.point("b").seed == sw.point("b").seed


# ------------------------------------------------------------------------------ running (real simulator)
TINY = """format = 1
[sweep]
name = "tiny"
seed = 11
[defaults]
particles = 16
ratio = 0.3
current = 0.015
[groups.g]
scan = "fig2"
theta_ref = 0.0012
{points}
"""


def _tiny(events=(150, 150, 150), signs=("+", "+", "-"), thetas=(0.0017, 0.0012, 0.0012)):
    pts = []
    for k, (ev, s, th) in enumerate(zip(events, signs, thetas, strict=True)):
        pts.append(f'[[points]]\nid = "pt{k}"\ngroup = "g"\nsign = "{s}"\ntheta = {th!r}\nevents = {ev}\n')
    return TINY.format(points="\n".join(pts))


def _times(path, run_id):
    with h5py.File(path, "r") as f:
        g = f["runs"][run_id]
        return g["escape_time"][()], g.attrs["uuid"]


def test_tiny_sweep_into_archive(tmp_path):
    text = _tiny()
    sw = parse_spec(text, source="tiny.toml")
    out = tmp_path / "a.h5"
    rep = run_sweep(sw, out, device="cpu", progress=False)
    assert rep.ran == ["pt0", "pt1", "pt2"] and rep.skipped == []
    assert archive.list_runs(out) == ["pt0", "pt1", "pt2"]
    params = archive.get_parameters(out)
    assert params["sweep_spec"] == text  # verbatim
    assert params["sweep_digest"] == sw.digest()
    attrs = archive.run_attrs(out, "pt1")
    assert attrs["seed"] == sw.point("pt1").seed and attrs["sweep.group"] == "g"
    for p in sw.points:
        r = archive.read_run(out, p.id)
        assert r.problem == p.problem and r.events >= p.events
        # tiny barrier DeltaU/theta = 1.0 and 1.4: T of order Z e^(dU/theta) ~ 100-150.
        assert 40 < r.mean_time < 400
    # Refuses to overwrite an archive that holds points; resume is a no-op here.
    with pytest.raises(ValueError, match="already holds 3 run"):
        run_sweep(sw, out, device="cpu", progress=False)
    rep = run_sweep(sw, out, device="cpu", progress=False, resume=True)
    assert rep.ran == [] and rep.skipped == ["pt0", "pt1", "pt2"]
    # A different spec cannot resume it.
    with pytest.raises(ValueError, match="another sweep spec"):
        run_sweep(parse_spec(_tiny(events=(150, 150, 151))), out, device="cpu", progress=False, resume=True)
    # Any point reruns alone identically (its seed depends on the sweep seed and its id only).
    alone = tmp_path / "alone.h5"
    run_sweep(sw.subset(["pt2"]), alone, device="cpu", progress=False)
    np.testing.assert_array_equal(_times(alone, "pt2")[0], _times(out, "pt2")[0])

    res = analyze(out, theory=False).to_dict()
    g = res["groups"]["g"]
    r0 = archive.read_run(out, "pt0")
    assert g["plus"]["points"]["T"][0] == r0.mean_time  # sorted by 1/theta: pt0 first
    assert g["plus"]["fit"]["dof"] == 0 and "fit" not in g["minus"]
    gm = g["gamma"]
    t_p, t_m = archive.read_run(out, "pt1"), archive.read_run(out, "pt2")
    assert gm["gamma_T_n_source"] == "points"
    assert gm["gamma_T_n"] == pytest.approx(t_p.mean_time / t_m.mean_time - 1, rel=1e-12)
    stored = archive.read_analysis(out, "sweep")
    assert stored["groups"]["g"]["gamma"]["gamma_T_n"] == pytest.approx(gm["gamma_T_n"], rel=1e-15)
    analyze(out, theory=False)  # a rerun replaces the group
    assert archive.read_analysis(out, "sweep")["sweep"] == "tiny"


def test_executor_runs_points_through_shards(tmp_path):
    from concurrent.futures import ThreadPoolExecutor

    sw = parse_spec(_tiny())
    out = tmp_path / "x.h5"
    with ThreadPoolExecutor(max_workers=1) as ex:
        rep = run_sweep(sw, out, device="cpu", progress=False, executor=ex)
    assert sorted(rep.ran) == ["pt0", "pt1", "pt2"]
    assert archive.list_runs(out) == ["pt0", "pt1", "pt2"]
    assert not Path(str(out) + ".shards").exists()
    serial = tmp_path / "s.h5"
    run_sweep(sw.subset(["pt1"]), serial, device="cpu", progress=False)
    np.testing.assert_array_equal(_times(out, "pt1")[0], _times(serial, "pt1")[0])


@pytest.mark.slow  # 21 s; test_batch's kill-mid-batch resume stays in the default run
def test_killed_sweep_resumes_to_complete_archive_with_finished_points_unchanged(tmp_path):
    """SIGKILL after the first point is archived; --resume completes; finished runs are untouched."""
    spec = tmp_path / "k.toml"
    # First point small; the others large enough (~1-3 s each on the CPU) to be killed among.
    spec.write_text(_tiny(events=(150, 20000, 20000, 20000), signs=("+", "+", "-", "-"),
                          thetas=(0.0017, 0.0012, 0.0012, 0.0017)))
    out = tmp_path / "k.h5"
    cmd = [*ESCAPE_CMD, "sweep", str(spec), "--out", str(out), "--device", "cpu", "--no-progress"]
    proc = kill_once_a_run_is_archived(cmd, out, wait_s=120)
    assert proc.returncode == -signal.SIGKILL
    before = {rid: _times(out, rid) for rid in archive.list_runs(out)}
    assert 1 <= len(before) < 4
    assert "pt0" in before
    r = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert f"{4 - len(before)} point(s) run, {len(before)} already complete" in r.stdout
    assert archive.list_runs(out) == ["pt0", "pt1", "pt2", "pt3"]
    for rid, (times, uid) in before.items():
        t2, uid2 = _times(out, rid)
        assert uid2 == uid  # the same group, not rewritten
        assert t2.dtype == times.dtype and t2.tobytes() == times.tobytes()  # bit-identical


@pytest.mark.slow  # 12 s
def test_time_limit_leaves_the_points_that_would_not_finish(tmp_path):
    """--time-limit: the first point runs; the second, predicted from the first's rate to need
    thousands of times its time, is left; the third, like the first, runs; exit 3, one line,
    and a rerun with --resume would start the one left. Bad values exit 2 and write nothing."""
    spec = tmp_path / "t.toml"
    spec.write_text(_tiny(events=(150, 10**7, 150), signs=("+", "+", "+"), thetas=(0.0017,) * 3))
    sw = parse_spec(spec.read_text())
    cost = estimate_cost(sw)["points"]
    assert cost["pt1"] > 1000 * cost["pt0"] and cost["pt2"] == cost["pt0"]
    out = tmp_path / "t.h5"
    cmd = [sys.executable, "-c", "import sys; from escape.cli import main; sys.exit(main())",
           "sweep", str(spec), "--out", str(out), "--device", "cpu", "--no-progress"]
    r = subprocess.run(cmd + ["--time-limit", "60"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 3, r.stderr
    line = r.stderr.strip().splitlines()[-1]
    assert "time limit: 1 point(s) not started (first pt1)" in line and "--resume" in line
    assert "2 point(s) run" in r.stdout
    assert archive.list_runs(out) == ["pt0", "pt2"]
    rep = run_sweep(sw, tmp_path / "u.h5", device="cpu", progress=False, time_limit=60.0)
    assert (rep.ran, rep.left) == (["pt0", "pt2"], ["pt1"])
    for bad in (["--time-limit", "0"], ["--time-limit", "60", "--executor", "processes"]):
        other = tmp_path / "never.h5"
        r = subprocess.run(cmd[:5] + ["--out", str(other), "--device", "cpu"] + bad, capture_output=True,
                           text=True, timeout=120)
        assert r.returncode == 2 and r.stderr.strip().count("\n") == 0 and "--time-limit" in r.stderr
        assert not other.exists()


def test_cli_sweep_errors_are_one_line(tmp_path):
    spec = tmp_path / "bad.toml"
    spec.write_text(GOOD.replace("events = 100", "events = -1"))
    cmd = [sys.executable, "-c", "import sys; from escape.cli import main; sys.exit(main())",
           "sweep", str(spec), "--out", str(tmp_path / "o.h5")]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "field 'events'" in r.stderr
    assert not (tmp_path / "o.h5").exists()


def test_cost_estimate_model():
    """T_est = Z_Kramers exp(S/theta) + t_lag, with the lag of escape.timescales (the one the
    simulator's start-up rule uses), and particle-steps max(events T_est, particles min_time)/dt."""
    from escape.timescales import DEFAULT_PARTICLES, kramers_prefactor, transient_time

    sw = parse_spec(GOOD)
    c = estimate_cost(sw, action=lambda p: DU)
    p = sw.point("a").problem
    # Kramers prefactor of the paper's cubic at alpha = 0.5: (2 pi / w0)(w_b / lambda_+) = 32.1;
    # the lag 3/gamma_slow + 3/lambda_+ = 12 + 15.4.
    z = kramers_prefactor(p.potential, p.alpha)
    assert z == pytest.approx(32.1, rel=0.01)
    lag = transient_time(p)
    assert lag == pytest.approx(27.4, rel=0.01)
    t_a = z * math.exp(DU / 0.0017) + lag
    assert estimate_T(p, DU) == pytest.approx(t_a, rel=1e-12)
    steps = {pt.id: max(100 * estimate_T(pt.problem, DU),
                        DEFAULT_PARTICLES["cpu"] * 1000.0 * transient_time(pt.problem)) / pt.problem.dt
             for pt in sw.points}
    assert c["points"] == pytest.approx(steps, rel=1e-12)
    assert c["groups"]["g"] == c["total"] == pytest.approx(sum(steps.values()), rel=1e-12)
    assert json.loads(json.dumps(c)) == c


def test_cost_estimate_matches_a_measured_run():
    """The cost model against reality: a Gaussian point of the paper's cubic at DeltaU/theta = 3
    (T ~ 700, measured), with few particles so that the escape target, not the start-up rule,
    sets the work. The estimate (Kramers prefactor + the start-up lag) must be within 30 % of the
    particle-steps the run took (the statistical spread of 2000 escapes is 2 %; Kramers'
    asymptotic prefactor is ~5 % off at so low a barrier)."""
    from escape.simulate import simulate
    from escape.sweep import run_cost

    p = Problem.from_groups(DU / 3.0, 0.0)
    r = simulate(p, events=2000, particles=16, device="cpu", seed=3, progress=False)
    assert r.particle_steps > 1.5 * 16 * r.info["min_time"] / p.dt  # the escape target set the work
    est = run_cost(p, 2000, 16)
    assert 0.7 < est / r.particle_steps < 1.3, (est, r.particle_steps, r.mean_time)


@pytest.mark.slow
def test_quick_reproduction_gaussian_action_equals_2_alpha_dU():
    """The README's quick sweep: its Gaussian scan gives S = 2 alpha DeltaU within its error bar.

    Runs only the ``gauss`` group of scripts/paper_quick.toml (DeltaU/theta = 5 ... 7, 5 points,
    1500 escapes each, about 2.5e9 particle-steps, ~30 s on 2 CPU cores); the seeds are those
    of the full quick sweep. Measured with this seed and kernel: S/DeltaU = 0.9957 +- 0.016.
    Lower barriers are biased low: over DeltaU/theta = 3 ... 5 and 4 ... 6 (2500-3000 escapes
    per point) six seeds or kernel versions gave 0.967 ... 0.992, mean 0.980 (each +- 0.011-0.013):
    T holds ~25 time units of relaxation and exit run and finite-barrier prefactor corrections
    O(theta/S) that do not grow as exp(S/theta); dt = 0.05 and 0.01 agree (0.997 vs 0.989,
    +- 0.010). Tolerance 2 standard errors (95 %); the error bar itself must be below 2 % of
    DeltaU, else the test would not test anything.
    """
    path = Path(__file__).resolve().parents[2] / "scripts" / "paper_quick.toml"
    sw = load_spec(path)
    gauss = sw.subset([p.id for p in sw.points if p.group == "gauss"])
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "g.h5"
        run_sweep(gauss, out, device="cpu", progress=False)
        f = analyze(out, write=False, theory=False).to_dict()["groups"]["gauss"]["plus"]["fit"]
    p0 = gauss.points[0].problem
    target = 2 * p0.alpha * p0.delta_U
    assert f["S_err"] < 0.02 * target
    assert abs(f["S"] - target) < 2 * f["S_err"], (f["S"] / target, f["S_err"] / target)


@pytest.mark.slow  # 16 s
def test_cli_sweep_only_runs_the_chosen_groups_with_the_full_sweeps_seeds(tmp_path):
    """``--only`` keeps the points of the matching groups, each as it runs in the full sweep."""
    text = _tiny(events=(60, 60, 60)).replace("{points}", "")
    text += '\n[groups.h]\nscan = "fig2"\ntheta_ref = 0.0012\n'
    text += '[[points]]\nid = "q0"\ngroup = "h"\nsign = "-"\ntheta = 0.0017\nevents = 60\n'
    spec = tmp_path / "two.toml"
    spec.write_text(text)
    cli = [sys.executable, "-c", "import sys; from escape.cli import main; sys.exit(main())", "sweep",
           str(spec)]
    full, part = tmp_path / "full.h5", tmp_path / "part.h5"
    r = subprocess.run(cli + ["--out", str(full), "--device", "cpu", "--no-progress"], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    r = subprocess.run(cli + ["--out", str(part), "--device", "cpu", "--no-progress", "--only", "h*"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert archive.list_runs(full) == ["pt0", "pt1", "pt2", "q0"] and archive.list_runs(part) == ["q0"]
    np.testing.assert_array_equal(_times(part, "q0")[0], _times(full, "q0")[0])
    r = subprocess.run(cli + ["--out", str(tmp_path / "none.h5"), "--only", "nope"], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2 and "no group" in r.stderr and "g, h" in r.stderr
    assert not (tmp_path / "none.h5").exists()


def test_writing_and_costing_a_spec_loads_no_warp():
    """Spec work (parse, generate, cost) goes through escape.timescales, not the simulator: it must
    not import Warp (it used to, through sweep._min_time -> simulate -> kernels.cpu_lanes). Every
    module of the package is loaded (the runner too: it imports the simulator only to run), and
    so is the analysis' spec loader."""
    import subprocess
    import sys

    code = ("import sys; from escape.sweep import load_spec, estimate_cost, paper_quick_spec, to_toml; "
            "import escape.sweep._spec, escape.sweep._plans, escape.sweep._cost, escape.sweep._runner; "
            "import escape.analysis; "
            "from escape.sweep import ScanPlan, parse_spec, check_feasible, run_cost; "
            "c = estimate_cost(load_spec('scripts/precision.toml')); "
            "text = to_toml(paper_quick_spec(action=lambda p: p.delta_U)); "
            "g, pts = ScanPlan('g', 'ratio', 0.3, 0.015, (2.0, 3.0), 10, particles='gpu', budget_factor=2.0)"
            ".generate(action=lambda p: p.delta_U); "
            "sw = parse_spec(text); check_feasible(c['total'], 'cuda', 'x', force=True); "
            "print(len(sw), len(pts), 'warp' in sys.modules, "
            "sorted(m for m in sys.modules if m.startswith(('escape.simulate', 'escape.kernels', "
            "'escape.archive', 'h5py'))))")
    root = Path(__file__).resolve().parents[2]
    out = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "53 4 False []"
