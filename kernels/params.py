"""What the kernels take besides the per-particle state: the step parameters and the event buffer.

Both are Warp structs (``@wp.struct``), passed by value to the kernels and on to the
``@wp.func`` helpers (on CUDA they live in the kernel's parameter space, as flat scalar
arguments do). They are filled on the host by one function, ``escape.simulate.step_params``
(from a ``Problem``; the shot-noise fields from its law's ``kernel_fields``), and
``escape.simulate.event_buffer``.

Warp structs are not generic, and the potential, time-step and exit fields have the float type
of the state: ``STEP_PARAMS[wp.float32]`` and ``STEP_PARAMS[wp.float64]`` are two structs built
from one field list (``step_params_fields``). Kernels take them as ``Any`` and are overloaded
per float type.
"""

import warp as wp

#: Shot-noise schemes (``Problem.scheme``): pulse counts per step, or exact pulse times.
SCHEME_COUNT = wp.constant(0)
SCHEME_EXACT = wp.constant(1)
SCHEMES = {"count": SCHEME_COUNT, "exact": SCHEME_EXACT}

#: Shot-noise laws (``Problem.law``; ``kernels/laws/``, host side ``escape.laws``; the device
#: half of the laws' registry). The escape kernels are built for one law (a compile-time
#: constant, like the scheme); the Poisson law's kernels are today's.
LAW_POISSON = wp.constant(0)
LAW_BIPOISSON = wp.constant(1)
LAW_EXPONENTIAL = wp.constant(2)
LAW_BINOMIAL = wp.constant(3)
LAWS = {"poisson": LAW_POISSON, "bipoisson": LAW_BIPOISSON, "exponential": LAW_EXPONENTIAL,
        "binomial": LAW_BINOMIAL}

#: Entries of the bipoisson count table (``lt0..lt12``, ``kernels.laws.bipoisson.bipoisson_jump``): net
#: counts 0, +1, -1, ..., +6, -6. The first seven select the count step's precomputed jumps; the
#: other six (``|m| = 4..6``, rare) keep the series ``laws.skellam_tail`` (float64 loops,
#: thousands of GPU instructions, in which a warp waits for any one of its threads) to below
#: 1.2e-6 per step at the net means of the laws' specs (7 entries: 1.8e-3 at 0.79 pulses per step).
SKELLAM_TABLE = 13

#: Thresholds of the bipoisson count's wide table (``wt``, kernel regime ``ptrs = 2``,
#: ``kernels.laws.bipoisson.skellam_wide``): the word bounds of the net count's CDF at ``wlo .. wlo + 33``
#: in natural order, ``wlo = round(mean) - 17``, for the means per step at which the 13-entry
#: table around 0 leaves more than ``escape.laws.bipoisson.SKELLAM_WIDE_TAIL`` outside it (several
#: pulses per step, where ``skellam_tail`` would run in most warps). 32 net counts around the
#: mean: beyond +-5 standard deviations below ``POISSON_PTRS_MIN`` pulses per step.
SKELLAM_WIDE = 34
WIDE_THRESHOLDS = wp.types.vector(length=SKELLAM_WIDE, dtype=wp.uint32)


