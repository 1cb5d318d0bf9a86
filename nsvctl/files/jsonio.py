"""JSON as every nsvctl file writes it: standard JSON, never ``NaN`` or ``Infinity``.

Python's :mod:`json` writes the non-standard tokens ``NaN`` and ``Infinity``
for non-finite floats, which most JSON readers refuse.  Here a non-finite
number (a metric of a run that diverged, a rate over zero cases) is written
as ``null``, numpy scalars and arrays become plain numbers and lists, tuples
become lists, and ``json.dumps(..., allow_nan=False)`` enforces the result.
"""

import json
import math

import numpy as np

__all__ = ["json_ready", "to_json", "write_json"]


def json_ready(obj):
    """``obj`` with non-finite floats as ``None`` and numpy values as plain Python.

    Examples
    --------
    >>> json_ready({"a": float("nan"), "b": (1, float("inf")), "c": np.float64(2.5)})
    {'a': None, 'b': [1, None], 'c': 2.5}
    """
    if isinstance(obj, dict):
        return {k: json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def to_json(obj, **kwargs):
    """``json.dumps`` of :func:`json_ready` (``obj``) with ``allow_nan=False``."""
    return json.dumps(json_ready(obj), allow_nan=False, **kwargs)


def write_json(path, obj):
    """Write ``obj`` to ``path`` as indented JSON (see :func:`to_json`); returns ``path``.

    An `OSError` (a full disk) names ``path``.
    """
    from .outputs import naming_path
    text = to_json(obj, indent=2) + "\n"
    with naming_path(path), open(path, "w") as fh:
        fh.write(text)
    return path
