"""A small standard library of compiled blocks for the loops around the paper's controller.

Actuators with position and rate limits, a static gain and state feedback, an
integrator, a summing junction, a seeded noise source and a sum-of-sinusoids
source; every one a :class:`~nsvctl.engine.system.CompiledSystem` whose numbers are
parameters (``"<block name>.<param>"`` in ``params=``), so loops built with
them run compiled.

Examples
--------
A second-order fin actuator between the cascade's moment saturation and the
plant is ``second_order_actuator(3, wn=60.0, zeta=0.7, position=(lo, hi),
rate=r, inputs="M_cmd", outputs={"y": moments, "rate": "M_rate"})`` (see
``examples/custom_loop.py``).
"""

import numpy as np
from numba import njit

from ..engine import methods
from ..engine.registry import FunctionTable
from .paper import _check_n, _generic, _signals, signal_names, lag_max_step
from ..engine.compiled import BLOCK_JIT, COMPILE, matrix_view
from .kernels import saturate, first_order_filter_derivative, sinusoid_value, sinusoid_rate
from .params import SaturationLimits
from ..validate import check_finite, check_positive

__all__ = [
    "gain",
    "state_feedback",
    "integrator",
    "summing_junction",
    "first_order_actuator",
    "second_order_actuator",
    "noise_source",
    "sinusoid_source",
    "gaussian_sample",
    "servo_max_step",
]


def _limits(name, value, n):
    """(lower, upper) arrays of n channels from a SaturationLimits or a (lower, upper) pair."""
    if isinstance(value, SaturationLimits):
        upper, lower = value.arrays(n)
        return lower, upper
    try:
        lower, upper = (np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy() for v in value)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name}={value!r}: must be a (lower, upper) pair (scalars or n "
            "values each) or a SaturationLimits"
        ) from None
    if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper)) and np.all(lower < upper)):
        raise ValueError(f"{name}={value!r}: needs finite lower < upper on every channel")
    return lower, upper


def _rate(name, value, n):
    rate = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    if not np.all(np.isfinite(rate)) or np.any(rate <= 0):
        raise ValueError(f"{name}={value!r}: must be > 0 and finite (one value or n values)")
    return rate


def gain(K, *, inputs=None, outputs=None, params=None, name=None):
    """Static gain y = K u (parameter ``K``, a matrix).

    Parameters
    ----------
    K : array_like (m, n) or float
        Gain matrix (a float: a 1 × 1 gain).
    inputs, outputs : str or list of str
        Names of u (n) and y (m).
    name : str

    Returns
    -------
    CompiledSystem
        Static.
    """
    K = np.atleast_2d(np.asarray(K, dtype=float))
    if K.ndim != 2 or not np.all(np.isfinite(K)):
        raise ValueError(f"K={K!r}: must be a finite matrix")
    m, n = K.shape
    input_names = signal_names(
        n if inputs is None else inputs, n, "inputs", prefix="u", single=True
    )
    output_names = signal_names(
        m if outputs is None else outputs, m, "outputs", prefix="y", single=True
    )

    return _generic(
        None,
        gain_output,
        inputs=input_names,
        outputs=output_names,
        params={"K": K},
        name=name,
        user_params=params,
    )


def state_feedback(K, *, x0=None, u0=None, inputs=None, outputs=None, params=None, name=None):
    """State feedback u = u0 - K (x - x0) (parameters ``K``, ``x0``, ``u0``).

    Parameters
    ----------
    K : array_like (m, n)
        Feedback gain (e.g. from `control.lqr`).
    x0, u0 : array_like, optional
        Operating point (default zeros).
    inputs, outputs : str or list of str
        Names of x (n) and u (m).
    name : str

    Returns
    -------
    CompiledSystem
        Static.
    """
    K = np.atleast_2d(np.asarray(K, dtype=float))
    m, n = K.shape
    x0 = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float)
    u0 = np.zeros(m) if u0 is None else np.asarray(u0, dtype=float)
    if x0.shape != (n,) or u0.shape != (m,):
        raise ValueError(f"x0 {x0.shape}, u0 {u0.shape}: must be ({n},) and ({m},) for K {K.shape}")
    input_names = signal_names(
        n if inputs is None else inputs, n, "inputs", prefix="x", single=True
    )
    output_names = signal_names(
        m if outputs is None else outputs, m, "outputs", prefix="u", single=True
    )
    return _generic(
        None,
        state_feedback_output,
        inputs=input_names,
        outputs=output_names,
        params={"K": K, "x0": x0, "u0": u0},
        name=name,
        user_params=params,
    )


