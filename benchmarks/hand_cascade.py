"""The §5 scenario cascade as a minimal hand-written numba loop, the limit of the compiled tiers.

:func:`hand_cascade` runs the loop that ``nsvctl.studies.study.simulate_cascade(Scenario(...))``
runs (tuned gains, default :class:`~nsvctl.blocks.params.CascadeOptions`, the paper's vehicle
flown by its moments, forward Euler) with nsvctl's own kernels for every equation
(:mod:`nsvctl.blocks.kernels`, the plant's functions of :mod:`nsvctl.vehicles.nsv`, the metric
accumulator :func:`nsvctl.studies.metrics.accumulate`); only the wiring, the evaluation order
and the integrator are written here, on plain local arrays.  Its numbers come from the
scenario, gain and option objects (:func:`cascade_numbers`).

It shares what a minimal loop of these equations shares, and no more:

* the attitude trigonometry (:func:`attitude_trig`) once per evaluation, read by the
  controller's F_s and G_s and by the true plant's F_s;
* the state-independent model values once per run: the controller's G_f = J⁻¹ and its
  row norms;
* the controller's model values F_s, G_s, F_f once per evaluation, read by the observers,
  auxiliary systems and laws;
* the true plant (1)-(2) once per evaluation (:func:`plant_derivative`): its ẋ integrates
  the plant and gives the true compound disturbance D = ẋ - F - G u
  (:func:`~nsvctl.blocks.kernels.model_residual`) against the controller's F, G.

Sharing more changed nothing measurable: the true plant's G_s ω taken from the
controller's G_s and its J⁻¹ made once per run, written out by hand, ran at 1.07 µs per
step against 1.05 µs for this loop (interleaved medians, load 9): the true J⁻¹ is a
constant of the run, which the compiler can hoist, and the rest is a few multiplications.

``benchmarks/bench_compile.py`` times it against the fused and linked tiers,
``benchmarks/hand_levers.py`` with each of the shared values above computed again;
``tests/test_hand_cascade.py`` checks that it agrees with the fused tier to round-off
(:data:`AGREEMENT`).  That agreement
checks the wiring (which signal goes where, the evaluation order, the integrator), not the
equations: both loops call the same kernels and the same accumulator
(``tests/test_independent.py`` checks those against independent derivations).
"""

import numpy as np
from numba import njit

from nsvctl.blocks.kernels import (
    observer_injection,
    observer_estimate,
    observer_state_derivative,
    auxiliary_damping,
    auxiliary_derivative,
    sliding_variable,
    tsm_law_sum,
    tsm_control,
    saturate,
    first_order_filter_derivative,
    matvec,
    row_norms,
    model_residual,
    sinusoid_value,
    sinusoid_rate,
)
from nsvctl.studies.metrics import (
    TRACKING_SIGNALS,
    OBSERVER_SIGNALS,
    metric_settings,
    new_accumulators,
    finalize,
)
from nsvctl.studies.metrics import accumulate
from nsvctl.blocks.params import CascadeOptions, cascade_gains
from nsvctl.vehicles.nsv import (
    Vehicle,
    attitude_trig,
    slow_drift,
    slow_gain,
    fast_drift,
    fast_gain,
    plant_derivative,
    PLANT_WORK_ROWS,
)

__all__ = [
    "cascade_numbers",
    "hand_cascade",
    "run_hand_cascade",
    "NSTATES",
    "NRECORDED",
    "METRIC_SIGNALS",
    "AGREEMENT",
]

#: States of the cascade, in the compiled loop's order: plant (6), z_s, D̂_s, ξ_s, ω_d,
#: z_f, D̂_f, ξ_f (3 each).
NSTATES = 27
#: Signals :func:`hand_cascade` records per step: the scenario loop's 72 outputs, then the
#: states (what ``simulate_cascade`` records by default, in its order).
NRECORDED = 72 + NSTATES
#: The signals the metric accumulator reads, in its order (all of them, in the hand loop's
#: metric row).
METRIC_SIGNALS = TRACKING_SIGNALS + OBSERVER_SIGNALS
_NMETRIC = len(METRIC_SIGNALS)
_NSIGNALS = 84  # floats of a step's signals (hand_cascade's local array)
#: How closely the hand loop agrees with the fused tier: the largest difference of a recorded
#: signal over a run, relative to the signal's largest |value|, and of a metric, relative.
#: Both loops evaluate the same kernels in the same order, so they agree to the last bit
#: unless the compiler orders a sum differently in one of them; 1e-12 leaves room for such
#: round-off (a few ulps, grown over thousands of steps) and is far below any wiring error
#: (a signal read one step late, a wrong sign, a missing term move a signal by 1e-4 or more).
AGREEMENT = 1e-12


