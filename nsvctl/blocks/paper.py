"""The paper's blocks as compiled python-control systems.

Each factory returns a :class:`~nsvctl.engine.system.CompiledSystem` whose gains are
parameters (``"<block name>.<gain>"`` in ``params=``).  Its update and output
functions are those of :mod:`nsvctl.blocks.functions`, the same for every order
and model: they call the kernel of :mod:`nsvctl.blocks.kernels` that carries the
equation, channel by channel on floats, with every intermediate in the block's
work array.  What a factory binds, the user's model functions ``F``, ``G``, it
binds in the block's model stage (:class:`~nsvctl.engine.system.ModelStage`), which
writes F(x), G(x) into the work array before the functions run; so a new model
compiles only its stages.  Blocks know nothing of the NSV: they take ``n``, the
gains and the model functions.

Model functions: ``F(x) -> (n,)`` and ``G(x) -> (n, n)``, or the in-place forms
``F(x, out)``, ``G(x, out)``.  When they are ``numba.njit`` functions the
blocks compile into loops (:mod:`nsvctl.engine.codegen`); plain Python functions run
on the python-control path only.

Signal names: ``inputs=`` and ``outputs=`` follow python-control: the list of
every signal name, a count (python-control's ``inputs=2``: the default names),
or (nsvctl's shorthand) a dict ``{group: spec}`` renaming some of a block's
signal groups (``"x"``, ``"u"``, ...; each factory lists them), where a spec is
a base name (``"z_s"`` → ``z_s[0] .. z_s[n-1]``, for n = 1 too: ``z_s[0]``, the
name loops of these blocks wire) or a list of n names.  A block with one group
also takes its spec directly.  The blocks sized by a matrix,
:func:`~nsvctl.blocks.library.gain` and
:func:`~nsvctl.blocks.library.state_feedback`, follow python-control's rule for a
single signal: ``gain(2.0, inputs="e")`` has the input ``e``.

Every factory also takes python-control's ``params=`` (``{param: value}``,
overriding its defaults by name, checked as a run's ``params`` are: a known
name, finite, a scalar or the default's shape) and, for a block with states,
``states=`` (a count, a base name or the list of names; a block whose outputs
are its states is renamed with ``outputs=``).  The paper's blocks are named after
their equation (``tsm_observer``: ``params={"tsm_observer.K": ...}`` at run time);
the library's general-purpose blocks, which a loop may hold several of, take
python-control's unique default names ``sys[k]``.
"""

from functools import lru_cache
import inspect
from typing import NamedTuple

import numpy as np
from numba import njit

from . import functions
from ..engine import methods
from ..engine.compiled import BLOCK_JIT, matrix_view
from .params import (
    ObserverGains,
    AuxiliaryGains,
    LawGains,
    SaturationLimits,
    CascadeOptions,
    DELTA_READINGS,
)
from ..engine.system import CompiledSystem, ModelStage, is_jitted, with_params
from ..validate import check_integer, check_nonnegative, check_type

__all__ = [
    "affine_plant",
    "saturation",
    "tsm_observer",
    "auxiliary_system",
    "tsm_law",
    "super_twisting_law",
    "first_order_filter",
    "signal_names",
    "state_names",
    "DEFAULT_PHI",
    "model_function",
    "lag_max_step",
]

DEFAULT_PHI = CascadeOptions().phi
"""Boundary layer of sign() in every block, loop and scenario (0 = exact sign)."""


def signal_names(spec, n, what="signal", prefix=None, single=False):
    """The n names of a signal group from a base name, a count or a list.

    Parameters
    ----------
    spec : str, int or list of str
        A base name (``"e"`` → ``e[0] .. e[n-1]``, for n = 1 too: the names code
        written for nsvctl's n-channel blocks wires); with ``single`` and n = 1,
        python-control's rule instead, a string names the one signal (``"e"``); a
        count (python-control's ``inputs=2``: ``<prefix>[0], <prefix>[1]``, which must
        be n); or the list of the n names.
    n : int
    what : str
        The argument, for errors.
    prefix : str, optional
        The base of the names a count gives (python-control's ``u``, ``y``, ``x``).
    single : bool
        Follow python-control's rule for a string naming one signal.

    Returns
    -------
    list of str
        The n names.
    """
    if isinstance(spec, (int, np.integer)) and not isinstance(spec, bool):
        if spec != n or prefix is None:
            raise ValueError(
                f"{what}={spec!r}: this block has {n} {what}"
                if spec != n
                else f"{what}={spec!r}: give the names (a base name or a list)"
            )
        spec = prefix
    elif isinstance(spec, str) and single and n == 1:
        return [spec]
    if isinstance(spec, str):
        return [f"{spec}[{i}]" for i in range(n)]
    names = list(spec)
    if len(names) != n or not all(isinstance(s, str) for s in names):
        raise ValueError(f"{what}={spec!r}: must be a base name, a count or a list of n={n} names")
    return names


