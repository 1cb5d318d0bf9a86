"""Compiled fixed-step engine for the closed loops of nsvctl.

The python-control interconnections of :mod:`nsvctl.loops` are the reference;
this module runs the same loops as one numba-compiled right-hand side inside a
compiled Euler/RK4 loop, about 1000 times faster per step on the §5 cascade
(under a microsecond per Euler step, ``docs/engine.md``).  Nothing here
re-types an equation: the right-hand sides call the kernels of
:mod:`nsvctl.kernels` and :mod:`nsvctl.plant`, the functions the blocks call,
channel by channel and without allocating; the integrator passes them views
that are not reference-counted (:func:`_unowned`).

Semantics are those of :func:`nsvctl.simulate.simulate`: the input u_k at t_k
is held over [t_k, t_k+1); the outputs y_k are computed from (x_k, u_k) at
every grid time; Euler is x + dt f, RK4 the classical scheme with u_k in all
four stages.  States, outputs and inputs carry the labels of the
interconnection, so the results are `control.TimeResponseData` that
:func:`nsvctl.scenario.cascade_metrics` and :class:`nsvctl.study.ScenarioResult`
take unchanged.  A non-finite state stops the compiled loop and raises
:class:`nsvctl.simulate.SimulationDiverged`.

Entry points
------------
* :func:`simulate_nsv_cascade`: the §4 cascade of :func:`nsvctl.loops.nsv_cascade`
  for any input array; :func:`simulate_scenario`: the same on a §5
  :class:`~nsvctl.scenario.Scenario` (``simulate_cascade(engine="fast")``).
* :func:`simulate_tsm_loop`: the §3 loop of :func:`nsvctl.loops.tsm_loop` for
  numba-compiled ``F``, ``G``.
* :class:`CaseBatch`, :func:`simulate_batch`, :class:`BatchResult`: many
  cascade runs in one call, parallel over cores, with metrics accumulated in
  the compiled loop.

Compilation is cached on disk (``__pycache__`` or ``NUMBA_CACHE_DIR``) for the
cascade and the batch; the generic loop is compiled once per process for each
set of user functions.  A cache of this module older than ``kernels.py`` or
``plant.py`` (whose code it contains) is deleted at import
(:func:`nsvctl.compiled.drop_stale_cache`).
"""

from dataclasses import dataclass
from functools import lru_cache
import time
import types

import numpy as np
import control
import numba
from numba import njit, prange
from numba.core import cgutils, types as nbtypes
from numba.extending import intrinsic
from numba.np.unsafe.ndarray import to_fixed_tuple

from . import kernels, plant
from .compiled import COMPILE, drop_stale_cache
from .kernels import (observer_injection, observer_estimate, observer_state_derivative,
                      auxiliary_damping, auxiliary_derivative, sliding_variable, tsm_law_sum,
                      tsm_control, saturate, first_order_filter_derivative, sinusoid_value,
                      sinusoid_rate, affine_derivative, model_residual, matvec, row_norms)
from .plant import (AeroConstants, Vehicle, attitude_trig, plant_derivative, slow_drift,
                    slow_gain, fast_drift, fast_gain, MOMENT_NAMES, PLANT_WORK_ROWS)
from .params import LoopGains, CascadeGains, CascadeOptions, cascade_gains, _check_finite
from .loops import nsv_cascade, tsm_loop
from .scenario import Scenario
from .simulate import SimulationDiverged, METHODS, _uniform_step, _input_array, time_grid

__all__ = ["simulate_nsv_cascade", "simulate_scenario", "simulate_tsm_loop", "loop_array",
           "LOOP_ROWS", "CaseBatch", "BatchResult", "simulate_batch", "batch_memory", "DISTURBANCE_LABELS"]

#: Rows of the parameter array of one TSM loop (:func:`loop_array`), one column per channel:
#: observer (10)-(11) K, Λ, Γ; auxiliary system (16) M, W, θ; law (21) B, L; saturation
#: levels (3)/(7); exponents p0/q0, p1/q1, p2/q2.
LOOP_ROWS = ("k", "lam", "tau", "m", "w", "theta", "b", "l", "upper", "lower",
             "p0", "q0", "p1", "q1", "p2", "q2")
(_K, _LAM, _TAU, _M, _W, _THETA, _B, _L, _UPPER, _LOWER,
 _P0, _Q0, _P1, _Q1, _P2, _Q2) = range(len(LOOP_ROWS))

_CASCADE_OUTPUTS = 54             # outputs of nsv_cascade
_CASCADE_MODEL = 60               # ... followed by the true D_s, D_f (6) in the engine
_CASCADE_INPUTS = 12
_CHUNK = 2048                     # batch: inputs are generated this many steps at a time
_RAD = np.pi / 180.0              # the factor of np.radians
_AERO_FIELDS = len(AeroConstants._fields)
DISTURBANCE_LABELS = tuple(f"D_s[{i}]" for i in range(3)) + tuple(f"D_f[{i}]" for i in range(3))


def loop_array(gains, limits, n):
    """Gains and saturation levels of one TSM loop as one float array.

    Parameters
    ----------
    gains : LoopGains
        Observer, auxiliary-system and law gains (scalar or per channel).
    limits : SaturationLimits
        Saturation levels of the loop's input.
    n : int
        Number of channels.

    Returns
    -------
    ndarray
        Shape ``(len(LOOP_ROWS), n)``, rows as named in :data:`LOOP_ROWS`
        (exponents repeated on every channel).
    """
    if not isinstance(gains, LoopGains):
        raise ValueError(f"gains={gains!r}: must be a LoopGains")
    o, a, law = gains.observer, gains.auxiliary, gains.law
    rows = [o.vector("k", n), o.vector("lam", n), o.vector("tau", n), a.vector("m", n),
            a.vector("w", n), a.vector("theta", n), law.vector("b", n), law.vector("l", n),
            *limits.arrays(n)]
    rows += [np.full(n, float(e)) for e in (o.p, o.q, a.p, a.q, law.p, law.q)]
    return np.array(rows)


# ---------------------------------------------------------------- compiled right-hand sides

#: Rows (of n floats) of one :func:`_tsm_controller`'s work array, before its n × n solve rows.
_CONTROLLER_ROWS = 9


def _controller_work_rows(n):
    """Rows of n floats of scratch that one TSM controller needs (:func:`_tsm_controller`)."""
    return _CONTROLLER_ROWS + n