def integrator(n, *, inputs="u", outputs="y", states=None, params=None, name=None):
    """Integrator ẏ = u per channel (states and outputs y).

    Parameters
    ----------
    n : int
        Number of channels (>= 1).
    inputs, outputs : str or list of str, optional
        Signal names: a prefix (``"u"`` gives ``u[0]``, ...) or n names.
    states : str or list of str, optional
        Names of the states (default: those of the outputs).
    params : dict, optional
        Parameter values by name, as python-control's ``params=`` (the block has none
        of its own).
    name : str, optional
        The block's name.

    Returns
    -------
    CompiledSystem
        States and outputs y.
    """
    n = _check_n(n)
    input_names = signal_names(inputs, n, "inputs", prefix="u")
    output_names = signal_names(outputs, n, "outputs", prefix="y")

    return _generic(
        integrator_update,
        None,
        inputs=input_names,
        outputs=output_names,
        states=output_names,
        name=name,
        user_params=params,
        user_states=states,
        feedthrough=False,
    )


def summing_junction(n, signs, *, inputs=None, outputs="y", params=None, name=None):
    """y = Σ_k sign_k u_k over ``len(signs)`` input vectors of n channels (parameter ``signs``).

    Parameters
    ----------
    n : int
        Channels per input vector.
    signs : sequence of float
        One weight per input vector (e.g. ``(1, -1)`` for a difference).
    inputs : list of (str or list of str), optional
        One spec per input vector (default ``u0``, ``u1``, ...).
    outputs : str or list of str
    name : str

    Returns
    -------
    CompiledSystem
        Static.
    """
    n = _check_n(n)
    signs = np.asarray(signs, dtype=float)
    if signs.ndim != 1 or signs.size < 1 or not np.all(np.isfinite(signs)):
        raise ValueError(f"signs={signs!r}: must be one finite weight per input vector")
    k = signs.size
    specs = [f"u{j}" for j in range(k)] if inputs is None else list(inputs)
    if len(specs) != k:
        raise ValueError(f"inputs={inputs!r}: must give {k} input vectors (one per sign)")
    input_names = [s for j, spec in enumerate(specs) for s in signal_names(spec, n, f"inputs[{j}]")]
    output_names = signal_names(outputs, n, "outputs", prefix="y")

    return _generic(
        None,
        sum_output,
        inputs=input_names,
        outputs=output_names,
        params={"signs": signs},
        name=name,
        user_params=params,
    )


def first_order_actuator(
    n, tau, position, rate, *, inputs="u_cmd", outputs="y", states=None, params=None, name=None
):
    """First-order actuator with position and rate limits.

    ẏ = clip((clip(u, lower, upper) - y) / τ, -rate, rate): the command is
    clipped to the position limits and the slew to the rate limit, so a run
    that starts inside the limits stays inside them.

    Parameters
    ----------
    n : int
    tau : float or sequence
        Time constant (s, > 0): parameter ``tau``.
    position : (lower, upper) or SaturationLimits
        Position limits: parameters ``lower``, ``upper``.
    rate : float or sequence
        Rate limit (> 0, units of y per s): parameter ``rate``.
    inputs, outputs : str or list of str
        Names of the command and of the position (also the state).
    name : str

    Returns
    -------
    CompiledSystem
        States and outputs the positions.
    """
    n = _check_n(n)
    tau = _rate("tau", tau, n)
    lower, upper = _limits("position", position, n)
    rate = _rate("rate", rate, n)
    input_names = signal_names(inputs, n, "inputs", prefix="u")
    output_names = signal_names(outputs, n, "outputs", prefix="y")

    return _generic(
        lag_actuator_update,
        None,
        inputs=input_names,
        outputs=output_names,
        states=output_names,
        params={"tau": tau, "rate": rate, "lower": lower, "upper": upper},
        name=name,
        user_params=params,
        user_states=states,
        feedthrough=False,
        max_step=lambda method, p: lag_max_step(method, p["tau"]),
    )


