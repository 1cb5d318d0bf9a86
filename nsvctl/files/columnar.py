"""A `control.TimeResponseData` as a Parquet file, and back, bit for bit.

One column per signal, named as in the response (``alpha``, ``Dhat_s[0]``,
...), float64 as computed.  Each column's field metadata holds its group
(``time``, ``output``, ``input``, ``state`` or ``extra``) and its unit; the
schema metadata holds the response's title and system name and any JSON
metadata the caller adds.  Extra columns (same length, e.g. a quantity
computed from the run) travel next to the response.

The file reads with any Parquet reader (`pandas.read_parquet`, polars,
DuckDB, Arrow in R or Julia) and keeps the names that CSV headers lose.

The file verifies itself (:mod:`nsvctl.files.integrity`): every data page carries
Parquet's CRC-32 page checksum, and the schema metadata holds, under
``nsvctl_integrity``, the row count and a SHA-256 over every column's name,
field metadata and values and over the schema metadata.  :func:`read_response`
checks both and refuses a file that fails either (:class:`DamagedFile`
naming the file and what is wrong): flipped bytes, cut rows, removed or cut
metadata, a file rewritten by another tool.
"""

import json
import os
from dataclasses import dataclass, field

import numpy as np
import control

from ..extras import require
from .integrity import DamagedFile, content_hash
from .jsonio import JSONError, parse_json
from .outputs import naming_path

__all__ = ["StoredResponse", "write_response", "read_response"]

_GROUPS = ("output", "input", "state")
INTEGRITY_KEY = "nsvctl_integrity"
"""Schema-metadata key of the row count and content hash."""


@dataclass
class StoredResponse:
    """What :func:`read_response` returns.

    Attributes
    ----------
    response : control.TimeResponseData
        Time, outputs, inputs and states with their labels, title and sysname.
    extra : dict of str to ndarray
        The extra columns.
    units : dict of str to str
        Unit of each column that had one.
    metadata : dict
        The caller's metadata.
    """

    response: control.TimeResponseData
    extra: dict = field(default_factory=dict)
    units: dict = field(default_factory=dict)
    metadata: dict = field(default_factory=dict)


def _groups(response):
    for group, labels, data in zip(
        _GROUPS,
        (response.output_labels, response.input_labels, response.state_labels),
        (response.y, response.u, response.x),
    ):
        if labels and data is not None:
            yield group, list(labels), np.asarray(data).reshape(len(labels), -1)


def _arrow(values):
    """A zero-copy Arrow array of a 1-D numpy array (`pyarrow.array` would import pandas
    first, a quarter of a second per process)."""
    pa = require("pyarrow", "writing Parquet time series")

    values = np.ascontiguousarray(values)
    return pa.Array.from_buffers(
        pa.from_numpy_dtype(values.dtype), values.size, [None, pa.py_buffer(values)]
    )


def _content_hash(schema_metadata, fields, values):
    """SHA-256 over the schema metadata (sorted by key), then per column its name,
    field metadata and values (raw bytes)."""

    def parts():
        for key in sorted(schema_metadata):
            yield f"{key}={schema_metadata[key]}\0".encode()
        for (name, fmeta), column in zip(fields, values):
            yield f"{name}\0{sorted(fmeta.items())}\0".encode()
            yield np.ascontiguousarray(column).view(np.uint8)

    return content_hash(parts())


def write_response(path, response, *, extra=None, units=None, metadata=None):
    """Write a single-trace response (and extra columns) as a Parquet file.

    Parameters
    ----------
    path : str
    response : control.TimeResponseData
    extra : dict of str to array_like, optional
        More columns of ``len(response.time)`` values.
    units : dict of str to str, optional
        Unit per column name (``"rad"``, ``"N·m"``, ...), stored in the
        field metadata.
    metadata : dict, optional
        JSON-serialisable; stored in the schema metadata.

    Returns
    -------
    str
        ``path``.

    Raises
    ------
    MissingExtra
        pyarrow is not installed (the "results" extra).
    """
    pa = require("pyarrow", "writing Parquet time series")
    pq = require("pyarrow.parquet", "writing Parquet time series")

    if response.ntraces > 1:
        raise ValueError(f"response has {response.ntraces} traces: write one at a time")
    units = units or {}
    columns = [("time", "time", np.asarray(response.time))]
    for group, labels, data in _groups(response):
        columns += [(name, group, row) for name, row in zip(labels, data)]
    columns += [(name, "extra", np.asarray(v)) for name, v in (extra or {}).items()]
    names = [c[0] for c in columns]
    if len(set(names)) != len(names):
        raise ValueError(f"columns: names must be unique, got {names}")
    field_meta = [
        (name, {"group": group, "unit": units.get(name, "")}) for name, group, _ in columns
    ]
    schema_meta = {
        "title": response.title or "",
        "sysname": response.sysname or "",
        "metadata": json.dumps(metadata or {}),
    }
    integrity = {
        "rows": len(response.time),
        "columns": len(columns),
        "sha256": _content_hash(schema_meta, field_meta, [c[2] for c in columns]),
    }
    fields = [
        pa.field(name, pa.from_numpy_dtype(values.dtype), metadata=fmeta)
        for (name, fmeta), (_, _, values) in zip(field_meta, columns)
    ]
    schema = pa.schema(fields, metadata={**schema_meta, INTEGRITY_KEY: json.dumps(integrity)})
    table = pa.Table.from_arrays([_arrow(c[2]) for c in columns], schema=schema)
    with naming_path(path):
        pq.write_table(
            table,
            path,
            compression="zstd",
            compression_level=1,
            use_dictionary=False,
            write_statistics=False,
            column_encoding="BYTE_STREAM_SPLIT",
            write_page_checksum=True,
        )
    return path