def step_params_fields(T, *, laws: bool = True) -> dict:
    """Field name -> Warp type of the step parameters for state float type ``T``, in layout order.

    In the state type ``T``: ``p0, p1`` (``Potential.params``), ``alpha``, ``dt``, ``g =
    sqrt(alpha D dt)`` (scale of the Gaussian velocity increment of a step), ``kick = s lam``
    (one pulse), ``drift = s I dt`` (bias removed per step), ``jump1..jump3 = s (lam j - I
    dt)`` (the shot-noise increment of a count step with ``j`` pulses), ``x_exit`` and
    ``x_min`` (exit point and restart point).

    In float64: ``mu = Lambda dt`` (Poisson mean per step) and ``emu = exp(-mu)``,
    ``alpha_D = alpha D`` (Gaussian intensity; the exact scheme's sub-steps scale it by their
    length), ``sdrift = s I`` and ``rate = Lambda``. ``thr0..thr3`` (uint32): the count
    scheme's integer inversion thresholds (``escape.laws.poisson.poisson_thresholds``).

    Last, ``scheme`` (``SCHEME_*``), ``kind`` (``potentials.KIND_*``) and ``ptrs`` (1: the
    count scheme's Poisson mean per step is ``>= rng.POISSON_PTRS_MIN`` and every count comes
    from the rejection sampler; 0: from the integer thresholds; for the Poisson law 2
    (``POISSON_TABLE``) from the wide table, at means from ``POISSON_PTRS_MIN`` to
    ``escape.laws.poisson.POISSON_TABLE_MAX_MU``, whose kernels take ``POISSON_TABLE_PARAMS``
    and leave PTRS to the means beyond; for the binomial law 1 when a
    step may hold more than one clock attempt, ``escape.laws.binomial.clock_regime``; for the
    bipoisson law 2 when the wide table is used, ``escape.laws.bipoisson.bipoisson_regime``): the
    escape kernels are built for one value of each (compile-time constants) and ignore these
    copies; the moments
    kernel branches on them at run time. The layout is not arbitrary: the CUDA compiler's
    register allocation under the register cap depends on it, and this order gives the float32
    step loop the instructions of flat scalar arguments (``benchmarks/sass_report.py``;
    docs/performance.md).

    With ``laws`` (the default), after them, appended so that the Poisson law's fields keep
    their layout, the fields of the other laws (``kernels/laws/``; unused by the Poisson
    law): ``law`` (``LAW_*``; the escape kernels are built per law and ignore it, the init and
    moments kernels branch on it),
    ``jm1..jm3 = s (-lam j - I dt)`` (a count step's net ``-j`` pulses, bipoisson), the
    bipoisson count table ``lt0..lt12`` (integer thresholds of the net count in the order 0, +1,
    -1, +2, -2, ..., +6, -6; ``escape.laws.bipoisson.skellam_table``), ``thr_mark`` (uint32: a pulse's
    mark is the second kind, a backward pulse or a binomial attempt that fires, when its word
    exceeds it), and in float64 ``mf, mb`` (forward and backward means per step), ``emf, emb``
    (their ``exp(-m)``), ``cdf_tab`` (the net-count CDF at the table's end), ``period = 1/f``
    (binomial clock) and ``tprob`` (binomial transmission ``tau``); last ``bn0`` (int: the fewer
    of the two attempt counts a binomial step of a clock faster than the step can hold) and in
    float64 ``bp0, bp1``, the probabilities of the modes of ``Binomial(bn0, tau)`` and
    ``Binomial(bn0 + 1, tau)`` (``escape.laws.binomial.binomial_mode_pmfs``); then the bipoisson
    wide table (``ptrs = 2``; ``escape.laws.bipoisson.skellam_wide_table``): ``wlo`` (int), the net
    counts' CDF ``wcdf_lo`` at ``wlo`` and ``wcdf_hi`` at ``wlo + SKELLAM_WIDE - 1`` (float64),
    and ``wt``, the ``SKELLAM_WIDE`` word bounds of the CDF at ``wlo, wlo + 1, ...``; last, in the
    state type, the exponential law's count constants (``escape.laws.exponential.exponential_constants``;
    ``laws.exponential_jump``): ``ek = -kick ln 2``, ``ec1 = kick ln(2 W_1) - drift``, ``ec2 = kick
    ln(2 W_2) - drift`` (``W_1 = thr1 - thr0``, ``W_2 = thr2 - thr1``: the words of ``N = 1, 2``
    pulses), so that a step with a pulse ``d`` words into its interval moves by ``ek log2(2d - 1) +
    ec1``, and ``ew0 = 1/(thr0 + 1)``, ``eh0 = ew0/2`` (a partner word's position in the ``N = 0``
    interval), ``ew2h = 1/(2 W_2)`` (``laws.gamma2_survival_inverse``); in uint32 the offsets
    ``eo1 = -(2 thr0 + 1)``, ``eo2 = -(2 thr1 + 1)`` modulo ``2^32`` (``2 uw + eo = 2d - 1``), ``e2w
    = 2 W_2``, ``ethr``, the word bound of the pulses drawn from those positions (``thr2``;
    ``thr1`` or ``thr0`` where an interval holds fewer than ``2^24`` words), ``ethr1 =
    min(thr1, ethr)``, above which a word has ``N = 2`` or fresh words.
    """
    f64, u32 = wp.float64, wp.uint32
    fields = dict.fromkeys(("p0", "p1", "alpha", "dt", "g", "kick", "drift", "jump1", "jump2", "jump3",
                            "x_exit", "x_min"), T)
    fields.update(mu=f64, emu=f64, thr0=u32, thr1=u32, thr2=u32, thr3=u32, alpha_D=f64, sdrift=f64, rate=f64,
                  scheme=int, kind=int, ptrs=int)
    if not laws:
        return fields
    fields.update(law=int, jm1=T, jm2=T, jm3=T, **{f"lt{i}": u32 for i in range(SKELLAM_TABLE)},
                  thr_mark=u32, mf=f64, mb=f64, emf=f64, emb=f64, cdf_tab=f64, period=f64, tprob=f64,
                  bn0=int, bp0=f64, bp1=f64, wlo=int, wcdf_lo=f64, wcdf_hi=f64, wt=WIDE_THRESHOLDS,
                  ek=T, ec1=T, ec2=T, ew0=T, eh0=T, ew2h=T, eo1=u32, eo2=u32, e2w=u32, ethr=u32,
                  ethr1=u32)
    return fields


def _struct(name: str, fields: dict, doc: str):
    cls = type(name, (), {"__annotations__": fields, "__module__": __name__, "__qualname__": name,
                          "__doc__": doc})
    return wp.struct(cls)


#: ``STEP_PARAMS[T]``: the step-parameter struct for state float type ``T`` (every law's fields),
#: taken by the init and moments kernels and the escape kernels of the laws beyond Poisson.
STEP_PARAMS = {
    T: _struct(f"StepParams{bits}", step_params_fields(T),
               f"Step parameters of a float{bits} state (fields: ``step_params_fields``).")
    for T, bits in ((wp.float32, 32), (wp.float64, 64))
}

