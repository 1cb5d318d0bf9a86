"""Fixed-step simulation of any python-control `NonlinearIOSystem`.

Sliding-mode loops switch sign() every step once on the sliding surface; the
adaptive solvers behind `control.input_output_response` then shrink their step
to nothing (``shared/design/python_control_notes.md``).  This module offers two
ways to integrate with a fixed step:

* :func:`simulate`: explicit Euler or classical RK4 with zero-order-hold
  inputs (the input at t_k is held over [t_k, t_k+1)), returning
  `control.TimeResponseData` with the system's signal names.  It stops with
  :class:`SimulationDiverged` (time and state) if the state becomes non-finite.
* :class:`FixedStepRK4` and :class:`FixedStepEuler`: `scipy.integrate.OdeSolver`
  classes, to stay inside python-control's own API::

      control.input_output_response(sys, T, U, X0, solve_ivp_method=FixedStepRK4,
                                    solve_ivp_kwargs={"first_step": 1e-3})

  (python-control interpolates the inputs linearly between time points.)
"""

import numpy as np
import control
from scipy.integrate import OdeSolver, DenseOutput

from .progress import progress_bar

__all__ = ["simulate", "SimulationDiverged", "FixedStepRK4", "FixedStepEuler",
           "METHODS", "time_grid"]

METHODS = ("euler", "rk4")


class SimulationDiverged(FloatingPointError):
    """The state became non-finite: carries the time ``t`` and the last finite ``state``."""

    def __init__(self, t, state, labels=None):
        self.t, self.state, self.labels = float(t), np.asarray(state), labels
        bad = np.flatnonzero(~np.isfinite(self.state)) if self.state.size else []
        names = [labels[i] for i in bad] if labels else list(bad)
        super().__init__(f"simulation diverged at t = {self.t:.6g} s: non-finite state "
                         f"{names}; state = {dict(zip(labels or range(len(state)), np.round(self.state, 6)))}")


def time_grid(T, dt):
    """Uniform grid 0, dt, ..., T (T rounded to a whole number of steps)."""
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt={dt!r}: must be > 0 and finite")
    if not (np.isfinite(T) and T > 0):
        raise ValueError(f"T={T!r}: must be > 0 and finite")
    nsteps = int(round(T / dt))
    if nsteps < 1:
        raise ValueError(f"T={T!r}, dt={dt!r}: the horizon must hold at least one step")
    return np.arange(nsteps + 1) * dt


def _uniform_step(timepts):
    t = np.asarray(timepts, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"timepts: must be a 1-D array of at least 2 times, got shape {t.shape}")
    steps = np.diff(t)
    dt = steps.mean()
    if dt <= 0 or np.max(np.abs(steps - dt)) > 1e-9 * max(1.0, abs(t[-1])):
        raise ValueError("timepts: must be uniformly spaced and increasing (a fixed step)")
    return t, dt


def _input_array(sys, inputs, nt):
    U = np.asarray(inputs, dtype=float)
    if U.ndim == 0:
        return np.full((sys.ninputs, nt), float(U))
    if U.ndim == 1 and sys.ninputs == 1 and U.size == nt:
        return U.reshape(1, nt)
    if U.ndim == 1 and U.size == sys.ninputs:
        return np.repeat(U.reshape(-1, 1), nt, axis=1)
    if U.shape != (sys.ninputs, nt):
        raise ValueError(f"inputs: shape {U.shape} does not fit {sys.ninputs} inputs "
                         f"({', '.join(sys.input_labels)}) at {nt} time points")
    return U


