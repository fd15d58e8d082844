"""``escape infer``: the example file, --json, --plot, and bad input (one line, exit 2, nothing
written)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from escape.cli import main

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "docs" / "data" / "infer_example.csv"
TABLES = ROOT / "docs" / "data" / "infer_tables.json"


@pytest.fixture()
def tables(tmp_path):
    """A copy of the committed tables (a run may add to the cache it is given)."""
    p = tmp_path / "tables.json"
    shutil.copy(TABLES, p)
    return str(p)


def _run(capsys, *argv):
    rc = main(["infer", *map(str, argv)])
    out, err = capsys.readouterr()
    return rc, out, err


def test_example_json(capsys, tables, tmp_path):
    """The example (CPU simulation of Poisson noise, F3 = 1, theta_scale = 1 kept out of the file):
    --json has the issue's keys, the intervals hold the truth, the Gaussian model is rejected;
    --plot writes a PNG."""
    png = tmp_path / "fit.png"
    rc, out, err = _run(capsys, EXAMPLE, "--json", "--tables", tables, "--plot", png)
    assert rc == 0, err
    d = json.loads(out)
    for k in ("estimates", "model_comparison", "goodness_of_fit"):
        assert k in d
    e = d["estimates"]
    assert set(e) >= {"theta_scale", "F3"}
    for name, truth in (("F3", 1.0), ("theta_scale", 1.0)):
        assert set(e[name]) >= {"value", "lo", "hi"}
        assert e[name]["lo"] <= truth <= e[name]["hi"]
    assert d["model_comparison"]["likelihood_ratio"]["all_vs_gaussian"]["p_value"] < 1e-20
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_example_text(capsys, tables):
    rc, out, _ = _run(capsys, EXAMPLE, "--tables", tables)
    assert rc == 0
    assert "F3" in out and "goodness of fit" in out and "likelihood ratio" in out


def _csv(tmp_path, text):
    p = tmp_path / "d.csv"
    p.write_text(text)
    return p


HEAD = "sign,theta,ratio,current,escapes,total_time\n"
ROWS = ("+1,0.000425,0.6,0.05,3000,5.1e6\n-1,0.000425,0.6,0.05,3000,6.4e6\n"
        "+1,0.00034,0.6,0.05,3000,1.3e7\n-1,0.00034,0.6,0.05,3000,1.8e7\n")


@pytest.mark.parametrize("text, match", [
    ("sign,theta,ratio,current,total_time\n+1,0.0004,0.6,0.05,1e6\n", "missing column 'escapes'"),
    ("sign,ratio,current,escapes,total_time\n+1,0.6,0.05,10,1e6\n", "missing noise columns"),
    ("sign,theta,ratio,current,escapes\n+1,0.0004,0.6,0.05,10\n", "missing column: give one of"),
    (HEAD + "+1,0.0004,0.6,0.05,-3,1e6\n-1,0.0004,0.6,0.05,3,1e6\n", "escapes must be an integer >= 0"),
    (HEAD + "+1,0.0004,0.6,0.05,3,-1e6\n-1,0.0004,0.6,0.05,3,1e6\n", "total_time must be > 0"),
    (HEAD + "+1,0.0004,0.6,0.05,30,1e6\n+1,0.0003,0.6,0.05,30,1e6\n", "one sign only"),
    (HEAD + "+1,0.0004,0.6,0.05,30,1e6\n-1,0.0004,0.6,0.05,30,1e6\n", "not identifiable"),
    (HEAD + "2,0.0004,0.6,0.05,30,1e6\n", "sign must be"),
    # three escapes per point: F3's interval spans the whole table (say so, no number)
    (HEAD + ROWS.replace(",3000,", ",3,").replace("e6\n", "e3\n").replace("e7\n", "e4\n"),
     "not bounded by the data"),
    ("sign,theta,ratio,current,escapes,total_time,colour\n", "unknown column"),
    (HEAD + ROWS.replace("0.6,", "1.6,", 1), "ratio"),
])
def test_bad_input_one_line_exit_2(capsys, tmp_path, tables, text, match):
    png = tmp_path / "p.png"
    rc, out, err = _run(capsys, _csv(tmp_path, text), "--tables", tables, "--plot", png)
    assert rc == 2
    assert out == ""
    assert err.count("\n") == 1 and err.startswith("escape: error: ") and match in err, err
    assert not png.exists()


def test_bad_options(capsys, tmp_path, tables):
    rc, _, err = _run(capsys, EXAMPLE, "--plot", tmp_path / "nodir" / "x.png", "--tables", tables)
    assert rc == 2 and "folder" in err
    rc, _, err = _run(capsys, tmp_path / "none.csv")
    assert rc == 2 and "no such file" in err
    rc, _, err = _run(capsys, EXAMPLE, "--z-asym-err", "-1", "--tables", tables)
    assert rc == 2 and "--z-asym-err" in err
    rc, _, err = _run(capsys, EXAMPLE, "--prefactor", "given", "--tables", tables)
    assert rc == 2 and "log_Z" in err


@pytest.mark.slow  # 3.2 s: WKB tables in a subprocess
def test_given_prefactor_identifies_theta_at_one_theta(capsys, tmp_path, tables):
    """With log Z from a simulation fit (columns log_Z, log_Z_err) one theta suffices; the
    prefactor's error widens theta_scale (it enters log T as log Z does)."""
    text = ("sign,theta,ratio,current,escapes,total_time,log_Z,log_Z_err\n"
            "+1,0.00042496252863773653,0.6,0.05,3052,5120000.0,3.60,0.01\n"
            "-1,0.00042496252863773653,0.6,0.05,3026,6400000.0,3.60,0.01\n")
    p = _csv(tmp_path, text)
    widths = []
    for err_ in ("0.01", "0.1"):
        p.write_text(text.replace(",0.01\n", f",{err_}\n"))
        rc, out, err = _run(capsys, p, "--prefactor", "given", "--wkb-err", "0", "--json", "--tables", tables)
        assert rc == 0, err
        e = json.loads(out)["estimates"]["theta_scale"]
        widths.append(e["hi"] - e["lo"])
    assert widths[1] > 2 * widths[0]


