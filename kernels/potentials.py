"""Device twins of ``escape.potential``: U'(x) for every potential kind.

``kind`` and ``(p0, p1)`` come from ``Potential.kind`` and ``Potential.params``:

- ``KIND_CUBIC`` (0)      ``U = p0 x - p1 x^3/3``      ``U' = p0 - p1 x^2``
- ``KIND_WASHBOARD`` (1)  ``U = sin x - p0 x``         ``U' = cos x - p0``
- ``KIND_HARMONIC`` (2)   ``U = p0 x^2 / 2``           ``U' = p0 x``  (test-only: linear oscillator,
  no barrier; used by the Campbell-theorem tests of the integrator)
- ``KIND_WASHBOARD_RAMP`` (3) the washboard with a tilt that changes in time (a bias ramp, the
  switching mode: ``escape.switching``): ``U' = cos x - p0`` with ``p0`` the tilt at the time of
  the evaluation; in the step parameters ``p0`` is the tilt at step 0 and ``p1`` its rate
  ``dtilt/dt`` (``integrator.tilt_at``, ``integrator.heun``)

The functions are generic in the scalar type (float32 or float64).
"""

from typing import Any

import warp as wp

KIND_CUBIC = wp.constant(0)
KIND_WASHBOARD = wp.constant(1)
KIND_HARMONIC = wp.constant(2)
KIND_WASHBOARD_RAMP = wp.constant(3)


@wp.func
def potential_dU(kind: int, p0: Any, p1: Any, x: Any):
    """U'(x) for potential ``kind`` with parameters ``(p0, p1)``."""
    if kind == KIND_CUBIC:
        return p0 - p1 * x * x
    if kind == KIND_WASHBOARD or kind == KIND_WASHBOARD_RAMP:
        return wp.cos(x) - p0
    return p0 * x
