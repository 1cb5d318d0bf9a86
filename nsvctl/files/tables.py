"""A command's result table (a list of row dicts) as CSV and as JSON.

Every subcommand that prints a table (``paper``, ``compare``, ``bounds``)
writes it with :func:`write_table`: ``<stem>.csv`` for spreadsheets and
``<stem>.json`` for programs.  Columns are the union of the rows' keys in
order of appearance; a value that is not a finite number (NaN, ±inf) is an
empty CSV cell and a JSON ``null`` (JSON has no NaN), a missing key likewise.
"""

import csv
import json
import math

from .outputs import naming_path

__all__ = ["write_table", "plain"]


def plain(value):
    """``value`` with every non-finite float replaced by None (recursively in lists, dicts).

    Parameters
    ----------
    value : object

    Returns
    -------
    object
    """
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


def write_table(rows, stem):
    """Write ``rows`` as ``stem.csv`` and ``stem.json``.

    Parameters
    ----------
    rows : list of dict
        One dict per row (column name to value).
    stem : str
        Path without extension.

    Returns
    -------
    list of str
        The two paths.
    """
    header = list(dict.fromkeys(k for row in rows for k in row))
    table = [{k: plain(row.get(k)) for k in header} for row in rows]
    with naming_path(f"{stem}.csv"), open(f"{stem}.csv", "w", newline="") as fh:
        out = csv.DictWriter(fh, fieldnames=header)
        out.writeheader()
        out.writerows({k: "" if v is None else v for k, v in row.items()} for row in table)
    with naming_path(f"{stem}.json"), open(f"{stem}.json", "w") as fh:
        json.dump(table, fh, indent=1)
    return [f"{stem}.csv", f"{stem}.json"]
