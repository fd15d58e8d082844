"""Device code of the shot-noise laws beyond Poisson: their 'count' and 'exact' steps.

The laws (``params.LAW_*``; parameters in the step-parameter struct, filled on the host by
``escape.simulate.make_step_params``):

- ``bipoisson``: pulses ``+lam`` at rate ``Lf``, ``-lam`` at ``Lb``. Only the net count ``m =
  n_f - n_b`` of a step moves the particle; it is Skellam distributed. 'count': ``m`` by
  inversion of the step's uniform word, with integer thresholds for the 13 likeliest values
  (0, +1, -1, ..., +6, -6; the first seven select precomputed jumps) and the Skellam CDF summed
  on in float64 beyond them (the same
  uniform); where that table leaves more than ``escape.simulate.SKELLAM_WIDE_TAIL`` outside it
  (several pulses per step) a wide table of 34 thresholds around the mean instead (``ptrs = 2``,
  ``skellam_wide``); at ``(Lf + Lb) dt >= POISSON_PTRS_MIN`` the two counts come from their own
  draws (inversion or PTRS). 'exact': pulse times at the total rate ``Lf + Lb``, each pulse backward
  with probability ``Lb/(Lf + Lb)`` (its mark word).
- ``exponential``: compound Poisson, amplitudes ``Exp(mean lam)`` at rate ``Lam``. 'count': ``N``
  as the Poisson law's count (thresholds, then inversion or PTRS); the amplitude sum
  ``Gamma(N, lam)``: for ``N = 1`` one exponential from the position of the uniform word inside
  its ``N = 1`` interval (a uniform of at least 24 bits where that interval holds ``2^24``
  words or more), for ``N = 2`` the positions of the word and of a pulse-free partner word,
  or beside a partner with pulses (kernel regime ``ptrs = 2``, at low means) the inverse of
  ``Gamma(2)``'s survival function at the word's position (``gamma2_survival_inverse``);
  otherwise, below the rejection sampler's means, ``-ln`` of the product of
  ``N`` fresh uniforms (``gamma_words``: one logarithm per four, in the state's float type), and
  at the rejection sampler's means the sum of ``N`` float64 exponentials (``N < 16``) or
  Marsaglia-Tsang's gamma sampler (``N >= 16``, ``gamma_int``). 'exact': each pulse's amplitude
  from its mark word.
- ``binomial``: attempts on a regular clock of period ``1/f``, each a pulse ``+lam`` with
  probability ``tau``. The clock is the particle's: ``tau`` (the state's float64 register, as the
  exact scheme's waiting time) holds the time to its next attempt, drawn uniform in ``[0, 1/f)``
  at the start (the random phase) and carried across steps, launches and renewals. 'count': the
  ``n`` attempts falling in the step, ``Binomial(n, tau)`` pulses (``n = 1``: one integer
  comparison of the uniform word; ``n >= 2``: inversion from the mode, whose probability the host
  computed for the two counts a step can have). 'exact': the step is split at each
  attempt that fires.

Random numbers (``rng``): the step's normal and uniform word come from the pair draw as for the
Poisson law; fresh words of a 'count' step are on ``(k, TAG_LAW, j)`` (and ``TAG_LAW_F``,
``TAG_LAW_B`` for the bipoisson large-mean counts); the 'exact' scheme's pulse ``j`` of step ``k``
draws ``(k, TAG_PULSE, j)`` as the Poisson law does and uses its fourth word, which the Poisson
law leaves unused, as the mark. So the draws of step ``k`` depend on ``k`` alone, whatever the
launch shape.
"""

from typing import Any

import warp as wp

from .integrator import heun_at
from .params import LAW_BINOMIAL, LAW_BIPOISSON, LAW_EXPONENTIAL, SCHEME_COUNT, SKELLAM_TABLE, SKELLAM_WIDE
from .rng import (
    TAG_LAW,
    TAG_LAW_B,
    TAG_LAW_F,
    TAG_POISSON,
    TAG_PULSE,
    exponential,
    log_factorial,
    normal_pair,
    poisson_inversion,
    poisson_ptrs_tagged,
    random_bits,
    uniform_open,
)


