"""A campaign's files in its output folder: the definition, the journal and the lock.

Three rules keep campaign data from being mixed, overwritten or written
outside the output folder ``out``:

* ``<out>/<name>.definition.json`` holds the campaign's definition
  (:meth:`Campaign.to_dict`) and its fingerprint (SHA-256 of that JSON),
  written before the first row.  ``resume`` with a different definition is
  refused, naming what differs (``seed: 11 -> 12``, ``cases: 8 -> 6``...);
  without ``resume`` any existing file of the campaign (:data:`OUTPUT_SUFFIXES`)
  is refused: nothing is appended to or overwritten.
* ``<out>/<name>.jsonl`` is the journal, one JSON row per case
  (:func:`journal_line`), each with the SHA-256 of its content
  (``row_sha256``, :func:`nsvctl.files.integrity.document_hash`).  A last line cut
  by a crash (no final newline) is truncated away before appending, and that
  case runs again; a complete line that is not UTF-8 JSON, not an object,
  without its checksum or whose content no longer matches it, or whose
  ``index`` is missing, duplicated or out of range, is refused as damaged
  (:class:`nsvctl.files.integrity.DamagedFile`) with its line number: no row is
  ever taken for what it is not.
* ``<out>/.nsvctl-campaign.lock`` is held for the whole run (``filelock``:
  ``flock`` on POSIX, ``msvcrt.locking`` on Windows; the system releases it
  when the process dies): a second run on the same folder is refused at once.
  The file itself stays (removing a lock file races with the next run taking
  it).
"""

from contextlib import contextmanager
import os

from filelock import FileLock, Timeout

from nsvctl.files.integrity import DamagedFile, document_hash
from nsvctl.files.jsonio import JSONError, json_ready, parse_json, read_json, to_json
from nsvctl.validate import check_output_folder

__all__ = [
    "LOCK_NAME",
    "OUTPUT_SUFFIXES",
    "output_path",
    "journal_path",
    "definition_path",
    "fingerprint",
    "folder_lock",
    "journal_line",
    "read_journal",
    "repair_journal",
    "complete_lines",
    "open_journal",
    "definition_changes",
    "ROW_CHECKSUM",
]

LOCK_NAME = ".nsvctl-campaign.lock"
"""The lock file a campaign holds in its folder while it runs."""
ROW_CHECKSUM = "row_sha256"
"""The key of a journal row's checksum."""
OUTPUT_SUFFIXES = (
    ".jsonl",
    ".definition.json",
    ".csv",
    "_summary.md",
    "_summary.json",
    "_histograms.png",
    "_scatter.png",
)
"""The files a campaign writes in its output folder: ``<name><suffix>``."""


def output_path(campaign, out, suffix):
    """Path of the campaign's file ``<name><suffix>`` in folder ``out``.

    Parameters
    ----------
    campaign : Campaign
    out : str
        The output folder.
    suffix : str
        The end of the file's name (``".jsonl"``, ...).

    Returns
    -------
    str
    """
    return os.path.join(out, campaign.name + suffix)


def journal_path(campaign, out):
    """Path of the campaign's JSON Lines journal in folder ``out``.

    Parameters
    ----------
    campaign, out
        As in :func:`output_path`.

    Returns
    -------
    str
    """
    return output_path(campaign, out, ".jsonl")


def definition_path(campaign, out):
    """Path of the campaign's definition file (with its fingerprint) in folder ``out``.

    Parameters
    ----------
    campaign, out
        As in :func:`output_path`.

    Returns
    -------
    str
    """
    return output_path(campaign, out, ".definition.json")


def fingerprint(definition):
    """SHA-256 (hex) of a definition dict, from its sorted-key JSON
    (:func:`nsvctl.files.integrity.document_hash`).

    Parameters
    ----------
    definition : dict
        A campaign's or tuning's definition (plain JSON values).

    Returns
    -------
    str
        64 hexadecimal digits.
    """
    return document_hash(definition)


@contextmanager
def folder_lock(out):
    """Hold the output folder's lock for the duration of the ``with`` block.

    The folder is created if needed (and proven writable) first.

    Parameters
    ----------
    out : str
        The output folder.

    Yields
    ------
    str
        The path of the lock file.

    Raises
    ------
    ValueError
        Another run holds the lock: refused at once, never waited for.
    """
    check_output_folder("out", out)
    path = os.path.join(out, LOCK_NAME)
    lock = FileLock(path, timeout=0)
    try:
        lock.acquire()
    except Timeout:
        raise ValueError(
            f"out={out!r}: another run (campaign or tuning) is using this "
            f"folder (it holds {path}); wait for it to end or choose another "
            "--out"
        ) from None
    try:
        yield path
    finally:
        lock.release()


