"""Running compiled loops: the fixed-step integrators, recording and divergence.

Every loop module that :mod:`nsvctl.engine.codegen` generates holds its own copy of
the integrators of ``loop_template.py`` (so that numba caches them with the
loop's right-hand side); this module has the compiled helpers they call and
the Python side of a run: :func:`run` (one run, with inputs) and
:func:`run_batch` (many cases of a closed loop, in parallel).

Recording: every ``record_every``-th grid point, a subset of the signals
(``signals``: names of outputs, inputs or states), or none (metrics only);
the memory a run would take is computed first and a run over ``max_bytes``
is refused with the size it would need.

Divergence: a state whose magnitude passes ``max_state`` (default
:data:`MAX_STATE`) or becomes non-finite, and a block that raises (a singular
matrix in the TSM law), stop the run with :class:`SimulationDiverged`: the
time, the last state inside the bound and the states that left it.
"""

from pathlib import Path

import numpy as np
import control
import numba
from numba import njit
from numba.core import cgutils, types as nbtypes
from numba.extending import intrinsic

from . import blockcheck, methods
from .compiled import COMPILE

__all__ = [
    "SimulationDiverged",
    "MAX_STATE",
    "Recording",
    "run",
    "run_batch",
    "unowned",
    "bounded",
    "flush_records",
    "TEMPLATE",
    "response",
]

#: Default bound on every state's magnitude: a state past it is a divergence.
MAX_STATE = 1e12

#: Grid points integrated per compiled call (records are flushed chunk by chunk).
CHUNK = 2048

#: The integrators copied into every generated loop module.
TEMPLATE = (
    Path(__file__)
    .with_name("loop_template.py")
    .read_text()
    .split("from nsvctl.engine.integrate import bounded, flush_records, unowned\n", 1)[1]
)


class SimulationDiverged(FloatingPointError):
    """A run left the state bound, became non-finite, or a block raised.

    Attributes
    ----------
    t : float
        Time of the step that diverged (s).
    state : ndarray
        The last state inside the bound.
    labels : list of str
        State labels.
    offending : dict
        ``{label: value}`` of the states that left the bound (the candidate
        state of the failed step), empty when a block raised.
    reason : str
    block : str or None
        The block that raised, when one did.
    """

    def __init__(
        self, t, state, labels=None, offending=None, reason="non-finite state", block=None
    ):
        self.t, self.state, self.labels = float(t), np.asarray(state), labels
        self.offending, self.reason, self.block = dict(offending or {}), reason, block
        names = labels or [f"x[{i}]" for i in range(self.state.size)]
        shown = {n: float(f"{v:.6g}") for n, v in zip(names, self.state)}
        where = f": {self.offending}" if self.offending else ""
        super().__init__(
            f"simulation diverged at t = {self.t:.6g} s ({reason}{where}); "
            f"last state inside the bound: {shown}"
        )


def diverged(t, state, candidate, labels, status, bound, failure=None):
    """The :class:`SimulationDiverged` of a run that returned ``status``; ``failure`` is
    ``(block, message)`` of the block that raised (status 2), when it was found."""
    if status == 2:
        if failure is None:
            return SimulationDiverged(t, state, labels, reason="a block raised")
        return SimulationDiverged(
            t, state, labels, reason=f"block {failure[0]!r} raised {failure[1]}", block=failure[0]
        )
    bad = {
        labels[i]: float(candidate[i])
        for i in range(len(candidate))
        if not abs(candidate[i]) <= bound
    }
    return SimulationDiverged(
        t, state, labels, bad, f"|state| > max_state = {bound:g} or non-finite"
    )


# ------------------------------------------------------------------ compiled helpers


def _unowned_value(context, builder, typ, value):
    if isinstance(typ, nbtypes.Array):
        view = context.make_array(typ)(context, builder, value=value)
        view.meminfo = cgutils.get_null_value(view.meminfo.type)
        view.parent = cgutils.get_null_value(view.parent.type)
        return view._getvalue()
    if isinstance(typ, nbtypes.BaseTuple):
        for i, member in enumerate(typ):
            item = _unowned_value(context, builder, member, builder.extract_value(value, i))
            value = builder.insert_value(value, item, i)
    return value