@wp.func
def word_uniform(uw: wp.uint32) -> wp.float64:
    """``(uw + 1/2) 2^-32``: the uniform of a word, as the Poisson law's inversion uses it."""
    return wp.float64((wp.float64(uw) + wp.float64(0.5)) * wp.float64(2.3283064365386963e-10))


# ----------------------------------------------------------------------------- bipoisson


@wp.func
def skellam_value(i: wp.int32) -> wp.int32:
    """The net count of position ``i`` in the order 0, +1, -1, +2, -2, ..."""
    if i == 0:
        return wp.int32(0)
    h = (i + 1) // 2
    if (i & 1) == 1:
        return h
    return -h


@wp.func
def skellam_pmf(m: wp.int32, mf: wp.float64, mb: wp.float64, emt: wp.float64) -> wp.float64:
    """``P(n_f - n_b = m)`` for independent Poisson counts of means ``mf, mb``; ``emt = exp(-mf)
    exp(-mb)``. The series ``sum_j e^{-mf-mb} a^{j+|m|} b^j / ((j+|m|)! j!)`` (``a, b``: the means,
    swapped for ``m < 0``), summed until its terms fall below 1e-17 of the sum; the host's
    ``escape.simulate.skellam_pmf`` is its twin."""
    a = mf
    b = mb
    am = m
    if m < 0:
        a = mb
        b = mf
        am = -m
    t = emt
    for i in range(am):
        t = t * a / wp.float64(i + 1)
    s = t
    ab = a * b
    j = wp.int32(1)
    while j < 1000 and t > wp.float64(1.0e-17) * s:
        t = t * ab / (wp.float64(j) * wp.float64(j + am))
        s = s + t
        j = j + 1
    return s


@wp.func
def skellam_tail(u: wp.float64, prm: Any) -> wp.int32:
    """The net count for a uniform word past the table (``uw > lt12``): the inversion goes on
    from the table's CDF ``cdf_tab`` through positions 7, 8, ... of the order."""
    emt = prm.emf * prm.emb
    cdf = prm.cdf_tab
    i = wp.int32(SKELLAM_TABLE)
    m = skellam_value(i)
    while i < 2000:
        m = skellam_value(i)
        cdf = cdf + skellam_pmf(m, prm.mf, prm.mb, emt)
        if u <= cdf:
            break
        i = i + 1
    return m


@wp.func
def count_any(u: wp.float64, mu: wp.float64, emu: wp.float64, key: wp.vec3ui, k: wp.int64,
              tag: wp.uint32) -> wp.int32:
    """Poisson(mu): inversion of ``u`` below ``POISSON_PTRS_MIN``, PTRS on ``(k, tag, j)`` above."""
    if mu < wp.float64(10.0):
        return poisson_inversion(u, mu, emu)
    return poisson_ptrs_tagged(mu, key, k, tag)