def state_names(states, names, block, outputs_are_states):
    """A block's state names: its own ``names`` unless ``states=`` gives others (a count,
    which must be their number: python-control's ``x[i]``; a base name; a list).  A
    block whose outputs are its states (y = x) takes only their count or those names:
    it is renamed with ``outputs=``.

    Parameters
    ----------
    states : int, str, list of str or None
        The ``states=`` argument of the factory.
    names : list of str
        The block's own state names.
    block : str
        The block's name, for the error.
    outputs_are_states : bool
        Whether the block's outputs are its states.

    Returns
    -------
    list of str
    """
    if states is None:
        return list(names)
    if outputs_are_states and isinstance(states, (int, np.integer)) and states == len(names):
        return list(names)
    given = signal_names(states, len(names), "states", prefix="x")
    if outputs_are_states and given != list(names):
        raise ValueError(
            f"block {block!r}: states={states!r}: its states are its outputs "
            f"{list(names)} (y = x): name them with outputs="
        )
    return given


def _signals(kind, given, groups, n):
    """Signal names of a block: ``groups`` is [(group, default base)], ``given`` the user's
    ``inputs=``/``outputs=`` (None, a list of every name, a dict {group: spec}, or for one
    group its spec).  Returns (all names, {group: names})."""
    specs = dict(groups)
    if isinstance(given, (int, np.integer)) and not isinstance(given, bool):
        if given != n * len(groups):  # python-control's count
            raise ValueError(
                f"{kind}={given!r}: this block has {n * len(groups)} {kind} ({', '.join(specs)})"
            )
        given = None
    if isinstance(given, dict):
        unknown = [g for g in given if g not in specs]
        if unknown:
            raise ValueError(
                f"{kind}={given!r}: unknown group(s) {unknown}; this block's "
                f"{kind} are {list(specs)}"
            )
        specs.update(given)
    elif isinstance(given, str) or (
        given is not None and len(groups) == 1 and len(list(given)) == n
    ):
        if len(groups) != 1:
            raise ValueError(
                f"{kind}={given!r}: this block has the {kind} groups "
                f"{list(specs)}; give a dict {{group: name}} or every name"
            )
        specs[groups[0][0]] = given
    elif given is not None:
        names = list(given)
        if len(names) != n * len(groups) or not all(isinstance(s, str) for s in names):
            raise ValueError(
                f"{kind}={given!r}: must name all {n * len(groups)} signals "
                f"({', '.join(specs)}) or be a dict {{group: name}}"
            )
        specs = {g: names[i * n : (i + 1) * n] for i, (g, _) in enumerate(groups)}
    named = {g: signal_names(specs[g], n, f"{kind}[{g!r}]") for g, _ in groups}
    return [s for g, _ in groups for s in named[g]], named


def _check_n(n):
    return check_integer("n", n, 1)


def _check_type(name, value, cls):
    check_type(name, value, cls, f"an instance of {cls.__name__}")


def _positional_count(f):
    try:
        return len(
            [
                p
                for p in inspect.signature(f).parameters.values()
                if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD) and p.default is p.empty
            ]
        )
    except (TypeError, ValueError):
        return 1


