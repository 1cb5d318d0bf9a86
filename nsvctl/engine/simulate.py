"""Fixed-step simulation of any python-control `NonlinearIOSystem`.

Sliding-mode loops switch sign() every step once on the sliding surface; the
adaptive solvers behind `control.input_output_response` then shrink their step
to nothing.  This module offers two ways to integrate with a fixed step:

* :func:`simulate`: `control.input_output_response`'s arguments (and its
  aliases ``T=``, ``U=``, ``X0=``, ...) and result, computed by explicit Euler,
  Heun or classical RK4 on the grid with zero-order-hold inputs (the input at t_k is
  held over [t_k, t_k+1)); an argument only scipy's solvers honour makes it run
  `control.input_output_response` itself, warned.  A system whose
  blocks are all compiled (:mod:`nsvctl.engine.system`) runs as one compiled
  right-hand side (:mod:`nsvctl.engine.codegen`); any other runs on python-control's
  own evaluation.  Both stop with :class:`SimulationDiverged` (time, state and
  the states that left the bound).
* :class:`FixedStepRK4`, :class:`FixedStepHeun` and :class:`FixedStepEuler` (one per
  method of :mod:`nsvctl.engine.methods`, :data:`SOLVERS`): `scipy.integrate.OdeSolver`
  classes, to stay inside python-control's own API::

      control.input_output_response(sys, T, U, X0, solve_ivp_method=FixedStepRK4,
                                    solve_ivp_kwargs={"first_step": 1e-3})

  (python-control interpolates the inputs linearly between time points.)
"""

import warnings

import numpy as np
import control
from control.nlsys import _process_vector_argument
from scipy.integrate import OdeSolver, DenseOutput

from .choices import ENGINES  # re-exported: the CLI reads it there
from . import blockcheck, codegen, interpreted
from .methods import METHODS, DEFAULT_METHOD, TABLE
from .integrate import SimulationDiverged, MAX_STATE, Recording, run, diverged, response
from .progress import progress_bar
from .system import CompiledSystem, real_array

__all__ = [
    "simulate",
    "SimulationDiverged",
    "FixedStepRK4",
    "FixedStepEuler",
    "METHODS",
    "DEFAULT_METHOD",
    "ENGINES",
    "SlowPathWarning",
    "compiled_loop",
    "time_grid",
    "check_step",
    "system_params",
    "MAX_STATE",
    "InputOutputResponseWarning",
    "SharedParameterWarning",
    "check_connected",
    "hold_unconnected",
    "SCIPY_METHODS",
    "UNCONNECTED",
    "FixedStepHeun",
    "SOLVERS",
]


class SlowPathWarning(UserWarning):
    """A loop runs on python-control's evaluation because a block cannot compile."""


def warn_slow_path(system, reason):
    """Warn once per block that ``system`` runs on python-control's path, and why."""
    warnings.warn(
        f"{system.name!r} runs on python-control's evaluation, about 1000 times "
        f"slower per step than compiled, because {reason}; make that block a "
        "compiled block (nsvctl.compiled_system with numba.njit functions) or pass "
        "engine='blocks' to choose this path",
        SlowPathWarning,
        stacklevel=3,
    )


def compiled_loop(sys, engine, observe=codegen.OBSERVE, work=0):
    """The :class:`~nsvctl.engine.codegen.CompiledLoop` that ``engine`` runs ``sys`` on, or None
    for python-control's evaluation (``engine="blocks"``, or ``"auto"`` with a block that
    cannot compile: warned).  ``work``: grid points the caller will integrate (cases
    times steps), for the choice of tier (:func:`nsvctl.engine.codegen.choose_tier`).

    Parameters
    ----------
    sys : control.InputOutputSystem
        The loop.
    engine : str
        As in :func:`nsvctl.simulate`.
    observe : tuple of (str, str)
        Module and name of the per-step hook the loop calls
        (:data:`nsvctl.engine.codegen.OBSERVE`).
    work : int
        Grid points the caller will integrate.

    Returns
    -------
    CompiledLoop or None

    Raises
    ------
    ValueError
        ``engine`` unknown, or a compiled engine asked of a system that cannot compile.
    """
    if engine not in ENGINES:
        raise ValueError(f"engine={engine!r}: must be one of {ENGINES}")
    if engine == "blocks":
        return None
    reason = codegen.why_not_compilable(sys)
    if reason and engine != "auto":
        raise ValueError(f"engine={engine!r}: {sys.name!r} cannot be compiled: {reason}")
    if reason:
        warn_slow_path(sys, reason)
        return None
    tier = engine if engine in codegen.TIERS else codegen.choose_tier(sys, observe, work)
    loop = codegen.compile_system(sys, observe, tier, runner="single")
    codegen.count_work(sys, loop, work)  # the caller runs it
    return loop


def time_grid(T, dt):
    """Uniform grid 0, dt, ..., T (T rounded to a whole number of steps).

    Parameters
    ----------
    T : float
        Horizon (s, > 0).
    dt : float
        Step (s, > 0); the horizon holds at least one step.

    Returns
    -------
    ndarray
        The grid times (s).
    """
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt={dt!r}: must be > 0 and finite")
    if not (np.isfinite(T) and T > 0):
        raise ValueError(f"T={T!r}: must be > 0 and finite")
    nsteps = int(round(T / dt))
    if nsteps < 1:
        raise ValueError(f"T={T!r}, dt={dt!r}: the horizon must hold at least one step")
    return np.arange(nsteps + 1) * dt


