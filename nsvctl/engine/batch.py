"""Batches: many cases of one compiled loop in one call, parallel over cores.

A :class:`CaseBatch` holds one compiled loop, any interconnection of compiled
blocks and python-control linear systems, and per case its initial state,
parameter vector and inputs: cases differ by parameters, initial states and
inputs without recompiling.  :meth:`CaseBatch.from_system` builds one from named
parameters (``"<block>.<param>"``, the rule of :func:`nsvctl.simulate`), and
``simulate_batch(sys, timepts, ...)`` runs it to a `control.TimeResponseList`.
The §5 scenarios are one such batch (:func:`nsvctl.studies.scenario_batch.scenario_batch`),
which :func:`simulate_batch` runs with the per-step hook registered with the engine
(:func:`nsvctl.engine.registry.step_hook`, nsvctl's metrics) accumulated in the compiled
loop, so a campaign can keep nothing but the metrics.  What a run needs of the system
object (its flat form, the tier, the compiled program) is prepared once per object
(:func:`nsvctl.engine.codegen.prepared`).
"""

from dataclasses import dataclass
import time
import warnings

import numpy as np
import numba
import control

from . import codegen, registry, load_registrants
from .integrate import Recording, run, run_batch, diverged, response, MAX_STATE, SimulationDiverged
from .signals import initial_state as named_state
from .simulate import (
    check_step,
    time_grid,
    system_params,
    METHODS,
    DEFAULT_METHOD,
    _uniform_step,
    _input_array,
    _initial_state,
)
from ..validate import check_choice, check_finite, check_positive

__all__ = [
    "CaseBatch",
    "BatchResult",
    "BatchResponses",
    "simulate_batch",
    "batch_memory",
    "case_vector",
]


class BatchResponses(control.TimeResponseList):
    """The responses of a batch, one `control.TimeResponseData` per case, as
    python-control's `control.TimeResponseList` (``.plot()``, iteration), with the table
    of every case."""

    def to_pandas(self):
        """One `pandas.DataFrame` of every case: each response's ``to_pandas()`` with a
        column ``case`` (its index in the batch) in front.

        Returns
        -------
        pandas.DataFrame
        """
        import pandas as pd

        return pd.concat(
            [r.to_pandas().assign(case=c) for c, r in enumerate(self)], ignore_index=True
        ).pipe(lambda df: df[["case"] + [k for k in df.columns if k != "case"]])


def case_vector(loop, blocks):
    """The parameter vector of ``loop`` with the values of ``blocks`` (matched by name).

    Parameters
    ----------
    loop : CompiledLoop
        The compiled loop of the batch.
    blocks : list of CompiledSystem
        The blocks of one case, named as the loop's.

    Returns
    -------
    ndarray
        The case's parameter vector.

    Raises
    ------
    ValueError
        If the blocks do not have the loop's structure (names, parameter sizes).
    """
    by_name = {b.name: b for b in blocks}
    parts = []
    for leaf in loop.flat.leaves:
        block = by_name.get(leaf.name)
        if (
            block is None
            or block.param_layout() != leaf.param_layout()
            or block.ninputs != leaf.ninputs
            or block.nstates != leaf.nstates
        ):
            raise ValueError(
                f"case: block {leaf.name!r} differs in structure from the batch's "
                "first case (the switching of the D̂ filter, the Δ reading and "
                "the number of sinusoid terms must be the same in every case)"
            )
        parts.append(block.param_vector())
    return np.concatenate(parts)


