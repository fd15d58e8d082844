"""Values in and out of the archive: one JSON codec, and HDF5 attribute values.

``jsonable`` turns NumPy scalars and arrays, tuples and mappings into plain JSON values (run
``info``, mappings stored as attribute text, the precision JSON of ``escape.analysis``);
``_attr_value`` and ``_py`` convert values to and from what h5py stores as attributes.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping

import numpy as np


def _attr_value(value):
    """A value HDF5 can hold as an attribute; mappings, lists of mixed type and None become JSON."""
    if isinstance(value, (bool, np.bool_)):
        return np.bool_(value)
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        v = int(value)
        if -(2**63) <= v < 2**63:
            return np.int64(v)
        if 0 <= v < 2**64:
            return np.uint64(v)
        return str(v)
    if isinstance(value, (float, np.floating)):
        return np.float64(value)
    if isinstance(value, str):
        return value
    if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
        return value
    if isinstance(value, (list, tuple)) and value and all(isinstance(v, str) for v in value):
        return list(value)
    if isinstance(value, (list, tuple)) and value and all(
            isinstance(v, (int, float, np.number)) and not isinstance(v, bool) for v in value):
        return np.asarray(value)
    return json.dumps(jsonable(value), sort_keys=True)


def _py(value):
    """An attribute as read by h5py, as a plain Python value."""
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "OSU":
            return [v.decode() if isinstance(v, bytes) else str(v) for v in value.tolist()]
        return value
    if isinstance(value, np.generic):
        return value.item()
    return value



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
