"""JSON as every nsvctl file writes and reads it.

Written: standard JSON, never ``NaN`` or ``Infinity``.  Python's :mod:`json`
writes those non-standard tokens for non-finite floats, which most JSON
readers refuse.  Here a non-finite number (a metric of a run that diverged, a
rate over zero cases) is written as ``null``, numpy scalars and arrays become
plain numbers and lists, tuples become lists, and ``json.dumps(...,
allow_nan=False)`` enforces the result.

Read (:func:`read_json`, :func:`parse_json`): Python's reader with two gaps
closed, so that a file is never taken for what it does not say.  A key given
twice in one object is refused (Python keeps the last value silently, and a
checksum computed over what was read cannot see the hidden first one); an
integer too long for Python to convert (its limit, 4300 digits by default) is
refused naming its key instead of Python's bare "Exceeds the limit".  Every
refusal is a :class:`JSONError`: one line that starts with the file (or line)
and names the key.
"""

import json
import math
import sys

import numpy as np

from .naming import naming_path

__all__ = ["json_ready", "to_json", "write_json", "JSONError", "parse_json", "read_json"]


def json_ready(obj):
    """``obj`` with non-finite floats as ``None`` and numpy values as plain Python.

    Parameters
    ----------
    obj : object
        Dicts, lists, tuples, arrays, numbers, strings, None.

    Returns
    -------
    object
        Plain Python values.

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
    """``json.dumps`` of :func:`json_ready` (``obj``) with ``allow_nan=False``.

    Parameters
    ----------
    obj : object
        As :func:`json_ready` takes.
    **kwargs
        Options of :func:`json.dumps` (``indent``, ``sort_keys``).

    Returns
    -------
    str
    """
    return json.dumps(json_ready(obj), allow_nan=False, **kwargs)


def write_json(path, obj):
    """Write ``obj`` to ``path`` as indented JSON (see :func:`to_json`); returns ``path``.

    An `OSError` (a full disk) names ``path``.

    Parameters
    ----------
    path : str
        The file written.
    obj : object
        As :func:`json_ready` takes.

    Returns
    -------
    str
        ``path``.
    """
    text = to_json(obj, indent=2) + "\n"
    with naming_path(path), open(path, "w") as fh:
        fh.write(text)
    return path


class JSONError(ValueError):
    """Text that is not JSON as nsvctl reads it: ``str(exc)`` is ``"{where}: {problem}"``.

    Attributes
    ----------
    where : str
        The file (or ``file:line``) read.
    problem : str
        What is wrong, naming the key where there is one.
    """

    def __init__(self, where, problem):
        super().__init__(f"{where}: {problem}")
        self.where, self.problem = where, problem


class _Pairs(list):
    """An object as read: its (key, value) pairs in order, duplicates kept."""


class _LongInteger:
    """An integer Python refused to convert (longer than its digit limit)."""

    def __init__(self, text):
        self.digits = len(text.lstrip("-"))


def _integer(text):
    try:
        return int(text)
    except ValueError:
        return _LongInteger(text)


def _key_path(path, key):
    return f"{path}.{key}" if path else key


def _checked(value, path):
    """``value`` with every object a dict; a duplicate key or a too-long integer raises
    ``(key path, problem)`` as a `LookupError`."""
    if isinstance(value, _Pairs):
        out = {}
        for key, item in value:
            if key in out:
                raise LookupError(
                    _key_path(path, key),
                    "given twice in one object (the second "
                    "value would hide the first); keys must be unique",
                )
            out[key] = _checked(item, _key_path(path, key))
        return out
    if isinstance(value, list):
        return [_checked(item, f"{path}[{i}]") for i, item in enumerate(value)]
    if isinstance(value, _LongInteger):
        raise LookupError(
            path,
            f"an integer of {value.digits} digits, more than Python's limit "
            f"of {sys.get_int_max_str_digits()} (no parameter needs so many)",
        )
    return value


def parse_json(text, where="JSON text", what="JSON document"):
    """The value of JSON ``text``, refusing duplicate keys and too-long integers.

    Parameters
    ----------
    text : str or bytes
        The JSON (bytes are read as UTF-8).
    where : str
        Where it comes from, for the message: a path, or ``path:line``.
    what : str
        What it should be, for the message of JSON nested too deep
        (``"gains file"``).

    Returns
    -------
    object
        As :func:`json.loads` gives it (objects as dicts).

    Raises
    ------
    JSONError
        Not UTF-8, not valid JSON, nested deeper than Python's reader
        follows, a key given twice in one object, or an integer longer than
        Python converts: one line naming ``where`` and the key.

    Examples
    --------
    >>> parse_json('{"a": {"b": 1, "b": 2}}', "g.json")
    Traceback (most recent call last):
    ...
    nsvctl.files.jsonio.JSONError: g.json: key 'a.b': given twice in one object (the second value would hide the first); keys must be unique
    """
    try:
        if isinstance(text, bytes):
            text = text.decode("utf-8")
        return _checked(json.loads(text, object_pairs_hook=_Pairs, parse_int=_integer), "")
    except UnicodeDecodeError as exc:
        raise JSONError(
            where, f"not valid JSON (not UTF-8 text: {exc.reason} at byte {exc.start})"
        ) from None
    except json.JSONDecodeError as exc:
        raise JSONError(where, f"not valid JSON ({exc})") from None
    except RecursionError:
        raise JSONError(
            where, f"not a {what} (JSON nested deeper than its reader follows)"
        ) from None
    except LookupError as exc:
        path, problem = exc.args
        raise JSONError(
            where, f"key {path!r}: {problem}" if path else f"the value: {problem}"
        ) from None


def read_json(path, what="JSON document"):
    """:func:`parse_json` of the file ``path`` (the messages start with it).

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    what : str
        What the document is, for the messages.

    Returns
    -------
    object
        The document.

    Raises
    ------
    JSONError
        See :func:`parse_json`.
    OSError
        The file cannot be read.
    """
    with open(path, "rb") as fh:
        data = fh.read()
    return parse_json(data, str(path), what)