class _Model:
    """A model function in the in-place form f(x, out): ``py`` for the python-control
    path, ``jit`` (or None) for the compiler."""

    def __init__(self, name, f, shape):
        self.name, self.shape = name, shape
        if not callable(f):
            raise ValueError(f"{name}={f!r}: must be a callable of the state x")
        plain = f.py_func if is_jitted(f) else f
        in_place = _positional_count(plain) >= 2
        self.reason = None if is_jitted(f) else f"{name} {f!r} is not a numba.njit function"
        # the check before a run calls the Python function (compiling nothing) and skips
        # nsvctl's own models, which its tests check
        self.own = (getattr(plain, "__module__", None) or "").startswith("nsvctl.")
        if in_place:
            self.py, self.jit, self.probe = f, (f if is_jitted(f) else None), plain
            return

        def returning(g):
            def checked(x, out):
                value = np.asarray(g(x), dtype=float)
                if value.shape != shape:
                    raise ValueError(f"{name}(x) returned shape {value.shape}: must be {shape}")
                out[...] = value

            return checked

        self.py, self.probe = returning(f), returning(plain)
        self.jit = (
            _wrap_vector(f)
            if is_jitted(f) and len(shape) == 1
            else _wrap_matrix(f)
            if is_jitted(f)
            else None
        )


def _wrap_vector(f):
    @njit(**BLOCK_JIT)
    def in_place(x, out):  # element by element: no slice-assignment machinery to
        value = f(x)  # compile; a wrong shape raises (the Python path names it)
        if value.shape != out.shape:
            raise ValueError("F(x) returned an array of the wrong shape")
        for i in range(out.shape[0]):
            out[i] = value[i]

    return in_place


def _wrap_matrix(f):
    @njit(**BLOCK_JIT)
    def in_place(x, out):
        value = f(x)
        if value.shape != out.shape:
            raise ValueError("G(x) returned an array of the wrong shape")
        for i in range(out.shape[0]):
            for j in range(out.shape[1]):
                out[i, j] = value[i, j]

    return in_place


def model_function(name, f, shape):
    """``f`` (``F`` or ``G``) checked, in the in-place form of the blocks (see the module
    docstring); its attribute ``jit`` is None if it cannot be compiled.

    Parameters
    ----------
    name : str
        ``"F"`` or ``"G"``.
    f : callable
        ``f(x, out)``, a numba function or a Python one.
    shape : tuple of int
        The shape of ``out``.

    Returns
    -------
    object
        The checked model function, with the attribute ``jit``.
    """
    return _Model(name, f, shape)


def _plain(f):
    return f


def _block(make, models, **system):
    """A CompiledSystem from ``make(*model functions, jit) -> (update, output)``.

    ``make`` returns Python functions and decorates any helper they call with
    ``jit``: the python-control path runs them as Python (``jit`` the identity,
    the kernels they call are compiled), the compiler gets them compiled
    (``jit = numba.njit``) when every model function is a numba function.
    """
    _user_arguments(system)
    reasons = [m.reason for m in models if m.jit is None]
    python = make(*[m.py for m in models], jit=_plain)
    if reasons:
        compiled = python
    else:
        jit = njit(**BLOCK_JIT)
        compiled = tuple(
            None if f is None else jit(f) for f in make(*[m.jit for m in models], jit=jit)
        )
    return CompiledSystem(
        *compiled, python=python, why_not_compiled=reasons[0] if reasons else None, **system
    )


def _generic(update, output, **system):
    """A CompiledSystem of functions of :mod:`nsvctl.blocks.functions` (their Python
    source on the python-control path)."""
    _user_arguments(system, output is None)
    python = tuple(None if f is None else f.py_func for f in (update, output))
    return CompiledSystem(update, output, python=python, **system)


def _user_arguments(system, outputs_are_states=False):
    """Apply a factory's python-control arguments to the ``system`` keywords of its
    block: ``params=`` (``user_params``, overriding defaults by name) and ``states=``
    (``user_states``)."""
    name = system.get("name")
    system["params"] = with_params(
        name, system.get("params") or {}, system.pop("user_params", None)
    )
    states = system.pop("user_states", None)
    if states is not None:
        system["states"] = state_names(states, system.get("states", ()), name, outputs_are_states)