@njit(**COMPILE, inline="always")
def _tsm_controller(x, c, yd, dyd, F, G, u_measured, measured, P, phi, tau_d, dc, y, work):
    """One TSM controller of §3 at one evaluation (the blocks of ``tsm_controller_blocks``).

    Channel by channel, on floats, with every intermediate in ``work``: no
    allocation.

    Parameters
    ----------
    x : ndarray (n,)
        The loop's measured state.
    c : ndarray
        Controller state ``[z, D̂ (if tau_d > 0), ξ]``.
    yd, dyd : ndarray (n,)
        Reference and its rate.
    F, G : ndarray
        The controller's model F(x), G(x).
    u_measured : ndarray (n,) or None
        The input the plant receives, if measured (the slow loop: ω); ``None``
        for a loop closed through its own saturation (u = sat(v)).
    measured : bool
        Δu reading of (16): ``u - v`` (True) or ``sat(v) - v`` (paper note 2).
    P : ndarray
        :func:`loop_array` of the loop.
    phi, tau_d : float
        Boundary layer of sign(); D̂ filter time constant (0 = off).
    dc : ndarray
        Written: derivative of ``c``.
    y : ndarray (5n,)
        Written: the outputs ``z, D̂, D̂_raw, ξ, s``.
    work : ndarray (_controller_work_rows(n), n)
        Scratch.

    Returns
    -------
    v, sat_v : ndarray
        The law's command (21) and its saturation (3)/(7) (rows of ``work``).
    """
    n = x.size
    xi0 = c.size - n                                         # ξ after z (and D̂)
    injection, gnorm, damping, law_sum, v, sat_v, u, delta_u, Gu = (
        work[0], work[1], work[2], work[3], work[4], work[5], work[6], work[7], work[8])
    row_norms(G, gnorm)                                      # g of (16), (21)
    for i in range(n):
        z, xi = c[i], c[xi0 + i]
        injection[i] = observer_injection(z - x[i], F[i], P[_K, i], P[_LAM, i], P[_TAU, i],
                                          P[_P0, 0], P[_Q0, 0], phi)          # (9)-(11)
        dhat_raw = observer_estimate(injection[i], F[i])                      # (11)
        dhat = c[n + i] if tau_d > 0.0 else dhat_raw
        if tau_d > 0.0:
            dc[n + i] = first_order_filter_derivative(dhat_raw, dhat, tau_d)  # Remark 2
        s = sliding_variable(z, yd[i], xi)                                    # (19)
        damping[i] = auxiliary_damping(xi, gnorm[i], P[_M, i], P[_W, i], P[_THETA, i],
                                       P[_P1, 0], P[_Q1, 0], phi)             # (16), (21)
        law_sum[i] = tsm_law_sum(F[i], dyd[i], dhat, damping[i], s, P[_B, i], P[_L, i],
                                 P[_P2, 0], P[_Q2, 0])                        # (21)
        y[i], y[n + i], y[2 * n + i], y[3 * n + i], y[4 * n + i] = z, dhat, dhat_raw, xi, s
    tsm_control(G, law_sum, v, work[_CONTROLLER_ROWS:_CONTROLLER_ROWS + n])  # (21)
    for i in range(n):
        sat_v[i] = saturate(v[i], P[_UPPER, i], P[_LOWER, i])                # (3)/(7)
        u[i] = sat_v[i] if u_measured is None else u_measured[i]
        delta_u[i] = (u[i] if measured else sat_v[i]) - v[i]                 # paper note 2
    matvec(G, u, Gu)
    for i in range(n):
        dc[i] = observer_state_derivative(injection[i], Gu[i])              # (10)
    matvec(G, delta_u, Gu)
    for i in range(n):
        dc[xi0 + i] = auxiliary_derivative(damping[i], Gu[i])               # (16)
    return v, sat_v


# Work rows of the cascade (n = 3): the models F_s, G_s, F_f, G_f; both controllers; the plant;
# one row for the true D.
_W_FS, _W_GS, _W_FF, _W_GF = 0, 1, 4, 5
_W_SLOW = 8
_W_FAST = _W_SLOW + _CONTROLLER_ROWS + 3
_W_PLANT = _W_FAST + _CONTROLLER_ROWS + 3
_W_D = _W_PLANT + PLANT_WORK_ROWS
_CASCADE_WORK_ROWS = _W_D + 1


@njit(**COMPILE, inline="always")
def _cascade_rhs(x, u, params, dx, y, full, work):
    """The §4 cascade: attitude loop (28)-(33), rate saturation, command filter,
    rate loop (34)-(39), moment saturation, plant (1)-(2).

    ``params = (vehicle, nominal, slow, fast, phi, tau_d, tau_c, measured)``:
    true and nominal :class:`AeroConstants`, :func:`loop_array` of both loops
    (rate and moment limits), options.  Writes ``dx`` (the state order of the
    interconnection) and ``y``: if ``full``, the 54 outputs of
    :func:`nsvctl.loops.nsv_cascade` in its order, followed by the true D_s,
    D_f; otherwise only the controllers' part.  ``work``
    (``_CASCADE_WORK_ROWS``, 3) is scratch.
    """
    vehicle, nominal, slow, fast, phi, tau_d, tau_c, measured = params
    i_wd = 6 + (9 if tau_d > 0.0 else 6)      # ω_d: after the plant and the slow controller
    i_f = i_wd + 3
    Omega, omega, omega_d = x[0:3], x[3:6], x[i_wd:i_f]
    trig = attitude_trig(Omega)                   # shared by the model and the plant
    F_s = slow_drift(Omega, nominal, work[_W_FS], trig)                        # (1), nominal
    G_s = slow_gain(Omega, work[_W_GS:_W_GS + 3], trig)
    v_omega, omega_c = _tsm_controller(Omega, x[6:i_wd], u[0:3], u[3:6], F_s, G_s, omega,
                                       measured, slow, phi, tau_d, dx[6:i_wd], y[24:39],
                                       work[_W_SLOW:_W_FAST])
    domega_d = dx[i_wd:i_f]
    for i in range(3):
        domega_d[i] = first_order_filter_derivative(omega_c[i], omega_d[i], tau_c)  # note 3
    F_f = fast_drift(omega, nominal, work[_W_FF])                              # (2), nominal
    G_f = fast_gain(nominal, work[_W_GF:_W_GF + 3])
    v_M, moments = _tsm_controller(omega, x[i_f:], omega_d, domega_d, F_f, G_f, None, False,
                                   fast, phi, tau_d, dx[i_f:], y[39:54], work[_W_FAST:_W_PLANT])
    plant_derivative(x[0:6], moments, u[6:9], u[9:12], vehicle, dx[0:6],
                     work[_W_PLANT:_W_D], trig)                                # (1)-(2)
    if full:
        y[0:6], y[6:9], y[9:12], y[12:15] = x[0:6], moments, v_omega, omega_c
        y[15:18], y[18:21], y[21:24] = omega_d, domega_d, v_M
        Gu = work[_W_D]
        matvec(G_s, omega, Gu)
        for i in range(3):
            y[54 + i] = model_residual(dx[i], F_s[i], Gu[i])                  # D_s
        matvec(G_f, moments, Gu)
        for i in range(3):
            y[57 + i] = model_residual(dx[3 + i], F_f[i], Gu[i])              # D_f


