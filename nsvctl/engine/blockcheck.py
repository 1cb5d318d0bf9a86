"""Checks of a loop's blocks in Python: before a user's block runs compiled, and after a failure.

The first before a user's block first runs compiled, the second when a run fails.

Compiled code has no bounds checks: a block function that writes fewer
entries than its output has would leave memory no block wrote in the results,
and one that writes past its array would corrupt the process.  Before a loop
with blocks the user wrote (:func:`nsvctl.compiled_system`) first runs
compiled, :func:`check_loop` evaluates the loop once at the run's initial
point in Python, calling those blocks' functions as Python (``py_func``: numpy
checks every index) on output arrays filled with a sentinel, and refuses,
naming the block, a function that raises, writes out of bounds, or leaves an
entry unwritten.  A block's model stage with a check (``ModelStage.check``: F
and G of the §3 blocks, their shapes, finiteness, an invertible G where the
law solves with it) is checked at the same point.  On python-control's path,
where each block evaluates itself, the block runs the same check
(:func:`check_block`) before its first evaluation (of a model stage, the shapes
only: python-control first calls a block with the inputs of its own iteration,
not the run's).  A block that kills the process in its check (a stack overflow
in compiled code it calls, which Python cannot catch) leaves a stack on stderr
that names it.

When a run stops because a block raised (a singular matrix in the TSM law, a
NaN reaching a linear solve), :func:`failing_block` evaluates the loop again
at that point to name the block and give its message.  Both walk the loop as
the compiler does (the flat form and the evaluation order of
:mod:`nsvctl.engine.codegen`); for a loop with blocks that do not compile
(python-control's path) :func:`failing_subsystem` walks python-control's own
interconnection.
"""

from contextlib import contextmanager
import faulthandler
import sys
import types

import numpy as np
import control

__all__ = ["check_loop", "check_block", "failing_block", "failing_subsystem", "BlockError"]

#: A NaN with a payload no arithmetic produces: an entry that still holds it was not written.
_SENTINEL = np.array([0x7FF4DEADBEEF0001], dtype=np.uint64).view(np.float64)[0]


class BlockError(ValueError):
    """A block failed its check; the message names the block and what is wrong."""


def _sentinel(n):
    return np.full(n, _SENTINEL)


def _unwritten(out):
    return np.flatnonzero(out.view(np.uint64) == _SENTINEL.view(np.uint64))


def _python(f):
    """The Python function of a numba dispatcher (bounds checked by numpy), else ``f``."""
    return getattr(f, "py_func", f)


def _run(f, args, out):
    f(*args, out)


@contextmanager
def _named_if_it_crashes(leaf, role):
    """A caller ``call(f, args, out)`` of a user's function whose frame is named after
    the block, with Python's fault handler on meanwhile (unless it is on already): a
    block that kills the process (a stack overflow in compiled code it calls, where
    Python raises nothing) leaves ``Fatal Python error: Segmentation fault`` and a
    stack with ``in <block 'name' outfcn>`` on stderr instead of nothing."""
    call = types.FunctionType(
        _run.__code__.replace(co_name=f"<block {leaf.name!r} {role}>"), globals()
    )
    if faulthandler.is_enabled():
        yield call
        return
    try:
        faulthandler.enable(file=sys.__stderr__)
    except (AttributeError, OSError, ValueError):  # no stderr file to write to
        yield call
        return
    try:
        yield call
    finally:
        faulthandler.disable()


def _call(leaf, f, t, x, u, out, role, vector=None):
    """Run ``f`` (a block function) in Python into ``out`` with the parameter vector
    ``vector`` (the defaults if None); BlockError naming ``leaf``."""
    vector = leaf.param_vector() if vector is None else vector
    args = (
        float(t),
        np.array(x, dtype=float),
        np.array(u, dtype=float),
        leaf.param_argument(vector),
    )
    if leaf.work:
        args += (np.zeros(leaf.work),)
    try:
        with _named_if_it_crashes(leaf, role) as call:
            call(_python(f), args, out)
    except IndexError as exc:
        raise BlockError(
            f"block {leaf.name!r}: its {role} writes or reads outside its arrays "
            f"(x: {leaf.nstates}, u: {leaf.ninputs}, p: {vector.size}, "
            f"out: {out.size} entries): {exc}"
        ) from None
    except Exception as exc:  # noqa: BLE001 - any failure of user code is reported as its own
        raise BlockError(
            f"block {leaf.name!r}: its {role} raised {type(exc).__name__}: {exc}"
        ) from None
    missing = _unwritten(out)
    if missing.size:
        raise BlockError(
            f"block {leaf.name!r}: its {role} left entries {missing.tolist()} of "
            f"its {out.size} unwritten (it must write every "
            f"{'state derivative' if role == 'updfcn' else 'output'})"
        )


