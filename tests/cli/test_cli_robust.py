"""Issue 11's rough edges, as a new user met them: every command ends quickly with a result or
one line on stderr and the right exit status, and nothing is written by a command that fails.

Statuses: 2 for bad input (argparse's and ours), 1 for a solver or file-system failure.
"""

from __future__ import annotations

import re
import time

import pytest
from helpers import spec_toml

from escape.cli import main

QUICK = ["--theta", "0.0006", "--ratio", "0.3", "--current", "0.015", "--sign", "+"]


def run_cli(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


def one_error_line(err: str) -> str:
    lines = [ln for ln in err.strip().splitlines() if not ln.startswith("Warp CUDA warning")]
    assert len(lines) == 1, err
    assert lines[0].startswith("escape") and "error" in lines[0], err
    return lines[0]


# ------------------------------------------------------------------------- hangs, bogus results
@pytest.mark.parametrize("theta, ratio, precision", [("1e80", "0", "float32"), ("1e300", "0", "float64"),
                                                     ("1e15", "0.5", "float32")])
def test_noise_the_state_cannot_hold_is_refused(tmp_path, capsys, theta, ratio, precision):
    """theta = 1e80 in float32 used to hang (the kick overflowed to inf, the state to NaN, and a
    NaN particle never crosses x_exit); with --max-steps it returned T = 2941 from 17 events."""
    t0 = time.perf_counter()
    status = run_cli(["simulate", "--theta", theta, "--ratio", ratio, "--current", "1", "--sign", "+",
                      "--events", "50", "--particles", "16", "--device", "cpu", "--precision", precision,
                      "--out", str(tmp_path / "o.h5")])
    line = one_error_line(capsys.readouterr().err)
    assert status == 2 and "noise too strong" in line and precision in line
    assert time.perf_counter() - t0 < 10 and not (tmp_path / "o.h5").exists()


def test_strong_noise_that_fits_the_state_escapes_within_a_step(capsys):
    """theta = 1e15, Gaussian, float32: kick ~1e7, representable: every particle escapes in about
    a step and a half (T = 0.076 time units), and the run ends at once instead of recording
    millions of escapes per particle to satisfy the start-up rule (min_time relaxes to 1000 T/2)."""
    status = run_cli(["simulate", "--theta", "1e15", "--ratio", "0", "--sign", "+", "--events", "50",
                      "--particles", "16", "--device", "cpu", "--json"])
    import json

    out = json.loads(capsys.readouterr().out)
    assert status == 0
    assert 0.05 < out["mean_time"] < 0.1  # 1 to 2 steps of dt = 0.05
    assert out["events"] < 100_000


@pytest.mark.parametrize("alpha", ["1e-8", "0.001"])
def test_action_at_too_weak_damping_is_refused_at_once(capsys, alpha):
    """alpha = 1e-8 ran for minutes with memory past 2 GB (the Gaussian start path winds
    ~omega_0/alpha times round the well)."""
    t0 = time.perf_counter()
    status = run_cli(["action", "--ratio", "0.3", "--current", "0.015", "--sign", "+", "--theta",
                      "0.000425", "--alpha", alpha])
    line = one_error_line(capsys.readouterr().err)
    assert status == 2 and "alpha" in line and time.perf_counter() - t0 < 5


@pytest.mark.slow  # 5 s: two WKB solves in subprocesses
def test_action_solver_failure_exits_1_and_no_connection_exits_0(capsys):
    """A solver failure (alpha = 5: a node at the well bottom, solve_bvp does not converge) is not
    a physical 'no connection' and must be told apart by the exit status."""
    status = run_cli(["action", "--ratio", "0.3", "--current", "0.015", "--sign", "-", "--theta",
                      "0.000425", "--alpha", "5"])
    cap = capsys.readouterr()
    assert status == 1 and cap.out == ""
    assert "solver failed" in cap.err and len(cap.err.strip().splitlines()) == 1
    # pure Poisson, s = -1, I = 0.005 (1/I = 200, beyond 1/a = 107): no connection, a result
    status = run_cli(["action", "--ratio", "1", "--current", "0.005", "--sign", "-",
                      "--theta", "0.000425"])
    cap = capsys.readouterr()
    assert status == 0 and cap.out.startswith("no connection")
    assert "no connection: no connection" not in cap.out


# ------------------------------------------------------------------------- bad archives, --out
def _bad_archives(tmp_path):
    text = tmp_path / "notes.txt"
    text.write_text("not an archive\n")
    spec = tmp_path / "spec.toml"
    spec.write_text('format = 1\n[sweep]\nname = "x"\nseed = 1\n')
    import h5py

    good = tmp_path / "good.h5"
    with h5py.File(good, "w") as f:
        f.create_dataset("x", data=list(range(10000)))
    trunc = tmp_path / "trunc.h5"
    trunc.write_bytes(good.read_bytes()[:3000])
    return {"text": text, "toml": spec, "truncated": trunc, "directory": tmp_path,
            "missing": tmp_path / "nothere.h5"}


@pytest.mark.parametrize("command", ["analyze", "figures", "info"])
@pytest.mark.parametrize("kind", ["text", "toml", "truncated", "directory", "missing"])
def test_analyze_and_figures_refuse_bad_archives_in_one_line(tmp_path, capsys, command, kind):
    path = _bad_archives(tmp_path)[kind]
    extra = ["--out", str(tmp_path / "figs")] if command == "figures" else []
    status = run_cli([command, str(path), *extra])
    line = one_error_line(capsys.readouterr().err)
    assert status == 2 and str(path) in line
    assert not (tmp_path / "figs").exists()


def test_figures_out_onto_a_file_is_refused(tmp_path, capsys):
    import h5py

    from escape import archive

    a = tmp_path / "a.h5"
    with h5py.File(a, "w") as f:
        f.attrs["format_version"] = archive.FORMAT_VERSION
    target = tmp_path / "file"
    target.write_text("x")
    status = run_cli(["figures", str(a), "--out", str(target)])
    line = one_error_line(capsys.readouterr().err)
    assert status == 2 and "not a directory" in line and target.read_text() == "x"


# ------------------------------------------------------------------------- nothing written on failure
def one_point_spec(extra: str = "", theta: float = 0.0006) -> str:
    """A spec of one point of the paper's Fig. 2 groups; ``extra``: TOML lines of that point."""
    point = {"id": "a", "sign": "+", "theta": theta}
    return spec_toml("t", 3, {"events": 100, "ratio": 0.3, "current": 0.015}, [point]) + extra + "\n"


@pytest.mark.parametrize("case", ["cuda", "particles", "cost"])
def test_sweep_that_cannot_run_writes_no_archive(tmp_path, capsys, case):
    from conftest import cuda_available

    if case == "cuda" and cuda_available():
        pytest.skip("needs a machine without CUDA")
    theta, extra, device = 0.0006, "", "cpu"
    if case == "cuda":
        device = "cuda"
    elif case == "particles":
        extra = "particles = 100000000000000"
    else:  # theta = 1e-5: DeltaU/theta = 170, an estimated 1e78 particle-steps
        theta = 1e-5
    spec = tmp_path / "s.toml"
    spec.write_text(one_point_spec(extra, theta))
    out = tmp_path / "o.h5"
    t0 = time.perf_counter()
    status = run_cli(["sweep", str(spec), "--out", str(out), "--device", device, "--no-progress"])
    line = one_error_line(capsys.readouterr().err)
    assert status == 2 and not out.exists() and time.perf_counter() - t0 < 20
    if case == "cost":
        assert "point a" in line and "--force" in line
    if case == "particles":  # a spec error, and like every spec error it names the file
        assert "particles" in line and line.startswith(f"escape: error: {spec}: point 'a'")


@pytest.mark.parametrize("value", ["1e11", "100000000000", "2147483648"])
def test_spec_particles_beyond_the_index_range_name_the_file(tmp_path, capsys, value):
    """Issue 33: ``particles = 1e11`` named no file (the bound was the simulator's, checked once
    the device was known). Now the spec refuses it, for ``--cost`` too, naming file and point."""
    spec = tmp_path / "s.toml"
    spec.write_text(one_point_spec(f"particles = {value}"))
    assert run_cli(["sweep", str(spec), "--cost"]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert line.startswith(f"escape: error: {spec}: point 'a' (#1): field 'particles' must be an integer")
    assert ("2147483647" in line) == ("e" not in value)  # a float is refused as no integer at all


def test_spec_bound_is_the_simulators():
    from escape.simulate import MAX_EVENTS, MAX_PARTICLES
    from escape.sweep._spec import INDEX_MAX

    assert INDEX_MAX == MAX_PARTICLES == MAX_EVENTS


def test_memory_refusal_of_a_point_names_the_spec(tmp_path, capsys):
    """2^31 - 1 particles pass the spec but not the CPU's memory (96 bytes each: 206 GB): the
    refusal names the spec file and the point, like the spec's own errors."""
    spec = tmp_path / "s.toml"
    spec.write_text(one_point_spec("particles = 2147483647"))
    out = tmp_path / "o.h5"
    assert run_cli(["sweep", str(spec), "--out", str(out), "--device", "cpu"]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert line.startswith(f"escape: error: {spec}: point a: ") and "GiB" in line and not out.exists()


def test_the_memory_check_asks_the_device_once(monkeypatch):
    """``check_run_size`` runs for every point of a sweep, thrice; the device's memory is asked
    once per process (a CUDA query cost ~0.2 s while no array held the context: docs/performance.md),
    and the refusal still uses the device's real size."""
    import os

    from escape import simulate as sm

    calls = []
    real = os.sysconf

    def counted(name):
        calls.append(name)
        return real(name)

    sm._device_memory.cache_clear()
    monkeypatch.setattr(os, "sysconf", counted)
    try:
        have = real("SC_PAGE_SIZE") * real("SC_PHYS_PAGES")
        fits = int(0.7 * have / sm._BYTES_PER_PARTICLE)
        for _ in range(50):
            sm.check_run_size(min(fits, sm.MAX_PARTICLES), 10, "cpu")
        too_many = int(0.9 * have / sm._BYTES_PER_PARTICLE)
        if too_many <= sm.MAX_PARTICLES:
            with pytest.raises(ValueError, match="use fewer particles"):
                sm.check_run_size(too_many, 10, "cpu")
        assert sorted(calls) == ["SC_PAGE_SIZE", "SC_PHYS_PAGES"]
        assert sm._device_memory("cpu") == float(have)
    finally:
        sm._device_memory.cache_clear()


def test_simulate_refuses_what_cannot_finish(capsys):
    status = run_cli(["simulate", "--theta", "1e-5", "--ratio", "0", "--sign", "+", "--events", "100",
                      "--device", "cpu"])
    line = one_error_line(capsys.readouterr().err)
    assert status == 2 and "--force" in line and "particle-steps" in line
    status = run_cli(["simulate", *QUICK, "--events", "9" * 23, "--device", "cpu"])
    assert status == 2 and "events" in one_error_line(capsys.readouterr().err)
    status = run_cli(["simulate", *QUICK, "--events", "10", "--particles", str(10**12), "--device", "cpu"])
    line = one_error_line(capsys.readouterr().err)
    assert status == 2 and "2147483647" in line  # the bound, not Warp's internal text


def test_check_feasible_force_and_the_day_bound():
    from escape.sweep import MAX_RUN_SECONDS, THROUGHPUT, check_feasible

    day = MAX_RUN_SECONDS * THROUGHPUT["cpu"]
    assert check_feasible(0.5 * day, "cpu", "x") == pytest.approx(0.5 * MAX_RUN_SECONDS)
    with pytest.raises(ValueError, match="more than a day"):
        check_feasible(2.0 * day, "cpu", "x")
    assert check_feasible(2.0 * day, "cpu", "x", force=True) == pytest.approx(2 * MAX_RUN_SECONDS)
    assert check_feasible(2.0 * day, "cuda", "x") < MAX_RUN_SECONDS  # a GPU runs it in minutes


def test_sweep_cost_needs_no_archive_and_a_run_needs_one(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text(one_point_spec())
    assert run_cli(["sweep", str(spec), "--cost"]) == 0
    assert "particle-steps (1 points)" in capsys.readouterr().out
    assert run_cli(["sweep", str(spec)]) == 2
    assert "--out" in one_error_line(capsys.readouterr().err)


def test_binary_spec_is_named(tmp_path, capsys):
    spec = tmp_path / "bin.toml"
    spec.write_bytes(b"\x89HDF\r\n\x1a\n\xff\xfe")
    status = run_cli(["sweep", str(spec), "--out", str(tmp_path / "o.h5")])
    line = one_error_line(capsys.readouterr().err)
    assert status == 2 and str(spec) in line and "UTF-8" in line


# ------------------------------------------------------------------------- stdout, help
def test_stdout_holds_only_the_result(capsys):
    status = run_cli(["simulate", *QUICK, "--events", "50", "--particles", "16", "--device", "cpu"])
    out = capsys.readouterr().out
    assert status == 0
    assert out.startswith("T = ") and len(out.strip().splitlines()) == 1, out


@pytest.mark.parametrize("command, options", [
    ("simulate", ["--device", "--scheme", "--precision", "--seed", "--dt", "--alpha", "--particles"]),
    ("sweep", ["--device", "--executor", "--workers"]),
    ("action", ["--cumulants", "--method", "--alpha"]),
])
def test_help_states_defaults_and_has_a_description(capsys, command, options):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    text = " ".join(capsys.readouterr().out.split())
    head, body = text.split("options:", 1)
    for opt in options:  # the option's own entry: its name followed by its metavar or choices
        m = re.search(rf"{re.escape(opt)} (?:[A-Z][A-Z_]*|\{{[^}}]*\}})", body)
        chunk = body[m.end():].split(" --", 1)[0]
        assert "default" in chunk, (opt, chunk)
    # a description paragraph, not only the usage line
    assert len(head.split("]")[-1]) > 200, head
    if command == "simulate":
        assert "at least" in text  # --events is a minimum
        assert "model time" in text  # units of T and dt


def test_print_json_uses_the_one_codec(capsys):
    """``--json`` output: NumPy values as numbers, NaN as null (valid JSON), through escape._json."""
    import json

    import numpy as np

    from escape.cli.common import print_json

    print_json({"S": np.float32(1.5), "n": np.int64(3), "bad": float("nan"), "v": np.array([1.0, np.inf])})
    out = capsys.readouterr().out
    assert json.loads(out) == {"S": 1.5, "n": 3, "bad": None, "v": [1.0, None]}
    assert "NaN" not in out and "Infinity" not in out
