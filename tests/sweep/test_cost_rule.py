"""The start-up rule's cost (issue 33, item 4): particle counts lowered or refused where every
particle's ``min_time`` would multiply the work of the escape target, the wall-time estimate,
``--cost`` and the wording where no escape is expected. Costing only: nothing long runs."""

from __future__ import annotations

import dataclasses
import math

import pytest
from helpers import spec_toml

from escape.cli import main
from escape.potential import Cubic
from escape.problem import Problem
from escape.sweep import parse_spec
from escape.sweep._cost import (
    CPU_CORE_RATE,
    NOTICE_SECONDS,
    check_sweep,
    cost_lines,
    cpu_threads,
    default_particles,
    size_run,
)

# The run of issue 33: Gaussian noise (lam = 0), DeltaU/theta = 4, dt = 0.01; measured T = 1920
# +- 19 (2e9 particle-steps of 20000 particles, seed 0, 2026-12-23).
ISSUE = ["--D", "0.0008499250572754731", "--lam", "0", "--rate", "0", "--sign", "+", "--dt", "0.01",
         "--x-exit", "0.4", "--device", "cpu", "--alpha", "0.5", "--events", "2000"]
PROBLEM = Problem(potential=Cubic(a=0.0093101, b=0.4965), alpha=0.5, D=0.0008499250572754731, lam=0.0,
                  rate=0.0, sign=1, dt=0.01, x_exit=0.4)


def run_cli(argv):
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


def lines(err: str) -> list[str]:
    return [ln for ln in err.strip().splitlines() if ln and not ln.startswith("Warp ")]


def issue_numbers():
    """min_time and T of the issue's problem from closed forms, independently of escape.timescales:
    U = a x - b x^3/3 has w0^2 = w_b^2 = 2 sqrt(a b); at alpha/2 < w0 the well relaxes at alpha/2."""
    a, b, alpha = 0.0093101, 0.4965, 0.5
    w = math.sqrt(2.0 * math.sqrt(a * b))
    lam_plus = math.sqrt(alpha**2 / 4 + w**2) - alpha / 2
    lag = 3.0 / (alpha / 2) + 3.0 / lam_plus
    # Kramers T = (2 pi / w0)(w_b / lambda_+) exp(2 alpha dU / theta) + lag, 2 alpha dU/theta = 4
    T = 2 * math.pi / w * (w / lam_plus) * math.exp(4.0) + lag
    return 1000.0 * lag, T


def test_the_issue_run_is_refused_with_both_numbers_and_the_way_out(capsys):
    min_time, T = issue_numbers()
    assert min_time == pytest.approx(27344.6, rel=1e-4) and T == pytest.approx(1782.0, rel=1e-3)
    # the estimate is 7% below the measured 1920 +- 19: well inside the rule's factor 4
    size = size_run(PROBLEM, 2000, 20000, "cpu")
    assert size.min_time == pytest.approx(min_time, rel=1e-9) and size.T == pytest.approx(T, rel=1e-9)
    factor = 20000 * min_time / (2000 * T)
    assert factor == pytest.approx(153.5, rel=1e-3) and size.excessive()
    # the default would run 16 ceil(2000 T / min_time / 16) = 144 particles (a multiple of 16)
    assert size.fitted == 16 * math.ceil(2000 * T / min_time / 16) == 144

    status = run_cli(["simulate", *ISSUE, "--particles", "20000"])
    err = lines(capsys.readouterr().err)
    assert status == 2 and len(err) == 1, err
    line = err[0]
    assert line.startswith("escape: error: 20000 particles x min_time 2.734e+04")
    assert f"{20000 * min_time:.3g} time units" in line and f"{2000 * T:.3g}" in line and "153x" in line
    assert "--particles 144" in line and "--min-time" in line and "--force" in line


def test_the_rule_does_not_touch_cheap_runs_nor_sized_ones():
    # 1024 particles x min_time at dt = 0.01: 2.8e9 particle-steps, 6.2 s at 4.5e8/s: below 10 s
    assert default_particles(PROBLEM, 2000, "cpu") == (1024, None)
    # a count near the target's work (144 x min_time = 1.1 x events T) is never refused
    assert not size_run(PROBLEM, 2000, 144, "cpu").excessive()
    # 16 particles of a 10 s run: cheap, whatever the factor
    assert not size_run(PROBLEM, 10, 16, "cpu").excessive()
    # a budget bounds the cost: 1e9 particle-steps are 2.2 s
    assert not size_run(PROBLEM, 2000, 20000, "cpu", max_steps=10**9).excessive()


def test_the_default_count_is_lowered_and_the_result_says_so():
    fine = dataclasses.replace(PROBLEM, dt=0.001)  # 1024 x min_time = 2.8e10 steps, 62 s
    min_time, T = issue_numbers()
    n, size = default_particles(fine, 2000, "cpu")
    assert n == 144 and size.lowered and size.default == 1024
    rec = size.record()
    assert rec["particles"] == 144 and rec["default"] == 1024 and rec["T_estimate"] == pytest.approx(T)
    note = size.lowered_note()
    assert "144 particles instead of the default 1024" in note and f"{1024 * min_time:.3g}" in note
    # on a GPU: the power of two nearest 2000 T / min_time = 130, raised to the floor 2^14
    n_gpu, _ = default_particles(dataclasses.replace(PROBLEM, dt=0.0001), 2000, "cuda")
    assert n_gpu == 2**14


