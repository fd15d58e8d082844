"""The driver: :func:`action` (``"auto"``, ``"bvp"``, ``"shoot"``) and :func:`gmam_action`."""

from __future__ import annotations

import math

import numpy as np

from ..hamiltonian import parse_cumulants
from . import _gmam
from . import _result as _status
from ._bvp import _bvp_continuation, _solve_bvp
from ._orbits import gaussian_orbit
from ._params import WKBParams
from ._result import MESSAGES, ActionResult, check_orbit, near_pole, result_from
from ._shoot import _shoot


def action(params: WKBParams, *, cumulants="all", guess=None, method: str = "auto",
           delta: float = 1e-4, tol: float = 1e-8, max_nodes: int = 20000,
           gmam_nodes: int = 200) -> ActionResult:
    """WKB action of the escape for the given groups.

    Parameters
    ----------
    params : WKBParams
    cumulants : {"all", "3"} or int
        All cumulants of the shot noise, or the truncation after the ``N``-th.
    guess : ActionResult or (t, z) or None
        A nearby orbit (continuation): ``t`` shape (m,), ``z`` shape (4, m). Default: the
        Gaussian escape path.
    method : {"auto", "bvp", "shoot", "gmam"}
        ``"gmam"``: geometric minimum action method (:func:`gmam_action`).
        ``"bvp"``: solve_bvp, with continuation from the Gaussian limit if the first attempt
        fails. ``"shoot"``: shooting only (needs a focus at the well bottom,
        ``alpha < 2 omega_0``). ``"auto"``: solve_bvp from the guess; if that fails, shooting
        decides whether a connection exists (and its orbit seeds a final solve_bvp); if
        shooting cannot decide, continuation with solve_bvp.
    delta : float
        End distances of the BVP orbit from the fixed points, relative to ``x_max - x_min``
        (the tails beyond make the error ``O(delta^3)``).
    tol : float
        ``solve_bvp`` tolerance (relative residual of the collocation).
    max_nodes : int
    gmam_nodes : int
        ``"gmam"`` only: number of path segments ``N`` (even, >= 20).

    Returns
    -------
    ActionResult
        Never raises for a missing connection: ``exists=False``, ``S = nan`` and ``status``
        (:data:`~escape.wkb.STATUS_POLE` where no connection was found and orbits of the
        shooting scan ran into the pole of the exponential law's ``K``; ``"auto"`` then tries
        the continuation from the Gaussian limit before it says so).
    """
    if method == "gmam":
        return gmam_action(params, cumulants=cumulants, guess=guess, n_nodes=gmam_nodes)
    ham = params.hamiltonian(cumulants)
    n = parse_cumulants(cumulants)
    label = "all" if n is None else str(n)
    if method not in ("auto", "bvp", "shoot"):
        raise ValueError(f"method must be 'auto', 'bvp', 'shoot' or 'gmam', got {method!r}")
    kw = {"delta": delta, "tol": tol, "max_nodes": max_nodes}

    def bvp_from(orbit):
        ok, out = _solve_bvp(params, ham, orbit, **kw)
        if ok and not check_orbit(params, ham, out):
            return out
        return None

    if method != "shoot":
        g = _as_orbit(guess)
        if g is None:
            g = gaussian_orbit(params.potential, params.alpha, q=params.q)
        out = bvp_from(g)
        if out is not None:
            return result_from(params, label, ham, out, "bvp")
        if method == "bvp":
            out = _bvp_continuation(params, label, **kw)
            if out is not None:
                return result_from(params, label, ham, out, "bvp")
            if all(map(math.isinf, ham.noise.p_domain())):
                return ActionResult.failure(params, label, _status.STATUS_BVP_FAILED, "bvp")
            # a law with a pole: shooting tells whether the orbits run into it
            sh, info = _shoot(params, ham)
            return _pole_failure(params, label, info if sh is None else {}, _status.STATUS_BVP_FAILED, "bvp")
    out, info = _shoot(params, ham)
    if isinstance(out, dict):
        if method == "auto":
            polished = bvp_from((out["t"], out["z"]))
            if polished is not None:
                polished["info"]["shoot_S"] = out["S"]
                return result_from(params, label, ham, polished, "bvp")
        return result_from(params, label, ham, out, "shoot")
    if out is None:
        if info.get("pole_orbits") and method == "auto":
            # orbits that end at the pole leave the scan's classes incomplete: continue as well
            cont = _bvp_continuation(params, label, **kw)
            if cont is not None:
                return result_from(params, label, ham, cont, "bvp")
        return _pole_failure(params, label, info, _status.STATUS_NO_CONNECTION, "shoot")
    if method == "auto":
        cont = _bvp_continuation(params, label, **kw)
        if cont is not None:
            return result_from(params, label, ham, cont, "bvp")
        return ActionResult.failure(params, label, _status.STATUS_BVP_FAILED, "bvp", info)
    return ActionResult.failure(params, label, _status.STATUS_SHOOT_FAILED, "shoot", info,
                    info.get("shoot_note", ""))