def _loop_gains(loop_gains, n=3):
    o, a, law = loop_gains.observer, loop_gains.auxiliary, loop_gains.law
    return (
        o.vector("K", n),
        o.vector("Lambda", n),
        o.vector("Gamma", n),
        float(o.p),
        float(o.q),
        a.vector("M", n),
        a.vector("W", n),
        a.vector("theta", n),
        float(a.p),
        float(a.q),
        law.vector("B", n),
        law.vector("L", n),
        float(law.p),
        float(law.q),
    )


def cascade_numbers(scenario, gains="tuned", options=None):
    """The numbers of :func:`hand_cascade` for a scenario, from its objects.

    Parameters
    ----------
    scenario : nsvctl.studies.scenario.Scenario
        The paper's vehicle, forward Euler.
    gains : str or CascadeGains
    options : CascadeOptions, optional
        The default Δ reading (``"saturation"``), the D̂ filter on (``tau_d > 0``) and
        actuation by moments: the cascade this loop wires.

    Returns
    -------
    tuple
        ``(true constants, nominal constants, slow-loop gains, fast-loop gains,
        rate limits, moment limits, (tau_d, tau_c, phi), sources)``, ``sources`` the
        (offset, amplitude, frequency, phase, scale) of the commands, d_s and d_f.
    """
    options = CascadeOptions() if options is None else options
    vehicle = scenario.vehicle
    if not isinstance(vehicle, Vehicle) or scenario.method != "euler":
        raise ValueError(
            f"scenario={scenario!r}: the hand loop flies the paper's vehicle with forward Euler"
        )
    if options.delta != "saturation" or options.tau_d <= 0 or options.actuation != "moments":
        raise ValueError(
            f"options={options!r}: the hand loop wires delta='saturation', "
            "tau_d > 0 and actuation='moments'"
        )
    gains = cascade_gains(gains)
    rad = np.radians(1.0)  # the scenario's signals in deg
    sources = tuple(
        (*signal.arrays(), scale)
        for signal, scale in (
            (scenario.command, rad),
            (scenario.slow_disturbance, rad * scenario.disturbance_scale),
            (scenario.fast_disturbance, scenario.disturbance_scale),
        )
    )
    return (
        vehicle.constants(),
        vehicle.design_model().constants(),
        _loop_gains(gains.slow),
        _loop_gains(gains.fast),
        options.rate_limits.arrays(3),
        options.moment_limits.arrays(3),
        (float(options.tau_d), float(options.tau_c), float(options.phi)),
        sources,
    )


@njit(inline="always")
def _put(row, at, values):
    for i in range(values.size):
        row[at + i] = values[i]


@njit(inline="always")
def _source(t, signal, value, rate):
    offset, amplitude, frequency, phase, scale = signal
    sinusoid_value(t, offset, amplitude, frequency, phase, value)
    for i in range(value.size):
        value[i] *= scale
    if rate.size:
        sinusoid_rate(t, offset, amplitude, frequency, phase, rate)
        for i in range(rate.size):
            rate[i] *= scale


@njit(inline="always")
def _tsm_controller(
    x, z, dhat, xi, yd, dyd, F, G, gnorm, gains, phi, injection, raw, damping, s, law_sum, v, solve
):
    """One loop's controller at x: TSMDO (9)-(11) (its injection and raw D̂), the auxiliary
    system's damping (16), the sliding variable (19) and the law (21), v = -G⁻¹(...)."""
    K, Lam, Gam, p0, q0, M, W, theta, p1, q1, B, L, p2, q2 = gains
    for i in range(3):
        injection[i] = observer_injection(z[i] - x[i], F[i], K[i], Lam[i], Gam[i], p0, q0, phi)
        raw[i] = observer_estimate(injection[i], F[i])
        damping[i] = auxiliary_damping(xi[i], gnorm[i], M[i], W[i], theta[i], p1, q1, phi)
        s[i] = sliding_variable(z[i], yd[i], xi[i])
        law_sum[i] = tsm_law_sum(F[i], dyd[i], dhat[i], damping[i], s[i], B[i], L[i], p2, q2)
    tsm_control(G, law_sum, v, solve)