def _tsm_rhs(F, G, plant_F, plant_G):
    """The §3 loop around plant (6) for the user's compiled F, G (a closure: not cached).

    ``work`` is (_controller_work_rows(n) + 1, n).
    """

    @njit(error_model=COMPILE["error_model"], inline="always")
    def rhs(x, u, params, dx, y, full, work):
        P, phi, tau_d, measured = params
        n = P.shape[1]
        xp = x[:n]
        v, u_applied = _tsm_controller(xp, x[n:], u[:n], u[n:2 * n], F(xp), G(xp), None,
                                       measured, P, phi, tau_d, dx[n:], y[n:6 * n], work)
        true_F, Gu = plant_F(xp), work[work.shape[0] - 1]
        matvec(plant_G(xp), u_applied, Gu)
        for i in range(n):
            dx[i] = affine_derivative(true_F[i], Gu[i], u[2 * n + i])              # (6)
        if full:
            y[:n], y[6 * n:7 * n], y[7 * n:] = xp, u_applied, v

    return rhs


# ---------------------------------------------------------------- the fixed-step loop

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
def _unowned(typingctx, value):
    """``value`` (an array, or a tuple holding arrays) with arrays that do not own their memory.

    numba counts references to every array view it makes (a slice, an array
    passed or returned) with atomic instructions, about half of a cascade
    evaluation's time.  A view of an array without memory owner (meminfo NULL)
    is not counted.  Only for arrays whose owners outlive the views: the
    arguments of the function that calls this.
    """
    def codegen(context, builder, signature, args):
        return _unowned_value(context, builder, value, args[0])
    return value(value), codegen


@njit(**COMPILE)
def _step_buffers(nx, nu, nmodel, work):
    """Per-run buffers of :func:`_integrate`: w, outputs of RK4 stages, the stage derivatives
    k1-k4, the next state, and the right-hand side's ``work``."""
    return (np.empty(nmodel + nu + nx), np.empty(nmodel), np.empty((4, nx)), np.empty(nx),
            work)


@njit(**COMPILE)
def _all_finite(a):
    for value in a:
        if not np.isfinite(value):
            return False
    return True


@njit(**COMPILE)
def _integrate(x, U, k0, k_last, dt, rk4, params, every, sel, rec, acc, mp, buffers):
    """Fixed-step Euler/RK4 over grid points k0 .. k0 + len(U) - 1, zero-order-hold inputs.

    Calls the globals ``_rhs(x, u, params, dx, y, full, work)`` and
    ``_observe(acc, t, w, mp, params)``: bound here to the cascade (so that
    this copy is cached on disk); :func:`_rebound` compiles a copy bound to
    another loop.  ``buffers`` is :func:`_step_buffers` (``work``: the
    right-hand side's scratch).

    At each point k (input ``U[k - k0]``): outputs and f(x_k, u_k) from one
    ``_rhs`` call, the metrics hook, the record ``rec[r - r0] = w[sel]`` of
    record r = k // every if ``k % every == 0`` (w = [model outputs | u | x];
    r0 = the first record at or after k0: ``rec`` holds this call's records,
    time by time, for :func:`_flush_records`), then a step unless
    ``k == k_last``.  ``x`` is updated in place; nothing is allocated, and no
    reference counted (:func:`_unowned`), per step.

    Returns
    -------
    done : int
        Points processed.
    diverged : bool
        The step from the last point processed gave a non-finite state, an
        RK4 stage state was non-finite, or a kernel raised (a singular G in
        (21)): in each case x_k+1 is not finite.  ``x`` then holds the last
        finite state.
    """
    x, U, params, sel, rec, acc, mp, buffers = _unowned((x, U, params, sel, rec, acc, mp,
                                                         buffers))
    w, scratch, K, x_new, work = buffers
    nx, nu, nmodel = x.size, U.shape[1], scratch.size
    r0 = (k0 + every - 1) // every if every > 0 else 0
    for j in range(U.shape[0]):
        k = k0 + j
        u = U[j]
        w[nmodel:nmodel + nu], w[nmodel + nu:] = u, x
        for stage in range(4 if rk4 else 1):      # one call site of _rhs: it is inlined once
            x_in, y = x, w[:nmodel]
            if stage > 0:                          # RK4: x + h k_(stage) at h = dt/2, dt/2, dt
                h = dt if stage == 3 else dt / 2
                for i in range(nx):
                    x_new[i] = x[i] + h * K[stage - 1, i]
                if not _all_finite(x_new):
                    return j + 1, True
                x_in, y = x_new, scratch
            try:
                _rhs(x_in, u, params, K[stage], y, stage == 0, work)
            except Exception:  # noqa: BLE001 (numba matches no narrower class)
                return j + 1, True
            if stage == 0:
                _observe(acc, k * dt, w, mp, params)
                if every > 0 and k % every == 0:
                    r = k // every - r0
                    for i in range(sel.size):
                        rec[r, i] = w[sel[i]]
                if k == k_last:
                    return j + 1, False
        if rk4:
            for i in range(nx):
                x_new[i] = x[i] + dt / 6 * (K[0, i] + 2 * K[1, i] + 2 * K[2, i] + K[3, i])
        else:
            for i in range(nx):
                x_new[i] = x[i] + dt * K[0, i]
        if not _all_finite(x_new):
            return j + 1, True
        x[:] = x_new
    return U.shape[0], False


def _rebound(rhs, observe):
    """A copy of :func:`_integrate` calling ``rhs`` and ``observe`` (compiled per process).

    numba keys a cached closure by its pickled cells, and a dispatcher pickles
    differently in every process; a copy with other globals avoids closures.
    """
    py = _integrate.py_func
    clone = types.FunctionType(py.__code__, {**py.__globals__, "_rhs": rhs, "_observe": observe},
                               py.__name__)
    return njit(error_model=COMPILE["error_model"])(clone)


@njit(**COMPILE)
def _no_metrics(acc, t, w, mp, params):
    """Metrics hook of runs that accumulate none."""


# Layout of the metric accumulator of one cascade run (see _cascade_observe).
_N_ALL, _N_LATE, _FINITE = 0, 1, 2
_ERR2, _ERRMAX, _PEAKPOS, _PEAKNEG, _NSAT, _DERR2, _DMAX = 3, 6, 9, 12, 15, 18, 24
_NACC = 30
#: Signals the accumulator reads, in this order (their positions in w go to the compiled loop).
_METRIC_SIGNALS = (("alpha", "beta", "mu", "alpha_d", "beta_d", "mu_d", "l_ctrl", "m_ctrl",
                    "n_ctrl", "v_M[0]", "v_M[1]", "v_M[2]") + DISTURBANCE_LABELS
                   + tuple(f"Dhat_s[{i}]" for i in range(3))
                   + tuple(f"Dhat_f[{i}]" for i in range(3)))


