"""The stochastic Heun step for ``x'' + alpha x' + U'(x) = sqrt(alpha D) xi + s (zeta - I)``.

State ``(x, y = x')``, drift ``f(x, y) = -alpha y - U'(x)``. The noise is additive, so the
stochastic Heun scheme (trapezoidal predictor-corrector) is weak order 2 in the drift for
Gaussian noise; the noise increment ``dn`` of the step enters both the predictor and the
corrector::

    f0 = f(x, y)
    xp = x + y h,            yp = y + f0 h + dn                      (predictor, Euler)
    x' = x + (y + yp) h/2,   y' = y + (f0 + f(xp, yp)) h/2 + dn      (corrector)

Shot noise, two schemes (both signs ``s``):

- ``count`` (the paper's): ``n ~ Poisson(Lambda dt)`` pulses per step give the velocity
  increment ``dn = sqrt(alpha D dt) z + s (lam n - I dt)``. The pulses act as if at the start
  of the step: a weak error O(dt).
- ``exact``: pulse times are exponential waiting times; the step is split at each pulse
  inside it, the Heun sub-step of length ``h`` carries ``sqrt(alpha D h) z_j - s I h`` and the
  pulse adds ``s lam`` to ``y`` at its own time. The time to the next pulse is kept in a
  float64 register (``tau``) across steps, launches and renewals (the pulse train is
  memoryless and independent of the particle).

A bias ramp (``potentials.KIND_WASHBOARD_RAMP``, the switching mode): the tilt is a function of
time, ``p0 + p1 t`` with ``t = k dt + t0`` at the time ``t0`` into step ``k`` (``tilt_at``, from
the integer step index, so the same whatever the launch shape). Each Heun (sub-)step evaluates
the force at the tilt of its start in the predictor's ``f0`` and at the tilt of its end in the
corrector's ``f1`` (``heun``): the trapezoidal rule of the time-dependent drift. The other kinds
compile to the same code as without it (the branches are compile-time constants).

All functions are generic in the float type of the state (float32 or float64); rates, means
and waiting times are float64.
"""

from typing import Any

import warp as wp

from .potentials import KIND_WASHBOARD_RAMP, potential_dU
from .rng import TAG_PULSE, exponential, normal_pair, random_bits


@wp.func
def heun(kind: int, p0: Any, p1: Any, alpha: Any, x: Any, y: Any, h: Any, dn: Any):
    """One additive-noise Heun step of length ``h`` with velocity noise increment ``dn``.

    The corrector is written ``y' = yp + (f1 - f0) h/2``, which is ``y + (f0 + f1) h/2 + dn``
    (the predictor ``yp`` already holds ``y + f0 h + dn``) with two operations fewer.
    ``KIND_WASHBOARD_RAMP``: ``p0`` is the tilt at the step's start and ``p1`` its rate, so
    ``f1`` takes the tilt ``p0 + p1 h`` of the step's end.
    """
    f0 = -alpha * y - potential_dU(kind, p0, p1, x)
    xp = x + y * h
    yp = y + f0 * h + dn
    p0e = p0
    if kind == KIND_WASHBOARD_RAMP:
        p0e = p0 + p1 * h
    f1 = -alpha * yp - potential_dU(kind, p0e, p1, xp)
    hh = type(x)(0.5) * h
    return x + (y + yp) * hh, yp + (f1 - f0) * hh


@wp.func
def tilt_at(kind: int, prm: Any, k: wp.int64, t0: Any):
    """``p0`` of a step: ``prm.p0``, or for ``KIND_WASHBOARD_RAMP`` the tilt ``p0 + p1 (k dt +
    t0)`` at the time ``t0`` into step ``k``, in float64 from the fields' values and rounded once
    to the state type (``escape.switching.kernel_tilt`` is its host twin)."""
    if kind == KIND_WASHBOARD_RAMP:
        t = wp.float64(k) * wp.float64(prm.dt) + wp.float64(t0)
        return type(prm.p0)(wp.float64(prm.p0) + wp.float64(prm.p1) * t)
    return prm.p0


@wp.func
def heun_at(kind: int, prm: Any, k: wp.int64, t0: Any, x: Any, y: Any, h: Any, dn: Any):
    """``heun`` with the potential and damping of ``prm`` for the (sub-)step of length ``h`` that
    starts ``t0`` into step ``k`` (the tilt ``tilt_at``)."""
    return heun(kind, tilt_at(kind, prm, k, t0), prm.p1, prm.alpha, x, y, h, dn)


@wp.func
def exact_step(kind: int, prm: Any, x: Any, y: Any, z: Any, tau: wp.float64, key: wp.vec3ui, k: wp.int64):
    """One step ``dt`` of the 'exact' scheme; returns ``(x, y, tau)``.

    ``prm``: the step parameters (``params.STEP_PARAMS``): ``p0, p1, alpha, dt``, ``g = sqrt(alpha
    D dt)``, ``alpha_D = alpha D``, ``kick = s lam``, ``sdrift = s I`` (float64) and ``rate =
    Lambda``. ``z``: the step's standard normal; ``tau``: time to the next pulse. The j-th pulse
    inside step ``k`` draws its new waiting time and the normal of the following sub-step from
    counter ``(k, TAG_PULSE, j)``.
    """
    dt = prm.dt
    sdrift = prm.sdrift
    dt64 = wp.float64(dt)
    if tau >= dt64:
        # no pulse in this step (the common case): one plain Heun step
        xn, yn = heun_at(kind, prm, k, 0.0, x, y, dt, prm.g * z - type(x)(sdrift * dt64))
        return xn, yn, tau - dt64
    rem = dt64
    zc = z
    xc = x
    yc = y
    tc = tau
    j = wp.uint32(0)
    while tc < rem:
        h = type(x)(tc)
        dn = type(x)(wp.sqrt(prm.alpha_D * tc)) * zc - type(x)(sdrift * tc)
        xc, yc = heun_at(kind, prm, k, dt64 - rem, xc, yc, h, dn)
        yc = yc + prm.kick
        rem = rem - tc
        r = random_bits(key, k, TAG_PULSE, j)
        tc = exponential(r[0], prm.rate)
        z1, z2 = normal_pair(r[1], r[2], x)
        zc = z1
        j = j + wp.uint32(1)
    h = type(x)(rem)
    dn = type(x)(wp.sqrt(prm.alpha_D * rem)) * zc - type(x)(sdrift * rem)
    xc, yc = heun_at(kind, prm, k, dt64 - rem, xc, yc, h, dn)
    return xc, yc, tc - rem
