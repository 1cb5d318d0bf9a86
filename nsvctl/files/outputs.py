"""Where the command line writes: one rule for every command's output folder.

Every command that writes files (``paper``, ``compare``, ``bounds``,
``replay --out``, ``campaign``, ``tune``) writes into its ``--out`` folder
only if that folder

* does not exist or is empty: it becomes the command's own, marked by a file
  :data:`MARKER` that names its owner (e.g. ``nsvctl campaign 'paper_eps30'``)
  and lists what the owner wrote there; or
* is already that owner's own (same command; same campaign, tuning or
  replayed case) and holds nothing but what the marker lists.

Anything else is refused before anything runs: a folder holding another
command's outputs, another campaign's or tuning's, a replay of another case,
or any file nsvctl did not write there.  Earlier outputs of the same owner
are never replaced silently: ``paper``, ``compare``, ``bounds`` and
``replay`` refuse them unless ``--overwrite``, which removes them first (the
entries the marker lists, and only those); ``campaign`` continues them with
``--resume`` (under the journal's own rules); ``tune`` continues its own
tuning (its rule: rerun on the same folder to extend it).

While a command writes, the marker says so (its process id): what is in the folder then, or
after that run was killed, is taken as that owner's, and the owner's own rules decide (a
campaign's or tuning's lock refuses a second run at once; ``--resume`` continues a killed one).

Nothing a one-shot command (``paper``, ``compare``, ``bounds``, ``replay``) leaves looks
finished.  A run that stops early (Ctrl-C, an error) marks the folder incomplete
(``"incomplete": true`` in the marker, with a notice naming the folder); the same command
run on it again replaces those outputs, without ``--overwrite``, so the rerun finishes it.  A
part of the outputs written as a whole (a configuration's folder of ``paper``) is written
under a temporary name and moved into place when complete (:func:`staged`), so a stopped run
leaves only whole parts.  The user's own files are never touched: a folder holding any
file nsvctl did not write is refused, incomplete or not.

A write that fails for lack of space (or any other reason the system gives
without a path) names the file (:func:`naming_path`) or, failing that, the
output folder.
"""

from contextlib import contextmanager
import json
import logging
import os
import shutil

from .jsonio import read_json
from .naming import naming_path
from ..interrupts import raise_if_interrupted
from ..validate import check_choice, check_output_folder

__all__ = ["MARKER", "EXISTING", "output_folder", "naming_path", "staged"]

MARKER = ".nsvctl-outputs.json"
"""The file that names a folder's owner and lists what it wrote."""
EXISTING = ("refuse", "replace", "keep")
"""What :func:`output_folder` does with the owner's earlier outputs."""
PARTIAL = ".partial"
"""The suffix of an entry being written by :func:`staged` (a hidden name beside it)."""

_log = logging.getLogger("nsvctl")


def _read_marker(folder):
    """(owner, written, pid of the run writing there now or None, whether a run stopped
    before it finished)."""
    path = os.path.join(folder, MARKER)
    try:
        marker = read_json(path)
        running, incomplete = marker.get("running"), marker.get("incomplete", False)
        if running is not None and not isinstance(running, int):
            raise TypeError(running)
        if not isinstance(incomplete, bool):
            raise TypeError(incomplete)
        return marker["owner"], set(marker["written"]), running, incomplete
    except (OSError, ValueError, KeyError, TypeError):
        raise ValueError(
            f"{path}: not an nsvctl outputs marker (damaged or not nsvctl's); choose another --out"
        ) from None


def _write_marker(folder, owner, written, running=None, incomplete=False):
    path = os.path.join(folder, MARKER)
    with naming_path(path):
        with open(f"{path}.tmp", "w", encoding="utf-8") as fh:
            json.dump(
                {
                    "owner": owner,
                    "written": sorted(written),
                    **({"running": running} if running is not None else {}),
                    **({"incomplete": True} if incomplete else {}),
                },
                fh,
                indent=1,
            )
            fh.write("\n")
        os.replace(f"{path}.tmp", path)


def _entries(folder):
    return {e for e in os.listdir(folder) if e not in (MARKER, f"{MARKER}.tmp")}


