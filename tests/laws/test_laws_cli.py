"""The laws on the command line and in sweep specs: --noise with its shape flags, TOML fields."""

from __future__ import annotations

import json
import os

import pytest
from helpers import spec_toml

from escape import wkb
from escape.cli import main
from escape.problem import Problem
from escape.sweep import parse_spec
from escape.sweep._spec import to_toml

GROUPS = ["--theta", "1", "--ratio", "0.3", "--current", "0.015"]


def run_cli(argv):
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


def test_action_noise_json_keys_and_value(capsys):
    assert run_cli(["action", *GROUPS, "--sign", "-", "--json"]) == 0
    poisson = json.loads(capsys.readouterr().out)
    assert run_cli(["action", *GROUPS, "--sign", "-", "--json", "--noise", "binomial",
                    "--transmission", "0.3"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got.keys() == poisson.keys()
    assert set(got["params"]) == set(poisson["params"]) | {"law", "shape"}
    assert (got["params"]["law"], got["params"]["shape"]) == ("binomial", 0.3)
    p = wkb.WKBParams.from_problem(Problem.from_groups(1.0, 0.3, 0.015, sign=-1, law="binomial",
                                                       transmission=0.3))
    assert got["S"] == wkb.action(p).S
    # the raw form of bipoisson (--rate-back) and its grouped form agree on the law's groups
    assert run_cli(["action", "--noise", "bipoisson", "--D", "1.4", "--lam", "0.02", "--rate", "2",
                    "--rate-back", "1", "--sign", "+", "--json"]) == 0
    raw = json.loads(capsys.readouterr().out)
    assert raw["params"]["shape"] == 0.5 and raw["exists"]


@pytest.mark.parametrize("extra, word", [
    (["--back-ratio", "0.5"], "--back-ratio"),
    (["--transmission", "0.5"], "--transmission"),
    (["--noise", "bipoisson", "--back-ratio", "1"], "--back-ratio"),
    (["--noise", "bipoisson", "--back-ratio", "1.5"], "--back-ratio"),
    (["--noise", "binomial", "--transmission", "0"], "--transmission"),
    (["--noise", "binomial", "--transmission", "1"], "--transmission"),
    (["--noise", "binomial"], "--transmission"),
    (["--noise", "exponential", "--rate-back", "0.1"], "--rate-back"),
])
@pytest.mark.parametrize("cmd", ["simulate", "action"])
def test_bad_law_input_exit_2_one_line_nothing_written(tmp_path, capsys, extra, word, cmd):
    out = tmp_path / "out.h5"
    tail = ["--events", "10", "--out", str(out)] if cmd == "simulate" else []
    status = run_cli([cmd, "--theta", "0.0005", "--ratio", "0.3", "--current", "0.015", "--sign", "+",
                      *extra, *tail])
    cap = capsys.readouterr()
    assert status == 2
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("escape: error:") and word in lines[0], cap.err
    assert cap.out == "" and os.listdir(tmp_path) == []


SPEC = spec_toml("laws", 3, {"events": 100, "ratio": 0.3, "current": 0.015}, [
    {"id": "b", "sign": "+", "theta": 0.0017, "noise": "bipoisson", "back_ratio": 0.5},
    {"id": "t", "sign": "-", "theta": 0.0012, "noise": "binomial", "transmission": 0.3},
    {"id": "p", "sign": "-", "theta": 0.0012},
])


def test_spec_law_fields_round_trip():
    sw = parse_spec(SPEC)
    b, t, p = (sw.point(i).problem for i in ("b", "t", "p"))
    assert b == Problem.from_groups(0.0017, 0.3, 0.015, sign=1, law="bipoisson", back_ratio=0.5)
    assert t == Problem.from_groups(0.0012, 0.3, 0.015, sign=-1, law="binomial", transmission=0.3)
    assert p.law == "poisson"
    again = parse_spec(to_toml(sw))
    assert [again.point(i).problem for i in ("b", "t", "p")] == [b, t, p]


@pytest.mark.parametrize("old, new, match", [
    ('back_ratio = 0.5', 'back_ratio = 1.0', "back_ratio must be finite and in"),
    ('noise = "bipoisson"\n', '', "back_ratio belongs to noise bipoisson"),
    ('transmission = 0.3', 'transmission = "a"', "transmission must be a number"),
    ('noise = "binomial"', 'noise = "gauss"', "noise must be one of"),
])
def test_spec_law_errors_name_the_field(old, new, match):
    with pytest.raises(ValueError, match=match):
        parse_spec(SPEC.replace(old, new, 1))
