"""What the parts of nsvctl register with the engine, which imports none of them.

* **Function tables** (:class:`FunctionTable`): block functions, each compiled on its own
  as a C-callable function of the :data:`SIGNATURE` (:class:`TableFunction`, generated
  from the function) when a loop first needs it, which the linked tier
  (:mod:`nsvctl.engine.linking`) calls.  A table registers itself when it is made, so the
  blocks and vehicles that make one at import register it then; :func:`table` finds a
  table by its key (``<module>.dispatch``) and :func:`table_function` one of its
  functions (``<module>.dispatch[k]``), importing that module if no table of the key is
  registered yet (the second process of :func:`nsvctl.engine.linking.compile_tables`
  starts from nothing).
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
    "TableFunction",
    "tables",
    "table",
    "table_function",
    "register_module_loader",
    "StepHook",
    "register_step_hook",
    "step_hook",
    "register_leaf_conversion",
    "as_compiled",
]

# ------------------------------------------------------------------ function tables

#: C signature of a block function called through its address: ``f(t, x*, u*, p*, work*,
#: out*, dims*)`` with ``dims`` = [nx, nu, np, nwork, nout]; returns 0 when it ran,
#: 1 when it raised.
SIGNATURE = types.int32(
    types.float64, *([types.CPointer(types.float64)] * 5), types.CPointer(types.int64)
)

_TABLES = {}  # key -> FunctionTable, in the order they registered


@njit(**BLOCK_JIT)
def block_arrays(x, u, p, w, out, dims):
    """The arrays a C-callable block function gets (see :data:`SIGNATURE`).

    Parameters
    ----------
    x, u, p, w, out : pointer
        The C pointers of :data:`SIGNATURE`.
    dims : pointer
        The 5 sizes: of x, u, p, w, out.

    Returns
    -------
    tuple
        The five arrays.
    """
    d = carray(dims, (5,))
    return (
        carray(x, (d[0],)),
        carray(u, (d[1],)),
        carray(p, (d[2],)),
        carray(w, (d[3],)),
        carray(out, (d[4],)),
    )


class FunctionTable:
    """Block functions registered with the engine as a table, each compiled on its own
    as a C-callable function (:class:`TableFunction`) the first time a loop needs it.

    The tuple ``functions`` is the table's only description: function ``k`` is its
    :class:`TableFunction` ``units[k]`` (key ``<module>.dispatch[k]``), whose source is
    generated from the function (:meth:`TableFunction.source`), so a new function is one
    more entry.  Each is written into nsvctl's compile cache as a module of its own
    (named by a hash of the function, all it calls and nsvctl's sources) and compiled
    once per install, when the first loop that calls it runs; numba caches it there, so
    that loops made of these functions, in any later process, compile nothing of them,
    and a loop compiles none of the functions it does not call.

    Parameters
    ----------
    module : str
        The name of the module that makes the table: the table's key is
        ``<module>.dispatch`` (:func:`table` imports ``module`` to find it).
    functions : sequence of numba functions
        Block functions ``f(t, x, u, p, y)`` or, with a work array, ``f(t, x, u, p, work,
        y)``.
    seconds : sequence of float
        The CPU time the compile of each function takes, in the order of ``functions``
        (measured by ``benchmarks/bench_compile.py``).
    """

    def __init__(self, module, functions, seconds):
        if not (isinstance(module, str) and all(part.isidentifier() for part in module.split("."))):
            raise ValueError(
                f"module={module!r}: must be a module name (dotted identifiers), since it "
                "keys the table and is written into its generated functions"
            )
        self.functions = tuple(functions)
        self.key = f"{module}.dispatch"
        try:
            estimates = tuple(float(s) for s in seconds)
        except (TypeError, ValueError):
            estimates = ()
        if len(estimates) != len(self.functions) or not all(s > 0 for s in estimates):
            raise ValueError(
                f"function table {self.key}: seconds={seconds!r}: must be one positive "
                f"estimate per function ({len(self.functions)})"
            )
        self.units = tuple(
            TableFunction(f"{self.key}[{k}]", f, _takes_work(f, self.key), s)
            for k, (f, s) in enumerate(zip(self.functions, estimates))
        )
        _TABLES[self.key] = self

    def __contains__(self, f):
        return any(f is g for g in self.functions)

    def unit(self, f):
        """The :class:`TableFunction` of the function ``f`` of this table."""
        return next(u for u in self.units if u.function is f)

    @property
    def seconds(self):
        """The CPU time the compile of all its functions takes (the sum of their estimates)."""
        return sum(u.seconds for u in self.units)


class TableFunction:
    """One function of a :class:`FunctionTable`, compiled on its own as a C-callable
    function of the :data:`SIGNATURE` (``call(t, x, u, p, w, out, dims)``), or loaded from
    the compile cache.

    Parameters
    ----------
    key : str
        ``<module>.dispatch[k]``: the table's key and the function's number in it.
    function : numba function
        The block function.
    work : bool
        Whether it takes a work array.
    seconds : float
        The CPU time its compile takes.
    """

    def __init__(self, key, function, work, seconds):
        self.key, self.function, self.work, self.seconds = key, function, work, seconds
        self._compiled = self._hash = None

    @property
    def name(self):
        """The function's name."""
        return self.function.__name__

    def source(self, key):
        """The text of the module of the C-callable function ``call``, which calls the
        function registered under ``key`` (:func:`nsvctl.engine.codegen.registered_functions`)."""
        work = "W, " if self.work else ""
        return (
            "\n".join(
                [
                    f"# nsvctl table function {self.key!r} ({self.name}): generated by "
                    "nsvctl.engine.registry from the table's function, do not edit.",
                    "from numba import cfunc",
                    "from nsvctl.engine.registry import SIGNATURE, block_arrays",
                    "from nsvctl.engine.codegen import registered_functions",
                    f"(_f,) = registered_functions({key!r})",
                    "",
                    "",
                    "@cfunc(SIGNATURE, cache=True, error_model='numpy')",
                    "def call(t, x, u, p, w, out, dims):",
                    "    X, U, P, W, O = block_arrays(x, u, p, w, out, dims)",
                    "    try:",
                    f"        _f(t, X, U, P, {work}O)",
                    "    except Exception:  # noqa: BLE001 (numba matches no narrower class)",
                    "        return 1",
                    "    return 0",
                ]
            )
            + "\n"
        )

    def hash(self):
        """The hash of what the function's machine code depends on (the function, all it
        calls and nsvctl's sources): its module is ``nsvctl_table_<hash>``."""
        if self._hash is None:
            text, _ = _module_loader()[1]([self.function])
            self._hash = hash_key("table", self.key, text)
        return self._hash

    def address(self):
        """The C function's address, compiling it or loading it from numba's cache (its
        files checksummed, :func:`nsvctl.engine.codegen.load_module`)."""
        if self._compiled is None:
            key = self.hash()
            module = _module_loader()[0](f"table_{key}", self.source(key), [self.function], key)
            self._compiled = module.call
        return self._compiled.address

    def is_compiled(self):
        """True if the function is compiled in this process or cached on disk."""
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
    """The function table of key ``key`` (``<module>.dispatch``), importing its module
    if it has not registered yet; None if no table has that key.

    Parameters
    ----------
    key : str
        ``<module>.dispatch``.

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


def table_function(key):
    """The function of key ``key`` (``<table key>[k]``, :attr:`TableFunction.key`) of a
    function table, importing the table's module if it has not registered yet
    (:func:`table`); None if no table has such a function.

    Parameters
    ----------
    key : str
        ``<module>.dispatch[k]``.

    Returns
    -------
    TableFunction or None
    """
    head, bracket, number = key.partition("[")
    if not (bracket and number.endswith("]") and number[:-1].isdigit()):
        return None
    found, k = table(head), int(number[:-1])
    return found.units[k] if found is not None and k < len(found.units) else None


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
