"""The linked tier of the loop compiler: a new loop runs at once from blocks compiled one by one.

A fused loop (:mod:`nsvctl.engine.codegen`) compiles the whole interconnection as one
function, which numba must type and optimise again for every new structure.
The linked tier compiles each *block* once instead, as a C-callable function
(a numba ``cfunc`` of the signature ``int32(t, x*, u*, p*, work*, out*)``)
cached on disk under a hash of the block's own functions and sizes, and runs
every loop with one interpreter compiled once for all loops: it calls the
blocks through their addresses in the order :func:`nsvctl.engine.codegen.evaluation_order`
gives, gathering each block's inputs by wiring tables read from the same
connection maps (:func:`nsvctl.engine.codegen.flatten`) the fused loop is written
from.  A loop made of blocks that some earlier loop already used compiles
nothing; a new block costs its own compilation (a fraction of a second to a
second or two), not the loop's.

Both tiers run the same block functions in the same order on the same
memory layout (links, work, parameters) with the same integrators
(``loop_template.py``), so they give the same numbers to the last bit; the
fused tier is faster per step (everything inlined) and pays for it with a
longer compile.  :func:`nsvctl.engine.codegen.compile_system` picks the tier.
"""

import logging
import os
import subprocess
import sys
import threading
import time
import traceback
from pathlib import Path

import numpy as np
from llvmlite import ir
from numba import njit
from numba.core import types as nbtypes
from numba.core.errors import TypingError
from numba.extending import intrinsic

from . import registry
from .blockcheck import BlockError
from .compiled import COMPILE, hash_key

log = logging.getLogger("nsvctl")

__all__ = [
    "compile_tables",
    "forks",
    "table_shares",
    "record_like",
    "call_block",
    "parts",
    "pending",
    "own_table",
    "block_addresses",
    "program",
    "rhs",
    "sizes",
    "CALL_COLUMNS",
]

#: Columns of the call table of a linked loop: what the interpreter does, in order.
#: ``kind`` 0: a block's output (into the links), 1: its state derivative (into dx),
#: 2: copy its state into the links (a block whose output is its state), 3 and 4: its
#: model stage (into its work) from its state (3) or its inputs (4), 5: copy ``count``
#: floats of W from ``work`` to ``out`` (model values an earlier stage computed,
#: :func:`nsvctl.engine.codegen.model_plan`).  The last five
#: columns are the ``dims`` the C function gets (:data:`nsvctl.engine.registry.SIGNATURE`).
CALL_COLUMNS = (
    "kind",
    "address",
    "x",
    "u",
    "p",
    "work",
    "out",
    "gather_start",
    "gather_end",
    "count",
    "nx",
    "nu",
    "np",
    "nw",
    "nout",
)
DIMS = CALL_COLUMNS.index("nx")
"""Index in :data:`CALL_COLUMNS` of the first size column (``nx``)."""


@intrinsic
def call_block(typingctx, address, t, x, xo, u, uo, p, po, w, wo, out, oo, dims, do):
    """Call the C function at ``address`` as ``f(t, &x[xo], &u[uo], &p[po], &w[wo],
    &out[oo], &dims.flat[do])``.

    The arrays are contiguous float64 arrays (``dims`` an int64 array), the offsets
    integers; the function returns an int32 status (0: it ran, 1: the block raised).

    Parameters
    ----------
    typingctx : object
        numba's typing context (given by ``@intrinsic``; a caller passes the rest).
    address : int
        The C function's address.
    t : float
        Time (s).
    x, u, p, w, out : ndarray
        The arrays.
    xo, uo, po, wo, oo : int
        The offsets in them.
    dims : ndarray of int64
        The sizes the function reads.
    do : int
        The offset in ``dims``.

    Returns
    -------
    int32
        The status.
    """

    def codegen(context, builder, signature, args):
        double_ptr = ir.DoubleType().as_pointer()
        fnty = ir.FunctionType(
            ir.IntType(32), [ir.DoubleType()] + [double_ptr] * 5 + [ir.IntType(64).as_pointer()]
        )
        target = builder.inttoptr(args[0], fnty.as_pointer())
        pointers = []
        for k in range(6):
            typ, array, offset = signature.args[2 + 2 * k], args[2 + 2 * k], args[3 + 2 * k]
            data = context.make_array(typ)(context, builder, value=array).data
            pointers.append(builder.gep(data, [offset]))
        return builder.call(target, [args[1]] + pointers)

    arrays = (x, u, p, w, out)
    if not all(isinstance(a, nbtypes.Array) and a.dtype == nbtypes.float64 for a in arrays):
        return None
    if not (isinstance(dims, nbtypes.Array) and dims.dtype == nbtypes.int64):
        return None
    return nbtypes.int32(address, t, x, xo, u, uo, p, po, w, wo, out, oo, dims, do), codegen


