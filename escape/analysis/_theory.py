"""The WKB theory of a sweep's groups, computed once and kept.

``wkb_actions(problem, chain)`` is the theory of one problem (both cumulant modes, with the
continuation rule of ``escape.wkb.ActionChain``); ``sweep_theory(sweep, order)`` that of every
group and sign of a sweep, in the order the analysis walks the groups (the Poisson scan in
increasing ``1/I``, so that continuation follows it). The result of ``sweep_theory`` depends on
the spec's problems and on the theory's code alone, not on any run, so it is kept in the user's
cache (``escape._cache``, keyed by both): a second analysis of the same spec, of this archive or
of another one, solves nothing.
"""

from __future__ import annotations

import json
from collections.abc import Mapping

from .. import _cache
from .._status import Status

__all__ = ["MODES", "sweep_theory", "wkb_actions"]

#: Cumulant modes of the theory: all cumulants, and the third-cumulant truncation.
MODES = ("all", "3")
_NAN = float("nan")
#: Bump when what ``sweep_theory`` returns changes shape or meaning (a cache key part).
THEORY_VERSION = 1


def wkb_actions(problem, chain=None) -> dict:
    """WKB actions of ``problem`` for both cumulant modes, as plain dicts.

    ``chain``: the ``escape.wkb.ActionChain`` (all cumulants) the caller keeps along a scan of
    nearby problems, or a mapping ``{"all": chain, "3": chain}`` (what the analysis keeps
    along the Poisson scan in increasing ``1/I``, with ``end_at_failure``: the one continuation
    rule of the analysis, the figures' theory curves and ``scripts/wkb_table.py``). Where the
    single-point solve finds no connection, the last orbit of the chain with that sign is
    continued (docs/wkb.md: where that finds the ``s = -1`` branch the solve alone misses).

    Returns
    -------
    dict
        ``{"all": {...}, "3": {...}}``, each with ``S``, ``S_over_dU`` (NaN without a
        solution), ``exists`` and ``status`` (``escape._status.Status``: the solver's code,
        ``CONTINUED`` when found by continuation, ``ERROR`` with the exception in ``detail``).
    """
    from .. import wkb

    chains = chain if isinstance(chain, Mapping) else ({} if chain is None else {"all": chain})
    params = wkb.WKBParams.from_problem(problem)
    out = {}
    for mode in MODES:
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


def _key(entries) -> str:
    # what WKBParams.from_problem takes (the potential and the WKB groups), without importing the
    # solvers: a cache hit loads no SciPy integrator
    rows = [[gid, s, scan, pr.potential.to_dict(), pr.wkb_groups] for gid, s, pr, scan in entries]
    return json.dumps({"v": THEORY_VERSION, "code": _cache.code_digest(), "rows": rows}, sort_keys=True,
                      default=repr)


def sweep_theory(sweep, order) -> dict:
    """``{group id: {sign: wkb_actions(...)}}`` of every group of ``order`` (ids of ``sweep``).

    Each group and sign is solved at its first point of that sign; the groups of ``scan =
    "poisson"`` share one ``ActionChain`` per mode and (potential, alpha), walked in ``order``.
    Taken from the user's cache when the same problems were solved by the same code before.
    """
    entries = _entries(sweep, order)
    key = _key(entries)
    hit = _cache.load("sweep_theory", key)
    if hit is not None:
        return {gid: {int(s): v for s, v in d.items()} for gid, d in hit.items()}
    from .. import wkb  # only to solve (a hit loads no solver)

    chains: dict = {}
    out: dict = {}
    for gid, s, problem, scan in entries:
        ch = {}
        if scan == "poisson":
            ch = chains.setdefault((repr(problem.potential), problem.alpha),
                                   {m: wkb.ActionChain(m, end_at_failure=True) for m in MODES})
        out.setdefault(gid, {})[s] = wkb_actions(problem, ch)
    # a solver's exception may be transient: such a result is returned but not kept
    if all(t["status"] != Status.ERROR for d in out.values() for th in d.values() for t in th.values()):
        _cache.store("sweep_theory", key, {gid: {str(s): v for s, v in d.items()} for gid, d in out.items()})
    return out
