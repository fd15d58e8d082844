"""The WKB theory of a sweep's groups, computed once and kept.

``wkb_actions(problem, chain)`` is the theory of one problem (both cumulant modes, with the
continuation rule of ``escape.wkb.ActionChain``); ``sweep_theory(sweep, order)`` that of every
group and sign of a sweep, in the order the analysis walks the groups (the Poisson scan in
increasing ``1/I``, so that continuation follows it). The result of ``sweep_theory`` depends on
the spec's problems and on the theory's code alone, not on any run, so it is kept in the user's
cache (``escape._cache``, keyed by both): a second analysis of the same spec, of this archive or
of another one, solves nothing. The theory of the paper's specs (``scripts/paper.toml``,
``paper_quick.toml``, ``precision.toml``) is shipped with the package (``SWEEP_THEORY_FILE``,
written by ``scripts/sweep_theory.py``), so that the first analysis on a fresh machine or a wheel
install solves nothing either. ``walk_order(sweep)`` is the order of the groups.
"""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Mapping
from pathlib import Path

from .. import _cache
from .._status import Status

__all__ = ["MODES", "SWEEP_THEORY_FILE", "shipped_entry", "shipped_key", "sweep_theory", "walk_order",
           "wkb_actions"]

#: Cumulant modes of the theory: all cumulants, and the third-cumulant truncation.
MODES = ("all", "3")
_NAN = float("nan")
#: Bump when what ``sweep_theory`` returns changes shape or meaning (a cache key part).
THEORY_VERSION = 1
#: The theory of the paper's sweep specs, shipped with the package (package data, as a wheel
#: install holds it too; ``scripts/sweep_theory.py`` writes it): read first, by ``shipped_key``.
SWEEP_THEORY_FILE = Path(__file__).resolve().parents[1] / "data" / "sweep_theory.json"


def wkb_actions(problem, chain=None, modes=MODES) -> dict:
    """WKB actions of ``problem`` for both cumulant modes, as plain dicts.

    ``chain``: the ``escape.wkb.ActionChain`` (all cumulants) the caller keeps along a scan of
    nearby problems, or a mapping ``{"all": chain, "3": chain}`` (what the analysis keeps
    along the Poisson scan in increasing ``1/I``, with ``end_at_failure``: the one continuation
    rule of the analysis, the figures' theory curves and ``scripts/wkb_table.py``). Where the
    single-point solve finds no connection, the last orbit of the chain with that sign is
    continued (docs/wkb.md: where that finds the ``s = -1`` branch the solve alone misses).

    ``modes``: the cumulant modes to solve (default both, ``MODES``).

    Returns
    -------
    dict
        ``{"all": {...}, "3": {...}}`` (the modes asked), each with ``S``, ``S_over_dU`` (NaN without a
        solution), ``exists`` and ``status`` (``escape._status.Status``: the solver's code,
        ``CONTINUED`` when found by continuation, ``ERROR`` with the exception in ``detail``).
    """
    from .. import wkb

    chains = chain if isinstance(chain, Mapping) else ({} if chain is None else {"all": chain})
    params = wkb.WKBParams.from_problem(problem)
    out = {}
    for mode in modes:
        try:
            r, continued = (chains.get(mode) or wkb.ActionChain(mode)).action(params)
            ok = bool(r.exists)
            status = Status.CONTINUED if continued else Status.of_action(r.status)
            out[mode] = {"S": float(r.S) if ok else _NAN, "S_over_dU": float(r.S_over_dU) if ok else _NAN,
                         "exists": ok, "status": status}
        except Exception as exc:  # noqa: BLE001 - report, don't abort the whole analysis
            out[mode] = {"S": _NAN, "S_over_dU": _NAN, "exists": False,
                         "status": Status.ERROR, "detail": f"{type(exc).__name__}: {exc}"}
    return out


def walk_order(sweep) -> list[str]:
    """The ids of the groups of ``sweep`` that have points, in the order the analysis walks
    them: the Poisson scan's groups first, then the others, each in increasing ``1/I`` of their
    first point (``I = 0`` first; ties in the spec's order), so that continuation along the
    Poisson scan follows it."""

    def order(item):
        gid, g = item
        ref = next((p.problem for p in sweep.points if p.group == gid), None)
        return (g.scan != "poisson", 1.0 / ref.current if ref is not None and ref.current > 0 else 0.0)

    return [gid for gid, _ in sorted(sweep.groups.items(), key=order)
            if any(p.group == gid for p in sweep.points)]


def _entries(sweep, order) -> list:
    """``(group id, sign, problem, scan)`` of every group and sign, in ``order``."""
    out = []
    for gid in order:
        pts = [p for p in sweep.points if p.group == gid]
        for s in (1, -1):
            sp = [p for p in pts if p.problem.sign == s]
            if sp:
                out.append((gid, s, sp[0].problem, sweep.groups[gid].scan))
    return out


def _rows(entries) -> list:
    # what WKBParams.from_problem takes (the potential and the WKB groups), without importing the
    # solvers: a hit loads no SciPy integrator
    return [[gid, s, scan, pr.potential.to_dict(), pr.wkb_groups] for gid, s, pr, scan in entries]


def _key(entries) -> str:
    """The user cache's key: the problems and the theory's code (``escape._cache.code_digest``)."""
    return json.dumps({"v": THEORY_VERSION, "code": _cache.code_digest(), "rows": _rows(entries)},
                      sort_keys=True, default=repr)