def _stage_check(models, solves):
    """``check(a, values)`` of a model stage: each model function's value at ``a`` has its
    shape, and with ``values`` is finite and, with ``solves``, G(a) is not singular (the
    block solves with it)."""

    def check(a, values=True):
        for model in models:
            if model.own:
                continue
            value = np.full(model.shape, np.nan)
            model.probe(np.array(a, dtype=float), value)
            if not values:
                continue
            if not np.all(np.isfinite(value)):
                raise ValueError(
                    f"{model.name}(x) at x={np.asarray(a).tolist()}: "
                    f"{value.tolist()} must be finite"
                )
            if solves and model.name == "G" and np.linalg.cond(value) * np.finfo(float).eps >= 1.0:
                raise ValueError(
                    f"G(x) at x={np.asarray(a).tolist()}: {value.tolist()} is "
                    "singular; the law solves with G(x) (21), it must be "
                    "invertible"
                )

    return check


class _ModelKey(NamedTuple):
    """What a model stage reads of a :class:`_Model` (hashable: the functions by identity)."""

    name: str
    shape: tuple
    py: object
    jit: object
    probe: object
    own: bool
    reason: object


def _model_stage(n, reads, F, G, solves=False):
    """The :class:`~nsvctl.engine.system.ModelStage` writing F(a) (n floats; unless ``F`` is
    None) then G(a) (n × n) at the front of the work array; ``solves``: the block solves
    with G(a) (checked invertible before the run).  Made once for the same functions
    (each stage is a numba dispatcher to build; every case of a batch has the same)."""

    def key(m):
        return (
            None if m is None else _ModelKey(m.name, m.shape, m.py, m.jit, m.probe, m.own, m.reason)
        )

    return _stage_of(n, reads, key(F), key(G), solves)


@lru_cache(maxsize=256)
def _stage_of(n, reads, F, G, solves):
    """:func:`_model_stage` of the :class:`_ModelKey` ``F`` and ``G``."""

    def make(F, G):
        if F is None:

            def stage(a, work):
                G(a, matrix_view(work, n, n))
        else:

            def stage(a, work):
                F(a, work[0:n])
                G(a, matrix_view(work[n:], n, n))

        return stage

    models = [m for m in (F, G) if m is not None]
    reasons = [m.reason for m in models if m.jit is None]
    python = make(F and F.py, G.py)
    compiled = None if reasons else njit(**BLOCK_JIT)(make(F and F.jit, G.jit))
    parts = ((G.jit, 0, n * n),) if F is None else ((F.jit, 0, n), (G.jit, n, n * n))
    return ModelStage(
        compiled,
        python,
        n,
        reads,
        n * n + (0 if F is None else n),
        reasons[0] if reasons else None,
        () if reasons else parts,
        check=None if all(m.own for m in models) else _stage_check(models, solves),
    )


def affine_plant(n, F, G, *, inputs=None, outputs=None, states=None, params=None, name="plant"):
    """The uncertain MIMO system (6), ẋ = F(x) + G(x) u + d, y = x.

    Parameters
    ----------
    n : int
        Order (states = inputs = n).
    F, G : callable
        The *true* drift ``F(x) -> (n,)`` and gain ``G(x) -> (n, n)`` (or the
        in-place forms).  A model error ΔF is simulated by giving here a drift
        that differs from the one the controller blocks get.
    inputs : dict or list, optional
        Groups ``u`` (control input) and ``d`` (additive disturbance).
    outputs : dict, list or str, optional
        Group ``x`` (the state, also the state names).
    name : str
        System name.

    Returns
    -------
    CompiledSystem
        States and outputs ``x``; inputs ``u`` then ``d``.
    """
    n = _check_n(n)
    models = [model_function("F", F, (n,)), model_function("G", G, (n, n))]
    input_names, _ = _signals("inputs", inputs, [("u", "u"), ("d", "d")], n)
    output_names, _ = _signals("outputs", outputs, [("x", "x")], n)

    return _generic(
        functions.plant_update,
        None,
        inputs=input_names,
        outputs=output_names,
        states=output_names,
        name=name,
        user_params=params,
        user_states=states,
        feedthrough=False,
        work=2 * n + n * n,
        model=_model_stage(n, "state", *models),
    )


