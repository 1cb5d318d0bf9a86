"""Compiled blocks: python-control systems that also carry their numba form.

A :class:`CompiledSystem` is a `control.NonlinearIOSystem` whose update and
output functions are ``numba.njit`` functions writing into their last argument::

    updfcn(t, x, u, p, dx)          outfcn(t, x, u, p, y)

(``updfcn(t, x, u, p, work, dx)`` and ``outfcn(t, x, u, p, work, y)`` for a
block that asks for ``work`` floats of scratch).  ``p`` is the block's
parameter vector: the values of its ``params`` dict, flattened in the dict's
order.  python-control calls the same functions from Python; the compiler of
:mod:`nsvctl.engine.codegen` calls them from one fused, compiled right-hand side.

Parameters follow one rule (:func:`nsvctl.engine.simulate.system_params`, the
same under :func:`nsvctl.simulate` and `control.input_output_response`):
``"<block name>.<param>"`` sets that parameter of that one block, and a plain
``"<param>"`` is python-control's flat key, which sets the parameter of every
block that has one by that name.  python-control hands every block of an
interconnection one merged dict; a block takes from it its own keys, dotted
before plain, and leaves the rest to the other blocks.  The defaults it
publishes as :attr:`CompiledSystem.params` (which python-control merges into that
dict) are recognised as defaults, so a plain key still reaches the block.
"""

import numpy as np
import control
import numba

from . import blockcheck
from .compiled import param_record

__all__ = ["CompiledSystem", "ModelStage", "compiled_system", "is_jitted", "with_params"]


#: The rule of block and signal names: they reach generated code (as comments) and messages.
NAME_RULE = (
    "must be a non-empty string of printable characters (no line breaks, tabs or "
    "other control characters)"
)


def _printable_name(value):
    return isinstance(value, str) and bool(value) and value.isprintable()


def is_jitted(f):
    """True if ``f`` is a numba dispatcher (made with ``numba.njit``).

    Parameters
    ----------
    f : object

    Returns
    -------
    bool
    """
    return numba.extending.is_jitted(f)


def _holds_boolean(value):
    if isinstance(value, (bool, np.bool_)):
        return True
    if isinstance(value, np.ndarray):
        return (
            value.dtype == np.bool_
            or value.dtype == object
            and any(_holds_boolean(v) for v in value.flat)
        )
    return isinstance(value, (list, tuple)) and any(_holds_boolean(v) for v in value)


def real_array(name, value):
    """``value`` as a float array; ValueError naming ``name`` if it is not real numbers
    (strings, booleans, complex numbers, ragged lists, None)."""
    if _holds_boolean(value):
        raise ValueError(
            f"{name}={value!r}: must be real numbers, not booleans (a boolean is never a number)"
        )
    if np.iscomplexobj(value):
        raise ValueError(f"{name}={value!r}: must be real numbers, not complex")
    try:
        return np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name}={value!r}: must be a real number or an array of real numbers"
        ) from None


def _param_value(block, key, value):
    array = real_array(f"params[{block}.{key!r}]", value)
    if not np.all(np.isfinite(array)):
        raise ValueError(f"params[{block}.{key!r}]={value!r}: must be finite")
    return array


def _param_array(block, key, local, value, shape):
    """A value given for the parameter ``local`` (of shape ``shape``) as ``key``: finite,
    a scalar (setting every entry) or of that shape."""
    array = _param_value(block, local, value)
    if array.ndim == 0:  # a scalar sets every entry
        array = np.full(shape, float(array))
    if array.shape != tuple(shape):
        raise ValueError(
            f"params[{key!r}]={value!r}: must be a scalar or have shape "
            f"{tuple(shape)}, got {array.shape}"
        )
    return array