@dataclass(frozen=True, eq=False)
class CaseBatch:
    """Cases of one compiled loop.

    Attributes
    ----------
    system : control.InterconnectedSystem
        The loop (labels, structure), with its python-control linear blocks compiled.
    initial_state : ndarray (N, nstates)
    params : ndarray (N, nparams)
        Each case's parameter vector (:meth:`loop.param_vector` layout).
    moment_limits : list or None
        Each case's limits for the settings of the per-step hook
        (:attr:`nsvctl.engine.registry.StepHook.settings`; the moment limits,
        SaturationLimits, of nsvctl's saturation metrics); None for a batch without the hook's metrics.
    T, dt : float
    method : {"euler", "heun", "rk4"}
    inputs : ndarray (N or 1, ninputs, len(timepts)) or None
        Each case's inputs (one array for every case when the first axis is 1); None
        for a closed loop.
    timepts : ndarray or None
        The time grid (None: ``time_grid(T, dt)``).
    used : tuple of dict or None
        Each case's parameters as :func:`nsvctl.engine.simulate.system_params` gives
        them (the ``params`` of its response).
    case_systems : callable or None
        ``case_systems(c)``: case ``c``'s own loop, whose defaults are that case's numbers
        (what :meth:`case_system` returns); None for a batch that builds none.

    Notes
    -----
    ``system`` may be shared by many batches (those of one structure made by
    :func:`nsvctl.studies.scenario_batch.scenario_batch`, which share one preparation
    and one compiled loop): its default parameter values are then those of whichever
    case built it, no case of this batch in particular.  Simulating it alone does not
    give a case; :meth:`case_system` and :meth:`case_params` do.
    """

    system: object
    initial_state: np.ndarray
    params: np.ndarray
    moment_limits: list
    T: float
    dt: float
    method: str
    inputs: np.ndarray = None
    timepts: np.ndarray = None
    used: tuple = None
    case_systems: object = None

    def __post_init__(self):
        self.check()

    def _case_index(self, c):
        if isinstance(c, bool) or not isinstance(c, (int, np.integer)) or not 0 <= c < len(self):
            raise ValueError(f"case={c!r}: must be an integer in [0, {len(self)})")
        return int(c)

    def case_params(self, c):
        """Case ``c``'s parameters by name, read from its row of :attr:`params`:
        ``nsvctl.simulate(batch.system, timepts, initial_state=batch.initial_state[c],
        params=batch.case_params(c))`` is the batch's run of case ``c``, to the last bit.

        Parameters
        ----------
        c : int
            The case, in [0, ``len(batch)``).

        Returns
        -------
        dict
            ``{"<block>.<param>": value}`` for every parameter of every block (a float,
            or an ndarray of the parameter's shape).

        Raises
        ------
        ValueError
            ``c`` is not a case of the batch.
        """
        row, flat = self.params[self._case_index(c)], codegen.prepared(self.system).flat
        out = {}
        for leaf, start in zip(flat.leaves, flat.params):
            for key, (offset, shape) in leaf.param_layout().items():
                size = int(np.prod(shape))
                value = row[start + offset : start + offset + size]
                out[f"{leaf.name}.{key}"] = (
                    value.reshape(shape).copy() if shape else float(value[0])
                )
        return out

    def case_system(self, c):
        """Case ``c``'s own loop, built when asked: its defaults are the case's numbers, so
        ``nsvctl.simulate(batch.case_system(c), timepts,
        initial_state=batch.initial_state[c])`` is the batch's run of case ``c``.

        Parameters
        ----------
        c : int
            The case (as in :meth:`case_params`).

        Returns
        -------
        control.InterconnectedSystem
            Made by the batch's ``case_systems``, a new object at each call.

        Raises
        ------
        ValueError
            ``c`` is not a case of the batch, or the batch builds no loop per case (a
            batch of one's own system: run it with ``params=batch.case_params(c)``).
        """
        c = self._case_index(c)
        if self.case_systems is None:
            raise ValueError(
                f"case_system: this batch builds no loop per case; case {c} is "
                "nsvctl.simulate(batch.system, ..., initial_state=batch.initial_state[c], "
                "params=batch.case_params(c))"
            )
        return self.case_systems(c)

    def check(self, prep=None):
        """Refuse arrays of the wrong type, shape or dtype, or with non-finite entries, and
        a step or method the runner cannot take (the compiled runner reads each case's row
        as the loop's layout, unchecked).  ``prep``: the system's
        :func:`~nsvctl.engine.codegen.prepared`, if the caller has it.

        Raises
        ------
        ValueError
            Naming the field, what it is and what it must be.
        """
        check_positive("CaseBatch.T", self.T)
        check_positive("CaseBatch.dt", self.dt)
        check_choice("CaseBatch.method", self.method, METHODS)
        n = (
            self.initial_state.shape[0]
            if isinstance(self.initial_state, np.ndarray) and self.initial_state.ndim == 2
            else None
        )
        prep = codegen.prepared(self.system if prep is None else prep)
        for field, width in (
            ("initial_state", self.system.nstates),
            ("params", int(prep.flat.params[-1])),
        ):
            value = getattr(self, field)
            if not isinstance(value, np.ndarray):
                raise ValueError(
                    f"CaseBatch.{field}: a {type(value).__name__}, must be an "
                    f"ndarray of float64 (cases, {width})"
                )
            if value.dtype != np.float64:
                raise ValueError(f"CaseBatch.{field}: dtype {value.dtype}, must be float64")
            if value.shape != (n, width):
                raise ValueError(
                    f"CaseBatch.{field}: shape {value.shape}, must be "
                    f"({n}, {width}) for {n} cases of loop {self.system.name!r}"
                    if n is not None
                    else f"CaseBatch.{field}: shape {value.shape}, must be (cases, {width})"
                )
            bad = np.flatnonzero(~np.isfinite(value).all(axis=1))
            if bad.size:
                raise ValueError(
                    f"CaseBatch.{field}: case {bad[0]} holds "
                    f"{value[bad[0]][~np.isfinite(value[bad[0]])][0]}: every "
                    "entry must be finite"
                )
        if self.moment_limits is not None and len(self.moment_limits) != n:
            raise ValueError(
                f"CaseBatch.moment_limits: {len(self.moment_limits)} limits, "
                f"must be one per case ({n} cases)"
            )

    def __len__(self):
        return self.initial_state.shape[0]

    @property
    def loop(self):
        """The :class:`~nsvctl.engine.codegen.CompiledLoop` of :attr:`system`, on the tier that
        pays for this many cases (:func:`nsvctl.engine.codegen.choose_tier`)."""
        return _batch_loop(
            self.system, len(self), int(round(self.T / self.dt)) + 1, self.inputs is not None
        )

    @classmethod
    def from_system(
        cls, sys, timepts, inputs=0.0, initial_state=0.0, params=None, *, method=DEFAULT_METHOD
    ):
        """The cases of one loop of one's own, by named parameters and initial states.

        Every argument means what it means in :func:`nsvctl.simulate`, per case; the
        number of cases N is the length of whichever argument is given per case (all
        that are must agree; none: one case).  Everything is checked here, before any
        run.  The system object is prepared once (:func:`nsvctl.engine.codegen.prepared`):
        batches of it built again reuse its compiled program.

        Parameters
        ----------
        sys : control.InterconnectedSystem or CompiledSystem
            Every block compiled or a python-control linear system.
        timepts : array_like
            Uniform time grid, shared by every case.
        inputs : array_like
            As in :func:`nsvctl.simulate` (scalar, one value per input, or
            (ninputs, len(timepts))), shared; or (N, ninputs, len(timepts)), per case.
        initial_state : array_like, dict or list of them
            A scalar, one vector (nstates,) or one dict by state name (the rule of
            :func:`nsvctl.initial_state`: ``{"x[0]": 1.0, "tsm_observer.z[0]": 1.0}``),
            shared; or (N, nstates) or a list of N vectors or dicts, per case.
        params : list of dict, dict of arrays, or ndarray, optional
            A list of N dicts ``{"<block>.<param>": value}`` (the rule of
            :func:`nsvctl.simulate`); or one dict ``{"<block>.<param>": values}`` whose
            every value has the cases on its first axis (N values of the
            parameter's shape); or the parameter vectors themselves, an array
            (N, nparams) in :meth:`~nsvctl.engine.codegen.CompiledLoop.param_vector`'s
            layout.
        method : {"euler", "rk4"}

        Returns
        -------
        CaseBatch

        Raises
        ------
        ValueError
            One line naming the argument: a block that cannot compile, an unknown
            parameter key, a value or an array of the wrong shape, numbers that
            are not finite, case counts that disagree, an unstable step.
        """
        if not isinstance(sys, control.NonlinearIOSystem) or sys.isdtime(strict=True):
            raise ValueError(f"sys={sys!r}: must be a continuous-time control.NonlinearIOSystem")
        if method not in METHODS:
            raise ValueError(f"method={method!r}: must be one of {METHODS}")
        sys = codegen.with_compiled_leaves(sys)
        reason = codegen.why_not_compilable(sys)
        if reason:
            raise ValueError(
                f"sys: {sys.name!r} cannot be compiled: {reason} (a batch runs "
                "compiled; nsvctl.simulate runs such a loop on python-control's "
                "path)"
            )
        t, dt = _uniform_step(timepts)
        n = _case_count(sys, inputs, initial_state, params)
        per_case = _case_dicts(params, n)
        used = None
        if per_case is not None:
            used = []
            for c, case in enumerate(per_case):
                try:
                    used.append(system_params(sys, case))
                except ValueError as exc:
                    raise ValueError(f"case {c}: {exc}") from None
            used = tuple(used)
        loop = _batch_loop(sys, n, t.size, bool(sys.ninputs))  # prepared once per object
        nparams = int(loop.flat.params[-1])
        if per_case is None:
            vectors = _case_vectors(params, n, nparams, loop)
        else:
            vectors = np.empty((n, nparams))
            for c, case in enumerate(per_case):
                vectors[c] = loop.param_vector(case)  # checked by system_params
        for c, case in enumerate(per_case or [None]):
            try:
                check_step(sys, dt, method, case)
            except ValueError as exc:
                raise ValueError(f"case {c}: {exc}") from None
        return cls(
            sys,
            _case_states(sys, initial_state, n),
            vectors,
            None,
            float(t[-1]),
            float(dt),
            method,
            _case_inputs(sys, inputs, n, t) if sys.ninputs else None,
            t,
            used,
        )

    def responses(
        self,
        *,
        record_every=1,
        signals=None,
        threads=None,
        max_bytes=2**30,
        max_state=MAX_STATE,
        expected_work=0,
    ):
        """Run every case: a `control.TimeResponseList` of the response
        :func:`nsvctl.simulate` gives for each case (the same numbers, to the last bit).

        A closed loop runs its cases in one compiled call (on ``threads``), a loop
        with inputs one case after the other.  Arguments as in :func:`simulate_batch`.

        Raises
        ------
        SimulationDiverged
            For the first case that diverged, naming it.
        """
        recording = Recording(record_every, signals, max_bytes)
        threads = _check_threads(threads)
        system, n = self.system, len(self)
        t = time_grid(self.T, self.dt) if self.timepts is None else self.timepts
        names, sel = recording.select(system)
        recording.check_memory(t.size, len(names), n)
        used = self.used or (None,) * n
        expected_work = _check_work(expected_work)
        loop = _batch_loop(system, n, t.size, self.inputs is not None, expected_work)
        labels = list(system.state_labels)
        codegen.count_work(system, loop, n * t.size)  # run below
        out = []
        if self.inputs is None:
            x = np.array(self.initial_state, dtype=float)
            result = run_batch(
                loop,
                t,
                x,
                self.params,
                self.method,
                recording,
                threads=threads,
                max_state=max_state,
            )
            for c in np.flatnonzero(result["status"]):
                k = min(int(result["done"][c]), t.size - 1)
                raise _in_case(
                    c,
                    diverged(
                        t[k], x[c], result["last"][c], labels, int(result["status"][c]), max_state
                    ),
                )
            out = [
                response(system, result["time"], sel, result["records"][c], used[c])
                for c in range(n)
            ]
        else:
            for c in range(n):
                U = self.inputs[c if self.inputs.shape[0] > 1 else 0]
                try:
                    out.append(
                        run(
                            loop,
                            t,
                            U,
                            self.initial_state[c],
                            self.method,
                            self.params[c],
                            recording,
                            max_state,
                            used[c],
                        )
                    )
                except SimulationDiverged as exc:
                    raise _in_case(c, exc) from None
        return BatchResponses(out)

    @classmethod
    def from_scenarios(cls, scenarios, gains="tuned", options=None):
        """Deprecated (removed in 0.5.0): the batch of scenarios is
        :func:`nsvctl.studies.scenario_batch.scenario_batch`."""
        warnings.warn(
            "CaseBatch.from_scenarios is deprecated and will be removed in 0.5.0: "
            "use nsvctl.studies.scenario_batch.scenario_batch",
            DeprecationWarning,
            stacklevel=2,
        )
        if not _SCENARIO_BATCH:
            load_registrants()  # the studies register it
        return _SCENARIO_BATCH[0](scenarios, gains, options)