@njit(cache=True, error_model="numpy")
def hand_cascade(T, dt, x, numbers, rec, acc, mp):
    """Forward Euler (step ``dt``) of the §5 cascade over the grid ``T`` from the state
    ``x`` (:data:`NSTATES`), which ends at the last grid point.

    ``numbers``: :func:`cascade_numbers`.  ``rec`` (len(T), :data:`NRECORDED`) gets
    the signals of every step when it has rows; the metrics of every step are added
    to ``acc`` by :func:`nsvctl.studies.metrics.accumulate` (``mp``: the positions in its row
    of :data:`METRIC_SIGNALS` and its settings) when it is not empty.
    """
    dx, v, matrices = np.zeros(x.size), np.empty(_NSIGNALS), np.empty((3, 3, 3))
    plant_work, metric_row = np.empty((PLANT_WORK_ROWS, 3)), np.empty(_NMETRIC)
    true_c, c, slow, fast, rate_limits, moment_limits, lags, sources = numbers
    (rate_up, rate_lo), (moment_up, moment_lo) = rate_limits, moment_limits
    tau_d, tau_c, phi = lags
    record = rec.shape[0] > 0
    # the states (views of x) and their derivatives
    plant, Omega, omega, dplant = x[0:6], x[0:3], x[3:6], dx[0:6]
    z_s, dhat_s, xi_s, omega_d = x[6:9], x[9:12], x[12:15], x[15:18]
    z_f, dhat_f, xi_f = x[18:21], x[21:24], x[24:27]
    # every other signal of a step: 3 channels each, then D (6)
    cmd, dcmd, d_s, d_f, no_rate = v[0:3], v[3:6], v[6:9], v[9:12], v[0:0]
    F_s, F_f, gnorm_s, gnorm_f = v[12:15], v[15:18], v[18:21], v[21:24]
    G_omega, G_M, law_sum, deficit = v[24:27], v[27:30], v[30:33], v[33:36]
    inj_s, raw_s, damp_s, s_s = v[36:39], v[39:42], v[42:45], v[45:48]
    inj_f, raw_f, damp_f, s_f = v[48:51], v[51:54], v[54:57], v[57:60]
    v_omega, omega_c, domega_d = v[60:63], v[63:66], v[66:69]
    v_M, moments, G_deficit, D = v[69:72], v[72:75], v[75:78], v[78:84]
    G_s, G_f, solve = matrices[0], matrices[1], matrices[2]
    recorded = (
        plant,
        moments,
        v_omega,
        omega_c,
        omega_d,
        domega_d,
        v_M,
        z_s,
        dhat_s,
        raw_s,
        xi_s,
        s_s,
        z_f,
        dhat_f,
        raw_f,
        xi_f,
        s_f,
        cmd,
        dcmd,
        d_s,
        d_f,
        D,
        x,
    )
    metric = (Omega, cmd, moments, v_M, D, dhat_s, dhat_f)
    # once per run: what does not depend on the state (the controller's G_f = J⁻¹, its row
    # norms)
    fast_gain(c, G_f)
    row_norms(G_f, gnorm_f)
    for k in range(T.size):
        t = T[k]
        _source(t, sources[0], cmd, dcmd)
        _source(t, sources[1], d_s, no_rate)
        _source(t, sources[2], d_f, no_rate)
        # the controller's model, once
        trig = attitude_trig(Omega)
        slow_drift(Omega, c, F_s, trig)
        slow_gain(Omega, G_s, trig)
        fast_drift(omega, c, F_f)
        row_norms(G_s, gnorm_s)
        # attitude loop: TSMDO (28)-(30), auxiliary system (31), law (32)-(33)
        _tsm_controller(
            Omega,
            z_s,
            dhat_s,
            xi_s,
            cmd,
            dcmd,
            F_s,
            G_s,
            gnorm_s,
            slow,
            phi,
            inj_s,
            raw_s,
            damp_s,
            s_s,
            law_sum,
            v_omega,
            solve,
        )
        # rate saturation, command filter
        for i in range(3):
            omega_c[i] = saturate(v_omega[i], rate_up[i], rate_lo[i])
            domega_d[i] = first_order_filter_derivative(omega_c[i], omega_d[i], tau_c)
        # rate loop: TSMDO (34)-(36), auxiliary system (37), law (38)-(39)
        _tsm_controller(
            omega,
            z_f,
            dhat_f,
            xi_f,
            omega_d,
            domega_d,
            F_f,
            G_f,
            gnorm_f,
            fast,
            phi,
            inj_f,
            raw_f,
            damp_f,
            s_f,
            law_sum,
            v_M,
            solve,
        )
        for i in range(3):
            moments[i] = saturate(v_M[i], moment_up[i], moment_lo[i])  # (7)
        # the true plant (1)-(2), once: its derivative, and the true D against the model
        plant_derivative(plant, moments, d_s, d_f, true_c, dplant, plant_work, trig)
        matvec(G_s, omega, G_omega)
        matvec(G_f, moments, G_M)
        for i in range(3):
            D[i] = model_residual(dplant[i], F_s[i], G_omega[i])
            D[3 + i] = model_residual(dplant[3 + i], F_f[i], G_M[i])
        if record:
            row, at = rec[k], 0
            for signal in recorded:
                _put(row, at, signal)
                at += signal.size
        if acc.size:
            at = 0
            for signal in metric:
                _put(metric_row, at, signal)
                at += signal.size
            accumulate(acc, t, metric_row, mp)
        if k == T.size - 1:
            break
        # the controller's states
        for i in range(3):
            dx[6 + i] = observer_state_derivative(inj_s[i], G_omega[i])
            dx[9 + i] = first_order_filter_derivative(raw_s[i], dhat_s[i], tau_d)
            dx[15 + i] = domega_d[i]
            dx[18 + i] = observer_state_derivative(inj_f[i], G_M[i])
            dx[21 + i] = first_order_filter_derivative(raw_f[i], dhat_f[i], tau_d)
            deficit[i] = omega_c[i] - v_omega[i]  # Δω = sat(v_ω) - v_ω
        matvec(G_s, deficit, G_deficit)
        for i in range(3):
            dx[12 + i] = auxiliary_derivative(damp_s[i], G_deficit[i])
            deficit[i] = moments[i] - v_M[i]  # ΔM = sat(v_M) - v_M
        matvec(G_f, deficit, G_deficit)
        for i in range(3):
            dx[24 + i] = auxiliary_derivative(damp_f[i], G_deficit[i])
        for i in range(x.size):
            x[i] += dt * dx[i]
    return x


