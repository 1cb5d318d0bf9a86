"""python-control linear systems as compiled blocks.

:func:`linear_block` turns a continuous-time linear system of python-control
(``control.StateSpace``, ``control.TransferFunction``, what ``series``,
``parallel``, ``feedback``, ``linearize`` and ``interconnect`` of linear
systems return, a static gain such as a state feedback from ``control.lqr``)
into a :class:`~nsvctl.engine.system.CompiledSystem` with the same dynamics

    ẋ = A x + B u,    y = C x + D u,

the same signal names and name, and A, B, C, D as its parameters
(``"<name>.A"`` ... in ``params=``), so one compiled loop serves every value
of the matrices.  :func:`as_compiled` is the single entry for any block:
compiled blocks pass, linear systems are converted, anything else is refused
with the reason and the remedy; it is the conversion the engine's compiler
applies to every block of a loop (registered with :mod:`nsvctl.engine.registry`).
"""

import numpy as np
import control

from .paper import _block
from ..engine.compiled import matrix_view
from .kernels import _dot, matvec
from ..engine.registry import register_leaf_conversion
from ..engine.system import CompiledSystem
from ..validate import InvalidValue, check_type

__all__ = ["linear_block", "as_compiled"]


def _state_space(system, name):
    """``system`` as a continuous-time `control.StateSpace` (checked); ``name`` (or None) is
    the block's name."""
    if isinstance(system, np.ndarray):
        if system.ndim > 2 or system.dtype.kind not in "iuf":
            raise InvalidValue("system", system, "an ndarray gain must be a real matrix (m, n)")
        return control.ss([], [], [], np.atleast_2d(system).astype(float), name=name)
    if not isinstance(system, (control.StateSpace, control.TransferFunction)):
        raise ValueError(
            f"linear_block: system {getattr(system, 'name', system)!r} is a "
            f"{type(system).__name__}: must be a continuous-time "
            "control.StateSpace or control.TransferFunction, or an ndarray gain"
        )
    name = name or system.name
    if system.isdtime(strict=True):
        raise ValueError(
            f"linear_block: system {name!r} is discrete-time (dt={system.dt}); "
            "only continuous-time systems (dt=0) run in nsvctl's loops"
        )
    if isinstance(system, control.StateSpace):
        return system
    try:
        return control.ss(system, name=name)
    except (ValueError, NotImplementedError) as exc:
        raise ValueError(
            f"linear_block: transfer function {name!r} cannot be converted to a "
            f"state space by control.ss: {exc}"
        ) from None


def _check_finite(name, label, matrix):
    bad = np.argwhere(~np.isfinite(matrix))
    if bad.size:
        i, j = bad[0]
        raise InvalidValue(f"{name}.{label}[{i}, {j}]", float(matrix[i, j]), "must be finite")