def saturation(n, limits, *, inputs="v", outputs="u", params=None, name="saturation"):
    """Nonsymmetric saturation (3)/(7) as a static block.

    Parameters
    ----------
    n : int
        Number of channels.
    limits : SaturationLimits
        Per-channel upper (> 0) and lower (< 0) levels: the parameters
        ``upper``, ``lower``.
    inputs, outputs : str or list of str
        Signal names of v (input) and sat(v) (output).
    name : str
        System name.

    Returns
    -------
    CompiledSystem

    Examples
    --------
    >>> import nsvctl
    >>> sat = nsvctl.saturation(2, nsvctl.SaturationLimits(1.0, -2.0))
    >>> sat.output(0, [], [5.0, -5.0])
    array([ 1., -2.])
    """
    n = _check_n(n)
    _check_type("limits", limits, SaturationLimits)
    upper, lower = limits.arrays(n)

    input_names, _ = _signals("inputs", inputs, [("v", "v")], n)
    output_names, _ = _signals("outputs", outputs, [("u", "u")], n)
    return _generic(
        None,
        functions.saturation_output,
        inputs=input_names,
        outputs=output_names,
        params={"upper": upper, "lower": lower},
        name=name,
        user_params=params,
    )


def _gain_params(gains, names, n):
    return {name: gains.vector(name, n) for name in names}


def tsm_observer(
    n,
    F,
    G,
    gains,
    *,
    phi=DEFAULT_PHI,
    inputs=None,
    outputs=None,
    states=None,
    params=None,
    name="tsm_observer",
):
    """Terminal-sliding-mode disturbance observer (9)-(11) for n channels.

    States z (10); σ = z - x (9); output D̂ (11) and z.

    Parameters
    ----------
    n : int
        Order of the system ẋ = F(x) + G(x) u + D.
    F, G : callable
        The known model ``F(x) -> (n,)`` and ``G(x) -> (n, n)``.
    gains : ObserverGains
        K, Λ, Γ and the exponent p0/q0: the parameters ``K``, ``Lambda``,
        ``Gamma`` (n each), ``p``, ``q``.
    phi : float
        Boundary layer of sign() (0 = exact sign): the parameter ``phi``.
    inputs : dict or list, optional
        Groups ``x`` (the measured state) and ``u`` (the applied input).
    outputs : dict or list, optional
        Groups ``Dhat`` (the estimate) and ``z`` (the state, also its name).
    name : str
        System name.

    Returns
    -------
    CompiledSystem
        State z; outputs ``Dhat`` then ``z``.

    Notes
    -----
    D - D̂ = -σ̇ (15): once σ is held at zero, D̂ equals D in the equivalent-control
    sense (its average); with exact sign() the raw D̂ keeps switching by about
    ±(λ_i + |F_i|) each step, hence the low-pass filter of Remark 2.
    Start the observer at z(0) = x(0) (σ(0) = 0) unless you study its transient.

    σ reaches zero in finite time only with ``phi = 0`` (and then, sampled, to
    O(dt)); with ``phi > 0`` σ and D̂ - D settle in a band set by φ, the same at
    any step (``docs/reading.md``, item 8).  On the §5 case with the `paper`
    gains and ``phi = 0`` the raw D̂ of the slow loop misses D by 1300-2400 times
    the disturbance's peak after 5 s: only its average (the filtered D̂) means D.
    """
    n = _check_n(n)
    _check_type("gains", gains, ObserverGains)
    check_nonnegative("phi", phi)
    models = [model_function("F", F, (n,)), model_function("G", G, (n, n))]
    input_names, _ = _signals("inputs", inputs, [("x", "x"), ("u", "u")], n)
    output_names, groups = _signals("outputs", outputs, [("Dhat", "Dhat"), ("z", "z")], n)
    defaults = {
        **_gain_params(gains, ("K", "Lambda", "Gamma"), n),
        "p": gains.p,
        "q": gains.q,
        "phi": phi,
    }
    return _generic(
        functions.observer_update,
        functions.observer_output,
        inputs=input_names,
        outputs=output_names,
        states=groups["z"],
        params=defaults,
        name=name,
        user_params=params,
        user_states=states,
        feedthrough=input_names[:n],
        work=3 * n + n * n,
        update_after_output=True,
        model=_model_stage(n, "inputs", *models),
    )