#: What the deprecated :meth:`CaseBatch.from_scenarios` calls, registered by the studies
#: (:func:`register_scenario_batch`): the engine imports nothing above it.
_SCENARIO_BATCH = []


def register_scenario_batch(build):
    """Register the batch of §5 scenarios that the deprecated :meth:`CaseBatch.from_scenarios`
    (removed in 0.5.0) calls; :mod:`nsvctl.studies.scenario_batch` registers its
    :func:`~nsvctl.studies.scenario_batch.scenario_batch` when imported.

    Parameters
    ----------
    build : callable
        ``build(scenarios, gains, options) -> CaseBatch``.
    """
    _SCENARIO_BATCH[:] = [build]


def _batch_loop(system, cases, steps, has_inputs, expected_work=0):
    """The :class:`~nsvctl.engine.codegen.CompiledLoop` of a batch of ``cases`` runs of
    ``steps`` points of ``system``, on the tier that pays for them and for the work
    ``expected_work`` declared and done before on the object
    (:func:`nsvctl.engine.codegen.choose_tier`): the serial runner for a closed loop, the
    single-run one for a loop with inputs."""
    prep = codegen.prepared(system)  # once per system object
    return codegen.compile_system(
        prep,
        tier=codegen.choose_tier(prep, work=cases * steps, expected_work=expected_work),
        runner="single" if has_inputs else "serial",
    )