def _pole_failure(params, label, info, status, method, detail=""):
    """No connection: the failure ``status``, or :data:`STATUS_POLE` where orbits of the shooting
    scan (``info``) ended at the pole of ``K``."""
    n = info.get("pole_orbits", 0)
    if n:
        return ActionResult.failure(params, label, _status.STATUS_POLE, method, info,
                                    f"{n} of {info['n_scan']} orbits of the shooting scan reach it")
    return ActionResult.failure(params, label, status, method, info, detail)



#: ``max |H| / Hamiltonian.scale()`` allowed on a GMAM path (its ``H`` is a discretisation
#: residual, O(1/N^2), far below this bound at the default ``N``).
GMAM_H_TOL = 1e-2


def gmam_levels(n_nodes: int) -> list[int]:
    """The resolution ladder of :func:`gmam_action`: ``[N/4, N/2, N]`` where ``N/4 >= 50``
    (integer), else ``[N/2, N]``."""
    if n_nodes % 4 == 0 and n_nodes // 4 >= 50:
        return [n_nodes // 4, n_nodes // 2, n_nodes]
    return [n_nodes // 2, n_nodes]


def gmam_action(params: WKBParams, *, cumulants="all", guess=None, n_nodes: int = 200,
                tol: float = 1e-11) -> ActionResult:
    """The action by the geometric minimum action method (the path minimisation of ``_gmam``).

    Minimises the discretised geometric action on the ladder :func:`gmam_levels` (``N/4``
    where ``N >= 200``, ``N/2``, ``N`` segments; each level starts on the previous one's path,
    joined to the well bottom along the linearised escape path) and Richardson-extrapolates
    the second-order error: ``S = S_N + (S_N - S_{N/2})/3``. Without a guess the coarsest
    level is solved from several starts (the Gaussian escape path; where the noise force is
    bounded or that start fails, also the slow arc of height 0.05; the slower arc 0.01 where
    neither ends inside the force cut) and the
    least action inside the force cut is refined: at pure shot noise, ``s = -1``, near the
    force bound the starts end in different local minima, and a start solved at ``N/2`` or
    ``N`` directly ends in a higher one than at ``N/4`` (measured at 1/I = 92, docs/wkb.md).

    Parameters
    ----------
    params : WKBParams
    cumulants : {"all", "3"} or int
    guess : ActionResult or (t, z) or (X, Y) or None
        Initial path: an orbit (``z`` shape (4, m), its ``x, y`` rows are used), a path ``(X,
        Y)`` of shape (m,) each, or ``None``: the starts above (the Gaussian path's force
        ``2 alpha y`` may exceed the bound ``I`` of pure shot noise at ``s = -1``; the continued
        action of :meth:`escape.wkb.GMAMPath.segments` applies there).
    n_nodes : int
        ``N`` (even, >= 20).
    tol : float
        Relative change of ``S`` at which the minimisation stops.

    Returns
    -------
    ActionResult
        ``method="gmam"``; ``t, x, y, px, py`` at the interior nodes of the ``N`` path
        (``p_y`` from the inner Legendre problem, ``p_x`` from Hamilton's ``p_y'`` equation),
        ``H_max`` on them; ``info``: ``levels`` and ``S_levels`` (the un-extrapolated actions of
        the ladder), ``S_N``, ``S_N2``, ``S_N4`` (the same, as scalars), ``err_N`` (the estimated error of
        ``S_N``, ``|S_N - S_{N/2}|/3``), ``err`` (the estimated error of the returned ``S``: the
        change of the extrapolated action between the last two pairs of levels where there are
        three levels, else ``err_N``; at least ``1e-7 S``, the stopping rule's spread),
        ``start`` (the start refined) and ``starts`` (each start's coarsest-level action,
        ``nan`` where it failed or crossed the force cut), ``T`` (duration of the path),
        ``dt_max_interior`` (longest segment time away from the ends: a path that lingers at
        another fixed point is a chain of connections), ``outer``/``outer_coarse``,
        ``stop``/``stop_coarse`` (which stopping rule of :func:`escape.wkb.gmam_path` ended the
        ``N``/``N/2`` level: ``"nodes"`` or ``"action"``), ``spread``/``spread_coarse``
        (relative spread of ``S`` over the last rounds), ``bound_segments`` (segments beyond the
        force cut, last two levels; non-zero is a failure) and ``force_margin`` (smallest
        relative distance of the ``N`` path's noise force to the bound), ``S_lower`` (only
        where ``bound_segments > 0``, with ``exists = False``: the extrapolated continued
        action, a lower bound of the local minimum of the true action near the path).
    """
    n = parse_cumulants(cumulants)
    label = "all" if n is None else str(n)
    if isinstance(n_nodes, bool) or int(n_nodes) != n_nodes or n_nodes < 20 or n_nodes % 2:
        raise ValueError(f"gmam_nodes must be an even integer >= 20, got {n_nodes!r}")
    ham = params.hamiltonian(cumulants)
    if guess is None:
        starts = {"gaussian": gaussian_orbit(params.potential, params.alpha, q=params.q)[1][:2]}
    elif isinstance(guess, ActionResult):
        if not guess.exists:
            return ActionResult.failure(params, label, _status.STATUS_GMAM_FAILED, "gmam",
                                        detail="guess has no orbit")
        starts = {"guess": (guess.x, guess.y)}
    else:
        a, b = (np.asarray(v, float) for v in guess)
        starts = {"guess": (b[0], b[1]) if b.ndim == 2 else (a, b)}
    levels = gmam_levels(int(n_nodes))
    info = {"n_nodes": int(n_nodes), "levels": levels, "starts": {}}
    runs = {}
    queue = list(starts.items())
    bounded = not all(map(math.isinf, ham.noise.dK_range()))
    while queue:
        name, path = queue.pop(0)
        r = _gmam.gmam_path(ham, path, n_nodes=levels[0], tol=tol)
        runs[name] = r
        inside = r["ok"] and r["path"].bound_segments() == 0
        info["starts"][name] = r["S"] / params.delta_U if inside else math.nan
        if name == "gaussian" and (bounded or not math.isfinite(info["starts"][name])):
            # A bounded noise force (pure shot noise at s = -1): local minima (docs/wkb.md).
            queue.append(("arc 0.05", _gmam.initial_arc(ham, height=0.05)))
        elif name == "arc 0.05" and not any(map(math.isfinite, info["starts"].values())):
            queue.append(("arc 0.01", _gmam.initial_arc(ham, height=0.01)))  # a slower arc
    good = [k for k in runs if runs[k]["ok"]]
    if not good:
        return ActionResult.failure(params, label, _status.STATUS_GMAM_FAILED, "gmam", info,
                                    f"N = {levels[0]}: {runs[next(iter(runs))]['why']}")
    # The least action inside the force cut; failing that, the least continued action (it
    # ends as a failure with S_lower below).
    inside = [k for k in good if math.isfinite(info["starts"][k])]
    info["start"] = min(inside or good, key=lambda k: runs[k]["S"])
    ladder = [runs[info["start"]]]
    for level in levels[1:]:
        prev = ladder[-1]
        r = _gmam.gmam_path(ham, (prev["X"], prev["Y"]), n_nodes=level, tol=tol)
        if not r["ok"]:
            info["outer"] = r["outer"]
            return ActionResult.failure(params, label, _status.STATUS_GMAM_FAILED, "gmam", info,
                                        f"N = {level}: {r['why']}")
        ladder.append(r)
    coarse, fine = ladder[-2], ladder[-1]
    info.update(outer_coarse=coarse["outer"], outer=fine["outer"], stop_coarse=coarse["stop"],
                stop=fine["stop"], spread_coarse=coarse["spread"], spread=fine["spread"])
    Sl = [float(r["S"]) for r in ladder]
    c = 2**_gmam.ORDER - 1
    S_N, S_N2 = Sl[-1], Sl[-2]
    S = S_N + (S_N - S_N2) / c
    err_N = abs(S_N - S_N2) / c
    # Richardson's own error: the change of the extrapolated action from (N/4, N/2) to
    # (N/2, N) (its error is of higher order, so this bounds it where the sequence is
    # asymptotic), not below the stopping rule's spread.
    err = abs(S - (S_N2 + (S_N2 - Sl[-3]) / c)) if len(Sl) > 2 else err_N
    err = max(err, _gmam.S_TOL * abs(S))
    t, z = fine["path"].orbit()
    dt = fine["path"].segments()[0]
    k = max(2, n_nodes // 10)
    if len(Sl) > 2:
        info["S_N4"] = Sl[-3]
    info.update(S_levels=Sl, S_N=S_N, S_N2=S_N2, err_N=err_N, err=err, T=float(np.sum(dt)),
                dt_max_interior=float(np.max(dt[k:-k])), r0=fine["r0"],
                bound_segments=fine["path"].bound_segments() + coarse["path"].bound_segments(),
                force_margin=fine["path"].force_margin())
    Hmax = float(np.max(np.abs(ham.H(z))))
    if near_pole(ham, z[3]):
        return ActionResult.failure(params, label, _status.STATUS_POLE, "gmam", info,
                                    "the minimising path's p_y reaches it")
    if info["bound_segments"]:
        # The minimiser of the continued action presses on the force bound (no pulses): it is
        # not a minimiser of the true action (see escape.wkb.GMAMPath.segments). Its action
        # is a lower bound: the continued L lies below the true one (infinite past the bound),
        # so no path near it has a smaller true action (up to the discretisation error).
        info["S_lower"] = S
        return ActionResult.failure(params, label, _status.STATUS_GMAM_FAILED, "gmam", info,
                        f"{info['bound_segments']} segments at the noise-force bound "
                        f"(within {_gmam.BOUND_EPS:g} of the end of the range of K'); the continued "
                        f"action, a lower bound, is S/DeltaU = {S / params.delta_U:.6f}")
    if not (S > 0 and math.isfinite(S)):
        return ActionResult.failure(params, label, _status.STATUS_CHECKS, "gmam", info,
                                    f"S = {S!r} is not a positive barrier")
    if Hmax > GMAM_H_TOL * ham.scale():
        return ActionResult.failure(params, label, _status.STATUS_CHECKS, "gmam", info,
                                    f"max|H| = {Hmax:.2e} on the path, more than {GMAM_H_TOL} of the scale")
    ok = _status.STATUS_OK
    return ActionResult(S, S / params.delta_U, True, ok, MESSAGES[ok], Hmax, t, z[0], z[1], z[2], z[3],
                        "gmam", label, params, info)



def _as_orbit(guess):
    if guess is None:
        return None
    if isinstance(guess, ActionResult):
        return (guess.t, guess.z) if guess.exists else None
    t, z = guess
    return np.asarray(t, float), np.asarray(z, float)

