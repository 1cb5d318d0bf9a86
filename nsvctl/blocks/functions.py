"""The update and output functions of nsvctl's blocks, one per block type, for every order n.

A block factory of :mod:`nsvctl.blocks.paper` binds its sizes, gains and model
functions; the functions here bind none of them.  They read n from the sizes
of their arrays and the parameters from ``p``, and they take the values of the
model functions (F(x), G(x)) from the front of their ``work`` array, where the
block's *model stage* (:class:`nsvctl.engine.system.ModelStage`) wrote them just
before.  So one compiled function serves every loop of every order and every
model: nsvctl compiles them once (their table :data:`PAPER_BLOCKS`, which registers
with the engine, :mod:`nsvctl.engine.registry`), caches them in its compile cache, and a new loop compiles only its model stages and the blocks the
user wrote.

Work layouts (the model values first):

===================  ==========================================================
block                work
===================  ==========================================================
plant (6)            F (n) | G (n²) | G u (n)
observer (9)-(11)    F (n) | G (n²) | injection (n) | G u (n)
auxiliary (16)       G (n²) | h (n) | ‖g_i‖ (n) | Δu (n) | G Δu (n)
law (19), (21)       F (n) | G (n²) | law sum (n) | solver scratch (n²)
super-twisting law   F (n) | G (n²) | law sum (n) | solver scratch (n²)
===================  ==========================================================
"""

from numba import njit

from ..engine.compiled import BLOCK_JIT, matrix_view
from ..engine.registry import FunctionTable
from .kernels import (
    observer_injection,
    observer_estimate,
    observer_state_derivative,
    auxiliary_damping,
    auxiliary_derivative,
    sliding_variable,
    tsm_law_sum,
    super_twisting_law_sum,
    super_twisting_integral_derivative,
    tsm_control,
    saturate,
    first_order_filter_derivative,
    affine_derivative,
    matvec,
    row_norms,
)

__all__ = [
    "plant_update",
    "saturation_output",
    "observer_output",
    "observer_update",
    "auxiliary_output",
    "auxiliary_update",
    "law_output",
    "super_twisting_output",
    "super_twisting_update",
    "lag_update",
    "lag_output",
    "passthrough_output",
    "PAPER_BLOCKS",
]


@njit(**BLOCK_JIT)
def plant_update(t, x, u, p, work, dx):
    """(6): ẋ = F(x) + G(x) u + d; inputs [u | d].

    Parameters
    ----------
    t : float
        Time (s).
    x : ndarray (n,)
        The block's state.
    u : ndarray
        The block's inputs, as the summary lays them out.
    p : ndarray
        The block's parameter vector.
    work : ndarray
        The model stage's values, then scratch (the module's table).
    dx : ndarray (n,)
        Written: ẋ.
    """
    n = x.size
    Fx, Gu = work[0:n], work[n + n * n : 2 * n + n * n]
    matvec(matrix_view(work[n:], n, n), u[0:n], Gu)
    for i in range(n):
        dx[i] = affine_derivative(Fx[i], Gu[i], u[n + i])  # (6)


@njit(**BLOCK_JIT)
def saturation_output(t, x, u, p, y):
    """(3)/(7): sat(v) per channel; parameters [upper | lower].

    Parameters
    ----------
    t, x, u, p
        As in :func:`plant_update` (no state).
    y : ndarray (n,)
        Written: the outputs.
    """
    n = y.size
    for i in range(n):
        y[i] = saturate(u[i], p[i], p[n + i])  # (3)/(7)


@njit(**BLOCK_JIT)
def observer_output(t, z, u, p, work, y):
    """(9), (11): σ = z - x, the injection, D̂; outputs [D̂ | z]; inputs [x | u];
    parameters [K | Λ | Γ | p | q | φ].

    Parameters
    ----------
    t, z, u, p, work
        As in :func:`plant_update` (z: the block's state).
    y : ndarray
        Written: [D̂ | z].
    """
    n = z.size
    i_p = 3 * n
    x, Fx, injection = u[0:n], work[0:n], work[n + n * n : 2 * n + n * n]
    for i in range(n):
        injection[i] = observer_injection(
            z[i] - x[i], Fx[i], p[i], p[n + i], p[2 * n + i], p[i_p], p[i_p + 1], p[i_p + 2]
        )  # (9)
        y[i] = observer_estimate(injection[i], Fx[i])  # (11)
        y[n + i] = z[i]