@contextmanager
def output_folder(
    folder, owner, *, existing="refuse", flag="--overwrite", option="--out", adopt=None
):
    """Claim ``folder`` for ``owner`` (the module's rule), and record what the block writes.

    Parameters
    ----------
    folder : str
        The output folder (created if needed, proven writable).
    owner : str
        Who writes, e.g. ``"nsvctl paper"`` or ``"nsvctl campaign 'c'"``.
    existing : {"refuse", "replace", "keep"}
        The owner's earlier outputs in the folder: refused (naming ``flag``),
        removed first, or kept (a run that continues them).
    flag : str
        The option that allows them, for the message.
    option : str
        The option that named the folder, for the messages.
    adopt : str, optional
        With ``existing="keep"``: a folder written before this rule (no
        marker) is taken as the owner's if it holds this file, the owner's
        definition, which the owner then checks (a campaign's
        ``<name>.definition.json``, a tuning's ``definition.json``).

    Yields
    ------
    str
        ``folder``.  What the block creates in it is added to the marker,
        also when the block raises; a block that raises before writing
        anything into a new claim leaves no marker (nor the folder, if it
        was created here).  An `OSError` without a file name raised in the
        block is re-raised naming the folder.  With ``existing`` "refuse" or
        "replace" (a one-shot command), a block that raises (Ctrl-C included)
        after writing marks the folder incomplete, and the owner's next claim
        replaces those outputs whatever ``existing`` says.

    Raises
    ------
    ValueError
        The folder holds another owner's outputs, files nsvctl did not write,
        or (``existing="refuse"``) this owner's earlier outputs: nothing is
        changed.
    """
    check_choice("existing", existing, EXISTING)
    created = not os.path.exists(folder)
    check_output_folder(option, folder)
    present = _entries(folder)
    incomplete, running = False, None
    if os.path.exists(os.path.join(folder, MARKER)):
        previous, written, running, incomplete = _read_marker(folder)
        if running is not None and previous == owner:
            written |= present  # a run of this owner is writing, or was killed: its files
    elif present and existing == "keep" and adopt in present:
        previous, written = owner, set(present)  # checked by the owner's own rules
    elif present:
        raise ValueError(
            f"{option}={folder!r}: holds files nsvctl did not write "
            f"({_some(present)}); choose an empty or new folder"
        )
    else:
        previous, written = owner, set()
    if previous != owner:
        raise ValueError(
            f"{option}={folder!r}: holds the outputs of {previous}; {owner} "
            "writes only into an empty folder or its own: choose another "
            f"{option}"
        )
    foreign = present - written
    if foreign:
        raise ValueError(
            f"{option}={folder!r}: holds files {owner} did not write "
            f"({_some(foreign)}); choose an empty or new folder"
        )
    if incomplete and existing == "refuse":
        _log.warning(
            f"{option}={folder!r}: replacing the incomplete outputs of an earlier "
            f"{owner} that stopped before it finished ({_some(present)})"
        )
        existing = "replace"
    if present and existing == "refuse":
        how = "" if running is None else f" that is running or was killed (process {running})"
        raise ValueError(
            f"{option}={folder!r}: holds the outputs of an earlier {owner}{how} "
            f"({_some(present)}); pass {flag} to replace them, or choose another "
            f"{option}"
        )
    if existing == "replace":
        for entry in present:
            target = os.path.join(folder, entry)
            if os.path.isdir(target) and not os.path.islink(target):
                shutil.rmtree(target)
            else:
                os.remove(target)
        written = set()
    _write_marker(folder, owner, written, running=os.getpid())
    before = _entries(folder)
    try:
        with naming_path(folder):
            yield folder
        raise_if_interrupted()  # a Ctrl-C lost on the way: the outputs are not finished
    except BaseException as exc:
        if not written and not _entries(folder):  # refused before writing: leave no trace
            os.remove(os.path.join(folder, MARKER))
            if created:
                os.rmdir(folder)
        else:
            stopped = existing != "keep"  # a one-shot command: not finished
            _write_marker(folder, owner, written | (_entries(folder) - before), incomplete=stopped)
            if stopped:
                why = "interrupted" if isinstance(exc, KeyboardInterrupt) else "it failed"
                _log.warning(
                    f"{option}={folder!r}: incomplete ({why}); the same command "
                    "run again replaces its outputs"
                )
        raise
    _write_marker(folder, owner, written | (_entries(folder) - before))


@contextmanager
def staged(path):
    """Write a folder ``path`` whole or not at all: the block writes into a temporary
    folder beside it (``.<name>.partial``), which is moved to ``path`` when the block
    ends; if the block raises (Ctrl-C included), the temporary folder is removed.

    Parameters
    ----------
    path : str
        The folder to write.  If it exists (the Python API writing again where it wrote
        before; :func:`output_folder` has removed a command's earlier outputs), it is
        replaced only once the new one is complete.

    Yields
    ------
    str
        The temporary folder to write into.
    """
    head, name = os.path.split(os.path.abspath(path))
    partial, old = (os.path.join(head, f".{name}{suffix}") for suffix in (PARTIAL, ".old"))
    for left in (partial, old):  # left by a run that was killed
        if os.path.lexists(left):
            shutil.rmtree(left)
    os.makedirs(partial)
    try:
        yield partial
        if os.path.isdir(path) and not os.path.islink(path):
            os.rename(path, old)
        os.rename(partial, path)
    except BaseException as exc:
        shutil.rmtree(partial, ignore_errors=True)
        named = getattr(exc, "filename", None)
        if isinstance(exc, OSError) and isinstance(named, str) and named.startswith(partial):
            # named as the file the user asked for, not its temporary name
            raise OSError(
                exc.errno,
                exc.strerror or " ".join(str(exc).split()),
                os.path.join(path, os.path.relpath(named, partial)),
            ) from None
        raise
    shutil.rmtree(old, ignore_errors=True)


def _some(entries, shown=3):
    names = sorted(entries)
    more = f" and {len(names) - shown} more" if len(names) > shown else ""
    return ", ".join(names[:shown]) + more