@njit(**COMPILE)
def _cascade_observe(acc, t, w, mp, params):
    """Accumulate the metrics of :func:`nsvctl.scenario.cascade_metrics` at one grid point.

    ``mp = (positions of _METRIC_SIGNALS in w, t_skip)``; the moment limits
    come from the fast loop's :func:`loop_array`.  Tracking and observer errors
    count for t >= t_skip, peaks and saturation over the whole run: the
    definitions of :func:`~nsvctl.scenario.tracking_metrics` and
    :func:`~nsvctl.scenario.observer_metrics`, summed step by step instead of
    over a stored response.  Nothing is done if ``acc`` is empty.
    """
    if acc.size == 0:
        return
    idx, t_skip = mp
    fast = params[3]
    acc[_N_ALL] += 1.0
    if not _all_finite(w[:_CASCADE_OUTPUTS]):
        acc[_FINITE] = 0.0
    for i in range(3):
        moment, v_M = w[idx[6 + i]], w[idx[9 + i]]
        acc[_PEAKPOS + i] = max(acc[_PEAKPOS + i], moment)
        acc[_PEAKNEG + i] = min(acc[_PEAKNEG + i], moment)
        if v_M > fast[_UPPER, i] or v_M < fast[_LOWER, i]:
            acc[_NSAT + i] += 1.0
    if t >= t_skip:
        acc[_N_LATE] += 1.0
        for i in range(3):
            e = w[idx[i]] - w[idx[3 + i]]
            acc[_ERR2 + i] += e * e
            acc[_ERRMAX + i] = max(acc[_ERRMAX + i], abs(e))
        for i in range(6):
            D = w[idx[12 + i]]
            e = D - w[idx[18 + i]]
            acc[_DERR2 + i] += e * e
            acc[_DMAX + i] = max(acc[_DMAX + i], abs(D))


_rhs, _observe = _cascade_rhs, _cascade_observe      # the bindings of the cached _integrate


drop_stale_cache(_integrate, [kernels, plant])


@lru_cache(maxsize=None)
def _tsm_integrator(F, G, plant_F, plant_G):
    return _rebound(_tsm_rhs(F, G, plant_F, plant_G), _no_metrics)


# ---------------------------------------------------------------- single runs

def _initial_vector(loop, initial_state):
    x0 = np.asarray(initial_state, dtype=float)
    x0 = np.full(loop.nstates, float(x0)) if x0.ndim == 0 else x0.copy()
    if x0.shape != (loop.nstates,) or not np.all(np.isfinite(x0)):
        raise ValueError(f"initial_state: shape {x0.shape}; must be {loop.nstates} finite values "
                         f"({', '.join(loop.state_labels)})")
    return x0


def _check_method(method):
    if method not in METHODS:
        raise ValueError(f"method={method!r}: must be one of {METHODS}")


@njit(**COMPILE)
def _flush_records(chunk, out, k0, k1, every):
    """Copy the records of grid points k0 <= k < k1 from ``chunk`` (time by time, as
    :func:`_integrate` writes them) into ``out`` (signal by signal)."""
    r0, r1 = (k0 + every - 1) // every, (k1 + every - 1) // every
    for i in range(out.shape[0]):
        for r in range(r1 - r0):
            out[i, r0 + r] = chunk[r, i]


def _run(integrate, loop, params, timepts, inputs, initial_state, method, nmodel, work):
    """One run of a compiled loop with the labels of ``loop``: `control.TimeResponseData`."""
    t, dt = _uniform_step(timepts)
    U = np.array(_input_array(loop, inputs, t.size))   # the response's own copy
    x = _initial_vector(loop, initial_state)
    ny, nx = loop.noutputs, loop.nstates
    sel = np.concatenate([np.arange(ny), nmodel + loop.ninputs + np.arange(nx)])
    rec, chunk = np.empty((sel.size, t.size)), np.empty((min(_CHUNK, t.size), sel.size))
    no_metrics = (np.zeros(0, dtype=np.int64), 0.0)
    buffers = _step_buffers(nx, loop.ninputs, nmodel, work)
    U_rows = np.ascontiguousarray(U.T)
    k0, diverged = 0, False
    while k0 < t.size and not diverged:
        points, diverged = integrate(x, U_rows[k0:k0 + _CHUNK], k0, t.size - 1, dt,
                                     method == "rk4", params, 1, sel, chunk, np.zeros(0),
                                     no_metrics, buffers)
        _flush_records(chunk, rec, k0, k0 + points, 1)
        k0 += points
    if diverged:
        raise SimulationDiverged(t[min(k0, t.size - 1)], x, list(loop.state_labels))
    return _response(loop, t, rec[:ny], rec[ny:], U, method)


def _response(loop, t, Y, X, U, method):
    """`control.TimeResponseData` with the labels of ``loop``, as nsvctl.simulate makes it.

    It takes ``Y``, ``X``, ``U`` as its arrays (the documented attributes ``y``,
    ``x``, ``u``), without the copy its constructor makes: the engine passes
    arrays nothing else refers to, and at dt = 1e-4 s a copy of 30 s of the
    cascade's 93 signals is 220 MB.
    """
    response = control.TimeResponseData(
        t[:1], Y[:, :1], X[:, :1], U[:, :1], output_labels=loop.output_labels,
        state_labels=loop.state_labels, input_labels=loop.input_labels, sysname=loop.name,
        plot_inputs=False, params={},
        title=f"fast engine, {method} fixed step dt={t[1] - t[0]:g} s: {loop.name}")
    response.t, response.y, response.x, response.u = t, Y, X, U
    return response


def _cascade_params(gains, options, vehicle):
    return (vehicle.constants(), vehicle.nominal.constants(),
            loop_array(gains.slow, options.rate_limits, 3),
            loop_array(gains.fast, options.moment_limits, 3),
            float(options.phi), float(options.tau_d), float(options.tau_c),
            options.delta == "measured")


def simulate_nsv_cascade(timepts, inputs=0.0, initial_state=0.0, *, gains="tuned", options=None,
                         vehicle=None, method="rk4"):
    """Compiled run of the NSV cascade of §4.

    The same result as ``nsvctl.simulate(nsv_cascade(gains, options, vehicle),
    timepts, inputs, initial_state, method=method)``, computed by the compiled
    right-hand side :func:`_cascade_rhs` (kernels of (1)-(2), (9)-(11), (16),
    (19), (21), (3)/(7)); the controller uses ``vehicle.nominal``, the plant
    ``vehicle``.

    Parameters
    ----------
    timepts : array_like
        Uniform time grid; its spacing is the step.
    inputs : array_like
        Scalar, one value per input, or (12, len(timepts)): ``alpha_d, beta_d,
        mu_d`` (rad), their rates (rad/s), ``d_s[0..2]`` (rad/s), ``d_f[0..2]``
        (N·m); held over each step.
    initial_state : array_like
        Scalar or one value per state of the interconnection (27 states, 21
        with ``tau_d = 0``), e.g. :func:`nsvctl.study.cascade_initial_state`.
    gains : str or CascadeGains
        ``"tuned"``, ``"paper"`` or any :class:`~nsvctl.params.CascadeGains`.
    options : CascadeOptions, optional
        phi (0 = exact sign), tau_d (0 = no D̂ filter), tau_c, delta, limits.
    vehicle : Vehicle, optional
        The simulated vehicle (eps_F, eps_M, inertia_scale); default nominal.
    method : {"rk4", "euler"}

    Returns
    -------
    control.TimeResponseData
        Labels of :func:`nsvctl.loops.nsv_cascade`.

    Raises
    ------
    SimulationDiverged
        When the state becomes non-finite (time and last finite state).
    """
    _check_method(method)
    options = CascadeOptions() if options is None else options
    vehicle = Vehicle() if vehicle is None else vehicle
    loop = _cascade_template(options.tau_d > 0)         # the labels of nsv_cascade(gains, options)
    return _run(_integrate, loop, _cascade_params(cascade_gains(gains), options, vehicle),
                timepts, inputs, initial_state, method, _CASCADE_MODEL,
                np.empty((_CASCADE_WORK_ROWS, 3)))


