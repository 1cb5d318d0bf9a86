"""The §5 simulation scenario: data, inputs, true disturbance and metrics.

:class:`Scenario` holds the flight case of the paper's §5 as validated data
(initial state, commands, disturbances (40)-(41), uncertainty, horizon, step).
:func:`scenario_inputs` turns it into the input array of
:func:`nsvctl.nsv_cascade`; :func:`true_disturbance` recovers the compound
disturbance D that the observers estimate; :func:`cascade_metrics` computes the
metrics of the paper study.  Running it lives in :mod:`nsvctl.study`.
"""

from dataclasses import dataclass, fields

import numpy as np
from numba import njit

from .params import _check_finite, _check_nonnegative, _check_positive, CascadeOptions
from .plant import Vehicle, plant_derivative, slow_drift, slow_gain, fast_drift, fast_gain
from . import kernels, plant
from .compiled import COMPILE, drop_stale_cache
from .kernels import sinusoid_value, sinusoid_rate, model_residual, matvec
from .simulate import METHODS, time_grid

__all__ = ["Sinusoids", "Scenario", "scenario_inputs", "true_disturbance", "cascade_metrics",
           "tracking_metrics", "observer_metrics", "response_signals",
           "PAPER_COMMAND", "PAPER_SLOW_DISTURBANCE", "PAPER_FAST_DISTURBANCE"]


