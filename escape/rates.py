"""Escape-time formulas of the Gaussian problem at any damping: Mel'nikov-Meshkov's turnover.

For ``x'' + alpha x' + U'(x) = sqrt(alpha D) xi`` (temperature ``kT = D/2``) and a barrier
``DeltaU >> kT``:

- Kramers' moderate-to-strong damping time ``T_K = Z exp(DeltaU/kT)``, ``Z`` the prefactor of
  :func:`escape.timescales.kramers_prefactor`;
- the energy-diffusion (weak damping) time of Kramers (1940) and, for the Josephson junction,
  Buettiker, Harris and Landauer (1983): ``T_ED = (2 pi / w_0) (kT / (alpha S_b)) exp(DeltaU/kT)``,
  ``S_b = oint v dx`` the action of the separatrix (the orbit at the barrier energy);
- Mel'nikov and Meshkov's turnover formula that joins them (J. Chem. Phys. 85, 1018 (1986);
  V. I. Mel'nikov, Phys. Rep. 209, 1 (1991)): the rate is Kramers' times the depopulation factor

      A(Delta) = exp[(1/2 pi) int_-inf^inf ln(1 - exp(-Delta (u^2 + 1/4))) / (u^2 + 1/4) du],

  ``Delta = alpha S_b / kT`` the energy lost along the separatrix in units of ``kT``.
  ``A -> 1`` as ``Delta -> inf`` (Kramers) and ``A -> Delta`` as ``Delta -> 0`` (energy
  diffusion, where ``lambda_+/w_b -> 1`` too), so ``T_MM = Z exp(DeltaU/kT) / A(Delta)``.

All three are the leading term of an expansion in ``kT/DeltaU``: their corrections (anharmonic
well and barrier, the finite barrier) are of relative order ``kT/DeltaU`` (Mel'nikov 1991, sec.
5; measured for Kramers' time with the exact solver in docs/results.md, ``T/T_K - 1 = 0.175
kT/DeltaU`` for the paper's cubic, and for the turnover in docs/junction.md).

Model time units, as everywhere in the package; this module imports SciPy, not Warp.
"""

from __future__ import annotations

import math

import numpy as np

from .timescales import kramers_prefactor

__all__ = ["separatrix_action", "depopulation_factor", "turnover_prefactor", "energy_diffusion_prefactor"]


def _left_turning_point(potential) -> float:
    """``x < x_min`` with ``U(x) = U(x_max)``: the separatrix's left end."""
    from scipy.optimize import brentq

    xm, xb = potential.x_min, potential.x_max
    e_b = float(potential.U(xb))
    step = xb - xm
    lo = xm - step
    for _ in range(60):
        if float(potential.U(lo)) > e_b:
            break
        lo -= step
    else:  # pragma: no cover - every potential of the package rises to the left
        raise ValueError(f"{potential!r} does not rise above its barrier left of its well")
    return brentq(lambda x: float(potential.U(x)) - e_b, lo, xm, xtol=1e-14 * step, rtol=1e-15)


def separatrix_action(potential) -> float:
    """``S_b = oint v dx = 2 int sqrt(2 (U(x_max) - U(x))) dx`` over the separatrix (unit mass).

    Cubic ``a x - b x^3/3``: ``S_b = (36/5) DeltaU / w_0`` exactly.
    """
    from scipy.integrate import quad

    xt, xb = _left_turning_point(potential), potential.x_max
    e_b = float(potential.U(xb))

    def v(x):
        return math.sqrt(max(0.0, 2.0 * (e_b - float(potential.U(x)))))

    # the square-root end at x_t: a break point near it keeps quad's error small
    mid = potential.x_min
    a = quad(v, xt, mid, limit=200, epsabs=0.0, epsrel=1e-11)[0]
    b = quad(v, mid, xb, limit=200, epsabs=0.0, epsrel=1e-11)[0]
    return 2.0 * (a + b)


def depopulation_factor(delta):
    """Mel'nikov-Meshkov's ``A(Delta)`` (vectorised over ``delta > 0``).

    ``A = exp[(2/pi) int_0^(pi/2) ln(1 - exp(-Delta / (4 cos^2 phi))) dphi]`` (the integral of
    the module docstring with ``u = tan(phi)/2``): ``A -> Delta`` as ``Delta -> 0``, ``A -> 1 -
    2 exp(-Delta/4) / sqrt(pi Delta)`` as ``Delta -> inf``.
    """
    from scipy.integrate import quad

    d = np.asarray(delta, dtype=float)
    if not np.all(np.isfinite(d) & (d > 0)):
        raise ValueError(f"Delta must be finite and > 0, got {delta!r}")

    def one(x):
        def f(phi):
            c = math.cos(phi)
            return math.log(-math.expm1(-x / (4.0 * c * c))) if c > 0 else 0.0

        # ln(1 - e^-y) ~ ln y for small y: split where Delta/(4 cos^2) ~ 1 for accuracy
        edges = [0.0, math.pi / 2]
        if x < 4.0:
            edges.insert(1, math.acos(math.sqrt(x / 4.0)))
        val = sum(quad(f, lo, hi, limit=200, epsabs=1e-14, epsrel=1e-12)[0]
                  for lo, hi in zip(edges[:-1], edges[1:], strict=True))
        return math.exp(2.0 / math.pi * val)

    out = np.vectorize(one, otypes=[float])(d)
    return float(out) if out.ndim == 0 else out


def turnover_prefactor(potential, alpha: float, kT: float) -> float:  # noqa: N803
    """``Z_MM = Z_K / A(alpha S_b / kT)``: ``T = Z_MM exp(DeltaU/kT)`` at any damping (model time).

    ``Z_K`` is Kramers' (:func:`escape.timescales.kramers_prefactor`), ``A`` the depopulation
    factor (:func:`depopulation_factor`).
    """
    delta = alpha * separatrix_action(potential) / kT
    return kramers_prefactor(potential, alpha) / depopulation_factor(delta)


def energy_diffusion_prefactor(potential, alpha: float, kT: float) -> float:  # noqa: N803
    """``(2 pi / w_0) kT / (alpha S_b)``: the weak-damping limit of :func:`turnover_prefactor`."""
    return 2.0 * math.pi / potential.omega0 * kT / (alpha * separatrix_action(potential))
