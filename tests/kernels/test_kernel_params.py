"""The kernels' struct parameters (kernels/params.py) and their one host builder (``step_params``).

The fields must hold the model's constants computed once in float64 and rounded once to the
field's type; the two structs (float32, float64 state) must have the same fields; the escape
kernel of a case must be one module with both float types registered (its kernel-cache entry
must not depend on which type was asked for first). Exact comparisons throughout: the builder
does no arithmetic beyond the formulas written here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import warp as wp
from escape.kernels import escape_kernel as ek
from escape.kernels.cpu_lanes import LANES_POLY
from escape.kernels.params import SCHEME_COUNT, SCHEME_EXACT, STEP_PARAMS, step_params_fields
from escape.kernels.potentials import KIND_CUBIC, KIND_WASHBOARD

from escape.potential import Washboard
from escape.problem import Problem
from escape.simulate import event_buffer, poisson_thresholds, step_params

wp.config.quiet = True


@pytest.mark.parametrize("precision", ["float32", "float64"])
@pytest.mark.parametrize("scheme", ["count", "exact"])
def test_step_params_hold_the_formulas(precision, scheme):
    p = Problem.from_groups(0.0017 / 4, 0.3, 0.015, sign=-1, scheme=scheme, precision=precision)
    prm = step_params(p)
    r = (lambda v: float(np.float32(v))) if precision == "float32" else float  # one rounding
    c = p.lam * p.rate
    assert (prm.scheme, prm.kind, prm.ptrs) == ({"count": SCHEME_COUNT, "exact": SCHEME_EXACT}[scheme],
                                                KIND_CUBIC, 0)
    ctype = prm._ctype  # what the kernel receives
    want = {
        "p0": p.potential.params[0], "p1": p.potential.params[1], "alpha": p.alpha, "dt": p.dt,
        "g": math.sqrt(p.alpha * p.D * p.dt), "kick": -p.lam, "drift": -c * p.dt,
        "jump1": -(p.lam - c * p.dt), "jump2": -(2 * p.lam - c * p.dt), "jump3": -(3 * p.lam - c * p.dt),
        "x_exit": p.x_exit, "x_min": p.potential.x_min,
    }
    for name, v in want.items():
        assert getattr(ctype, name) == r(v), name
    mu = p.rate * p.dt
    assert (ctype.mu, ctype.emu, ctype.rate) == (mu, math.exp(-mu), p.rate)
    assert ctype.alpha_D == p.alpha * p.D  # Gaussian intensity (was misnamed gsq)
    assert ctype.sdrift == -c
    assert (ctype.thr0, ctype.thr1, ctype.thr2, ctype.thr3) == poisson_thresholds(mu)


def test_both_structs_have_the_same_fields_and_the_state_type_where_it_belongs():
    f32, f64 = (step_params_fields(T) for T in (wp.float32, wp.float64))
    assert list(f32) == list(f64)
    state_typed = [k for k in f32 if f32[k] is wp.float32]
    assert state_typed == [k for k in f64 if f64[k] is wp.float64 and f32[k] is not wp.float64]
    assert set(state_typed) == {"p0", "p1", "alpha", "dt", "g", "kick", "drift", "jump1", "jump2", "jump3",
                                "x_exit", "x_min", "jm1", "jm2", "jm3", "ek", "ec1", "ec2", "ew0", "eh0",
                                "ew2h"}
    # the laws' fields come after the Poisson law's (whose layout the CUDA build depends on)
    assert list(f32)[: list(f32).index("ptrs") + 1][-3:] == ["scheme", "kind", "ptrs"]
    assert list(f32).index("law") == list(f32).index("ptrs") + 1
    assert STEP_PARAMS[wp.float32].native_name != STEP_PARAMS[wp.float64].native_name


def test_washboard_and_a_large_mean_select_their_kernel_case():
    p = Problem.from_groups(0.0017 / 2.5, 0.3, 0.5, potential=Washboard())
    prm = step_params(p)
    assert prm.kind == KIND_WASHBOARD and prm.ptrs == 2  # mean per step 61 (>= 10): the wide table
    assert (prm.thr0, prm.thr1, prm.thr2, prm.thr3) == (2**32 - 1,) * 4  # unused there: never exceeded


def test_event_buffer_shares_its_counter_when_grown():
    ev = event_buffer(8, "cpu")
    assert ev.capacity == 8 and ev.pid.shape == (8,) and ev.steps.shape == (8,)
    assert int(ev.count.numpy()[0]) == 0
    grown = event_buffer(32, "cpu", count=ev.count)
    assert grown.count is ev.count and grown.capacity == 32


def test_escape_kernel_module_holds_both_float_types_whichever_is_asked_first():
    k64 = ek.escape_kernel(wp.float64, SCHEME_EXACT, KIND_WASHBOARD, 0)
    k32 = ek.escape_kernel(wp.float32, SCHEME_EXACT, KIND_WASHBOARD, 0)
    assert k32.module is k64.module and k32 is not k64
    assert len(k32.module.kernels) == 1
    (kern,) = k32.module.kernels.values()
    assert len(kern.overloads) == 2  # registered together, before the module is hashed or loaded
    # the 'exact' scheme ignores ptrs: one kernel
    assert ek.escape_kernel(wp.float32, SCHEME_EXACT, KIND_WASHBOARD, 1) is k32
    with pytest.raises(ValueError, match="no escape kernel"):
        ek.escape_kernel(wp.float32, 2, KIND_CUBIC)
    with pytest.raises(ValueError, match="lanes kernel covers"):
        ek.escape_kernel(wp.float32, SCHEME_COUNT, KIND_WASHBOARD, 0, LANES_POLY)


@pytest.mark.parametrize("law", ["poisson", "bipoisson"])
def test_poisson_kernels_take_the_short_struct(law):
    """The Poisson escape kernels take ``POISSON_STEP_PARAMS`` (the Poisson fields alone, the
    layout of the full struct's first fields; the CUDA code under the register cap depends on
    the struct's size), the other laws' kernels the full struct; ``kernel_params`` copies
    every field's value."""
    from escape.kernels.params import LAWS, POISSON_STEP_PARAMS, kernel_params

    full, short = (step_params_fields(wp.float32, laws=v) for v in (True, False))
    assert list(full)[: len(short)] == list(short) and len(full) > len(short)
    kw = {"back_ratio": 0.5} if law == "bipoisson" else {}
    prm = step_params(Problem.from_groups(0.0005, 0.6, 0.1, sign=1, law=law, **kw))
    kp = kernel_params(prm)
    if law == "poisson":
        assert isinstance(kp, POISSON_STEP_PARAMS[wp.float32].cls)
        assert all(getattr(kp, f) == getattr(prm, f) for f in short)
    else:
        assert kp is prm
    kern = ek.escape_kernel(wp.float32, prm.scheme, prm.kind, prm.ptrs, law=LAWS[law])
    structs = POISSON_STEP_PARAMS if law == "poisson" else STEP_PARAMS
    (arg,) = [a for a in kern.adj.args if a.label == "prm"]
    assert arg.type is structs[wp.float32]


def test_binomial_clock_regime_selects_single_attempt_steps():
    """The binomial count kernel's regime (``ptrs``): 0, at most one clock attempt per step, only
    where the period ``1/f`` exceeds the step by more than 1e-9 (so ``floor((dt - tau) f)`` is 0 in
    float64 too); the step parameters carry it."""
    from escape.simulate import clock_regime, make_step_params

    assert clock_regime(19.99, 0.05) == 0 and clock_regime(0.0, 0.05) == 0
    assert clock_regime(20.0, 0.05) == 1 and clock_regime(20.0 / (1 + 1e-10), 0.05) == 1
    assert clock_regime(20.0 / (1 + 1e-8), 0.05) == 0 and clock_regime(200.0, 0.05) == 1
    kw = dict(scheme="count", kind=KIND_CUBIC, p0=0.0093101, p1=0.4965, alpha=0.5, D=1e-4, lam=0.01,
              sign=1, dt=0.05, x_exit=0.4, x_min=-0.137, law="binomial", transmission=0.3)
    assert make_step_params("float32", rate=1.7, **kw).ptrs == 0
    assert make_step_params("float32", rate=35.0, **kw).ptrs == 1