def with_params(name, defaults, params):
    """A factory's ``defaults`` updated by the user's ``params=`` at construction: by
    parameter name, under the rules of a run's (a known name, finite, a scalar or the
    default's shape).

    Parameters
    ----------
    name : str
        The block's name, for the error.
    defaults : dict
        The factory's parameters.
    params : dict or None
        The user's ``params=``.

    Returns
    -------
    dict

    Raises
    ------
    ValueError
        An unknown name (naming the block's parameters) or a bad value.
    """
    if params is None:
        return defaults
    if not isinstance(params, dict):
        raise ValueError(f"block {name!r}: params={params!r}: must be a dict {{param: value}}")
    unknown = [k for k in params if k not in defaults]
    if unknown:
        raise ValueError(
            f"block {name!r}: params: unknown key(s) {unknown}; its parameters are {list(defaults)}"
        )
    return {
        **defaults,
        **{k: _param_array(name, k, k, v, np.shape(defaults[k])) for k, v in params.items()},
    }


def _default_value(block, key, value):
    """A default of a block: checked and read-only (it is also the object
    :attr:`CompiledSystem.params` publishes, by which a default is told from a value
    given for a run)."""
    array = _param_value(block, key, value)
    array.setflags(write=False)
    return array


class ModelStage:
    """The model values a block's functions read, computed just before them.

    ``stage(a, work)`` writes them at the front of the block's ``work`` array from
    ``a``: the block's state (``reads="state"``) or its first ``size`` inputs
    (``reads="inputs"``, which its output function must read).  The compiler
    calls the stage once per evaluation, before the block's first function; the
    python-control path before each.  A block's functions can so be the same
    for every model (:mod:`nsvctl.blocks.functions`) and only the stage, which
    binds the user's functions, compiles for a new model.

    Parameters
    ----------
    compiled : numba dispatcher or None
        ``stage(a, work)`` compiled; None when a model function is plain Python.
    python : callable
        The same in Python (the python-control path).
    size : int
        Length of ``a``.
    reads : {"state", "inputs"}
    writes : int
        Floats it writes (the front of ``work``).
    why_not_compiled : str, optional
        Why ``compiled`` is None.
    parts : sequence of tuples, optional
        The model functions the stage evaluates, each as ``(function, offset,
        count)``, the offset and the number of floats it writes (e.g. F at 0, n
        floats; G at n, n²), reading all of ``a``, or ``(function, offset, count,
        start, size)``, reading ``a[start:start + size]``.  A compiled loop
        evaluates a part once per evaluation: a later stage whose part is the
        same function (by :func:`nsvctl.engine.codegen.fingerprint`) of the same
        signals copies the values instead (:func:`nsvctl.engine.codegen.model_plan`).
        Empty (the default): the stage always runs.
    check : callable, optional
        ``check(a, values=True)``: raises ValueError, naming the model function, when
        its values at ``a`` cannot be used (a wrong shape; with ``values``, not finite
        or a matrix the block inverts singular); called in Python before a block's
        first run (:mod:`nsvctl.engine.blockcheck`).
    """

    def __init__(
        self, compiled, python, size, reads, writes, why_not_compiled=None, parts=(), check=None
    ):
        if reads not in ("state", "inputs"):
            raise ValueError(f"reads={reads!r}: must be 'state' or 'inputs'")
        self.compiled, self.python, self.size, self.reads = compiled, python, int(size), reads
        self.writes = int(writes)
        self.why_not_compiled = why_not_compiled
        self.check = check
        self.parts = tuple(
            (part[0],)
            + tuple(int(v) for v in part[1:3])
            + (tuple(int(v) for v in part[3:5]) or (0, self.size))
            for part in parts
        )
        for f, offset, count, start, size in self.parts:
            if offset < 0 or count < 1 or offset + count > self.writes:
                raise ValueError(
                    f"parts: {f!r} at {offset} writing {count} floats: must "
                    f"lie within the {self.writes} floats the stage writes"
                )
            if start < 0 or size < 1 or start + size > self.size:
                raise ValueError(
                    f"parts: {f!r} reading {size} values from {start}: must "
                    f"lie within the {self.size} values the stage reads"
                )

    def argument(self, x, u):
        """What the stage reads of the state ``x`` and the inputs ``u``."""
        return x if self.reads == "state" else u[: self.size]