def test_archive_input_drops_the_shape(capsys, tmp_path, tables):
    """An archive (runs appended as the simulator writes them) is read as points with the
    problem's groups and law, the shape (the simulation's truth) left out; escape infer takes it."""
    import numpy as np

    from escape.archive import append_run
    from escape.infer import read_archive
    from escape.problem import Problem
    from escape.result import SimulationResult

    path = tmp_path / "a.h5"
    dU = 0.0016998501145509461
    runs = ((4, 1, 3052, 5.12e6), (4, -1, 3026, 6.4e6), (5, 1, 3096, 1.344e7), (5, -1, 3001, 1.792e7))
    for k, s, n, t in runs:
        p = Problem.from_groups(dU / k, 0.6, 0.05, law="binomial", transmission=0.3, sign=s)
        res = SimulationResult(problem=p, escape_times=np.ones(n), mean_time=t / n, stderr=t / n**1.5,
                               naive_mean=t / n, events=n, censored=0, particle_steps=int(round(t / p.dt)),
                               wall_s=1.0, device="cpu", seed=1, particles=128)
        append_run(path, res, run_id=f"r{k}{s:+d}")
    pts = read_archive(path)
    assert [p.law for p in pts] == ["binomial"] * 4
    assert all(p.ratio == pytest.approx(0.6) and p.current == pytest.approx(0.05) for p in pts)
    assert not any(hasattr(p, "transmission") for p in pts)
    assert sorted(p.escapes for p in pts) == [3001, 3026, 3052, 3096]
    rc, out, err = _run(capsys, path, "--json", "--tables", tables)
    assert rc == 0, err
    assert "tau" in json.loads(out)["estimates"]


def test_escape_rate_and_mean_time_columns(tmp_path):
    """A rate with its count (escape_rate) gives the same points as total_time."""
    from escape.infer import read_csv

    a = read_csv(_csv(tmp_path, HEAD + ROWS))
    rows = [r.split(",") for r in ROWS.strip().split("\n")]
    rate = "sign,theta,ratio,current,escapes,escape_rate\n" + "".join(
        f"{s},{t},{r},{c},{n},{int(n) / float(T)!r}\n" for s, t, r, c, n, T in rows)
    b = read_csv(_csv(tmp_path, rate))
    assert [p.total_time for p in b] == pytest.approx([p.total_time for p in a], rel=1e-12)
    assert [p.escapes for p in b] == [p.escapes for p in a]