def _gather(flat, LU, source, b):
    """Leaf ``b``'s inputs into ``LU`` from ``source`` = [LY | u].  The outputs of blocks a
    walk does not evaluate stay at the sentinel, a signalling NaN: gathering them is no
    error of the user's (no RuntimeWarning)."""
    with np.errstate(invalid="ignore"):
        for i in range(flat.leaf_input[b], flat.leaf_input[b + 1]):
            LU[i] = sum(c * source[j] for j, c in flat.input_terms(i))


def _walk(flat, order, t, x, u, visit):
    """Evaluate the loop's outputs in order, then every update; ``visit(leaf, role, f, xb,
    ub, out)`` evaluates one function into ``out``."""
    LY = np.zeros(flat.nly)
    LU = np.zeros(flat.nlu)
    source = lambda: np.concatenate([LY, u])  # noqa: E731
    for b in order:
        leaf = flat.leaves[b]
        xb = x[flat.state[b] : flat.state[b + 1]]
        _gather(flat, LU, source(), b)
        ub = LU[flat.leaf_input[b] : flat.leaf_input[b + 1]]
        out = _sentinel(leaf.noutputs)
        if leaf.compiled_output is None:
            out[:] = xb
        else:
            visit(leaf, "outfcn", leaf, t, xb, ub, out)
        LY[flat.leaf_output[b] : flat.leaf_output[b + 1]] = out
    for b, leaf in enumerate(flat.leaves):
        if leaf.nstates:
            _gather(flat, LU, source(), b)
            visit(
                leaf,
                "updfcn",
                leaf,
                t,
                x[flat.state[b] : flat.state[b + 1]],
                LU[flat.leaf_input[b] : flat.leaf_input[b + 1]],
                _sentinel(leaf.nstates),
            )


def _needs_check(leaf):
    return (
        leaf.user_block or leaf.model is not None and leaf.model.check is not None
    ) and not leaf.checked


def _check_model(leaf, x, u, values=True):
    """The model stage's own check of its functions' values (``ModelStage.check``) at the
    block's state ``x`` and inputs ``u`` (their shapes only unless ``values``): BlockError
    naming the block and the function."""
    if leaf.model is None or leaf.model.check is None:
        return
    try:
        leaf.model.check(
            leaf.model.argument(np.asarray(x, dtype=float), np.asarray(u, dtype=float)), values
        )
    except Exception as exc:  # noqa: BLE001 - any failure of user code is reported as its own
        raise BlockError(
            f"block {leaf.name!r}: {exc}"
            if isinstance(exc, ValueError)
            else f"block {leaf.name!r}: its model functions raised {type(exc).__name__}: {exc}"
        ) from None


def _check_function(leaf, role, t, x, u, out, vector=None):
    """Check the function ``role`` (``"outfcn"``, ``"updfcn"``) of the user block ``leaf`` at
    (t, x, u) into ``out`` (sentinel-filled)."""
    if role == "updfcn" and leaf.update_after_output:
        _call(leaf, leaf.compiled_output, t, x, u, _sentinel(leaf.noutputs), "outfcn", vector)
    f = leaf.compiled_update if role == "updfcn" else leaf.compiled_output
    _call(leaf, f, t, x, u, out, role, vector)


def check_block(leaf, t, x, u, vector=None):
    """Check one block on its own (a user block's functions, a model stage's values) at
    (t, x, u) with the parameter vector ``vector``:
    python-control's path (``engine="blocks"``, `control.input_output_response`), where
    each block evaluates itself, calls it before the block's first evaluation.  The same
    check as :func:`check_loop`'s, once per block (``checked``).

    Parameters
    ----------
    leaf : CompiledSystem
        The block.
    t : float
        Time (s).
    x : array_like
        The block's state.
    u : array_like
        The block's inputs.
    vector : ndarray, optional
        Its parameter vector (default: its own).

    Raises
    ------
    BlockError
        Naming the block, the function and what is wrong.
    """
    if not _needs_check(leaf):
        return
    x, u = np.asarray(x, dtype=float), np.asarray(u, dtype=float)
    # python-control calls a block first with the inputs of its iteration, not the run's:
    # the model's shapes are checked, its values only where the loop is walked (check_loop)
    _check_model(leaf, x, u, values=False)
    if leaf.user_block and leaf.compiled_output is not None:
        _check_function(leaf, "outfcn", t, x, u, _sentinel(leaf.noutputs), vector)
    if leaf.user_block and leaf.compiled_update is not None:
        _check_function(leaf, "updfcn", t, x, u, _sentinel(leaf.nstates), vector)
    leaf.checked = True


