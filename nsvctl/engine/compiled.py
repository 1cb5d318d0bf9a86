"""How nsvctl compiles: the numba options, and a disk cache that never serves stale code.

Every compiled function of nsvctl uses :data:`COMPILE`.  numba keeps the
machine code of such a function on disk (``__pycache__`` or
``NUMBA_CACHE_DIR``) and checks only the function's own source file before it
reuses it; code compiled in from other modules (the kernels inlined into the
blocks, the aerodynamic fits into the winged cone's plant) would stay stale
after an edit of those.  So nsvctl keys its caches on all of its sources at
once: :func:`sources_hash` covers every module of ``nsvctl`` (its
subpackages included) and ``nsvctl.analysis``, and :func:`drop_stale_caches` (run when this module is
imported, before any compiled function of nsvctl is defined) deletes the machine code numba cached for nsvctl's modules when that
hash differs from the one recorded beside it.  The generated loop and block
modules of :mod:`nsvctl.engine.codegen` carry the same hash in their keys.  The
hashes are SHA-256 (:func:`content_hash`, also the hash nsvctl's files carry,
:mod:`nsvctl.files.integrity`).
"""

import atexit
from contextlib import contextmanager
import hashlib
import json
import os
from pathlib import Path
import tempfile

from filelock import FileLock
import numpy as np
from numba.core import cgutils, config, types as nbtypes
from numba.extending import intrinsic, overload
from numba.np.arrayobj import populate_array

from .notices import notice

__all__ = [
    "COMPILE",
    "BLOCK_JIT",
    "content_hash",
    "sources_hash",
    "drop_stale_caches",
    "numba_cache_folder",
    "cache_entry_files",
    "entry_lock",
    "record_entry",
    "verify_entry",
    "checked_entry",
    "has_cache_entry",
    "hash_key",
    "matrix_view",
    "vector_view",
]

#: Options of every compiled function of nsvctl: machine code cached on disk, and
#: IEEE arithmetic (``error_model="numpy"``): x/0 gives ±inf or NaN, which the
#: simulators report as a divergence, instead of a ZeroDivisionError check at
#: every division.
COMPILE = dict(cache=True, error_model="numpy")

#: Options of block functions: compiled into a loop or a dispatcher, inlined, never on
#: their own (so not cached by themselves).
BLOCK_JIT = {**{k: v for k, v in COMPILE.items() if k != "cache"}, "inline": "always"}

_PACKAGE = Path(__file__).resolve().parents[1]
#: The folders of nsvctl's sources: the package, each of its subpackages (each has its own
#: ``__pycache__``, so its own numba cache) and ``analysis``.
SOURCE_FOLDERS = tuple(
    dict.fromkeys(
        [
            _PACKAGE,
            *(init.parent.resolve() for init in sorted(_PACKAGE.glob("*/__init__.py"))),
            _PACKAGE.parent / "analysis",
        ]
    )
)


def content_hash(parts):
    """SHA-256 (hex) of a sequence of byte buffers (bytes, memoryviews, contiguous arrays).

    Parameters
    ----------
    parts : iterable of bytes-like
        Hashed in order, without copying.

    Returns
    -------
    str
        64 hex digits.
    """
    digest = hashlib.sha256()
    for part in parts:
        digest.update(part)
    return digest.hexdigest()


def hash_key(*parts):
    """A short hash of ``parts`` (their ``str`` joined): the keys of compiled parts.

    Parameters
    ----------
    *parts
        Anything with a ``str``.

    Returns
    -------
    str
        24 hexadecimal digits.
    """
    return hashlib.sha256("|".join(map(str, parts)).encode()).hexdigest()[:24]


