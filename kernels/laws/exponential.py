"""Device code of the exponential law: compound Poisson, amplitudes ``Exp(mean lam)`` at rate
``Lam`` (host side: ``escape/laws/exponential.py``, ``exponential_constants``).

'count': ``N`` as the Poisson law's count (thresholds, then inversion or PTRS); the amplitude sum
``Gamma(N, lam)``: for ``N = 1`` one exponential from the position of the uniform word inside its
``N = 1`` interval (a uniform of at least 24 bits where that interval holds ``2^24`` words or
more), for ``N = 2`` the positions of the word and of a pulse-free partner word, or beside a
partner with pulses (kernel regime ``ptrs = 2``, at low means) the inverse of ``Gamma(2)``'s
survival function at the word's position (``gamma2_survival_inverse``); otherwise, below the
rejection sampler's means, ``-ln`` of the product of ``N`` fresh uniforms (``gamma_words``: one
logarithm per four, in the state's float type), and at the rejection sampler's means the sum of
``N`` float64 exponentials (``N < 16``) or Marsaglia-Tsang's gamma sampler (``N >= 16``,
``gamma_int``). 'exact': each pulse's amplitude from its mark word (``exponential_kick``).
"""

from typing import Any

import warp as wp

from ..rng import (
    TAG_LAW,
    TAG_POISSON,
    exponential,
    normal_pair,
    poisson_inversion,
    poisson_ptrs_tagged,
    random_bits,
    uniform_open,
    word_uniform,
)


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
    (``escape.laws.exponential.exponential_constants``): no multiply, clamp or offset in float for ``N =
    1``. It is computed in every thread and kept where the word has a pulse. ``N = 2`` beside a
    partner with pulses: ``Gamma(2)`` by inverting its survival function at the word's position
    (``gamma2_survival_inverse``) in the kernel regime ``ptrs = 2``, which the host picks where
    that pays (at low means: ``escape.laws.exponential.gamma2_inversion_pays``; the code is compiled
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
            # (ptrs = 2, escape.laws.exponential.gamma2_inversion_pays; compiled out of the others):
            # Gamma(2) from this word's position alone
            ms = uw * wp.uint32(2) + prm.eo2
            c = kick * gamma2_survival_inverse(ms, prm.e2w - ms, prm, kick) - prm.drift
        else:
            # the rest (N >= 3, N = 2 beside a partner with pulses outside ptrs = 2, intervals of
            # fewer than 2^24 words: ethr, escape.laws.exponential.exponential_constants): N from the
            # Poisson law's integer thresholds up to 3 (each the word bound of the CDF that
            # poisson_inversion sums), the float64 inversion beyond, the amplitude from the fresh
            # words of gamma_words. (rng.pulse_count gives the same N here, uw > ethr1 >= thr0,
            # but its flat form costs the float32 kernel 64 bytes more stack, SASS sm_90.)
            n = wp.int32(1)
            if uw > prm.thr1:
                n = wp.int32(2)
                if uw > prm.thr2:
                    n = wp.int32(3)
                    if uw > prm.thr3:
                        n = poisson_inversion(word_uniform(uw), prm.mu, prm.emu)
            c = kick * gamma_words(n, key, k, kick) - prm.drift
    return c


@wp.func
def exponential_kick(mark: wp.uint32, prm: Any):
    """The kick of an 'exact' pulse with mark word ``mark``: ``kick`` times a unit exponential."""
    return prm.kick * type(prm.kick)(exponential(mark, wp.float64(1.0)))
