"""Device code of the bipoisson law: pulses ``+lam`` at rate ``Lf``, ``-lam`` at ``Lb``
(host side: ``escape/laws/bipoisson.py``, which fills its fields of the step parameters).

Only the net count ``m = n_f - n_b`` of a step moves the particle; it is Skellam distributed.
'count': ``m`` by inversion of the step's uniform word, with integer thresholds for the 13
likeliest values (0, +1, -1, ..., +6, -6; the first seven select precomputed jumps) and the
Skellam CDF summed on in float64 beyond them (the same uniform); where that table leaves more
than ``escape.laws.bipoisson.SKELLAM_WIDE_TAIL`` outside it (several pulses per step) a wide table
of 34 thresholds around the mean instead (``ptrs = 2``, ``skellam_wide``); at ``(Lf + Lb) dt >=
POISSON_PTRS_MIN`` the two counts come from their own draws (inversion or PTRS, on ``TAG_LAW_F``,
``TAG_LAW_B``). 'exact': pulse times at the total rate ``Lf + Lb``, each pulse backward with
probability ``Lb/(Lf + Lb)`` (its mark word, ``bipoisson_kick``).
"""

from typing import Any

import warp as wp

from ..params import SKELLAM_TABLE, SKELLAM_WIDE
from ..rng import (
    TAG_LAW,
    TAG_LAW_B,
    TAG_LAW_F,
    poisson_tagged,
    random_bits,
    uniform_open,
    word_select,
    word_uniform,
)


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
    ``escape.laws.bipoisson.skellam_pmf`` is its twin."""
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
        nf = poisson_tagged(uniform_open(r[0], wp.float64(0.0)), prm.mf, prm.emf, key, k, TAG_LAW_F)
        nb = poisson_tagged(uniform_open(r[1], wp.float64(0.0)), prm.mb, prm.emb, key, k, TAG_LAW_B)
        return kick * type(kick)(nf - nb) - prm.drift
    # net counts 0, +1, -1, +2 and -2, +3, -3 (the table's order): two of the selects' triples
    c = word_select(uw, prm.lt0, prm.lt1, prm.lt2, -prm.drift, prm.jump1, prm.jm1, prm.jump2)
    c = word_select(uw, prm.lt3, prm.lt4, prm.lt5, c, prm.jm2, prm.jump3, prm.jm3)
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


@wp.func
def bipoisson_kick(mark: wp.uint32, prm: Any):
    """The kick of an 'exact' pulse with mark word ``mark``: ``-kick`` (backward) above
    ``thr_mark``, else ``kick``."""
    kk = prm.kick
    if mark > prm.thr_mark:
        kk = -prm.kick
    return kk