def sources_hash():
    """SHA-256 of every Python source of nsvctl, its subpackages and nsvctl.analysis (names
    with their folder, and bytes: a module moved to another subpackage changes it).

    Returns
    -------
    str
        64 hexadecimal digits.
    """
    digest = hashlib.sha256()
    for folder in SOURCE_FOLDERS:
        for path in sorted(folder.glob("*.py")):
            digest.update(f"{folder.name}/{path.name}".encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


def numba_cache_folder(source_folder):
    """Where numba caches the machine code of the modules in ``source_folder``, by numba's
    own rule: ``NUMBA_CACHE_DIR`` if set, else ``__pycache__`` beside the sources when it is
    writable, else numba's user-wide cache; in the first and the last, a folder named after
    the source folder and a hash of its path (numba's ``get_suitable_cache_subpath``).

    Parameters
    ----------
    source_folder : str or pathlib.Path
        A folder of Python modules.

    Returns
    -------
    pathlib.Path
    """
    from numba.core.caching import UserProvidedCacheLocator
    from numba.misc.appdirs import AppDirs

    source_folder = Path(source_folder).resolve()
    subpath = UserProvidedCacheLocator.get_suitable_cache_subpath(str(source_folder / "m.py"))
    if config.CACHE_DIR:
        return Path(config.CACHE_DIR) / subpath
    in_tree = source_folder / "__pycache__"
    if os.access(source_folder, os.W_OK) or in_tree.is_dir() and os.access(in_tree, os.W_OK):
        return in_tree
    return Path(AppDirs(appname="numba", appauthor=False).user_cache_dir) / subpath


_MARKER = "nsvctl-sources.sha256"


def drop_stale_caches(current=None):
    """Delete numba's cached machine code of nsvctl's modules if nsvctl's sources changed
    since it was written (see the module docstring); returns the folders cleaned.

    Parameters
    ----------
    current : str, optional
        The :func:`sources_hash` of the sources (computed if not given).

    Returns
    -------
    list of pathlib.Path
    """
    current = sources_hash() if current is None else current
    cleaned = []
    for folder in SOURCE_FOLDERS:
        cache = numba_cache_folder(folder)
        marker = cache / _MARKER
        try:
            recorded = marker.read_text().strip()
        except OSError:
            recorded = None
        if recorded == current:
            continue
        for path in list(cache.glob("*.nbi")) + list(cache.glob("*.nbc")):
            path.unlink(missing_ok=True)
        try:
            cache.mkdir(parents=True, exist_ok=True)
            marker.write_text(current + "\n")
        except OSError:  # a read-only install: numba cannot cache there either
            continue
        cleaned.append(cache)
    return cleaned


_NUMBA_FILES = (".nbi", ".nbc")
"""Endings of numba's cache files: an index and its machine code."""


def cache_entry_files(folder, stem):
    """numba's cache files in ``folder`` of ``stem``: a generated module's functions
    (``<module>.<function>-…``) or one function of a module (``<module>.<function>``).

    Parameters
    ----------
    folder : str or pathlib.Path
        numba's cache folder.
    stem : str
        The entry: a generated module, or ``<module>.<function>``.

    Returns
    -------
    list of pathlib.Path
    """
    try:
        names = os.listdir(folder)  # about twice as fast as Path.glob in a long folder
    except OSError:
        return []
    cut = len(stem)
    return sorted(
        Path(folder) / name
        for name in names
        if name.startswith(stem)
        and name[cut : cut + 1] in (".", "-")
        and name.endswith(_NUMBA_FILES)
    )


def _digest(path):
    return content_hash([path.read_bytes()])


_RECORDED = {}  # (folder, stem) -> manifest of every entry recorded in this process


_LOCKS = {}


@contextmanager
def entry_lock(folder, stem):
    """An OS lock on numba's cache entry ``stem`` in ``folder`` (the file ``<stem>.lock``
    there), held while a process checks, compiles and records the entry: a second process
    that needs it waits, then finds it whole and loads it, instead of finding files whose
    checksums are not recorded yet and discarding them.  Re-entrant in a process; no
    lock where the folder cannot be written (numba cannot cache there either).

    Parameters
    ----------
    folder, stem
        As in :func:`cache_entry_files`.

    Yields
    ------
    None
    """
    path = str(Path(folder) / f"{stem}.lock")
    try:
        Path(folder).mkdir(parents=True, exist_ok=True)
        lock = _LOCKS.setdefault(path, FileLock(path))
        lock.acquire()
    except OSError:
        yield
        return
    try:
        yield
    finally:
        lock.release()


def record_entry(folder, stem, manifest):
    """Write the checksums of numba's cache files of ``stem`` into ``manifest`` (JSON), so
    that a damaged file is found before numba loads it (:func:`verify_entry`); nothing is
    written when they are unchanged (a process that compiled nothing writes nothing).

    Recorded again when the process exits: numba adds a file and rewrites the index when
    a function of the entry compiles for new argument types later in the run (a batch
    after a single run).

    Parameters
    ----------
    folder, stem
        As in :func:`cache_entry_files`.
    manifest : str or pathlib.Path
        The JSON file of the checksums.
    """
    _RECORDED[(str(folder), stem)] = manifest
    entries = {path.name: _digest(path) for path in cache_entry_files(folder, stem)}
    manifest = Path(manifest)
    try:
        if json.loads(manifest.read_text()) == entries:
            return
    except (OSError, ValueError):
        pass
    try:
        fd, tmp = tempfile.mkstemp(dir=manifest.parent, suffix=".tmp")
    except OSError:  # a read-only install: numba cannot cache there either
        return
    with os.fdopen(fd, "w") as fh:
        json.dump(entries, fh)
    os.replace(tmp, manifest)


@atexit.register
def _record_again():
    for (folder, stem), manifest in list(_RECORDED.items()):
        try:
            with entry_lock(folder, stem):
                record_entry(folder, stem, manifest)
        except OSError:  # a cache gone or read-only by now
            pass


def verify_entry(folder, stem, manifest):
    """Discard numba's cache files of ``stem`` (with a notice) unless every one of them has
    the checksum :func:`record_entry` wrote into ``manifest``; True if it discarded them.

    Parameters
    ----------
    folder, stem, manifest
        As in :func:`record_entry`.

    Returns
    -------
    bool
    """
    files = cache_entry_files(folder, stem)
    if not files:
        return False
    try:
        recorded = json.loads(Path(manifest).read_text())
        damaged = [path.name for path in files if recorded.get(path.name) != _digest(path)]
    except (OSError, ValueError, AttributeError):
        damaged = ["its checksums"]
    if not damaged:
        return False
    notice(
        f"compile cache: discarded the damaged or unverified entry of {stem} "
        f"({', '.join(damaged)}); it is compiled again"
    )
    for path in files:
        path.unlink(missing_ok=True)
    Path(manifest).unlink(missing_ok=True)
    return True


def _entry(function, whole_module=False):
    """(numba's cache folder, entry stem) of the module-level Python ``function``: its own
    files, or with ``whole_module`` those of every function of its module."""
    source = Path(function.__code__.co_filename)
    return (
        numba_cache_folder(source.parent),
        source.stem if whole_module else f"{source.stem}.{function.__name__}",
    )


def has_cache_entry(function):
    """True if numba has machine code on disk for the module-level Python ``function``.

    Parameters
    ----------
    function : callable
        A module-level Python function.

    Returns
    -------
    bool
    """
    folder, stem = _entry(function)
    return any(folder.glob(f"{stem}-*.nbi"))


def checked_entry(function, load, whole_module=False):
    """``load()`` (which compiles ``function``, a module-level function of nsvctl, or loads
    it from numba's cache of nsvctl's modules) between :func:`verify_entry` and
    :func:`record_entry` of its cache files, their checksums kept beside them.

    ``whole_module``: the entry is every function of ``function``'s module, under one
    lock and one record, for functions that call one another: numba writes a callee's
    files when it compiles a caller (a batch runner writes the single run's
    ``integrate``), and a record of the caller's files alone would leave those
    unrecorded, to be discarded as damaged by the next process that loads the callee.

    Parameters
    ----------
    function : callable
        A module-level function of nsvctl.
    load : callable
        Compiles or loads ``function``; called with no arguments.
    whole_module : bool
        Whether the entry is every function of the module.

    Returns
    -------
    object
        What ``load()`` returns.
    """
    folder, stem = _entry(function, whole_module)
    manifest = folder / f"{stem}.sha256"
    with entry_lock(folder, stem):
        verify_entry(folder, stem, manifest)
        result = load()
        record_entry(folder, stem, manifest)
    return result


def matrix_view(a, rows, cols):
    """The first ``rows * cols`` floats of the contiguous 1-D array ``a`` as a
    (rows, cols) matrix sharing its memory.

    In compiled code this is a view built in place (no call into numba's
    reshape helper, about 20 ns saved per call); ``a`` must be contiguous and
    long enough, which the blocks' work layouts guarantee.

    Parameters
    ----------
    a : ndarray
        Contiguous, 1-D, at least ``rows * cols`` long.
    rows, cols : int

    Returns
    -------
    ndarray (rows, cols)
    """
    return a[: rows * cols].reshape(rows, cols)


def _view(context, builder, signature, args, ndim, first, dims):
    """An array view of ``ndim`` dimensions into ``args[0]`` (float64, contiguous) from
    element ``args[first]`` (0 if None) with the dimensions ``args[dims]``: no meminfo (not
    reference counted), the shape exactly as given."""
    source = context.make_array(signature.args[0])(context, builder, value=args[0])
    view = context.make_array(nbtypes.Array(nbtypes.float64, ndim, "C"))(context, builder)
    intp = context.get_value_type(nbtypes.intp)

    def wide(value):
        return builder.sext(value, intp) if value.type != intp else value

    shape = [wide(args[i]) for i in dims]
    itemsize = context.get_constant(nbtypes.intp, 8)
    strides = [itemsize] if ndim == 1 else [builder.mul(shape[1], itemsize), itemsize]
    data = source.data if first is None else builder.gep(source.data, [wide(args[first])])
    populate_array(
        view,
        data=data,
        shape=cgutils.pack_array(builder, shape),
        strides=cgutils.pack_array(builder, strides),
        itemsize=itemsize,
        meminfo=None,
    )
    return view._getvalue()


@intrinsic
def _matrix_view(typingctx, a, rows, cols):
    def codegen(context, builder, signature, args):
        return _view(context, builder, signature, args, 2, None, (1, 2))

    return nbtypes.Array(nbtypes.float64, 2, "C")(a, rows, cols), codegen


@overload(matrix_view, inline="always")
def _matrix_view_overload(a, rows, cols):
    if isinstance(a, nbtypes.Array) and a.ndim == 1 and a.dtype == nbtypes.float64:
        return lambda a, rows, cols: _matrix_view(a, rows, cols)


def param_record(a, start, like):
    """The floats of ``a`` from ``start`` as one record of the structured dtype of ``like``
    (an empty array of it), sharing their memory: a block's parameters by name,
    ``p["tau"]`` or ``p.tau`` (:attr:`CompiledSystem.param_dtype`).

    In compiled code a pointer into ``a`` typed as the record (no copy); ``a`` must
    hold the record's floats from ``start``, which the loop's layout guarantees.
    """
    size = like.dtype.itemsize // 8
    return a[start : start + size].view(dtype=like.dtype, type=np.recarray)[0]


@intrinsic
def _param_record(typingctx, a, start, like):
    record = like.dtype

    def codegen(context, builder, signature, args):
        data = context.make_array(signature.args[0])(context, builder, value=args[0]).data
        return builder.bitcast(builder.gep(data, [args[1]]), context.get_value_type(record))

    return record(a, start, like), codegen


@overload(param_record, inline="always")
def _param_record_overload(a, start, like):
    if (
        isinstance(a, nbtypes.Array)
        and a.ndim == 1
        and a.dtype == nbtypes.float64
        and isinstance(like, nbtypes.Array)
        and isinstance(like.dtype, nbtypes.Record)
    ):
        return lambda a, start, like: _param_record(a, start, like)


def vector_view(a, start, size):
    """``a[start:start + size]`` of the contiguous 1-D array ``a``, sharing its memory.

    In compiled code a view built in place, whose length is ``size`` itself: with
    constant ``start`` and ``size`` (a fused loop's calls) the length is a constant
    the compiler sees through an inlined block function (no clamping against the
    length of ``a``, no reference count), so the block's loops over its channels
    unroll.  ``a`` must be long enough, which the loop's layout guarantees.

    Parameters
    ----------
    a : ndarray
        Contiguous, 1-D.
    start, size : int

    Returns
    -------
    ndarray (size,)
    """
    return a[start : start + size]


@intrinsic
def _vector_view(typingctx, a, start, size):
    def codegen(context, builder, signature, args):
        return _view(context, builder, signature, args, 1, 1, (2,))

    return nbtypes.Array(nbtypes.float64, 1, "C")(a, start, size), codegen


@overload(vector_view, inline="always")
def _vector_view_overload(a, start, size):
    if isinstance(a, nbtypes.Array) and a.ndim == 1 and a.dtype == nbtypes.float64:
        return lambda a, start, size: _vector_view(a, start, size)


drop_stale_caches()  # before any cached compiled function of nsvctl is loaded