@intrinsic
def unowned(typingctx, value):
    """``value`` (an array, or a tuple holding arrays) with arrays that do not own their memory.

    numba counts references to every array view it makes (a slice, an array
    passed or returned) with atomic instructions, about half of a loop
    evaluation's time.  A view of an array without memory owner (meminfo NULL)
    is not counted.  Only for arrays whose owners outlive the views: the
    arguments of the function that calls this.

    Parameters
    ----------
    typingctx : object
        numba's typing context (given by ``@intrinsic``; a caller passes ``value`` alone).
    value : array or tuple
        The value.

    Returns
    -------
    array or tuple
        ``value``, its arrays without owner.
    """

    def codegen(context, builder, signature, args):
        return _unowned_value(context, builder, value, args[0])

    return value(value), codegen


@njit(**COMPILE)
def bounded(a, bound):
    """True if every |a_i| <= bound (False for NaN).

    Parameters
    ----------
    a : ndarray
    bound : float

    Returns
    -------
    bool
    """
    for value in a:
        if not abs(value) <= bound:
            return False
    return True


@njit(**COMPILE)
def flush_records(chunk, out, k0, k1, every):
    """Copy the records of grid points k0 <= k < k1 from ``chunk`` (time by time, as
    the integrator writes them) into ``out`` (signal by signal).

    Parameters
    ----------
    chunk : ndarray (records, signals)
        The records as the integrator writes them.
    out : ndarray (signals, records)
        The response's arrays.
    k0, k1 : int
        The grid points of the chunk.
    every : int
        Record every this many grid points.
    """
    r0, r1 = (k0 + every - 1) // every, (k1 + every - 1) // every
    for i in range(out.shape[0]):
        for r in range(r1 - r0):
            out[i, r0 + r] = chunk[r, i]


# ------------------------------------------------------------------ recording


class Recording:
    """What a run keeps: which signals, how often, and the memory cap.

    Parameters
    ----------
    record_every : int
        Keep every k-th grid point (>= 1).
    signals : sequence of str, optional
        Output, input or state labels to keep (default all); ``()`` keeps none.
    max_bytes : float
        Refuse a run whose records would take more.
    """

    def __init__(self, record_every=1, signals=None, max_bytes=2**31):
        if (
            not isinstance(record_every, (int, np.integer))
            or isinstance(record_every, bool)
            or record_every < 1
        ):
            raise ValueError(f"record_every={record_every!r}: must be an integer >= 1")
        if not (isinstance(max_bytes, (int, float, np.number)) and max_bytes > 0):
            raise ValueError(f"max_bytes={max_bytes!r}: must be a number > 0")
        if isinstance(signals, str):
            raise ValueError(f"signals={signals!r}: must be a sequence of signal names")
        self.record_every, self.max_bytes = int(record_every), max_bytes
        self.signals = None if signals is None else list(signals)

    def select(self, system):
        """(names, positions in w = [outputs | inputs | states]) of the kept signals."""
        names = list(system.output_labels) + list(system.input_labels) + list(system.state_labels)
        if self.signals is None:
            return names, np.arange(len(names))
        unknown = [s for s in self.signals if s not in names]
        if unknown:
            raise ValueError(f"signals: unknown {unknown}; {system.name!r} has {names}")
        return self.signals, np.array([names.index(s) for s in self.signals], dtype=np.int64)

    def records(self, npoints):
        """Recorded grid points of a run of ``npoints``."""
        return len(range(0, npoints, self.record_every))

    def check_memory(self, npoints, nsignals, cases=1):
        """Bytes the records need (8 per signal and recorded point, per case); ValueError
        naming the size if over ``max_bytes``."""
        records = self.records(npoints)
        need = 8 * records * nsignals * cases
        if need > self.max_bytes:
            runs = f" × {cases} runs" if cases > 1 else ""
            raise ValueError(
                f"the results would need {need / 2**30:.3g} GiB ({nsignals} signals × {records} "
                f"steps × 8 bytes{runs}), above the limit max_bytes = "
                f"{self.max_bytes / 2**30:.3g} GiB; record every n-th step (record_every), "
                "fewer signals (signals=[...]) or raise the limit"
            )
        return need


def _rows(block, rows, n):
    """``block[rows]``, as a view when the rows are consecutive (a 30 s run of the
    scenario cascade: 24 MB not copied)."""
    if not rows:
        return np.zeros((0, n))
    if rows == list(range(rows[0], rows[-1] + 1)):
        return block[rows[0] : rows[-1] + 1]
    return block[rows]