def read_response(path):
    """Read what :func:`write_response` wrote.

    Parameters
    ----------
    path : str

    Returns
    -------
    StoredResponse

    Raises
    ------
    ValueError
        The file is missing, unreadable or not a Parquet file (the message
        names it).
    DamagedFile
        A `ValueError`: the file fails its page checksums, has no integrity
        record, or its rows or content differ from those recorded.
    MissingExtra
        pyarrow is not installed (the "results" extra).
    """
    pa = require("pyarrow", "reading Parquet time series")
    pq = require("pyarrow.parquet", "reading Parquet time series")

    path = os.fspath(path)
    try:
        table = pq.read_table(path, page_checksum_verification=True)
    except FileNotFoundError as exc:
        raise ValueError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    except (OSError, pa.ArrowException) as exc:
        if not os.path.isfile(path):
            raise ValueError(f"{path}: cannot be read ({exc})") from None
        with open(path, "rb") as fh:
            magic = fh.read(4)
        if magic != b"PAR1":
            raise ValueError(f"{path}: not a Parquet file ({exc})") from None
        raise DamagedFile(path, f"not readable as Parquet ({' '.join(str(exc).split())})") from None
    meta = {
        k.decode(errors="replace"): v.decode(errors="replace")
        for k, v in (table.schema.metadata or {}).items()
    }
    fields = [
        (
            f.name,
            {
                k.decode(errors="replace"): v.decode(errors="replace")
                for k, v in (f.metadata or {}).items()
            },
        )
        for f in table.schema
    ]
    values = [column.to_numpy() for column in table.columns]
    _check_integrity(path, meta, fields, values, table.num_rows)
    groups = {g: ([], []) for g in ("time", "extra") + _GROUPS}
    units = {}
    for (name, fmeta), column in zip(fields, values):
        groups[fmeta.get("group", "extra")][0].append(name)
        groups[fmeta.get("group", "extra")][1].append(column)
        if fmeta.get("unit"):
            units[name] = fmeta["unit"]
    if len(groups["time"][1]) != 1:
        raise ValueError(f"{path}: not written by nsvctl.files.columnar (no single time column)")

    def block(group):
        labels, rows = groups[group]
        return (np.vstack(rows), labels) if rows else (None, None)

    (y, ylab), (u, ulab), (x, xlab) = (block(g) for g in _GROUPS)
    response = control.TimeResponseData(
        groups["time"][1][0],
        y,
        x,
        u,
        output_labels=ylab,
        input_labels=ulab,
        state_labels=xlab,
        title=meta.get("title") or None,
        sysname=meta.get("sysname") or None,
        issiso=False,
    )
    return StoredResponse(
        response,
        dict(zip(*groups["extra"])),
        units,
        parse_json(meta.get("metadata", "{}"), f"{path} (its metadata)"),
    )


def _check_integrity(path, meta, fields, values, rows):
    """Refuse (:class:`DamagedFile`) a table whose integrity record is missing or cut,
    or whose rows or content hash differ from it."""
    if INTEGRITY_KEY not in meta:
        raise DamagedFile(
            path,
            f"no {INTEGRITY_KEY!r} record in its metadata (removed, or the "
            "file was rewritten by another tool): its content cannot be verified",
        )
    try:
        record = parse_json(meta[INTEGRITY_KEY], path)
        expected_rows, expected_columns, expected_hash = (
            record["rows"],
            record["columns"],
            record["sha256"],
        )
    except (JSONError, KeyError, TypeError) as exc:
        raise DamagedFile(
            path, f"its {INTEGRITY_KEY!r} record is cut or malformed ({type(exc).__name__})"
        ) from None
    if rows != expected_rows or len(fields) != expected_columns:
        raise DamagedFile(
            path,
            f"{expected_rows} rows x {expected_columns} columns recorded, "
            f"{rows} x {len(fields)} found",
        )
    stored = {k: v for k, v in meta.items() if k != INTEGRITY_KEY}
    if _content_hash(stored, fields, values) != expected_hash:
        raise DamagedFile(
            path,
            "its content (values, names or metadata) differs from the "
            "SHA-256 recorded when it was written",
        )
