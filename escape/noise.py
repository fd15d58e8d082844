"""The noise laws under their former name: a re-export of :mod:`escape.laws` (one module per
law there), so that ``from escape.noise import ...`` keeps working."""

from .laws import (
    GROUP_FIELDS,
    LAW_FIELDS,
    LAW_NAMES,
    LAW_OPTIONS,
    LAWS,
    RAW_FIELDS,
    SHAPE_OPTIONS,
    Binomial,
    BiPoisson,
    Exponential,
    Groups,
    Poisson,
    check_law_options,
    law_class,
    law_field,
    noise_from_options,
)

__all__ = ["Groups", "Poisson", "BiPoisson", "Exponential", "Binomial", "LAWS", "LAW_NAMES",
           "SHAPE_OPTIONS", "LAW_OPTIONS", "RAW_FIELDS", "GROUP_FIELDS", "LAW_FIELDS", "law_class",
           "law_field", "check_law_options", "noise_from_options"]