@njit(**BLOCK_JIT)
def observer_update(t, z, u, p, work, dz):
    """(10): ż from the injection :func:`observer_output` left in ``work``.

    Parameters
    ----------
    t, z, u, p, work
        As in :func:`plant_update` (z: the block's state).
    dz : ndarray
        Written: ż.
    """
    n = z.size
    injection = work[n + n * n : 2 * n + n * n]
    Gu = work[2 * n + n * n : 3 * n + n * n]
    matvec(matrix_view(work[n:], n, n), u[n : 2 * n], Gu)
    for i in range(n):
        dz[i] = observer_state_derivative(injection[i], Gu[i])  # (10)


@njit(**BLOCK_JIT)
def auxiliary_output(t, xi, u, p, work, y):
    """(16), (21): the damping h = M ξ + W ξ^(p1/q1) + θ ‖g_i‖ sign(ξ); outputs [ξ | h];
    parameters [M | W | θ | p | q | φ | (upper | lower) | (measured)].

    Parameters
    ----------
    t, xi, u, p, work
        As in :func:`plant_update` (xi: the block's state).
    y : ndarray
        Written: [ξ | h].
    """
    n = xi.size
    i_p = 3 * n
    damping, gnorm = work[n * n : n + n * n], work[n + n * n : 2 * n + n * n]
    row_norms(matrix_view(work, n, n), gnorm)
    for i in range(n):
        damping[i] = auxiliary_damping(
            xi[i], gnorm[i], p[i], p[n + i], p[2 * n + i], p[i_p], p[i_p + 1], p[i_p + 2]
        )  # (16), (21)
        y[i], y[n + i] = xi[i], damping[i]


@njit(**BLOCK_JIT)
def auxiliary_update(t, xi, u, p, work, dxi):
    """(16): ξ̇ = -h + G(x) Δu.  Δu = sat(v) - v from the limits in ``p`` (inputs
    [x | v]), or u - v with the measured u (inputs [x | v | u]: always, when ``p`` has
    no limits; by the parameter ``measured`` when it has them).

    Parameters
    ----------
    t, xi, u, p, work
        As in :func:`plant_update` (xi: the block's state).
    dxi : ndarray
        Written: ξ̇.
    """
    n = xi.size
    i_p = 3 * n
    damping = work[n * n : n + n * n]
    deficit, Gd = work[2 * n + n * n : 3 * n + n * n], work[3 * n + n * n : 4 * n + n * n]
    measured = u.size == 3 * n and (p.size == i_p + 3 or p[i_p + 3 + 2 * n] > 0.5)
    for i in range(n):
        v = u[n + i]
        deficit[i] = (
            u[2 * n + i] if measured else saturate(v, p[i_p + 3 + i], p[i_p + 3 + n + i])
        ) - v
    matvec(matrix_view(work, n, n), deficit, Gd)
    for i in range(n):
        dxi[i] = auxiliary_derivative(damping[i], Gd[i])  # (16)


@njit(**BLOCK_JIT)
def law_output(t, _, u, p, work, y):
    """(19), (21): s = z - y_d - ξ and v = -G⁻¹(x)(F - ẏ_d + D̂ + h + B s + L s^(p2/q2));
    inputs [x | z | D̂ | ξ | h | y_d | ẏ_d]; outputs [v | s]; parameters [B | L | p | q].

    Parameters
    ----------
    t, _, u, p, work
        As in :func:`plant_update` (no state).
    y : ndarray (2 n,)
        Written: [v | s].
    """
    n = y.size // 2
    z, dhat, xi = u[n : 2 * n], u[2 * n : 3 * n], u[3 * n : 4 * n]
    damping, yd, dyd = u[4 * n : 5 * n], u[5 * n : 6 * n], u[6 * n : 7 * n]
    Fx, law_sum = work[0:n], work[n + n * n : 2 * n + n * n]
    for i in range(n):
        s = sliding_variable(z[i], yd[i], xi[i])  # (19)
        law_sum[i] = tsm_law_sum(
            Fx[i], dyd[i], dhat[i], damping[i], s, p[i], p[n + i], p[2 * n], p[2 * n + 1]
        )  # (21)
        y[n + i] = s
    tsm_control(
        matrix_view(work[n:], n, n), law_sum, y[0:n], matrix_view(work[2 * n + n * n :], n, n)
    )  # (21)