class CompiledSystem(control.NonlinearIOSystem):
    """A `NonlinearIOSystem` with a compiled form (see the module docstring).

    Parameters
    ----------
    updfcn, outfcn : numba dispatcher or callable or None
        ``updfcn(t, x, u, p, [work,] dx)`` and ``outfcn(t, x, u, p, [work,] y)``,
        writing into their last argument.  ``updfcn=None``: a static block;
        ``outfcn=None``: the output is the state.  Plain Python functions run
        on the python-control path only (``compiled`` is then False and
        ``why_not_compiled`` says why).
    inputs, outputs, states : list of str
        Signal names.
    params : dict
        ``{name: default value}`` (float or array); the order fixes the layout
        of ``p``.
    name : str
        System name (also the prefix of its parameter keys).
    feedthrough : bool or list of str
        Whether the output reads the input: True (all of it), False (none: the
        output is a function of the state), or the names of the inputs it
        reads.  The compiler orders the output evaluations by it.
    work : int
        Floats of scratch the functions need (0: none, and no ``work``
        argument).
    why_not_compiled : str, optional
        Set by nsvctl's factories when a user function is plain Python.
    update_after_output : bool
        The update reads what the output function left in ``work`` at the same
        (t, x, u) (a term both need, computed once).  The compiler always
        evaluates every output before any update; on the python-control path
        the update then calls the output first.
    max_step : callable, optional
        ``max_step(method, params) -> float``: the largest fixed step (s) with
        which ``method`` (a name of :data:`nsvctl.engine.methods.METHODS`)
        integrates the block's own linear dynamics stably, from its parameter
        dict (:func:`nsvctl.engine.methods.max_stable_step` of its eigenvalues);
        the simulator refuses a longer step before it runs.  None: no limit known.
    model : ModelStage, optional
        Model values the functions read at the front of ``work``.
    python : (callable or None, callable or None), optional
        Python functions of the same signatures that the python-control path
        calls instead of ``updfcn``, ``outfcn`` (nsvctl's factories pass the
        Python source of their compiled closures, which then compile only as
        part of a loop).
    named_params : bool
        The functions get ``p`` as one record of :attr:`param_dtype` (read
        ``p["tau"]`` or ``p.tau``, an array parameter as an array) instead of
        the flat vector.
    """

    def __init__(
        self,
        updfcn,
        outfcn,
        *,
        inputs,
        outputs,
        states=(),
        params=None,
        name=None,
        feedthrough=True,
        work=0,
        why_not_compiled=None,
        python=None,
        update_after_output=False,
        max_step=None,
        user_block=False,
        model=None,
        named_params=False,
    ):
        if name is not None and not _printable_name(name):
            raise ValueError(f"name={name!r}: {NAME_RULE}")
        for role, names in (("inputs", inputs), ("outputs", outputs), ("states", states)):
            if (
                isinstance(names, str)
                or names is None
                or not all(isinstance(s, str) and s for s in names)
            ):
                raise ValueError(
                    f"block {name!r}: {role}={names!r}: must be a list of non-empty signal names"
                )
            bad = [s for s in names if not _printable_name(s)]
            if bad:
                raise ValueError(f"block {name!r}: {role} name {bad[0]!r}: {NAME_RULE}")
            repeated = sorted({s for s in names if list(names).count(s) > 1})
            if repeated:
                raise ValueError(
                    f"block {name!r}: {role} {repeated} appear more than once: "
                    "each signal needs its own name"
                )
        states = list(states)
        if updfcn is None and states:
            raise ValueError(f"{name}: states {states} given without an updfcn")
        if updfcn is not None and not states:
            raise ValueError(
                f"block {name!r}: an updfcn with states=[] would never be called: "
                "give the states it integrates, or updfcn=None for a static block"
            )
        if outfcn is None and list(outputs) != states:
            raise ValueError(f"{name}: outfcn=None (y = x) needs outputs equal to the states")
        if not isinstance(work, (int, np.integer)) or work < 0:
            raise ValueError(f"work={work!r}: must be an integer >= 0")
        self.compiled_update, self.compiled_output = updfcn, outfcn
        self.python_update, self.python_output = python or (updfcn, outfcn)
        inputs = list(inputs)
        if isinstance(feedthrough, (bool, np.bool_)):
            reads = inputs if feedthrough or not states else []
        else:
            reads = list(feedthrough)
            unknown = [s for s in reads if s not in inputs]
            if unknown:
                raise ValueError(
                    f"feedthrough={feedthrough!r}: {unknown} are not inputs of {name!r} ({inputs})"
                )
        #: Positions of the inputs the output reads.
        self.feedthrough_inputs = [i for i, s in enumerate(inputs) if s in set(reads)]
        self.feedthrough = bool(self.feedthrough_inputs)
        self.work = int(work)
        self.update_after_output = bool(update_after_output)
        self.max_step = max_step
        self.model = model
        if model is not None:
            reads_state = model.reads == "state"
            if (
                model.size > (len(states) if reads_state else len(inputs))
                or model.writes > self.work
                or not reads_state
                and outfcn is not None
                and not set(range(model.size)) <= set(self.feedthrough_inputs)
            ):
                raise ValueError(
                    f"{name}: its model stage reads {model.size} "
                    f"{model.reads} the block does not have at hand (it needs "
                    "work, and an output function that reads those inputs)"
                )
            if model.compiled is None and why_not_compiled is None:
                why_not_compiled = model.why_not_compiled
        if self.update_after_output and not (self.work and updfcn and outfcn):
            raise ValueError(f"{name}: update_after_output needs work, an updfcn and an outfcn")
        for role, f in (("updfcn", updfcn), ("outfcn", outfcn)):
            if f is not None and not is_jitted(f) and why_not_compiled is None:
                why_not_compiled = f"its {role} {f!r} is not a numba.njit function"
        self.why_not_compiled = why_not_compiled
        #: A block the user wrote (:func:`compiled_system`): checked in Python before its
        #: first run, compiled or on python-control's path (:mod:`nsvctl.engine.blockcheck`);
        #: ``checked`` once it passed.
        self.user_block, self.checked = bool(user_block), False
        self._defaults = {}
        for key, value in (params or {}).items():
            if not isinstance(key, str) or not key.isidentifier():
                raise ValueError(
                    f"block {name!r}: params key {key!r}: must be a Python "
                    "identifier (letters, digits and '_', not starting with a "
                    "digit), the field p.<name> of the block's parameters"
                )
            self._defaults[key] = _default_value(name, key, value)
        if not isinstance(named_params, (bool, np.bool_)):
            raise ValueError(
                f"block {name!r}: named_params={named_params!r}: must be True or False"
            )
        if named_params and not self._defaults:
            raise ValueError(f"block {name!r}: named_params=True needs params (it has none)")
        self.named_params = bool(named_params)
        super().__init__(
            self._python_update if updfcn is not None else None,
            self._python_output if outfcn is not None else None,
            inputs=inputs,
            outputs=list(outputs),
            name=name,
            **({"states": states} if states else {}),
        )
        self._vector = self.param_vector()
        self._p = self.param_argument(self._vector)
        self._scratch = np.zeros(self.work)

    # ----------------------------------------------------------------- parameters
    @property
    def compiled(self):
        """True if the compiler can take this block."""
        return self.why_not_compiled is None

    @property
    def params(self):
        """Default parameters, keyed ``"<block name>.<param>"`` (what python-control merges
        into an interconnection's parameters); the values are the block's read-only
        defaults themselves, by which :meth:`param_vector` tells them from a run's."""
        return {f"{self.name}.{k}": v for k, v in self._defaults.items()}

    @params.setter
    def params(self, value):  # NonlinearIOSystem.__init__ assigns {}: defaults stay
        if value:
            raise ValueError(f"{self.name}: set parameters through the factory or params=")

    @property
    def param_names(self):
        """Names of the parameters, in the order of the vector ``p``."""
        return list(self._defaults)

    def param_layout(self):
        """``{name: (offset, shape)}`` of each parameter in ``p``."""
        layout, offset = {}, 0
        for key, value in self._defaults.items():
            layout[key] = (offset, value.shape)
            offset += value.size
        return layout

    @property
    def param_dtype(self):
        """The structured dtype of the record ``p`` with ``named_params``: one float64 field
        per parameter, of its shape, in the order of the vector ``p``."""
        return np.dtype([(key, np.float64, value.shape) for key, value in self._defaults.items()])

    def param_argument(self, vector):
        """What the block's functions get as ``p`` for the parameter vector ``vector``:
        the vector, or with ``named_params`` a record of :attr:`param_dtype` over it
        (sharing its memory)."""
        if not self.named_params:
            return vector
        return param_record(vector, 0, np.zeros(0, dtype=self.param_dtype))

    def param_vector(self, params=None):
        """The vector ``p`` with the defaults, updated by ``params`` under the rule of
        the module docstring: ``"<name>.<param>"`` first, then a plain ``"<param>"``
        (a scalar sets every entry of an array parameter); keys of other blocks, and
        this block's own defaults as :attr:`params` publishes them, change nothing.

        Raises
        ------
        ValueError
            A key ``"<name>.x"`` with ``x`` not a parameter of this block, a value
            of the wrong shape, or a non-finite value.
        """
        values = dict(self._defaults)
        params = params or {}
        prefix = f"{self.name}."
        for key in params:
            if isinstance(key, str) and key.startswith(prefix) and key[len(prefix) :] not in values:
                raise ValueError(
                    f"params[{key!r}]: block {self.name!r} has no parameter "
                    f"{key[len(prefix) :]!r} (it has {self.param_names})"
                )
        for local, default in self._defaults.items():
            key = prefix + local
            if key in params and params[key] is not default:
                value = params[key]
            elif local in params:
                key, value = local, params[local]
            else:
                continue
            values[local] = _param_array(self.name, key, local, value, default.shape)
        if not values:
            return np.zeros(0)
        return np.concatenate([v.ravel() for v in values.values()])

    def param_values(self, params=None):
        """``{param: value}`` of this block, defaults updated by ``params``."""
        vector, values = self.param_vector(params), {}
        for key, (offset, shape) in self.param_layout().items():
            size = int(np.prod(shape))
            values[key] = (
                vector[offset : offset + size].reshape(shape) if shape else float(vector[offset])
            )
        return values

    def _update_params(self, params):
        super()._update_params(params)
        self._vector = self.param_vector(params)
        self._p = self.param_argument(self._vector)

    # ----------------------------------------------------------------- python path
    def _call(self, f, t, x, u, out):
        x = np.ascontiguousarray(x, dtype=float)
        u = np.ascontiguousarray(u, dtype=float)
        if self.model is not None:
            self.model.python(self.model.argument(x, u), self._scratch)
        if self.work:
            f(float(t), x, u, self._p, self._scratch, out)
        else:
            f(float(t), x, u, self._p, out)
        return out

    def _python_update(self, t, x, u, params):
        blockcheck.check_block(self, t, x, u, self._vector)
        if self.update_after_output:
            self._call(self.python_output, t, x, u, np.empty(self.noutputs))
        return self._call(self.python_update, t, x, u, np.empty(self.nstates))

    def _python_output(self, t, x, u, params):
        blockcheck.check_block(self, t, x, u, self._vector)
        return self._call(self.python_output, t, x, u, np.empty(self.noutputs))


