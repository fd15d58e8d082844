"""Validation of user-given numbers: one message format that names the field."""

from __future__ import annotations

import math

__all__ = ["check_number"]


def check_number(name: str, value, *, lo: float | None = None, lo_open: bool = False,
                 hi: float | None = None, hi_open: bool = False) -> float:
    """``value`` as a finite float in the given interval, else ``ValueError`` naming ``name``.

    Parameters
    ----------
    name : str
        The field as the message should name it.
    value : object
        A number (``bool`` is refused).
    lo, hi : float or None
        Bounds (``None``: unbounded).
    lo_open, hi_open : bool
        Whether the bound itself is excluded.
    """
    if isinstance(value, bool):
        raise ValueError(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name} must be a finite number, got {value!r}") from None
    lo_s = "-inf" if lo is None else f"{lo:g}"
    hi_s = "inf" if hi is None else f"{hi:g}"
    rng = f"{'(' if lo_open or lo is None else '['}{lo_s}, {hi_s}{')' if hi_open or hi is None else ']'}"
    ok = math.isfinite(v)
    if ok and lo is not None:
        ok = v > lo if lo_open else v >= lo
    if ok and hi is not None:
        ok = v < hi if hi_open else v <= hi
    if not ok:
        raise ValueError(f"{name} must be finite and in {rng}, got {value!r}")
    return v