def _in_case(c, exc):
    """``exc`` (a SimulationDiverged) with its message naming case ``c``."""
    exc.case = int(c)
    exc.args = (f"case {c}: {exc.args[0]}",)
    return exc


def _cases_of(name, value, n_axis):
    """The case count an argument gives (None if it is shared by every case)."""
    try:
        ndim = np.ndim(value)
    except ValueError:
        raise ValueError(
            f"{name}: must be an array of real numbers; got a ragged sequence "
            "(items of different lengths)"
        ) from None
    return int(np.shape(value)[0]) if ndim == n_axis else None


def _case_count(sys, inputs, initial_state, params):
    """N, from the arguments given per case (ValueError if their lengths differ)."""
    counts = {
        "inputs": _cases_of("inputs", inputs, 3) if sys.ninputs else None,
        "initial_state": (
            len(initial_state)
            if isinstance(initial_state, (list, tuple))
            and any(isinstance(x, dict) for x in initial_state)
            else None
            if isinstance(initial_state, dict)
            else _cases_of("initial_state", initial_state, 2)
        ),
    }
    if isinstance(params, (list, tuple)):
        counts["params"] = len(params)
    elif isinstance(params, dict) and params:
        lengths = {k: (np.shape(v)[0] if np.ndim(v) >= 1 else None) for k, v in params.items()}
        bad = [k for k, m in lengths.items() if m is None]
        if bad:
            raise ValueError(
                f"params[{bad[0]!r}]: a dict of params holds one value per case "
                "(the cases on the first axis); got a scalar (for one value for "
                "every case repeat it, or pass a list of dicts)"
            )
        if len(set(lengths.values())) > 1:
            raise ValueError(
                f"params: the values have {sorted(set(lengths.values()))} cases "
                f"({lengths}); every key needs one value per case"
            )
        counts["params"] = next(iter(lengths.values()))
    elif isinstance(params, np.ndarray) and params.ndim == 2:
        counts["params"] = params.shape[0]
    given = {k: m for k, m in counts.items() if m is not None}
    if len(set(given.values())) > 1:
        raise ValueError(f"cases: the per-case arguments disagree on the number of cases ({given})")
    n = next(iter(given.values()), 1)
    if n < 1:
        raise ValueError(f"cases: {given}: a batch needs at least one case")
    return n


