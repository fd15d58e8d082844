"""The mean escape time of a renewal run stopped at a fixed budget (censored exponential MLE)."""

from __future__ import annotations

import math

__all__ = ["censored_exponential_mle"]


def censored_exponential_mle(total_time: float, events: int) -> tuple[float, float]:
    """Maximum-likelihood mean of exponential escape times under censoring.

    With renewal (every escaped particle restarts) and a stop at a fixed budget, the
    likelihood of exponential times with mean ``T`` is ``T^-n exp(-total_time / T)``, where
    ``total_time`` is the simulated time of all particles (completed and in-flight) and ``n``
    the number of escapes. Its maximum is ``T_hat = total_time / n`` with asymptotic standard
    error ``T_hat / sqrt(n)``.

    Returns ``(T_hat, stderr)``; ``(inf, inf)`` when no escape was seen.
    """
    if not (total_time >= 0.0) or not math.isfinite(total_time):
        raise ValueError(f"total_time must be finite and >= 0, got {total_time!r}")
    if events < 0:
        raise ValueError(f"events must be >= 0, got {events!r}")
    if events == 0:
        return math.inf, math.inf
    t_hat = total_time / events
    return t_hat, t_hat / math.sqrt(events)
