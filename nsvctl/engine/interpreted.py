"""The interpreted tier: a loop's flat program run in Python on its blocks' Python functions."""

import time
import types

import numpy as np
from numba.core.dispatcher import Dispatcher

__all__ = [
    "python_function",
    "worth_interpreting",
    "spent",
    "InterpretedLoop",
    "PER_BLOCK_EVALUATION",
]

#: CPU seconds of one block's functions in one evaluation of a loop's flat program, in
#: Python (25-40 µs on the README's §3 loop, 5 blocks, at load 1-15:
#: ``benchmarks/bench_compile.py``).
PER_BLOCK_EVALUATION = 3.5e-5

_PYTHON = {}  # id(dispatcher) -> (dispatcher, its Python function)
_GLOBALS = {}  # id(a module's globals) -> (those globals, their Python copy)
_SPENT = {}  # structure key -> CPU s this process spent interpreting it


def _python_value(value):
    return python_function(value) if isinstance(value, Dispatcher) else value


def _python_globals(namespace):
    """A copy of a module's globals with every numba dispatcher replaced by its Python
    function (made once per module, filled after it is registered: functions may call
    each other)."""
    key = id(namespace)
    if key not in _GLOBALS:
        copy = {}
        _GLOBALS[key] = (namespace, copy)
        copy.update({name: _python_value(v) for name, v in list(namespace.items())})
    return _GLOBALS[key][1]


def python_function(f):
    """The Python function of the numba dispatcher ``f`` whose calls of numba functions
    (through its globals and its closure) are calls of their Python functions too, so
    that calling it compiles nothing; ``f`` itself if it is not a dispatcher.

    Parameters
    ----------
    f : callable or None

    Returns
    -------
    callable or None
    """
    if not isinstance(f, Dispatcher):
        return f
    if id(f) in _PYTHON:
        return _PYTHON[id(f)][1]
    py = f.py_func
    cells = None
    if py.__closure__:
        cells = []
        for cell in py.__closure__:
            try:
                cells.append(types.CellType(_python_value(cell.cell_contents)))
            except ValueError:  # an empty cell
                cells.append(types.CellType())
        cells = tuple(cells)
    function = types.FunctionType(
        py.__code__, _python_globals(py.__globals__), py.__name__, py.__defaults__, cells
    )
    function.__kwdefaults__ = py.__kwdefaults__
    _PYTHON[id(f)] = (f, function)
    return function


def spent(key):
    """CPU seconds this process spent interpreting the structure ``key``.

    Parameters
    ----------
    key : str
        The structure (the fused module's key).

    Returns
    -------
    float
    """
    return _SPENT.get(key, 0.0)


def worth_interpreting(key, evaluations, nblocks, compile_seconds):
    """True if interpreting ``evaluations`` evaluations of the structure ``key`` (of
    ``nblocks`` blocks) gives the result sooner than a compile of ``compile_seconds``,
    and this process has not yet spent that compile interpreting it (the ski-rental
    rule: then it compiles).

    Parameters
    ----------
    key : str
        The structure (the fused module's key).
    evaluations : int
        Evaluations of the loop the run takes (grid points times the method's stages).
    nblocks : int
        Blocks of the loop.
    compile_seconds : float
        The estimate of the compile the compiled tier would wait for.

    Returns
    -------
    bool
    """
    cost = evaluations * nblocks * PER_BLOCK_EVALUATION
    return cost < compile_seconds and spent(key) < compile_seconds