def second_order_actuator(
    n,
    wn,
    zeta,
    position,
    rate,
    *,
    inputs="u_cmd",
    outputs=None,
    states=None,
    params=None,
    name=None,
):
    """Second-order actuator with position and rate limits (a fin servo).

    States δ (position) and δ̇ (rate):  d/dt δ̇ = ω_n² (clip(u) - δ) - 2 ζ ω_n δ̇,
    d/dt δ = clip(δ̇, ±rate), zero when δ is at a position limit and moving out;
    the outputs are the position clipped to its limits and the rate the
    position actually moves with, so neither ever exceeds its limit.

    Parameters
    ----------
    n : int
    wn, zeta : float or sequence
        Natural frequency (rad/s) and damping ratio (> 0): parameters ``wn``,
        ``zeta``.
    position : (lower, upper) or SaturationLimits
        Parameters ``lower``, ``upper``.
    rate : float or sequence
        Rate limit (> 0): parameter ``rate``.
    inputs : str or list of str
        Names of the command.
    outputs : dict or list, optional
        Groups ``y`` (position, default ``"y"``) and ``rate`` (default
        ``"y_rate"``); states ``<y>`` and ``<y>_dot``.
    name : str

    Returns
    -------
    CompiledSystem
        States δ, δ̇; outputs the clipped position then the rate it moves with.
    """
    n = _check_n(n)
    wn, zeta, rate = _rate("wn", wn, n), _rate("zeta", zeta, n), _rate("rate", rate, n)
    lower, upper = _limits("position", position, n)
    input_names = signal_names(inputs, n, "inputs", prefix="u")
    output_names, named = _signals("outputs", outputs, [("y", "y"), ("rate", "y_rate")], n)
    own_states = named["y"] + [f"{s}_dot" for s in named["y"]]
    return _generic(
        servo_update,
        servo_output,
        inputs=input_names,
        outputs=output_names,
        states=own_states,
        params={"wn": wn, "zeta": zeta, "rate": rate, "lower": lower, "upper": upper},
        name=name,
        user_params=params,
        user_states=states,
        feedthrough=False,
        max_step=lambda method, p: servo_max_step(method, p["wn"], p["zeta"]),
    )


def servo_max_step(method, wn, zeta):
    """The largest stable fixed step of ``method`` for the linear part of
    :func:`second_order_actuator`: eigenvalues λ = ω_n (-ζ ± √(ζ² - 1)).

    The step at which |R(λ dt)| < 1 for both λ, R the method's stability
    polynomial (:func:`nsvctl.engine.methods.max_stable_step`).

    Parameters
    ----------
    method : str
        A fixed-step method (``"euler"``, ``"heun"``, ``"rk4"``).
    wn, zeta : float or array_like
        Natural frequencies (rad/s) and damping ratios of the servos.

    Returns
    -------
    float
        The step (s).
    """
    steps = []
    for w, z in zip(np.atleast_1d(wn), np.atleast_1d(zeta)):
        lam = w * (-z + np.sqrt(complex(z * z - 1.0)) * np.array([1.0, -1.0]))
        steps.append(methods.max_stable_step(methods.method(method), lam))
    return float(min(steps))


@njit(**COMPILE)
def _splitmix64(z):
    z = z + np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit(**COMPILE)
def gaussian_sample(seed, channel, k):
    """A standard normal number that depends only on (seed, channel, k): counter-based
    (splitmix64 hashing, Box–Muller), so every path and every RK4 stage sees the same
    noise at the same time.

    Parameters
    ----------
    seed : int
        The source's seed.
    channel : int
        The channel.
    k : int
        The index of the sample in time.

    Returns
    -------
    float
    """
    key = _splitmix64(np.uint64(seed) * np.uint64(0x100000001B3) + np.uint64(channel))
    a = _splitmix64(key ^ np.uint64(k))
    b = _splitmix64(a)
    u1 = ((a >> np.uint64(11)) + np.uint64(1)) * (1.0 / 9007199254740993.0)
    u2 = (b >> np.uint64(11)) * (1.0 / 9007199254740992.0)
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)