def _uniform_step(timepts):
    t = real_array("timepts", timepts)
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"timepts: must be a 1-D array of at least 2 times, got shape {t.shape}")
    steps = np.diff(t)
    dt = steps.mean()
    if (
        not np.all(np.isfinite(t))
        or dt <= 0
        or np.max(np.abs(steps - dt)) > 1e-9 * max(1.0, abs(t[-1]))
    ):
        raise ValueError("timepts: must be finite, uniformly spaced and increasing (a fixed step)")
    return t, dt


def _input_array(sys, inputs, t):
    """The inputs as an array (ninputs, len(t)); a list or tuple is python-control's: its
    elements stacked, each a scalar or vector broadcast over time or a time series."""
    nt = t.size
    if isinstance(inputs, (list, tuple)) and len(inputs) != nt:
        rows = []
        for i, u in enumerate(inputs):
            u = real_array(f"inputs[{i}]", u)
            if u.ndim == 0 or (u.ndim == 1 and u.shape[0] != nt):
                u = np.outer(u, np.ones(nt))
            elif not (u.ndim == 1 or (u.ndim == 2 and u.shape[1] == nt)):
                raise ValueError(
                    f"inputs[{i}]: shape {u.shape} is neither a value, a vector "
                    f"nor a time series of {nt} points"
                )
            rows.append(u.reshape(-1, nt))
        inputs = np.vstack(rows) if rows else np.zeros((0, nt))
    U = real_array("inputs", inputs)
    if U.ndim == 0:
        U = np.full((sys.ninputs, nt), float(U))
    elif U.ndim == 1 and sys.ninputs == 1 and U.size == nt:
        U = U.reshape(1, nt)
    elif U.ndim == 1 and U.size == sys.ninputs:
        U = np.repeat(U.reshape(-1, 1), nt, axis=1)
    elif U.shape != (sys.ninputs, nt):
        raise ValueError(
            f"inputs: shape {U.shape} does not fit {sys.ninputs} inputs "
            f"({', '.join(sys.input_labels)}) at {nt} time points"
        )
    if not np.all(np.isfinite(U)):
        raise ValueError("inputs: must be finite (found NaN or inf)")
    return U


def _initial_state(sys, initial_state):
    """The initial state by python-control's own rule (its ``_process_vector_argument``):
    a list is its elements flattened and stacked, a scalar sets every state, a short
    vector is padded with zeros (python-control's warning when its last value is not 0)."""
    parts = initial_state if isinstance(initial_state, (list, tuple)) else [initial_state]
    for i, v in enumerate(parts):
        real_array("initial_state" if len(parts) == 1 else f"initial_state[{i}]", v)
    count = sum(np.size(v) for v in parts)
    if count > max(sys.nstates, 1):
        raise ValueError(
            f"initial_state: {count} values, the system has {sys.nstates} "
            f"states ({', '.join(sys.state_labels)})"
        )
    x, _ = _process_vector_argument(initial_state, "X0", sys.nstates)
    x = real_array("initial_state", x).reshape(-1)
    if not np.all(np.isfinite(x)):
        raise ValueError(f"initial_state={x!r}: must be finite")
    return x


def _leaves(sys):
    if isinstance(sys, control.InterconnectedSystem):
        return [leaf for sub in sys.syslist for leaf in _leaves(sub)]
    return [sys]


def _own_params(ic):
    """The parameters an interconnection was given (``control.interconnect(params=...)``),
    without the defaults of its blocks that python-control merges into it when none are
    given (told by identity: the merged values are the blocks' own objects)."""
    merged = [sub.params or {} for sub in ic.syslist]  # each a new dict: made once here
    return {
        k: v for k, v in (ic.params or {}).items() if not any(k in p and p[k] is v for p in merged)
    }


def _given(sys, params):
    """``[(leaf, keys it is given)]``: the run's ``params`` over each enclosing
    interconnection's own ``params=``, the outer over the inner (python-control's order)."""
    out = []

    def walk(node, given, where):
        if isinstance(node, control.InterconnectedSystem):
            own = _own_params(node)
            if own:
                where.append((f"control.interconnect(params=...) of {node.name!r}", own))
            given = {**own, **given}
            for sub in node.syslist:
                walk(sub, given, where)
        else:
            out.append((node, given))

    sources = [("params", params)]
    walk(sys, params, sources)
    return out, sources


