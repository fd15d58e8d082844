"""Device code of the Poisson law: pulses ``+lam`` at rate ``Lambda`` (host side:
``escape/laws/poisson.py``, ``poisson_thresholds``), and its step, ``advance``, the one definition
of a Poisson step for every kernel (the escape kernels of ``escape_kernel.make_escape_kernel``,
the CPU lanes kernel's scalar fallback, the moments kernel).

'count': the step's pulses by the integer thresholds of its uniform word (``rng.pulse_count``,
here fused with the jump: ``pulse_jump``), from the wide table at ``ptrs = 2`` (``advance_table``,
``kernels/poisson_table.py``) or from the rejection sampler at ``ptrs = 1``; 'exact':
``integrator.exact_step`` (pulse times at ``Lambda``).
"""

from typing import Any

import warp as wp

from ..integrator import exact_step, heun_at
from ..params import SCHEME_COUNT
from ..poisson_table import poisson_table_count
from ..rng import poisson_inversion, poisson_ptrs, word_select, word_uniform


@wp.func
def pulse_jump(uw: wp.uint32, prm: Any):
    """Shot-noise part of a 'count' step's velocity increment, ``kick n - drift``, for the count
    ``n = pulse_count(uw, prm)``.

    ``jump_j = s lam j - s I dt`` (``j = 1, 2, 3``, rounded once from float64 on the host) are
    selected by the same threshold comparisons as ``pulse_count`` (``rng.word_select``: three
    selects, no conversion or multiply); ``n >= 4`` computes ``kick n - drift``.
    """
    kick = prm.kick
    c = word_select(uw, prm.thr0, prm.thr1, prm.thr2, -prm.drift, prm.jump1, prm.jump2, prm.jump3)
    if uw > prm.thr3:
        c = kick * type(kick)(poisson_inversion(word_uniform(uw), prm.mu, prm.emu)) - prm.drift
    return c


@wp.func
def advance(scheme: int, kind: int, ptrs: int, prm: Any, x: Any, y: Any, tau: wp.float64, z: Any,
            uw: wp.uint32, key: wp.vec3ui, k: wp.int64):
    """Step ``k`` of either scheme from ``(x, y, tau)``; returns the new ``(x, y, tau)``.

    The one definition of a step, for every kernel: the escape kernels pass ``scheme``,
    ``kind`` and ``ptrs`` as compile-time constants (the compiler drops the other branches),
    the moments kernel the run-time copies in ``prm``. ``z``: the step's standard normal,
    ``uw``: its uniform word (count scheme). ``ptrs = 1``: the count scheme's Poisson mean per
    step is ``>= POISSON_PTRS_MIN`` and counts come from the rejection sampler.
    """
    if scheme == SCHEME_COUNT:
        kick = prm.kick
        c = -prm.drift
        if ptrs == 1:
            c = kick * type(kick)(poisson_ptrs(prm.mu, key, k)) - prm.drift
        else:
            c = pulse_jump(uw, prm)
        xn, yn = heun_at(kind, prm, k, 0.0, x, y, prm.dt, prm.g * z + c)
        return xn, yn, tau
    xe, ye, te = exact_step(kind, prm, x, y, z, tau, key, k)
    return xe, ye, te


@wp.func
def advance_table(kind: int, prm: Any, x: Any, y: Any, tau: wp.float64, z: Any, uw: wp.uint32, k: wp.int64):
    """A 'count' step of the Poisson law in the wide-table regime (``ptrs = params.POISSON_TABLE``;
    ``prm``: a ``params.POISSON_TABLE_PARAMS`` struct): ``advance``'s step with the count of
    ``poisson_table.poisson_table_count`` on the step's uniform word ``uw``."""
    kick = prm.kick
    c = kick * type(kick)(poisson_table_count(uw, prm)) - prm.drift
    xn, yn = heun_at(kind, prm, k, 0.0, x, y, prm.dt, prm.g * z + c)
    return xn, yn, tau
