"""Fixed WKB actions along the Fig. 3 scan (lam/theta = 20, I = r/20), recorded before escape.wkb
became a package and the noise map moved to escape.noise: a refactor must leave them alone.

The tolerance 1e-12 is far below the solvers' own accuracy (solve_bvp tolerance 1e-8) and above
the last-bit differences a change of floating-point evaluation order may cause."""

import pytest

from escape import wkb
from escape.problem import Problem

# (ratio, sign, cumulants) -> S, from escape.wkb.action on main at 5a95eff
FIG3 = {
    (0.3, 1, "all"): 0.0016504703374404389,
    (0.3, -1, "all"): 0.0017478436493193984,
    (0.6, 1, "3"): 0.0016127239474383432,
    (0.6, -1, "3"): 0.0018120791727035414,
    (1.0, 1, "all"): 0.0015557345616220833,
    (1.0, -1, "all"): 0.0018876846197107928,
}


@pytest.mark.parametrize("key", sorted(FIG3))
def test_fig3_actions_unchanged(key):
    r, s, cum = key
    res = wkb.action(wkb.WKBParams.from_groups(0.00042, r, r / 20.0, sign=s), cumulants=cum)
    assert res.exists and res.method == "bvp"
    assert res.S == pytest.approx(FIG3[key], rel=1e-12)


@pytest.mark.slow  # 23 s: the Fig. 2 actions
def test_fig2_from_a_problem_unchanged():
    """The Fig. 2 point through Problem.wkb_groups (raw D, lam, rate -> WKB groups, equal to the
    direct map to the last bits) and by shooting."""
    p = wkb.WKBParams.from_problem(Problem.from_groups(0.00042, 0.3, 0.015, sign=-1))
    assert wkb.action(p).S == pytest.approx(0.0017478436493193984, rel=1e-12)
    assert wkb.action(p, method="shoot").S == pytest.approx(0.0017478436479364378, rel=1e-12)
