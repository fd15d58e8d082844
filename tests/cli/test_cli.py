"""``escape simulate`` from the command line: bad input and an end-to-end run into an archive."""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from escape import archive
from escape.cli import main
from escape.potential import Cubic
from escape.problem import Problem

GOOD = ["--D", "0.7", "--sign", "+", "--events", "10"]


def run_cli(argv: list[str]) -> int:
    """``main(argv)`` with argparse's ``SystemExit`` turned into the exit status."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


@pytest.mark.parametrize(
    "args, field",
    [
        (["--alpha", "-0.5", *GOOD], "alpha"),
        (["--D", "nan", "--sign", "+", "--events", "10"], "D"),
        (["--theta", "0.001", "--ratio", "1.5", "--current", "0.01", "--sign", "+", "--events", "10"],
         "ratio"),
        (["--x-exit", "0.0", *GOOD], "x_exit"),  # barrier top of the default cubic: +0.137
        (["--potential", "washboard", "--tilt", "1.0", *GOOD], "tilt"),
        (["--lam", "0", "--rate", "2", "--sign", "+", "--events", "10"], "lam"),
        (["--D", "0.7", "--events", "10"], "--sign"),
        (["--D", "0.7", "--theta", "0.1", "--ratio", "0.5", "--current", "0.1", "--sign", "+",
          "--events", "10"], "--theta"),
        (["--D", "0.7", "--sign", "0", "--events", "10"], "sign"),
        (["--D", "0.7", "--sign", "+", "--events", "0"], "--events"),
        (["--D", "0.7", "--sign", "+", "--events", "10", "--seed", "-1"], "--seed"),
        (["--D", "abc", "--sign", "+", "--events", "10"], "--D"),
        (["--dt", "0", *GOOD], "dt"),
    ],
)
def test_bad_input_exit_2_one_line_nothing_written(tmp_path, capsys, args, field):
    out = tmp_path / "out.h5"
    status = run_cli(["simulate", *args, "--out", str(out)])
    captured = capsys.readouterr()
    assert status == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("escape") and "error" in lines[0]
    # The field is named as a word (so "D" is not found inside "Dt" or "dU").
    assert re.search(rf"(?<![\w-]){re.escape(field)}(?![\w-])", lines[0]), lines[0]
    assert captured.out == ""
    assert not out.exists() and os.listdir(tmp_path) == []


@pytest.mark.parametrize("kind", ["missing directory", "not HDF5", "other format"])
def test_bad_archive_path_exit_2_before_simulating(tmp_path, capsys, kind):
    if kind == "missing directory":
        out = tmp_path / "no" / "out.h5"
    else:
        out = tmp_path / "out.h5"
        out.write_bytes(b"plain text\n")
        if kind == "other format":
            import h5py

            out.unlink()
            with h5py.File(out, "w") as f:
                f.attrs["format_version"] = archive.FORMAT_VERSION + 1
    before = out.read_bytes() if out.exists() else None
    status = run_cli(["simulate", *GOOD, "--out", str(out), "--json"])
    captured = capsys.readouterr()
    assert status == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and str(out) in lines[0], captured.err
    assert captured.out == ""  # no JSON: nothing ran
    assert (out.read_bytes() if out.exists() else None) == before


def test_end_to_end_json_and_archive(tmp_path):
    out = tmp_path / "run.h5"
    argv = ["simulate", "--potential", "cubic", "--a", "1", "--b", "1", "--alpha", "0.5", "--D", "0.7",
            "--sign", "+", "--events", "200", "--dt", "0.02", "--particles", "32", "--device", "cpu",
            "--seed", "3", "--json", "--out", str(out)]
    env = dict(os.environ)
    env.setdefault("WARP_CACHE_PATH", "/tmp/warpcache-archive")
    proc = subprocess.run([sys.executable, "-c", "import sys; from escape.cli import main; sys.exit(main())",
                           *argv], capture_output=True, text=True, timeout=600, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads(proc.stdout)  # stdout is exactly one JSON object
    for key in ("mean_time", "stderr", "events", "censored", "particle_steps", "wall_s", "device"):
        assert key in summary, key
    assert summary["device"] == "cpu" and summary["particles"] == 32 and summary["seed"] == 3
    assert summary["events"] >= 200 and 0 <= summary["censored"] <= 32
    # The reported T is the censored MLE: total simulated time / escapes, stderr T / sqrt(n).
    assert summary["mean_time"] == pytest.approx(summary["particle_steps"] * 0.02 / summary["events"],
                                                 rel=1e-12)
    assert summary["stderr"] == pytest.approx(summary["mean_time"] / math.sqrt(summary["events"]), rel=1e-12)
    assert summary["naive_mean"] < summary["mean_time"]  # completed times only: biased low
    assert summary["wall_s"] > 0

    rid = summary["archive"]["run"]
    assert summary["archive"]["file"] == str(out)
    assert archive.list_runs(out) == [rid]
    back = archive.read_run(out, rid)
    assert back.problem == Problem(potential=Cubic(1.0, 1.0), alpha=0.5, D=0.7, sign=1, dt=0.02)
    for key in ("mean_time", "stderr", "naive_mean", "events", "censored", "particle_steps", "wall_s",
                "device", "seed", "particles", "status"):
        assert getattr(back, key) == summary[key], key  # JSON floats are exact (repr round trip)
    assert back.escape_times.shape == (summary["events"],)
    assert np.all(back.escape_times > 0)
    # Times are whole steps: t / dt is an integer (to float64 rounding of t = k dt).
    k = back.escape_times / 0.02
    assert np.max(np.abs(k - np.round(k))) < 1e-6
    assert float(back.escape_times.mean()) == pytest.approx(summary["naive_mean"], rel=1e-12)
    assert float(back.escape_times.sum()) <= summary["particle_steps"] * 0.02


@pytest.fixture
def fake_simulate(monkeypatch):
    """Replace the Warp driver by one that returns a synthetic result and chats on stdout."""
    pytest.importorskip("escape.simulate")
    import escape.simulate as sim
    from escape.result import SimulationResult

    def fake(problem, *, events, particles, max_steps, device, seed, progress):
        print("Warp 1.x initialized (a message on stdout)")
        t = np.arange(1, events + 1) * problem.dt
        steps = int(round(t.sum() / problem.dt)) + 100
        T = steps * problem.dt / events
        return SimulationResult(problem=problem, escape_times=t, mean_time=T, stderr=T / math.sqrt(events),
                                naive_mean=float(t.mean()), events=events, censored=4, particle_steps=steps,
                                wall_s=0.5, device="cpu", seed=seed, particles=particles or 4)

    monkeypatch.setattr(sim, "simulate", fake)


def test_json_stdout_is_one_object_and_archive_matches(tmp_path, capsys, fake_simulate):
    out = tmp_path / "a.h5"
    assert run_cli(["simulate", *GOOD, "--json", "--out", str(out), "--seed", "9"]) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert "initialized" in captured.err  # the driver's chatter went to stderr
    back = archive.read_run(out, summary["archive"]["run"])
    assert back.seed == 9 and back.events == 10 and back.mean_time == summary["mean_time"]


def test_archive_os_error_is_one_line_exit_1(tmp_path, capsys, fake_simulate, monkeypatch):
    out = tmp_path / "a.h5"

    def full(path, result, **kw):
        raise archive.ArchiveError(f"{path}: cannot write run run-0000: [Errno 28] No space left on device")

    monkeypatch.setattr(archive, "append_run", full)
    assert run_cli(["simulate", *GOOD, "--json", "--out", str(out)]) == 1
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 2 and "initialized" in lines[0]
    assert "No space left" in lines[1] and str(out) in lines[1]


# ============================================================================ issue 33, item 5 and 7
ROOT = Path(__file__).resolve().parents[2]
QUICK_SUMMARIES = Path(__file__).resolve().parents[1] / "data" / "quick_summaries.json"


def quick_archive(path, groups=None) -> dict:
    """An archive as ``escape sweep scripts/paper_quick.toml --out quick.h5 --device cpu`` wrote it
    (2026-12-23, tree d91829e: the numbers of docs/results.md's quick table), built from the
    committed per-run summaries of that run (``tests/data/quick_summaries.json``). The escape
    times are left out (the summaries are what analyze and info read); ``groups``: only those
    groups' points (and a spec of them). Returns the summaries by run id."""
    from escape.result import SimulationResult
    from escape.sweep import load_spec, to_toml

    data = json.loads(QUICK_SUMMARIES.read_text())["runs"]
    sweep = load_spec(ROOT / "scripts" / "paper_quick.toml")
    if groups is not None:
        sweep = sweep.subset([p.id for p in sweep.points if p.group in groups])
    archive.set_parameters(path, {"sweep_spec": sweep.text if sweep.text is not None else to_toml(sweep),
                                  "sweep_name": sweep.name, "sweep_seed": sweep.seed})
    for p in sweep.points:
        d = data[p.id]
        assert Problem.from_dict(d["problem"]) == p.problem and d["seed"] == p.seed  # the spec's point
        r = SimulationResult(problem=p.problem, escape_times=np.zeros(0),
                             **{k: d[k] for k in ("mean_time", "stderr", "naive_mean", "events", "censored",
                                                  "particle_steps", "wall_s", "device", "seed", "particles",
                                                  "status")})
        archive.append_run(path, r, run_id=p.id, extra_attrs=p.archive_attrs(sweep))
    return {p.id: data[p.id] for p in sweep.points}


@pytest.fixture(scope="module")
def quick_h5(tmp_path_factory):
    """``(path, summaries)`` of the whole quick archive, built once; tests copy it to write."""
    path = tmp_path_factory.mktemp("quick") / "quick.h5"
    return path, quick_archive(path)


def test_version(capsys):
    import escape

    assert run_cli(["--version"]) == 0
    assert capsys.readouterr().out == f"escape {escape.__version__}\n"


def test_info_lists_every_run_with_its_numbers(quick_h5, capsys):
    path, runs = quick_h5
    assert run_cli(["info", str(path)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == f"archive {path}: 53 run(s) of sweep paper_quick"
    assert out[1].split() == ["id", "problem", "escapes", "T", "+-", "err", "status", "device", "version"]
    rows = {ln.split()[0]: ln for ln in out[3:]}
    assert sorted(rows) == sorted(runs) and len(out) == 3 + 53
    import escape

    for rid in ("gauss-p00", "poisson-invI32-m02", "ratio-r0.300-pref"):
        d, p = runs[rid], Problem.from_dict(runs[rid]["problem"])
        words = rows[rid].split()
        # escapes, T +- err, status, device and version, as the archive holds them
        assert words[-8:] == [str(d["events"]), f"{d['mean_time']:.6g}", "+-", f"{d['stderr']:.3g}",
                              "complete", "cpu", escape.__version__, words[-1]]
        assert f"s={'+' if p.sign > 0 else '-'} dU/theta={p.delta_U / p.theta:.3g}" in rows[rid]
    assert "r=1 1/I=32 s=-" in rows["poisson-invI32-m02"] and "r=0 s=+" in rows["gauss-p00"]


def test_info_json_and_an_archive_of_simulate_runs(tmp_path, capsys, fake_simulate):
    out = tmp_path / "s.h5"
    for theta in ("0.0006", "0.0005"):
        assert run_cli(["simulate", "--theta", theta, "--ratio", "0.3", "--current", "0.015", "--sign", "+",
                        "--events", "20", "--out", str(out)]) == 0
    capsys.readouterr()
    assert run_cli(["info", str(out), "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["sweep"] is None and got["unfinished"] == []
    assert [r["id"] for r in got["runs"]] == ["run-0000", "run-0001"]
    for r in got["runs"]:
        back = archive.read_run(out, r["id"])
        assert (r["T"], r["T_err"], r["events"], r["status"]) == (back.mean_time, back.stderr, 20, "complete")
    assert got["runs"][1]["brief"] == "theta=0.0005 r=0.3 1/I=66.67 s=+ dU/theta=3.4"
    assert Problem.from_dict(got["runs"][1]["problem"]) == archive.read_run(out, "run-0001").problem
    import h5py

    with h5py.File(out, "a") as f:  # what a write killed half-way leaves (escape.archive: never a run)
        f["runs"].create_group(archive.PARTIAL_PREFIX + "run-0002-dead")
    assert run_cli(["info", str(out)]) == 0
    head = capsys.readouterr().out.splitlines()[0]
    assert head == (f"archive {out}: 2 run(s) (no sweep spec: runs of 'escape simulate --out'); 1 unfinished "
                    f"write(s) not read: {archive.PARTIAL_PREFIX}run-0002-dead")


def _synthetic_runs(path, thetas, S_over_dU, Z, sign=1, ratio=0.3):  # noqa: N803
    """Runs of one constrained scan with T = Z exp(S/theta) exactly (1% errors): what
    ``escape simulate --out`` appends, without simulating."""
    from escape.result import SimulationResult

    for theta in thetas:
        p = Problem.from_groups(theta, ratio, 0.015, sign=sign)
        T = Z * math.exp(S_over_dU * p.delta_U / theta)  # noqa: N806
        archive.append_run(path, SimulationResult(problem=p, escape_times=np.zeros(0), mean_time=T,
                                                  stderr=T / 100, naive_mean=T, events=10_000, censored=0,
                                                  particle_steps=int(T * 10_000 / p.dt), wall_s=1.0,
                                                  device="cpu", seed=0, particles=16))


def test_analyze_an_archive_of_simulate_runs(tmp_path, capsys):
    """No sweep spec: no scan fit for a problem run once; the straight line only over the runs
    that differ in theta alone, and it returns the S of the exact T = Z exp(S/theta) it is given."""
    path = tmp_path / "s.h5"
    _synthetic_runs(path, [0.0006, 0.0005, 0.00045], S_over_dU=0.95, Z=30.0)
    _synthetic_runs(path, [0.0006], S_over_dU=1.02, Z=40.0, sign=-1)
    before = path.read_bytes()
    assert run_cli(["analyze", str(path), "--no-theory"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].endswith("2 problem(s) apart from theta, 1 with runs at two or more theta "
                           "(a straight-line fit)")
    assert [ln.split()[0] for ln in out[4:8]] == ["run-0000", "run-0001", "run-0002", "run-0003"]
    fits = [ln for ln in out if ln.startswith("straight line")]
    assert len(fits) == 1 and "over 3 runs (r=0.3 1/I=66.67 s=+, theta varied)" in fits[0]
    assert "S/dU = 0.9500 +- " in fits[0] and "chi2/dof = 0.00/1" in fits[0]
    assert path.read_bytes() == before  # nothing stored in such an archive
    assert run_cli(["analyze", str(path), "--no-theory", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert [len(s["runs"]) for s in got["scans"]] == [3, 1] and "line" not in got["scans"][1]
    assert got["scans"][0]["line"]["S_over_dU"] == pytest.approx(0.95, rel=1e-9)  # exact data
    assert got["scans"][0]["line"]["logZ"] == pytest.approx(math.log(30.0), rel=1e-9)
    assert run_cli(["analyze", str(path), "--precision-json", str(tmp_path / "p.json")]) == 2
    assert "no sweep spec" in capsys.readouterr().err and not (tmp_path / "p.json").exists()


def test_analyze_simulate_runs_beside_theory(tmp_path, capsys):
    """Gaussian noise: the WKB action is DeltaU (S/dU = 1 exactly, S = 2 alpha DeltaU / (2 alpha)),
    so the prefactor printed is T exp(-DeltaU/theta) = the Z the run was given."""
    path = tmp_path / "g.h5"
    _synthetic_runs(path, [0.0004], S_over_dU=1.0, Z=25.0, ratio=0.0)
    assert run_cli(["analyze", str(path)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert "none with runs at two or more theta, so no scan fit" in out[0]
    words = out[4].split()
    # dU/theta, S/dU all and 3rd, Z
    assert words[0] == "run-0000" and words[5:9] == ["4.250", "1.0000", "1.0000", "25"]
    assert not any(ln.startswith("straight line") for ln in out)


QUICK_NOTE = ("note: 12 of 13 rows have no finite-barrier fit ('-' in S/dU corr): their barriers are small "
              "(largest S/theta 3.9-4.7), and that fit needs 5 points at S/theta >= 4.{theory} Precise "
              "actions (the full GPU run): docs/results.md")


def test_analyze_quick_says_why_the_corrected_column_is_empty(quick_h5, capsys):
    """Issue 33 item 7: the quick table's '-' in 12 of 13 rows gets one line under it; the
    table's straight-line actions are those of the archive's runs (docs/results.md)."""
    path, _ = quick_h5
    assert run_cli(["analyze", str(path), "--no-theory", "--no-write"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[-1] == QUICK_NOTE.format(theory="")
    assert sum(ln.startswith("note:") for ln in out) == 1
    table = out[:next(i for i, ln in enumerate(out) if ln.startswith("S/dU line:"))]  # the fits' table
    rows = {tuple(ln.split()[:2]): ln.split() for ln in table
            if ln.startswith(("gauss ", "ratio-", "poisson-"))}
    assert len(rows) == 13
    assert rows[("poisson-invI32", "+")][6] == "0.8513+-0.0104"
    assert rows[("gauss", "+")][6] == "0.9880+-0.0163"
    assert rows[("gauss", "+")][9] == "1.1225+-0.1639"  # the one row with a finite-barrier fit


def test_no_note_where_every_row_has_its_finite_barrier_fit(tmp_path, capsys):
    path = tmp_path / "g.h5"
    quick_archive(path, groups={"gauss"})
    assert run_cli(["analyze", str(path), "--no-theory", "--no-write"]) == 0
    out = capsys.readouterr().out
    assert "1.1225+-0.1639" in out and "note:" not in out


@pytest.mark.slow
def test_analyze_quick_note_with_theory(quick_h5, tmp_path, capsys):
    """With the WKB actions: the straight line is below theory in all 13 rows, 0.7 to 3.1 sigma
    (the issue's numbers)."""
    import shutil

    path = tmp_path / "q.h5"
    shutil.copy(quick_h5[0], path)
    assert run_cli(["analyze", str(path)]) == 0
    theory = (" At small barriers the straight line lies below the WKB value (here 13 of 13 rows, 0.7 to 3.1 "
              "sigma) because log Z still varies with theta.")
    assert capsys.readouterr().out.splitlines()[-1] == QUICK_NOTE.format(theory=theory)


# The Gaussian control at DeltaU/theta = 3 exactly: T = 701.3705 +- 0.0093 on n = 24, 32, 48
# (docs/results.md, "Quick run on the CPU": escape.mfpt). Coarse grids here, for speed.
EXACT = ["exact", "--theta", repr(Cubic().delta_U / 3), "--ratio", "0", "--sign", "+", "--n", "6,8,12"]


def test_exact_matches_the_committed_fine_grid_value(capsys):
    assert run_cli([*EXACT, "--json"]) == 0
    cap = capsys.readouterr()
    got = json.loads(cap.out)
    assert got["second_order"] and 1.8 <= got["order"] <= 2.7
    # coarse grids: an error estimate of ~0.1%, which must cover the fine grids' value
    assert 0 < got["T_err"] < 1.0 and abs(got["T"] - 701.3705) < 2 * got["T_err"]
    assert got["unknowns"][-1] == 28_658 and got["delta_U_over_theta"] == pytest.approx(3.0, rel=1e-12)
    assert cap.err.strip() == ("escape: solving the backward equation on three grids, the finest 28,658 "
                               "unknowns")


@pytest.mark.parametrize("extra, words", [
    (["--noise", "exponential", "--theta", "0.0006", "--ratio", "0.3", "--current", "0.015", "--sign", "+"],
     ["poisson, bipoisson", "exponential"]),
    (["--theta", "1e-5", "--ratio", "0", "--sign", "+"], ["unknowns", "--force", "--n"]),
    (["--theta", "0.0006", "--ratio", "0", "--sign", "+", "--n", "8,8,12"], ["--n", "increasing"]),
    (["--theta", "0.0006", "--ratio", "0", "--sign", "+", "--K", "-1"], ["--K"]),
    (["--theta", "0.0006", "--ratio", "0", "--sign", "+", "--x-exit", "0.1"], ["x_exit"]),
])
def test_exact_refuses_in_one_line(capsys, extra, words):
    assert run_cli(["exact", *extra]) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("escape: error: ") and cap.out == "", cap.err
    for w in words:
        assert w in lines[0], (w, lines[0])


def test_exact_help_states_its_range_of_validity(capsys):
    with pytest.raises(SystemExit):
        main(["exact", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for phrase in ("Range of validity: the poisson and bipoisson laws only", "dt -> 0",
                   "did not converge", "--x-exit", "default 24,32,48"):
        assert phrase in text, phrase


class _Terminal:
    """A stderr that says it is a terminal (and keeps what is written)."""

    def __init__(self):
        self.text = ""

    def write(self, s):
        self.text += s
        return len(s)

    def flush(self):
        pass

    def isatty(self):
        return True


@pytest.mark.parametrize("tty", [False, True])
def test_progress_bars_only_where_stderr_is_a_terminal(monkeypatch, capsys, fake_simulate, tmp_path, tty):
    """A redirected log got 66 kB of tqdm lines: every bar of the CLI (simulate's, and the
    sweep's over points and its simulator's) is on only where stderr is a terminal."""
    import escape.simulate as sim

    seen = []
    fake = sim.simulate
    monkeypatch.setattr(sim, "simulate", lambda *a, **kw: (seen.append(kw["progress"]), fake(*a, **kw))[1])
    import escape.sweep as sweep_mod

    sweeps = []
    monkeypatch.setattr(sweep_mod, "run_sweep", lambda *a, **kw: sweeps.append(kw["progress"]) or
                        (_ for _ in ()).throw(KeyboardInterrupt))
    if tty:
        monkeypatch.setattr(sys, "stderr", _Terminal())
    assert run_cli(["simulate", *GOOD]) == 0
    spec = tmp_path / "s.toml"
    spec.write_text('format = 1\n[sweep]\nname = "t"\nseed = 1\n[defaults]\nevents = 10\n'
                    '[[points]]\nid = "a"\nsign = "+"\nD = 0.0012\n')
    assert run_cli(["sweep", str(spec), "--out", str(tmp_path / "o.h5"), "--device", "cpu"]) == 130
    assert seen == [tty] and sweeps == [tty]
    assert run_cli(["simulate", *GOOD, "--json"]) == 0 and seen[-1] is False  # JSON: never a bar


@pytest.mark.slow  # 2.4 s: a simulation in a subprocess
def test_a_redirected_log_gets_no_bar(tmp_path):
    """The real thing: ``escape simulate`` with stderr into a file writes no tqdm line there."""
    log = tmp_path / "log"
    env = dict(os.environ)
    env.setdefault("WARP_CACHE_PATH", "/tmp/warpcache-archive")
    with open(log, "w") as f:
        code = "import sys; from escape.cli import main; sys.exit(main())"
        proc = subprocess.run([sys.executable, "-c", code, "simulate", "--theta", "0.0006", "--ratio", "0",
                               "--sign", "+", "--events", "50", "--particles", "16", "--device", "cpu"],
                              stdout=subprocess.PIPE, stderr=f, text=True, timeout=600, env=env)
    assert proc.returncode == 0 and proc.stdout.startswith("T = ")
    text = log.read_text()
    assert "esc/s" not in text and "escapes:" not in text and len(text) < 2000, text[-500:]


def test_usage_errors_are_one_line(capsys):
    """``action --noise gauss`` printed nine lines of usage; every subcommand's usage error is one
    line naming what is valid, status 2."""
    from escape.noise import LAW_NAMES

    assert run_cli(["action", "--noise", "gauss", "--sign", "+", "--theta", "0.0006", "--ratio", "0.3",
                    "--current", "0.015"]) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and cap.out == "", cap.err
    assert lines[0].startswith("escape action: error: argument --noise: invalid choice: 'gauss'")
    assert all(f"'{law}'" in lines[0] for law in LAW_NAMES) and "--ratio 0" in lines[0]
    for argv in (["frobnicate"], ["info"], ["exact", "--theta", "x", "--sign", "+"], ["sweep"], []):
        assert run_cli(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and ": error: " in err[0], (argv, err)
