"""Device code of the binomial law: attempts on a regular clock of period ``1/f``, each a pulse
``+lam`` with probability ``tau`` (host side: ``escape/laws/binomial.py``).

The clock is the particle's: ``tau`` (the state's float64 register, as the exact scheme's waiting
time) holds the time to its next attempt, drawn uniform in ``[0, 1/f)`` at the start (the random
phase, ``escape_kernel.init_kernel``) and carried across steps, launches and renewals. 'count':
the ``n`` attempts falling in the step, ``Binomial(n, tau)`` pulses (``n = 1``: one integer
comparison of the uniform word; ``n >= 2``: inversion from the mode, whose probability the host
computed for the two counts a step can have). 'exact': the step is split at each attempt that
fires (``binomial_fires``).
"""

from typing import Any

import warp as wp

from ..rng import log_factorial, word_uniform


@wp.func
def binomial_mode(n: wp.int32, p: wp.float64) -> wp.int32:
    """The mode ``floor((n + 1) p)`` (at most ``n``) where ``binomial_inversion`` starts."""
    m0 = wp.int32(wp.floor(wp.float64(n + 1) * p))
    if m0 > n:
        m0 = n
    return m0


@wp.func
def binomial_inversion(u: wp.float64, n: wp.int32, p: wp.float64, p0: wp.float64) -> wp.int32:
    """``Binomial(n, p)`` (``n >= 1``, ``0 < p < 1``) by inversion of ``u`` in the order mode,
    mode + 1, mode - 1, mode + 2, ... (any fixed order is an exact inversion; this one needs
    ``O(sqrt(n p (1 - p)))`` terms and no power that could underflow). ``p0``: the probability
    of the mode (``binomial_mode``), the host's for the two attempt counts a step can have
    (``binomial_jump``), else ``binomial_mode_pmf``'s."""
    q = wp.float64(1.0) - p
    m0 = binomial_mode(n, p)
    cdf = p0
    if u <= cdf:
        return m0
    iu = m0
    pu = p0
    idn = m0
    pd = p0
    res = m0
    it = wp.int32(0)
    while it < 100000:
        it = it + 1
        if iu < n:
            pu = pu * wp.float64(n - iu) / wp.float64(iu + 1) * p / q
            iu = iu + 1
            cdf = cdf + pu
            res = iu
            if u <= cdf:
                break
        if idn > 0:
            pd = pd * wp.float64(idn) / wp.float64(n - idn + 1) * q / p
            idn = idn - 1
            cdf = cdf + pd
            res = idn
            if u <= cdf:
                break
        if iu >= n and idn <= 0:
            break
    return res


@wp.func
def binomial_mode_pmf(n: wp.int32, p: wp.float64) -> wp.float64:
    """``P(j = mode)`` of ``Binomial(n, p)`` from log-factorials (float64 logs: slow on a GPU)."""
    m0 = binomial_mode(n, p)
    lp = (log_factorial(n) - log_factorial(m0) - log_factorial(n - m0) + wp.float64(m0) * wp.log(p)
          + wp.float64(n - m0) * wp.log(wp.float64(1.0) - p))
    return wp.exp(lp)


@wp.func
def clock_attempts(tau: wp.float64, dt: wp.float64, period: wp.float64):
    """Attempts of the clock in a step of length ``dt`` whose next attempt is ``tau`` after the
    step's start: ``(n, tau')``, with ``tau'`` the time from the step's end to the next one."""
    if tau >= dt:
        return wp.int32(0), tau - dt
    n = wp.int32(1) + wp.int32(wp.floor((dt - tau) / period))
    tn = tau + wp.float64(n) * period
    if tn < dt:  # rounding: one attempt more
        n = n + 1
        tn = tn + period
    if n > 1 and tn - period >= dt:  # rounding: one attempt fewer
        n = n - 1
        tn = tn - period
    return n, tn - dt


@wp.func
def binomial_jump(uw: wp.uint32, prm: Any, tau: wp.float64, ptrs: int):
    """Shot-noise part of a binomial 'count' step and the clock's new ``tau``: ``kick j -
    drift`` for ``j ~ Binomial(n, tau)`` pulses of the step's ``n`` attempts.

    ``ptrs = 0`` (the host's ``clock_regime``: the clock's period exceeds the step, so a step
    holds at most one attempt): ``n = 1`` exactly when ``tau < dt``, and ``tau' = tau + period -
    dt``, the bits of ``clock_attempts`` without its float64 division, and no binomial
    inversion in the kernel. ``ptrs = 1``: any number of attempts; a step's count is ``bn0`` or
    ``bn0 + 1``, whose modes' probabilities ``bp0, bp1`` the host computed (no float64 logs in
    the kernel's common path)."""
    dt64 = wp.float64(prm.dt)
    if ptrs == 0:
        if tau >= dt64:
            return -prm.drift, tau - dt64
        c1 = -prm.drift
        if uw > prm.thr_mark:
            c1 = prm.jump1
        return c1, tau + prm.period - dt64
    n, tn = clock_attempts(tau, dt64, prm.period)
    c = -prm.drift
    if n == 1:
        if uw > prm.thr_mark:
            c = prm.jump1
    elif n > 1:
        # the mode's probability: the host's for the step's two possible attempt counts
        # (bn0, bn0 + 1), from log-factorials only where rounding gave another count
        p0 = prm.bp1
        if n == prm.bn0:
            p0 = prm.bp0
        elif n != prm.bn0 + 1:
            p0 = binomial_mode_pmf(n, prm.tprob)
        c = prm.kick * type(prm.kick)(binomial_inversion(word_uniform(uw), n, prm.tprob, p0)) - prm.drift
    return c, tn


@wp.func
def binomial_fires(mark: wp.uint32, prm: Any) -> wp.int32:
    """Whether an 'exact' attempt with mark word ``mark`` fires (a pulse): above ``thr_mark``."""
    fire = wp.int32(1)
    if mark <= prm.thr_mark:
        fire = 0
    return fire
