"""Property-based tests of bad input (hypothesis): problems and sweep specs.

Every input is either accepted or rejected with a ``ValueError`` whose message names the field;
never another exception, a hang or a NaN. A bounded subset of accepted problems (barriers
``DeltaU/theta`` in [0.5, 2], a small escape target and a step budget) is simulated: the result
is finite (or ``status == "budget"``) with no NaN anywhere in its summary.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from escape.potential import Cubic, Washboard
from escape.problem import MAX_KICK, Problem, parse_sign, step_kick
from escape.sweep import parse_spec, spec_from_dict

CLI = [sys.executable, "-c", "import sys; from escape.cli import main; sys.exit(main())"]

# Numbers of every kind: NaN, +-inf, negative, zero, huge, tiny and subnormal.
floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, -1.0, 1e-100, 1e100, -1e100, 0.5, 1.0, 2.0, 1e308, 5e-324]),
)
extreme = st.sampled_from([1e300, 1e308, -1e300, 1e-300, 5e-324, 1e200, 1e-200])
junk = st.one_of(
    floats,
    st.integers(min_value=-(2**70), max_value=2**70),
    st.booleans(),
    st.none(),
    st.text(max_size=6),
    st.sampled_from(["nan", "inf", "1.0", "+", "-", "", "count", "float32"]),
    st.lists(st.integers(), max_size=2),
    st.dictionaries(st.sampled_from(["a", "name"]), st.integers(), max_size=1),
)

VALID = {"alpha": 0.5, "D": 0.002, "lam": 0.01, "rate": 0.1, "sign": 1, "dt": 0.05, "x_exit": None,
         "scheme": "count", "precision": "float32"}


def names(field: str, msg: str) -> bool:
    """Whether ``msg`` names ``field`` (as a word: 'D' in 'give D > 0', not in 'Devices')."""
    return re.search(rf"(?<![A-Za-z_]){re.escape(field)}(?![A-Za-z_])", msg) is not None


def _finite_summary(res) -> None:
    for k in ("mean_time", "stderr", "naive_mean"):
        v = getattr(res, k)
        assert not math.isnan(v), (k, v)
    assert res.events >= 0 and res.particle_steps > 0 and res.censored >= 0
    assert np.all(np.isfinite(res.escape_times)) and np.all(res.escape_times > 0)
    assert all(not (isinstance(v, float) and math.isnan(v)) for v in res.info.values()), res.info


# ------------------------------------------------------------------------------ Problem
@settings(max_examples=400, deadline=None)
@given(field=st.sampled_from(sorted(VALID)), value=junk)
def test_problem_accepts_or_names_the_bad_field(field, value):
    kw = dict(VALID, **{field: value})
    try:
        p = Problem(**kw)
    except ValueError as exc:
        msg = str(exc)
        # lam = 0 with rate > 0, or no noise left at all: the message names the field or theta.
        assert names(field, msg) or (field in ("D", "lam", "rate", "alpha") and names("theta", msg)), msg
        return
    for k in ("alpha", "D", "lam", "rate", "dt", "x_exit"):
        v = getattr(p, k)
        assert isinstance(v, float) and math.isfinite(v), (k, v)
    assert p.alpha > 0 and 0 < p.dt <= 0.5 and p.x_exit > p.x_max and p.theta > 0
    assert p.sign in (1, -1) and p.scheme in ("count", "exact") and p.precision in ("float32", "float64")
    assert Problem.from_dict(p.to_dict()) == p
    # and it holds the value given, not a replacement for junk (None: x_exit's default)
    _assert_holds(p, field, value)


def _assert_holds(obj, field: str, value) -> None:
    """``obj.field`` is ``value`` as given: a number (not a bool) for the numeric fields, one of
    the allowed words for the others; ``None`` only where the field has a default. An accepted
    junk value (a bool taken for 1, a list, a replaced value) fails here."""
    got = getattr(obj, field)
    if value is None:
        assert field in ("x_exit", "particles", "max_steps", "current", "group"), (field, got)
    elif field in ("scheme", "precision", "id", "group", "name", "description"):
        assert isinstance(value, str) and got == value, (field, value, got)
    elif field == "sign":
        assert got == parse_sign(value), (value, got)
    elif field == "fit":
        assert value is got, (value, got)
    elif field in ("events", "particles", "max_steps", "seed"):
        assert type(value) is int and got == value, (field, value, got)
    else:  # a float field: a number or a numeric string (escape._checks.check_number), no bool
        assert not isinstance(value, bool), (field, value)
        # theta, ratio and current go through the raw map and back: a few roundings
        assert math.isclose(got, float(value), rel_tol=1e-12, abs_tol=1e-300), (field, value, got)


@settings(max_examples=300, deadline=None)
@given(theta=floats, ratio=floats, current=st.one_of(floats, st.none()), alpha=floats)
@example(theta=1e-100, ratio=0.0, current=None, alpha=1.3684718175963215e+218)  # D subnormal
def test_problem_from_groups_accepts_or_names_the_field(theta, ratio, current, alpha):
    try:
        p = Problem.from_groups(theta, ratio, current, alpha=alpha)
    except ValueError as exc:
        msg = str(exc)
        assert any(names(f, msg) for f in ("theta", "ratio", "current", "alpha", "D", "lam", "rate")), msg
        return
    assert 0 <= ratio <= 1 and theta > 0
    assert math.isclose(p.theta, theta, rel_tol=1e-6)
    assert math.isclose(p.ratio, ratio, rel_tol=1e-6, abs_tol=1e-9)
    for v in (p.D, p.lam, p.rate, p.theta, p.current):
        assert math.isfinite(v)


@settings(max_examples=200, deadline=None)
@given(a=floats, b=floats, tilt=floats)
def test_potentials_accept_or_name_the_parameter(a, b, tilt):
    for make, field in ((lambda: Cubic(a=a, b=1.0), "a"), (lambda: Cubic(a=1.0, b=b), "b"),
                        (lambda: Washboard(tilt=tilt), "tilt")):
        try:
            pot = make()
        except ValueError as exc:
            assert names(field, str(exc)), str(exc)
            continue
        assert math.isfinite(pot.delta_U) and pot.delta_U > 0 and pot.x_max > pot.x_min
        _assert_holds(pot, field, {"a": a, "b": b, "tilt": tilt}[field])
        if field == "tilt":
            assert 0 < tilt < 1


@settings(max_examples=30, deadline=None)
@given(value=st.one_of(st.text(min_size=1, max_size=4).filter(lambda s: not _is_number(s)),
                       st.lists(st.integers(), max_size=2)))
def test_potential_wrong_types_name_the_parameter(value):
    # a non-numeric string or a list is never a parameter: refused, not converted
    with pytest.raises(ValueError) as exc:
        Cubic(a=value)
    assert names("a", str(exc.value)), str(exc.value)


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


# ------------------------------------------------------------------------------ simulation
@st.composite
def cheap_problems(draw):
    """Accepted problems that simulate in well under a second: DeltaU/theta in [0.5, 2]."""
    if draw(st.booleans()):
        pot = Cubic(a=draw(st.floats(0.3, 2.0)), b=draw(st.floats(0.3, 2.0)))
    else:
        pot = Washboard(tilt=draw(st.floats(0.5, 0.95)))
    theta = pot.delta_U / draw(st.floats(0.5, 2.0))
    # rate = current^2 / (ratio theta) pulses per unit time: ratio >= 0.1 and current <= 1 keep
    # it below ~150 (the exact scheme's cost grows with the pulses per step).
    ratio = draw(st.sampled_from([0.0, 1.0]) | st.floats(0.1, 1.0))
    current = draw(st.floats(0.05, 1.0))
    x_exit = pot.x_max + draw(st.floats(0.01, 2.0)) * (pot.x_max - pot.x_min)
    return Problem.from_groups(theta, ratio, current if ratio > 0 else None,
                               potential=pot, alpha=draw(st.floats(0.2, 2.0)),
                               sign=draw(st.sampled_from([1, -1])), dt=draw(st.floats(0.005, 0.1)),
                               x_exit=x_exit, scheme=draw(st.sampled_from(["count", "exact"])),
                               precision=draw(st.sampled_from(["float32", "float64"])))


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(problem=cheap_problems(), events=st.integers(1, 40), particles=st.integers(1, 48),
       max_steps=st.integers(1, 400_000), seed=st.integers(0, 2**32 - 1))
def test_cheap_problems_simulate_to_finite_results(monkeypatch_env, problem, events, particles,
                                                   max_steps, seed):
    from escape.simulate import simulate

    res = simulate(problem, events=events, particles=particles, max_steps=max_steps, device="cpu",
                   seed=seed, progress=False, chunks=1)
    assert res.status in ("complete", "budget")
    _finite_summary(res)
    if res.status == "complete":
        assert res.events >= events and math.isfinite(res.mean_time) and res.mean_time > 0
        assert math.isfinite(res.stderr)
    else:
        assert res.particle_steps >= max_steps
        assert res.mean_time > 0  # finite, or inf when nothing escaped: never NaN
        assert math.isfinite(res.mean_time) or res.events == 0


@pytest.fixture(scope="module")
def monkeypatch_env():
    old = os.environ.get("WARP_CACHE_PATH")
    os.environ["WARP_CACHE_PATH"] = old or "/tmp/warpcache-exec"
    yield
    if old is None:
        os.environ.pop("WARP_CACHE_PATH", None)


# ------------------------------------------------------------------------------ sweep specs
def base_spec() -> dict:
    return {
        "format": 1,
        "sweep": {"name": "prop", "seed": 3},
        "defaults": {"ratio": 0.3, "current": 0.015, "events": 10},
        "groups": {"g": {"scan": "fig2", "theta_ref": 0.0012}},
        "points": [{"id": "a", "group": "g", "sign": "+", "theta": 0.0017},
                   {"id": "b", "group": "g", "sign": "-", "theta": 0.0012, "particles": 8,
                    "max_steps": 1000}],
    }


POINT_FIELDS = ["theta", "ratio", "current", "events", "particles", "max_steps", "alpha", "dt", "x_exit",
                "sign", "scheme", "precision", "potential", "group", "fit", "id"]
RAW_FIELDS = ["D", "lam", "rate"]
potentials = st.one_of(
    junk,
    st.fixed_dictionaries({"name": st.sampled_from(["cubic", "washboard", "quartic", ""])},
                          optional={"a": junk, "b": junk, "tilt": junk, "c": junk}),
)


@settings(max_examples=400, deadline=None)
@given(where=st.sampled_from(["point", "defaults"]), field=st.sampled_from(POINT_FIELDS),
       value=junk, pot=potentials)
@example(where="point", field="alpha", value=5e-324, pot=None)  # found: D overflowed, named 'D'
def test_spec_accepts_or_names_the_field(where, field, value, pot):
    d = base_spec()
    if field == "potential":
        value = pot
    if where == "defaults" and field == "id":
        field = "events"
    target = d["points"][1] if where == "point" else d["defaults"]
    target[field] = value
    try:
        sw = spec_from_dict(d)
    except ValueError as exc:
        msg = str(exc)
        # A point of group 'g' whose changed noise or damping breaks the group's constraint
        # is refused by the group check, which names both points and the broken group.
        constraint = "not a constrained theta scan" in msg and "'b'" in msg and field in (
            "theta", "ratio", "current", "alpha", "group")
        assert f"'{field}'" in msg or names(field, msg) or constraint, msg
        assert "\n" not in msg
        return
    p = sw.point(value if field == "id" else "b").problem
    assert math.isfinite(p.theta) and p.theta > 0 and math.isfinite(p.x_exit)
    for pt in sw.points:
        assert pt.events >= 1 and 0 <= pt.seed < 2**32
        assert pt.particles is None or pt.particles >= 1
    # The point the value reaches holds it (point 'a' sets its id, group, sign and theta itself,
    # so a default of those does not reach it).
    pt = sw.point(value if field == "id" else ("b" if where == "point" else "a"))
    if where == "point" or field not in ("id", "group", "sign", "theta"):
        if field == "potential":  # a table, a bare name, or none (the paper's cubic)
            if value is None or isinstance(value, str):
                value = {"name": "cubic" if value is None else value}
            assert isinstance(value, dict) and pt.problem.potential.name == value["name"], value
            for k, v in value.items():
                if k != "name":
                    _assert_holds(pt.problem.potential, k, v)
        elif field in ("events", "particles", "max_steps", "group", "fit", "id"):
            _assert_holds(pt, field, value)
        else:
            _assert_holds(pt.problem, field, value)


@settings(max_examples=200, deadline=None)
@given(field=st.sampled_from(RAW_FIELDS), value=junk)
def test_spec_raw_noise_accepts_or_names_the_field(field, value):
    d = base_spec()
    d["points"][1] = {"id": "b", "sign": "-", "D": 0.002, "lam": 0.01, "rate": 0.1, field: value}
    try:
        sw = spec_from_dict(d)
    except ValueError as exc:
        msg = str(exc)
        assert f"'{field}'" in msg or names(field, msg) or names("theta", msg), msg
        return
    assert math.isfinite(sw.point("b").problem.theta)
    _assert_holds(sw.point("b").problem, field, value)


@settings(max_examples=100, deadline=None)
@given(field=st.sampled_from(["name", "seed", "description", "format"]), value=junk)
def test_spec_top_level_accepts_or_names_the_field(field, value):
    d = base_spec()
    if field == "format":
        d["format"] = value
    else:
        d["sweep"][field] = value
    try:
        sw = spec_from_dict(d)
    except ValueError as exc:
        assert f"'{field}'" in str(exc) or names(field, str(exc)), str(exc)
        return
    if field == "format":  # the one format there is, as an integer
        assert type(value) is int and value == 1, value
    else:
        _assert_holds(sw, field, value)


GOOD_TEXT = """format = 1
[sweep]
name = "prop"
seed = 3
[defaults]
ratio = 0.3
current = 0.015
events = 10
[groups.g]
scan = "fig2"
[[points]]
id = "a"
group = "g"
sign = "+"
theta = 0.0017
"""


@settings(max_examples=100, deadline=None)
@given(line=st.integers(0, GOOD_TEXT.count("\n") - 1),
       junk_line=st.sampled_from(["x = = 1", "[[points", "theta = 0.0.1", "id = \"a", "= 3", "sign + \"-\"",
                                  "[sweep]", "a.b = {", "theta = nan nan"]))
def test_malformed_toml_names_the_line(line, junk_line):
    lines = GOOD_TEXT.splitlines()
    lines[line] = junk_line
    text = "\n".join(lines) + "\n"
    import tomllib

    try:
        tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        with pytest.raises(ValueError) as info:
            parse_spec(text, source="bad.toml")
        msg = str(info.value)
        assert msg.startswith("bad.toml: TOML syntax error") and "\n" not in msg
        m = re.search(r"at line (\d+)", msg)
        assert m, msg
        # The line replaced, or the next (an unterminated table header or inline table), or the
        # first header it duplicates.
        assert int(m.group(1)) in (line + 1, line + 2) or "twice" in msg, (msg, line + 1)
        return
    assume(False)  # the junk happened to be valid TOML here (e.g. a new key)


def test_malformed_toml_through_the_cli(tmp_path):
    lines = GOOD_TEXT.splitlines()
    lines[12] = 'sign = "+'  # line 13: unterminated string
    spec = tmp_path / "bad.toml"
    spec.write_text("\n".join(lines) + "\n")
    out = tmp_path / "a.h5"
    r = subprocess.run([*CLI, "sweep", str(spec), "--out", str(out)], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 2
    err = r.stderr.strip()
    assert err.count("\n") == 0 and str(spec) in err and "line 13" in err, err
    assert not out.exists()


# ------------------------------------------------------------------------------ extreme values
# Regression tests for defects these properties found (overflow to OverflowError, division by an
# underflowed zero, an infinite barrier accepted): extreme magnitudes must give a ValueError that
# names the field, or a problem with finite derived quantities.
@settings(max_examples=60, deadline=None, database=None, report_multiple_bugs=False)
@given(field=st.sampled_from(["lam", "rate", "D", "alpha", "theta", "current"]), value=extreme)
def test_known_defect_extreme_noise_values(field, value):
    try:
        if field in ("theta", "current"):
            kw = {"theta": 0.002, "ratio": 0.5, "current": 0.015, field: value}
            p = Problem.from_groups(kw["theta"], kw["ratio"], kw["current"])
        else:
            p = Problem(**dict(VALID, **{field: value}))
    except ValueError as exc:
        assert names(field, str(exc)), str(exc)  # from_groups names lam for an overflowed theta
        return
    # accepted: every derived quantity finite, and one step's kick within the state's range
    for q in (p.theta, p.ratio, p.current, p.lam, p.rate, p.D):
        assert math.isfinite(q), (field, value, p)
    assert step_kick(p.alpha, p.D, p.lam, p.rate, p.dt) <= MAX_KICK[p.precision], (field, value, p)


@settings(max_examples=30, deadline=None, database=None, report_multiple_bugs=False)
@given(field=st.sampled_from(["a", "b"]), value=extreme)
def test_known_defect_extreme_cubic_parameters(field, value):
    try:
        pot = Cubic(**{field: value})
    except ValueError as exc:
        assert names(field, str(exc)), str(exc)
        return
    assert math.isfinite(pot.delta_U) and math.isfinite(pot.x_max)