def _check_jitted(name, f, x, shape):
    if not numba.extending.is_jitted(f):
        raise ValueError(f"{name}={f!r}: must be a numba-compiled function of the state "
                         f"(@numba.njit def {name}(x): ...), see docs/engine.md")
    value = f(x)
    if not (isinstance(value, np.ndarray) and value.dtype == np.float64 and value.shape == shape):
        got = getattr(value, "shape", type(value).__name__), getattr(value, "dtype", "")
        raise ValueError(f"{name}(x) returned {got}: must be a float64 array of shape {shape}")


def simulate_tsm_loop(F, G, n, gains, limits, timepts, inputs=0.0, initial_state=0.0, *,
                      plant_F=None, plant_G=None, phi=0.0, tau_d=0.0, delta="saturation",
                      method="rk4"):
    """Compiled run of the generic MIMO loop of §3 for ẋ = F(x) + G(x) u + D.

    The same result as ``nsvctl.simulate(tsm_loop(F, G, n, gains, limits,
    plant_F=..., plant_G=..., phi=..., tau_d=..., delta=...), timepts, inputs,
    initial_state, method=method)``.

    Parameters
    ----------
    F, G : numba dispatcher
        The controller's model, compiled with ``@numba.njit``: ``F(x)`` returns
        a new float64 array (n,), ``G(x)`` a float64 array (n, n), invertible;
        ``x`` is a contiguous float64 array (n,) that they must not modify.
        Parameters are bound as globals or closure constants of the njit
        function (see ``docs/engine.md``).
    n : int
        Order.
    gains : LoopGains
    limits : SaturationLimits
    timepts, inputs, initial_state
        As in :func:`nsvctl.simulate.simulate`: inputs ``yd[i], dyd[i], d[i]``
        (3n, len(timepts)) held over each step; initial state ``x, z, [Dhat,]
        xi`` (one value per state of the interconnection).
    plant_F, plant_G : numba dispatcher, optional
        The true plant (default F, G).
    phi, tau_d, delta
        As in :func:`nsvctl.loops.tsm_loop`.
    method : {"rk4", "euler"}

    Returns
    -------
    control.TimeResponseData
        Labels of :func:`nsvctl.loops.tsm_loop`.

    Notes
    -----
    The compiled loop is built once per process for each (F, G, plant_F,
    plant_G); the first call pays its compilation (seconds), later calls not.
    """
    _check_method(method)
    plant_F = F if plant_F is None else plant_F
    plant_G = G if plant_G is None else plant_G
    loop = tsm_loop(F, G, n, gains, limits, plant_F=plant_F, plant_G=plant_G, phi=phi,
                    tau_d=tau_d, delta=delta)
    x0 = _initial_vector(loop, initial_state)
    for name, f, shape in (("F", F, (n,)), ("G", G, (n, n)), ("plant_F", plant_F, (n,)),
                           ("plant_G", plant_G, (n, n))):
        _check_jitted(name, f, x0[:n].copy(), shape)
    params = (loop_array(gains, limits, n), float(phi), float(tau_d), delta == "measured")
    return _run(_tsm_integrator(F, G, plant_F, plant_G), loop, params, timepts, inputs, x0,
                method, loop.noutputs, np.empty((_controller_work_rows(n) + 1, n)))


# ---------------------------------------------------------------- batches of cascade runs

@lru_cache(maxsize=None)
def _cascade_template(filtered):
    """An :func:`nsv_cascade` with (or without) D̂ filters: the labels of batch runs."""
    loop = nsv_cascade(options=CascadeOptions(tau_d=0.02 if filtered else 0.0))
    if loop.noutputs != _CASCADE_OUTPUTS or loop.ninputs != _CASCADE_INPUTS:
        raise RuntimeError(f"nsv_cascade has {loop.noutputs} outputs and {loop.ninputs} inputs; "
                           f"the engine writes {_CASCADE_OUTPUTS} and reads {_CASCADE_INPUTS}")
    return loop


def _batch_signal_names(loop):
    """Names of w = [outputs | true D | inputs | states] of the batch loop, in order."""
    return (tuple(loop.output_labels) + DISTURBANCE_LABELS + tuple(loop.input_labels)
            + tuple(loop.state_labels))


@njit(**COMPILE)
def _sinusoid_inputs(U, k0, dt, command, slow_disturbance, fast_disturbance):
    """Rows k0 .. k0 + len(U) - 1 of the cascade inputs, as
    :func:`nsvctl.scenario.scenario_inputs` makes them.

    Each signal is ``(offset, amplitude, frequency, phase)`` of
    :func:`~nsvctl.kernels.sinusoid_value` in the units of
    :class:`~nsvctl.scenario.Scenario`: commands in deg, d_s (40) in deg/s
    (both converted to SI here, as ``np.radians`` does), d_f (41) in N·m.
    """
    value, rate = np.empty(3), np.empty(3)
    for j in range(U.shape[0]):
        t = (k0 + j) * dt
        sinusoid_value(t, command[0], command[1], command[2], command[3], value)
        sinusoid_rate(t, command[0], command[1], command[2], command[3], rate)
        for i in range(3):
            U[j, i], U[j, 3 + i] = value[i] * _RAD, rate[i] * _RAD
        sinusoid_value(t, slow_disturbance[0], slow_disturbance[1], slow_disturbance[2],
                       slow_disturbance[3], value)
        for i in range(3):
            U[j, 6 + i] = value[i] * _RAD
        sinusoid_value(t, fast_disturbance[0], fast_disturbance[1], fast_disturbance[2],
                       fast_disturbance[3], value)
        U[j, 9:12] = value


@njit(**COMPILE)
def _constants(row):
    return AeroConstants(*to_fixed_tuple(row, _AERO_FIELDS))


@njit(**COMPILE)
def _case_signal(signal, c):
    return signal[0][c], signal[1][c], signal[2][c], signal[3][c]