def simulate(sys, timepts, inputs=0.0, initial_state=0.0, *, method="rk4", params=None,
             progress=False):
    """Simulate a `NonlinearIOSystem` (or an interconnection) with a fixed step.

    Parameters
    ----------
    sys : control.NonlinearIOSystem
        Continuous-time system.
    timepts : array_like
        Uniform time grid; its spacing is the step.
    inputs : array_like
        Scalar, one value per input, or an array (ninputs, len(timepts));
        held constant over each step (zero-order hold).
    initial_state : array_like
        Scalar or one value per state.
    method : {"rk4", "euler"}
        Classical 4th-order Runge-Kutta or explicit Euler.
    params : dict, optional
        Passed to the system's functions (nsvctl blocks bind their own gains).
    progress : bool
        Show a progress bar (tqdm).

    Returns
    -------
    control.TimeResponseData
        Time, outputs, states and inputs with the system's labels.

    Raises
    ------
    SimulationDiverged
        When the state becomes non-finite (time and state in the message).

    Examples
    --------
    >>> import numpy as np, control, nsvctl
    >>> sys = control.nlsys(lambda t, x, u, p: -x + u, None, inputs=1, states=1, outputs=1)
    >>> resp = nsvctl.simulate(sys, np.linspace(0, 1, 101), 1.0, 0.0)
    >>> round(float(resp.outputs[-1]), 4)
    0.6321
    """
    if not isinstance(sys, control.NonlinearIOSystem):
        raise ValueError(f"sys={sys!r}: must be a control.NonlinearIOSystem")
    if sys.isdtime(strict=True):
        raise ValueError(f"sys={sys.name!r}: must be continuous-time (dt=0), got dt={sys.dt}")
    if method not in METHODS:
        raise ValueError(f"method={method!r}: must be one of {METHODS}")
    t, dt = _uniform_step(timepts)
    nt = t.size
    U = _input_array(sys, inputs, nt)
    x = np.asarray(initial_state, dtype=float)
    x = np.full(sys.nstates, float(x)) if x.ndim == 0 else x.copy()
    if x.shape != (sys.nstates,):
        raise ValueError(f"initial_state: shape {x.shape}, the system has {sys.nstates} states")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"initial_state={x!r}: must be finite")
    params = {} if params is None else params
    f = lambda tk, xk, uk: np.asarray(sys._rhs(tk, xk, uk), dtype=float)  # noqa: E731
    sys._update_params(params)
    X = np.empty((sys.nstates, nt))
    Y = np.empty((sys.noutputs, nt))
    bar = progress_bar(nt - 1, progress, f"simulate {sys.name}", "step")
    for k in range(nt):
        uk = U[:, k]
        X[:, k] = x
        Y[:, k] = sys._out(t[k], x, uk)
        if k == nt - 1:
            break
        if method == "euler":
            x = x + dt * f(t[k], x, uk)
        else:
            k1 = f(t[k], x, uk)
            k2 = f(t[k] + dt / 2, x + dt / 2 * k1, uk)
            k3 = f(t[k] + dt / 2, x + dt / 2 * k2, uk)
            k4 = f(t[k] + dt, x + dt * k3, uk)
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if not np.all(np.isfinite(x)):
            bar.close()
            raise SimulationDiverged(t[k + 1], X[:, k], list(sys.state_labels))
        if k % 1000 == 999:
            bar.update(1000)
    bar.close()
    return control.TimeResponseData(
        t, Y, X, U, output_labels=sys.output_labels, state_labels=sys.state_labels,
        input_labels=sys.input_labels, sysname=sys.name, plot_inputs=False,
        title=f"{method} fixed step dt={dt:g} s: {sys.name}", params=params)


class _LinearDenseOutput(DenseOutput):
    def __init__(self, t_old, t, y_old, y):
        super().__init__(t_old, t)
        self.y_old, self.dy = y_old, (y - y_old)

    def _call_impl(self, t):
        theta = (np.asarray(t) - self.t_old) / (self.t - self.t_old)
        return self.y_old[:, None] + np.outer(self.dy, theta) if np.ndim(t) else \
            self.y_old + theta * self.dy


class _FixedStepSolver(OdeSolver):
    """Base of the fixed-step `OdeSolver` classes: ``first_step`` is the step."""

    def __init__(self, fun, t0, y0, t_bound, vectorized=False, first_step=None, **extraneous):
        if first_step is None or not (np.isfinite(first_step) and first_step > 0):
            raise ValueError(f"first_step={first_step!r}: a fixed-step solver needs the step "
                             "h > 0 as solve_ivp_kwargs={'first_step': h}")
        super().__init__(fun, t0, y0, t_bound, vectorized, support_complex=False)
        self.h = float(first_step)
        self.y_old = None

    def _step_impl(self):
        h = min(self.h, abs(self.t_bound - self.t)) * self.direction
        y_new = self._advance(self.t, self.y, h)
        if not np.all(np.isfinite(y_new)):
            raise SimulationDiverged(self.t + h, self.y)
        self.y_old = self.y
        self.t, self.y = self.t + h, y_new
        return True, None

    def _dense_output_impl(self):
        return _LinearDenseOutput(self.t_old, self.t, self.y_old, self.y)


class FixedStepRK4(_FixedStepSolver):
    """Classical RK4 with a fixed step, as a `scipy.integrate.OdeSolver` (``first_step`` = h)."""

    def _advance(self, t, y, h):
        k1 = self.fun(t, y)
        k2 = self.fun(t + h / 2, y + h / 2 * k1)
        k3 = self.fun(t + h / 2, y + h / 2 * k2)
        k4 = self.fun(t + h, y + h * k3)
        return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


class FixedStepEuler(_FixedStepSolver):
    """Explicit Euler with a fixed step, as a `scipy.integrate.OdeSolver` (``first_step`` = h)."""

    def _advance(self, t, y, h):
        return y + h * self.fun(t, y)