def _check_keys(sys, leaves, what, keys):
    """Refuse a key of ``keys`` that no block of ``sys`` takes (see :func:`system_params`)."""
    ours = {leaf.name: leaf for leaf in leaves if isinstance(leaf, CompiledSystem)}
    theirs = {leaf.name: leaf for leaf in leaves if not isinstance(leaf, CompiledSystem)}
    plain = {
        k
        for leaf in leaves
        for k in (leaf.param_names if isinstance(leaf, CompiledSystem) else (leaf.params or {}))
    }
    dotted = sorted(f"{name}.{k}" for name, leaf in ours.items() for k in leaf.param_names)
    unknown = []
    for key in keys:
        if not isinstance(key, str) or not key:
            raise ValueError(f"{what}: key {key!r} must be a parameter name (a string)")
        block, dot, local = key.rpartition(".")
        if dot and block in theirs and block not in ours and local in (theirs[block].params or {}):
            raise ValueError(
                f"{what}[{key!r}]: {block!r} is a python-control block, whose functions read "
                f"their parameters by plain name and which control.input_output_response "
                f"would not give {key!r}: give {local!r} (it sets {local!r} of every block "
                "that has one)"
            )
        if not (
            (dot and block in ours and local in ours[block].param_names)
            or (not dot and key in plain)
        ):
            unknown.append(key)
    if unknown:
        raise ValueError(
            f"{what}: unknown key(s) {unknown}; the parameters of {sys.name!r} "
            f"are {dotted + sorted(plain)} ('<block>.<param>' sets one block's, "
            "a plain name that of every block with a parameter of that name)"
        )


class SharedParameterWarning(UserWarning):
    """A python-control block's default reaches another block under
    `control.input_output_response` (python-control's merged defaults), not under
    :func:`simulate`."""


def _warn_shared_defaults(sys, given):
    """Warn of a parameter name that a python-control block shares with another block, left
    to the defaults: python-control's interconnection gives both one value (the last
    block's), :func:`simulate` each its own."""
    if not isinstance(sys, control.InterconnectedSystem) or _own_params(sys):
        return  # python-control merges the defaults only without params=
    names = {}
    for leaf, keys in given:
        own = leaf.param_names if isinstance(leaf, CompiledSystem) else list(leaf.params or {})
        for k in own:
            if k not in keys:
                names.setdefault(k, []).append(leaf)
    for k, leaves in names.items():
        if len(leaves) > 1 and any(not isinstance(leaf, CompiledSystem) for leaf in leaves):
            warnings.warn(
                f"parameter {k!r} of blocks {[leaf.name for leaf in leaves]} is left "
                "to each block's default here, but under "
                "control.input_output_response python-control gives the blocks one "
                f"value (the last python-control block's): pass {k!r} or rename it",
                SharedParameterWarning,
                stacklevel=4,
            )


def system_params(sys, params=None):
    """The parameters a run of ``sys`` uses: the defaults of every block, updated by ``params``.

    One rule, the same under :func:`nsvctl.simulate` and
    `control.input_output_response`:

    * ``"<block>.<param>"`` sets that parameter of the one nsvctl block of that name
      (``{"tsm_observer.K": [25.0]}``);
    * a plain ``"<param>"`` is python-control's flat key: it sets the parameter of
      every block that has one by that name, python-control's blocks and nsvctl's
      (``{"kp": 8}``); a dotted key of the same block wins over it;
    * the interconnection's own ``params=`` (``control.interconnect(..., params=)``)
      follow the same rule, under the run's;
    * a key that no block takes is an error naming the keys there are; so is a dotted
      key naming a python-control block (its functions read plain names, and
      `control.input_output_response` would not give it the key: use the plain name).

    Parameters
    ----------
    sys : control.InputOutputSystem
        The loop.
    params : dict, optional
        The run's ``params=``.

    Returns
    -------
    dict
        ``{"<block>.<param>": value}`` of every parameter of every block, as the run
        uses it.

    Raises
    ------
    ValueError
        A key that no block takes, or a bad value (naming the key).
    """
    params = {} if params is None else params
    if not isinstance(params, dict):
        raise ValueError(
            f"params={params!r}: must be a dict {{'<block>.<param>' or '<param>': value}}"
        )
    for key, value in params.items():
        real_array(f"params[{key!r}]", value)  # real numbers, for every block
    given, sources = _given(sys, params)
    leaves = [leaf for leaf, _ in given]
    for what, keys in sources:
        _check_keys(sys, leaves, what, keys)
    _warn_shared_defaults(sys, given)
    used = {}
    for leaf, keys in given:
        if isinstance(leaf, CompiledSystem):
            values = leaf.param_values(keys)  # shape and value checks
        else:
            values = {k: keys.get(k, v) for k, v in (leaf.params or {}).items()}
        used.update(
            {
                f"{leaf.name}.{k}": (float(v) if np.ndim(v) == 0 else np.array(v, dtype=float))
                for k, v in values.items()
            }
        )
    return used


def _deliver_params(sys, params):
    """Give every block of ``sys`` its values of a run on python-control's path:
    ``params`` is :func:`system_params`'s dict (a value for every parameter of every
    block, by its block's name); each python-control block gets its own by their plain
    names, as its functions read them."""
    for leaf in _leaves(sys):
        prefix = f"{leaf.name}."
        if isinstance(leaf, CompiledSystem):
            leaf._update_params({k: v for k, v in params.items() if k.startswith(prefix)})
        else:
            leaf._current_params = {
                **(leaf.params or {}),
                **{k[len(prefix) :]: v for k, v in params.items() if k.startswith(prefix)},
            }