def auxiliary_system(
    n,
    G,
    gains,
    *,
    phi=DEFAULT_PHI,
    delta="saturation",
    limits=None,
    delta_parameter=False,
    inputs=None,
    outputs=None,
    states=None,
    params=None,
    name="auxiliary_system",
):
    """Auxiliary system (16) that absorbs the saturation deficit Δu.

    ξ̇ = -h + G(x) Δu with the damping term h = M ξ + W ξ^(p1/q1) + θ g sign(ξ),
    g = diag(‖g_i(x)‖).  The TSM law (21) adds the same h: the block outputs it
    (group ``damping``) so that :func:`tsm_law` takes it instead of computing it
    again.

    The proof of (18) makes ξ converge in finite time when θ ‖g_i‖ >= |g_i Δu|,
    i.e. θ of at least the deficit |Δu| in the units of u; with the `tuned`
    θ = 0.5 (rad/s) and 50 (N·m) against deficits of up to 10 rad/s and 300 MN·m
    on the §5 case, ξ follows the deficit while a loop saturates and converges
    only once the saturation ends (in finite time with ``phi = 0``; to a band set by
    φ otherwise; ``docs/reading.md``, item 8).

    Parameters
    ----------
    n : int
        Number of channels.
    G : callable
        ``G(x) -> (n, n)`` (or ``G(x, out)``).
    gains : AuxiliaryGains
        M, W, θ and the exponent p1/q1: the parameters ``M``, ``W``, ``theta``
        (n each), ``p``, ``q``.
    phi : float
        Boundary layer of sign(ξ) (0 = exact sign): the parameter ``phi``.
    delta : {"saturation", "measured"}
        Reading of Δu.  ``"saturation"``: Δu = sat(v) - v, computed inside
        from ``limits`` (the parameters ``upper``, ``lower``); input groups
        ``x``, ``v``.  ``"measured"``: Δu = u - v with the measured u (the
        literal (31), Δω = ω - v_ω); input groups ``x``, ``v``, ``u``.
    limits : SaturationLimits
        Required with ``delta="saturation"`` and with ``delta_parameter``.
    delta_parameter : bool
        Make the reading a parameter, ``measured`` (1: ``"measured"``, 0:
        ``"saturation"``; default from ``delta``), so that one compiled loop
        serves both readings: the block then has the input groups ``x``,
        ``v``, ``u`` and needs ``limits``.
    inputs : dict or list, optional
        Groups ``x``, ``v`` (and ``u``).
    outputs : dict or list, optional
        Groups ``xi`` (the state, also its name) and ``damping`` (h).
    name : str
        System name.

    Returns
    -------
    CompiledSystem
        State ξ; outputs ``xi`` then ``damping``.
    """
    n = _check_n(n)
    _check_type("gains", gains, AuxiliaryGains)
    check_nonnegative("phi", phi)
    models = [model_function("G", G, (n, n))]
    if delta not in DELTA_READINGS:
        raise ValueError(f"delta={delta!r}: must be one of {DELTA_READINGS}")
    reads_u = delta == "measured" or bool(delta_parameter)
    groups = [("x", "x"), ("v", "v")] + ([("u", "u")] if reads_u else [])
    input_names, _ = _signals("inputs", inputs, groups, n)
    output_names, named = _signals("outputs", outputs, [("xi", "xi"), ("damping", "damping")], n)
    defaults = {
        **_gain_params(gains, ("M", "W", "theta"), n),
        "p": gains.p,
        "q": gains.q,
        "phi": phi,
    }
    if delta == "saturation" or delta_parameter:
        if not isinstance(limits, SaturationLimits):
            raise ValueError(
                f"limits={limits!r}: delta='saturation' and delta_parameter need "
                "the SaturationLimits"
            )
        defaults["upper"], defaults["lower"] = limits.arrays(n)
    if delta_parameter:
        defaults["measured"] = float(delta == "measured")
    return _generic(
        functions.auxiliary_update,
        functions.auxiliary_output,
        inputs=input_names,
        outputs=output_names,
        states=named["xi"],
        params=defaults,
        name=name,
        user_params=params,
        user_states=states,
        feedthrough=input_names[:n],
        work=4 * n + n * n,
        update_after_output=True,
        model=_model_stage(n, "inputs", None, *models),
    )