def _case_dicts(params, n):
    """The params of each case as a dict (None when ``params`` are vectors)."""
    if params is None:
        return [{}] * n
    if isinstance(params, (list, tuple)):
        bad = [i for i, p in enumerate(params) if not isinstance(p, dict)]
        if bad:
            raise ValueError(
                f"params[{bad[0]}]={params[bad[0]]!r}: must be a dict {{'<block>.<param>': value}}"
            )
        return list(params)
    if isinstance(params, dict):
        return [
            {
                k: np.asarray(v)[c] if not isinstance(v, (list, tuple)) else v[c]
                for k, v in params.items()
            }
            for c in range(n)
        ]
    if isinstance(params, np.ndarray):
        return None
    raise ValueError(
        f"params={params!r}: must be a list of dicts, a dict of per-case values "
        "or an array of parameter vectors"
    )


def _case_vectors(params, n, nparams, loop):
    """Parameter vectors given as an array (N, nparams), checked."""
    if params.ndim != 2 or params.shape != (n, nparams) or params.dtype.kind not in "fiu":
        raise ValueError(
            f"params: an array of parameter vectors must be real, of shape "
            f"({n}, {nparams}) for {loop.system.name!r}; got {params.dtype} "
            f"{params.shape}"
        )
    if not np.all(np.isfinite(params)):
        raise ValueError("params: the parameter vectors must be finite (found NaN or inf)")
    return np.array(params, dtype=float)


