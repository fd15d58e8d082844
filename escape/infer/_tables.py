"""The forward model's WKB actions, tabulated in the inferred parameter (a fit then takes
milliseconds).

For one *setup* (potential, ``alpha``, ``ratio = kappa_2/theta``, ``current = kappa_1``, law) the
action ``S`` depends on the sign ``s`` and on the parameter of the model:

``gaussian``
    ``S = 2 alpha DeltaU`` (no parameter).
``third``
    The third-cumulant truncation of ``K`` with a free ``F3 = kappa_1 kappa_3 / kappa_2^2``
    (1 for Poisson pulses): the Poisson law truncated after ``kappa_3``, with the WKB groups
    ``l = F3 r/I``, current ``I/F3`` (``kappa_2`` unchanged, ``kappa_3`` times ``F3``). The
    truncated ``K`` depends on ``s F3`` only, so one table over ``x = s F3`` serves both signs.
    With ``first_order=True`` the first-order perturbation along the Gaussian path instead,
    ``S = 2 alpha DeltaU - (4 alpha^3/3) x (r^2/I) J`` (:func:`escape.wkb.perturbation_action`).
``all``
    All cumulants of the law: the shape (``back_ratio`` ``q``, ``transmission`` ``tau``), one
    table per sign; for a law without a shape (``poisson``, ``exponential``) ``F3`` through the
    pulse amplitude (amplitudes times ``F3/F3_law``, rate over it: every ``kappa_n`` times
    ``(F3/F3_law)^(n-2)`` with ``kappa_2`` kept), over ``x = s F3`` as for ``third``.

Each table is ``escape.wkb.action`` on a grid, continued outwards from the Gaussian point
(``F3 = 0``, or the middle of the shape's range), and a cubic spline through it; grid points
where no connection exists (the third-cumulant orbit for ``s = -1`` past its end, a pole)
bound the table's domain, beyond which the model is undefined. A JSON cache
(:class:`TableCache`) keeps the tables between runs.
"""

from __future__ import annotations

import bisect
import json
import math
import os
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from ..laws import LAWS

__all__ = ["ActionTable", "Setup", "TableCache", "SHAPE_GRIDS", "F3_MAX", "F3_NODES", "law_f3",
           "shape_name", "build_tables"]

#: Default half-range of the tabulated ``x = s F3`` and its number of nodes (odd, 0 included).
F3_MAX = 2.5
F3_NODES = 11
#: The shapes' grids of the all-cumulant tables.
SHAPE_GRIDS = {"binomial": np.linspace(0.02, 0.9, 12), "bipoisson": np.linspace(0.0, 0.9, 10)}


def law_f3(law: str, shape: float = 0.0) -> float:
    """``F3 = kappa_1 kappa_3 / kappa_2^2`` of a law: ``c_1 c_3 / c_2^2`` (Poisson 1, exponential
    3/2, binomial ``(1 - 2 tau)/(1 - tau)``, bipoisson ``((1 - q)/(1 + q))^2``)."""
    cls = LAWS[law]
    shape = cls.check_shape(shape) if cls.shape_option else 0.0
    return cls.unit_cumulant(1, shape) * cls.unit_cumulant(3, shape) / cls.unit_cumulant(2, shape) ** 2


def shape_name(law: str) -> str:
    """The all-cumulant model's parameter: ``q``, ``tau`` or ``F3``."""
    return {"bipoisson": "q", "binomial": "tau"}.get(law, "F3")


@dataclass(frozen=True)
class Setup:
    """What the action depends on besides the sign and the inferred parameter."""

    potential: object
    alpha: float
    ratio: float
    current: float
    law: str

    @property
    def S_gauss(self) -> float:  # noqa: N802
        return 2.0 * self.alpha * self.potential.delta_U

    def key(self, kind: str, grid) -> str:
        return json.dumps([self.potential.to_dict(), self.alpha, self.ratio, self.current,
                           self.law, kind, [float(g) for g in grid]])

    def params(self, kind: str, sign: int, value: float):
        """The :class:`escape.wkb.WKBParams` and cumulants of a grid node."""
        from ..wkb import WKBParams

        r, i = self.ratio, self.current
        if kind in ("third", "all") and (kind == "third" or self.law in ("poisson", "exponential")):
            law = "poisson" if kind == "third" else self.law
            cls = LAWS[law]
            c1, c2 = cls.unit_cumulant(1, 0.0), cls.unit_cumulant(2, 0.0)
            f = abs(value) / law_f3(law)
            s = 1 if value > 0 else -1
            return WKBParams(self.potential, self.alpha, 1.0 - r, r * c1 / (i * c2) * f, i / f, s,
                             law), ("3" if kind == "third" else "all")
        return WKBParams.from_groups(1.0, r, i, sign=sign, alpha=self.alpha, potential=self.potential,
                                     law=self.law, shape=value), "all"


