"""Sweeps: many escape simulations described by one TOML spec, run into one archive.

The package has one private module per job, and this face re-exports its public names:

- ``_spec``: the spec model (``Sweep``, ``SweepPoint``, ``ScanGroup``, ``point_seed``), parsing
  and validation (``parse_spec``, ``load_spec``, ``spec_from_dict``) and writing
  (``build_spec``, ``to_toml``);
- ``_plans``: the scan generators (``ScanPlan`` and the paper's scan families ``fig2_scan``,
  ``ratio_scan``, ``poisson_scan``, ``gauss_scan``) and the paper's specs (``paper_spec``,
  ``paper_quick_spec``);
- ``_cost``: the cost model (``estimate_T``, ``run_cost``, ``gpu_particles``,
  ``estimate_cost``, ``check_feasible``);
- ``_runner``: ``run_sweep``, which runs the points into ``/runs/<point id>`` of one archive
  (in this process or through an executor's shards, with resume).

Writing, validating or costing a spec imports no Warp; only ``run_sweep`` loads the simulator.
The spec format is documented in ``docs/sweeps.md``.
"""

from __future__ import annotations

from ._cost import (
    MAX_RUN_SECONDS,
    THROUGHPUT,
    check_feasible,
    estimate_cost,
    estimate_T,
    gpu_particles,
    run_cost,
    wkb_action,
)
from ._plans import (
    FALLBACK_FACTOR,
    LAM0,
    PAPER_DEFAULTS,
    PAPER_INV_CURRENTS,
    REF_EXPONENT_MAX,
    THETA0,
    ChainedAction,
    ScanPlan,
    fig2_scan,
    gauss_scan,
    paper_quick_spec,
    paper_spec,
    poisson_scan,
    ratio_scan,
)
from ._runner import SweepReport, run_sweep
from ._spec import (
    SPEC_FORMAT,
    ScanGroup,
    Sweep,
    SweepPoint,
    build_spec,
    load_spec,
    parse_spec,
    point_seed,
    spec_from_dict,
    to_toml,
)

__all__ = [
    # the spec model
    "SPEC_FORMAT", "ScanGroup", "SweepPoint", "Sweep", "point_seed", "parse_spec", "load_spec",
    "spec_from_dict", "build_spec", "to_toml",
    # scan plans and the paper's specs
    "ScanPlan", "ChainedAction", "FALLBACK_FACTOR", "REF_EXPONENT_MAX", "THETA0", "LAM0",
    "PAPER_DEFAULTS", "PAPER_INV_CURRENTS", "fig2_scan", "ratio_scan", "poisson_scan", "gauss_scan",
    "paper_spec", "paper_quick_spec",
    # the cost model
    "THROUGHPUT", "MAX_RUN_SECONDS", "wkb_action", "estimate_T", "run_cost", "gpu_particles",
    "estimate_cost", "check_feasible",
    # the runner
    "SweepReport", "run_sweep",
]