@wp.func
def skellam_wide(uw: wp.uint32, prm: Any) -> wp.int32:
    """The net count of a word by the wide table (``ptrs = 2``): ``wlo + n`` where the word
    exceeds ``n`` of the thresholds ``wt`` (the word bounds of the CDF at ``wlo, wlo + 1, ...``;
    a count, no branch), the natural-order inversion of its uniform. Past either end (below 1e-6
    per step at the means that use the table) the inversion goes on with the series
    ``skellam_pmf``: down from ``wcdf_lo`` or up from ``wcdf_hi``."""
    n = wp.int32(0)
    for j in range(SKELLAM_WIDE):
        if uw > prm.wt[j]:
            n = n + 1
    m = prm.wlo + n
    if n == 0 or n == SKELLAM_WIDE:
        u = word_uniform(uw)
        emt = prm.emf * prm.emb
        if n == 0:
            # u <= F(wlo): the largest m with F(m - 1) < u, going down
            m = prm.wlo
            cdf = prm.wcdf_lo
            it = wp.int32(0)
            while it < 100000:
                below = cdf - skellam_pmf(m, prm.mf, prm.mb, emt)
                if u > below:
                    break
                cdf = below
                m = m - 1
                it = it + 1
        else:
            # u > F(wlo + SKELLAM_WIDE - 1): the first m with u <= F(m), going up
            cdf = prm.wcdf_hi
            it = wp.int32(0)
            while it < 100000:
                cdf = cdf + skellam_pmf(m, prm.mf, prm.mb, emt)
                if u <= cdf:
                    break
                m = m + 1
                it = it + 1
    return m


@wp.func
def bipoisson_jump(uw: wp.uint32, prm: Any, key: wp.vec3ui, k: wp.int64, ptrs: int):
    """Shot-noise part of a bipoisson 'count' step, ``kick m - drift`` (``m``: the net count)."""
    kick = prm.kick
    if ptrs == 2:
        return kick * type(kick)(skellam_wide(uw, prm)) - prm.drift
    if ptrs == 1:
        r = random_bits(key, k, TAG_LAW, wp.uint32(0))
        nf = count_any(uniform_open(r[0], wp.float64(0.0)), prm.mf, prm.emf, key, k, TAG_LAW_F)
        nb = count_any(uniform_open(r[1], wp.float64(0.0)), prm.mb, prm.emb, key, k, TAG_LAW_B)
        return kick * type(kick)(nf - nb) - prm.drift
    c = -prm.drift
    if uw > prm.lt0:
        c = prm.jump1
    if uw > prm.lt1:
        c = prm.jm1
    if uw > prm.lt2:
        c = prm.jump2
    if uw > prm.lt3:
        c = prm.jm2
    if uw > prm.lt4:
        c = prm.jump3
    if uw > prm.lt5:
        c = prm.jm3
    if uw > prm.lt6:
        # |m| >= 4: the table's integer thresholds to |m| = 6 (the same inversion as the series:
        # a threshold is the word bound of the CDF the series sums), then the series
        m = wp.int32(4)
        if uw > prm.lt7:
            m = wp.int32(-4)
        if uw > prm.lt8:
            m = wp.int32(5)
        if uw > prm.lt9:
            m = wp.int32(-5)
        if uw > prm.lt10:
            m = wp.int32(6)
        if uw > prm.lt11:
            m = wp.int32(-6)
        if uw > prm.lt12:
            m = skellam_tail(word_uniform(uw), prm)
        c = kick * type(kick)(m) - prm.drift
    return c


# ----------------------------------------------------------------------------- exponential


@wp.func
def gamma_int(n: wp.int32, key: wp.vec3ui, k: wp.int64) -> wp.float64:
    """``Gamma(n, 1)`` (the sum of ``n >= 1`` unit exponentials) from the words ``(k, TAG_LAW, j)``:
    ``n < 16`` as the sum of ``-ln u``, four per Philox call; above by Marsaglia and Tsang (2000),
    each attempt on one call (two words a normal, one the acceptance uniform)."""
    one = wp.float64(0.0)
    s = wp.float64(0.0)
    j = wp.uint32(0)
    if n < 16:
        i = wp.int32(0)
        while i < n:
            r = random_bits(key, k, TAG_LAW, j)
            j = j + wp.uint32(1)
            for lane in range(4):
                if i < n:
                    s = s - wp.log(uniform_open(r[lane], one))
                    i = i + 1
        return s
    d = wp.float64(n) - wp.float64(1.0) / wp.float64(3.0)
    c = wp.float64(1.0) / wp.sqrt(wp.float64(9.0) * d)
    done = wp.int32(0)
    while done == 0:
        r = random_bits(key, k, TAG_LAW, j)
        j = j + wp.uint32(1)
        z, z2 = normal_pair(r[0], r[1], one)
        v = wp.float64(1.0) + c * z
        if v > wp.float64(0.0):
            v = v * v * v
            if wp.log(uniform_open(r[2], one)) < wp.float64(0.5) * z * z + d - d * v + d * wp.log(v):
                s = d * v
                done = 1
    return s