# ------------------------------------------------------------------ blocks

_ADDRESSES = {}  # key of a compiled part -> its addresses, this process


def __getattr__(name):
    if name == "TABLES":
        import warnings

        warnings.warn(
            "nsvctl.engine.linking.TABLES is deprecated and will be removed in "
            "0.5.0: use nsvctl.engine.registry.tables()",
            DeprecationWarning,
            stacklevel=2,
        )
        return registry.tables()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


_HEADER = [
    "import numpy as np",
    "from numba import cfunc, carray, njit",
    "from nsvctl.engine.registry import SIGNATURE",
    "from nsvctl.engine.codegen import registered_functions",
    "from nsvctl.engine.compiled import param_record",
]


def _cfunc(role, call, cacheable):
    """The C-callable ``role`` that runs ``call`` and returns 1 if it raised.  The call is
    made in a function of its own (``_<role>_call``, not inlined): numba's ``try`` does
    not catch what a function inlined into it (``inline="always"``, every block
    function) raises, and the C wrapper would print "Exception ignored in" and return
    0, as if the block had run.  Only the C function calls ``_<role>_call``, so numba
    generates neither of its own wrappers for it (Python's, a C function's): 0.03 s of a
    new model stage's 0.65 s compile (median of 12 interleaved pairs, faster in 8)."""
    return [
        "",
        f"@njit(cache={cacheable}, error_model='numpy', no_cpython_wrapper=True, "
        "no_cfunc_wrapper=True)",
        f"def _{role}_call(t, x, u, p, w, out, dims):",
        f"    {call}",
        "",
        f"@cfunc(SIGNATURE, cache={cacheable}, error_model='numpy')",
        f"def {role}(t, x, u, p, w, out, dims):",
        "    try:",
        f"        _{role}_call(t, x, u, p, w, out, dims)",
        "    except Exception:  # noqa: BLE001 (numba matches no narrower class)",
        "        return 1",
        "    return 0",
    ]


def record_like(leaf):
    """The text of an empty array of the dtype of ``leaf``'s parameter record, the last
    argument of :func:`nsvctl.engine.compiled.param_record` in a generated module.

    Parameters
    ----------
    leaf : CompiledSystem
        A block with named parameters.

    Returns
    -------
    str
        Python source.
    """
    return f"np.zeros(0, dtype=np.dtype({leaf.param_dtype.descr!r}))"


def _block_source(key, leaf, cacheable):
    """The text of the module that makes ``leaf``'s own functions C-callable."""
    sizes = {"x": leaf.nstates, "u": leaf.ninputs, "p": len(leaf.param_vector())}
    work = f"carray(w, ({leaf.work},)), " if leaf.work else ""
    lines = [
        f"# nsvctl block module {key} ({leaf.name!r}): generated by nsvctl.engine.linking, do not "
        "edit.",
        *_HEADER,
        f"_update, _output = registered_functions({key!r})",
    ]
    p = f"carray(p, ({sizes['p']},))"
    if leaf.named_params:
        lines.append(f"_R = {record_like(leaf)}")
        p = f"param_record({p}, 0, _R)"
    for role, f, nout in (
        ("update", leaf.compiled_update, leaf.nstates),
        ("output", leaf.compiled_output, leaf.noutputs),
    ):
        if f is not None:
            lines += _cfunc(
                role,
                f"_{role}(t, carray(x, ({sizes['x']},)), carray(u, "
                f"({sizes['u']},)), {p}, {work}carray(out, ({nout},)))",
                cacheable,
            )
    return "\n".join(lines) + "\n"