@njit(**BLOCK_JIT)
def super_twisting_output(t, w, u, p, work, y):
    """(19) and the super-twisting variant of (21): s = z - y_d - ξ and
    v = -G⁻¹(x)(F - ẏ_d + D̂ + h + B s + k₁ |s|^(1/2) sign(s) - w) with the state w;
    inputs [x | z | D̂ | ξ | h | y_d | ẏ_d]; outputs [v | s]; parameters [B | k₁ | k₂ | φ].

    Parameters
    ----------
    t, w, u, p, work
        As in :func:`plant_update` (w: the block's state).
    y : ndarray
        Written: [v | s].
    """
    n = w.size
    z, dhat, xi = u[n : 2 * n], u[2 * n : 3 * n], u[3 * n : 4 * n]
    damping, yd, dyd = u[4 * n : 5 * n], u[5 * n : 6 * n], u[6 * n : 7 * n]
    Fx, law_sum = work[0:n], work[n + n * n : 2 * n + n * n]
    for i in range(n):
        s = sliding_variable(z[i], yd[i], xi[i])  # (19)
        law_sum[i] = super_twisting_law_sum(
            Fx[i], dyd[i], dhat[i], damping[i], s, w[i], p[i], p[n + i], p[3 * n]
        )
        y[n + i] = s
    tsm_control(
        matrix_view(work[n:], n, n), law_sum, y[0:n], matrix_view(work[2 * n + n * n :], n, n)
    )  # (21)


@njit(**BLOCK_JIT)
def super_twisting_update(t, w, u, p, work, dw):
    """The super-twisting law's integral state: ẇ = -k₂ sign(s), s (19) from the inputs.

    Parameters
    ----------
    t, w, u, p, work
        As in :func:`plant_update` (w: the block's state).
    dw : ndarray
        Written: ẇ.
    """
    n = w.size
    z, xi, yd = u[n : 2 * n], u[3 * n : 4 * n], u[5 * n : 6 * n]
    for i in range(n):
        dw[i] = super_twisting_integral_derivative(
            sliding_variable(z[i], yd[i], xi[i]), p[2 * n + i], p[3 * n]
        )


@njit(**BLOCK_JIT)
def lag_update(t, y, u, p, dy):
    """First-order lag ẏ = (u - y)/τ per channel; parameter [τ].

    Parameters
    ----------
    t, y, u, p
        As in :func:`plant_update` (y: the block's state).
    dy : ndarray
        Written: ẏ.
    """
    for i in range(y.size):
        dy[i] = first_order_filter_derivative(u[i], y[i], p[0])


@njit(**BLOCK_JIT)
def lag_output(t, y, u, p, out):
    """The lag's outputs [y | ẏ].

    Parameters
    ----------
    t, y, u, p
        As in :func:`plant_update` (y: the block's state).
    out : ndarray
        Written: [y | ẏ].
    """
    n = y.size
    for i in range(n):
        out[i] = y[i]
        out[n + i] = first_order_filter_derivative(u[i], y[i], p[0])


@njit(**BLOCK_JIT)
def passthrough_output(t, x, u, p, y):
    """y = u.

    Parameters
    ----------
    t, x, u, p
        As in :func:`plant_update` (no state).
    y : ndarray
        Written: u.
    """
    for i in range(y.size):
        y[i] = u[i]


PAPER_BLOCKS = FunctionTable(
    __name__,
    (
        plant_update,
        saturation_output,
        observer_output,
        observer_update,
        auxiliary_output,
        auxiliary_update,
        law_output,
        lag_update,
        lag_output,
        passthrough_output,
        super_twisting_output,
        super_twisting_update,
    ),
    (0.7, 0.3, 0.6, 0.5, 0.8, 0.8, 1.6, 0.4, 0.3, 0.3, 0.9, 0.5),
)
"""The paper's block functions above, each compiled on its own the first time a
loop calls it (:class:`~nsvctl.engine.registry.FunctionTable`); the estimates are each
function's compile CPU seconds."""


def __getattr__(name):
    if name == "SIGNATURE":
        import warnings

        warnings.warn(
            "nsvctl.blocks.functions.SIGNATURE is deprecated and will be removed in "
            "0.5.0: use nsvctl.engine.registry.SIGNATURE",
            DeprecationWarning,
            stacklevel=2,
        )
        from ..engine.registry import SIGNATURE

        return SIGNATURE
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