def _case_states(sys, initial_state, n):
    """Initial states (N, nstates): one shared vector or dict, or one per case, checked."""
    if isinstance(initial_state, dict):
        initial_state = named_state(sys, initial_state)
    elif isinstance(initial_state, (list, tuple)) and any(
        isinstance(x, dict) for x in initial_state
    ):
        initial_state = [named_state(sys, x) if isinstance(x, dict) else x for x in initial_state]
        if len({np.shape(x) for x in initial_state}) > 1:
            raise ValueError(
                "initial_state: per case, every item must be a dict or a vector of "
                f"{sys.nstates} values ({', '.join(sys.state_labels)})"
            )
    if np.ndim(initial_state) == 2:
        try:
            return np.array([_initial_state(sys, x) for x in initial_state])
        except ValueError as exc:
            raise ValueError(
                f"{exc} (per case: initial_state of shape (N, {sys.nstates}))"
            ) from None
    return np.tile(_initial_state(sys, initial_state), (n, 1))


def _case_inputs(sys, inputs, n, t):
    """Inputs (N or 1, ninputs, len(t)): one shared array or one per case, checked."""
    if np.ndim(inputs) == 3:
        try:
            return np.array([_input_array(sys, u, t) for u in inputs])
        except ValueError as exc:
            raise ValueError(
                f"{exc} (per case: inputs of shape (N, {sys.ninputs}, {t.size}))"
            ) from None
    return _input_array(sys, inputs, t)[None]


@dataclass(frozen=True, eq=False)
class BatchResult:
    """What :func:`simulate_batch` returns.

    Attributes
    ----------
    time : ndarray (nrec,)
        Recorded times (empty if ``metrics_only``).
    signals : dict of str to ndarray (N, nrec)
        One array per recorded signal, cases × time (views into ``records``;
        NaN after a divergence).
    records : ndarray (N, len(signals), nrec)
    metrics : dict of str to ndarray (N,)
        :data:`nsvctl.studies.metrics.KEYS`, accumulated over every step; NaN and
        ``finite = False`` for a case that diverged.
    completed : ndarray of bool (N,)
    diverged_at : ndarray (N,)
        Time of the step that diverged (NaN if none).
    final_state : ndarray (N, nstates)
        State at T, or the last state inside the bound.
    state_labels : tuple of str
    bytes_per_case : int
    wall_time : float
        Seconds in the compiled batch (compilation excluded).
    threads : int
    """

    time: np.ndarray
    signals: dict
    records: np.ndarray
    metrics: dict
    completed: np.ndarray
    diverged_at: np.ndarray
    final_state: np.ndarray
    state_labels: tuple
    bytes_per_case: int
    wall_time: float
    threads: int


def batch_memory(n_points, n_signals, record_every=1):
    """Bytes of one batch case: ``n_signals`` records at every ``record_every``-th of
    ``n_points`` grid points, plus the accumulator of the per-step hook (8-byte floats).

    Parameters
    ----------
    n_points : int
        Grid points of a case.
    n_signals : int
        Signals recorded.
    record_every : int
        Record every this many grid points.

    Returns
    -------
    int
        Bytes.
    """
    return 8 * (Recording(record_every).records(n_points) * n_signals + registry.step_hook().size)


def _check_work(expected_work):
    if (
        not isinstance(expected_work, (int, np.integer))
        or isinstance(expected_work, bool)
        or expected_work < 0
    ):
        raise ValueError(
            f"expected_work={expected_work!r}: must be an integer >= 0 (grid points: "
            "cases times steps)"
        )
    return int(expected_work)


def _check_threads(threads):
    if threads is None:
        return numba.config.NUMBA_NUM_THREADS
    if (
        not isinstance(threads, (int, np.integer))
        or isinstance(threads, bool)
        or not 1 <= threads <= numba.config.NUMBA_NUM_THREADS
    ):
        raise ValueError(
            f"threads={threads!r}: must be an integer from 1 to "
            f"{numba.config.NUMBA_NUM_THREADS} (numba's thread pool)"
        )
    return int(threads)


