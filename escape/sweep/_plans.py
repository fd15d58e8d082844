"""Scan plans and the paper's specs: the generators that write sweep specs.

A ``ScanPlan`` describes one constrained ``theta`` scan (a group of a spec); its ``generate``
places the points at fixed values of the exponent ``S_s/theta`` for each sign and writes the
group and point tables. ``fig2_scan``, ``ratio_scan``, ``poisson_scan`` and ``gauss_scan`` make
the plans of the paper's scan families; ``paper_spec`` and ``paper_quick_spec`` assemble the
full and the quick reproduction (``docs/sweeps.md`` describes their grids and why).

Writing a spec imports no Warp; the WKB solver is imported only where no ``action`` is given.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..laws import (
    GROUP_FIELDS,
    LAW_FIELDS,
    RAW_FIELDS,
    SHAPE_OPTIONS,
    check_law_options,
    law_class,
    law_field,
)
from ..paper import FIG2_CURRENT, FIG2_RATIO, LAM0, THETA0
from ..problem import DEFAULT_DT, Problem
from ..timescales import DEFAULT_PARTICLES
from ._cost import gpu_particles, run_cost, wkb_action
from ._spec import _potential, _problem, build_spec

#: A scan point without an action (no WKB connection) gets ``FALLBACK_FACTOR`` times the last
#: action found along its scan (same sign) for its ``theta`` grid. An over-estimate is the safe
#: side: the grid then probes smaller exponents ``S/theta`` than planned (``T`` stays in reach,
#: the fit is still in the exponential regime), whereas an under-estimate puts ``T`` out of
#: reach (docs/sweeps.md).
FALLBACK_FACTOR = 2.0

#: A reference point (``theta_ref``) is simulated only where its exponent ``S/theta_ref`` is at
#: most this (beyond it ``T`` is out of reach of a sweep's budget: docs/sweeps.md). Otherwise
#: the group's meta records the exponent as ``ref_skipped_plus/minus``, and the analysis takes
#: ``Gamma_T`` at ``theta_ref`` from the two fits instead of measured times.
REF_EXPONENT_MAX = 12.0

#: Common problem settings of the paper's sweeps: cubic well, alpha = 0.5, the count scheme
#: (the paper's), the package's default time step (docs/dt_study.md), written into the spec so
#: that the spec does not change meaning if the default does.
PAPER_DEFAULTS = {"potential": {"name": "cubic", "a": 0.0093101, "b": 0.4965}, "alpha": 0.5,
                  "dt": DEFAULT_DT, "scheme": "count", "precision": "float32"}

#: 1/I values of the pure-Poisson scan (Fig. 5: "1/I < 5" for panel b, the third cumulant's
#: end near 32, the loss of scaling for s = -1 beyond about 90).
PAPER_INV_CURRENTS = (1.0, 2.0, 3.0, 5.0, 8.0, 12.0, 16.0, 20.0, 25.0, 32.0, 40.0, 50.0, 65.0, 80.0,
                      90.0, 100.0, 120.0)

#: ``problem -> S`` (energy units), or None where unknown.
Action = Callable[[Problem], "float | None"]


class ChainedAction:
    """The WKB action of problems along a scan, as ``ScanPlan.generate``'s ``action``.

    An ``escape.wkb.ActionChain`` (single-point solve, else continuation of the last orbit of
    the same sign), called on problems in scan order (``poisson_scan``: increasing ``1/I``).
    Returns None where neither finds a connection.
    """

    def __init__(self, cumulants="all"):
        self.cumulants = cumulants
        self.chain = None

    def __call__(self, problem: Problem) -> float | None:
        from .. import wkb

        if self.chain is None:
            self.chain = wkb.ActionChain(self.cumulants)
        res, _ = self.chain.action(wkb.WKBParams.from_problem(problem))
        return float(res.S) if res.exists else None


def _tidy(x: float) -> float:
    """Round to 12 significant digits (``0.3 * 0.00042 / 0.0084`` is written as 0.015)."""
    return float(f"{x:.12g}")


def _sign_tag(sign: int) -> str:
    return "p" if sign > 0 else "m"


def _tag(sign: int) -> str:
    return "plus" if sign > 0 else "minus"


@dataclass(frozen=True)
class ScanPlan:
    """One constrained ``theta`` scan at fixed ``(ratio, I)`` and shot-noise law (so fixed
    ``lam/theta``).

    Poisson: along it ``alpha D = (1 - r) theta``, ``lam = (r/I) theta``, ``Lambda = I^2 / (r
    theta)``: the paper's constants ``alpha D/theta``, ``lam Lambda``, ``lam/theta``, ``theta
    Lambda`` stay fixed (its Eqs. 21-22) and only ``theta`` varies. Another law maps the same
    groups through its own cumulants (``escape.laws``: ``lam/theta = r c_1 / (I c_2)``).
    ``generate`` writes the group.

    Attributes
    ----------
    group, scan : str
        Group id and scan name.
    ratio : float
        ``r = kappa_2 / theta`` (Poisson ``lam^2 Lambda / theta``; 0: Gaussian, 1: pure shot
        noise).
    current : float or None
        ``I``; ignored (stored as None) when ``ratio = 0``.
    exponents : tuple of float
        Values of ``S_s/theta`` to place points at, for each sign ``s`` (``S_s`` from
        ``generate``'s ``action``): the grid covers the same range of the exponent for both
        signs, hence of ``log T``, whatever their actions. With ``action = DeltaU`` the grid is
        in ``DeltaU/theta``.
    events : int
        Escapes per point.
    signs : tuple of {+1, -1}
    theta_ref : float, optional
        Reference ``theta``: a point of each sign is added there (``fit`` true only when its
        exponent lies within ``exponents``' range) unless the grid already has it or its
        exponent exceeds ``REF_EXPONENT_MAX`` (recorded as ``meta.ref_skipped_plus/minus``).
    particles : int or "gpu", optional
        Parallel particles of every point; ``"gpu"``: per point, ``gpu_particles`` (the power
        of two nearest to ``events * T_est / min_time`` within ``[2^particles_min_log2, 2^20]``).
    particles_min_log2 : int, optional
        The floor of ``"gpu"`` (default 14). Below ``events * T_est / min_time`` particles the
        start-up rule makes every particle run ``min_time``: the work is ``particles * min_time``,
        more escapes than asked for. A batched sweep (the CUDA default) fills the GPU with many
        points at once, so its points need no floor of their own (``paper_spec``: 12).
    max_steps : int, optional
        Particle-step budget of every point.
    budget_factor : float, optional
        Instead of ``max_steps``: a budget of ``budget_factor`` times the point's estimated cost
        (``run_cost``; a guard against a runaway point whose action the estimate gets wrong).
    min_dU_over_theta, fit_from : float, optional
        Keep the fit window at ``theta <= dU / min_dU_over_theta``: where the exponent
        ``fit_from`` (the first fitted one) would put a point at a larger ``theta`` (a large
        action: ``S/dU > fit_from / min_dU_over_theta``), the sign's whole grid moves to larger
        exponents by the shift that puts it at ``dU/theta = min_dU_over_theta`` (recorded as
        ``meta.exponent_shift_plus/minus``; ``_mark_fit_window`` adds it). Near ``theta = dU``
        ``T`` is no longer ``Z exp(S/theta)`` (docs/results.md, item 4), so a fixed exponent
        window would test the exponential scaling outside its regime.
    problem_fields : mapping, optional
        Other ``Problem`` fields (potential as a dict, alpha, dt, scheme, precision, x_exit),
        written into every point (not the noise: its groups are the plan's, its law ``law``).
    meta : mapping, optional
        Stored in the group's ``meta`` table.
    description : str
    law : str, optional
        The shot-noise law, a name of ``escape.laws.LAWS`` (default ``"poisson"``). Another
        law is written into every point table as ``noise`` with its shape, and into the
        group's ``meta`` (``law`` and the shape); a Poisson plan writes neither.
    back_ratio : float, optional
        Shape of ``law="bipoisson"`` (``q = L_b/L_f`` in ``[0, 1)``), required by it and
        refused for the other laws.
    transmission : float, optional
        Shape of ``law="binomial"`` (``tau`` in ``(0, 1)``), required by it and refused for the
        other laws.
    """

    group: str
    scan: str
    ratio: float
    current: float | None
    exponents: tuple[float, ...]
    events: int
    signs: tuple[int, ...] = (1, -1)
    theta_ref: float | None = None
    particles: int | str | None = None
    particles_min_log2: int = 14
    max_steps: int | None = None
    budget_factor: float | None = None
    min_dU_over_theta: float | None = None
    fit_from: float | None = None
    problem_fields: Mapping = field(default_factory=dict)
    meta: Mapping = field(default_factory=dict)
    description: str = ""
    law: str = "poisson"
    back_ratio: float | None = None
    transmission: float | None = None

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "exponents", tuple(float(e) for e in self.exponents))
        set_(self, "signs", tuple(int(s) for s in self.signs))
        set_(self, "problem_fields", dict(self.problem_fields or {}))
        set_(self, "meta", dict(self.meta or {}))
        if not self.ratio > 0:
            set_(self, "current", None)
        if not self.exponents:
            raise ValueError(f"scan {self.group!r}: no exponents")
        if not (self.particles is None or self.particles == "gpu"
                or (isinstance(self.particles, (int, np.integer)) and not isinstance(self.particles, bool)
                    and self.particles > 0)):
            raise ValueError(f"scan {self.group!r}: particles must be an integer > 0, 'gpu' or None, "
                             f"got {self.particles!r}")
        if self.max_steps is not None and self.budget_factor is not None:
            raise ValueError(f"scan {self.group!r}: give max_steps or budget_factor, not both")
        noise = sorted(set(self.problem_fields) & {*RAW_FIELDS, *GROUP_FIELDS, *LAW_FIELDS, "law"})
        if noise:
            raise ValueError(f"scan {self.group!r}: problem_fields {noise} set the noise: give its groups "
                             "as ratio and current, its law as law=, back_ratio=, transmission=")
        try:
            cls = law_class(self.law, label=law_field)
            check_law_options(cls.name, [k for k in SHAPE_OPTIONS if getattr(self, k) is not None],
                              label=law_field)
        except ValueError as exc:
            raise ValueError(f"scan {self.group!r}: {exc}") from None
        if cls.shape_option is not None:
            try:
                set_(self, cls.shape_option, cls.check_shape(getattr(self, cls.shape_option)))
            except ValueError as exc:
                raise ValueError(f"scan {self.group!r}: law {cls.name!r}: {exc}") from None

    @property
    def shape_fields(self) -> dict:
        """The law's shape as the spec spells it (``{"transmission": 0.3}``; ``{}``: no shape)."""
        opt = law_class(self.law).shape_option
        return {} if opt is None else {opt: getattr(self, opt)}

    @property
    def noise_fields(self) -> dict:
        """What a point table adds for the law: ``noise`` and the shape
        (``{}`` for Poisson, so that Poisson specs are as before the laws)."""
        return {} if self.law == "poisson" else {"noise": self.law, **self.shape_fields}

    def _problem(self, theta: float, sign: int, *, exit_run: bool = True) -> Problem:
        kw = dict(self.problem_fields)
        kw["potential"] = _potential("generator", self.group, kw.get("potential"))
        if not exit_run:
            kw.pop("x_exit", None)
        return Problem.from_groups(theta, self.ratio, self.current, sign=sign, law=self.law,
                                   **self.shape_fields, **kw)

    def _point(self, pid: str, theta: float, sign: int, fit: bool, S: float) -> dict:
        """The point table of one ``theta`` and sign (``S``: the grid's action, for its cost)."""
        d = {"id": pid, "group": self.group, "sign": "+" if sign > 0 else "-", "theta": float(theta),
             "ratio": float(self.ratio)}
        if self.current is not None:
            d["current"] = float(self.current)
        d.update(self.noise_fields)
        d["events"] = int(self.events)
        prob = self._problem(theta, sign)
        n = (gpu_particles(prob, self.events, S, min_log2=self.particles_min_log2) if self.particles == "gpu"
             else self.particles)
        if n is not None:
            d["particles"] = int(n)
        budget = self.max_steps
        if self.budget_factor is not None:
            steps = run_cost(prob, self.events, n or DEFAULT_PARTICLES["cpu"], S)
            budget = int(math.ceil(self.budget_factor * steps))
        if budget is not None:
            d["max_steps"] = int(budget)
        if not fit:
            d["fit"] = False
        d.update(self.problem_fields)
        return d

    def generate(self, action: Action | None = None, fallback: dict | None = None) -> tuple[dict, list[dict]]:
        """The group table and the point tables of the scan, as written into the TOML spec.

        Parameters
        ----------
        action : callable, optional
            ``problem -> S`` (energy units; None: unknown), evaluated once per sign at
            ``theta_ref`` (else ``THETA0``). Default: the all-cumulant WKB action
            (``wkb_action``); where it is unknown, the fallback below.
        fallback : dict, optional
            ``sign -> S`` of the last action found along a family of scans, updated with every
            action found (``poisson_scan`` chains it along increasing ``1/I``); where ``action``
            has no solution the grid uses ``FALLBACK_FACTOR`` times it (an over-estimate;
            without one, ``2 alpha dU``). The source is recorded as
            ``meta.S_grid_plus/minus_source``.

        Returns
        -------
        (dict, list of dict)
        """
        action = action or wkb_action
        lo, hi = min(self.exponents), max(self.exponents)
        g: dict = {"scan": self.scan}
        if self.theta_ref is not None:
            g["theta_ref"] = float(self.theta_ref)
        if self.description:
            g["description"] = self.description
        meta = g["meta"] = {"ratio": float(self.ratio),
                            **({"current": float(self.current)} if self.current is not None else {}),
                            **({"law": self.law, **self.shape_fields} if self.law != "poisson" else {}),
                            **self.meta}
        points: list[dict] = []
        for s in self.signs:
            probe = self._problem(self.theta_ref or THETA0, s, exit_run=False)
            S = action(probe)
            source = "action"
            if S is None or not (S > 0):
                last = (fallback or {}).get(s)
                S = FALLBACK_FACTOR * last if last is not None else 2 * probe.alpha * probe.delta_U
                source = "fallback"
            elif fallback is not None:
                fallback[s] = S
            tag = _tag(s)
            meta[f"S_grid_{tag}"] = float(S)
            meta[f"S_grid_{tag}_source"] = source
            shift = 0.0
            if self.min_dU_over_theta is not None and self.fit_from is not None:
                shift = max(0.0, self.min_dU_over_theta * S / probe.delta_U - self.fit_from)
                if shift > 0:
                    meta[f"exponent_shift_{tag}"] = float(shift)
            thetas = [S / (e + shift) for e in self.exponents]
            for k, th in enumerate(thetas):
                points.append(self._point(f"{self.group}-{_sign_tag(s)}{k:02d}", th, s, True, S))
            tref = self.theta_ref
            if tref is not None and not any(math.isclose(th, tref, rel_tol=1e-9) for th in thetas):
                e_ref = S / tref
                if e_ref <= REF_EXPONENT_MAX:
                    fit = lo + shift - 1e-9 <= e_ref <= hi + shift + 1e-9
                    points.append(self._point(f"{self.group}-{_sign_tag(s)}ref", tref, s, fit, S))
                else:
                    meta[f"ref_skipped_{tag}"] = float(e_ref)
        return g, points


def fig2_scan(*, events: int, exponents: Sequence[float], ratio: float = FIG2_RATIO,
              current: float = FIG2_CURRENT, theta_ref: float | None = THETA0, action: Action | None = None,
              **plan) -> tuple[dict, list]:
    """The Fig. 2 scan: ``T_pm`` against ``1/theta`` at ``r = 0.3``, ``I = 0.015``, both signs.

    ``plan``: further ``ScanPlan`` fields (particles, budget_factor, ...).
    """
    p = ScanPlan("fig2", "fig2", ratio, current, exponents, events, theta_ref=theta_ref,
                 description="Fig. 2: T_pm vs 1/theta at r = 0.3, I = 0.015", **plan)
    g, pts = p.generate(action)
    return {"fig2": g}, pts


def ratio_scan(*, events: int, exponents: Sequence[float],
               ratios: Sequence[float] = tuple(round(0.1 * k, 12) for k in range(11)),
               lam0: float = LAM0, theta0: float = THETA0, gauss_signs: Sequence[int] = (1, -1),
               action: Action | None = None, **plan) -> tuple[dict, list]:
    """The ratio scan of Figs. 3-4: for each ``r`` a constrained scan at ``I = r theta0 / lam0``.

    ``lam/theta = lam0/theta0`` (= 20 for the paper's ``lam0 = 0.0084``, ``theta0 = 0.00042``)
    is the same for every ``r``; ``theta_ref = theta0``. At ``r = 0`` (Gaussian) the signs are
    equivalent; ``gauss_signs`` chooses which are simulated. ``plan``: further ``ScanPlan``
    fields.
    """
    groups, points = {}, []
    for r in ratios:
        r = float(r)
        gid = f"ratio-r{r:.3f}"
        p = ScanPlan(gid, "ratio", r, _tidy(r * theta0 / lam0), exponents, events, theta_ref=theta0,
                     signs=gauss_signs if r == 0 else (1, -1),
                     meta={"lam_over_theta": _tidy(lam0 / theta0)}, **plan)
        groups[gid], pts = p.generate(action)
        points += pts
    return groups, points


def poisson_scan(*, events: int, exponents: Sequence[float], inv_currents: Sequence[float],
                 theta_ref: float = THETA0, action: Action | None = None, **plan) -> tuple[dict, list]:
    """The pure-Poisson scan of Figs. 5-6: for each ``1/I`` a constrained scan at ``r = 1``.

    ``D = 0``, ``lam/theta = 1/I``, ``Lambda theta = I^2``. The default ``action`` is the WKB
    action continued along increasing ``1/I`` (``ChainedAction``); where it fails too, the grid
    uses ``FALLBACK_FACTOR`` times the last action found. ``plan``: further ``ScanPlan`` fields.
    """
    groups, points = {}, []
    fallback: dict = {}
    if action is None:
        action = ChainedAction()
    for inv in sorted(float(v) for v in inv_currents):
        gid = f"poisson-invI{inv:g}"
        p = ScanPlan(gid, "poisson", 1.0, 1.0 / inv, exponents, events, theta_ref=theta_ref,
                     meta={"inv_current": inv}, **plan)
        groups[gid], pts = p.generate(action, fallback)
        points += pts
    return groups, points


def gauss_scan(*, events: int, exponents: Sequence[float], signs: Sequence[int] = (1,),
               theta_ref: float | None = THETA0, group: str = "gauss", action: Action | None = None,
               **plan) -> tuple[dict, list]:
    """A Gaussian constrained scan (``r = 0``): its fitted ``S`` must equal ``2 alpha dU``."""
    p = ScanPlan(group, "gauss", 0.0, None, exponents, events, signs=signs, theta_ref=theta_ref,
                 description="Gaussian limit: S = 2 alpha DeltaU", **plan)
    g, pts = p.generate(action)
    return {group: g}, pts


def _mark_fit_window(spec: dict, group: str, e_min: float) -> None:
    """Set ``fit = false`` on the points of ``group`` whose exponent ``S/theta`` is below ``e_min``
    (``S`` as the generator chose the grid: the group's ``meta.S_grid_*``) plus the sign's
    ``meta.exponent_shift_*``."""
    defaults = spec.get("defaults", {})
    meta = spec["groups"][group]["meta"]
    for p in spec["points"]:
        if p.get("group") != group:
            continue
        prob = _problem("generator", p["id"], {**defaults, **p})
        tag = _tag(prob.sign)
        S = meta[f"S_grid_{tag}"]
        if S / prob.theta < e_min + meta.get(f"exponent_shift_{tag}", 0.0) - 1e-9:
            p["fit"] = False


def paper_spec(*, events: int = 20000, seed: int = 20120417, action: Action | None = None) -> dict:
    """The full reproduction: Fig. 2, ratio (Figs. 3-4) and pure-Poisson (Figs. 5-6) scans.

    ``S_s/theta`` = 2, 3, ..., 8 for every group and sign (Fig. 2: 1 to 8 in steps of 0.5),
    fitted from 4 (the points below show where the scaling ends: docs/sweeps.md), a point of
    each sign at ``theta_ref = THETA0``, ``events`` escapes per point, particles sized for a GPU
    (from 2^12: the batch engine keeps the GPU full with many points at once; a floor of 2^14
    makes the paper's sweep 1.18e13 particle-steps instead of 9.6e12 by the mean escape times
    measured on one H200, 2026-12-24: benchmarks/sweep_work_model.py, docs/sweeps.md) and a
    step budget of 20 times the estimated cost per point. Where ``S_s/dU > 8/3`` the sign's grid
    moves to larger exponents, so that its fitted points keep ``dU/theta >= 1.5``
    (``ScanPlan.min_dU_over_theta``).
    """
    kw = {"action": action, "particles": "gpu", "particles_min_log2": 12, "budget_factor": 20.0,
          "min_dU_over_theta": 1.5, "fit_from": 4.0}
    grid = (2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0)
    fig2 = fig2_scan(events=events, exponents=tuple(np.arange(1.0, 8.01, 0.5)), **kw)
    ratio = ratio_scan(events=events, exponents=grid, **kw)
    poisson = poisson_scan(events=events, exponents=grid, inv_currents=PAPER_INV_CURRENTS, **kw)
    spec = build_spec("paper", seed, [fig2, ratio, poisson], defaults=PAPER_DEFAULTS,
                      description="Full reproduction of Figs. 2-6 (>= 20,000 escapes per point)")
    for gid in spec["groups"]:
        _mark_fit_window(spec, gid, kw["fit_from"])
    return spec


def paper_quick_spec(*, seed: int = 20120417, action: Action | None = None) -> dict:
    """The quick reproduction (the README's example, for a 2-core CPU): small barriers, few
    escapes (docs/sweeps.md).

    - a Gaussian scan (``r = 0``, one sign: they are equivalent) at ``S/theta`` = 5 ... 7 with
      1500 escapes per point: its ``S`` must equal ``2 alpha dU`` (lower barriers bias the
      fitted ``S`` low: ``T`` holds parts that do not grow as ``exp(S/theta)``, the start-up
      lag and the finite-barrier corrections of the prefactor, ``O(theta/S)``);
    - the ratio scan at ``r = 0.3`` (Fig. 2's parameters), 0.6 and 1 and the pure-Poisson scan
      at ``1/I = 2, 8, 32``, both signs, at ``S_s/theta = 2, 3, 4`` plus ``theta_ref = THETA0``,
      1500 escapes per point.

    64 particles per point (so each runs far past the start-up transient).
    """
    kw = {"action": action, "particles": 64}
    gauss = gauss_scan(events=1500, exponents=(5.0, 5.5, 6.0, 6.5, 7.0), theta_ref=None, **kw)
    ratio = ratio_scan(events=1500, exponents=(2.0, 3.0, 4.0), ratios=(0.3, 0.6, 1.0), **kw)
    poisson = poisson_scan(events=1500, exponents=(2.0, 3.0, 4.0), inv_currents=(2.0, 8.0, 32.0), **kw)
    return build_spec("paper_quick", seed, [gauss, ratio, poisson], defaults=PAPER_DEFAULTS,
                      description="Quick reproduction on a 2-core CPU: small barriers, few escapes")
