"""The paper's constants, stated once: the scan generators (``escape.sweep``), the theory curves
(``escape.analysis``), the figures and the scripts read them from here.

All dimensionless (the README's "Model, units and conventions").
"""

from __future__ import annotations

__all__ = ["THETA0", "LAM0", "LAM_OVER_THETA0", "FIG2_RATIO", "FIG2_CURRENT", "POISSON_TOP"]

#: The paper's reference intensity (Fig. 3: "theta = 0.00042 was used in theoretical
#: estimations"): ``theta_ref`` of the ratio and Poisson scans, and the ``theta`` of ``Gamma_S``.
THETA0 = 0.00042
#: The pulse amplitude of the ratio scan at ``THETA0`` (Figs. 3-4), so ``I = r THETA0/LAM0``.
LAM0 = 0.0084
#: ``lam/theta`` of the ratio scan, ``LAM0/THETA0`` to 12 digits (the quotient in floating point
#: is not exactly 20): ``I = r / LAM_OVER_THETA0``.
LAM_OVER_THETA0 = 20.0
#: Fig. 2's constrained scan: ``r = lam^2 Lambda/theta = 0.3`` and ``I = 0.015``
#: (``= FIG2_RATIO THETA0/LAM0``).
FIG2_RATIO = 0.3
FIG2_CURRENT = 0.015
#: The Poisson-scan theory runs to at least this ``1/I`` (1.1 times the paper's largest, 120).
POISSON_TOP = 132.0