def _flatten(value, prefix=""):
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            out.update(_flatten(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    return {prefix: value}


def definition_changes(old, new):
    """What differs between two definition dicts, as ``["seed: 11 -> 12", ...]``.

    Parameters
    ----------
    old, new : dict
        Two definitions.

    Returns
    -------
    list of str
        One line per changed entry (dotted key: old -> new), sorted by key.
    """
    a, b = _flatten(json_ready(old)), _flatten(json_ready(new))
    return [
        f"{k}: {a.get(k, '(absent)')!r} -> {b.get(k, '(absent)')!r}"
        for k in sorted(set(a) | set(b))
        if a.get(k, object()) != b.get(k, object())
    ]


def journal_line(row):
    """A row as its journal line: standard JSON with its :data:`ROW_CHECKSUM`, and a newline.

    Parameters
    ----------
    row : dict
        A result row (plain JSON values).

    Returns
    -------
    str
    """
    return to_json({**row, ROW_CHECKSUM: document_hash(row)}) + "\n"


def read_journal(path, cases=None):
    """Rows of a journal, ``{index: row}`` (a torn last line is left out).

    Parameters
    ----------
    path : str
    cases : int, optional
        The campaign's case count: an index outside ``[0, cases)`` is refused.

    Returns
    -------
    dict of int to dict
        The rows as they were recorded (without their checksum).

    Raises
    ------
    DamagedFile
        A `ValueError`: a complete line that is not UTF-8 JSON, not an object,
        without its checksum or that fails it, or whose ``index`` is missing,
        not an integer, out of range or already seen; the message gives the
        file and line number.
    """
    rows = {}
    if not os.path.exists(path):
        return rows
    for number, line in complete_lines(path):  # a torn last line: the case runs again
        index, row = _checked_row(f"{path}:{number}", line)
        if cases is not None and not 0 <= index < cases:
            raise DamagedFile(f"{path}:{number}", f"index={index}: must be in [0, {cases})")
        if index in rows:
            raise DamagedFile(f"{path}:{number}", f"index={index}: already recorded")
        rows[index] = row
    return rows


def complete_lines(path):
    """The complete lines of a journal file (those that end in a newline) with their
    numbers, from 1; a last line without its newline (torn by a crash) is left out.

    Parameters
    ----------
    path : str
        The journal file.

    Yields
    ------
    (int, bytes)
    """
    with open(path, "rb") as fh:
        for number, line in enumerate(fh, start=1):
            if not line.endswith(b"\n"):
                return
            yield number, line


def _checked_row(where, line):
    """(index, row) of one complete journal line, its checksum verified."""
    hint = "(delete the line to run its case again with --resume)"
    try:
        row = parse_json(line, where)
    except JSONError as exc:
        raise DamagedFile(where, f"not a JSON row ({exc.problem}) {hint}") from None
    if not isinstance(row, dict) or ROW_CHECKSUM not in row:
        raise DamagedFile(where, f"a row without its {ROW_CHECKSUM!r} {hint}")
    stored = row.pop(ROW_CHECKSUM)
    if stored != document_hash(row):
        raise DamagedFile(where, f"the row differs from its {ROW_CHECKSUM!r} {hint}")
    index = row.get("index")
    if not isinstance(index, int) or isinstance(index, bool):
        raise DamagedFile(where, f"row without an integer 'index' {hint}")
    return index, row


def repair_journal(path):
    """Truncate a torn last line (one without its newline); returns the bytes removed.

    Parameters
    ----------
    path : str
        The journal file.

    Returns
    -------
    int
        The bytes removed (0: the file was whole).
    """
    with open(path, "rb+") as fh:
        data = fh.read()
        if not data or data.endswith(b"\n"):
            return 0
        keep = data.rfind(b"\n") + 1
        fh.truncate(keep)
        return len(data) - keep


def _write_definition(path, definition):
    tmp = f"{path}.tmp"
    with open(tmp, "w") as fh:
        fh.write(
            to_json(
                {"fingerprint": fingerprint(definition), "definition": definition},
                indent=2,
                sort_keys=True,
            )
            + "\n"
        )
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def open_journal(campaign, out, resume):
    """Check ``out`` against the campaign and open its journal for appending.

    Call it holding :func:`folder_lock` (``out``).

    Parameters
    ----------
    campaign : Campaign
    out : str
        Output folder.
    resume : bool
        Continue the journal of the same definition.

    Returns
    -------
    (dict, file)
        The rows already recorded ``{index: row}`` and the journal open for
        appending (a torn last line removed).

    Raises
    ------
    ValueError
        Without ``resume``, an existing file of the campaign; with it, a
        journal whose definition differs (what differs is listed) or is missing,
        or a malformed journal (:func:`read_journal`).
    """
    journal, sidecar = journal_path(campaign, out), definition_path(campaign, out)
    definition = json_ready(campaign.to_dict())
    if not resume:
        for path in (output_path(campaign, out, suffix) for suffix in OUTPUT_SUFFIXES):
            if os.path.exists(path):
                raise ValueError(
                    f"{path} exists: pass --resume (resume=True) to continue "
                    "that campaign, or choose another --out; nothing was changed"
                )
    existing = [p for p in (journal, sidecar) if os.path.exists(p)]
    if not existing:
        _write_definition(sidecar, definition)
        return {}, open(journal, "a")
    if not os.path.exists(sidecar):
        raise ValueError(
            f"{journal}: has no definition file {os.path.basename(sidecar)}, so "
            "it cannot be checked to be this campaign; choose another --out"
        )
    try:
        stored = read_json(sidecar)
        stored_print, stored_definition = stored["fingerprint"], stored["definition"]
    except (JSONError, KeyError, TypeError) as exc:
        problem = f" ({exc.problem})" if isinstance(exc, JSONError) else ""
        raise ValueError(f"{sidecar}: not a campaign definition file{problem}") from None
    if stored_print != fingerprint(definition):
        changes = definition_changes(stored_definition, definition) or ["the fingerprint"]
        raise ValueError(
            f"{sidecar}: --resume with a different definition is refused (it "
            f"would mix two campaigns): {'; '.join(changes)}; choose another --out"
        )
    if os.path.exists(journal):
        repair_journal(journal)
    return read_journal(journal, campaign.cases), open(journal, "a")
