"""What the parts of nsvctl register with the engine, which imports none of them.

* **Function tables** (:class:`FunctionTable`): block functions compiled together as one
  C-callable dispatcher of the :data:`SIGNATURE`, which the linked tier
  (:mod:`nsvctl.engine.linking`) calls.  A table registers itself when it is made, so the
  blocks and vehicles that make one at import register it then; :func:`table` finds a
  table by its key (``<module>.<dispatcher>``), importing that module if no table of
  the key is registered yet (the second process of
  :func:`nsvctl.engine.linking.compile_tables` starts from nothing).
* **The per-step hook** (:class:`StepHook`, :func:`register_step_hook`): the compiled
  function every integrator calls at every grid point, and how a batch prepares and
  reads its accumulators.  The generated loop modules and the linked tier's runners
  import it as ``observe`` from this module.
* **The leaf conversion** (:func:`register_leaf_conversion`): what turns a block of a loop
  into a compiled block (a python-control linear system into its compiled form), or
  says why it cannot be one.

A lookup that finds nothing registered first calls the loaders of
:func:`nsvctl.engine.add_registrant_loader` (``nsvctl`` adds the load of its public API,
which imports every module that registers), so each registry is complete in any process
that runs a loop.
"""

import importlib
from typing import Callable, NamedTuple

from numba import carray, cfunc, njit, types

from . import load_registrants
from .compiled import BLOCK_JIT, checked_entry, has_cache_entry

__all__ = ["SIGNATURE", "block_arrays", "FunctionTable", "tables", "table", "StepHook",
           "register_step_hook", "step_hook", "register_leaf_conversion", "as_compiled"]

# ------------------------------------------------------------------ function tables

#: C signature of a block function called through its address: ``f(t, x*, u*, p*, work*,
#: out*, dims*)`` with ``dims`` = [nx, nu, np, nwork, nout, which]; returns 0 when it ran,
#: 1 when it raised.
SIGNATURE = types.int32(types.float64, *([types.CPointer(types.float64)] * 5),
                        types.CPointer(types.int64))

_TABLES = {}            # key -> FunctionTable, in the order they registered


@njit(**BLOCK_JIT)
def block_arrays(x, u, p, w, out, dims):
    """The arrays a C-callable block function gets (see :data:`SIGNATURE`), and ``which``.

    Parameters
    ----------
    x, u, p, w, out : pointer
        The C pointers of :data:`SIGNATURE`.
    dims : pointer
        The 6 sizes: of x, u, p, w, out, then ``which``.

    Returns
    -------
    tuple
        The five arrays and ``which``.
    """
    d = carray(dims, (6,))
    return (carray(x, (d[0],)), carray(u, (d[1],)), carray(p, (d[2],)), carray(w, (d[3],)),
            carray(out, (d[4],)), d[5])


class FunctionTable:
    """Block functions compiled together as one C-callable dispatcher, registered with the
    engine as it is made.

    ``dispatch(t, x, u, p, w, out, dims)`` (a module-level function of the
    :data:`SIGNATURE`) calls ``functions[which]``.  It is compiled once per
    install and cached by numba with nsvctl's own modules, so that loops made
    of these functions compile nothing of them.  ``seconds``: the CPU time that
    compile takes (measured by ``benchmarks/bench_compile.py``).
    """

    def __init__(self, functions, dispatch, seconds):
        self.functions, self.dispatch, self.seconds = tuple(functions), dispatch, seconds
        self.key = f"{dispatch.__module__}.{dispatch.__name__}"
        self._compiled = None
        _TABLES[self.key] = self

    def __contains__(self, f):
        return any(f is g for g in self.functions)

    def number(self, f):
        """The ``which`` of ``f``."""
        return next(i for i, g in enumerate(self.functions) if g is f)

    def address(self):
        """The dispatcher's address, compiling it or loading it from numba's cache."""
        if self._compiled is None:                   # numba's cache files checksummed
            self._compiled = checked_entry(self.dispatch, lambda: cfunc(
                SIGNATURE, cache=True, error_model="numpy")(self.dispatch))
        return self._compiled.address

    def is_compiled(self):
        """True if the dispatcher is compiled in this process or cached on disk."""
        return self._compiled is not None or has_cache_entry(self.dispatch)