@dataclass(frozen=True)
class Sinusoids:
    """Per-channel signal y_i(t) = offset_i + Σ_j amplitude_ij sin(frequency_ij t + phase_ij).

    Parameters
    ----------
    offset : sequence of float
        One constant per channel.
    amplitude, frequency, phase : sequence of sequences of float
        (channels, terms); frequency in rad/s, phase in rad.
    """
    offset: tuple
    amplitude: tuple
    frequency: tuple
    phase: tuple = None

    def __post_init__(self):
        off = np.asarray(self.offset, dtype=float)
        if off.ndim != 1:
            raise ValueError(f"Sinusoids.offset={self.offset!r}: must be 1-D (one per channel)")
        arrays = {}
        for name in ("amplitude", "frequency", "phase"):
            raw = getattr(self, name)
            arr = np.zeros_like(np.asarray(self.amplitude, dtype=float)) if raw is None else \
                np.asarray(raw, dtype=float)
            if arr.ndim != 2 or arr.shape[0] != off.size:
                raise ValueError(f"Sinusoids.{name}={raw!r}: must be (channels={off.size}, terms)")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"Sinusoids.{name}={raw!r}: must be finite")
            arrays[name] = arr
        if not np.all(np.isfinite(off)):
            raise ValueError(f"Sinusoids.offset={self.offset!r}: must be finite")
        if len({a.shape for a in arrays.values()}) != 1:
            raise ValueError("Sinusoids: amplitude, frequency and phase must have the same shape")
        object.__setattr__(self, "offset", tuple(off.tolist()))
        for name, arr in arrays.items():
            object.__setattr__(self, name, tuple(map(tuple, arr.tolist())))

    def arrays(self, scale=1.0):
        """(offset, amplitude, frequency, phase) as float arrays, offset and amplitude scaled."""
        return (scale * np.array(self.offset), scale * np.array(self.amplitude),
                np.array(self.frequency), np.array(self.phase))

    def evaluate(self, t, scale=1.0):
        """Value and rate at the times ``t`` (array): two arrays (channels, len(t))."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return _sinusoid_series(t, *self.arrays(scale))


@njit(**COMPILE)
def _sinusoid_series(t, offset, amplitude, frequency, phase):
    value, rate = np.empty((t.size, offset.size)), np.empty((t.size, offset.size))
    for k in range(t.size):
        sinusoid_value(t[k], offset, amplitude, frequency, phase, value[k])
        sinusoid_rate(t[k], offset, amplitude, frequency, phase, rate[k])
    return value.T, rate.T


#: §5 commands (deg): α_d = 2 sin 0.5t - 10 cos 0.2t, β_d = 2, μ_d = 5.
PAPER_COMMAND = Sinusoids(offset=(0.0, 2.0, 5.0),
                          amplitude=((2.0, -10.0), (0.0, 0.0), (0.0, 0.0)),
                          frequency=((0.5, 0.2), (0.0, 0.0), (0.0, 0.0)),
                          phase=((0.0, np.pi / 2), (0.0, 0.0), (0.0, 0.0)))
#: Eq. (40), read in deg/s (``nsv_model.md``).
PAPER_SLOW_DISTURBANCE = Sinusoids(offset=(0.25, 0.4, 0.15), amplitude=((1.0,), (2.0,), (1.5,)),
                                   frequency=((0.5,), (0.2,), (0.5,)))
#: Eq. (41), N·m.
PAPER_FAST_DISTURBANCE = Sinusoids(offset=(1.5e4, 4e4, 4e4),
                                   amplitude=((1.5e5,), (2e5,), (2e5,)),
                                   frequency=((2.0,), (2.0,), (2.0,)))


@dataclass(frozen=True)
class Scenario:
    """The §5 flight case as data (defaults: the paper's case).

    Parameters
    ----------
    initial_state_deg : sequence of 6 float
        α0, β0, μ0 (deg) and p0, q0, r0 (deg/s); |β0| < 90°.
    eps_F, eps_M, inertia_scale : float
        Uncertainty of the simulated vehicle (``nsv_model.md``); the paper's
        case is ε_F = ε_M = +0.10.
    command : Sinusoids
        α_d, β_d, μ_d in degrees.
    slow_disturbance : Sinusoids
        d_s of (40) in deg/s.
    fast_disturbance : Sinusoids
        d_f of (41) in N·m.
    disturbance_scale : float
        Factor (>= 0) on both disturbances (0 = none).
    T, dt : float
        Horizon (s, paper note 7: 30 s) and fixed step (s).
    method : {"euler", "rk4"}
        Integrator.  Euler by default: with sign() switching a higher order
        buys no accuracy, and the tuned gains were chosen with it.
    """
    initial_state_deg: tuple = (2.0, 1.0, 0.0, 0.0, 0.0, 0.0)
    eps_F: float = 0.1
    eps_M: float = 0.1
    inertia_scale: float = 1.0
    command: Sinusoids = PAPER_COMMAND
    slow_disturbance: Sinusoids = PAPER_SLOW_DISTURBANCE
    fast_disturbance: Sinusoids = PAPER_FAST_DISTURBANCE
    disturbance_scale: float = 1.0
    T: float = 30.0
    dt: float = 1e-3
    method: str = "euler"

    def __post_init__(self):
        x0 = tuple(float(v) for v in np.asarray(self.initial_state_deg, dtype=float).ravel())
        if len(x0) != 6:
            raise ValueError(f"Scenario.initial_state_deg={self.initial_state_deg!r}: "
                             "must hold 6 values (α, β, μ in deg; p, q, r in deg/s)")
        for v in x0:
            _check_finite("Scenario.initial_state_deg", v)
        if abs(x0[1]) >= 90.0:
            raise ValueError(f"Scenario.initial_state_deg: β0={x0[1]!r}°: |β0| must be < 90° "
                             "(G_s is singular at |β| = 90°)")
        object.__setattr__(self, "initial_state_deg", x0)
        Vehicle(eps_F=self.eps_F, eps_M=self.eps_M, inertia_scale=self.inertia_scale)
        for name in ("command", "slow_disturbance", "fast_disturbance"):
            value = getattr(self, name)
            if not isinstance(value, Sinusoids) or len(value.offset) != 3:
                raise ValueError(f"Scenario.{name}={value!r}: must be a 3-channel Sinusoids")
        _check_nonnegative("Scenario.disturbance_scale", self.disturbance_scale)
        _check_positive("Scenario.T", self.T)
        _check_positive("Scenario.dt", self.dt)
        if self.dt > self.T:
            raise ValueError(f"Scenario.dt={self.dt!r}: must be <= T={self.T!r}")
        if self.method not in METHODS:
            raise ValueError(f"Scenario.method={self.method!r}: must be one of {METHODS}")

    @property
    def vehicle(self):
        """The simulated ("true") :class:`Vehicle`."""
        return Vehicle(eps_F=self.eps_F, eps_M=self.eps_M, inertia_scale=self.inertia_scale)

    @property
    def timepts(self):
        """The fixed-step time grid 0, dt, ..., T."""
        return time_grid(self.T, self.dt)

    @property
    def initial_state(self):
        """Plant initial state in SI (rad, rad/s)."""
        return np.radians(self.initial_state_deg)

    def replace(self, **changes):
        """A copy with some fields changed (validated again)."""
        return Scenario(**{**{f.name: getattr(self, f.name) for f in fields(self)}, **changes})


def scenario_inputs(scenario, timepts=None):
    """Input array of :func:`nsvctl.nsv_cascade` (12, len(t)) in SI units.

    Rows: α_d, β_d, μ_d (rad); their rates (rad/s); d_s (rad/s); d_f (N·m).
    """
    t = scenario.timepts if timepts is None else np.asarray(timepts, dtype=float)
    cmd, dcmd = scenario.command.evaluate(t)
    d_s, _ = scenario.slow_disturbance.evaluate(t, scenario.disturbance_scale)
    d_f, _ = scenario.fast_disturbance.evaluate(t, scenario.disturbance_scale)
    return np.vstack([np.radians(cmd), np.radians(dcmd), np.radians(d_s), d_f])


def response_signals(response, names):
    """Signals of a `TimeResponseData` by output or input name, as a (len(names), N) array."""
    labels = list(response.output_labels) + list(response.input_labels)
    data = np.vstack([np.atleast_2d(np.asarray(response.outputs, dtype=float)),
                      np.atleast_2d(np.asarray(response.inputs, dtype=float))])
    missing = [name for name in names if name not in labels]
    if missing:
        raise ValueError(f"response: has no signal {missing} (signals: {labels})")
    return data[[labels.index(name) for name in names]]


def true_disturbance(response, vehicle):
    """The compound disturbances D_s, D_f of (1)-(2) along a cascade response.

    D = ẋ(true vehicle) - F(x; nominal) - G(x; nominal) u, i.e. what the
    observers (28)-(30) and (34)-(36) estimate: D_s = ΔF_s + d_s (rad/s) and
    D_f = ΔF_f + J⁻¹ d_f + ΔG_f M_c (rad/s²).

    Returns
    -------
    D_s, D_f : ndarray
        Arrays (3, len(t)).
    """
    x = response_signals(response, ("alpha", "beta", "mu", "p", "q", "r"))
    moments = response_signals(response, ("l_ctrl", "m_ctrl", "n_ctrl"))
    d_s = response_signals(response, [f"d_s[{i}]" for i in range(3)])
    d_f = response_signals(response, [f"d_f[{i}]" for i in range(3)])
    rows = [np.ascontiguousarray(a.T) for a in (x, moments, d_s, d_f)]
    D = _compound_disturbance_series(*rows, vehicle.constants(), vehicle.nominal.constants())
    return D[:3], D[3:]


@njit(**COMPILE)
def _compound_disturbance_series(x, moments, d_s, d_f, true_c, nom_c):
    """D = ẋ(true) - F(x; nominal) - G(x; nominal) u at every sample (rows of x)."""
    G_f = fast_gain(nom_c)
    D = np.empty((6, x.shape[0]))
    for k in range(x.shape[0]):
        dx = plant_derivative(x[k], moments[k], d_s[k], d_f[k], true_c)
        Om, om = x[k, :3], x[k, 3:]
        D[:3, k] = model_residual(dx[:3], slow_drift(Om, nom_c), matvec(slow_gain(Om), om))
        D[3:, k] = model_residual(dx[3:], fast_drift(om, nom_c), matvec(G_f, moments[k]))
    return D


def _rms(x, axis=-1):
    return np.sqrt(np.mean(np.square(x), axis=axis))


def _after(response, t_skip):
    late = response.time >= t_skip
    if not late.any():
        raise ValueError(f"t_skip={t_skip!r}: leaves no samples (the run ends at "
                         f"t = {response.time[-1]:g} s)")
    return late


def tracking_metrics(response, moment_limits, t_skip=5.0):
    """Tracking and control-effort metrics of any attitude response.

    Works on every response whose signals include ``alpha, beta, mu``, the
    commands ``alpha_d, beta_d, mu_d``, the applied moments ``l_ctrl, m_ctrl,
    n_ctrl`` and the unsaturated commands ``v_M[0..2]`` (TSM cascade or a
    baseline controller).

    Parameters
    ----------
    response : control.TimeResponseData
    moment_limits : SaturationLimits
        Moment saturation levels (N·m).
    t_skip : float
        Tracking metrics use t >= t_skip (s).

    Returns
    -------
    dict
        ``{angle}_rms_deg``, ``{angle}_max_deg`` (tracking error after
        t_skip), ``{moment}_peak_pos_Nm`` / ``_peak_neg_Nm``,
        ``{moment}_sat_fraction`` (fraction of samples with v_M outside the
        limits) and ``finite``.
    """
    late = _after(response, t_skip)
    out = {}
    err = np.degrees(response_signals(response, ("alpha", "beta", "mu"))
                     - response_signals(response, ("alpha_d", "beta_d", "mu_d")))
    for i, name in enumerate(("alpha", "beta", "mu")):
        out[f"{name}_rms_deg"] = float(_rms(err[i, late]))
        out[f"{name}_max_deg"] = float(np.max(np.abs(err[i, late])))
    moments = response_signals(response, ("l_ctrl", "m_ctrl", "n_ctrl"))
    v_M = response_signals(response, [f"v_M[{i}]" for i in range(3)])
    upper, lower = moment_limits.arrays(3)
    for i, name in enumerate(("l_ctrl", "m_ctrl", "n_ctrl")):
        out[f"{name}_peak_pos_Nm"] = float(np.max(moments[i]))
        out[f"{name}_peak_neg_Nm"] = float(np.min(moments[i]))
        out[f"{name}_sat_fraction"] = float(np.mean((v_M[i] > upper[i]) | (v_M[i] < lower[i])))
    out["finite"] = bool(np.all(np.isfinite(response.outputs)))
    return out


def observer_metrics(response, scenario, t_skip=5.0):
    """Estimation error of both TSMDOs (filtered D̂) against the true D, after t_skip.

    Returns
    -------
    dict
        ``D_s[i]_rms_err``, ``D_f[i]_rms_err`` (RMS of D - D̂, SI units) and
        ``..._rel_err`` (the same over the peak |D_i| after t_skip).
    """
    late = _after(response, t_skip)
    out = {}
    D_s, D_f = true_disturbance(response, scenario.vehicle)
    for tag, D in (("s", D_s), ("f", D_f)):
        Dhat = response_signals(response, [f"Dhat_{tag}[{i}]" for i in range(3)])
        for i in range(3):
            e = _rms(D[i, late] - Dhat[i, late])
            amp = np.max(np.abs(D[i, late]))
            out[f"D_{tag}[{i}]_rms_err"] = float(e)
            out[f"D_{tag}[{i}]_rel_err"] = float(e / amp) if amp > 0 else float("nan")
    return out


def cascade_metrics(response, scenario, options=None, t_skip=5.0):
    """All metrics of the paper study: :func:`tracking_metrics` and :func:`observer_metrics`."""
    options = CascadeOptions() if options is None else options
    return {**tracking_metrics(response, options.moment_limits, t_skip),
            **observer_metrics(response, scenario, t_skip)}


drop_stale_cache(_compound_disturbance_series, [kernels, plant])