def tsm_law(n, F, G, law_gains, *, inputs=None, outputs=None, params=None, name="tsm_law"):
    """TSM tracking law (21) with sliding variable (19), as a static block.

    v = -G⁻¹(x) (F(x) - ẏ_d + D̂ + h + B s + L s^(p2/q2)), s = z - y_d - ξ, with
    the auxiliary system's damping term h (the ``damping`` output of
    :func:`auxiliary_system`).

    Parameters
    ----------
    n : int
        Number of channels.
    F, G : callable
        The known model ``F(x) -> (n,)``, ``G(x) -> (n, n)`` (G invertible), or
        their in-place forms.
    law_gains : LawGains
        B, L and p2/q2: the parameters ``B``, ``L`` (n each), ``p``, ``q``.
    inputs : dict or list, optional
        Groups ``x``, ``z``, ``Dhat``, ``xi``, ``damping``, ``yd``, ``dyd``:
        state, observer state, disturbance estimate, auxiliary state and its
        damping term, reference and its rate.
    outputs : dict or list, optional
        Groups ``v`` (the command, before saturation) and ``s`` (19).
    name : str
        System name.

    Returns
    -------
    CompiledSystem
        Static; outputs ``v`` then ``s``.
    """
    n = _check_n(n)
    _check_type("law_gains", law_gains, LawGains)
    models, input_names, output_names = _law_signals(n, F, G, inputs, outputs)
    defaults = {**_gain_params(law_gains, ("B", "L"), n), "p": law_gains.p, "q": law_gains.q}

    return _generic(
        None,
        functions.law_output,
        inputs=input_names,
        outputs=output_names,
        params=defaults,
        name=name,
        user_params=params,
        feedthrough=True,
        work=2 * n + 2 * n * n,
        model=_model_stage(n, "inputs", *models, solves=True),
    )


def _law_signals(n, F, G, inputs, outputs):
    """The model functions and signal names every law block has (:func:`tsm_law`)."""
    models = [model_function("F", F, (n,)), model_function("G", G, (n, n))]
    input_names, _ = _signals(
        "inputs",
        inputs,
        [
            ("x", "x"),
            ("z", "z"),
            ("Dhat", "Dhat"),
            ("xi", "xi"),
            ("damping", "damping"),
            ("yd", "yd"),
            ("dyd", "dyd"),
        ],
        n,
    )
    output_names, _ = _signals("outputs", outputs, [("v", "v"), ("s", "s")], n)
    return models, input_names, output_names


def super_twisting_law(
    n,
    F,
    G,
    law_gains,
    *,
    phi=DEFAULT_PHI,
    inputs=None,
    outputs=None,
    states="w",
    params=None,
    name="super_twisting_law",
):
    """The super-twisting variant of the TSM law (21): continuous in s.

    v = -G⁻¹(x) (F(x) - ẏ_d + D̂ + h + B s + k₁ |s|^(1/2) sign(s) - w), ẇ = -k₂ sign(s),
    with s = z - y_d - ξ (19): the equivalent part of (21) and Levant's super-twisting
    algorithm in place of L s^(p2/q2), so that the closed sliding dynamics are
    ṡ = -B s - k₁ |s|^(1/2) sign(s) + w + ρ, ẇ = -k₂ sign(s) (ρ: what D̂ leaves of the
    disturbance; :func:`nsvctl.blocks.kernels.super_twisting_law_sum`).  The switching is in ẇ:
    v is continuous in s (its jumps per step vanish with the step), where (21)'s terminal
    term has an unbounded slope at s = 0.

    Parameters
    ----------
    n : int
        Number of channels.
    F, G : callable
        As in :func:`tsm_law`.
    law_gains : LawGains
        B, k₁, k₂: the parameters ``B``, ``k1``, ``k2`` (n each); L and p2/q2 unused.
    phi : float
        Boundary layer of sign(s) (0 = exact sign): the parameter ``phi``.
    inputs, outputs : dict or list, optional
        As in :func:`tsm_law`.
    states : str or list of str
        Names of the integral state w (n).
    name : str
        System name.

    Returns
    -------
    CompiledSystem
        State w; outputs ``v`` then ``s``.  Start w at 0 unless you study its transient.

    Notes
    -----
    Without B and with ``phi = 0``, a perturbation ρ of the sliding dynamics with
    |ρ̇| <= C is rejected (s → 0 in finite time, w → -ρ) for k₂ > C and
    k₁² >= 4 C (k₂ + C) / (k₂ - C) (Levant 1993, a sufficient condition), and also for
    the setting k₁ = 1.5 √C, k₂ = 1.1 C (Levant 2003), which violates it (k₁² = 2.25 C
    against 84 C) and is proved by Seeber and Horn ("Stability proof for a
    well-established super-twisting parameter setting", Automatica 84, 2017).  The
    default gains are that setting for C = 0.01; in the cascade ρ = D̂_raw - D̂ and
    max |ρ̇| is 0.03 (slow loop) to 0.2 (fast loop) after the first 5 s of the §5 case
    and up to 1 (slow) and 113 (fast) before
    (:class:`~nsvctl.blocks.params.LawGains`), so no finite-time guarantee covers the
    default gains there: B s and the boundary layer set the accuracy.  Sampled with a
    step dt and ρ = 0, max |s| is O(dt²); with a ρ that switches every step (a filtered
    D̂ of an observer with exact sign) it is O(dt) (``tests/test_super_twisting.py``).
    """
    n = _check_n(n)
    _check_type("law_gains", law_gains, LawGains)
    check_nonnegative("phi", phi)
    models, input_names, output_names = _law_signals(n, F, G, inputs, outputs)
    defaults = {**_gain_params(law_gains, ("B", "k1", "k2"), n), "phi": phi}
    return _generic(
        functions.super_twisting_update,
        functions.super_twisting_output,
        inputs=input_names,
        outputs=output_names,
        states=signal_names(states, n, "states", prefix="x"),
        params=defaults,
        name=name,
        user_params=params,
        feedthrough=True,
        work=2 * n + 2 * n * n,
        model=_model_stage(n, "inputs", *models, solves=True),
    )