def compiled_system(
    updfcn,
    outfcn,
    *,
    inputs,
    outputs,
    states=(),
    params=None,
    name=None,
    feedthrough=True,
    work=0,
    named_params=False,
):
    """A python-control system the nsvctl compiler can fuse into a loop.

    Parameters
    ----------
    updfcn : numba dispatcher or None
        ``updfcn(t, x, u, p, dx)``: writes the state derivative into ``dx``.
        ``None`` for a static block.
    outfcn : numba dispatcher or None
        ``outfcn(t, x, u, p, y)``: writes the outputs into ``y``.  ``None``:
        the output is the state (``outputs`` must then equal ``states``).
    inputs, outputs, states : list of str
        Signal names (``states=()`` for a static block).
    params : dict, optional
        ``{name: default}``, floats or arrays; ``p`` holds them flattened in
        this order.  At run time ``"<name>.<param>"`` sets one in ``params=`` of
        :func:`nsvctl.simulate` or `control.input_output_response`, and a plain
        ``"<param>"`` that of every block with one by that name.
    name : str
        System name (unique in a loop).
    feedthrough : bool or list of str
        Whether ``outfcn`` reads ``u``: True, False, or the names of the inputs
        it reads.  Say so when it does not: a loop closed through blocks whose
        outputs all read their inputs is an algebraic loop.
    work : int
        Floats of scratch; with ``work > 0`` both functions take a ``work``
        array before their output: ``f(t, x, u, p, work, out)``.
    named_params : bool
        False (the default): ``p`` is the vector of the parameters, flattened
        in the order of ``params``.  True: ``p`` is one record with a field per
        parameter, read by name as ``p["tau"]`` (python-control's
        ``params["tau"]``) or ``p.tau``, an array parameter as an array; the
        same in compiled code (no copy) and on the python-control path.

    Returns
    -------
    CompiledSystem

    Examples
    --------
    A first-order lag τ ẏ = u - y with τ a parameter:

    >>> import numpy as np, numba, nsvctl
    >>> @numba.njit
    ... def lag_update(t, x, u, p, dx):
    ...     dx[0] = (u[0] - x[0]) / p[0]
    >>> lag = nsvctl.compiled_system(lag_update, None, inputs=["u"], outputs=["y"],
    ...                              states=["y"], params={"tau": 0.5}, name="lag",
    ...                              feedthrough=False)
    >>> resp = nsvctl.simulate(lag, nsvctl.time_grid(1.0, 1e-3), 1.0, 0.0, method="rk4",
    ...                        params={"lag.tau": 0.25})
    >>> round(float(resp.outputs[-1]), 4)      # 1 - exp(-4)
    0.9817

    The same block reading its parameters by name:

    >>> @numba.njit
    ... def lag_update(t, x, u, p, dx):
    ...     dx[0] = (p["gain"] * u[0] - x[0]) / p["tau"]
    >>> lag = nsvctl.compiled_system(lag_update, None, inputs=["u"], outputs=["y"],
    ...                              states=["y"], params={"tau": 0.5, "gain": 2.0},
    ...                              name="lag", feedthrough=False, named_params=True)
    >>> resp = nsvctl.simulate(lag, nsvctl.time_grid(1.0, 1e-3), 1.0, 0.0, method="rk4",
    ...                        params={"lag.tau": 0.25})
    >>> round(float(resp.outputs[-1]), 4)      # 2 (1 - exp(-4))
    1.9634
    """
    arguments = "t, x, u, p, work, out" if work else "t, x, u, p, out"
    for role, f in (("updfcn", updfcn), ("outfcn", outfcn)):
        if f is not None and not is_jitted(f):
            raise ValueError(
                f"{role}={f!r}: must be a numba.njit function {role}({arguments}) (or None)"
            )
        if f is not None and f.py_func.__code__.co_argcount != arguments.count(",") + 1:
            raise ValueError(
                f"{role}={f.py_func.__name__}: takes "
                f"{f.py_func.__code__.co_argcount} arguments, must take "
                f"({arguments}) with work={work}"
            )
    if updfcn is None and outfcn is None:
        raise ValueError("updfcn and outfcn are both None: the block computes nothing")
    if not _printable_name(name):
        raise ValueError(f"name={name!r}: a compiled block needs a name; {NAME_RULE}")
    return CompiledSystem(
        updfcn,
        outfcn,
        inputs=inputs,
        outputs=outputs,
        states=states,
        params=params,
        name=name,
        feedthrough=feedthrough,
        work=work,
        user_block=True,
        named_params=named_params,
    )
