"""Problem/potential: derived quantities against closed forms, validation messages, round trip."""

import math

import numpy as np
import pytest

from escape.potential import Cubic, Washboard, potential_from_dict
from escape.problem import Problem, parse_sign


def test_cubic_paper_values():
    c = Cubic()
    assert c.x_min == pytest.approx(-math.sqrt(0.0093101 / 0.4965), rel=1e-15)
    # Paper, Eq. (barier): DeltaU = 0.0017 for the chosen a, b.
    assert c.delta_U == pytest.approx(0.0017, rel=1e-3)
    assert c.delta_U == pytest.approx(float(c.U(c.x_max) - c.U(c.x_min)), rel=1e-12)
    assert float(c.dU(c.x_min)) == pytest.approx(0.0, abs=1e-15)
    assert float(c.d2U(c.x_min)) > 0 > float(c.d2U(c.x_max))


def test_washboard_extrema_and_barrier():
    w = Washboard(0.99065)
    for x in (w.x_min, w.x_max):
        assert float(w.dU(x)) == pytest.approx(0.0, abs=1e-14)
    assert w.delta_U == pytest.approx(float(w.U(w.x_max) - w.U(w.x_min)), rel=1e-10)
    # The paper's washboard approximates the cubic well: barriers within 0.5 %.
    assert w.delta_U == pytest.approx(Cubic().delta_U, rel=5e-3)


def test_derivatives_match_finite_differences():
    x = np.linspace(-0.3, 0.5, 9)
    h = 1e-6
    for pot in (Cubic(), Washboard(), Cubic(1.0, 2.0)):
        np.testing.assert_allclose(pot.dU(x), (pot.U(x + h) - pot.U(x - h)) / (2 * h), atol=1e-8)
        np.testing.assert_allclose(pot.d2U(x), (pot.dU(x + h) - pot.dU(x - h)) / (2 * h),
                                   atol=1e-8)
        np.testing.assert_allclose(pot.d3U(x), (pot.d2U(x + h) - pot.d2U(x - h)) / (2 * h),
                                   atol=1e-8)


def test_pure_poisson_and_gaussian_problems():
    # The groups' round trip of every law, Poisson included, is tests/laws/test_laws.py's
    # test_groups_round_trip_every_law; the closed forms of the map, test_problem_noise.py's.
    # Here the two limits of the Problem's constructors: no Gaussian part, no shot noise.
    q = Problem.pure_poisson(0.0004, 0.01)
    assert q.D == 0 and q.ratio == pytest.approx(1.0) and q.lam == pytest.approx(0.04)
    g = Problem.from_groups(0.001, 0.0)
    assert g.lam == 0 and g.rate == 0 and g.alpha * g.D == pytest.approx(0.001)
    assert g.current == 0.0 and g.cumulant(3) == 0.0


def test_round_trip_dict():
    p = Problem(potential=Washboard(0.98), D=1e-3, lam=0.01, rate=2.0, sign=-1, dt=0.005,
                scheme="exact", precision="float64")
    assert Problem.from_dict(p.to_dict()) == p
    assert potential_from_dict(Cubic(1, 2).to_dict()) == Cubic(1, 2)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(alpha=0.0, D=1.0), "alpha"),
        (dict(alpha=float("inf"), D=1.0), "alpha"),
        (dict(D=-1.0), "D"),
        (dict(D=float("nan")), "D"),
        (dict(D=1.0, lam=-0.1, rate=1.0), "lam"),
        (dict(lam=0.0, rate=1.0), "lam"),
        (dict(D=1.0, rate=-2.0), "rate"),
        (dict(D=0.0), "theta"),
        (dict(D=1.0, dt=0.0), "dt"),
        (dict(D=1.0, dt=2.0), "dt"),
        (dict(D=1.0, x_exit=0.0), "x_exit"),
        (dict(D=1.0, scheme="euler"), "scheme"),
        (dict(D=1.0, precision="float16"), "precision"),
        (dict(D=1.0, sign=0), "sign"),
    ],
)
def test_bad_input_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        Problem(**kwargs)


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: Washboard(1.0), "tilt"),
        (lambda: Washboard(-0.2), "tilt"),
        (lambda: Cubic(a=-1.0), "a"),
        (lambda: Cubic(b=0.0), "b"),
        (lambda: Problem.from_groups(0.001, 1.5, 0.01), "ratio"),
        (lambda: Problem.from_groups(0.001, -0.1, 0.01), "ratio"),
        (lambda: Problem.from_groups(-0.001, 0.5, 0.01), "theta"),
        (lambda: Problem.from_groups(0.001, 0.5, 0.0), "current"),
        (lambda: Problem.from_groups(0.001, 0.5, None), "current"),
    ],
)
def test_bad_constructor_input(make, field):
    with pytest.raises(ValueError, match=field):
        make()


def test_parse_sign():
    assert [parse_sign(s) for s in ("+", "-", "+1", "-1", 1, -1)] == [1, -1, 1, -1, 1, -1]
    with pytest.raises(ValueError, match="sign"):
        parse_sign("0")


def test_pulse_rate_per_step_is_bounded():
    """A tiny shot share at fixed current means a huge pulse rate (Lambda = I^2/(r theta)): the
    'exact' scheme would take one sub-step per pulse and never finish, so it is refused."""
    with pytest.raises(ValueError, match="rate"):
        Problem.from_groups(0.001, 1e-12, 0.015, scheme="exact")
    with pytest.raises(ValueError, match="rate"):
        Problem(lam=1e-6, rate=1e9, dt=0.05)  # 5e7 pulses per step, beyond the count limit
    p = Problem.from_groups(0.001, 1e-3, 0.015, scheme="count")  # Lambda dt = 11: accepted
    assert p.rate * p.dt == pytest.approx(0.015**2 / 1e-6 * 0.05)