def linear_block(system, name=None, params=None):
    """A continuous-time python-control linear system as a compiled block.

    The block has the system's inputs, outputs, states and name, and computes
    ẋ = A x + B u, y = C x + D u with A, B, C, D as its parameters: the
    compiled loop depends on the dimensions only, so ``params={"<name>.A":
    ...}`` (or another system of the same dimensions) runs without compiling
    again.  A system with D = 0 has the parameters A, B, C only and
    ``feedthrough=False`` (its output does not read its input, which lets a
    loop close through it without an algebraic loop); otherwise D is a
    parameter too and the output reads every input.  A static gain (no
    states) has D only.

    A transfer function becomes the state space ``control.ss`` gives it:
    without slycot (python-control's default install) the controller
    canonical form of ``scipy.signal.tf2ss`` (SISO only: a MIMO transfer
    function then needs slycot), with slycot slycot's minimal realization
    ``td04ad``.  Its states are ``x[0]``, ``x[1]``, ...

    Parameters
    ----------
    system : control.StateSpace, control.TransferFunction or ndarray
        A continuous-time (dt = 0, or None for a static gain) linear system:
        e.g. ``control.ss(A, B, C, D)``, ``control.tf(num, den)``, the result
        of ``control.series``, ``parallel``, ``feedback`` or ``linearize``
        (pass ``copy_names=True`` to keep the signal names), a state feedback
        ``control.ss([], [], [], -K, inputs=..., outputs=...)`` with ``K`` from
        ``control.lqr``.  An ndarray K (m, n) is the static gain y = K u with
        python-control's default names ``u[j]``, ``y[i]``.
    name : str, optional
        Name of the block (default: the system's), also the prefix of its
        parameter keys.
    params : dict, optional
        Values of ``A``, ``B``, ``C``, ``D`` overriding the system's (same shapes).

    Returns
    -------
    CompiledSystem

    Raises
    ------
    ValueError
        A discrete-time system, a transfer function ``control.ss`` cannot
        convert (non-proper; MIMO without slycot), or another kind of system.
    nsvctl.validate.InvalidValue
        A non-finite entry of A, B, C or D (named, e.g. ``lead.A[0, 1]=nan``),
        a ``name`` that is not a non-empty string, or an ndarray that is not a
        real matrix.

    Examples
    --------
    A PI controller 4 + 4/s (a direct term) around the plant 1/(s + 1), both
    python-control transfer functions, and python-control's summing junction
    for the error, run as one compiled loop.  The loop gain is 4/s, so the
    step response is y = 1 - exp(-4 t):

    >>> import control, nsvctl
    >>> pi = nsvctl.linear_block(control.tf([4.0, 4.0], [1.0, 0.0], inputs="e",
    ...                                     outputs="u", name="pi"))
    >>> pi.param_names, pi.feedthrough
    (['A', 'B', 'C', 'D'], True)
    >>> plant = nsvctl.linear_block(control.tf([1.0], [1.0, 1.0], inputs="u", outputs="y",
    ...                                        name="plant"))
    >>> plant.feedthrough
    False
    >>> error = nsvctl.linear_block(control.summing_junction(["r", "-y"], "e", name="error"))
    >>> loop = control.interconnect([plant, pi, error], inputs="r", outputs="y")
    >>> resp = nsvctl.simulate(loop, nsvctl.time_grid(1.0, 1e-3), 1.0, 0.0, method="rk4",
    ...                        engine="compiled")
    >>> round(float(resp.outputs[-1]), 4)       # 1 - exp(-4)
    0.9817
    """
    if name is not None and not check_type("name", name, str, "a non-empty string"):
        raise InvalidValue("name", name, "must be a non-empty string")
    ss = _state_space(system, name)
    block_name = name or ss.name
    A, B, C, D = (np.asarray(M, dtype=float) for M in (ss.A, ss.B, ss.C, ss.D))
    n, m, q = ss.nstates, ss.ninputs, ss.noutputs
    A, B, C, D = A.reshape(n, n), B.reshape(n, m), C.reshape(q, n), D.reshape(q, m)
    for label, matrix in zip("ABCD", (A, B, C, D)):
        _check_finite(block_name, label, matrix)
    direct = bool(D.any())
    defaults = {"A": A, "B": B, "C": C} if n else {}
    if direct:
        defaults["D"] = D
    i_b, i_c = n * n, n * n + n * m
    i_d = i_c + q * n

    def make(jit):
        def update(t, x, u, p, dx):
            matvec(matrix_view(p, n, n), x, dx)  # A x
            B = matrix_view(p[i_b:], n, m)
            for i in range(n):
                dx[i] += _dot(B[i], u)  # + B u

        def output(t, x, u, p, y):
            matvec(matrix_view(p[i_c:], q, n), x, y)  # C x
            if direct:
                D = matrix_view(p[i_d:], q, m)
                for i in range(q):
                    y[i] += _dot(D[i], u)  # + D u

        return (update if n else None), output

    return _block(
        make,
        [],
        inputs=list(ss.input_labels),
        outputs=list(ss.output_labels),
        states=list(ss.state_labels),
        params=defaults,
        name=block_name,
        user_params=params,
        feedthrough=direct,
    )


def as_compiled(system):
    """``system`` as a compiled block, or the reason it cannot be one.

    Parameters
    ----------
    system : control.InputOutputSystem
        A block of a loop.

    Returns
    -------
    CompiledSystem
        ``system`` itself if it is a compiled block that compiles, else
        :func:`linear_block` of it if it is a continuous-time
        ``control.StateSpace`` or ``control.TransferFunction`` (a linear
        interconnection, ``control.LinearICSystem``, becomes one block).

    Raises
    ------
    ValueError
        Naming the block, why it cannot compile and how to make it compile: a
        compiled block with a plain Python model function, a
        `control.NonlinearIOSystem` with Python update and output functions,
        a nonlinear interconnection (its blocks are converted one by one),
        anything that is not a python-control system, and the refusals of
        :func:`linear_block` (discrete time, non-finite matrices, ...).

    Examples
    --------
    >>> import control, nsvctl
    >>> from nsvctl.blocks.linear import as_compiled
    >>> as_compiled(control.tf([1.0], [1.0, 1.0], name="lag")).param_names
    ['A', 'B', 'C']
    >>> pid = control.nlsys(lambda t, x, u, p: u, lambda t, x, u, p: x + u, inputs="e",
    ...                     outputs="u", states="i", name="pid")
    >>> as_compiled(pid)                        # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: block 'pid' is a NonlinearIOSystem whose update and output are Python ...
    """
    if isinstance(system, CompiledSystem):
        if system.compiled:
            return system
        raise ValueError(
            f"block {system.name!r} cannot compile: {system.why_not_compiled}; "
            "give it numba.njit functions (see nsvctl.compiled_system)"
        )
    if isinstance(system, (control.StateSpace, control.TransferFunction)):
        return linear_block(system)
    if isinstance(system, control.InterconnectedSystem):
        raise ValueError(
            f"{system.name!r} is an interconnection, not a block: convert its "
            "blocks (its syslist) one by one"
        )
    if isinstance(system, control.NonlinearIOSystem):
        raise ValueError(
            f"block {system.name!r} is a {type(system).__name__} whose update and "
            "output are Python functions, which numba cannot compile; to compile "
            "it, write them as numba.njit functions updfcn(t, x, u, p, dx) and "
            "outfcn(t, x, u, p, y) that write into their last argument, and build "
            "the block with nsvctl.compiled_system"
        )
    raise ValueError(
        f"{system!r}: not a python-control system (a control.NonlinearIOSystem, "
        "StateSpace or TransferFunction)"
    )


register_leaf_conversion(as_compiled)  # how the engine compiles a loop's blocks