def _model_source(key, leaf, cacheable):
    """The text of the module that makes ``leaf``'s model stage C-callable: it reads
    its argument from ``x`` and writes into ``out`` (the front of the block's work).
    Blocks with the same model functions share it."""
    lines = [
        f"# nsvctl model stage module {key} ({leaf.name!r}): generated by nsvctl.engine.linking, "
        "do not edit.",
        *_HEADER,
        f"(_stage,) = registered_functions({key!r})",
    ]
    lines += _cfunc(
        "model",
        f"_stage(carray(x, ({leaf.model.size},)), carray(out, ({leaf.model.writes},)))",
        cacheable,
    )
    return "\n".join(lines) + "\n"


def _own_functions(leaf):
    return [leaf.compiled_update, leaf.compiled_output]


def own_table(leaf):
    """The registered function table (:func:`nsvctl.engine.registry.tables`) that holds
    ``leaf``'s functions, or None.

    Parameters
    ----------
    leaf : CompiledSystem

    Returns
    -------
    FunctionTable or None
    """
    return next(
        (
            table
            for table in registry.tables()
            if all(f is None or f in table for f in _own_functions(leaf))
        ),
        None,
    )


def parts(leaf, fingerprint, model=True):
    """What ``leaf`` needs compiled, as ``[(kind, key, cacheable, functions)]``: ``kind``
    ``"update"`` or ``"output"`` (one function of a registered function table: its
    :attr:`~nsvctl.engine.registry.TableFunction.key`, and the function), ``"block"``
    (its own functions, not a table's) or ``"model"`` (its model stage); ``key`` a hash
    of what their machine code depends on.

    Parameters
    ----------
    leaf : CompiledSystem
    fingerprint : callable
        :func:`nsvctl.engine.codegen.fingerprint`.
    model : bool
        False: leave out the model stage (a loop that copies its values from an earlier
        stage, :func:`nsvctl.engine.codegen.model_plan`, never calls it).

    Returns
    -------
    list of tuple
    """
    out = []
    table = own_table(leaf)
    if table is not None:
        out += [
            (role, table.unit(f).key, True, [f])
            for role, f in zip(("update", "output"), _own_functions(leaf))
            if f is not None
        ]
    else:
        text, cacheable = fingerprint(_own_functions(leaf))
        out.append(
            (
                "block",
                hash_key(
                    "block",
                    text,
                    leaf.nstates,
                    leaf.ninputs,
                    leaf.noutputs,
                    len(leaf.param_vector()),
                    leaf.work,
                    cacheable,
                    leaf.named_params and leaf.param_dtype.descr,
                ),
                cacheable,
                _own_functions(leaf),
            )
        )
    if model and leaf.model is not None:
        text, cacheable = fingerprint([leaf.model.compiled])
        out.append(
            (
                "model",
                hash_key("model", text, leaf.model.size, leaf.model.writes, cacheable),
                cacheable,
                [leaf.model.compiled],
            )
        )
    return out


def _ready(kind, key, cached_on_disk):
    unit = registry.table_function(key)
    if unit is not None:
        return unit.is_compiled()
    return key in _ADDRESSES or cached_on_disk(f"nsvctl_{kind}_{key}")


def pending(leaves, fingerprint, cached_on_disk, copied=()):
    """The parts (:func:`parts`) of ``leaves`` that are neither loaded in this process
    nor compiled on disk, each once: ``[(block name, kind, key, functions)]``.

    Parameters
    ----------
    leaves : list of CompiledSystem
    fingerprint : callable
        :func:`nsvctl.engine.codegen.fingerprint`.
    cached_on_disk : callable
        ``cached_on_disk(module name)``: whether the generated module
        ``nsvctl_<kind>_<key>`` of a part is compiled on disk.
    copied : collection of int
        The leaves (by index) whose model stage the loop replaces by copies
        (:func:`nsvctl.engine.codegen.model_plan`): it is not compiled.

    Returns
    -------
    list of tuple
    """
    seen, out = set(), []
    for b, leaf in enumerate(leaves):
        for kind, key, _, functions in parts(leaf, fingerprint, b not in copied):
            if key not in seen and not _ready(kind, key, cached_on_disk):
                out.append((leaf.name, kind, key, functions))
            seen.add(key)
    return out


