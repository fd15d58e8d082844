"""escape.noise: the one map between raw noise, the paper's groups and the WKB groups."""

import math
import re

import pytest

from escape.noise import Groups, Poisson, noise_from_options
from escape.problem import Problem


def test_groups_map_closed_forms():
    # theta = alpha D + lam^2 Lambda, ratio = lam^2 Lambda / theta, I = lam Lambda solved for the
    # raw fields (the round trip back to the groups is test_laws.py's, for every law)
    n = Poisson.from_groups(Groups(0.00042, 0.3, 0.015), alpha=0.5)
    assert n.D == pytest.approx(0.7 * 0.00042 / 0.5, rel=1e-15)
    assert n.lam == pytest.approx(0.3 * 0.00042 / 0.015, rel=1e-15)
    assert n.rate == pytest.approx(0.015**2 / (0.3 * 0.00042), rel=1e-15)
    assert n.kappa(1) == pytest.approx(0.015, rel=1e-15) and n.kappa(3) == n.rate * n.lam**3


def test_problem_uses_the_map_bit_for_bit():
    p = Problem.from_groups(0.00042, 0.6, 0.03, sign=-1, alpha=0.3)
    n = Poisson.from_groups(Groups(0.00042, 0.6, 0.03), alpha=0.3)
    assert (p.D, p.lam, p.rate) == (n.D, n.lam, n.rate) and p.noise == n
    assert p.wkb_groups == {"alpha": 0.3, **n.wkb_groups(0.3), "sign": -1}
    assert Problem.from_noise(n, alpha=0.3, sign=-1) == p


def test_wkb_groups_from_groups_and_from_raw_agree():
    for r, cur in ((0.3, 0.015), (1.0, 1 / 32), (0.0, None)):
        grp = Groups(0.00042, r, cur)
        a = Poisson.wkb_groups_from(grp)
        b = Poisson.from_groups(grp, alpha=0.5).wkb_groups(0.5)
        for k in a:  # exact in the groups, a few roundings from the raw parameters
            assert b[k] == pytest.approx(a[k], rel=1e-14, abs=1e-300), (r, k)
    assert Poisson.wkb_groups_from(Groups(1.0, 0.4, 0.02)) == {
        "gauss_share": 1.0 - 0.4, "lam_over_theta": 0.4 / 0.02, "current": 0.02}
    assert Poisson.current_from(0.3, 20.0) == 0.3 / 20.0 and Poisson.current_from(0.0, 20.0) is None


def test_gaussian_groups_ignore_the_current():
    assert Groups(0.001, 0.0, 0.5).current is None
    n = Poisson.from_groups(Groups(0.001, 0.0), alpha=0.5)
    assert (n.lam, n.rate) == (0.0, 0.0) and n.D == pytest.approx(0.002, rel=1e-15)


@pytest.mark.parametrize("groups, field", [
    ((0.002, 0.5, 5e-324), "lam"),    # lam = r theta / I overflows
    ((0.002, 0.5, 1e300), "rate"),    # rate = I^2 / (r theta) overflows
    ((0.002, 0.5, 1e-300), "rate"),   # ... underflows
    ((5e-324, 0.5, 0.015), "D"),      # D underflows
])
def test_overflow_names_the_raw_field_and_the_groups(groups, field):
    with pytest.raises(ValueError) as exc:
        Poisson.from_groups(Groups(*groups), alpha=0.5)
    msg = str(exc.value)
    assert msg.startswith(f"{field} = ") and "theta = " in msg and "ratio = " in msg, msg


def test_raw_validation_names_the_field():
    with pytest.raises(ValueError, match="^D must"):
        Poisson(D=-1.0)
    with pytest.raises(ValueError, match="^lam must be > 0 when rate > 0"):
        Poisson(rate=2.0)
    with pytest.raises(ValueError, match="^rate must"):
        Poisson(lam=1.0, rate=math.inf)


