"""Device code of the shot-noise laws: one module per law and the dispatch on the law.

The laws (``params.LAW_*``; their parameters in the step-parameter struct, filled on the host by
the law's ``kernel_fields``, ``escape/laws/<name>.py``, through ``escape.simulate.law_step_params``):

- ``poisson.py``: ``advance``, the Poisson step (the escape kernels' own; the Poisson escape
  kernels take the Poisson fields alone, ``params.POISSON_STEP_PARAMS``).
- ``bipoisson.py``: the net count by the 13-entry table, the wide table or two counts; the
  'exact' pulse's sign from its mark word.
- ``exponential.py``: the amplitude sums ``Gamma(N, lam)`` of a 'count' step; the 'exact' pulse's
  exponential amplitude from its mark word.
- ``binomial.py``: the particle's attempt clock and ``Binomial(n, tau)`` pulses of a 'count' step;
  whether an 'exact' attempt fires.
- ``dispatch.py``: ``advance_law``, the step of a law beyond Poisson in either scheme, and the
  exact scheme's sub-steps between pulses.

Random numbers (``rng``): the step's normal and uniform word come from the pair draw as for the
Poisson law; fresh words of a 'count' step are on ``(k, TAG_LAW, j)`` (and ``TAG_LAW_F``,
``TAG_LAW_B`` for the bipoisson large-mean counts); the 'exact' scheme's pulse ``j`` of step ``k``
draws ``(k, TAG_PULSE, j)`` as the Poisson law does and uses its fourth word, which the Poisson
law leaves unused, as the mark. So the draws of step ``k`` depend on ``k`` alone, whatever the
launch shape. The uniform of a word and the Poisson counts are ``rng``'s (``word_uniform``,
``pulse_count``, ``poisson_tagged``), written once.

A new law: its module here (its 'count' jump and its 'exact' pulse, as ``@wp.func`` at module
level), its ``LAW_*`` constant in ``params.LAWS``, and its branch in ``dispatch.advance_law`` and
``dispatch.exact_step_law`` (docs/architecture.md, "Adding a law").
"""

from ..params import SKELLAM_TABLE, SKELLAM_WIDE  # noqa: F401 - the bipoisson tables' sizes
from .binomial import (  # noqa: F401 - the laws' device functions, for the kernels and the tests
    binomial_inversion,
    binomial_jump,
    binomial_mode,
    binomial_mode_pmf,
    clock_attempts,
)
from .bipoisson import bipoisson_jump, skellam_pmf, skellam_tail, skellam_value, skellam_wide  # noqa: F401
from .dispatch import advance_law, exact_step_law, sub_step  # noqa: F401
from .exponential import (  # noqa: F401
    exponential_jump,
    gamma2_refine,
    gamma2_survival_inverse,
    gamma_int,
    gamma_words,
)
from .poisson import advance, advance_table, pulse_jump  # noqa: F401