def noise_source(n, std, sample_time, seed, *, outputs="noise", params=None, name=None):
    """Seeded Gaussian noise, held over each sample: y_i(t) = σ_i N(seed, i, ⌊t / T_s⌋).

    Parameters
    ----------
    n : int
    std : float or sequence
        Standard deviation σ per channel (>= 0): parameter ``std``.
    sample_time : float
        T_s (s, > 0): parameter ``sample_time``; use the simulation step or a
        multiple of it.
    seed : int
        Seed (0 <= seed < 2**53): parameter ``seed``, so a batch can draw
        other noise per case.
    outputs : str or list of str
    name : str

    Returns
    -------
    CompiledSystem
        Static, no inputs.
    """
    n = _check_n(n)
    std = np.broadcast_to(np.asarray(std, dtype=float), (n,)).copy()
    if not np.all(np.isfinite(std)) or np.any(std < 0):
        raise ValueError(f"std={std!r}: must be >= 0 and finite")
    check_positive("sample_time", sample_time)
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or not 0 <= seed < 2**53:
        raise ValueError(f"seed={seed!r}: must be an integer in [0, 2**53)")
    output_names = signal_names(outputs, n, "outputs", prefix="y")

    return _generic(
        None,
        noise_output,
        inputs=[],
        outputs=output_names,
        params={"std": std, "sample_time": float(sample_time), "seed": float(seed)},
        name=name,
        user_params=params,
    )


def sinusoid_source(
    offset,
    amplitude,
    frequency,
    phase=None,
    *,
    scale=1.0,
    outputs="y",
    rates=None,
    params=None,
    name=None,
):
    """y_i(t) = scale (offset_i + Σ_j A_ij sin(w_ij t + φ_ij)) and, optionally, ẏ_i(t).

    Parameters
    ----------
    offset : sequence (n,)
    amplitude, frequency, phase : array_like (n, m)
        Parameters ``offset``, ``amplitude``, ``frequency`` (rad/s) and
        ``phase`` (rad); ``phase`` defaults to zeros.
    scale : float
        Factor on the value and the rate (e.g. ``np.pi / 180`` for degrees):
        parameter ``scale``.
    outputs : str or list of str
        Names of y.
    rates : str or list of str, optional
        Names of ẏ (no rate outputs if None).
    name : str

    Returns
    -------
    CompiledSystem
        Static, no inputs; outputs y (then ẏ with ``rates``).
    """
    offset = np.atleast_1d(np.asarray(offset, dtype=float))
    amplitude = np.atleast_2d(np.asarray(amplitude, dtype=float))
    frequency = np.atleast_2d(np.asarray(frequency, dtype=float))
    phase = np.zeros_like(amplitude) if phase is None else np.atleast_2d(np.asarray(phase, float))
    n, m = amplitude.shape
    if offset.shape != (n,) or frequency.shape != (n, m) or phase.shape != (n, m):
        raise ValueError(
            f"sinusoid_source: offset {offset.shape}, amplitude {amplitude.shape}, "
            f"frequency {frequency.shape}, phase {phase.shape} must be (n,) and "
            "(n, m)"
        )
    for label, a in (
        ("offset", offset),
        ("amplitude", amplitude),
        ("frequency", frequency),
        ("phase", phase),
    ):
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{label}={a!r}: must be finite")
    check_finite("scale", scale)
    output_names = signal_names(outputs, n, "outputs", prefix="y")
    with_rate = rates is not None
    if with_rate:
        output_names += signal_names(rates, n, "rates")
    return _generic(
        None,
        sinusoid_output,
        inputs=[],
        outputs=output_names,
        work=n,
        params={
            "offset": offset,
            "amplitude": amplitude,
            "frequency": frequency,
            "phase": phase,
            "scale": float(scale),
        },
        name=name,
        user_params=params,
    )


# ------------------------------------------------------------------ block functions
# Each binds nothing: sizes from its arrays, numbers from p (see nsvctl.blocks.functions).


@njit(**BLOCK_JIT)
def gain_output(t, x, u, p, y):
    """y = K u, K (m × n) row by row in p."""
    m, n = y.size, u.size
    for i in range(m):
        total = 0.0
        for j in range(n):
            total += p[i * n + j] * u[j]
        y[i] = total


@njit(**BLOCK_JIT)
def state_feedback_output(t, x, u, p, y):
    """u = u0 - K (x - x0); p = [K | x0 | u0]."""
    m, n = y.size, u.size
    i_x0, i_u0 = m * n, m * n + n
    for i in range(m):
        total = p[i_u0 + i]
        for j in range(n):
            total -= p[i * n + j] * (u[j] - p[i_x0 + j])
        y[i] = total


