"""Device code of the Poisson count's wide table (count regime ``ptrs = 2``,
``params.POISSON_TABLE``): the exact quantile of a step's uniform word for means per step from
``rng.POISSON_PTRS_MIN`` to ``escape.laws.poisson.POISSON_TABLE_MAX_MU``.

The host's table (``escape.laws.poisson.poisson_wide_table``, in the struct
``params.POISSON_TABLE_PARAMS``: ``ptab``, ``pwidth``, ``plo``, ``pcdf_lo``, ``pcdf_hi``,
``ppmf_lo``, ``ppmf_hi``) holds the word bounds of the CDF at ``plo .. plo + pwidth - 1``, which
cover the mean by about 5.3 standard deviations on either side. A word is counted against them
by a branch-free binary search (``log2(pwidth) + 1`` loads, the same for every thread of a run),
so the count is ``F^{-1}((uw + 1/2) 2^-32)``, the definition of the small-mean path
(``rng.pulse_count``) with the same word and no other random number. Beyond either end (at most
``POISSON_TABLE_TAIL`` = 1e-7 per step on each side) the float64 inversion goes on from the
table's end, as the bipoisson wide table does (``laws.bipoisson.skellam_wide``). Compared with the
rejection sampler PTRS (``rng.poisson_ptrs``, ``ptrs = 1``) this has no square root, logarithm or
division in the common case and no per-warp slow path.
"""

from typing import Any

import warp as wp

from .rng import word_uniform

_TABLE_WORD = """
return tab.data[i];
"""


@wp.func_native(_TABLE_WORD)
def table_word(tab: wp.array(dtype=wp.uint32), i: wp.int32) -> wp.uint32:
    """``tab[i]`` for ``0 <= i < len(tab)`` of a contiguous array, loaded from its data pointer:
    Warp's indexing also handles negative indices and strides, which in the binary search's
    dependent chain cost a select and a 64-bit stride multiply per step of the search."""
    ...


@wp.func
def poisson_table_count(uw: wp.uint32, prm: Any) -> wp.int32:
    """Pulses of a 'count' step with ``n ~ Poisson(prm.mu)`` from the wide table: ``plo + c`` where
    the word exceeds ``c`` of the thresholds ``ptab`` (``0 < c < pwidth``), else the inversion
    summed on from the table's end, down from ``F(plo)`` or up from ``F(plo + pwidth - 1)`` with
    the pmf's recurrence (``escape.laws.poisson.poisson_table_count`` is its host twin)."""
    tab = prm.ptab
    # c = #{j : tab[j] < uw} over the sorted thresholds: halving steps, then the last entry
    c = wp.int32(0)
    h = prm.pwidth >> 1
    while h > 0:
        if uw > table_word(tab, c + h - 1):
            c = c + h
        h = h >> 1
    if uw > table_word(tab, c):
        c = c + 1
    n = prm.plo + c
    if c == 0 or c == prm.pwidth:
        u = word_uniform(uw)
        mu = prm.mu
        if c == 0:
            # u <= F(plo): the largest m with F(m - 1) < u, going down
            cdf = prm.pcdf_lo
            p = prm.ppmf_lo
            while n > 0:
                below = cdf - p
                if u > below:
                    break
                cdf = below
                p = p * wp.float64(n) / mu
                n = n - 1
        else:
            # u > F(plo + pwidth - 1): the first m with u <= F(m), going up
            n = n - 1
            cdf = prm.pcdf_hi
            p = prm.ppmf_hi
            it = wp.int32(0)
            while it < 100000:
                n = n + 1
                p = p * mu / wp.float64(n)
                cdf = cdf + p
                it = it + 1
                if u <= cdf:
                    break
    return n
