"""How nsvctl compiles: the numba options and the check of the on-disk cache.

Every compiled function of nsvctl uses :data:`COMPILE`.  numba keeps the
machine code of such a function on disk (``__pycache__`` or
``NUMBA_CACHE_DIR``) and checks only the function's own source file before it
reuses it; code compiled in from other modules (the kernels inlined into the
engine, say) would stay stale after an edit.  :func:`drop_stale_cache`
deletes a module's cache when a module it compiles in is newer.
"""

from pathlib import Path

from numba.core import cgutils, types as nbtypes
from numba.extending import intrinsic, overload
from numba.np.arrayobj import populate_array

__all__ = ["COMPILE", "drop_stale_cache", "matrix_view"]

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


def matrix_view(a, rows, cols):
    """The first ``rows * cols`` floats of the contiguous 1-D array ``a`` as a
    (rows, cols) matrix sharing its memory.

    In compiled code this is a view built in place (no call into numba's
    reshape helper, about 20 ns saved per call); ``a`` must be contiguous and
    long enough, which the blocks' work layouts guarantee.
    """
    return a[:rows * cols].reshape(rows, cols)


@intrinsic
def _matrix_view(typingctx, a, rows, cols):
    matrix = nbtypes.Array(nbtypes.float64, 2, "C")

    def codegen(context, builder, signature, args):
        source = context.make_array(signature.args[0])(context, builder, value=args[0])
        view = context.make_array(matrix)(context, builder)
        intp = context.get_value_type(nbtypes.intp)
        nrows = builder.sext(args[1], intp) if args[1].type != intp else args[1]
        ncols = builder.sext(args[2], intp) if args[2].type != intp else args[2]
        itemsize = context.get_constant(nbtypes.intp, 8)
        populate_array(view, data=source.data,
                       shape=cgutils.pack_array(builder, [nrows, ncols]),
                       strides=cgutils.pack_array(builder, [builder.mul(ncols, itemsize),
                                                            itemsize]),
                       itemsize=itemsize, meminfo=None)
        return view._getvalue()

    return matrix(a, rows, cols), codegen


@overload(matrix_view, inline="always")
def _matrix_view_overload(a, rows, cols):
    if isinstance(a, nbtypes.Array) and a.ndim == 1 and a.dtype == nbtypes.float64:
        return lambda a, rows, cols: _matrix_view(a, rows, cols)