def test_readme_and_docs_show_what_the_example_prints(capsys, tables):
    """The printed lines that README.md and docs/inference.md quote are the command's output."""
    rc, out, _ = _run(capsys, EXAMPLE, "--tables", tables)
    assert rc == 0
    got = {line.strip() for line in out.splitlines()}
    for doc, start in (("README.md", "## Inferring the noise"), ("docs/inference.md", "## The example")):
        section = (ROOT / doc).read_text().split(start, 1)[1].split("\n## ", 1)[0]
        block = [ln.strip() for ln in section.splitlines()
                 if ln.startswith("    ") and not ln.strip().startswith(("escape infer", "$", "..."))]
        assert block and all(ln in got for ln in block), [ln for ln in block if ln not in got]



JHEAD = "sign,noise,Ic,C,T,bias,Q,noise_current,charge,escapes,total_time_s\n"
JROW = "{s},poisson,1e-6,1e-12,0.05,{b},5,5e-9,1,{n},{t}\n"
JKW = {"Ic": 1e-6, "C": 1e-12, "T": 0.05, "Q": 5, "noise_current": 5e-9}


def _groups(q):
    return (q.theta, q.ratio, q.current)


def test_junction_columns_map_through_escape_junction(tmp_path):
    """A junction in SI units (Ic, C, T, bias, Q, I_N, charge; times in seconds) reads as the
    groups, damping and washboard of escape.junction.Junction.problem() (the one map), and the
    observed seconds become model time (t omega_p0). A binomial source with fano = 1 - tau is the
    junction's binomial law of transmission tau (same kappa_1, kappa_2: the shape is left to the
    inference)."""
    from escape.infer import read_csv
    from escape.junction import Junction

    p = tmp_path / "j.csv"
    rows = ((1, 0.95, 2e-6), (-1, 0.96, 1e-6))
    p.write_text(JHEAD + "".join(JROW.format(s=f"{s:+d}", b=b, n=50, t=t) for s, b, t in rows))
    for q, (s, b, t) in zip(read_csv(p), rows, strict=True):
        j = Junction(**JKW, bias=b, sign=s)
        prob = j.problem()
        assert _groups(q) == pytest.approx(_groups(prob), rel=1e-12)
        assert q.alpha == pytest.approx(prob.alpha, rel=1e-15) and q.potential == prob.potential
        assert q.total_time == pytest.approx(t * j.omega_p0, rel=1e-15) and q.sign == s
    row = "{s},binomial,1e-6,1e-12,0.05,0.95,5,5e-9,1,0.7,10,1e-6\n"
    p.write_text(JHEAD.replace("escapes", "fano,escapes") + row.format(s="+1") + row.format(s="-1"))
    prob = Junction(**JKW, bias=0.95, noise="binomial", transmission=0.3).problem()
    assert _groups(read_csv(p)[0]) == pytest.approx(_groups(prob), rel=1e-12)


JBIN = "{s},binomial,1e-6,1e-12,0.05,0.95,5,5e-9,1,10,1e-6\n"
JPOI = "+1,poisson,1e-6,1e-12,0.05,{b},5,5e-9,1,10,1e-6\n"


@pytest.mark.parametrize("text, match", [
    (JHEAD + JBIN.format(s="+1") + JBIN.format(s="-1"), "give fano"),
    (JHEAD.replace("total_time_s", "total_time") + JPOI.format(b=0.95), "take the times in seconds"),
    (HEAD.replace("total_time", "total_time_s") + "+1,0.0004,0.6,0.05,30,1e-6\n",
     "needs the junction columns"),
    (JHEAD.replace("sign,", "sign,alpha,") + "+1,0.5," + JPOI.format(b=0.95)[3:],
     "the junction sets the damping"),
    (JHEAD + JPOI.format(b=1.2), "bias"),
])
def test_junction_bad_input_one_line_exit_2(capsys, tmp_path, tables, text, match):
    rc, out, err = _run(capsys, _csv(tmp_path, text), "--tables", tables)
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("escape: error: ") and match in err, err