def tables():
    """The registered function tables, in the order they registered (every module that
    registers one imported first, :func:`nsvctl.engine.load_registrants`).

    Returns
    -------
    tuple of FunctionTable
    """
    load_registrants()
    return tuple(_TABLES.values())


def table(key):
    """The function table of key ``key`` (``<module>.<dispatcher>``), importing its module
    if it has not registered yet; None if no table has that key.

    Parameters
    ----------
    key : str
        ``<module>.<dispatcher>``.

    Returns
    -------
    FunctionTable or None
    """
    found = _TABLES.get(key)
    module = key.rpartition(".")[0]
    if found is None and module:
        try:
            importlib.import_module(module)
        except ImportError:
            return None
        found = _TABLES.get(key)
    return found


# ------------------------------------------------------------------ the per-step hook

class StepHook(NamedTuple):
    """The per-step hook of every compiled loop.

    Attributes
    ----------
    function : numba function
        ``function(acc, t, w, mp)``, called at every grid point with the accumulator
        ``acc`` of the case, the time, ``w = [outputs | inputs | states]`` and ``mp =
        (positions, settings)``; it must do nothing when ``acc`` is empty (a run that
        keeps no accumulator).
    size : int
        Floats of one case's accumulator.
    signals : tuple of str
        The labels (outputs or states of the loop) at ``positions``, in order.
    settings : callable
        ``settings(limits, t_skip)``: one case's settings (a float array) from its
        limits (:attr:`nsvctl.engine.batch.CaseBatch.moment_limits`).
    new : callable
        ``new(n)``: the accumulators of ``n`` cases, an array (n, size).
    finalize : callable
        ``finalize(acc, failed)``: the dict of results of the accumulators.
    """
    function: object
    size: int
    signals: tuple
    settings: Callable
    new: Callable
    finalize: Callable


_STEP_HOOK = []


def register_step_hook(hook):
    """Make ``hook`` (a :class:`StepHook`) the per-step hook of every compiled loop.

    Parameters
    ----------
    hook : StepHook

    Raises
    ------
    ValueError
        If another hook function is registered already: numba caches the loops with
        the hook compiled in, so there is one for every process.
    """
    if not isinstance(hook, StepHook):
        raise ValueError(f"hook={hook!r}: must be a StepHook")
    if _STEP_HOOK and _STEP_HOOK[0].function is not hook.function:
        raise ValueError(f"register_step_hook: the hook {_STEP_HOOK[0].function!r} is "
                         f"registered already; {hook.function!r} cannot replace it")
    _STEP_HOOK[:] = [hook]


def step_hook():
    """The registered :class:`StepHook`.

    Returns
    -------
    StepHook

    Raises
    ------
    RuntimeError
        If none is registered (nsvctl's own registers when ``nsvctl`` is imported).
    """
    if not _STEP_HOOK:
        load_registrants()
    if not _STEP_HOOK:
        raise RuntimeError("no per-step hook is registered with nsvctl's engine "
                           "(importing nsvctl registers its metrics)")
    return _STEP_HOOK[0]


def __getattr__(name):
    if name == "observe":          # what the generated loop modules import
        return step_hook().function
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# ------------------------------------------------------------------ the leaf conversion

_LEAF_CONVERSION = []


def register_leaf_conversion(convert):
    """Make ``convert(system) -> CompiledSystem`` the conversion of a loop's blocks: it
    returns a compiled block itself, converts what it can (a python-control linear
    system) and raises ValueError with the reason for anything else.

    Parameters
    ----------
    convert : callable
        ``convert(system) -> CompiledSystem``.
    """
    _LEAF_CONVERSION[:] = [convert]


def as_compiled(system):
    """``system`` as a compiled block by the registered conversion (see
    :func:`register_leaf_conversion`), or ValueError with the reason it cannot be one.

    Parameters
    ----------
    system : control.InputOutputSystem

    Returns
    -------
    CompiledSystem
    """
    if not _LEAF_CONVERSION:
        load_registrants()
    if not _LEAF_CONVERSION:
        raise RuntimeError("no leaf conversion is registered with nsvctl's engine "
                           "(importing nsvctl registers the conversion of its blocks)")
    return _LEAF_CONVERSION[0](system)