def table_shares(keys, here_extra=0.0, there_extra=0.0):
    """How :func:`compile_tables` splits the table functions ``keys``: ``(here, there)``,
    the functions compiled in this process and in a second one (none on a single core).

    The split balances the two processes' seconds (each function's ``seconds``), this one
    starting from ``here_extra`` (what it compiles meanwhile: a loop's own blocks and
    model stages) and the other from ``there_extra`` (starting Python and importing
    nsvctl).

    Parameters
    ----------
    keys : sequence of str
        The functions' keys (:attr:`nsvctl.engine.registry.TableFunction.key`).
    here_extra, there_extra : float
        Seconds each process spends first.

    Returns
    -------
    here, there : list of nsvctl.engine.registry.TableFunction
    """
    units = sorted((registry.table_function(key) for key in keys), key=lambda t: -t.seconds)
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    if len(units) < 2 or (cores or 1) < 2:
        return units, []
    here, there = [], []
    for t in units:  # each to the process that is done sooner so far
        (
            there
            if there_extra + sum(x.seconds for x in there)
            <= here_extra + sum(x.seconds for x in here)
            else here
        ).append(t)
    return here, there


def forks():
    """True if :func:`compile_tables` forks its second process: on Linux, from a process
    that runs no other thread (a thread holding a lock at the fork would leave the child
    waiting on it forever), so the child starts with everything imported.  Otherwise it
    starts a new Python process, which imports nsvctl first.

    Returns
    -------
    bool
    """
    return (
        sys.platform.startswith("linux")
        and hasattr(os, "memfd_create")
        and threading.active_count() == 1
    )


def _forked(there):
    """Fork a process that compiles the table functions ``there`` and exits, its output
    (numba's warnings, a traceback) going to an anonymous file in memory, as a new
    process's does to a pipe; ``(pid, file)``."""
    for stream in (sys.stdout, sys.stderr):  # what the parent has buffered, written once
        if stream is not None:
            stream.flush()
    output = os.fdopen(os.memfd_create("nsvctl-compile"), "w+b")
    pid = os.fork()
    if pid == 0:  # the child: compile, then leave without running the parent's exit code
        status = 1
        try:
            os.dup2(output.fileno(), 1)
            os.dup2(output.fileno(), 2)
            for t in there:
                t.address()
            status = 0
        except BaseException:  # noqa: BLE001 (any failure: the parent compiles them itself)
            traceback.print_exc()
        finally:
            if sys.stderr is not None:
                sys.stderr.flush()
            os._exit(status)
    return pid, output


def _started(there):
    """Start a new Python process that compiles the table functions ``there``."""
    package = str(Path(__file__).resolve().parents[2])
    path = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    return subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys\nfrom nsvctl.engine import registry\n"
            "for key in sys.argv[1:]:\n    registry.table_function(key).address()",
            *[t.key for t in there],
        ],
        env={**os.environ, "PYTHONPATH": os.pathsep.join([package] + path)},
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )


def _finished(child):
    """Wait for the second process (:func:`_forked`'s or a :class:`subprocess.Popen`); the
    end of its output if it failed, else None."""
    if isinstance(child, tuple):
        pid, output = child
        _, status = os.waitpid(pid, 0)
        with output:
            if os.waitstatus_to_exitcode(status) == 0:
                return None
            output.seek(0)
            errors = output.read()
    else:
        _, errors = child.communicate()
        if child.returncode == 0:
            return None
    return errors.decode(errors="replace").strip()[-2000:]


def compile_tables(keys, meanwhile=None, here_extra=0.0, there_extra=0.0):
    """Compile the table functions ``keys``, split by :func:`table_shares`: on two cores
    or more, a share compiles in a second process (forked, :func:`forks`, or a new
    Python process) at the same time as the rest here, so that the first loop after an
    install waits for about half of their compile.  numba's cache of the functions'
    generated modules passes them on: this process then loads them (checked) as any
    later one would.  If the second process fails, this one compiles its share too.

    Parameters
    ----------
    keys : sequence of str
        Keys of functions of registered function tables
        (:attr:`nsvctl.engine.registry.TableFunction.key`).
    meanwhile : callable, optional
        What else this process compiles (a loop's own blocks and model stages), run here
        while the second process compiles its share, even when no table function is due;
        ``meanwhile()`` returns the CPU seconds it spent.
    here_extra, there_extra : float
        Estimated seconds of ``meanwhile`` and of starting the second process
        (:func:`table_shares`).

    Returns
    -------
    float
        The CPU seconds this process spent (the other process's are its own).
    """
    if not keys:
        return 0.0 if meanwhile is None else meanwhile()
    start = time.process_time()
    here, there = table_shares(keys, here_extra, there_extra)
    child = None
    if there:
        child = _forked(there) if forks() else _started(there)
    try:
        for t in here:
            t.address()
        if meanwhile is not None:
            meanwhile()
    finally:
        if child is not None:
            failure = _finished(child)
            if failure is not None:
                log.debug(
                    "compiling %s in a second process failed (%s): compiling them here",
                    [t.key for t in there],
                    failure,
                )
    for t in there:
        t.address()
    return time.process_time() - start