@njit(**COMPILE)
def _cascade_case(c, x, vehicle, nominal, slow, fast, command, slow_disturbance, fast_disturbance,
                  settings, nt, every, sel, rec, acc, mp, done, diverged):
    """Case ``c`` of a batch from t = 0 to the last of ``nt`` grid points.

    Inputs are made chunk by chunk (:func:`_sinusoid_inputs`) and integrated
    by :func:`_integrate`; writes ``x[c]`` (final or last finite state),
    ``rec[c]``, ``acc[c]``, ``done[c]`` (points done) and ``diverged[c]``.
    """
    phi, tau_d, tau_c, measured, dt, rk4 = settings
    params = (_constants(vehicle[c]), _constants(nominal[c]), slow[c], fast[c], phi, tau_d,
              tau_c, measured)
    signals = (_case_signal(command, c), _case_signal(slow_disturbance, c),
               _case_signal(fast_disturbance, c))
    U = np.empty((min(_CHUNK, nt), _CASCADE_INPUTS))
    records = np.empty((U.shape[0], sel.size))
    buffers = _step_buffers(x.shape[1], _CASCADE_INPUTS, _CASCADE_MODEL,
                            np.empty((_CASCADE_WORK_ROWS, 3)))
    k0, failed = 0, False
    while k0 < nt and not failed:
        chunk = U[:min(_CHUNK, nt - k0)]
        _sinusoid_inputs(chunk, k0, dt, *signals)
        points, failed = _integrate(x[c], chunk, k0, nt - 1, dt, rk4, params, every, sel,
                                    records, acc[c], mp, buffers)
        if every > 0:
            _flush_records(records, rec[c], k0, k0 + points, every)
        k0 += points
    done[c], diverged[c] = k0, failed


@njit(**COMPILE)
def _cascade_cases(args):
    """All cases of a batch, one after the other (no thread pool)."""
    for c in range(args[0].shape[0]):
        _cascade_case(c, *args)


@njit(**COMPILE, parallel=True)
def _cascade_cases_parallel(args):
    """All cases of a batch on numba's threads (a parfor takes no nested tuple: unpacked)."""
    (x, vehicle, nominal, slow, fast, command, slow_disturbance, fast_disturbance, settings, nt,
     every, sel, rec, acc, mp, done, diverged) = args
    for c in prange(x.shape[0]):
        _cascade_case(c, x, vehicle, nominal, slow, fast, command, slow_disturbance,
                      fast_disturbance, settings, nt, every, sel, rec, acc, mp, done, diverged)


def _stack_sinusoids(name, signals):
    """Stack the (offset, amplitude, frequency, phase) of every case along a first axis."""
    shapes = sorted({sig[1].shape for sig in signals})
    if len(shapes) != 1:
        raise ValueError(f"scenarios: every {name} must have the same (channels, terms), "
                         f"got {shapes}")
    return tuple(np.ascontiguousarray(np.stack(part), dtype=float) for part in zip(*signals))


def _per_case(name, value, n, single):
    """``value`` repeated n times if it is one ``single`` item, else a checked sequence of n."""
    if isinstance(value, single):
        return [value] * n
    values = list(value)
    if len(values) != n:
        raise ValueError(f"{name}: {len(values)} values for {n} scenarios "
                         "(give one, or one per scenario)")
    return values


def _checked_array(name, value, shape):
    array = np.ascontiguousarray(value, dtype=float)
    if array.shape != shape or not np.all(np.isfinite(array)):
        raise ValueError(f"CaseBatch.{name}: shape {array.shape}, must be {shape} (N cases) "
                         "and finite")
    return array


@dataclass(frozen=True, eq=False)
class CaseBatch:
    """Many runs of the §4 cascade as per-case parameter arrays (one row per case).

    Build it with :meth:`from_scenarios`, which validates every value through
    the parameter dataclasses; run it with :func:`simulate_batch`.  All cases
    share the time grid, the integrator and the switching/filter options;
    everything else varies per case.  Built directly, the arrays are checked
    for shape and finiteness only.

    Attributes
    ----------
    vehicle, nominal : ndarray (N, 17)
        :class:`~nsvctl.plant.AeroConstants` of the simulated vehicle (ε_F, ε_M,
        inertia scale applied) and of the controller's nominal model.
    initial_state : ndarray (N, nstates)
        Full state of the interconnection (plant, observers at z = x, ...).
    slow, fast : ndarray (N, 16, 3)
        :func:`loop_array` of both loops: gains and the rate / moment limits.
    command, slow_disturbance, fast_disturbance : tuple of 4 ndarray
        ``offset (N, 3)``, ``amplitude, frequency, phase (N, 3, terms)`` of the
        commands (deg), d_s of (40) (deg/s) and d_f of (41) (N·m), the
        disturbance scale applied.
    T, dt : float
        Horizon and step (s).
    method : {"euler", "rk4"}
    phi, tau_d, tau_c : float
        Boundary layer, D̂ filter and command filter time constants.
    delta : {"saturation", "measured"}
    """
    vehicle: np.ndarray
    nominal: np.ndarray
    initial_state: np.ndarray
    slow: np.ndarray
    fast: np.ndarray
    command: tuple
    slow_disturbance: tuple
    fast_disturbance: tuple
    T: float
    dt: float
    method: str
    phi: float
    tau_d: float
    tau_c: float
    delta: str

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"CaseBatch.method={self.method!r}: must be one of {METHODS}")
        CascadeOptions(phi=self.phi, tau_d=self.tau_d, tau_c=self.tau_c, delta=self.delta)
        time_grid(self.T, self.dt)                       # validates T and dt
        if np.ndim(self.vehicle) != 2:
            raise ValueError(f"CaseBatch.vehicle: shape {np.shape(self.vehicle)}, must be "
                             f"(N, {_AERO_FIELDS})")
        n = len(self.vehicle)
        shapes = {"vehicle": (n, _AERO_FIELDS), "nominal": (n, _AERO_FIELDS),
                  "initial_state": (n, _cascade_template(self.tau_d > 0).nstates),
                  "slow": (n, len(LOOP_ROWS), 3), "fast": (n, len(LOOP_ROWS), 3)}
        for name, shape in shapes.items():
            object.__setattr__(self, name, _checked_array(name, getattr(self, name), shape))
        for name in ("command", "slow_disturbance", "fast_disturbance"):
            parts = tuple(getattr(self, name))
            terms = np.shape(parts[1])[-1] if len(parts) == 4 and np.ndim(parts[1]) == 3 else 0
            shapes = ((n, 3),) + ((n, 3, terms),) * 3
            if len(parts) != 4 or terms == 0:
                raise ValueError(f"CaseBatch.{name}: must be (offset (N, 3), amplitude, "
                                 "frequency, phase (N, 3, terms))")
            checked = [_checked_array(f"{name}[{i}]", part, shape)
                       for i, (part, shape) in enumerate(zip(parts, shapes))]
            object.__setattr__(self, name, tuple(checked))

    def __len__(self):
        return self.vehicle.shape[0]

    @classmethod
    def from_scenarios(cls, scenarios, gains="tuned", options=None):
        """Stack validated :class:`~nsvctl.scenario.Scenario` objects into one batch.

        Parameters
        ----------
        scenarios : sequence of Scenario
            One per case (vehicle uncertainty, initial state, commands,
            disturbances with amplitude, frequency and phase per channel,
            disturbance scale).  ``T``, ``dt`` and ``method`` must be equal.
        gains : str, CascadeGains or sequence of them
            One for all cases or one per case (per-channel gains allowed).
        options : CascadeOptions or sequence of them, optional
            One or one per case; per case only the saturation levels
            (``rate_limit_deg``, ``moment_upper``, ``moment_lower``) may
            differ.
        """
        from .study import cascade_initial_state  # (study imports this module)
        scenarios = list(scenarios)
        if not scenarios or not all(isinstance(s, Scenario) for s in scenarios):
            raise ValueError(f"scenarios={scenarios!r}: must be a non-empty sequence of Scenario")
        n = len(scenarios)
        for name in ("T", "dt", "method"):
            values = {getattr(s, name) for s in scenarios}
            if len(values) != 1:
                raise ValueError(f"scenarios: {name} must be the same in every case, "
                                 f"got {sorted(values)}")
        options = _per_case("options", CascadeOptions() if options is None else options, n,
                            CascadeOptions)
        for name in ("phi", "tau_d", "tau_c", "delta"):
            values = {getattr(o, name) for o in options}
            if len(values) != 1:
                raise ValueError(f"options: {name} must be the same in every case, "
                                 f"got {sorted(values)}")
        gains = [cascade_gains(g) for g in _per_case("gains", gains, n, (str, CascadeGains))]
        template = _cascade_template(options[0].tau_d > 0)
        first, s0 = options[0], scenarios[0]
        return cls(
            vehicle=np.array([s.vehicle.constants() for s in scenarios], dtype=float),
            nominal=np.array([s.vehicle.nominal.constants() for s in scenarios], dtype=float),
            initial_state=np.array([cascade_initial_state(template, s.initial_state)
                                    for s in scenarios]),
            slow=np.array([loop_array(g.slow, o.rate_limits, 3) for g, o in zip(gains, options)]),
            fast=np.array([loop_array(g.fast, o.moment_limits, 3) for g, o in zip(gains, options)]),
            command=_stack_sinusoids("command", [s.command.arrays() for s in scenarios]),
            slow_disturbance=_stack_sinusoids("slow_disturbance", [
                s.slow_disturbance.arrays(s.disturbance_scale) for s in scenarios]),
            fast_disturbance=_stack_sinusoids("fast_disturbance", [
                s.fast_disturbance.arrays(s.disturbance_scale) for s in scenarios]),
            T=s0.T, dt=s0.dt, method=s0.method, phi=float(first.phi), tau_d=float(first.tau_d),
            tau_c=float(first.tau_c), delta=first.delta)