def simulate_batch(
    batch,
    timepts=None,
    inputs=None,
    initial_state=None,
    params=None,
    *,
    method=DEFAULT_METHOD,
    record_every=1,
    signals=None,
    metrics_only=False,
    metrics=True,
    t_skip=5.0,
    threads=None,
    max_bytes=2**30,
    max_state=MAX_STATE,
    expected_work=0,
):
    """Run every case of a :class:`CaseBatch`, or a batch of a system, in one compiled call.

    ``simulate_batch(sys, timepts, inputs, initial_state, params)`` with a system
    is :meth:`CaseBatch.from_system` run: a `control.TimeResponseList` of one
    `control.TimeResponseData` per case, each the response
    :func:`nsvctl.simulate` gives for that case, to the last bit
    (``.to_pandas()``, ``.plot()``); ``method``, ``record_every``, ``signals``,
    ``threads``, ``max_bytes`` and ``max_state`` apply, the metrics do not.  A
    diverging case raises :class:`~nsvctl.engine.simulate.SimulationDiverged`
    naming it.  A closed loop (no inputs) runs its cases on ``threads``; a loop
    with inputs one case after the other.

    Each case is the run :func:`nsvctl.simulate` makes of the loop with its initial
    state and parameters (for a batch of scenarios, the run
    :func:`nsvctl.studies.study.simulate_cascade` makes of each).  With
    ``threads > 1`` the cases run in parallel on numba threads (``prange``): the
    records land in one shared array without pickling and the GIL is released.  Scale across machines by calling this per batch
    (e.g. from Dask tasks).

    Parameters
    ----------
    batch : CaseBatch or control.InterconnectedSystem
    timepts, inputs, initial_state, params
        With a system: see :meth:`CaseBatch.from_system`.
    method : {"euler", "rk4"}
        With a system (a :class:`CaseBatch` has its own).
    record_every : int
        Record every k-th grid point (>= 1); the metrics use every point.
    signals : sequence of str, optional
        Output or state labels of the scenario loop to record (default: all
        outputs).
    metrics_only : bool
        Record nothing.
    metrics : bool
        Accumulate the metrics of the per-step hook (default; the loop must have its
        :attr:`~nsvctl.engine.registry.StepHook.signals`).
    t_skip : float
        Start of the tracking and observer metrics (s), <= T.
    threads : int, optional
        Number of numba threads (default: all).  With more than 1, a process
        whose pool runs on GNU OpenMP must not fork afterwards: start worker
        processes with "spawn" or "forkserver".
    max_bytes : int
        Refuse, before running, records of the whole batch over this size.
    max_state : float
        A state with |x| > max_state is a divergence.
    expected_work : int
        Grid points (cases times steps) the caller will run on this loop's structure
        in all, this call's included, e.g. a campaign's cases times steps: the tier is
        chosen for that much work (:func:`nsvctl.engine.codegen.choose_tier`; without
        it, repeated calls on one system object end on the fused tier once the linked
        tier's extra cost so far reaches the fused compile).

    Returns
    -------
    BatchResult or control.TimeResponseList
        A :class:`BatchResult` of a :class:`CaseBatch`; the responses of a system.

    Examples
    --------
    >>> from nsvctl.studies.scenario import Scenario
    >>> from nsvctl.studies.scenario_batch import scenario_batch
    >>> cases = [Scenario(T=6.0, eps_F=e, eps_M=e) for e in (-0.2, 0.0, 0.2)]
    >>> result = simulate_batch(scenario_batch(cases), metrics_only=True)
    >>> result.metrics["alpha_rms_deg"].shape
    (3,)

    A sweep of a loop of one's own, one gain per case:

    >>> import control, nsvctl
    >>> lag = nsvctl.linear_block(control.tf([1.0], [1.0, 1.0], inputs="u", outputs="y",
    ...                                      name="lag"))
    >>> loop = control.interconnect([lag], inputs="u", outputs="y")
    >>> t = nsvctl.time_grid(1.0, 1e-3)
    >>> responses = simulate_batch(loop, t, 1.0, params={"lag.B": [[[1.0]], [[2.0]]]})
    >>> [round(float(r.outputs[-1]), 4) for r in responses]     # Euler: B (1 - 0.999 ** 1000)
    [0.6323, 1.2646]
    """
    expected_work = _check_work(expected_work)
    if not isinstance(batch, CaseBatch):
        if not isinstance(batch, control.InputOutputSystem):
            raise ValueError(f"batch={batch!r}: must be a CaseBatch  or a system")
        if timepts is None:
            raise ValueError("timepts: a batch of a system needs its time grid")
        if metrics_only:
            raise ValueError(
                "metrics_only=True: a batch of a system has no metrics (they "
                "are the scenario cascade's)"
            )
        cases = CaseBatch.from_system(
            batch,
            timepts,
            0.0 if inputs is None else inputs,
            0.0 if initial_state is None else initial_state,
            params,
            method=method,
        )
        return cases.responses(
            record_every=record_every,
            signals=signals,
            threads=threads,
            max_bytes=max_bytes,
            max_state=max_state,
            expected_work=expected_work,
        )
    given = [
        name
        for name, value in (
            ("timepts", timepts),
            ("inputs", inputs),
            ("initial_state", initial_state),
            ("params", params),
        )
        if value is not None
    ] + ["method"] * (method != DEFAULT_METHOD)
    if given:
        raise ValueError(f"{given[0]}: a CaseBatch has its own (give it to CaseBatch.from_system)")
    if batch.inputs is not None:
        raise ValueError(
            "batch: a batch with inputs runs as responses (batch.responses(), or "
            "simulate_batch(sys, timepts, inputs, ...))"
        )
    if metrics and batch.moment_limits is None:
        raise ValueError(
            "metrics=True: this batch has no metrics (they are the scenario "
            "cascade's); pass metrics=False, or take batch.responses()"
        )
    system = batch.system
    prep = codegen.prepared(system)  # looked up once per call
    batch.check(prep)  # its arrays may have been written since it was made
    if metrics_only and not metrics:
        raise ValueError("metrics_only=True with metrics=False: the run would keep nothing")
    t = time_grid(batch.T, batch.dt) if batch.timepts is None else batch.timepts
    check_finite("t_skip", t_skip)
    if metrics and t_skip > t[-1]:
        raise ValueError(f"t_skip={t_skip!r}: must be <= T={t[-1]:g} s (metrics after t_skip)")
    selected = (
        () if metrics_only else (list(system.output_labels) if signals is None else list(signals))
    )
    recording = Recording(record_every, selected, max_bytes)
    names, _ = recording.select(system)
    threads = _check_threads(threads)
    loop = _batch_loop(prep, len(batch), t.size, False, expected_work)
    observe, hook = None, registry.step_hook()
    if metrics:
        labels = list(system.output_labels) + list(system.state_labels)
        position = {label: i for i, label in reversed(list(enumerate(labels)))}  # the first
        missing = [s for s in hook.signals if s not in position]
        if missing:
            raise ValueError(
                f"metrics=True: loop {system.name!r} has no signal {missing[0]!r} "
                "that the metrics read; pass metrics=False"
            )
        observe = (
            np.array([position[s] for s in hook.signals], dtype=np.int64),
            np.array([hook.settings(m, t_skip) for m in batch.moment_limits]),
            hook.new(len(batch)),
        )
    loop.ensure_compiled("parallel" if threads > 1 else "serial")
    x = np.array(batch.initial_state, dtype=float)
    start = time.perf_counter()
    out = run_batch(
        loop,
        t,
        x,
        batch.params,
        batch.method,
        recording,
        observe=observe,
        threads=threads,
        max_state=max_state,
    )
    wall = time.perf_counter() - start
    codegen.count_work(prep, loop, len(batch) * t.size)
    failed = out["status"] != 0
    return BatchResult(
        time=out["time"],
        signals={name: out["records"][:, i] for i, name in enumerate(names)},
        records=out["records"],
        metrics=hook.finalize(out["acc"], failed) if observe is not None else {},
        completed=~failed,
        diverged_at=np.where(failed, t[np.minimum(out["done"], t.size - 1)], np.nan),
        final_state=x,
        state_labels=tuple(system.state_labels),
        bytes_per_case=batch_memory(t.size, len(names), record_every),
        wall_time=wall,
        threads=threads,
    )