def run_hand_cascade(
    scenario, gains="tuned", options=None, *, record=True, metrics=False, t_skip=5.0
):
    """One run of :func:`hand_cascade` on ``scenario`` (from z(0) = x(0), everything
    else at zero, as :func:`nsvctl.studies.study.cascade_initial_state`).

    Returns
    -------
    rec : ndarray (:data:`NRECORDED`, len(t))
        The recorded signals (no columns unless ``record``).
    metrics : dict
        :data:`nsvctl.studies.metrics.KEYS` of the run (empty unless ``metrics``).
    """
    options = CascadeOptions() if options is None else options
    numbers = cascade_numbers(scenario, gains, options)
    t = scenario.timepts
    x0 = scenario.initial_state
    x = np.zeros(NSTATES)
    x[0:6], x[6:9], x[18:21] = x0, x0[0:3], x0[3:6]
    rec = np.empty((t.size if record else 0, NRECORDED))
    acc = new_accumulators(1)[0] if metrics else np.zeros(0)
    mp = (np.arange(_NMETRIC, dtype=np.int64), metric_settings(options.moment_limits, t_skip))
    hand_cascade(t, float(np.mean(np.diff(t))), x, numbers, rec, acc, mp)
    found = finalize(acc[None, :]) if metrics else {}
    return rec.T, {k: (bool(v[0]) if k == "finite" else float(v[0])) for k, v in found.items()}
