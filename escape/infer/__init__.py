"""The inverse problem: the noise's cumulants from measured escape rates, with error bars.

Measured points (:class:`Point`: sign, nominal groups, escapes in an observed time; read by
:func:`read_csv` or :func:`read_archive`) are fitted by maximum likelihood (a Poisson process of
escapes at the rate ``1/T``, ``T = Z exp(S/(c_2 theta))``) under three models of the noise:
``gaussian`` (``S_+ = S_-``), ``third`` (the third-cumulant truncation with a free ``F3 =
kappa_1 kappa_3/kappa_2^2``) and ``all`` (all cumulants of the law: its shape ``q`` or ``tau``,
or ``F3`` through the pulse amplitude). The WKB actions are tabulated in the parameter
(:mod:`escape.infer._tables`), the prefactors are profiled nuisances
(:mod:`escape.infer._model`), and :func:`infer` returns the estimates with 95%
profile-likelihood intervals, the model comparison (likelihood ratio, AIC) and the goodness of
fit. Method, tables and limits: ``docs/inference.md``.
"""

from ._api import asymmetry, draw, infer
from ._data import Point, check_points, read_archive, read_csv, write_csv
from ._model import CHI2_95, MODELS, PREFACTORS, Fit, Inference
from ._tables import ActionTable, Setup, TableCache, build_tables, law_f3, shape_name

__all__ = ["Point", "read_csv", "read_archive", "write_csv", "check_points", "Inference", "Fit", "MODELS",
           "PREFACTORS", "CHI2_95", "infer", "draw", "asymmetry", "ActionTable", "Setup", "TableCache",
           "build_tables", "law_f3", "shape_name"]
