"""Checks of values where they enter: each refuses a bad value with one line.

Every check raises :class:`InvalidValue` (a `ValueError`) whose message is
``name=value: rule``, e.g. ``Scenario.dt=-0.001: must be > 0``, and returns
the value as the caller should keep it (a float, an int, a path).  The
constructors of :mod:`nsvctl.blocks.params`, the campaign files of
:mod:`nsvctl.analysis.campaign` and the command-line options
(:func:`nsvctl.cli.option_type`) all use these, so a rule is written once.

Numbers are strict: a real number is an ``int``, a ``float`` or a numpy
number (or a 0-d numeric array), never a string such as ``"1.0"`` and never a
boolean.
"""

import math
import numbers
import os
import tempfile

import numpy as np

__all__ = [
    "InvalidValue",
    "check_finite",
    "check_positive",
    "check_nonnegative",
    "check_integer",
    "check_odd_exponent",
    "check_choice",
    "check_type",
    "check_keys",
    "check_file_name",
    "check_input_file",
    "check_output_folder",
]


class InvalidValue(ValueError):
    """A refused value: ``str(exc)`` is ``"{name}={value!r}: {rule}"``.

    Parameters
    ----------
    name : str
        The parameter, option or key, as the user wrote it.
    value : object
        The refused value.
    rule : str
        What the value must satisfy, e.g. ``"must be > 0"``.
    """

    def __init__(self, name, value, rule):
        super().__init__(f"{name}={value!r}: {rule}")
        self.name, self.value, self.rule = name, value, rule


def _is_real(value):
    if isinstance(value, np.ndarray):
        return value.ndim == 0 and value.dtype.kind in "iuf"
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def check_finite(name, value):
    """A finite real number, returned as a float.

    Parameters
    ----------
    name : str
        Parameter name for the message.
    value : object
        An int, float or numpy number; strings and booleans are refused.

    Returns
    -------
    float

    Raises
    ------
    InvalidValue
        Not a real number, or NaN or infinite.

    Examples
    --------
    >>> check_finite("T", 2)
    2.0
    >>> check_finite("T", "1.0")
    Traceback (most recent call last):
    ...
    nsvctl.validate.InvalidValue: T='1.0': must be a real number (not a str)
    """
    if not _is_real(value):
        raise InvalidValue(name, value, f"must be a real number (not a {type(value).__name__})")
    if not math.isfinite(float(value)):
        raise InvalidValue(name, value, "must be finite")
    return float(value)


def check_positive(name, value):
    """A finite real number > 0, returned as a float (see :func:`check_finite`).

    Parameters
    ----------
    name, value
        As in :func:`check_finite`.

    Returns
    -------
    float
    """
    if check_finite(name, value) <= 0.0:
        raise InvalidValue(name, value, "must be > 0")
    return float(value)


def check_nonnegative(name, value):
    """A finite real number >= 0, returned as a float (see :func:`check_finite`).

    Parameters
    ----------
    name, value
        As in :func:`check_finite`.

    Returns
    -------
    float
    """
    if check_finite(name, value) < 0.0:
        raise InvalidValue(name, value, "must be >= 0")
    return float(value)


def check_integer(name, value, minimum=None):
    """An integer (``int`` or numpy integer, not a boolean), optionally >= ``minimum``.

    Parameters
    ----------
    name : str
    value : object
    minimum : int, optional
        Smallest value allowed.

    Returns
    -------
    int

    Raises
    ------
    InvalidValue
        Not an integer (``2.0`` and ``"2"`` are refused), or below ``minimum``.
    """
    if not isinstance(value, (int, np.integer)) or isinstance(value, (bool, np.bool_)):
        raise InvalidValue(name, value, f"must be an integer (not a {type(value).__name__})")
    if minimum is not None and value < minimum:
        raise InvalidValue(name, value, f"must be an integer >= {minimum}")
    return int(value)


def check_odd_exponent(owner, p, q):
    """The exponent p/q of a terminal sliding term: p, q odd positive integers, p < q.

    Parameters
    ----------
    owner : str
        Prefix of the names in the message, e.g. ``"ObserverGains"`` gives
        ``ObserverGains.p``.
    p, q : int

    Returns
    -------
    (int, int)

    Raises
    ------
    InvalidValue
        ``p`` or ``q`` not an odd positive integer, or ``p >= q``.
    """
    for name, value in (("p", p), ("q", q)):
        if check_integer(f"{owner}.{name}", value, 1) % 2 == 0:
            raise InvalidValue(f"{owner}.{name}", value, "must be an odd positive integer")
    if p >= q:
        raise InvalidValue(f"{owner}.p", p, f"must satisfy p < q ({owner}.q={q!r})")
    return int(p), int(q)


