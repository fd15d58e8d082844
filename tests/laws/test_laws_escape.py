"""Escape times of every shot-noise law at a small barrier against the WKB ordering of T+ and T-.

At ``DeltaU/theta = 3`` and pure shot noise (ratio 1, the groups of the paper's Fig. 3 at
``r = 1``), the all-cumulant actions order ``S+`` and ``S-`` differently per law: below for
Poisson, bipoisson, exponential and binomial at ``tau < 1/2`` (``kappa_3 > 0``), above for
binomial at ``tau > 1/2`` (``kappa_3 < 0``). The simulated mean escape times must be ordered
as ``exp(S/theta)`` orders them, resolved by more than 3 standard errors (the prefactors
``Z+-`` are not predicted here, so only the ordering is asserted; the exponent differences
``(S+ - S-)/theta`` are 0.25-0.9, so a prefactor ratio would have to exceed e^0.25 = 1.3 to flip it).
"""

import math

import pytest

from escape import wkb
from escape.problem import Problem
from escape.simulate import simulate

CASES = [
    ("poisson", {}),
    ("bipoisson", {"back_ratio": 0.2}),
    ("exponential", {}),
    ("binomial", {"transmission": 0.3}),
    ("binomial", {"transmission": 0.7}),
]
#: The Poisson case (2.6 s) runs by default; the other laws' (6-7 s each) under -m slow.
PARAMS = [pytest.param(law, shape, id=f"{law}{list(shape.values())}",
                       marks=() if law == "poisson" else pytest.mark.slow) for law, shape in CASES]


@pytest.mark.parametrize("law, shape", PARAMS)
def test_escape_times_follow_the_wkb_ordering(law, shape, device):
    dU = Problem.from_groups(0.001, 0.5, 0.05, sign=1).delta_U  # noqa: N806 - the cubic's barrier
    theta = dU / 3.0
    S, T, err = {}, {}, {}  # noqa: N806
    for s in (1, -1):
        p = Problem.from_groups(theta, 1.0, 0.05, sign=s, law=law, **shape)
        S[s] = wkb.action(wkb.WKBParams.from_problem(p)).S
        # min_time = 0: the start-up bias (a few 0.1 %) is far below the 3-sigma resolution asked
        r = simulate(p, events=3000, particles=512, device=device, seed=11, progress=False, min_time=0)
        T[s], err[s] = r.mean_time, r.stderr / r.mean_time
    exponent = (S[1] - S[-1]) / theta
    z = (math.log(T[1]) - math.log(T[-1])) / math.hypot(err[1], err[-1])
    assert abs(exponent) > 0.2  # the case separates the signs in theory
    assert math.copysign(1.0, z) == math.copysign(1.0, exponent), (T, S)
    assert abs(z) > 3.0, (T, err)