def check_step(sys, dt, method, params=None):
    """Refuse a fixed step that is unstable for a block's own linear dynamics.

    Each compiled block that knows its stable step (``max_step``: filters,
    actuators) is asked with its parameters of this run.  ``sys`` may also be
    a list of blocks.

    Parameters
    ----------
    sys : control.InputOutputSystem or list of them
        The loop, or its blocks.
    dt : float
        The step (s).
    method : str
        The fixed-step method.
    params : dict, optional
        The run's ``params=``.

    Raises
    ------
    ValueError
        Naming the block, the step and the largest stable one.
    """
    leaves = [b for s in sys for b in _leaves(s)] if isinstance(sys, list) else _leaves(sys)
    for leaf in leaves:
        limit = getattr(leaf, "max_step", None)
        if limit is None:
            continue
        largest = limit(method, leaf.param_values(params))
        if dt >= largest:
            raise ValueError(
                f"dt={dt:g} s: {method} is unstable for block {leaf.name!r} "
                f"(its parameters {leaf.param_values(params)}); the step must be "
                f"< {largest:.4g} s"
            )


#: The argument names of `control.input_output_response` and their aliases (``T=``, ``U=``,
#: ``X0=``, ``return_x=``, ``t_eval=``; legacy ``u=``, ``x0=``): python-control's own table.
try:
    from control.timeresp import _timeresp_aliases as _ALIASES
except ImportError:  # python-control 0.10.1 has no table
    _ALIASES = {
        "timepts": (["T"], []),
        "inputs": (["U"], ["u"]),
        "initial_state": (["X0"], ["x0"]),
        "return_states": (["return_x"], []),
        "evaluation_times": (["t_eval"], []),
    }
#: Solvers of `scipy.integrate.solve_ivp` by name (python-control's ``method=`` alias).
SCIPY_METHODS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")
#: What :func:`simulate` does with a loop input that is neither connected nor an input of
#: the loop: refuse it (naming it), or run with it held at zero as python-control does.
UNCONNECTED = ("error", "allow")


class InputOutputResponseWarning(UserWarning):
    """:func:`simulate` runs `control.input_output_response` for an argument the fixed-step
    path cannot honour (a scipy solver, a non-uniform grid, a discrete-time system,
    evaluation times off the grid)."""


def _aliases(kwargs, named):
    """``named`` (argument: value given by name) updated by python-control's aliases in
    ``kwargs`` (popped), with python-control's errors for two values of one argument and
    its warning for a legacy name."""
    defaults = {
        "timepts": None,
        "inputs": 0.0,
        "initial_state": 0.0,
        "return_states": False,
        "evaluation_times": "T",
    }
    for name in defaults:
        aliases, legacy = _ALIASES[name]
        for kw in [*legacy, *aliases]:
            if kw not in kwargs:
                continue
            if kw in legacy:
                warnings.warn(
                    f"alias `{kw}` is legacy name; use `{name}` instead",
                    PendingDeprecationWarning,
                    stacklevel=3,
                )
            value = kwargs.pop(kw)
            if named[name] is not defaults[name]:
                raise TypeError(f"multiple values for parameter `{name}` (via {kw})")
            named[name] = value
    return named


def _is_solver(method):
    return (isinstance(method, str) and method in SCIPY_METHODS) or (
        isinstance(method, type) and issubclass(method, OdeSolver)
    )


def check_connected(sys, unconnected="error"):
    """Refuse an interconnection with a block input that is neither connected to an output
    nor an input of the interconnection (python-control only warns "Unused input(s)" and
    holds it at zero), at every level of nesting.

    Parameters
    ----------
    sys : control.InputOutputSystem
        The loop.
    unconnected : str
        ``"error"`` (default) or ``"allow"``.

    Raises
    ------
    ValueError
        Naming the inputs (``"<block>.<signal>"``) and ``unconnected="allow"``.
    """
    if unconnected not in UNCONNECTED:
        raise ValueError(f"unconnected={unconnected!r}: must be one of {UNCONNECTED}")
    if unconnected == "allow" or not isinstance(sys, control.InterconnectedSystem):
        return
    held = getattr(sys, "held_inputs", ())
    loose = [s for s in sys.unused_signals()[0].values() if s not in held]
    if loose:
        raise ValueError(
            f"{sys.name!r}: block input(s) {loose} are neither connected to an "
            "output nor inputs of the loop (they would be held at 0): connect "
            "them (signal names must match exactly: python-control names one "
            "signal 'e', nsvctl's n-channel blocks 'e[0]'), or pass "
            "unconnected='allow'"
        )
    for sub in sys.syslist:
        check_connected(sub, unconnected)


def hold_unconnected(sys):
    """Declare that the block inputs of ``sys`` now neither connected nor inputs of it
    are held at zero on purpose (python-control's ``check_unused=False``, which it does
    not record): :func:`check_connected` lets them pass.  Returns ``sys``.

    Parameters
    ----------
    sys : control.InterconnectedSystem

    Returns
    -------
    control.InterconnectedSystem
        ``sys``.
    """
    sys.held_inputs = tuple(sys.unused_signals()[0].values())
    return sys