@dataclass(frozen=True, eq=False)
class BatchResult:
    """What :func:`simulate_batch` returns.

    Attributes
    ----------
    time : ndarray (nrec,)
        Recorded times, every ``record_every``-th grid point (empty if
        ``metrics_only``).
    signals : dict of str to ndarray (N, nrec)
        One array per recorded signal, cases × time (views into ``records``;
        NaN after a divergence).
    records : ndarray (N, len(signals), nrec)
        All records in one block, signals in the order of ``signals``.
    metrics : dict of str to ndarray (N,)
        The keys and definitions of :func:`nsvctl.scenario.cascade_metrics`,
        accumulated over every step (not only the recorded ones); NaN and
        ``finite = False`` for a case whose state became non-finite.
    completed : ndarray of bool (N,)
        The case reached T.
    diverged_at : ndarray (N,)
        Time of the first non-finite state (NaN if none), as
        :class:`~nsvctl.simulate.SimulationDiverged` reports it.
    final_state : ndarray (N, nstates)
        State at T, or the last finite state.
    state_labels : tuple of str
    bytes_per_case : int
        Memory of one case's records and metrics (:func:`batch_memory`).
    wall_time : float
        Seconds in the compiled batch.
    threads : int
        Threads it ran on.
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
    ``n_points`` grid points, plus the metric accumulator (8-byte floats)."""
    n_records = len(range(0, n_points, record_every)) if n_signals else 0
    return 8 * (n_records * n_signals + _NACC)


def _batch_metrics(acc, diverged):
    """The dict of :func:`nsvctl.scenario.cascade_metrics`, one array entry per case."""
    late, total = acc[:, _N_LATE], acc[:, _N_ALL]
    finite = (acc[:, _FINITE] > 0) & ~diverged
    out = {}
    for i, name in enumerate(("alpha", "beta", "mu")):
        out[f"{name}_rms_deg"] = np.degrees(np.sqrt(acc[:, _ERR2 + i] / late))
        out[f"{name}_max_deg"] = np.degrees(acc[:, _ERRMAX + i])
    for i, name in enumerate(MOMENT_NAMES):
        out[f"{name}_peak_pos_Nm"] = acc[:, _PEAKPOS + i].copy()
        out[f"{name}_peak_neg_Nm"] = acc[:, _PEAKNEG + i].copy()
        out[f"{name}_sat_fraction"] = acc[:, _NSAT + i] / total
    out["finite"] = finite
    for i, label in enumerate(DISTURBANCE_LABELS):
        err, amp = np.sqrt(acc[:, _DERR2 + i] / late), acc[:, _DMAX + i]
        out[f"{label}_rms_err"] = err
        out[f"{label}_rel_err"] = np.divide(err, amp, out=np.full_like(err, np.nan), where=amp > 0)
    for key, value in out.items():
        if key != "finite":
            value[~finite] = np.nan
    return out


def _check_threads(threads):
    if threads is None:
        return numba.config.NUMBA_NUM_THREADS
    if (not isinstance(threads, (int, np.integer)) or isinstance(threads, bool)
            or not 1 <= threads <= numba.config.NUMBA_NUM_THREADS):
        raise ValueError(f"threads={threads!r}: must be an integer from 1 to "
                         f"{numba.config.NUMBA_NUM_THREADS} (numba's thread pool)")
    return int(threads)


