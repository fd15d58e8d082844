"""Analysis of a sweep archive: scaling fits per constrained scan, asymmetry factors, WKB theory.

``analyze(archive_path)`` reads the sweep spec from ``/parameters`` (what ``run_sweep``
stored), groups the complete runs by the spec's groups and signs, fits
``log T = S/theta + log Z`` for each (``escape.fit.fit_scaling``) and the finite-barrier
models of ``log Z(theta)`` (``escape.fit.fit_finite_barrier``), computes the WKB actions
(all cumulants and the third-cumulant truncation) and the asymmetry factors

- ``Gamma_T^n = T_+/T_- - 1`` from the simulated times at the group's reference ``theta``
  (from the two fitted lines there when no point sits exactly at it),
- ``Gamma_S^n = exp((S_+ - S_-)/theta_ref) - 1`` from the fitted actions,
- ``Gamma_S`` (all cumulants) and ``Gamma_S^3`` from the WKB actions,

and stores everything in ``/analysis/sweep`` (replaced on every rerun), with a digest of its
inputs (the spec and the uuids of the complete runs) so that ``stored_analysis`` tells a
current stored analysis from a stale one.

The result is a tree of frozen dataclasses: ``SweepAnalysis`` -> ``GroupAnalysis`` (one per
group of the spec) -> ``SignAnalysis`` (``plus``, ``minus``) with the ``Points``, the straight
line (``escape.fit.ScalingFit``), the ``CorrectedFit`` and the ``TheoryAction`` of each
cumulant mode; ``Asymmetry`` per group (with ``Z_+/Z_-``). ``to_dict``/``from_dict`` map each to
the nested mapping stored in the archive (layout: ``docs/archive.md``). Statuses are members of
``escape._status.Status``.

Modules (private; the public names are re-exported here): ``_types`` (the result types),
``_store`` (the spec an archive holds, the stored analysis and its staleness), ``_theory`` (the
WKB actions of a sweep: shipped with the package for the paper's specs, else kept in the user's
cache), ``_compute`` (``analyze``, ``analyze_runs``),
``_export`` (the precision rows and their JSON), ``_report`` (the text table), ``_runs`` (an
archive without a sweep spec: its runs beside their actions) and ``_curves`` (the theory curves
along the paper's scans that the figures draw, kept in the user's cache).
"""

from .._status import Status
from ._compute import analyze, analyze_runs
from ._curves import (
    CURVE_TOL,
    END_TOL,
    THEORY_FILE,
    on_common_grid,
    poisson_grid,
    ratio_lam_over_theta,
    result_theory,
    scan_theta_ref,
    theory_branch,
    theory_curves,
    theory_key,
)
from ._export import precision_rows, write_precision_json
from ._report import LEGEND, format_table
from ._runs import brief, format_runs, runs_analysis, scan_key
from ._scans import (
    SCAN_COLUMNS,
    SLOPE_MIN_STEP,
    ScanData,
    barrier,
    corrected_value,
    fig2_group,
    fig2_zoom,
    gauss_limit,
    line_p_value,
    poisson_data,
    ratio_data,
    scan_data,
    sign_slopes,
)
from ._store import ANALYSIS_NAME, load_sweep, store_analysis, stored_analysis
from ._theory import MODES, SWEEP_THEORY_FILE, THEORY_VERSION, sweep_theory, walk_order, wkb_actions
from ._types import (
    ANALYSIS_VERSION,
    FB_S_MIN,
    SIGN_KEYS,
    Asymmetry,
    CorrectedFit,
    GroupAnalysis,
    Points,
    SignAnalysis,
    SweepAnalysis,
    TheoryAction,
)

__all__ = ["analyze", "analyze_runs", "stored_analysis", "store_analysis", "load_sweep", "wkb_actions",
           "sweep_theory", "format_table", "LEGEND", "precision_rows", "write_precision_json",
           "SweepAnalysis", "GroupAnalysis", "SignAnalysis", "Points", "CorrectedFit", "TheoryAction",
           "Asymmetry", "Status", "ANALYSIS_NAME", "ANALYSIS_VERSION", "THEORY_VERSION", "SIGN_KEYS",
           "MODES", "SWEEP_THEORY_FILE", "walk_order", "FB_S_MIN",
           "brief", "scan_key", "runs_analysis", "format_runs", "CURVE_TOL", "END_TOL",
           "THEORY_FILE", "on_common_grid", "poisson_grid", "ratio_lam_over_theta", "result_theory",
           "scan_theta_ref", "theory_branch", "theory_curves", "theory_key", "SLOPE_MIN_STEP",
           "SCAN_COLUMNS", "ScanData", "barrier", "corrected_value", "fig2_group", "fig2_zoom",
           "gauss_limit", "line_p_value", "poisson_data", "ratio_data", "scan_data", "sign_slopes"]