def test_wall_time_estimate_line():
    # 20000 particles: 20000 min_time / dt particle-steps at 2.27e8 per core (lanes kernel)
    size = size_run(PROBLEM, 2000, 20000, "cpu")
    steps = 20000 * issue_numbers()[0] / 0.01
    rate = CPU_CORE_RATE["lanes"] * min(cpu_threads(), 20000 / 16)
    assert size.seconds() == pytest.approx(steps / rate, rel=1e-9) and size.seconds() > NOTICE_SECONDS
    note = size.estimate_note()
    assert note.startswith(f"estimated wall time ~{steps / rate:.3g} s")
    assert f"{steps:.3g} particle-steps" in note


def test_cost_prints_particle_steps_and_seconds(capsys):
    assert run_cli(["simulate", *ISSUE, "--cost"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    # max(2000 T, 1024 min_time) / dt with 1024 particles
    steps = 1024 * issue_numbers()[0] / 0.01
    secs = steps / (CPU_CORE_RATE["lanes"] * min(cpu_threads(), 64))
    assert out == [f"{steps:.3e} particle-steps, ~{secs:.3g} s on cpu (1024 particles at "
                   f"~{CPU_CORE_RATE['lanes'] * min(cpu_threads(), 64):.2g} particle-steps/s; T~1782 "
                   "estimated, min_time 2.734e+04 per particle)"]
    assert run_cli(["simulate", *ISSUE, "--particles", "20000", "--cost"]) == 0
    out = capsys.readouterr().out
    assert f"{20000 * issue_numbers()[0] / 0.01:.3e} particle-steps" in out
    assert "refused without --force" in out


def test_no_escape_expected_is_said_in_words(capsys):
    args = ["simulate", "--theta", "1e-6", "--ratio", "0", "--sign", "+", "--events", "100",
            "--device", "cpu"]
    status = run_cli(args)
    err = lines(capsys.readouterr().err)
    assert status == 2 and len(err) == 1
    # DeltaU/theta = 1700: T ~ 32 exp(1700) ~ 10^740
    assert "no escape expected within a day on cpu" in err[0] and "10^740" in err[0]
    assert "inf" not in err[0].replace("infinite", "")
    assert run_cli([*args, "--cost"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("no escape expected within a day on cpu: estimated T ~10^740") and "inf" not in out


def sweep(particles: int):
    """One Poisson-free point of the paper's cubic at theta = 0.000425 with ``particles``."""
    return parse_spec(spec_toml("rule", 1, {"potential": {"name": "cubic", "a": 0.0093101, "b": 0.4965},
                                            "alpha": 0.5, "dt": 0.01, "x_exit": 0.4, "events": 2000},
                                [{"id": "p", "sign": "+", "theta": 0.00042496252863773653, "ratio": 0,
                                  "particles": particles}]))


def test_sweep_points_obey_the_same_rule(capsys):
    big = sweep(20000)
    with pytest.raises(ValueError, match=r"^point p: 20000 particles x min_time .* 153x .*particles = 144"):
        check_sweep(big, "cpu")
    assert check_sweep(big, "cpu", force=True)[-1].startswith("estimated wall time ~")
    assert check_sweep(sweep(144), "cpu") == []
    lines_ = cost_lines(big, "cpu")
    assert lines_[-1].startswith("total") and "5.469e+10 particle-steps (1 points)" in lines_[-1]
    assert lines_[-1].endswith("s on cpu")


@pytest.mark.data
def test_the_paper_spec_estimate_against_its_measured_particle_steps():
    """The cost model against the paper spec's run on one H200 (2026-12-24,
    docs/data/bench/sweep_rate_paper_h200_2026-12-24.json): within 12% at every group whose grid
    action is the WKB one; the points of a fallback action (poisson-invI120, minus: no WKB
    action found) are over-estimated, 20x in all, and the wall-time line says so."""
    import json
    from pathlib import Path

    from escape.sweep import load_spec
    from escape.sweep._cost import estimate_cost

    root = Path(__file__).resolve().parents[2]
    sw = load_spec(root / "scripts" / "paper.toml")
    measured = json.loads((root / "docs" / "data" / "bench" / "sweep_rate_paper_h200_2026-12-24.json")
                          .read_text())["per_point"]
    est = estimate_cost(sw, kind="cuda")
    fb = set(est["fallback_points"])
    assert fb and {sw.point(p).group for p in fb} == {"poisson-invI120"}
    assert all(sw.point(p).problem.sign == -1 for p in fb)
    by_group: dict = {}
    for p in sw.points:
        if p.id not in fb:
            e, m = by_group.get(p.group, (0.0, 0.0))
            by_group[p.group] = (e + est["points"][p.id], m + measured[p.id]["particle_steps"])
    assert len(by_group) == len(sw.groups)
    # the runs take whole launches of 2^14 steps, so a little more than the model's max(events T,
    # particles min_time): 0.90-1.005 of the measured particle-steps, per group
    assert all(0.88 < e / m < 1.02 for e, m in by_group.values()), by_group
    over = sum(est["points"][p] for p in fb) / sum(measured[p]["particle_steps"] for p in fb)
    assert over > 20
    note = check_sweep(sw, "cuda", default_particles=2**14)[-1]
    assert note.startswith("estimated wall time ~")
    assert "poisson-invI120, whose grid action is a fallback" in note