#: ``POISSON_STEP_PARAMS[T]``: the Poisson law's fields alone, taken by the Poisson escape
#: kernels (CUDA, scalar CPU and lanes). Under the register cap the CUDA compiler's code for
#: the step loop depends on the struct's size: with the other laws' fields in the struct the
#: float32 count kernel's hot path is 6 instructions per pair of steps longer
#: (``benchmarks/sass_report.py``, docs/performance.md).
POISSON_STEP_PARAMS = {
    T: _struct(f"PoissonStepParams{bits}", step_params_fields(T, laws=False),
               f"Poisson step parameters of a float{bits} state (``step_params_fields(laws=False)``).")
    for T, bits in ((wp.float32, 32), (wp.float64, 64))
}


#: The Poisson law's count regime of the wide table (``ptrs = 2``: means per step from
#: ``rng.POISSON_PTRS_MIN`` to ``escape.laws.poisson.POISSON_TABLE_MAX_MU``;
#: ``kernels.poisson_table``), and the most entries its table may have.
POISSON_TABLE = 2
POISSON_TABLE_MAX = 1024

#: ``POISSON_TABLE_PARAMS[T]``: the struct of the Poisson law's ``ptrs = 2`` kernels, the Poisson
#: fields (``POISSON_STEP_PARAMS``, same order) and after them the wide table
#: (``escape.laws.poisson.poisson_wide_table``): ``ptab``, its word thresholds (a uint32 array of
#: a power-of-two length ``pwidth``, one per run: in the batched kernel each element of the array
#: of structs points to its run's), ``plo`` (the count of the first entry) and in float64 the
#: CDF ``pcdf_lo``, ``pcdf_hi`` and pmf ``ppmf_lo``, ``ppmf_hi`` at the first and last entries.
#: A struct of its own, so that the other kernels' structs (and their code) stay as they are.
POISSON_TABLE_PARAMS = {
    T: _struct(f"PoissonTableParams{bits}",
               {**step_params_fields(T, laws=False), "ptab": wp.array(dtype=wp.uint32), "pwidth": int,
                "plo": int, "pcdf_lo": wp.float64, "pcdf_hi": wp.float64, "ppmf_lo": wp.float64,
                "ppmf_hi": wp.float64},
               f"Poisson wide-table step parameters of a float{bits} state (``POISSON_TABLE_PARAMS``).")
    for T, bits in ((wp.float32, 32), (wp.float64, 64))
}


def kernel_structs(law: int, scheme: int = 0, ptrs: int = 0) -> dict:
    """``{float type: struct}`` of the escape kernels of ``law``, ``scheme`` and regime ``ptrs``
    (the structs ``kernel_params`` returns)."""
    if int(law) != LAW_POISSON:
        return STEP_PARAMS
    if int(scheme) == SCHEME_COUNT and int(ptrs) == POISSON_TABLE:
        return POISSON_TABLE_PARAMS
    return POISSON_STEP_PARAMS


def kernel_params(prm, device=None):
    """The struct the escape kernel of ``prm``'s law takes: for the Poisson law a
    ``POISSON_STEP_PARAMS`` copy of ``prm`` (a ``STEP_PARAMS`` struct), or in the count scheme's
    wide-table regime (``ptrs = POISSON_TABLE``) a ``POISSON_TABLE_PARAMS`` copy with the table
    of ``prm.mu`` in an array on ``device`` (default: Warp's current device); else ``prm`` itself."""
    if prm.law != LAW_POISSON:
        return prm
    T = next(t for t, cls in STEP_PARAMS.items() if isinstance(prm, cls.cls))  # noqa: N806
    table = prm.scheme == SCHEME_COUNT and prm.ptrs == POISSON_TABLE
    out = (POISSON_TABLE_PARAMS if table else POISSON_STEP_PARAMS)[T]()
    for name in step_params_fields(T, laws=False):
        setattr(out, name, getattr(prm, name))
    if table:
        from ..laws.poisson import poisson_wide_table  # escape.laws (this package is escape.kernels)

        thr, out.plo, out.pcdf_lo, out.pcdf_hi, out.ppmf_lo, out.ppmf_hi = poisson_wide_table(float(prm.mu))
        out.ptab = wp.array(thr, dtype=wp.uint32, device=device)
        out.pwidth = len(thr)
    return out


@wp.struct
class EventBuffer:
    """Escapes recorded by a launch: slot ``i < min(count[0], capacity)`` holds particle ``pid[i]``
    (global id) and ``steps[i]``, the steps from its last restart to the crossing. ``count[0]``
    is claimed with ``wp.atomic_add`` and may exceed ``capacity`` (the particles that found the
    buffer full are parked and record at the next launch)."""

    count: wp.array(dtype=wp.int32)
    pid: wp.array(dtype=wp.int32)
    steps: wp.array(dtype=wp.int64)
    capacity: int

