"""How nsvctl compiles: the numba options and the check of the on-disk cache.

Every compiled function of nsvctl uses :data:`COMPILE`.  numba keeps the
machine code of such a function on disk (``__pycache__`` or
``NUMBA_CACHE_DIR``) and checks only the function's own source file before it
reuses it; code compiled in from other modules (the kernels inlined into the
engine, say) would stay stale after an edit.  :func:`drop_stale_cache`
deletes a module's cache when a module it compiles in is newer.
"""

from pathlib import Path

__all__ = ["COMPILE", "drop_stale_cache"]

#: Options of every compiled function of nsvctl: machine code cached on disk, and
#: IEEE arithmetic (``error_model="numpy"``): x/0 gives ±inf or NaN, which the
#: simulators report as a divergence, instead of a ZeroDivisionError check at
#: every division.
COMPILE = dict(cache=True, error_model="numpy")


def drop_stale_cache(dispatcher, dependencies):
    """Delete the cache of ``dispatcher``'s module if one of ``dependencies`` is newer.

    Parameters
    ----------
    dispatcher : numba dispatcher
        Any cached function of the module (its cache directory and file stem
        are the module's).
    dependencies : sequence of module
        The modules whose compiled code the module's functions contain.
    """
    cache = Path(dispatcher.stats.cache_path)
    stem = Path(dispatcher.py_func.__code__.co_filename).stem
    newest = max(Path(m.__file__).stat().st_mtime for m in dependencies)
    if any(index.stat().st_mtime < newest for index in cache.glob(f"{stem}.*.nbi")):
        for path in cache.glob(f"{stem}.*.nb[ic]"):
            path.unlink(missing_ok=True)
