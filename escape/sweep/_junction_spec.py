"""The ``junction`` field of a sweep point: a junction in SI units instead of a dimensionless problem.

A point (or ``[defaults]``) may carry a table ``junction`` with the fields of
:class:`escape.junction.Junction` (``Ic`` A, ``C`` F, ``R`` Ohm or ``Q``, ``T`` K, ``bias`` =
I_b/Ic, ``noise_current`` A, ``noise``, ``charge`` e, ``back_ratio``, ``transmission``) and
``potential`` (``"washboard"``, the default, or ``"cubic"``); the point's ``sign`` is the noise
source's sign. A point's table is merged key by key over the defaults' one, so that a sweep of
the bias or of ``I_N`` writes only what changes (the example spec: docs/junction.md, "Sweep
specs"). The problem's noise, potential and damping then come from the junction: a point with a
junction may not set them (``potential``, ``alpha``, the noise fields) itself. Its integrator
fields (``dt``, ``x_exit``, ``scheme``, ``precision``) are the point's, as for any point.
"""

from __future__ import annotations

from collections.abc import Mapping

from ..junction import POTENTIALS, Junction
from ..laws import GROUP_FIELDS, LAW_FIELDS, RAW_FIELDS
from ..problem import Problem, parse_sign

__all__ = ["JUNCTION", "JUNCTION_FIELDS", "merge_junction", "junction_problem"]

#: The point field.
JUNCTION = "junction"
#: The fields of a junction table.
JUNCTION_FIELDS = frozenset(set(Junction.__dataclass_fields__) - {"sign"} | {"potential"})
#: Point fields that the junction sets (a point with a junction may not give them).
_SET_BY_JUNCTION = ("potential", "alpha") + RAW_FIELDS + GROUP_FIELDS + LAW_FIELDS
_INTEGRATOR = ("dt", "x_exit", "scheme", "precision")


def merge_junction(defaults: Mapping, point: Mapping, merged: dict) -> None:
    """Merge the point's ``junction`` table over the defaults' (key by key) into ``merged``."""
    d, p = defaults.get(JUNCTION), point.get(JUNCTION)
    if isinstance(d, Mapping) and isinstance(p, Mapping):
        merged[JUNCTION] = {**d, **p}


def junction_problem(source: str, where: str, merged: Mapping) -> Problem:
    """The problem of a point whose fields ``merged`` (defaults included) carry a ``junction``.

    Raises
    ------
    ValueError
        ``"{source}: {where}: field 'junction...': ..."`` naming the field.
    """
    def err(msg):
        return ValueError(f"{source}: {where}: {msg}")

    table = merged[JUNCTION]
    if not isinstance(table, Mapping):
        raise err(f"field 'junction' must be a table like {{Ic = 1e-6, C = 1e-12, R = 100.0, T = 0.05, "
                  f"bias = 0.95}}, got {table!r}")
    unknown = set(table) - JUNCTION_FIELDS
    if unknown:
        raise err(f"field 'junction': unknown field(s) {sorted(unknown)} "
                  f"(allowed: {sorted(JUNCTION_FIELDS)})")
    clash = [k for k in _SET_BY_JUNCTION if k in merged]
    if clash:
        raise err(f"field(s) {clash} and 'junction' both given: the junction sets the potential, damping and "
                  "noise (put the noise source's law in the junction table)")
    if "sign" not in merged:
        raise err("field 'sign' is missing (+ or -: the noise current along or against the bias)")
    kw = dict(table)
    potential = kw.pop("potential", "washboard")
    if potential not in POTENTIALS:
        raise err(f"field 'junction.potential' must be one of {POTENTIALS}, got {potential!r}")
    for k, v in kw.items():
        if k == "noise":
            if not isinstance(v, str):
                raise err(f"field 'junction.noise' must be a law's name, got {v!r}")
        elif isinstance(v, bool) or not isinstance(v, (int, float)):
            raise err(f"field 'junction.{k}' must be a number, got {v!r}")
    try:
        sign = parse_sign(merged["sign"])
    except ValueError as exc:
        raise err(f"field 'sign': {exc}") from None
    missing = [k for k in ("Ic", "C", "T", "bias") if k not in kw]
    if missing:
        raise err(f"field 'junction': {missing} missing (Ic in A, C in F, T in K, bias = I_b/Ic)")
    try:
        junction = Junction(**kw, sign=sign)
        return junction.problem(potential, **{k: merged[k] for k in _INTEGRATOR if k in merged})
    except ValueError as exc:
        raise err(f"field 'junction': {exc}") from None