def _compiled(leaf, load, name, source, functions, key):
    """``load(name, source, functions, key)``: the module of a user's block or model stage,
    its C functions compiled as it loads; numba's refusal to type them (a misspelt
    parameter name, a call numba does not support) becomes a :class:`BlockError` naming
    the block."""
    try:
        return load(name, source, functions, key)
    except TypingError as exc:
        lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
        reason = next(
            (
                line
                for line in lines
                if "not found" in line or "Unknown" in line or "has no attribute" in line
            ),
            lines[-1] if lines else "",
        )
        raise BlockError(
            f"block {leaf.name!r}: its functions do not compile with numba: {reason}"
        ) from None


def block_addresses(leaf, load, fingerprint, tables=True, model=True):
    """The addresses of ``leaf``'s functions, compiling them or loading them from the
    disk cache.

    Parameters
    ----------
    leaf : nsvctl.engine.system.CompiledSystem
    load : callable
        ``load(name, source, functions, key) -> module``: writes (once) and
        imports a generated module (:func:`nsvctl.engine.codegen.load_module`).
    fingerprint : callable
        ``fingerprint(functions) -> (text, cacheable)`` (:func:`nsvctl.engine.codegen.fingerprint`).
    tables : bool
        False: compile only the parts that are not functions of nsvctl's tables (what
        :func:`compile_tables` runs meanwhile); their addresses are then left out.
    model : bool
        False: not its model stage (the loop copies its values, :func:`parts`); its
        address is then 0.

    Returns
    -------
    dict, float
        ``{"update", "output", "model"}`` addresses (0 where it has none), and the CPU
        seconds it took.
    """
    found, spent = {"update": 0, "output": 0, "model": 0}, 0.0
    for kind, key, cacheable, functions in parts(leaf, fingerprint, model):
        unit = registry.table_function(key)
        if not tables and unit is not None:
            continue
        if key not in _ADDRESSES:
            start = time.process_time()
            if unit is not None:
                _ADDRESSES[key] = (unit.address(),)
            elif kind == "block":
                module = _compiled(
                    leaf, load, f"block_{key}", _block_source(key, leaf, cacheable), functions, key
                )
                _ADDRESSES[key] = tuple(
                    getattr(module, role).address if f is not None else 0
                    for role, f in zip(("update", "output"), functions)
                )
            else:
                module = _compiled(
                    leaf, load, f"model_{key}", _model_source(key, leaf, cacheable), functions, key
                )
                _ADDRESSES[key] = (module.model.address,)
            spent += time.process_time() - start
        if kind == "block":
            found["update"], found["output"] = _ADDRESSES[key]
        else:
            found[kind] = _ADDRESSES[key][0]
    return found, spent


# ------------------------------------------------------------------ wiring


