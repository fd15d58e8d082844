"""Values in and out of the archive: HDF5 attribute values (and the package's one JSON codec,
``escape._json.jsonable``, for run ``info`` and mappings stored as attribute text).

``_attr_value`` and ``_py`` convert values to and from what h5py stores as attributes.
"""

from __future__ import annotations

import json

import numpy as np

from .._json import jsonable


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