def response(system, t, sel, block, params):
    """`control.TimeResponseData` of recorded signals, titled and plotted as
    `control.input_output_response` titles and plots its own.

    ``block`` has one row per entry of ``sel`` (positions in w = [outputs |
    inputs | states]); outputs, inputs and states are the recorded rows of
    each kind, with the system's labels.  The arrays are taken without the
    copy the constructor makes.

    Parameters
    ----------
    system : control.InputOutputSystem
        The loop run.
    t : ndarray
        The recorded times (s).
    sel : sequence of int
        Positions in w of the recorded signals.
    block : ndarray (len(sel), len(t))
        Their values.
    params : dict
        The parameters of the run.

    Returns
    -------
    control.TimeResponseData
    """
    ny, nu = system.noutputs, system.ninputs
    labels = list(system.output_labels) + list(system.input_labels) + list(system.state_labels)
    kinds = []
    for lo, hi in ((0, ny), (ny, ny + nu), (ny + nu, len(labels))):
        rows = [i for i, j in enumerate(sel) if lo <= j < hi]
        kinds.append((rows, [labels[sel[i]] for i in rows]))
    (yr, yl), (ur, ul), (xr, xl) = kinds
    Y, U, X = (_rows(block, r, t.size) for r in (yr, ur, xr))
    resp = control.TimeResponseData(
        t[:1],
        Y[:, :1],
        X[:, :1] if xr else None,
        U[:, :1] if ur else None,
        output_labels=yl,
        state_labels=xl or None,
        input_labels=ul or None,
        sysname=system.name,
        params=params,
        title=f"Input/output response for {system.name}",
        issiso=system.issiso() and len(yl) == 1 and len(ul) <= 1,
    )
    resp.t, resp.y = t, Y
    resp.plot_inputs = bool(ur) or nu == 0  # python-control's rule; set here because
    if xr:  # the constructor clears it without inputs
        resp.x = X
    if ur:
        resp.u = U
    return resp


# ------------------------------------------------------------------ runs


def _buffers(loop, nx, nu, stages):
    ny = loop.system.noutputs
    return (
        np.empty(ny + nu + nx),
        np.empty(ny),
        np.empty((stages, nx)),
        np.empty(nx),
        np.zeros(loop.work_size),
    )


_NO_METRICS = (np.zeros(0, dtype=np.int64), np.zeros(1))


def warm_up(loop, kind):
    """Compile (or load) a runner of ``loop`` (``"single"``, ``"serial"``, ``"parallel"``)
    for the argument types of its runs, without running it
    (:meth:`nsvctl.engine.codegen.CompiledLoop.ensure_compiled`): the loop's addresses
    may be placeholders."""
    system = loop.system
    P = loop.param_vector()
    nx = system.nstates
    scheme = methods.TABLE[methods.DEFAULT_METHOD].scheme  # every method has these types
    if kind == "single":
        runner = loop.module.integrate
        args = (
            np.zeros(nx),
            np.zeros((1, system.ninputs)),
            np.zeros(1),
            0,
            0,
            1.0,
            scheme,
            P,
            1,
            np.zeros(0, dtype=np.int64),
            np.empty((1, 0)),
            np.zeros(0),
            _NO_METRICS,
            _buffers(loop, nx, system.ninputs, 1),
            MAX_STATE,
            loop.program,
        )
    else:
        runner = loop.module.run_cases if kind == "serial" else loop.module.run_cases_parallel
        args = (
            np.zeros((1, nx)),
            P[None, :],
            np.zeros(2),
            1.0,
            scheme,
            0,
            np.zeros(0, dtype=np.int64),
            np.empty((1, 0, 0)),
            np.zeros((1, 0)),
            (_NO_METRICS[0], np.zeros((1, 1))),
            np.zeros(1, dtype=np.int64),
            np.zeros(1, dtype=np.int64),
            np.zeros((1, nx)),
            MAX_STATE,
            loop.program,
        )
    runner.compile(tuple(numba.typeof(a) for a in args))