def simulate_batch(batch, *, record_every=1, signals=None, metrics_only=False, metrics=True,
                   t_skip=5.0, threads=None, max_bytes=2 ** 30):
    """Run every case of a :class:`CaseBatch` in one compiled, parallel call.

    Each case is the run ``nsvctl.study.simulate_cascade(scenario, gains,
    options)`` makes (by :func:`simulate_nsv_cascade`), with the inputs
    generated inside the compiled loop by the kernel
    :func:`~nsvctl.kernels.sinusoid_value`, to the same bits as
    :func:`~nsvctl.scenario.scenario_inputs`.  With ``threads > 1`` the cases
    run in parallel on numba threads (``prange``): the records land in one
    shared array without
    pickling, nothing is compiled or imported per worker, and the GIL is
    released; a process pool would pay process start, cache loading and result
    transfer for each batch.  Scale across machines by calling this per batch
    (e.g. from Dask tasks).

    Parameters
    ----------
    batch : CaseBatch
    record_every : int
        Record every k-th grid point (>= 1); the metrics use every point.
    signals : sequence of str, optional
        Signals to record: outputs of :func:`nsvctl.loops.nsv_cascade`, the
        true ``D_s[i]``, ``D_f[i]``, inputs or state labels.  Default: all
        outputs, D and inputs.
    metrics_only : bool
        Record nothing (memory per case: the metric accumulator only).
    metrics : bool
        Accumulate the metrics (default); ``False`` saves their cost per step
        when only the records are wanted (``BatchResult.metrics`` is then
        empty).
    t_skip : float
        Start of the tracking and observer metrics (s), <= T.
    threads : int, optional
        Number of numba threads (default: all, ``NUMBA_NUM_THREADS``).  With
        1 the cases run one after the other and numba's thread pool is not
        started; with more it is, and a process whose pool runs on GNU OpenMP
        (numba's "omp" layer) must not fork afterwards: start worker processes
        with "spawn" or "forkserver", or choose ``NUMBA_THREADING_LAYER``.
    max_bytes : int
        Refuse to allocate more than this for the records of the whole batch.

    Returns
    -------
    BatchResult
        Records take ``bytes_per_case`` = 8 × (records × signals + 30) bytes
        per case (:func:`batch_memory`); the compiled loop itself needs up to
        1.7 MB per thread (an input and a record chunk of 2048 steps).

    Examples
    --------
    >>> from nsvctl.scenario import Scenario
    >>> cases = [Scenario(T=6.0, eps_F=e, eps_M=e) for e in (-0.2, 0.0, 0.2)]
    >>> result = simulate_batch(CaseBatch.from_scenarios(cases), metrics_only=True)
    >>> result.metrics["alpha_rms_deg"].shape
    (3,)
    """
    if not isinstance(batch, CaseBatch):
        raise ValueError(f"batch={batch!r}: must be a CaseBatch (see CaseBatch.from_scenarios)")
    if metrics_only and not metrics:
        raise ValueError("metrics_only=True with metrics=False: the run would keep nothing")
    if (not isinstance(record_every, (int, np.integer)) or isinstance(record_every, bool)
            or record_every < 1):
        raise ValueError(f"record_every={record_every!r}: must be an integer >= 1")
    loop = _cascade_template(batch.tau_d > 0)
    t = time_grid(batch.T, batch.dt)
    _check_finite("t_skip", t_skip)
    if metrics and t_skip > t[-1]:
        raise ValueError(f"t_skip={t_skip!r}: must be <= T={t[-1]:g} s (metrics after t_skip)")
    names = _batch_signal_names(loop)
    if metrics_only:
        selected = ()
    elif signals is None:
        selected = names[:_CASCADE_MODEL + _CASCADE_INPUTS]
    else:
        selected = tuple(signals)
        unknown = [s for s in selected if s not in names]
        if unknown:
            raise ValueError(f"signals: unknown {unknown}; choose from {list(names)}")
    per_case = batch_memory(t.size, len(selected), record_every)
    if per_case * len(batch) > max_bytes:
        raise ValueError(f"simulate_batch: {len(batch)} cases × {per_case} bytes > max_bytes="
                         f"{max_bytes}; raise record_every, record fewer signals or use "
                         "metrics_only=True")
    threads = _check_threads(threads)
    times = t[::record_every] if selected else t[:0]
    rec = np.empty((len(batch), len(selected), times.size))   # NaN-filled after a divergence
    acc = np.zeros((len(batch), _NACC if metrics else 0))
    if metrics:
        acc[:, _FINITE] = 1.0
        acc[:, _PEAKPOS:_PEAKPOS + 3], acc[:, _PEAKNEG:_PEAKNEG + 3] = -np.inf, np.inf
    x = np.array(batch.initial_state, dtype=float)
    done, diverged = np.zeros(len(batch), dtype=np.int64), np.zeros(len(batch), dtype=bool)
    settings = (batch.phi, batch.tau_d, batch.tau_c, batch.delta == "measured", batch.dt,
                batch.method == "rk4")
    mp = (np.array([names.index(s) for s in _METRIC_SIGNALS], dtype=np.int64), float(t_skip))
    args = (x, batch.vehicle, batch.nominal, batch.slow, batch.fast, batch.command,
            batch.slow_disturbance, batch.fast_disturbance, settings, t.size, record_every,
            np.array([names.index(s) for s in selected], dtype=np.int64), rec, acc, mp, done,
            diverged)
    start = time.perf_counter()
    if threads == 1:
        _cascade_cases(args)
    else:
        previous = numba.get_num_threads()
        numba.set_num_threads(threads)
        try:
            _cascade_cases_parallel(args)
        finally:
            numba.set_num_threads(previous)
    wall = time.perf_counter() - start
    for c in np.flatnonzero(diverged):
        rec[c, :, -(-done[c] // record_every):] = np.nan       # the records not reached
    return BatchResult(
        time=times,
        signals={name: rec[:, i] for i, name in enumerate(selected)}, records=rec,
        metrics=_batch_metrics(acc, diverged) if metrics else {}, completed=~diverged,
        diverged_at=np.where(diverged, t[np.minimum(done, t.size - 1)], np.nan), final_state=x,
        state_labels=tuple(loop.state_labels), bytes_per_case=per_case, wall_time=wall,
        threads=threads)


def simulate_scenario(scenario, gains="tuned", options=None):
    """Compiled run of the cascade on a :class:`~nsvctl.scenario.Scenario`.

    What ``nsvctl.study.simulate_cascade(scenario, gains, options,
    engine="fast")`` returns: :func:`simulate_nsv_cascade` of the scenario's
    grid, inputs and initial state, with the inputs made inside the compiled
    loop (a one-case :func:`simulate_batch`; the same bits as
    :func:`~nsvctl.scenario.scenario_inputs`, without its Python loop over
    the time points).

    Returns
    -------
    control.TimeResponseData
        Labels of :func:`nsvctl.loops.nsv_cascade`.

    Raises
    ------
    SimulationDiverged
        When the state becomes non-finite (time and last finite state).
    """
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario={scenario!r}: must be an nsvctl Scenario")
    options = CascadeOptions() if options is None else options
    loop = _cascade_template(options.tau_d > 0)         # the labels of nsv_cascade(gains, options)
    labels = [list(loop.output_labels), list(loop.input_labels), list(loop.state_labels)]
    result = simulate_batch(CaseBatch.from_scenarios([scenario], gains, options), metrics=False,
                            signals=sum(labels, []), threads=1, max_bytes=np.inf)
    if not result.completed[0]:
        raise SimulationDiverged(result.diverged_at[0], result.final_state[0], labels[2])
    block, ny, nu = result.records[0], len(labels[0]), len(labels[1])
    return _response(loop, result.time, block[:ny], block[ny + nu:], block[ny:ny + nu],
                     scenario.method)