class InterpretedLoop:
    """A loop's flat program (``flat``, ``order``: :mod:`nsvctl.engine.codegen`) as Python
    functions of (t, x, u): :meth:`derivative` and :meth:`outputs`, with each block's
    parameters as the run delivered them (its ``_p``)."""

    def __init__(self, flat, order):
        self.flat, self.order = flat, order
        self.calls = []
        for leaf in flat.leaves:
            model = leaf.model
            self.calls.append(
                (
                    python_function(leaf.compiled_update),
                    python_function(leaf.compiled_output),
                    None if model is None else python_function(model.compiled),
                )
            )
        terms = [flat.input_terms(i) for i in range(flat.nlu)]
        self.inputs = []
        for b in range(len(flat.leaves)):
            rows = [terms[i] for i in range(flat.leaf_input[b], flat.leaf_input[b + 1])]
            if all(len(row) == 1 and row[0][1] == 1.0 for row in rows):
                rows = np.array([row[0][0] for row in rows], dtype=np.int64)  # copies
            self.inputs.append(rows)
        self.out_terms = [flat.output_terms(i) for i in range(flat.Cout.shape[0])]
        self._last = (None, None)  # ((t, x, u) as bytes, the leaf outputs there)

    @staticmethod
    def _linear(terms, source):
        """``sum c · source[j]``, left to right, as the compiled tiers sum."""
        total = 0.0
        for k, (j, c) in enumerate(terms):
            v = source[j]
            v = v if c == 1.0 else -v if c == -1.0 else c * v
            total = v if k == 0 else total + v
        return total

    def _call(self, b, f, t, x, u, n):
        leaf, out = self.flat.leaves[b], np.empty(n)
        model = self.calls[b][2]
        if model is not None:
            model(leaf.model.argument(x, u), leaf._scratch)
        if leaf.work:
            f(t, x, u, leaf._p, leaf._scratch, out)
        else:
            f(t, x, u, leaf._p, out)
        return out

    def _gathered(self, b, source):
        rows = self.inputs[b]
        if isinstance(rows, np.ndarray):
            return source[rows]
        return np.array([self._linear(terms, source) for terms in rows])

    def _leaf_outputs(self, t, x, u):
        """[LY | u] at (t, x, u); the last point's are reused (a step's first stage is
        at the point whose outputs were just recorded)."""
        point = (float(t), x.tobytes(), u.tobytes())
        if self._last[0] != point:
            self._last = (point, self._evaluate_outputs(t, x, u))
        return self._last[1]

    def _evaluate_outputs(self, t, x, u):
        flat = self.flat
        source = np.zeros(flat.nly + u.size)
        source[flat.nly :] = u
        for b in self.order:
            leaf = flat.leaves[b]
            xb = x[flat.state[b] : flat.state[b + 1]]
            if self.calls[b][1] is None:
                out = xb
            else:
                out = self._call(
                    b, self.calls[b][1], t, xb, self._gathered(b, source), leaf.noutputs
                )
            source[flat.leaf_output[b] : flat.leaf_output[b + 1]] = out
        return source

    def derivative(self, t, x, u):
        """The loop's state derivative at (t, x, u)."""
        flat, t = self.flat, float(t)
        source = self._leaf_outputs(t, x, u)
        dx = np.empty(x.size)
        for b, leaf in enumerate(flat.leaves):
            if leaf.nstates:
                xb = x[flat.state[b] : flat.state[b + 1]]
                ub = self._gathered(b, source)
                if leaf.update_after_output:
                    self._call(b, self.calls[b][1], t, xb, ub, leaf.noutputs)
                dx[flat.state[b] : flat.state[b + 1]] = self._call(
                    b, self.calls[b][0], t, xb, ub, leaf.nstates
                )
        return dx

    def outputs(self, t, x, u):
        """The loop's outputs at (t, x, u)."""
        source = self._leaf_outputs(float(t), x, u)
        return np.array([self._linear(terms, source) for terms in self.out_terms])

    def run_timed(self, key, run):
        """``run()``, its CPU time counted against the structure ``key``
        (:func:`worth_interpreting`)."""
        start = time.process_time()
        try:
            with np.errstate(all="ignore"):  # numba's error model: no floating-point errors
                return run()
        finally:
            _SPENT[key] = spent(key) + time.process_time() - start
