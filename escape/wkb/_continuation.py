"""Actions along scans of nearby parameters: continuation from orbit to orbit."""

from __future__ import annotations

from ..hamiltonian import parse_cumulants
from ._action import action
from ._params import WKBParams
from ._result import STATUS_NO_CONNECTION, ActionResult


def _interpolate(p0: WKBParams, p1: WKBParams, w: float) -> WKBParams:
    """Groups between two parameter sets (same potential, alpha, sign), weight ``w`` on ``p1``."""
    return p1.replace(gauss_share=(1 - w) * p0.gauss_share + w * p1.gauss_share,
                      lam_over_theta=(1 - w) * p0.lam_over_theta + w * p1.lam_over_theta,
                      current=(1 - w) * p0.current + w * p1.current)


def action_scan(params_list, *, cumulants="all", max_substeps: int = 4, **kwargs) -> list[ActionResult]:
    """Actions along a sequence of nearby parameters (continuation).

    Each solve starts from the previous orbit. If that fails, the step is split (up to
    ``max_substeps`` halvings, parameters interpolated between the last good point and the
    target) before :func:`action` falls back to its own strategy; a failed point does not
    break the chain (the last good orbit is used for the next one).

    Parameters
    ----------
    params_list : sequence of WKBParams
        Same potential, ``alpha`` and sign along the sequence for the sub-steps to apply.
    cumulants : {"all", "3"} or int
    max_substeps : int
    **kwargs
        Passed to :func:`action`.

    Returns
    -------
    list of ActionResult, one per entry.
    """
    out = []
    last = None
    for p in params_list:
        r = None
        if last is not None:
            r = action(p, cumulants=cumulants, guess=last, method="bvp", **kwargs)
            same = (last.params.potential == p.potential and last.params.alpha == p.alpha
                    and last.params.sign == p.sign)
            if not r.exists and same and max_substeps > 0:
                r = continue_by_halving(last, p, cumulants=cumulants, depth=max_substeps, **kwargs)
        if r is None or not r.exists:
            r = action(p, cumulants=cumulants, guess=last, **kwargs)
        out.append(r)
        if r.exists:
            last = r
    return out


class ActionChain:
    """Actions along a scan of nearby parameters taken one at a time, in scan order.

    Each point is solved alone first (:func:`action`); where that finds no connection, the
    last orbit found with the same sign is continued to it (solve_bvp from that orbit, then
    :func:`action_scan`'s step halving). Along the pure-Poisson scan at ``s = -1`` the
    continuation reaches points where the single-point solve fails (``docs/wkb_table.md``).
    Used by the sweep generator and the analysis along the Poisson scan.

    With ``end_at_failure``, a sign's branch ends at its first point without a connection
    (after the solve and the continuation both failed): later points of that sign are not
    solved (a failing continuation is slow) and come back without a connection, method
    ``"skipped"``. The analysis and the figures' theory curves use this, so that they end the
    third-cumulant ``s = -1`` branch (``docs/wkb.md``) the same way.

    With ``start`` (an :class:`ActionResult` that exists), the chain begins as if ``start`` were
    the last point of its sign: a point whose solve fails is continued from that orbit.
    """

    def __init__(self, cumulants="all", *, end_at_failure: bool = False, start: ActionResult | None = None):
        self.cumulants = cumulants
        self.end_at_failure = end_at_failure
        self.last: dict = {}  # sign -> the last ActionResult that exists
        if start is not None:
            if not start.exists:
                raise ValueError("ActionChain(start=...) needs an orbit that exists")
            self.last[start.params.sign] = start
        self.ended: dict = {}  # sign -> the params of the first point without a connection

    def action(self, params: WKBParams) -> tuple[ActionResult, bool]:
        """``(result, continued)``: the action at ``params``, and whether continuation found it."""
        if self.end_at_failure and params.sign in self.ended:
            n = parse_cumulants(self.cumulants)
            return ActionResult.failure(params, "all" if n is None else str(n), STATUS_NO_CONNECTION,
                                        "skipped", detail="past the end of the branch"), False
        res = action(params, cumulants=self.cumulants)
        continued = False
        prev = self.last.get(params.sign)
        if not res.exists and prev is not None:
            # from the last orbit itself (not a fresh solve of its parameters, which fails where
            # that orbit was itself found by continuation, as along s = -1), with
            # action_scan's step halving
            c = action(params, cumulants=self.cumulants, guess=prev, method="bvp")
            if not c.exists:
                c = continue_by_halving(prev, params, cumulants=self.cumulants) or c
            if c.exists:
                res, continued = c, True
        if res.exists:
            self.last[params.sign] = res
        elif prev is not None:
            self.ended.setdefault(params.sign, params)
        return res, continued


def along(params, cumulants="all", *, end_at_failure: bool = False, chain: ActionChain | None = None):
    """The actions of ``params`` taken in order along one :class:`ActionChain`.

    Yields ``(result, continued)`` per point, lazily: a caller that stops iterating solves no
    further point (as the figures' theory curves stop at the end of a connection). The one
    continuation loop of ``escape.analysis.theory_branch``, ``scripts/wkb_table.py`` and
    ``scripts/laws_theory.py``; the analysis (``escape.analysis.sweep_theory``) and the scan
    generator (``escape.sweep.ChainedAction``) keep an :class:`ActionChain` across calls instead,
    one point per call.

    Parameters
    ----------
    params : iterable of WKBParams
        In scan order.
    cumulants : {"all", "3"} or int
    end_at_failure : bool
        As :class:`ActionChain`.
    chain : ActionChain, optional
        A chain to go on with (its own cumulants and ``end_at_failure``; the two above are then
        ignored).
    """
    if chain is None:
        chain = ActionChain(cumulants, end_at_failure=end_at_failure)
    for p in params:
        yield chain.action(p)


def continue_by_halving(last: ActionResult, target: WKBParams, *, cumulants="all", depth: int = 4,
                        **kwargs) -> ActionResult | None:
    """Continue the orbit ``last`` to ``target``, halving the step until solve_bvp follows.

    Parameters
    ----------
    last : ActionResult
        An orbit that exists (same potential, ``alpha`` and sign as ``target``).
    target : WKBParams
    cumulants : {"all", "3"} or int
    depth : int
        The continuation gives up after ``3 depth`` failed steps.
    **kwargs
        Passed to :func:`action`.

    Returns
    -------
    ActionResult or None
        The action at ``target``; ``None`` when the continuation gave up.
    """
    w_done, w_step, cur = 0.0, 0.5, last
    n_fail = 0
    while w_done < 1.0:
        w = min(1.0, w_done + w_step)
        p = target if w == 1.0 else _interpolate(last.params, target, w)
        r = action(p, cumulants=cumulants, guess=cur, method="bvp", **kwargs)
        if r.exists:
            cur, w_done = r, w
            w_step = min(2.0 * w_step, 1.0 - w_done) if w_done < 1.0 else w_step
        else:
            n_fail += 1
            w_step *= 0.5
            if n_fail > 3 * depth:
                return None
    return cur