def first_order_filter(
    n,
    tau,
    *,
    rate=False,
    inputs="u",
    outputs=None,
    states=None,
    params=None,
    name="first_order_filter",
):
    """First-order lag ẏ = (u - y)/τ per channel (Remark 2's D̂ filter, the ω_d command filter).

    Parameters
    ----------
    n : int
        Number of channels.
    tau : float
        Time constant (s), >= 0: the parameter ``tau``.  ``tau = 0`` gives a
        static pass-through (y = u), the "filter off" setting; it then has no
        rate output and no parameter.
    rate : bool
        Output ẏ too (the command filter's ω̇_d): output group ``dy``.
    inputs : str or list of str
        Names of u.
    outputs : dict, list or str, optional
        Groups ``y`` (also the state names; default ``"y"``) and ``dy``
        (default ``"dy"``, with ``rate=True``).
    name : str
        System name.

    Returns
    -------
    CompiledSystem
        States and outputs ``y`` (and outputs ``dy``); static for ``tau = 0``.
    """
    n = _check_n(n)
    check_nonnegative("tau", tau)
    input_names, _ = _signals("inputs", inputs, [("u", "u")], n)
    groups = [("y", "y")] + ([("dy", "dy")] if rate else [])
    output_names, named = _signals("outputs", outputs, groups, n)
    if float(tau) == 0.0:
        if rate:
            raise ValueError("tau=0 with rate=True: a pass-through has no rate output")

        return _generic(
            None,
            functions.passthrough_output,
            inputs=input_names,
            outputs=output_names,
            name=name,
            user_params=params,
        )

    return _generic(
        functions.lag_update,
        functions.lag_output if rate else None,
        inputs=input_names,
        outputs=output_names,
        states=named["y"],
        params={"tau": tau},
        name=name,
        user_params=params,
        user_states=states,
        feedthrough=rate,
        max_step=lambda method, p: lag_max_step(method, p["tau"]),
    )


def lag_max_step(method, tau):
    """The largest stable fixed step of ``method`` for first-order lags with time
    constants ``tau`` (s): ``reach · min(tau)``, the reach of the method's stability
    region on the negative real axis (:attr:`nsvctl.engine.methods.Method.real_axis_reach`:
    2 for Euler and Heun, 2.785 for RK4).

    Parameters
    ----------
    method : str
        A fixed-step method (``"euler"``, ``"heun"``, ``"rk4"``).
    tau : float or array_like
        The time constants (s).

    Returns
    -------
    float
        The step (s).
    """
    return methods.method(method).real_axis_reach * float(np.min(tau))