def shipped_key(entries) -> str:
    """The key of ``SWEEP_THEORY_FILE``: the problems alone (the file is regenerated, by
    ``scripts/sweep_theory.py``, when the theory's code changes what it holds; a slow test
    compares it with a fresh solve)."""
    return json.dumps({"v": THEORY_VERSION, "rows": _rows(entries)}, sort_keys=True, default=repr)


def _digest(key: str) -> str:
    return hashlib.sha256(key.encode()).hexdigest()[:16]


@functools.cache
def _shipped_file() -> dict:
    try:
        got = json.loads(SWEEP_THEORY_FILE.read_text())
    except (OSError, ValueError):
        return {}
    return got if isinstance(got, dict) else {}


def _from_json(d: Mapping) -> dict:
    """From the JSON of ``_to_json``, in the order a solve gives: signs ``+1`` then ``-1``, modes
    as ``MODES`` (the order of the analysis's output), whatever the order of the file."""
    def modes(t):
        return {m: t[m] for m in sorted(t, key=lambda m: MODES.index(m) if m in MODES else len(MODES))}

    return {gid: {int(s): modes(th[s]) for s in sorted(th, key=lambda k: -int(k))} for gid, th in d.items()}


def _to_json(theory: Mapping) -> dict:
    return {gid: {str(s): v for s, v in th.items()} for gid, th in theory.items()}


def _one(problem, mode) -> dict:
    """The action of one problem and mode, alone (a fresh chain: what ``_solve`` does outside the
    Poisson scan)."""
    return wkb_actions(problem, None, (mode,))[mode]


def _chain(problems, mode) -> list:
    """The actions of ``problems`` (one sign of the Poisson scan, in the analysis's order) along one
    ``ActionChain`` of ``mode`` with ``end_at_failure``."""
    from .. import wkb

    ch = {mode: wkb.ActionChain(mode, end_at_failure=True)}
    return [wkb_actions(p, ch, (mode,))[mode] for p in problems]


def _solve(entries, workers: int | None = 1) -> dict:
    """The theory of ``entries``, solved: each group and sign alone, but along the Poisson scan
    one ``ActionChain`` per mode and (potential, alpha), walked in the entries' order.

    A chain continues a sign from that sign's last orbit only (``ActionChain.last`` and
    ``ended`` are per sign), so each (chain, mode, sign) is a job of its own, and so is each
    other (group, sign, mode): ``workers`` processes solve them at once (``escape._jobs``; 1
    here, one after the other) with the same results.
    """
    from .._jobs import run_jobs

    chains: dict = {}  # (potential, alpha, mode, sign) -> [(gid, problem)]
    singles = []
    for gid, s, problem, scan in entries:
        if scan == "poisson":
            for m in MODES:
                chains.setdefault((repr(problem.potential), problem.alpha, m, s), []).append((gid, problem))
        else:
            singles += [(gid, s, m, problem) for m in MODES]
    jobs = [(_chain, ([p for _, p in rows], k[2])) for k, rows in chains.items()]  # the long ones first
    jobs += [(_one, (p, m)) for _, _, m, p in singles]
    res = run_jobs(jobs, workers)
    got: dict = {}
    for (k, rows), results in zip(chains.items(), res[:len(chains)], strict=True):
        for (gid, _), r in zip(rows, results, strict=True):
            got[gid, k[3], k[2]] = r
    for (gid, s, m, _), r in zip(singles, res[len(chains):], strict=True):
        got[gid, s, m] = r
    out: dict = {}
    for gid, s, _, _ in entries:
        out.setdefault(gid, {})[s] = {m: got[gid, s, m] for m in MODES}
    return out


def sweep_theory(sweep, order, *, shipped: bool = True, cache: bool = True,
                 workers: int | None = None) -> dict:
    """``{group id: {sign: wkb_actions(...)}}`` of every group of ``order`` (ids of ``sweep``).

    Each group and sign is solved at its first point of that sign; the groups of ``scan =
    "poisson"`` share one ``ActionChain`` per mode and (potential, alpha), walked in ``order``.
    Taken, first found first, from the theory shipped with the package (``SWEEP_THEORY_FILE``:
    the paper's specs, so that a fresh install solves nothing for them; ``shipped``), from the
    user's cache (``cache``) when the same problems were solved by the same code before, else
    solved (and kept in the user's cache) by ``workers`` processes (default: every core this
    process may use; ``_solve``).
    """
    entries = _entries(sweep, order)
    if shipped:
        skey = shipped_key(entries)
        hit = _shipped_file().get(_digest(skey))
        if isinstance(hit, Mapping) and hit.get("key") == skey:
            return _from_json(hit["theory"])
    key = _key(entries)
    hit = _cache.load("sweep_theory", key) if cache else None
    if hit is not None:
        return _from_json(hit)
    out = _solve(entries, workers)
    # a solver's exception may be transient: such a result is returned but not kept
    ok = all(t["status"] != Status.ERROR for d in out.values() for th in d.values() for t in th.values())
    if cache and ok:
        _cache.store("sweep_theory", key, _to_json(out))
    return out


def shipped_entry(sweep, order, workers: int | None = None) -> tuple[str, dict]:
    """``(digest, entry)`` of ``sweep``'s theory for ``SWEEP_THEORY_FILE``, solved here (what
    ``scripts/sweep_theory.py`` writes): ``{"key": shipped_key, "sweep": name, "code": the
    theory's code digest, "theory": {group id: {"1"/"-1": wkb_actions}}}``."""
    entries = _entries(sweep, order)
    skey = shipped_key(entries)
    theory = _solve(entries, workers)
    return _digest(skey), {"key": skey, "sweep": sweep.name, "code": _cache.code_digest(),
                           "theory": json.loads(json.dumps(_to_json(theory), allow_nan=True))}
