"""The step of a shot-noise law beyond Poisson: the dispatch on the law (a compile-time constant
of the escape kernels, the run-time ``prm.law`` of the moments kernel) to the law's module.

A law's module provides its 'count' jump (``<law>_jump``: the shot-noise part of a step's velocity
increment, from the step's uniform word) and its 'exact' pulse (the kick from the mark word, or
whether an attempt fires); the rest of the exact scheme (the sub-steps between pulses) is here.
"""

from typing import Any

import warp as wp

from ..integrator import heun_at
from ..params import LAW_BINOMIAL, LAW_BIPOISSON, LAW_EXPONENTIAL, SCHEME_COUNT
from ..rng import TAG_PULSE, exponential, normal_pair, random_bits
from .binomial import binomial_fires, binomial_jump
from .bipoisson import bipoisson_jump, bipoisson_kick
from .exponential import exponential_jump, exponential_kick


@wp.func
def sub_step(kind: int, prm: Any, x: Any, y: Any, h: wp.float64, z: Any, k: wp.int64, t0: wp.float64):
    """A Heun sub-step of length ``h`` (float64), ``t0`` into step ``k``, with the normal ``z``."""
    dn = type(x)(wp.sqrt(prm.alpha_D * h)) * z - type(x)(prm.sdrift * h)
    return heun_at(kind, prm, k, t0, x, y, type(x)(h), dn)


@wp.func
def exact_step_law(law: int, kind: int, prm: Any, x: Any, y: Any, z: Any, tau: wp.float64, key: wp.vec3ui,
                   k: wp.int64):
    """One step ``dt`` of the 'exact' scheme of ``law``; returns ``(x, y, tau)``.

    Bipoisson and exponential: pulse times at the total rate ``prm.rate`` as the Poisson law's
    ``exact_step``, the j-th pulse of step ``k`` taking its kick from the fourth word of ``(k,
    TAG_PULSE, j)`` (its sign, or its exponential amplitude), its waiting time and the next
    sub-step's normal from the first three. Binomial: ``tau`` is the time to the clock's next
    attempt; attempt ``j`` of step ``k`` fires when the fourth word of ``(k, TAG_PULSE, j)``
    exceeds ``thr_mark``, and only firing attempts split the step.
    """
    dt64 = wp.float64(prm.dt)
    if tau >= dt64:
        # no pulse, no attempt in this step (the common case): one plain Heun step
        xn, yn = heun_at(kind, prm, k, 0.0, x, y, prm.dt, prm.g * z - type(x)(prm.sdrift * dt64))
        return xn, yn, tau - dt64
    xc = x
    yc = y
    zc = z
    tc = tau
    t0 = wp.float64(0.0)  # start of the current sub-step, from the step's start
    j = wp.uint32(0)
    while tc < dt64:
        r = random_bits(key, k, TAG_PULSE, j)
        j = j + wp.uint32(1)
        fire = wp.int32(1)
        kk = prm.kick
        if law == LAW_BINOMIAL:
            fire = binomial_fires(r[3], prm)
        elif law == LAW_BIPOISSON:
            kk = bipoisson_kick(r[3], prm)
        elif law == LAW_EXPONENTIAL:
            kk = exponential_kick(r[3], prm)
        if fire == 1:
            xc, yc = sub_step(kind, prm, xc, yc, tc - t0, zc, k, t0)
            yc = yc + kk
            t0 = tc
            z1, z2 = normal_pair(r[1], r[2], x)
            zc = z1
        if law == LAW_BINOMIAL:
            tc = tc + prm.period
        else:
            tc = tc + exponential(r[0], prm.rate)
    xc, yc = sub_step(kind, prm, xc, yc, dt64 - t0, zc, k, t0)
    return xc, yc, tc - dt64


@wp.func
def advance_law(law: int, scheme: int, kind: int, ptrs: int, prm: Any, x: Any, y: Any, tau: wp.float64,
                z: Any, uw: wp.uint32, up: wp.uint32, key: wp.vec3ui, k: wp.int64):
    """Step ``k`` of ``law`` (not Poisson: ``escape_kernel.advance``) in either scheme from ``(x,
    y, tau)``; returns the new ``(x, y, tau)``. Arguments as ``escape_kernel.advance``, and ``up``
    the count word of the other step of the pair (``exponential_jump``)."""
    if scheme == SCHEME_COUNT:
        c = -prm.drift
        tn = tau
        if law == LAW_BIPOISSON:
            c = bipoisson_jump(uw, prm, key, k, ptrs)
        elif law == LAW_EXPONENTIAL:
            c = exponential_jump(uw, up, prm, key, k, ptrs)
        else:
            c, tn = binomial_jump(uw, prm, tau, ptrs)
        xn, yn = heun_at(kind, prm, k, 0.0, x, y, prm.dt, prm.g * z + c)
        return xn, yn, tn
    xe, ye, te = exact_step_law(law, kind, prm, x, y, z, tau, key, k)
    return xe, ye, te