def _on_grid(t, t_eval):
    """Positions of ``t_eval`` in the grid ``t``, or None if a time is not a grid point."""
    t_eval = real_array("evaluation_times", t_eval).reshape(-1)
    k = np.clip(np.searchsorted(t, t_eval), 0, t.size - 1)
    k = np.where((k > 0) & (np.abs(t[k - 1] - t_eval) < np.abs(t[k] - t_eval)), k - 1, k)
    ok = np.abs(t[k] - t_eval) <= 1e-9 * max(1.0, abs(t[-1]))
    return k if np.all(ok) else None


def _delegate(
    sys,
    t,
    inputs,
    initial_state,
    params,
    ignore_errors,
    transpose,
    return_states,
    squeeze,
    solve_ivp_kwargs,
    evaluation_times,
    solve_ivp_method,
    reason,
    nsvctl_only,
):
    """Run `control.input_output_response` itself, with a one-line warning saying why."""
    changed = [f"{k}={v!r}" for k, (v, default) in nsvctl_only.items() if v != default]
    if changed:
        raise ValueError(
            f"{', '.join(changed)}: not available where nsvctl.simulate runs "
            f"control.input_output_response ({reason})"
        )
    system_params(sys, params)  # the one rule, checked
    method = solve_ivp_method or (solve_ivp_kwargs or {}).get("method") or "RK45"
    warnings.warn(
        f"nsvctl.simulate runs control.input_output_response (scipy's "
        f"{getattr(method, '__name__', method)}, inputs interpolated linearly) "
        f"because {reason}",
        InputOutputResponseWarning,
        stacklevel=4,
    )
    extra = {"solve_ivp_method": solve_ivp_method} if solve_ivp_method is not None else {}
    return control.input_output_response(
        sys,
        t,
        inputs,
        initial_state,
        params,
        ignore_errors=ignore_errors,
        transpose=transpose,
        return_states=return_states,
        squeeze=squeeze,
        solve_ivp_kwargs=solve_ivp_kwargs,
        evaluation_times=evaluation_times,
        **extra,
    )