def program(flat, order, addresses, plan):
    """The wiring tables of a linked loop (what its ``prog`` argument holds).

    Parameters
    ----------
    flat : nsvctl.engine.codegen.Flat
    order : list of int
        Output evaluation order (:func:`nsvctl.engine.codegen.evaluation_order`).
    addresses : list of dict
        Each leaf's addresses (:func:`block_addresses`).
    plan : dict
        The model stages replaced by copies (:func:`nsvctl.engine.codegen.model_plan`).

    Returns
    -------
    tuple of ndarray
        ``(head, calls, gather, sources, coefs)``: ``head`` = [NY, NLY, NLU,
        NW, first output row]; ``calls`` one row per call (:data:`CALL_COLUMNS`);
        ``gather`` one row (target, start, end, run) per gathered link input (its
        index in LU), then per system output (its index in y), over the terms
        ``sources`` (indices into [LY | u]) and ``coefs``: ``run`` 0 is one target,
        the sum of its terms; ``run`` 1 copies the consecutive sources of its unit
        terms into as many consecutive targets (the inputs a block takes from
        another block's outputs, which one row gathers for the whole run).
    """
    leaves = flat.leaves
    gather, sources, coefs, calls = [], [], [], []
    staged = set()
    segment = [0]  # the first gather row of the call (or of the outputs) being gathered

    def add_row(target, terms):
        """A gather row for ``target``, or one more copy of the run the call's last row is
        (the next target from the next link, or the next input: never from LY into u)."""
        unit = len(terms) == 1 and terms[0][1] == 1.0
        if unit and len(gather) > segment[0]:
            last, first, end, run = gather[-1]
            j = terms[0][0]
            if run and target == last + end - first and j == sources[-1] + 1 and j != flat.nly:
                gather[-1] = (last, first, end + 1, 1)
                sources.append(j)
                coefs.append(1.0)
                return
        gather.append((target, len(sources), len(sources) + len(terms), int(unit)))
        sources.extend(j for j, _ in terms)
        coefs.extend(c for _, c in terms)

    def row(kind, b, address, out, start, nout):
        leaf = leaves[b]
        calls.append(
            (
                kind,
                address,
                flat.state[b],
                flat.leaf_input[b],
                flat.params[b],
                flat.work[b],
                out,
                start,
                len(gather),
                leaf.nstates,
                leaf.nstates,
                leaf.ninputs,
                flat.params[b + 1] - flat.params[b],
                leaf.work,
                nout,
            )
        )

    def call(kind, b, out, which_inputs, nout):
        start = segment[0] = len(gather)
        for i in flat.leaf_input[b] + np.asarray(which_inputs, dtype=int):
            add_row(i, flat.input_terms(i))
        leaf, found = leaves[b], addresses[b]
        if leaf.model is not None and b not in staged:  # before the block's first call
            staged.add(b)
            if b in plan:  # copies, then the block's gather and call
                for source, target, count in plan[b]:
                    calls.append(
                        (5, 0, 0, 0, 0, source, target, start, start, count)
                        + (0,) * (len(CALL_COLUMNS) - DIMS)
                    )
            else:
                row(
                    3 if leaf.model.reads == "state" else 4,
                    b,
                    found["model"],
                    flat.work[b],
                    start,
                    leaf.work,
                )
                start = segment[0] = len(gather)
        role = "output" if kind == 0 else "update"
        row(kind, b, found.get(role, 0), out, start, nout)

    for b in order:
        leaf = leaves[b]
        if leaf.compiled_output is None:
            start = len(gather)
            row(2, b, 0, flat.leaf_output[b], start, leaf.nstates)
        else:
            call(0, b, flat.leaf_output[b], leaf.feedthrough_inputs, leaf.noutputs)
    for b, leaf in enumerate(leaves):
        if leaf.nstates:
            call(
                1,
                b,
                flat.state[b],
                [i for i in range(leaf.ninputs) if i not in leaf.feedthrough_inputs],
                leaf.nstates,
            )
    first_output = segment[0] = len(gather)
    for i in range(flat.Cout.shape[0]):
        add_row(i, flat.output_terms(i))
    head = np.array(
        [flat.Cout.shape[0], flat.nly, flat.nlu, int(flat.work[-1]), first_output], dtype=np.int64
    )
    return (
        head,
        np.array(calls, dtype=np.int64).reshape(-1, len(CALL_COLUMNS)),
        np.array(gather, dtype=np.int64).reshape(-1, 4),
        np.array(sources, dtype=np.int64),
        np.array(coefs, dtype=float),
    )


# ------------------------------------------------------------------ the interpreter
# The right-hand side of every linked loop: ``nsvctl.engine.loop_template`` binds the
# integrators to it, and numba caches them with nsvctl's own modules (compiled once
# per install, not once per loop).
@njit(**COMPILE, inline='always')
def sizes(prog):
    """The sizes a linked loop's integrators allocate, from its program's head.

    Parameters
    ----------
    prog : tuple of ndarray
        The loop's :func:`program`.

    Returns
    -------
    NY, NW : int
        The number of the system's outputs and of the work array's floats.
    """
    return prog[0][0], prog[0][3]