@wp.func
def gamma_words(n: wp.int32, key: wp.vec3ui, k: wp.int64, like: Any):
    """``Gamma(n, 1)`` for any ``n >= 1`` in the float type of ``like``: ``-ln`` of the product
    of the uniforms of the words ``(k, TAG_LAW, j)``, four per Philox call and one logarithm per
    call (a product of four ``uniform_open`` values is at least ``2^-96`` in float32 and
    ``2^-128`` in float64: no underflow). The 'count' kernels' amplitude sum below the rejection
    sampler's means, where ``n`` is a few at most: no float64 logarithms in the float32 kernel,
    and no Marsaglia-Tsang branch compiled in."""
    s = type(like)(0.0)
    i = wp.int32(0)
    j = wp.uint32(0)
    while i < n:
        r = random_bits(key, k, TAG_LAW, j)
        j = j + wp.uint32(1)
        p = uniform_open(r[0], like)
        for lane in range(1, 4):
            if i + lane < n:
                p = p * uniform_open(r[lane], like)
        s = s - type(like)(0.6931471805599453) * wp.log2(p)
        i = i + 4
    return s


@wp.func
def gamma2_refine(x: wp.float32, ln_u: wp.float32) -> wp.float32:
    """Two Newton steps on ``x - ln(1 + x) = -ln u`` from ``gamma2_survival_inverse``'s start (its
    relative error, at most 1.2%, falls to 2e-5 and 4e-11): enough for float32."""
    for _ in range(2):
        x = x - (x - wp.log(wp.float32(1.0) + x) + ln_u) * (wp.float32(1.0) + x) / x
    return x


@wp.func
def gamma2_refine(x: wp.float64, ln_u: wp.float64) -> wp.float64:  # noqa: F811 - Warp overload
    """Three Newton steps (float64: to its rounding)."""
    for _ in range(3):
        x = x - (x - wp.log(wp.float64(1.0) + x) + ln_u) * (wp.float64(1.0) + x) / x
    return x