def simulate(
    sys,
    timepts=None,
    inputs=0.0,
    initial_state=0.0,
    params=None,
    ignore_errors=False,
    transpose=False,
    return_states=False,
    squeeze=None,
    solve_ivp_kwargs=None,
    evaluation_times="T",
    *,
    method=None,
    engine="auto",
    record_every=1,
    signals=None,
    max_bytes=2**31,
    max_state=MAX_STATE,
    progress=False,
    unconnected="error",
    **kwargs,
):
    """Simulate with fixed-step explicit Euler on the grid ``timepts``, inputs held over
    each step (zero-order hold): `control.input_output_response`'s arguments and result.

    The default method is not python-control's (adaptive RK45 with inputs interpolated
    linearly between time points): the sliding-mode loops nsvctl is made for switch
    sign() every step, where an adaptive solver's step falls to nothing.  ``method="rk4"``
    is classical Runge-Kutta on the same grid.  A system whose blocks are all compiled
    (:mod:`nsvctl.engine.system`) runs as one compiled right-hand side; any other on
    python-control's evaluation of its blocks, with the same fixed step.  Where that
    cannot honour an argument, `control.input_output_response` itself runs, with an
    :class:`InputOutputResponseWarning` saying why: ``solve_ivp_method`` (or a scipy
    solver as ``method``) or ``solve_ivp_kwargs``, a non-uniform ``timepts``, a
    discrete-time system, ``evaluation_times`` off the grid.

    Parameters
    ----------
    sys : control.NonlinearIOSystem or list of them
        The system (a list: one response each, a `control.TimeResponseList`).
    timepts (or T) : array_like
        Time points; uniformly spaced, their spacing is the step.
    inputs (or U) : array_like, list or number
        A scalar, one value per input, an array (ninputs, len(timepts)), or
        python-control's list whose elements are stacked, each a value, a vector
        or a time series (``[np.sin(t), 0]``); held over each step.
    initial_state (or X0) : array_like, list or number
        python-control's rule: a scalar sets every state, a list is its elements
        flattened and stacked (``[np.array([1.0]), 2.0]``), a short vector is padded
        with zeros (with python-control's warning when its last value is not 0).
    params : dict, optional
        One rule for every block, the same as under `control.input_output_response`
        (:func:`system_params`): ``"<block>.<param>"`` sets one nsvctl block's
        parameter (``{"tsm_observer.K": [25.0]}``), a plain name is python-control's
        flat key and sets the parameter of every block that has one; the
        interconnection's own ``params=`` count too, under these.  A key that no block
        takes raises.  The response's ``params`` records every value used.
    ignore_errors : bool
        Only False: a diverging run raises :class:`SimulationDiverged` (nsvctl never
        returns NaN); True is refused.
    transpose, return_states (or return_x), squeeze
        As in `control.input_output_response`.
    solve_ivp_kwargs : dict, optional
        Given: `control.input_output_response` runs (scipy's solver, warned).
    evaluation_times (or t_eval) : array_like, optional
        Times to record (default: ``timepts``); points of the grid are taken from the
        fixed-step run, others make `control.input_output_response` run (warned).
    **kwargs
        python-control's keyword aliases (``T``, ``U``, ``X0``, ``return_x``,
        ``t_eval``) and ``solve_ivp_method`` (a str or `scipy.integrate.OdeSolver`):
        given, `control.input_output_response` runs with it (warned);
        ``solve_ivp_method=nsvctl.FixedStepRK4`` with ``solve_ivp_kwargs={"first_step":
        h}`` is a fixed step inside python-control.
    method : {"euler", "heun", "rk4"}
        Explicit Euler (the default, :data:`DEFAULT_METHOD`), Heun's method or classical
        RK4 on the grid (:data:`nsvctl.engine.methods.TABLE`).  A scipy solver's name (``"RK45"``, ...) is python-control's alias of
        ``solve_ivp_method``.
    engine : str
        One of ``"auto"`` (default): compiled when every block is, else python-control's
        evaluation with a :class:`SlowPathWarning` naming the block; ``"compiled"``:
        compiled (the error names a block that cannot); ``"linked"``/``"fused"``: that
        tier of the compiler (``docs/engine.md``); ``"blocks"``: python-control's
        evaluation of the interconnection.  Every engine gives the same numbers.
    record_every : int
        Keep every k-th time point (the step is still ``timepts``'s).
    signals : sequence of str, optional
        Output, input and state labels to keep (default: all).
    max_bytes : float
        Refuse, before running, a run whose records would take more memory.
    max_state : float
        A state with ``|x| > max_state`` (or non-finite) is a divergence.
    progress : bool
        Show a progress bar (python-control path).
    unconnected : {"error", "allow"}
        A block input that is neither connected nor an input of the loop: refused,
        naming it (the default), or run held at zero as python-control does
        (``"allow"``).

    Returns
    -------
    control.TimeResponseData or control.TimeResponseList
        Time, outputs, states and inputs (those kept) with the system's labels, titled
        and plotted (``plot_inputs``) as python-control's; a list of systems gives a
        `control.TimeResponseList`.

    Raises
    ------
    SimulationDiverged
        With the time, the last state inside the bound and the states that left it.
    TypeError
        An argument `control.input_output_response` does not take either.
    ValueError
        A bad argument, naming it, before anything runs.

    Examples
    --------
    >>> import numpy as np, control, nsvctl
    >>> sys = control.nlsys(lambda t, x, u, p: -x + u, None, inputs=1, states=1, outputs=1)
    >>> resp = nsvctl.simulate(sys, T=np.linspace(0, 1, 101), U=1.0, X0=0.0, method="rk4")
    >>> round(float(resp.outputs[-1]), 4)
    0.6321
    """
    named = _aliases(
        kwargs,
        {
            "timepts": timepts,
            "inputs": inputs,
            "initial_state": initial_state,
            "return_states": return_states,
            "evaluation_times": evaluation_times,
        },
    )
    solve_ivp_method = kwargs.pop("solve_ivp_method", None)
    if kwargs:
        raise TypeError(f"simulate: unrecognized keyword(s) {sorted(kwargs)}")
    if method is not None and _is_solver(method):
        if solve_ivp_method is not None:
            raise ValueError(
                f"method={method!r} and solve_ivp_method={solve_ivp_method!r}: give the solver once"
            )
        method, solve_ivp_method = None, method
    arguments = dict(
        params=params,
        ignore_errors=ignore_errors,
        transpose=transpose,
        squeeze=squeeze,
        solve_ivp_kwargs=solve_ivp_kwargs,
        method=method,
        engine=engine,
        record_every=record_every,
        signals=signals,
        max_bytes=max_bytes,
        max_state=max_state,
        progress=progress,
        unconnected=unconnected,
        **named,
    )
    if solve_ivp_method is not None:
        arguments["solve_ivp_method"] = solve_ivp_method
    if isinstance(sys, (list, tuple)):
        return control.TimeResponseList([simulate(s, **arguments) for s in sys])
    return _simulate_one(sys, **arguments)