def check_choice(name, value, choices):
    """One of ``choices`` (compared with ``==``), returned unchanged.

    Parameters
    ----------
    name, value
        As in :func:`check_finite`.
    choices : iterable
        The values allowed.

    Returns
    -------
    object
        ``value``.

    Raises
    ------
    InvalidValue
        The message lists the choices.
    """
    choices = list(choices)
    if isinstance(value, (list, dict, set)) or value not in choices:
        raise InvalidValue(name, value, f"must be one of {choices}")
    return value


def check_type(name, value, types, what):
    """``value`` if it is an instance of ``types`` (booleans only where ``bool`` is asked).

    Parameters
    ----------
    name : str
    value : object
    types : type or tuple of types
    what : str
        The expected kind in words, e.g. ``"a boolean (true or false)"``.

    Returns
    -------
    object
        ``value``.

    Raises
    ------
    InvalidValue
        ``name=value: must be {what} (not a {type})``.
    """
    types = types if isinstance(types, tuple) else (types,)
    is_bool = isinstance(value, (bool, np.bool_))
    if not isinstance(value, types) or (is_bool and bool not in types):
        raise InvalidValue(name, value, f"must be {what} (not a {type(value).__name__})")
    return value


def check_keys(name, table, known):
    """Refuse the keys of a table (dict) that are not in ``known``; returns ``table``.

    Parameters
    ----------
    name : str
        What the table is, for the error (``"criteria"``).
    table : dict
        The table given.
    known : iterable of str
        The keys allowed.

    Returns
    -------
    dict
        ``table``.

    Raises
    ------
    ValueError
        ``{name}: unknown keys [...]; known: [...]``, naming every unknown key.

    Examples
    --------
    >>> check_keys("criteria", {"max_error": 1}, ["max_error_deg", "require_finite"])
    Traceback (most recent call last):
    ...
    ValueError: criteria: unknown keys ['max_error']; known: ['max_error_deg', 'require_finite']
    """
    unknown = sorted(map(str, set(table) - set(known)))
    if unknown:
        raise ValueError(f"{name}: unknown keys {unknown}; known: {sorted(known)}")
    return table


def check_file_name(name, value):
    """A bare file name: a non-empty string without a path separator, not ``.`` or ``..``.

    Used for names that become files inside an output folder, so that nothing
    is ever written outside it.

    Parameters
    ----------
    name, value
        As in :func:`check_finite`.

    Returns
    -------
    str
        ``value``.

    Examples
    --------
    >>> check_file_name("name", "paper_eps30")
    'paper_eps30'
    >>> check_file_name("name", "../x")
    Traceback (most recent call last):
    ...
    nsvctl.validate.InvalidValue: name='../x': must be a bare file name (not empty, no path separator, no '..')
    """
    check_type(name, value, str, "a string")
    separators = {"/", "\\", os.sep} | ({os.altsep} if os.altsep else set())
    if (
        not value.strip()
        or value in (".", "..")
        or ".." in value
        or any(s in value for s in separators)
        or "\0" in value
    ):
        raise InvalidValue(
            name, value, "must be a bare file name (not empty, no path separator, no '..')"
        )
    return value


def check_input_file(name, path):
    """An existing, readable regular file; returns ``path`` as a string.

    Parameters
    ----------
    name : str
        Parameter name for the message.
    path : str or os.PathLike
        The file.

    Returns
    -------
    str

    Raises
    ------
    InvalidValue
        Missing, a folder, or unreadable (the reason is in the message).
    """
    path = os.fspath(path)
    if not os.path.exists(path):
        raise InvalidValue(name, path, "no such file")
    if not os.path.isfile(path):
        raise InvalidValue(name, path, "is not a regular file")
    try:
        with open(path, "rb"):
            pass
    except OSError as exc:
        raise InvalidValue(name, path, f"cannot be read ({exc.strerror})") from None
    return path


def check_output_folder(name, path):
    """A folder that exists (created here if needed) and can be written; returns ``path``.

    Writing is proven by creating and removing a temporary file in it, so a
    run finds out before it simulates anything.

    Parameters
    ----------
    name : str
        Parameter name for the message.
    path : str or os.PathLike
        The folder (created if it does not exist).

    Returns
    -------
    str

    Raises
    ------
    InvalidValue
        ``path`` is a plain file, or cannot be created or written (the reason
        is in the message).
    """
    path = os.fspath(path)
    if not isinstance(path, str) or not path:
        raise InvalidValue(name, path, "must be a non-empty folder path")
    if os.path.exists(path) and not os.path.isdir(path):
        raise InvalidValue(name, path, "is a file, not a folder")
    try:
        os.makedirs(path, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as exc:
        raise InvalidValue(
            name, path, f"cannot be created or written ({exc.strerror or exc})"
        ) from None
    return path