class ActionTable:
    """``S(value)`` of one setup, model kind and sign (``sign = 0``: a table over ``x = s F3``)."""

    def __init__(self, x, S, S_gauss: float):  # noqa: N803
        x, S = np.asarray(x, float), np.asarray(S, float)
        ok = np.isfinite(S)
        self.x_all, self.S_all = x, S
        self.S_gauss = S_gauss
        self.lo, self.hi = float(x[ok][0]), float(x[ok][-1])
        if ok.sum() < 4:
            raise ValueError(f"the WKB action exists at only {ok.sum()} of {len(x)} nodes in "
                             f"[{x[0]:g}, {x[-1]:g}]: no table")
        self._spline = CubicSpline(x[ok], S[ok])

        self._knots = [float(v) for v in self._spline.x]
        self._coef = self._spline.c.T.tolist()

    def __call__(self, value):
        """``S`` at ``value`` (``nan`` outside the table); a scalar fast path (the fits' inner loop)."""
        if isinstance(value, float):
            if not self.lo <= value <= self.hi:
                return math.nan
            j = min(max(bisect.bisect_right(self._knots, value) - 1, 0), len(self._knots) - 2)
            d = value - self._knots[j]
            c3, c2, c1, c0 = self._coef[j]
            return ((c3 * d + c2) * d + c1) * d + c0
        v = np.asarray(value, float)
        out = self._spline(np.clip(v, self.lo, self.hi))
        return np.where((v >= self.lo) & (v <= self.hi), out, np.nan)

    def derivative(self, value):
        return self._spline(np.clip(value, self.lo, self.hi), 1)


def _solve_grid(setup: Setup, kind: str, sign: int, grid, start: int, *, progress=None) -> np.ndarray:
    """``S`` on ``grid``, continued from node ``start`` outwards (stops a direction at the first
    node without a connection)."""
    from .. import wkb

    S = np.full(len(grid), np.nan)
    for order in (range(start, len(grid)), range(start, -1, -1)):
        guess = None
        for j in order:
            if S[j] == S[j] and j != start:  # the start node: solved in the first pass
                continue
            if kind != "all" or setup.law in ("poisson", "exponential"):
                if grid[j] == 0.0:
                    S[j] = setup.S_gauss
                    continue
            params, cum = setup.params(kind, sign, float(grid[j]))
            res = wkb.action(params, cumulants=cum, guess=guess)
            if progress is not None:
                progress()
            if not res.exists:
                break
            S[j], guess = res.S, res
    return S


class TableCache:
    """Tables by key, optionally kept in a JSON file (``path``; ``None``: memory only)."""

    def __init__(self, path=None):
        self.path, self.data, self.dirty = path, {}, False
        if path is not None and os.path.exists(path):
            try:
                with open(path) as fh:
                    self.data = json.load(fh)
            except (OSError, ValueError) as exc:
                raise ValueError(f"{path}: not a table cache ({exc})") from None
            if not isinstance(self.data, dict):
                raise ValueError(f"{path}: not a table cache")

    def get(self, key):
        v = self.data.get(key)
        return None if v is None else np.array([math.nan if s is None else s for s in v], float)

    def put(self, key, S):
        self.data[key] = [None if not math.isfinite(s) else float(s) for s in S]
        self.dirty = True

    def save(self):
        if self.path is None or not self.dirty:
            return
        tmp = f"{self.path}.tmp-{os.getpid()}"
        with open(tmp, "w") as fh:
            json.dump(self.data, fh, indent=0)
        os.replace(tmp, self.path)
        self.dirty = False


def _grid(kind: str, law: str, f3_max: float, f3_nodes: int):
    if kind == "all" and law in SHAPE_GRIDS:
        g = SHAPE_GRIDS[law]
        return g, len(g) // 2
    if f3_nodes < 5 or f3_nodes % 2 == 0:
        raise ValueError(f"the F3 grid needs an odd number >= 5 of nodes, got {f3_nodes}")
    g = np.linspace(-f3_max, f3_max, f3_nodes)
    return g, f3_nodes // 2


def build_tables(setups, kinds=("third", "all"), *, cache: TableCache | None = None,
                 f3_max: float = F3_MAX, f3_nodes: int = F3_NODES, first_order: bool = False,
                 progress=None) -> dict:
    """The tables ``{(setup, kind, sign): ActionTable}`` (``sign = 0``: over ``x = s F3``).

    ``first_order``: the ``third`` kind from the first-order perturbation (no solve)."""
    from ..wkb import perturbation_J

    cache = TableCache() if cache is None else cache
    out = {}
    for st in setups:
        for kind in kinds:
            grid, start = _grid(kind, st.law, f3_max, f3_nodes)
            signs = (1, -1) if kind == "all" and st.law in SHAPE_GRIDS else (0,)
            for s in signs:
                if kind == "third" and first_order:
                    J = perturbation_J(st.potential, st.alpha)
                    S = st.S_gauss - (4.0 * st.alpha**3 / 3.0) * grid * (st.ratio**2 / st.current) * J
                else:
                    key = st.key(kind, grid) + f"|{s}"
                    S = cache.get(key)
                    if S is None or len(S) != len(grid):
                        S = _solve_grid(st, kind, s, grid, start, progress=progress)
                        cache.put(key, S)
                try:
                    out[(st, kind, s)] = ActionTable(grid, S, st.S_gauss)
                except ValueError as exc:
                    raise ValueError(f"{kind} model at ratio {st.ratio:g}, current {st.current:g}"
                                     f"{'' if not s else f', sign {s:+d}'}: {exc}") from None
    return out