def _simulate_one(
    sys,
    timepts,
    inputs,
    initial_state,
    params,
    ignore_errors,
    transpose,
    return_states,
    squeeze,
    solve_ivp_kwargs,
    evaluation_times,
    method,
    engine,
    record_every,
    signals,
    max_bytes,
    max_state,
    progress,
    unconnected,
    solve_ivp_method=None,
):
    """:func:`simulate` of one system."""
    if not isinstance(sys, control.NonlinearIOSystem):
        raise ValueError(f"sys={sys!r}: must be a control.NonlinearIOSystem")
    if method is not None and method not in METHODS:
        raise ValueError(
            f"method={method!r}: must be one of {METHODS} (or a scipy solver: "
            f"{', '.join(SCIPY_METHODS)})"
        )
    if engine not in ENGINES:
        raise ValueError(f"engine={engine!r}: must be one of {ENGINES}")
    if not (isinstance(max_state, (int, float, np.number)) and max_state > 0):
        raise ValueError(f"max_state={max_state!r}: must be a number > 0")
    if ignore_errors:
        raise ValueError(
            f"ignore_errors={ignore_errors!r}: nsvctl.simulate stops a diverging "
            "run with SimulationDiverged (time, state, the states that left "
            "the bound) and never returns NaN; catch it instead"
        )
    if timepts is None:
        raise ValueError("timepts: required (the time points, uniformly spaced)")
    check_connected(sys, unconnected)
    t = real_array("timepts", timepts).reshape(-1)
    grid = (
        None if isinstance(evaluation_times, str) or evaluation_times is None else evaluation_times
    )
    reason = (
        f"solve_ivp_method={getattr(solve_ivp_method, '__name__', solve_ivp_method)!r}"
        if solve_ivp_method is not None
        else "solve_ivp_kwargs are scipy's"
        if solve_ivp_kwargs
        else f"{sys.name!r} is discrete-time (dt={sys.dt})"
        if sys.isdtime(strict=True)
        else None
    )
    if reason is None:
        try:
            t, dt = _uniform_step(t)
        except ValueError:
            if t.ndim != 1 or t.size < 2 or not np.all(np.diff(t) > 0):
                raise
            reason = "timepts are not uniformly spaced (the fixed step is their spacing)"
    keep = None
    if reason is None and grid is not None:
        keep = _on_grid(t, grid)
        if keep is None:
            reason = "evaluation_times are not all points of the grid timepts"
        elif record_every != 1:
            raise ValueError(f"record_every={record_every!r} with evaluation_times: give one")
    if reason is not None:
        nsvctl_only = {
            "method": (method, None),
            "record_every": (record_every, 1),
            "signals": (signals, None),
            "progress": (progress, False),
            "max_bytes": (max_bytes, 2**31),
            "max_state": (max_state, MAX_STATE),
            "engine": (engine if engine != "blocks" else "auto", "auto"),
        }
        return _delegate(
            sys,
            t,
            inputs,
            initial_state,
            params,
            ignore_errors,
            transpose,
            return_states,
            squeeze,
            solve_ivp_kwargs,
            evaluation_times,
            solve_ivp_method,
            reason,
            nsvctl_only,
        )
    method = DEFAULT_METHOD if method is None else method
    used = system_params(sys, params)  # on the user's blocks (the one rule)
    sys = codegen.with_compiled_leaves(sys)  # python-control linear blocks, compiled
    U = _input_array(sys, inputs, t)
    x0 = _initial_state(sys, initial_state)
    check_step(sys, dt, method, used)
    recording = Recording(record_every, signals, max_bytes)
    resp = _interpret(sys, engine, t, dt, U, x0, method, used, recording, max_state, progress)
    loop = None if resp is not None else compiled_loop(sys, engine, work=t.size)
    if loop is not None:
        resp = run(loop, t, U, x0, method, loop.param_vector(used), recording, max_state, used)
    elif resp is None:
        names, sel = recording.select(sys)
        recording.check_memory(t.size, len(names))
        resp = _simulate_blocks(
            sys, t, dt, U, x0, method, used, used, recording, names, sel, max_state, progress
        )
    if keep is not None:
        resp.t = resp.t[keep]
        for attr in ("y", "x", "u"):
            if getattr(resp, attr) is not None:
                setattr(resp, attr, getattr(resp, attr)[..., keep])
    resp.transpose, resp.return_x, resp.squeeze = bool(transpose), bool(return_states), squeeze
    return resp


def _interpret(sys, engine, t, dt, U, x0, method, used, recording, max_state, progress):
    """The response of the interpreted tier (:mod:`nsvctl.engine.interpreted`) when
    ``engine="auto"`` has no machine code of ``sys`` at hand and interpreting the run
    costs less than the compile it would wait for (:func:`interpreted.worth_interpreting`);
    else None (a compiled tier or python-control's path runs)."""
    if engine != "auto" or codegen.why_not_compilable(sys):
        return None
    prep = codegen.prepared(sys)
    key = prep.fused_key(codegen.OBSERVE)[0]
    evaluations = t.size * TABLE[method].stages  # the first reuses the recorded outputs
    # what the tier choose_tier picks would wait for: the cheaper of the two
    wait = min(codegen.tier_costs(sys, codegen.OBSERVE, t.size).values())
    if not interpreted.worth_interpreting(key, evaluations, len(prep.flat.leaves), wait):
        return None
    return interpreted_run(sys, t, dt, U, x0, method, used, recording, max_state, progress, key)


def interpreted_run(sys, t, dt, U, x0, method, used, recording, max_state, progress, key=None):
    """The response of a compilable ``sys`` on the interpreted tier
    (:class:`~nsvctl.engine.interpreted.InterpretedLoop`), its blocks checked first as
    before a compiled run; None if a block function does not run as Python (a numba
    overload): a compiled tier runs it.  Arguments as :func:`_simulate_blocks`'s;
    ``key``: the structure its CPU time is counted against."""
    prep = codegen.prepared(sys)
    flat, order = prep.flat, prep.order
    names, sel = recording.select(sys)
    recording.check_memory(t.size, len(names))
    blockcheck.check_loop(flat, order, t[0], x0, U[:, 0])  # as before a compiled run
    _deliver_params(sys, used)
    program = interpreted.InterpretedLoop(flat, order)
    try:
        with np.errstate(all="ignore"):
            program.derivative(t[0], x0, U[:, 0])
    except Exception:  # noqa: BLE001 - not Python-callable: the compiled tiers run it
        return None
    return program.run_timed(
        key or prep.fused_key(codegen.OBSERVE)[0],
        lambda: _simulate_blocks(
            sys,
            t,
            dt,
            U,
            x0,
            method,
            None,
            used,
            recording,
            names,
            sel,
            max_state,
            progress,
            program=program,
        ),
    )