def check_loop(flat, order, t, x, u):
    """Check every user block of a loop at (t, x, u) (see the module docstring).

    Nothing is checked twice: a block that passed is marked ``checked``.

    Parameters
    ----------
    flat : Flat
        The loop's flattened blocks.
    order : list
        Their evaluation order (:func:`nsvctl.engine.codegen.evaluation_order`).
    t, x, u : float, array_like, array_like
        The time (s), the loop's state and its inputs.

    Raises
    ------
    BlockError
        Naming the block, the function and what is wrong.
    """
    if not any(_needs_check(leaf) for leaf in flat.leaves):
        return
    feeding = {id(flat.leaves[b]) for b in _feeding_checks(flat)}

    def visit(leaf, role, _, t, xb, ub, out):
        if _needs_check(leaf):
            _check_model(leaf, xb, ub)
        if leaf.user_block and not leaf.checked:
            _check_function(leaf, role, t, xb, ub, out)
        elif role == "outfcn" and id(leaf) in feeding:
            out[:] = leaf._python_output(t, xb, ub, None)

    _walk(flat, order, t, np.asarray(x, dtype=float), np.asarray(u, dtype=float), visit)
    for leaf in flat.leaves:
        leaf.checked = True


def _feeding_checks(flat):
    """The leaves (indices) whose outputs :func:`check_loop` must evaluate: those a check
    reads (a user block's inputs, a model stage's inputs), directly or through the
    outputs of other leaves.  The others (nsvctl's own blocks, whose outputs only feed
    blocks that are not checked, and every update of theirs) are not evaluated: calling
    their numba functions from Python would compile each of them on its own."""
    owner = np.repeat(np.arange(len(flat.leaves)), np.diff(flat.leaf_output).astype(int))
    pending = []  # (leaf, its input) that a check reads
    for b, leaf in enumerate(flat.leaves):
        if not _needs_check(leaf):
            continue
        if leaf.user_block:
            pending += [(b, i) for i in range(leaf.ninputs)]
        elif leaf.model is not None and leaf.model.reads == "inputs":
            pending += [(b, i) for i in range(leaf.model.size)]
    feeding = set()
    while pending:
        b, i = pending.pop()
        for j, _ in flat.input_terms(flat.leaf_input[b] + i):
            if j >= flat.nly or owner[j] in feeding:
                continue
            source = flat.leaves[owner[j]]
            feeding.add(owner[j])
            if source.compiled_output is not None:
                reads = set(source.feedthrough_inputs)
                if source.model is not None and source.model.reads == "inputs":
                    reads |= set(range(source.model.size))
                pending += [(owner[j], k) for k in sorted(reads)]
    return feeding


def failing_block(flat, order, t, x, u):
    """``(block name, message)`` of the first block that raises at (t, x, u), or None.

    Parameters
    ----------
    flat, order, t, x, u
        As in :func:`check_loop`.

    Returns
    -------
    tuple of (str, str) or None
    """

    def visit(leaf, role, _, t, xb, ub, out):
        f = leaf._python_update if role == "updfcn" else leaf._python_output
        out[:] = f(t, xb, ub, None)

    try:
        _walk(flat, order, t, np.asarray(x, dtype=float), np.asarray(u, dtype=float), _named(visit))
    except _Named as failure:
        return failure.args
    return None


class _Named(Exception):
    pass


def _named(visit):
    def named(leaf, role, *args):
        try:
            visit(leaf, role, *args)
        except Exception as exc:  # noqa: BLE001 - reported with the block's name
            raise _Named(leaf.name, f"{type(exc).__name__}: {exc}") from None

    return named


def _leaves(system):
    if isinstance(system, control.InterconnectedSystem):
        return [leaf for sub in system.syslist for leaf in _leaves(sub)]
    return [system]


def failing_subsystem(system, t, x, u):
    """``(block name, message)`` of the first block of a python-control system that
    raises when ``system`` is evaluated at (t, x, u), or None (python-control's path,
    any blocks).  Each block's evaluation is wrapped for this one call, to catch what
    it raises with its name.

    Parameters
    ----------
    system : control.InputOutputSystem
    t, x, u
        As in :func:`check_loop` (the state and inputs of ``system``).

    Returns
    -------
    tuple of (str, str) or None
    """
    leaves = _leaves(system)

    def tagged(leaf, f):
        def call(*args, **kwargs):
            try:
                return f(*args, **kwargs)
            except _Named:
                raise
            except Exception as exc:  # noqa: BLE001 - reported with the block's name
                raise _Named(leaf.name, f"{type(exc).__name__}: {exc}") from None

        return call

    for leaf in leaves:
        leaf._rhs, leaf._out = tagged(leaf, leaf._rhs), tagged(leaf, leaf._out)
    try:
        system._out(t, x, u)
        system._rhs(t, x, u)
    except _Named as failure:
        return failure.args
    except Exception as exc:  # noqa: BLE001 - raised outside any block
        return system.name, f"{type(exc).__name__}: {exc}"
    finally:
        for leaf in leaves:
            del leaf._rhs, leaf._out
    return None