@wp.func
def gamma2_survival_inverse(ms: wp.uint32, mv: wp.uint32, prm: Any, like: Any):
    """The ``x`` with ``(1 + x) e^{-x} = u`` (the ``Gamma(2, 1)`` survival function) for ``u = ms
    ew2h`` and ``1 - u = mv ew2h`` (``ms = 2d - 1``, ``mv = 2(W_2 - d) + 1`` for a word ``d`` words
    into the ``N = 2`` interval of ``W_2``; ``ew2h = 1/(2 W_2)``), in the float type of ``like``.

    With ``v = 1 - u < 1/8`` (``x < 0.59``) by series, free of the cancellation in ``x - ln(1 +
    x)``: ``L = -ln(1 - v)`` to ``v^16``, then ``x`` from ``s = sqrt(2L)`` by the inverse series of
    ``x - ln(1 + x) = s^2/2`` to ``s^14`` (both truncations below 1e-13 at ``v = 1/8``). Otherwise
    Newton on ``x - ln(1 + x) = L = -ln u`` from ``L + ln(1 + sqrt(2L) + 2L/3)``
    (``gamma2_refine``). The series' coefficients are written as float64 literals (Warp rounds
    a quotient of literals to float32). Errors (``tests/kernels/test_law_kernels.py``): float64 1e-13,
    float32 a few 1e-7 relative in ``u`` or ``1 - u``, whichever is smaller, where ``1 - u > 1/8``
    (a logarithm's rounding), 1e-6 where ``u`` is small (``L`` near 20, rounded to 2^-19)."""
    one = type(like)(1.0)
    v = type(like)(mv) * prm.ew2h
    if v < type(like)(0.125):
        # L = -ln(1 - v) = v (1 + v/2 + v^2/3 + ... + v^15/16), Horner
        lv = type(like)(0.0625)
        lv = type(like)(0.06666666666666667) + v * lv
        lv = type(like)(0.07142857142857142) + v * lv
        lv = type(like)(0.07692307692307693) + v * lv
        lv = type(like)(0.08333333333333333) + v * lv
        lv = type(like)(0.09090909090909091) + v * lv
        lv = type(like)(0.1) + v * lv
        lv = type(like)(0.1111111111111111) + v * lv
        lv = type(like)(0.125) + v * lv
        lv = type(like)(0.14285714285714285) + v * lv
        lv = type(like)(0.16666666666666666) + v * lv
        lv = type(like)(0.2) + v * lv
        lv = type(like)(0.25) + v * lv
        lv = type(like)(0.3333333333333333) + v * lv
        lv = type(like)(0.5) + v * lv
        lv = type(like)(1.0) + v * lv
        lv = v * lv
        q = wp.sqrt(type(like)(2.0) * lv)
        # x = q + q^2/3 + q^3/36 - q^4/270 + ... (inverse series of x - ln(1 + x) = q^2/2), Horner
        x = type(like)(7.32986413160022e-10)
        x = type(like)(5.159887341078076e-10) + q * x
        x = type(like)(-1.47216272806884e-08) + q * x
        x = type(like)(7.542464855411896e-08) + q * x
        x = type(like)(-1.85406221071516e-07) + q * x
        x = type(like)(-2.428276122977769e-07) + q * x
        x = type(like)(4.899078973153047e-06) + q * x
        x = type(like)(-2.553644914756026e-05) + q * x
        x = type(like)(5.878894767783657e-05) + q * x
        x = type(like)(0.0002314814814814815) + q * x
        x = type(like)(-0.003703703703703704) + q * x
        x = type(like)(0.027777777777777776) + q * x
        x = type(like)(0.3333333333333333) + q * x
        x = type(like)(1.0) + q * x
        return q * x
    ln_u = type(like)(0.6931471805599453) * wp.log2(type(like)(ms) * prm.ew2h)
    lu = -ln_u
    x0 = lu + wp.log(one + wp.sqrt(type(like)(2.0) * lu) + type(like)(0.6666666666666666) * lu)
    return gamma2_refine(x0, ln_u)