def _simulate_blocks(
    sys, t, dt, U, x, method, params, used, recording, names, sel, max_state, progress, program=None
):
    """The python-control path of :func:`simulate`; with ``program`` (an
    :class:`~nsvctl.engine.interpreted.InterpretedLoop`, its blocks' parameters
    delivered), the loop's flat program in Python instead of python-control's
    evaluation."""
    nt = t.size
    if program is None:
        f = lambda tk, xk, uk: np.asarray(sys._rhs(tk, xk, uk), dtype=float)  # noqa: E731
        g = lambda tk, xk, uk: np.asarray(sys._out(tk, xk, uk), dtype=float)  # noqa: E731
        _deliver_params(sys, params or {})
    else:
        f, g = program.derivative, program.outputs
    every = recording.record_every
    times = t[::every]
    rec = np.empty((len(names), times.size))
    bar = progress_bar(nt - 1, progress, f"simulate {sys.name}", "step")
    labels = list(sys.state_labels)
    scheme = TABLE[method]
    for k in range(nt):
        uk = U[:, k]
        try:
            if k % every == 0:
                w = np.concatenate([g(t[k], x, uk), uk, x])
                rec[:, k // every] = w[sel]
            if k == nt - 1:
                break
            x_new = scheme.step(lambda tk, xk: f(tk, xk, uk), t[k], x, dt)
        except blockcheck.BlockError:
            bar.close()
            raise
        except (
            np.linalg.LinAlgError,
            FloatingPointError,
            ZeroDivisionError,
            OverflowError,
            ValueError,
        ):
            bar.close()
            failure = (
                blockcheck.failing_subsystem(sys, t[k], x, uk)
                if program is None
                else blockcheck.failing_block(program.flat, program.order, t[k], x, uk)
            )
            raise diverged(t[k + 1], x, x, labels, 2, max_state, failure) from None
        if not np.all(np.abs(x_new) <= max_state):
            bar.close()
            raise diverged(t[k + 1], x, x_new, labels, 1, max_state)
        x = x_new
        if k % 1000 == 999:
            bar.update(1000)
    bar.close()
    return response(sys, times, sel, rec, used)


class _LinearDenseOutput(DenseOutput):
    def __init__(self, t_old, t, y_old, y):
        super().__init__(t_old, t)
        self.y_old, self.dy = y_old, (y - y_old)

    def _call_impl(self, t):
        theta = (np.asarray(t) - self.t_old) / (self.t - self.t_old)
        return (
            self.y_old[:, None] + np.outer(self.dy, theta)
            if np.ndim(t)
            else self.y_old + theta * self.dy
        )


class _FixedStepSolver(OdeSolver):
    """Base of the fixed-step `OdeSolver` classes: ``first_step`` is the step, ``method``
    the :class:`~nsvctl.engine.methods.Method`."""

    method = None

    def __init__(self, fun, t0, y0, t_bound, vectorized=False, first_step=None, **extraneous):
        if first_step is None or not (np.isfinite(first_step) and first_step > 0):
            raise ValueError(
                f"first_step={first_step!r}: a fixed-step solver needs the step "
                "h > 0 as solve_ivp_kwargs={'first_step': h}"
            )
        super().__init__(fun, t0, y0, t_bound, vectorized, support_complex=False)
        self.h = float(first_step)
        self.y_old = None

    def _step_impl(self):
        h = min(self.h, abs(self.t_bound - self.t)) * self.direction
        y_new = self.method.step(self.fun, self.t, self.y, h)
        if not np.all(np.isfinite(y_new)):
            raise SimulationDiverged(self.t + h, self.y)
        self.y_old = self.y
        self.t, self.y = self.t + h, y_new
        return True, None

    def _dense_output_impl(self):
        return _LinearDenseOutput(self.t_old, self.t, self.y_old, self.y)


def _solver_class(name):
    m = TABLE[name]
    doc = (
        f"{m.title[0].upper()}{m.title[1:]} with a fixed step, as a "
        "`scipy.integrate.OdeSolver` (``first_step`` = h)."
    )
    return type(
        m.solver,
        (_FixedStepSolver,),
        {"__doc__": doc, "__module__": __name__, "__qualname__": m.solver, "method": m},
    )


#: The `scipy.integrate.OdeSolver` class of each method, by name.
SOLVERS = {name: _solver_class(name) for name in TABLE}
FixedStepEuler, FixedStepHeun, FixedStepRK4 = SOLVERS["euler"], SOLVERS["heun"], SOLVERS["rk4"]
"""The fixed-step solvers of python-control's ``solve_ivp_method=`` (Euler, Heun, RK4 on the
grid given by ``solve_ivp_kwargs={"first_step": dt}``), as :data:`SOLVERS` holds them."""
