"""The fixed-step integrators of every compiled loop, and the runner of every linked loop.

Imported, this module is the runner of every linked loop: its integrators call the
interpreter ``nsvctl.engine.linking.rhs``, and numba caches them with nsvctl's own modules.
:mod:`nsvctl.engine.codegen` also appends the text after the import of
``nsvctl.engine.integrate``'s helpers to each generated fused loop module, after that loop's
own right-hand side ``rhs(t, x, u, P, W, dx, y, full, prog)``, ``sizes(prog) -> (NY, NW)``
(system outputs, work floats), the hook ``_observe`` and the constant CHUNK.  ``prog`` is
what the right-hand side needs besides the parameters: an unused placeholder for a fused
loop, the wiring tables for a linked one.

Semantics (those of nsvctl.simulate on the python-control path): the input u_k at t_k is
held over [t_k, t_k+1); the outputs y_k are computed from (x_k, u_k) at every grid time; a
step is one of the explicit Runge-Kutta methods of :mod:`nsvctl.engine.methods`, passed as
its ``scheme = (A, c, weights, denominator)`` and evaluated in the order that module states,
with u_k in every stage.
"""

import numpy as np
from numba import njit, prange

from nsvctl.engine.integrate import CHUNK
from nsvctl.engine.linking import rhs, sizes
from nsvctl.engine.registry import observe as _observe
from nsvctl.engine.integrate import bounded, flush_records, unowned


@njit(cache=True, error_model='numpy')
def integrate(x, U, T, k0, k_last, dt, scheme, P, every, sel, rec, acc, mp, buffers, bound, prog):
    """Fixed steps of ``scheme`` over grid points k0 .. k0 + len(U) - 1 (times ``T``).

    At each point: the outputs and f(x_k, u_k) from one ``rhs`` call, the hook
    ``_observe(acc, t, w, mp)``, the record ``rec[r - r0] = w[sel]`` of record
    r = k // every when ``k % every == 0`` (w = [outputs | u | x]), then a step
    unless k == k_last.  ``x`` is updated in place; nothing is allocated and
    no reference counted per step.

    Returns
    -------
    done : int
        Points processed.
    status : int
        0 ran, 1 a state (of a step or a stage) left the bound ``|x| <=
        bound`` or became non-finite (``buffers[3]`` holds it, ``x`` the last
        state inside), 2 a block raised (e.g. a singular matrix).
    """
    x, U, T, P, sel, rec, acc, mp, buffers, prog = unowned(
        (x, U, T, P, sel, rec, acc, mp, buffers, prog)
    )
    w, scratch, K, x_new, W = buffers
    A, c, weights, denominator = scheme
    stages, scale = weights.size, dt / denominator
    nx, nu = x.size, U.shape[1]
    NY = sizes(prog)[0]
    r0 = (k0 + every - 1) // every if every > 0 else 0
    for j in range(U.shape[0]):
        k = k0 + j
        u = U[j]
        for i in range(nu):
            w[NY + i] = u[i]
        for i in range(nx):
            w[NY + nu + i] = x[i]
        for stage in range(stages):  # one call site of rhs
            x_in, y, t = x, w[:NY], T[j]
            if stage > 0:  # x + sum of (dt a_ij) k_j over a_ij != 0
                for i in range(nx):
                    z = x[i]
                    for m in range(stage):
                        if A[stage, m] != 0.0:
                            z = z + dt * A[stage, m] * K[m, i]
                    x_new[i] = z
                if not bounded(x_new, bound):
                    return j + 1, 1
                x_in, y, t = x_new, scratch, T[j] + c[stage] * dt
            try:
                rhs(t, x_in, u, P, W, K[stage], y, stage == 0, prog)
            except Exception:  # noqa: BLE001 (numba matches no narrower class)
                return j + 1, 2
            if stage == 0:
                _observe(acc, t, w, mp)
                if every > 0 and k % every == 0:
                    r = k // every - r0
                    for i in range(sel.size):
                        rec[r, i] = w[sel[i]]
                if k == k_last:
                    return j + 1, 0
        for i in range(nx):  # x + (dt / denominator) sum of weights_j k_j
            z = weights[0] * K[0, i]
            for m in range(1, stages):
                if weights[m] != 0.0:
                    z = z + weights[m] * K[m, i]
            x_new[i] = x[i] + scale * z
        if not bounded(x_new, bound):
            return j + 1, 1
        for i in range(nx):
            x[i] = x_new[i]
    return U.shape[0], 0


@njit(cache=True, error_model='numpy')
def run_case(c, X, P, T, dt, scheme, every, sel, rec, acc, mp, done, status, last, bound, prog):
    """Case ``c`` of a batch of a closed loop (no inputs) over the grid ``T``.

    ``mp = (positions, settings)`` of the hook, ``settings`` one row per case.
    Integrates chunk by chunk; writes ``X[c]`` (final or last bounded state),
    ``rec[c]`` (records, signal by signal), ``acc[c]``, ``done[c]`` (points
    done), ``status[c]`` and ``last[c]`` (the state that left the bound).
    """
    nx, n = X.shape[1], min(CHUNK, T.size)
    NY, NW = sizes(prog)
    U = np.zeros((n, 0))
    records = np.empty((n, sel.size))
    buffers = (
        np.empty(NY + nx),
        np.empty(NY),
        np.empty((scheme[2].size, nx)),
        np.empty(nx),
        np.zeros(NW),
    )
    k0, st, mp_c = 0, 0, (mp[0], mp[1][c])
    while k0 < T.size and st == 0:
        m = min(CHUNK, T.size - k0)
        points, st = integrate(
            X[c],
            U[:m],
            T[k0 : k0 + m],
            k0,
            T.size - 1,
            dt,
            scheme,
            P[c],
            every,
            sel,
            records,
            acc[c],
            mp_c,
            buffers,
            bound,
            prog,
        )
        if every > 0:
            flush_records(records, rec[c], k0, k0 + points, every)
        k0 += points
    done[c], status[c] = k0, st
    for i in range(nx):
        last[c, i] = buffers[3][i]


@njit(cache=True, error_model='numpy')
def run_cases(X, P, T, dt, scheme, every, sel, rec, acc, mp, done, status, last, bound, prog):
    """All cases of a batch one after the other (no thread pool)."""
    for c in range(X.shape[0]):
        run_case(c, X, P, T, dt, scheme, every, sel, rec, acc, mp, done, status, last, bound, prog)


@njit(cache=True, error_model='numpy', parallel=True)
def run_cases_parallel(
    X, P, T, dt, scheme, every, sel, rec, acc, mp, done, status, last, bound, prog
):
    """All cases of a batch on numba's thread pool."""
    for c in prange(X.shape[0]):
        run_case(c, X, P, T, dt, scheme, every, sel, rec, acc, mp, done, status, last, bound, prog)