def run(loop, t, U, x0, method, P, recording, max_state=MAX_STATE, params_used=None):
    """One compiled run with inputs ``U`` (ninputs, len(t)); `control.TimeResponseData`.

    Parameters
    ----------
    loop : CompiledLoop
    t : ndarray
        The time grid (s).
    U : ndarray (ninputs, len(t))
        The inputs.
    x0 : ndarray
        The initial state.
    method : str
        The fixed-step method.
    P : ndarray
        The parameter vector.
    recording : Recording
        What is recorded.
    max_state : float
        A state past this magnitude is a divergence.
    params_used : dict, optional
        The parameters, as the response records them.

    Returns
    -------
    control.TimeResponseData

    Raises
    ------
    SimulationDiverged
    """
    system = loop.system
    names, sel = recording.select(system)
    recording.check_memory(t.size, len(names))
    blockcheck.check_loop(loop.flat, loop.order, t[0], x0, U[:, 0])
    loop.ensure_compiled("single")
    every, dt = recording.record_every, float(np.mean(np.diff(t)))
    times = t[::every]
    records = np.empty((times.size, len(names)))  # time by time, as the runner writes
    x = np.array(x0, dtype=float)
    rows = np.ascontiguousarray(U.T)
    scheme = methods.method(method).scheme
    buffers = _buffers(loop, x.size, system.ninputs, scheme[2].size)
    k0, status = 0, 0
    while k0 < t.size and status == 0:
        points, status = loop.module.integrate(
            x,
            rows[k0 : k0 + CHUNK],
            t[k0 : k0 + CHUNK],
            k0,
            t.size - 1,
            dt,
            scheme,
            P,
            every,
            sel,
            records[(k0 + every - 1) // every :],
            np.zeros(0),
            _NO_METRICS,
            buffers,
            float(max_state),
            loop.program,
        )
        k0 += points
    rec = records.T  # signal by signal, without a copy
    if status:
        k, j = min(k0, t.size - 1), k0 - 1  # j: the point whose evaluation failed
        failure = None
        if status == 2:  # which block raised, and what: the loop again, in Python
            failure = blockcheck.failing_block(
                loop.flat, loop.order, t[j], x, U[:, j]
            ) or blockcheck.failing_block(loop.flat, loop.order, t[j], buffers[3], U[:, j])
        raise diverged(t[k], x, buffers[3], list(system.state_labels), status, max_state, failure)
    return response(system, times, sel, rec, params_used)


def run_batch(loop, t, X0, P, method, recording, *, observe=None, threads=1, max_state=MAX_STATE):
    """Many cases of a closed loop (no inputs) in one compiled call.

    Parameters
    ----------
    loop : nsvctl.engine.codegen.CompiledLoop
    t : ndarray
        Time grid (shared).
    X0 : ndarray (N, nstates)
        Initial states; written with the final (or last bounded) states.
    P : ndarray (N, nparams)
        Parameter vectors.
    method : str
        A name of :data:`nsvctl.engine.methods.METHODS`.
    recording : Recording
    observe : (int ndarray, float ndarray, ndarray), optional
        Positions (in w = [outputs | inputs | states]) and per-case settings
        (N, ·) of the per-step hook the loop was compiled with, and the
        initial accumulators (N, ·).
    threads : int
        1: one after the other; more: numba's thread pool.

    Returns
    -------
    dict
        ``names``, ``time``, ``records`` (N, signals, times), ``acc`` (N, ·),
        ``done`` (points), ``status`` (0 ran, 1 out of bound, 2 raised),
        ``last`` (state that left the bound).
    """
    system = loop.system
    if system.ninputs:
        raise ValueError(
            f"{system.name}: a batch runs closed loops (no inputs); it has inputs "
            f"{list(system.input_labels)} (drive them with source blocks)"
        )
    names, sel = recording.select(system)
    n = X0.shape[0]
    recording.check_memory(t.size, len(names), n)
    blockcheck.check_loop(loop.flat, loop.order, t[0], X0[0], np.zeros(0))
    loop.ensure_compiled("parallel" if threads > 1 else "serial")
    every = recording.record_every
    times = t[::every] if len(names) else t[:0]
    rec = np.empty((n, len(names), times.size))
    if observe is None:
        indices, settings, acc = _NO_METRICS[0], np.zeros((n, 1)), np.zeros((n, 0))
    else:
        indices, settings, acc = observe
    done, status = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
    last = np.zeros_like(X0)
    args = (
        X0,
        np.ascontiguousarray(P),
        t,
        float(np.mean(np.diff(t))),
        methods.method(method).scheme,
        every if len(names) else 0,
        sel,
        rec,
        acc,
        (indices, settings),
        done,
        status,
        last,
        float(max_state),
        loop.program,
    )
    if threads == 1:
        loop.module.run_cases(*args)
    else:
        previous = numba.get_num_threads()
        numba.set_num_threads(threads)
        try:
            loop.module.run_cases_parallel(*args)
        finally:
            numba.set_num_threads(previous)
    for c in np.flatnonzero(status):
        rec[c, :, -(-done[c] // every) :] = np.nan  # the records not reached
    return dict(names=names, time=times, records=rec, acc=acc, done=done, status=status, last=last)
