"""The noise laws of the model: one module per law, a base class, the options parser and the registry.

The noise force is ``sqrt(alpha D) xi(t) + s (zeta(t) - I)``: unit white Gaussian noise ``xi``
and a shot-noise law ``zeta = sum_i A_i delta(t - t_i)`` whose mean ``kappa_1 = I`` the drift
``-s I`` removes (``kappa_n``: the n-th cumulant of ``zeta`` per unit time, ``K(p) = log E[exp(p
Z_t)] / t`` its cumulant generating function per unit time). In every law

    theta = alpha D + kappa_2,    ratio = kappa_2 / theta,    current = I = kappa_1

are the paper's groups (:class:`Groups`); a law may have one more, its *shape*.

Every law here is a train of pulses of amplitude ``lam`` times a random factor, at a rate
``rate``, whose generating function is ``K(p) = rate k(lam p)`` with a dimensionless *unit
function* ``k(u; shape)`` (``k(0) = 0``) and ``kappa_n = rate lam^n c_n``, ``c_n = k^(n)(0)``:

=============== =========================================== ================================
law             pulses                                       ``k(u)``
=============== =========================================== ================================
``poisson``     ``+lam`` at ``rate``                         ``e^u - 1``
``bipoisson``   ``+lam`` at ``rate``, ``-lam`` at            ``e^u - 1 + q (e^-u - 1)``
                ``rate_back = q rate``, ``0 <= q < 1``
``exponential`` amplitudes ``Exp(mean lam)`` at ``rate``     ``1/(1 - u) - 1`` (``u < 1``)
``binomial``    attempts at frequency ``rate`` (a clock),    ``log(1 - tau + tau e^u)``
                each ``+lam`` with probability ``tau``
=============== =========================================== ================================

From ``kappa_1 = rate lam c_1 = I`` and ``kappa_2 = rate lam^2 c_2 = ratio theta`` the map from
the groups is the same for every law: ``lam = ratio theta c_1 / (I c_2)``, ``rate = I^2 c_2 /
(ratio theta c_1^2)``, ``alpha D = (1 - ratio) theta``.

The WKB action depends on the law in units of ``theta`` only (amplitudes over ``theta``, rates
times ``theta``): the *WKB groups* ``gauss_share = alpha D / theta``, ``lam_over_theta = lam /
theta``, ``current`` and, for the laws other than Poisson, ``law`` and ``shape`` (the parameters of
:class:`escape.hamiltonian.NoiseTerm`, which takes the law's unit function from here).

Layout: ``_base.py`` (:class:`Groups`, :class:`Law`: validation, the map from and to the groups,
``kappa``, ``cgf``, the WKB groups, the simulator's ``regime`` and ``kernel_fields``; the word
thresholds of the kernels), one module per law (``poisson``, ``bipoisson``, ``exponential``,
``binomial``: the class, its unit function, its kernel tables), ``_options.py``
(:func:`noise_from_options`), and :data:`LAWS` here, the registry. The device side of each law is
``kernels/laws/<name>.py``.

What a law provides (a subclass of :class:`Law`, or of ``PulseLaw`` for the step parameters
of the laws beyond Poisson, as a frozen dataclass): ``name``; its raw fields beyond ``D, lam,
rate`` (``extra_fields``) and, with a shape, ``shape_option``, ``shape_range``, ``shape``,
``check_shape``, ``raw_shape``; the unit function ``unit_cumulant``, ``unit_k2``, ``unit_dk``,
``unit_d2k``, ``unit_dk_range``, ``unit_dk_inverse`` (and ``unit_pole`` where ``k`` has one); for
the simulator ``regime(dt)``, ``count_thresholds(dt)`` where it draws Poisson counts, and
``law_fields`` (its step-parameter fields); ``pulse_rate`` where the events it draws are not its
``rate``; ``amplitude_bound`` for random amplitudes; ``pulse_trains`` or ``no_pulse_trains`` (the
exact mean escape time, ``escape.mfpt``).
"""

from ._base import NEVER, Groups, Law, PulseLaw, uses_ptrs, word_threshold
from ._options import (
    GROUP_FIELDS,
    LAW_FIELDS,
    RAW_FIELDS,
    check_law_options,
    law_class,
    law_field,
    law_options,
    noise_from_options,
)
from .binomial import Binomial
from .bipoisson import BiPoisson
from .exponential import Exponential
from .poisson import Poisson

__all__ = ["Groups", "Law", "PulseLaw", "Poisson", "BiPoisson", "Exponential", "Binomial", "LAWS",
           "LAW_NAMES", "SHAPE_OPTIONS", "LAW_OPTIONS", "EXTRA_FIELDS", "RAW_FIELDS", "GROUP_FIELDS",
           "LAW_FIELDS", "law_class", "law_field", "check_law_options", "noise_from_options", "NEVER",
           "word_threshold", "uses_ptrs"]

#: The registry: the laws by name, in the order of the kernels' law constants
#: (``kernels.params.LAWS``).
LAWS: dict = {c.name: c for c in (Poisson, BiPoisson, Exponential, Binomial)}
#: The law names, in the order of the kernels' law constants.
LAW_NAMES = tuple(LAWS)
#: Each shape option and the law it belongs to.
SHAPE_OPTIONS = {c.shape_option: c.name for c in LAWS.values() if c.shape_option}
#: Every option that only one law takes (its shape; bipoisson's raw ``rate_back``) and that law.
LAW_OPTIONS = law_options(LAWS)
#: The raw fields of the laws beyond ``D, lam, rate`` (each a field of ``escape.problem.Problem``).
EXTRA_FIELDS = tuple(dict.fromkeys(f for c in LAWS.values() for f in c.extra_fields))
