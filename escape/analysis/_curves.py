"""The WKB theory curves of the figures: ``S/DeltaU`` along the ratio scan and the pure-Poisson
scan, both signs, all cumulants and third cumulant, on adaptive grids (``theory_branch``,
``theory_curves``; ``result_theory``: the curves of an analysis result).

Where they come from, first found first: the curves shipped with the package
(``escape/data/theory_curves.json``, ``THEORY_FILE``, package data that a wheel install holds
too; ``scripts/theory_curves.py`` writes it) when its key matches; the user's cache
(``escape._cache``, keyed by the curves' arguments and the theory's code); else they are solved
and kept there."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np

from .. import _cache
from ..paper import LAM_OVER_THETA0, POISSON_TOP, THETA0
from ..potential import Cubic
from ._types import SIGN_KEYS

__all__ = ["CURVE_TOL", "END_TOL", "THEORY_FILE", "POISSON_TOP", "theory_branch", "theory_curves",
           "theory_key", "poisson_grid", "on_common_grid", "result_theory", "scan_theta_ref",
           "ratio_lam_over_theta"]

_NAN = float("nan")

#: Adaptive theory grids: a midpoint is added where ``S/DeltaU`` departs from the chord of its
#: interval by more than ``CURVE_TOL`` (about a tenth of a line width on the figures); the end
#: of a connection is located by bisection to ``END_TOL`` in the scan variable.
CURVE_TOL = 2e-3
END_TOL = 0.01
#: The theory curves shipped with the package (package data; ``scripts/theory_curves.py`` writes
#: it); used when its key matches, so that the figures need no WKB solve.
THEORY_FILE = Path(__file__).resolve().parents[1] / "data" / "theory_curves.json"


def _params_of(kind, theta, alpha, potential, lam_over_theta):
    from .. import wkb
    from ..laws import Poisson

    def make(x, s):
        if kind == "ratio":
            return wkb.WKBParams.from_groups(theta, x, Poisson.current_from(x, lam_over_theta), sign=s,
                                             alpha=alpha, potential=potential)
        return wkb.WKBParams.from_groups(theta, 1.0, 1.0 / x, sign=s, alpha=alpha, potential=potential)

    return make


def theory_branch(make, xs, sign: int, mode: str, *, tol: float = CURVE_TOL, end_tol: float = END_TOL,
                  max_points: int = 400) -> dict:
    """One theory curve ``S/DeltaU(x)`` of one sign and cumulant mode, by ``wkb.ActionChain``.

    The base grid ``xs`` is taken in increasing order with one chain (each point solved alone,
    and where that finds no connection the last orbit is continued to it: the rule of the
    analysis and of ``scripts/wkb_table.py``). Then, with the same rule seeded by the left
    neighbour's orbit (the nearest orbit below in the scan), (i) an interval between two
    solved points is halved while the
    midpoint's ``S/DeltaU`` is more than ``tol`` off the chord, and (ii) the interval between
    the last solved point and the first unsolved one is marched through in steps of
    ``10 end_tol``, then ``end_tol`` (a failing continuation costs far more than a solved
    point, so two failures instead of a bisection's five): the end of the connection, to
    ``end_tol``. Points of the base grid past a located end are not solved (the chain ends the
    branch at its first failure, ``end_at_failure``); they are NaN.

    Returns
    -------
    dict
        ``{"x": [...], "S": [...]}`` (``S/DeltaU``, NaN where no connection; sorted by ``x``),
        ``"end"``: ``[last x solved, first x unsolved]`` or None when the branch has no end.
    """
    from .. import wkb

    xs = sorted(float(x) for x in xs)
    pts: dict = {}  # x -> ActionResult (exists) or None (no connection)

    def seeded(x, prev):
        r, _ = wkb.ActionChain(mode, start=prev).action(make(x, sign))
        return r if r.exists else None

    chain = wkb.ActionChain(mode, end_at_failure=True)
    end = None
    base = wkb.along((make(x, sign) for x in xs), chain=chain)  # lazily: solved as the loop asks
    for i, (x, (r, _)) in enumerate(zip(xs, base, strict=True)):
        pts[x] = r if r.exists else None
        if pts[x] is None and i > 0 and pts[xs[i - 1]] is not None:
            lo, hi = xs[i - 1], x
            for step in (10 * end_tol, end_tol):  # march: a failure costs far more than a success
                k, prev = 1, pts[lo]
                while lo + k * step < hi - 1e-9 * step:
                    xk = round(lo + k * step, 10)
                    pts[xk] = prev = seeded(xk, prev)
                    if prev is None:
                        hi = xk
                        break
                    k += 1
                lo = max(p for p in pts if p < hi and pts[p] is not None)
            end = [lo, hi]
            break
    # refinement where the curve bends
    stack = [(a, b) for a, b in zip(sorted(pts)[:-1], sorted(pts)[1:], strict=True)]
    while stack and len(pts) < max_points:
        a, b = stack.pop()
        if pts[a] is None or pts[b] is None or b - a <= end_tol:
            continue
        mid = 0.5 * (a + b)
        r = seeded(mid, pts[a])
        pts[mid] = r
        if r is None:
            continue
        chord = 0.5 * (pts[a].S_over_dU + pts[b].S_over_dU)
        if abs(r.S_over_dU - chord) > tol:
            stack += [(a, mid), (mid, b)]
    grid = sorted(set(pts) | set(xs))
    S = [float(pts[x].S_over_dU) if pts.get(x) is not None else _NAN for x in grid]  # noqa: N806
    return {"x": grid, "S": S, "end": end}


def theory_curves(
    kind: str,
    xs,
    *,
    theta: float,
    alpha: float = 0.5,
    potential=None,
    lam_over_theta: float = LAM_OVER_THETA0,
    cache: Path | None = None,
    tol: float = CURVE_TOL,
    end_tol: float = END_TOL,
    stats: dict | None = None,
    workers: int = 1,
) -> dict:
    """WKB actions along the ratio scan (``kind="ratio"``, ``xs`` = r) or the pure-Poisson scan
    (``kind="poisson"``, ``xs`` = 1/I), both signs, all cumulants and third cumulant, each on
    its own adaptive grid (``theory_branch``: ``wkb.ActionChain``, refinement where ``S``
    bends, the end of a connection bisected to ``end_tol``).

    Ratio scan: ``I = r / lam_over_theta`` (so ``lam/theta`` fixed). ``theta`` drops out of
    ``S`` (it only has to be valid). The package's ``THEORY_FILE`` is read first; then
    ``cache``: None (default) for the user's cache (``escape._cache``, keyed by ``theory_key``
    and the theory's code), or a JSON file of earlier results keyed by the digest of
    ``theory_key`` (read, then written with this one added: what ``scripts/theory_curves.py``
    makes ``THEORY_FILE`` from). ``stats``: if given, ``stats["solved"]`` counts
    the curves computed here (0 when every curve came from a cache). ``workers``: processes
    for the four curves.

    Returns
    -------
    dict
        ``{"plus_all": {"x", "S", "end"}, "plus_3": ..., "minus_all": ..., "minus_3": ...,
        "key": digest}``.
    """
    potential = potential or Cubic()
    xs = [float(x) for x in xs]
    key = theory_key(kind, xs, alpha=alpha, potential=potential, lam_over_theta=lam_over_theta, tol=tol,
                     end_tol=end_tol)
    digest = hashlib.sha256(key.encode()).hexdigest()[:16]
    if stats is not None:
        stats.setdefault("solved", 0)
    store = {}
    for path in (THEORY_FILE, cache):
        got = _read_json(path)
        if path == cache:
            store = got
        if digest in got:
            return _curves_from_json(got[digest], digest)
    user_key = json.dumps({"curves": key, "code": _cache.code_digest()})
    if cache is None:
        hit = _cache.load("theory_curves", user_key)
        if hit is not None:
            return _curves_from_json(hit, digest)
    jobs = [(kind, theta, alpha, potential.to_dict(), lam_over_theta, xs, s, mode, tol, end_tol)
            for s in SIGN_KEYS for mode in ("all", "3")]
    if workers > 1:
        import multiprocessing

        with multiprocessing.get_context("spawn").Pool(min(workers, len(jobs))) as pool:
            branches = pool.map(_branch_job, jobs)
    else:
        branches = [_branch_job(j) for j in jobs]
    out: dict = {f"{SIGN_KEYS[j[6]]}_{j[7]}": b for j, b in zip(jobs, branches, strict=True)}
    if stats is not None:
        stats["solved"] += len(jobs)
    if cache is None:
        _cache.store("theory_curves", user_key, out)
    else:
        store[digest] = dict(out, args=json.loads(key))
        try:
            Path(cache).write_text(json.dumps(store, allow_nan=True))
        except OSError:
            pass
    return _curves_from_json(out, digest)


def _read_json(path) -> dict:
    """The mapping in the JSON file ``path``; empty where there is none or it cannot be read."""
    if path is None or not Path(path).is_file():
        return {}
    try:
        got = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return {}
    return got if isinstance(got, dict) else {}


def theory_key(kind, xs, *, alpha, potential, lam_over_theta, tol, end_tol) -> str:
    """The cache key of ``theory_curves``: every argument that ``S/DeltaU`` depends on.
    ``theta`` drops out of ``S`` (``wkb.WKBParams.from_groups``) and ``lam_over_theta`` of the
    Poisson scan's, so neither is in the key of a scan that does not use it."""
    return json.dumps([kind, [float(x) for x in xs], alpha, potential.to_dict(),
                       lam_over_theta if kind == "ratio" else None, tol, end_tol], sort_keys=True)


def _branch_job(job) -> dict:
    from ..potential import potential_from_dict

    kind, theta, alpha, pot, lot, xs, s, mode, tol, end_tol = job
    make = _params_of(kind, theta, alpha, potential_from_dict(pot), lot)
    return theory_branch(make, xs, s, mode, tol=tol, end_tol=end_tol)


def _curves_from_json(d: dict, digest: str) -> dict:
    out = {"key": digest}
    for k, v in d.items():
        if k == "args":
            continue
        out[k] = {"x": np.asarray(v["x"], float), "S": np.asarray(v["S"], float), "end": v.get("end")}
    return out


def on_common_grid(curves: dict, a: str, b: str):
    """``x, S_a, S_b`` on the union of the two curves' grids (linear interpolation inside each
    curve's solved range, NaN outside)."""
    x = np.union1d(curves[a]["x"], curves[b]["x"])

    def interp(k):
        xx, ss = curves[k]["x"], curves[k]["S"]
        ok = np.isfinite(ss)
        if ok.sum() < 2:
            return np.full_like(x, _NAN)
        y = np.interp(x, xx[ok], ss[ok])
        y[(x < xx[ok].min()) | (x > xx[ok].max())] = _NAN
        return y

    return x, interp(a), interp(b)


def poisson_grid(top: float, curve_points: int = 21) -> np.ndarray:
    """Base grid of the Poisson-scan theory: ``1/I`` = 1..10 in steps of 1, then
    ``curve_points`` points up to ``top`` (refined by ``theory_branch``)."""
    xs = np.concatenate([np.arange(1.0, 10.0), np.linspace(10.0, top, max(curve_points, 4))])
    return np.unique(np.round(xs, 10))


# ==================================================================================== of a result
def scan_theta_ref(result, scans, default: float = THETA0) -> float:
    """The first finite ``theta_ref`` of the groups of ``scans`` in an analysis result
    (``SweepAnalysis``), else ``default`` (the paper's)."""
    for g in result.of_scans(scans):
        t = g.theta_ref
        if t is not None and math.isfinite(t):
            return float(t)
    return default


def ratio_lam_over_theta(result, default: float = LAM_OVER_THETA0) -> float:
    """``lambda/theta`` of the ratio scan, to 12 digits: the groups' value is ``r/I`` in floating
    point (20.000000000000004 for r = 0.3), and the theory cache is keyed by it."""
    for g in result.of_scans(("ratio",)):
        if g.ratio > 0:
            return float(f"{g.lam_over_theta:.12g}")
    return default


def _poisson_inv_currents(result) -> list[float]:
    """``1/I`` of the Poisson-scan groups with a straight line of either sign."""
    return [g.inv_current for g in result.of_scans(("poisson",))
            if any(math.isfinite(b.line_S_over_dU()[0]) for _, b in g.signs())]


def result_theory(result, *, curve_points: int = 21, cache=None, stats=None, workers: int = 1) -> dict:
    """The theory curves of Figs. 3-6 for an analysis result: ``{"ratio": curves, "poisson":
    curves, "theta_ratio", "theta_poisson"}`` (``theory_curves``; ``r`` = 0..1 in
    ``curve_points`` steps, ``1/I`` on ``poisson_grid`` up to ``max(POISSON_TOP, 1.1 max(1/I))``,
    so that every sweep with the paper's ``theta_ref`` and ``alpha`` reads the same cached
    curves)."""
    alpha = next((g.alpha for g in result.groups.values()), 0.5)
    th_r, th_p = scan_theta_ref(result, ("ratio",)), scan_theta_ref(result, ("poisson",))
    rs = np.linspace(0.0, 1.0, max(curve_points, 2))
    curves_r = theory_curves("ratio", rs, theta=th_r, alpha=alpha,
                             lam_over_theta=ratio_lam_over_theta(result), cache=cache, stats=stats,
                             workers=workers)
    inv = _poisson_inv_currents(result)
    top = max(POISSON_TOP, float(max(inv)) * 1.1 if inv else POISSON_TOP)
    curves_p = theory_curves("poisson", poisson_grid(top, curve_points), theta=th_p, alpha=alpha, cache=cache,
                             stats=stats, workers=workers)
    return {"ratio": curves_r, "poisson": curves_p, "theta_ratio": th_r, "theta_poisson": th_p}
