"""What the parts of nsvctl register with the engine, which imports none of them.

* **Function tables** (:class:`FunctionTable`): block functions compiled together as one
  C-callable dispatcher of the :data:`SIGNATURE`, generated from the table's tuple of
  functions, which the linked tier (:mod:`nsvctl.engine.linking`) calls.  A table
  registers itself when it is made, so the blocks and vehicles that make one at import
  register it then; :func:`table` finds a table by its key (``<module>.dispatch``),
  importing that module if no table of the key is registered yet (the second process of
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

from numba import carray, njit, types

from . import load_registrants
from .compiled import BLOCK_JIT, hash_key

__all__ = [
    "SIGNATURE",
    "block_arrays",
    "FunctionTable",
    "tables",
    "table",
    "register_module_loader",
    "StepHook",
    "register_step_hook",
    "step_hook",
    "register_leaf_conversion",
    "as_compiled",
]

# ------------------------------------------------------------------ function tables

#: C signature of a block function called through its address: ``f(t, x*, u*, p*, work*,
#: out*, dims*)`` with ``dims`` = [nx, nu, np, nwork, nout, which]; returns 0 when it ran,
#: 1 when it raised.
SIGNATURE = types.int32(
    types.float64, *([types.CPointer(types.float64)] * 5), types.CPointer(types.int64)
)

_TABLES = {}  # key -> FunctionTable, in the order they registered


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
    return (
        carray(x, (d[0],)),
        carray(u, (d[1],)),
        carray(p, (d[2],)),
        carray(w, (d[3],)),
        carray(out, (d[4],)),
        d[5],
    )


class FunctionTable:
    """Block functions compiled together as one C-callable dispatcher, registered with the
    engine as it is made.

    The tuple ``functions`` is the table's only description: function ``k`` is the one
    the dispatcher calls when ``which`` is ``k`` (:meth:`number`), and the dispatcher's
    source is generated from the tuple (:meth:`source`), so a new function is one more
    entry.  The dispatcher, ``dispatch(t, x, u, p, w, out, dims)`` of the
    :data:`SIGNATURE`, is written into nsvctl's compile cache as a module of its own
    (named by a hash of the functions and of nsvctl's sources) and compiled once per
    install; numba caches it there, so that loops made of these functions, in any later
    process, compile nothing of them.

    Parameters
    ----------
    module : str
        The name of the module that makes the table: the table's key is
        ``<module>.dispatch`` (:func:`table` imports ``module`` to find it).
    functions : sequence of numba functions
        Block functions ``f(t, x, u, p, y)`` or, with a work array, ``f(t, x, u, p, work,
        y)``.
    seconds : float
        The CPU time the dispatcher's compile takes (measured by
        ``benchmarks/bench_compile.py``).
    """

    def __init__(self, module, functions, seconds):
        if not (isinstance(module, str) and all(part.isidentifier() for part in module.split("."))):
            raise ValueError(
                f"module={module!r}: must be a module name (dotted identifiers), since it "
                "keys the table and is written into its generated dispatcher"
            )
        self.functions, self.seconds = tuple(functions), seconds
        self.key = f"{module}.dispatch"
        self.works = tuple(_takes_work(f, self.key) for f in self.functions)
        self._compiled = self._hash = None
        _TABLES[self.key] = self

    def __contains__(self, f):
        return any(f is g for g in self.functions)

    def number(self, f):
        """The ``which`` of ``f``."""
        return next(i for i, g in enumerate(self.functions) if g is f)

    def source(self, key):
        """The text of the module of the dispatcher, whose functions are those registered
        under ``key`` (:func:`nsvctl.engine.codegen.registered_functions`)."""
        names = [f"_f{k}" for k in range(len(self.functions))]
        lines = [
            f"# nsvctl function table {self.key!r}: generated by nsvctl.engine.registry "
            "from the table's functions, do not edit.",
            "from numba import cfunc",
            "from nsvctl.engine.registry import SIGNATURE, block_arrays",
            "from nsvctl.engine.codegen import registered_functions",
            f"({', '.join(names)},) = registered_functions({key!r})",
            "",
            "",
            "@cfunc(SIGNATURE, cache=True, error_model='numpy')",
            "def dispatch(t, x, u, p, w, out, dims):",
            "    X, U, P, W, O, which = block_arrays(x, u, p, w, out, dims)",
            "    try:",
        ]
        last = len(names) - 1
        for k, (name, f, work) in enumerate(zip(names, self.functions, self.works)):
            call = f"{name}(t, X, U, P, {'W, ' if work else ''}O)  # {f.__name__!r}"
            if last == 0:
                lines.append(f"        {call}")
            else:
                lines += [
                    f"        {'else' if k == last else ('if' if k == 0 else 'elif')}"
                    f"{f' which == {k}' if k < last else ''}:",
                    f"            {call}",
                ]
        lines += [
            "    except Exception:  # noqa: BLE001 (numba matches no narrower class)",
            "        return 1",
            "    return 0",
        ]
        return "\n".join(lines) + "\n"

    def hash(self):
        """The hash of what the dispatcher's machine code depends on (the functions, all
        they call and nsvctl's sources): its module is ``nsvctl_table_<hash>``."""
        if self._hash is None:
            text, _ = _module_loader()[1](self.functions)
            self._hash = hash_key("table", self.key, text)
        return self._hash

    def address(self):
        """The dispatcher's address, compiling it or loading it from numba's cache (its
        files checksummed, :func:`nsvctl.engine.codegen.load_module`)."""
        if self._compiled is None:
            key = self.hash()
            module = _module_loader()[0](f"table_{key}", self.source(key), self.functions, key)
            self._compiled = module.dispatch
        return self._compiled.address

    def is_compiled(self):
        """True if the dispatcher is compiled in this process or cached on disk."""
        return self._compiled is not None or _module_loader()[2](f"nsvctl_table_{self.hash()}")