def test_options_raw_or_grouped():
    opts = {"theta": 0.00042, "ratio": 0.3, "current": 0.015, "D": None, "unrelated": 1}
    assert noise_from_options(opts, alpha=0.5) == Poisson.from_groups(Groups(0.00042, 0.3, 0.015), alpha=0.5)
    assert noise_from_options({"D": 0.7, "lam": None}, alpha=0.5) == Poisson(D=0.7)
    assert noise_from_options({"lam": 0.1, "rate": 3}, alpha=0.5) == Poisson(0.0, 0.1, 3.0)


def _flag(k):
    return "--" + k.replace("_", "-")


def _bare(text):
    """The message in a spec's spelling: ``--back-ratio`` -> ``back_ratio``."""
    return re.sub(r"--([A-Za-z][a-z-]*)", lambda m: m.group(1).replace("-", "_"), text)


_GRP = {"theta": 0.00042, "ratio": 0.3, "current": 0.015}


@pytest.mark.parametrize("opts, text", [
    ({"D": 0.7, "theta": 0.1, "ratio": 0.5},
     "give the noise either as --D/--lam/--rate or as --theta/--ratio/--current, not both "
     "(got ['--D', '--ratio', '--theta'])"),
    ({}, "no noise given: use --D/--lam/--rate or --theta/--ratio/--current"),
    ({"theta": 0.1, "current": 0.5}, "--theta and --ratio are both needed (and --current when ratio > 0)"),
    # the laws' options (escape.noise.check_law_options, law_class)
    ({**_GRP, "back_ratio": 0.5}, "--back-ratio belongs to --noise bipoisson (got --noise poisson)"),
    ({**_GRP, "transmission": 0.5, "noise": "bipoisson", "back_ratio": 0.1},
     "--transmission belongs to --noise binomial (got --noise bipoisson)"),
    ({**_GRP, "rate_back": 0.5, "noise": "exponential"},
     "--rate-back belongs to --noise bipoisson (got --noise exponential)"),
    ({**_GRP, "noise": "binomial"}, "--noise binomial needs --transmission in (0, 1)"),
    ({**_GRP, "noise": "bipoisson"},
     "--noise bipoisson needs --back-ratio in [0, 1) (or --rate-back with the raw form)"),
    ({**_GRP, "noise": "cauchy"},
     "--noise must be one of poisson, bipoisson, exponential, binomial, got 'cauchy'"),
    ({**_GRP, "noise": "binomial", "transmission": 1.0},
     "--transmission must be finite and in (0, 1), got 1.0"),
    ({**_GRP, "noise": "bipoisson", "back_ratio": 1.0}, "--back-ratio must be finite and in [0, 1), got 1.0"),
])
def test_options_messages_use_the_callers_spelling(opts, text):
    """Every message of ``noise_from_options`` (the groups and the laws' options) in the command
    line's spelling and, without a label, in a spec's bare field names."""
    with pytest.raises(ValueError) as exc:
        noise_from_options(opts, alpha=0.5, label=_flag)
    assert str(exc.value) == text
    with pytest.raises(ValueError) as exc:  # a spec's fields: the bare names
        noise_from_options(opts, alpha=0.5)
    assert str(exc.value) == _bare(text)


@pytest.mark.parametrize("options, check", [
    ({"theta": 0.0012, "ratio": 0.3, "current": 1e-100}, "noise too strong"),   # kick of lam = 3.6e96
    ({"theta": 0.001, "ratio": 1e-12, "current": 0.015}, "pulses per step"),   # rate*dt = 1e7
    ({"theta": 0.0012, "ratio": 0.3, "current": 1e-158}, "must be finite"),    # lam^2 overflows
])
def test_problem_checks_name_the_groups(options, check):
    """The Problem's own noise checks state the noise in both forms, so that a message names the
    field a user gave, raw or grouped (through noise_from_options as through from_groups)."""
    noise = noise_from_options(options, alpha=0.5)
    for make in (lambda: Problem.from_noise(noise, alpha=0.5),
                 lambda: Problem.from_groups(options["theta"], options["ratio"], options["current"])):
        with pytest.raises(ValueError) as exc:
            make()
        msg = str(exc.value)
        assert check in msg, msg
        assert all(f"{k} = " in msg for k in ("theta", "ratio", "current", "lam", "rate")), msg