@wp.func
def exponential_jump(uw: wp.uint32, up: wp.uint32, prm: Any, key: wp.vec3ui, k: wp.int64, ptrs: int):
    """Shot-noise part of an exponential-law 'count' step: ``kick Gamma(N, 1) - drift``.

    ``N = 1``: one exponential from the word's position in its interval. ``N = 2`` when the other
    step of the pair (count word ``up``) has no pulse: ``-ln(u_1 u_2)`` from the positions of the
    two words in their intervals (``uw`` in ``N = 2``'s, ``up`` in ``N = 0``'s; independent
    uniforms of at least 24 bits, and the partner step uses no more of ``up`` than that it lies
    in its interval). A word ``d`` words into an interval of ``W`` words (``1 <= d <= W``) stands
    for the uniform ``u = (2d - 1)/(2W)``; the kernel takes the logarithm of the integer ``2d - 1``
    (``2 uw + eo``, wrapping modulo ``2^32``; for ``N = 2`` times the partner's ``(up + 1/2)/W_0``)
    and adds the host's ``ec = kick ln(2W) - drift``, so that the step's shot-noise part ``kick
    (-ln u) - drift`` is ``ek log2(2d - 1) + ec`` with ``ek = -kick ln 2``
    (``escape.simulate.exponential_constants``): no multiply, clamp or offset in float for ``N =
    1``. It is computed in every thread and kept where the word has a pulse. ``N = 2`` beside a
    partner with pulses: ``Gamma(2)`` by inverting its survival function at the word's position
    (``gamma2_survival_inverse``) in the kernel regime ``ptrs = 2``, which the host picks where
    that pays (at low means: ``escape.simulate.gamma2_inversion_pays``; the code is compiled
    into that regime's kernel alone, since in the others it would cost registers and a stack
    reload per pair of steps). Otherwise (words above ``ethr``, ``N = 2`` beside a partner with
    pulses outside ``ptrs = 2``) the fresh words of ``gamma_words``; ``ethr1 = min(thr1, ethr)``
    is the one bound that sends a word to ``N = 2`` or there. In float32 the logarithm of ``2d -
    1`` (up to 31 bits, so about 30) and ``ec`` carry rounding errors of about ``10^-6 kick``
    (``tests/kernels/test_law_kernels.py``)."""
    kick = prm.kick
    c = -prm.drift
    if ptrs == 1:
        n = poisson_ptrs_tagged(prm.mu, key, k, TAG_POISSON)
        if n > 0:
            c = kick * type(kick)(gamma_int(n, key, k)) - prm.drift
        return c
    # N = 1, the common pulse (a warp holds one in nearly every step), without a branch: its
    # uniform is the word's position in (thr0, thr1], computed in every thread, kept where the
    # word has a pulse
    a = prm.ek * wp.log2(type(kick)(uw * wp.uint32(2) + prm.eo1)) + prm.ec1
    if uw > prm.thr0:
        c = a
    if uw > prm.ethr1:
        if uw <= prm.ethr and up <= prm.thr0:
            # N = 2 beside a partner step without pulses: the second uniform is the partner
            # word's position (up + 1/2)/(thr0 + 1) in [0, thr0], one FFMA with the host's
            # ew0 = 1/(thr0 + 1) and ew0/2 (so the product's logarithm stays below 27)
            v = type(kick)(uw * wp.uint32(2) + prm.eo2) * (type(kick)(up) * prm.ew0 + prm.eh0)
            c = prm.ek * wp.log2(v) + prm.ec2
        elif ptrs == 2 and uw <= prm.ethr:
            # N = 2 beside a partner with pulses, in the kernel regime of the host's low means
            # (ptrs = 2, escape.simulate.gamma2_inversion_pays; compiled out of the others):
            # Gamma(2) from this word's position alone
            ms = uw * wp.uint32(2) + prm.eo2
            c = kick * gamma2_survival_inverse(ms, prm.e2w - ms, prm, kick) - prm.drift
        else:
            # the rest (N >= 3, N = 2 beside a partner with pulses outside ptrs = 2, intervals of
            # fewer than 2^24 words: ethr, escape.simulate.exponential_constants): N from the Poisson
            # law's integer thresholds up to 3 (each the word bound of the CDF that
            # poisson_inversion sums), the float64 inversion beyond, the amplitude from the fresh
            # words of gamma_words
            n = wp.int32(1)
            if uw > prm.thr1:
                n = wp.int32(2)
                if uw > prm.thr2:
                    n = wp.int32(3)
                    if uw > prm.thr3:
                        n = poisson_inversion(word_uniform(uw), prm.mu, prm.emu)
            c = kick * gamma_words(n, key, k, kick) - prm.drift
    return c


# ----------------------------------------------------------------------------- binomial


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


# ----------------------------------------------------------------------------- steps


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
            if r[3] <= prm.thr_mark:
                fire = 0
        elif law == LAW_BIPOISSON:
            if r[3] > prm.thr_mark:
                kk = -prm.kick
        elif law == LAW_EXPONENTIAL:
            kk = prm.kick * type(x)(exponential(r[3], wp.float64(1.0)))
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