def _takes_work(f, key):
    """True if the block function ``f`` takes a work array (six arguments), False if it
    takes five; ValueError for any other."""
    code = getattr(getattr(f, "py_func", f), "__code__", None)
    count = code.co_argcount if code is not None else None
    if count not in (5, 6):
        raise ValueError(
            f"function table {key}: {getattr(f, '__name__', f)!r} takes "
            f"{count} arguments; a block function takes (t, x, u, p, y) or "
            "(t, x, u, p, work, y)"
        )
    return count == 6


_MODULE_LOADER = []


def register_module_loader(load, fingerprint, cached_on_disk):
    """How the tables write, key and find their generated modules (the compiler's own:
    :func:`nsvctl.engine.codegen.load_module`, :func:`~nsvctl.engine.codegen.fingerprint`
    and :func:`~nsvctl.engine.codegen.cached_on_disk`, registered as it is imported).

    Parameters
    ----------
    load : callable
        ``load(name, source, functions=None, key=None)``: writes and imports a generated
        module, as :func:`nsvctl.engine.codegen.load_module`.
    fingerprint : callable
        ``fingerprint(functions)``: the key of the functions a module calls, as
        :func:`nsvctl.engine.codegen.fingerprint`.
    cached_on_disk : callable
        ``cached_on_disk(stem)``: whether a generated module is compiled in the cache, as
        :func:`nsvctl.engine.codegen.cached_on_disk`.
    """
    _MODULE_LOADER[:] = [(load, fingerprint, cached_on_disk)]


def _module_loader():
    if not _MODULE_LOADER:
        load_registrants()
    if not _MODULE_LOADER:
        raise RuntimeError(
            "no module loader is registered with nsvctl's engine "
            "(importing nsvctl.engine.codegen registers it)"
        )
    return _MODULE_LOADER[0]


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
        raise ValueError(
            f"register_step_hook: the hook {_STEP_HOOK[0].function!r} is "
            f"registered already; {hook.function!r} cannot replace it"
        )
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
        raise RuntimeError(
            "no per-step hook is registered with nsvctl's engine "
            "(importing nsvctl registers its metrics)"
        )
    return _STEP_HOOK[0]


def __getattr__(name):
    if name == "observe":  # what the generated loop modules import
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
        raise RuntimeError(
            "no leaf conversion is registered with nsvctl's engine "
            "(importing nsvctl registers the conversion of its blocks)"
        )
    return _LEAF_CONVERSION[0](system)
