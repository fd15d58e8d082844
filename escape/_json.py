"""The package's one JSON codec (no h5py, no Warp: the CLI, the archive and the analysis share it).

``jsonable`` turns NumPy scalars and arrays, tuples and mappings into plain JSON values: run
``info`` and mappings stored as archive attribute text, the precision JSON of
``escape.analysis``, every ``--json`` output of the command line.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

__all__ = ["jsonable", "write_json"]


def jsonable(o, *, nonfinite_as_null: bool = False):
    """``o`` as plain JSON values: mappings (keys as ``str``), lists, str, int, float, bool, None.

    Parameters
    ----------
    o : object
        Mappings, lists and tuples are converted element by element, NumPy arrays through
        ``tolist``, NumPy scalars through ``item``; anything else unknown becomes its ``repr``.
    nonfinite_as_null : bool
        Write NaN and infinities as None (JSON ``null``) instead of leaving them to
        ``json.dumps`` (which writes the non-standard ``NaN``, ``Infinity``).

    Returns
    -------
    object
        What ``json.dumps`` writes without a ``default``.
    """
    if isinstance(o, Mapping):
        return {str(k): jsonable(v, nonfinite_as_null=nonfinite_as_null) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [jsonable(v, nonfinite_as_null=nonfinite_as_null) for v in o]
    if isinstance(o, np.ndarray):
        return jsonable(o.tolist(), nonfinite_as_null=nonfinite_as_null)
    if isinstance(o, np.generic):
        o = o.item()
    if isinstance(o, float) and nonfinite_as_null and not math.isfinite(o):
        return None
    if isinstance(o, (str, int, float, bool)) or o is None:
        return o
    return repr(o)


def write_json(path, obj) -> None:
    """Write ``obj`` as indented JSON to the file ``path``; nothing where ``path`` is None or empty
    (a script's optional ``--out``/``--json`` report: the benchmarks and scripts)."""
    if path:
        import json

        with open(path, "w") as f:
            json.dump(obj, f, indent=1)