@njit(**BLOCK_JIT)
def integrator_update(t, x, u, p, dx):
    """ẏ = u."""
    for i in range(x.size):
        dx[i] = u[i]


@njit(**BLOCK_JIT)
def sum_output(t, x, u, p, y):
    """y = Σ_k sign_k u_k; p = the signs."""
    n, k = y.size, p.size
    for i in range(n):
        total = 0.0
        for j in range(k):
            total += p[j] * u[j * n + i]
        y[i] = total


@njit(**BLOCK_JIT)
def lag_actuator_update(t, x, u, p, dx):
    """ẏ = clip((clip(u, lower, upper) - y)/τ, ±rate); p = [τ | rate | lower | upper]."""
    n = x.size
    for i in range(n):
        command = saturate(u[i], p[3 * n + i], p[2 * n + i])
        slew = first_order_filter_derivative(command, x[i], p[i])
        dx[i] = saturate(slew, p[n + i], -p[n + i])


@njit(**BLOCK_JIT)
def _servo_slew(x, p, i, n):
    """The rate the position moves with: δ̇ clipped, zero at a limit moving out."""
    v = saturate(x[n + i], p[2 * n + i], -p[2 * n + i])
    if (x[i] >= p[4 * n + i] and v > 0.0) or (x[i] <= p[3 * n + i] and v < 0.0):
        return 0.0
    return v


@njit(**BLOCK_JIT)
def servo_update(t, x, u, p, dx):
    """The servo's δ̇ and δ̈; states [δ | δ̇]; p = [ω_n | ζ | rate | lower | upper]."""
    n = x.size // 2
    for i in range(n):
        command = saturate(u[i], p[4 * n + i], p[3 * n + i])
        w = p[i]
        dx[i] = _servo_slew(x, p, i, n)
        dx[n + i] = w * w * (command - x[i]) - 2.0 * p[n + i] * w * x[n + i]


@njit(**BLOCK_JIT)
def servo_output(t, x, u, p, y):
    """The servo's position, clipped, and the rate it moves with."""
    n = x.size // 2
    for i in range(n):
        y[i] = saturate(x[i], p[4 * n + i], p[3 * n + i])
        y[n + i] = _servo_slew(x, p, i, n)


@njit(**BLOCK_JIT)
def noise_output(t, x, u, p, y):
    """y_i = σ_i N(seed, i, ⌊t / T_s⌋); p = [σ | T_s | seed]."""
    n = y.size
    k = np.int64(np.floor(t / p[n] + 1e-9))
    for i in range(n):
        y[i] = p[i] * gaussian_sample(np.int64(p[n + 1]), i, k)


@njit(**BLOCK_JIT)
def sinusoid_output(t, x, u, p, work, y):
    """y = scale (offset + Σ_j A sin(w t + φ)) (and ẏ when y has 2n entries);
    p = [offset (n) | A | w | φ (n × m each) | scale]; work n floats."""
    n = work.size
    m = (p.size - n - 1) // (3 * n)
    i_a, i_w, i_p, i_s = n, n + n * m, n + 2 * n * m, n + 3 * n * m
    A = matrix_view(p[i_a:], n, m)
    w = matrix_view(p[i_w:], n, m)
    ph = matrix_view(p[i_p:], n, m)
    sinusoid_value(t, p[0:n], A, w, ph, work)
    for i in range(n):
        y[i] = p[i_s] * work[i]
    if y.size == 2 * n:
        sinusoid_rate(t, p[0:n], A, w, ph, work)
        for i in range(n):
            y[n + i] = p[i_s] * work[i]


LIBRARY_BLOCKS = FunctionTable(
    __name__,
    (
        gain_output,
        state_feedback_output,
        integrator_update,
        sum_output,
        lag_actuator_update,
        servo_update,
        servo_output,
        noise_output,
        sinusoid_output,
    ),
    (0.7, 0.5, 0.5, 0.5, 0.6, 0.5, 0.6, 0.5, 1.3),
)
"""The library's block functions, each compiled on its own the first time a
loop calls it (:class:`~nsvctl.engine.registry.FunctionTable`); the estimates are each
function's compile CPU seconds."""