@njit(**COMPILE, inline='always')
def _linear(row, u, W, nly, gather, sources, coefs):
    """sum of coefs * [LY | u][sources] over the gather row ``row``, left to right."""
    s0, s1 = gather[row, 1], gather[row, 2]
    if s0 == s1:
        return 0.0
    j = sources[s0]
    c = coefs[s0]
    v = W[j] if j < nly else u[j - nly]
    total = v if c == 1.0 else -v if c == -1.0 else c * v
    for k in range(s0 + 1, s1):
        j = sources[k]
        c = coefs[k]
        v = W[j] if j < nly else u[j - nly]
        total = total + (v if c == 1.0 else -v if c == -1.0 else c * v)
    return total


@njit(**COMPILE, inline='always')
def _gather(first, stop, u, W, nly, gather, sources, coefs, out, offset):
    """The gather rows ``first`` to ``stop`` (:func:`program`) into ``out``, each at its
    target plus ``offset``: a run of copies of consecutive links or inputs, or the sum of
    its terms (:func:`_linear`)."""
    for row in range(first, stop):
        s0, s1, at = gather[row, 1], gather[row, 2], offset + gather[row, 0]
        if gather[row, 3]:
            j = sources[s0]
            if j < nly:
                for k in range(s1 - s0):
                    out[at + k] = W[j + k]
            else:
                for k in range(s1 - s0):
                    out[at + k] = u[j - nly + k]
        else:
            out[at] = _linear(row, u, W, nly, gather, sources, coefs)


@njit(**COMPILE)
def rhs(t, x, u, P, W, dx, y, full, prog):
    """The right-hand side of a linked loop: the calls of ``prog`` (:func:`program`) in
    order, each after gathering its inputs; the system outputs into ``y`` if ``full``.

    Parameters
    ----------
    t : float
        Time (s).
    x, u : ndarray
        The loop's state and inputs.
    P, W : ndarray
        Its parameter and work vectors.
    dx : ndarray
        Written: ẋ.
    y : ndarray
        Written: the system's outputs, if ``full``.
    full : bool
        Whether the outputs are computed.
    prog : tuple of ndarray
        The loop's :func:`program`.
    """
    head, calls, gather, sources, coefs = prog
    nly, width = head[1], calls.shape[1]
    for c in range(calls.shape[0]):
        _gather(calls[c, 7], calls[c, 8], u, W, nly, gather, sources, coefs, W, nly)
        kind, dims = calls[c, 0], c * width + DIMS
        if kind == 2:
            for i in range(calls[c, 9]):
                W[calls[c, 6] + i] = x[calls[c, 2] + i]
            continue
        if kind == 5:
            for i in range(calls[c, 9]):
                W[calls[c, 6] + i] = W[calls[c, 5] + i]
            continue
        if kind == 0:
            status = call_block(
                calls[c, 1],
                t,
                x,
                calls[c, 2],
                W,
                nly + calls[c, 3],
                P,
                calls[c, 4],
                W,
                calls[c, 5],
                W,
                calls[c, 6],
                calls,
                dims,
            )
        elif kind == 1:
            status = call_block(
                calls[c, 1],
                t,
                x,
                calls[c, 2],
                W,
                nly + calls[c, 3],
                P,
                calls[c, 4],
                W,
                calls[c, 5],
                dx,
                calls[c, 6],
                calls,
                dims,
            )
        elif kind == 3:  # a model stage of the state, into the block's work
            status = call_block(
                calls[c, 1],
                t,
                x,
                calls[c, 2],
                W,
                nly + calls[c, 3],
                P,
                calls[c, 4],
                W,
                calls[c, 5],
                W,
                calls[c, 5],
                calls,
                dims,
            )
        else:  # a model stage of the inputs
            status = call_block(
                calls[c, 1],
                t,
                W,
                nly + calls[c, 3],
                W,
                nly + calls[c, 3],
                P,
                calls[c, 4],
                W,
                calls[c, 5],
                W,
                calls[c, 5],
                calls,
                dims,
            )
        if status != 0:
            raise FloatingPointError("a block raised")
    if full:
        _gather(head[4], gather.shape[0], u, W, nly, gather, sources, coefs, y, 0)
