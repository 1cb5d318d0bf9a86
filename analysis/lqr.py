"""LQR baselines for the NSV attitude loop, designed on the linearized plant.

The design (:func:`design_lqr`) is python-control's servo pattern
(``create_statefbk_iosystem`` with ``feedfwd_pattern='trajgen'`` and
``integral_action``)::

    v = u_d - K_x (x - x_d) - K_i e,    ė = Ω - Ω_d  (+ anti-windup term)

with K = [K_x, K_i] from `control.lqr` on the nominal linear model augmented
with the integrals e of the attitude errors, and Q, R by Bryson's rule
(:class:`BrysonWeights`).  The reference (x_d, u_d) comes from the same linear
model: the rates that make the linear attitude dynamics follow (Ω_d, Ω̇_d),
and the moments that hold those rates (:func:`lqr_reference`).

The controller is one `NonlinearIOSystem` (:func:`lqr_controller`; without
anti-windup it equals ``create_statefbk_iosystem``'s controller, which has no
place for the saturation deficit in its integrator) that writes
the unsaturated command ``v_M[0..2]``; :func:`lqr_loop` closes it around the
*nonlinear* plant through :func:`nsvctl.saturation`, with the same twelve
inputs as :func:`nsvctl.nsv_cascade`.  The anti-windup variant adds
back-calculation, ė = Ω - Ω_d - K_i⁻¹ (sat(v) - v) / T_t: the integrators
are pulled back so that v returns to the saturation level with time constant
T_t instead of winding up.

A baseline's settings (:class:`BrysonWeights`, :class:`LQRBaseline`) are data of
:mod:`nsvctl.blocks.lqr_weights`, which gains files read and write; they are importable from
here too.  :func:`design_baseline` designs a baseline, :func:`baseline_loop` closes it around a
vehicle.
"""

from dataclasses import dataclass

import numpy as np
import control

from numba import njit

from nsvctl import CascadeOptions, Vehicle
from nsvctl.blocks.paper import _block
from nsvctl.engine.compiled import COMPILE, matrix_view
from nsvctl.blocks.kernels import saturate, matvec
from nsvctl.vehicles.effectors import plant_side
from nsvctl.blocks.loops import initial_state
from nsvctl.vehicles.cascade import (
    COMMAND_NAMES,
    COMMAND_RATE_NAMES,
    CASCADE_INPUTS,
    vehicle_outputs,
    plant_state_values,
)
from nsvctl.vehicles.nsv import STATE_NAMES, MOMENT_NAMES
from nsvctl.studies.scenario import Scenario, scenario_loop, tracking_metrics
from nsvctl.engine.simulate import simulate, SimulationDiverged
from nsvctl.blocks.lqr_weights import (
    TRACKING_AXES,
    WEIGHT_AXES,
    BrysonWeights,
    LQRBaseline,
    axis_values,
    per_axis,
)
from nsvctl.validate import check_positive

from .choices import BASELINE_SETTINGS
from .linear import LinearModel, controllability, linear_models, linearize_trim
from .trim import resolve, trim_winged_cone

__all__ = [
    "BrysonWeights",
    "WEIGHT_AXES",
    "TRACKING_AXES",
    "per_axis",
    "axis_values",
    "LQRDesign",
    "LQRBaseline",
    "BASELINES",
    "design_lqr",
    "lqr_reference",
    "reference_kernel",
    "command_kernel",
    "integrator_kernel",
    "lqr_controller",
    "lqr_blocks",
    "lqr_loop",
    "simulate_lqr",
    "baseline_of",
    "design_baseline",
    "baseline_loop",
    "tune_lqr",
    "winged_cone_model",
    "INTEGRAL_NAMES",
]

INTEGRAL_NAMES = [f"e_int[{i}]" for i in range(3)]
"""The states of the LQR controller: the integrals of the attitude errors."""


@dataclass(frozen=True)
class LQRDesign:
    """An LQR servo designed on a linear model.

    Attributes
    ----------
    model : nsvctl.analysis.linear.LinearModel
        The nominal linear model (trim and A, B).
    weights : BrysonWeights
    Q, R : ndarray
        The weights used, SI units.
    K : ndarray, shape (3, 9)
        Gain on [x - x_d, e_int]: ``K[:, :6]`` = K_x, ``K[:, 6:]`` = K_i.
    closed_loop_eigenvalues : ndarray
        Eigenvalues of the augmented linear loop (1/s).
    N_x, N_u : ndarray, shapes (6, 6) and (3, 6)
        Feedforward of :func:`lqr_reference`: x_d - x* = N_x [Ω_d - Ω*; Ω̇_d],
        u_d - u* = N_u [Ω_d - Ω*; Ω̇_d].
    """

    model: LinearModel
    weights: BrysonWeights
    Q: np.ndarray
    R: np.ndarray
    K: np.ndarray
    closed_loop_eigenvalues: np.ndarray
    N_x: np.ndarray
    N_u: np.ndarray


def design_lqr(weights=None, model=None, options=None):
    """LQR with integral action on the attitude errors (`control.lqr`).

    Parameters
    ----------
    weights : BrysonWeights, optional
        Default ``BrysonWeights()``.
    model : nsvctl.analysis.linear.LinearModel, optional
        Default: the nominal vehicle trimmed at the §5 commands' means
        (α = 0, β = 2°, μ = 5°); the controller knows only the nominal model.
    options : nsvctl.CascadeOptions, optional
        Moment saturation levels (for R).

    Returns
    -------
    LQRDesign
    """
    weights = BrysonWeights() if weights is None else weights
    if not isinstance(weights, BrysonWeights):
        raise ValueError(f"weights={weights!r}: must be a BrysonWeights")
    options = resolve("options", options, CascadeOptions)
    model = (
        linear_models(vehicles={"nominal": Vehicle()}, options=options)["nominal"]
        if model is None
        else model
    )
    if not isinstance(model, LinearModel):
        raise ValueError(f"model={model!r}: must be an nsvctl.analysis.linear.LinearModel")
    # Solve the Riccati equation in Bryson units (x = S x̃, u = M ũ: Q̃ = I, R̃ = I); in
    # SI, B ~ 1e-7 and R ~ 1e-12 make scipy's CARE solver fail as ill-conditioned.
    S, M = weights.sizes(options.moment_limits)
    A, B = model.system.A, model.system.B[:, :3]
    A_s = A * S[:6] / S[:6, None]
    B_s = B * M / S[:6, None]
    integral = np.hstack([np.eye(3), np.zeros((3, 3))]) * S[:6] / S[6:, None]
    K_s, _, eigenvalues = control.lqr(
        control.ss(A_s, B_s, np.eye(6), 0), np.eye(9), np.eye(3), integral_action=integral
    )
    Q, R = weights.matrices(options.moment_limits)
    K = np.asarray(K_s) * M[:, None] / S
    G = np.linalg.inv(A[:3, 3:])  # the linearized G_s: rates from attitude rates
    N_x = np.block([[np.eye(3), np.zeros((3, 3))], [-G @ A[:3, :3], G]])
    N_u = -np.linalg.solve(B[3:], A[3:] @ N_x)
    return LQRDesign(model, weights, Q, R, K, np.asarray(eigenvalues), N_x, N_u)


@njit(**COMPILE, inline="always")
def reference_kernel(command, command_rate, x_trim, u_trim, N_x, N_u, x_d, u_d, r):
    """x_d = x* + N_x [Ω_d - Ω*; Ω̇_d], u_d = u* + N_u [Ω_d - Ω*; Ω̇_d], written into
    ``x_d`` (6,) and ``u_d`` (3,); ``r`` (6,) is scratch.

    Parameters
    ----------
    command, command_rate : ndarray (3,)
        Ω_d (rad) and Ω̇_d (rad/s).
    x_trim : ndarray (6,)
        The trim state x*.
    u_trim : ndarray (3,)
        The trim moments u* (N·m).
    N_x : ndarray (6, 6)
        The feedforward of the states.
    N_u : ndarray (3, 6)
        The feedforward of the moments.
    x_d : ndarray (6,)
        Written: the reference state.
    u_d : ndarray (3,)
        Written: the reference moments.
    r : ndarray (6,)
        Scratch.
    """
    for i in range(3):
        r[i], r[3 + i] = command[i] - x_trim[i], command_rate[i]
    matvec(N_x, r, x_d)
    matvec(N_u, r, u_d)
    for i in range(6):
        x_d[i] += x_trim[i]
    for i in range(3):
        u_d[i] += u_trim[i]


@njit(**COMPILE, inline="always")
def command_kernel(K, x, x_d, u_d, e_int, v):
    """The servo law v = u_d - K_x (x - x_d) - K_i e_int (unsaturated moments, N·m), into ``v``.

    Parameters
    ----------
    K : ndarray (3, 9)
        The gains [K_x K_i].
    x, x_d : ndarray (6,)
        The state and its reference.
    u_d : ndarray (3,)
        The reference moments (N·m).
    e_int : ndarray (3,)
        The integrals of the attitude errors.
    v : ndarray (3,)
        Written: the moments.
    """
    for i in range(3):
        total = u_d[i]
        for j in range(6):
            total -= K[i, j] * (x[j] - x_d[j])
        for j in range(3):
            total -= K[i, 6 + j] * e_int[j]
        v[i] = total


@njit(**COMPILE, inline="always")
def integrator_kernel(x, x_d, deficit, aw_gain, de):
    """ė = Ω - Ω_d + aw_gain (sat(v) - v): integral action with back-calculation
    (``aw_gain`` = -K_i⁻¹ / T_t, or zeros for no anti-windup), into ``de``.

    Parameters
    ----------
    x, x_d : ndarray (6,)
        The state and its reference (the first three: Ω, Ω_d).
    deficit : ndarray (3,)
        sat(v) - v (N·m).
    aw_gain : ndarray (3, 3)
        The back-calculation gain.
    de : ndarray (3,)
        Written: ė.
    """
    for i in range(3):
        total = x[i] - x_d[i]
        for j in range(3):
            total += aw_gain[i, j] * deficit[j]
        de[i] = total


def lqr_reference(design, command, command_rate):
    """Reference state and moment (x_d, u_d) from the linear model.

    With the trim (x*, u*) and the blocks of A = [[A_ΩΩ, A_Ωω], [A_ωΩ, A_ωω]],
    B = [0; B_ω]:  δΩ_d = Ω_d - Ω*,  δω_d = A_Ωω⁻¹ (Ω̇_d - A_ΩΩ δΩ_d),
    u_d = u* - B_ω⁻¹ (A_ωΩ δΩ_d + A_ωω δω_d)  (ω̇_d is not fed forward), i.e.
    the linear model follows Ω̇_d with the rates held (``design.N_x``,
    ``design.N_u``; :func:`reference_kernel`).

    Parameters
    ----------
    design : LQRDesign
    command, command_rate : array_like, shape (3,)
        Ω_d (rad) and Ω̇_d (rad/s).

    Returns
    -------
    x_d : ndarray, shape (6,)
    u_d : ndarray, shape (3,)
    """
    point = design.model.point
    x_d, u_d = np.empty(6), np.empty(3)
    reference_kernel(
        np.asarray(command, dtype=float),
        np.asarray(command_rate, dtype=float),
        np.asarray(point.state, dtype=float),
        np.asarray(point.moments, dtype=float),
        np.ascontiguousarray(design.N_x),
        np.ascontiguousarray(design.N_u),
        x_d,
        u_d,
        np.empty(6),
    )
    return x_d, u_d


def lqr_controller(
    design, *, tracking_time=None, options=None, measured=False, name="lqr_controller"
):
    """The LQR servo as a compiled `NonlinearIOSystem`.

    Parameters
    ----------
    design : LQRDesign
    tracking_time : float, sequence of 3 floats or None
        Back-calculation time constant T_t (s) of the anti-windup, one or one
        per moment l, m, n (the deficit of moment j is fed back over T_t[j]);
        ``None`` for plain integral action (the integrators wind up in
        saturation).
    options : nsvctl.CascadeOptions, optional
        Moment saturation levels the anti-windup compares v with.
    measured : bool
        The anti-windup deficit is the applied moment minus v (inputs
        ``l_ctrl, m_ctrl, n_ctrl``), as when surfaces make the moment, instead
        of sat(v) - v.
    name : str
        System name.

    Returns
    -------
    nsvctl.engine.system.CompiledSystem
        Inputs ``alpha_d, beta_d, mu_d`` (rad), ``dalpha_d, dbeta_d, dmu_d``
        (rad/s), the measured state ``alpha .. r`` (and with ``measured`` the
        applied moments); states
        ``e_int[0..2]`` (rad·s); outputs ``v_M[0..2]`` (N·m, before the
        saturation) and ``e_int[0..2]``.  Parameters ``K`` (3, 9), ``N_x``,
        ``N_u``, ``x_trim``, ``u_trim``, ``aw_gain`` (3, 3), ``upper``,
        ``lower``.
    """
    if not isinstance(design, LQRDesign):
        raise ValueError(f"design={design!r}: must be an LQRDesign")
    options = resolve("options", options, CascadeOptions)
    upper, lower = options.moment_limits.arrays(3)
    if tracking_time is None:
        aw_gain = np.zeros((3, 3))
    else:
        times = np.array(axis_values(per_axis("tracking_time", tracking_time)))
        aw_gain = -np.linalg.inv(design.K[:, 6:]) / times  # column j: moment j's deficit
    point = design.model.point
    params = {
        "K": design.K,
        "N_x": design.N_x,
        "N_u": design.N_u,
        "x_trim": point.state,
        "u_trim": point.moments,
        "aw_gain": aw_gain,
        "upper": upper,
        "lower": lower,
    }
    layout, offset = {}, 0
    for key, value in params.items():
        layout[key] = offset
        offset += np.size(value)
    iK, iNx, iNu, ixt, iut, iaw, iup, ilo = layout.values()

    def make(jit):
        @jit
        def reference(u, p, work):
            x_d, u_d = work[0:6], work[6:9]
            reference_kernel(
                u[0:3],
                u[3:6],
                p[ixt : ixt + 6],
                p[iut : iut + 3],
                matrix_view(p[iNx:], 6, 6),
                matrix_view(p[iNu:], 3, 6),
                x_d,
                u_d,
                work[9:15],
            )
            return x_d, u_d

        def output(t, e_int, u, p, work, y):
            x_d, u_d = reference(u, p, work)
            v = work[15:18]
            command_kernel(matrix_view(p[iK:], 3, 9), u[6:12], x_d, u_d, e_int, v)
            for i in range(3):
                y[i], y[3 + i] = v[i], e_int[i]

        def update(t, e_int, u, p, work, de):  # after output: x_d, v in work
            x_d, v, deficit = work[0:6], work[15:18], work[18:21]
            for i in range(3):
                applied = u[12 + i] if measured else saturate(v[i], p[iup + i], p[ilo + i])
                deficit[i] = applied - v[i]
            integrator_kernel(u[6:12], x_d, deficit, matrix_view(p[iaw:], 3, 3), de)

        return update, output

    return _block(
        make,
        [],
        name=name,
        states=INTEGRAL_NAMES,
        inputs=COMMAND_NAMES
        + COMMAND_RATE_NAMES
        + list(STATE_NAMES)
        + (list(MOMENT_NAMES) if measured else []),
        outputs=[f"v_M[{i}]" for i in range(3)] + INTEGRAL_NAMES,
        params=params,
        work=21,
        update_after_output=True,
    )


def lqr_blocks(design, vehicle=None, *, tracking_time=None, options=None):
    """The blocks of :func:`lqr_loop`, not yet connected: the plant side of
    :func:`nsvctl.vehicles.effectors.plant_side` (plant and moment saturation, or allocation and
    surfaces) and the controller.

    Parameters
    ----------
    design : LQRDesign
        The controller's design.
    vehicle : Vehicle or WingedCone, optional
        The simulated vehicle (default: the §5 NSV).
    tracking_time : float or sequence of 3 float, optional
        T_t of the anti-windup (s); none by default.
    options : CascadeOptions, optional

    Returns
    -------
    list of control.InputOutputSystem
        The plant side's blocks, then the controller.
    """
    options = resolve("options", options, CascadeOptions)
    vehicle = Vehicle() if vehicle is None else vehicle
    plant_blocks, delta = plant_side(vehicle, options)
    return plant_blocks + [
        lqr_controller(
            design, tracking_time=tracking_time, options=options, measured=delta == "measured"
        )
    ]


def lqr_loop(design, vehicle=None, *, tracking_time=None, options=None, name="lqr_loop"):
    """The LQR servo around the nonlinear plant through the moment saturation.

    Parameters
    ----------
    design : LQRDesign
    vehicle : nsvctl.Vehicle, optional
        Simulated vehicle (default nominal).
    tracking_time : float or None
        Anti-windup time constant (see :func:`lqr_controller`).
    options : nsvctl.CascadeOptions, optional
        Moment saturation levels.
    name : str
        System name.

    Returns
    -------
    control.InterconnectedSystem
        Inputs as :func:`nsvctl.nsv_cascade` (``alpha_d .. dmu_d``,
        ``d_s[0..2]``, ``d_f[0..2]``, same order); outputs ``alpha .. r``,
        ``l_ctrl, m_ctrl, n_ctrl``, ``v_M[0..2]``, ``e_int[0..2]``.  States:
        the plant's, then ``e_int``.  Every block is compiled.
    """
    syslist = lqr_blocks(design, vehicle, tracking_time=tracking_time, options=options)
    outputs = (
        list(STATE_NAMES)
        + list(MOMENT_NAMES)
        + [f"v_M[{i}]" for i in range(3)]
        + INTEGRAL_NAMES
        + vehicle_outputs(syslist)
    )
    return control.interconnect(
        syslist,
        inplist=CASCADE_INPUTS,
        inputs=CASCADE_INPUTS,
        outlist=outputs,
        outputs=outputs,
        name=name,
        check_unused=False,
    )


def design_baseline(baseline, options=None, vehicle=None):
    """The LQR design (:func:`design_lqr`) of a baseline's weights: on the nominal paper
    model, or, for a vehicle with a design condition
    (:attr:`~nsvctl.vehicles.protocol.FlownVehicle.design_point`: a winged cone), on its
    level trim there (:func:`winged_cone_model`).

    Parameters
    ----------
    baseline : str or LQRBaseline
        A key of :data:`BASELINES` or an :class:`LQRBaseline`.
    options : nsvctl.CascadeOptions, optional
        The loop's options (saturation levels for R, actuation).
    vehicle : FlownVehicle, optional
        The vehicle flown (default: the paper's NSV).

    Returns
    -------
    LQRDesign
    """
    baseline = baseline_of(baseline)
    design_point = None if vehicle is None else vehicle.design_point
    model = None if design_point is None else winged_cone_model(vehicle, options)
    return design_lqr(baseline.weights, model=model, options=options)


def baseline_loop(baseline, vehicle=None, options=None, design=None):
    """The closed loop (:func:`lqr_loop`) of a baseline around ``vehicle``.

    Parameters
    ----------
    baseline : str or LQRBaseline
        A key of :data:`BASELINES` or an :class:`LQRBaseline`; its name names the loop.
    vehicle : FlownVehicle, optional
        The vehicle flown (default: the paper's NSV).
    options : nsvctl.CascadeOptions, optional
    design : LQRDesign, optional
        The baseline's :func:`design_baseline` for ``options`` (and the vehicle's design
        condition) if already made, so cases can share it.

    Returns
    -------
    control.InterconnectedSystem
    """
    baseline = baseline_of(baseline)
    design = design_baseline(baseline, options, vehicle) if design is None else design
    return lqr_loop(
        design, vehicle, tracking_time=baseline.tracking_time, options=options, name=baseline.name
    )


BASELINES = {
    name: LQRBaseline(
        name,
        BrysonWeights(**settings["weights"]),
        **{k: v for k, v in settings.items() if k != "weights"},
    )
    for name, settings in BASELINE_SETTINGS.items()
}
"""The two baselines of the comparison, tuned by :func:`tune_lqr` on the §5 case and checked on
the other comparison scenarios (``docs/comparison.md``, "Tuning"); their settings are
:data:`nsvctl.analysis.choices.BASELINE_SETTINGS`."""


def simulate_lqr(
    scenario=None,
    baseline="lqr",
    options=None,
    *,
    engine="auto",
    progress=False,
    design=None,
    **recording,
):
    """Simulate an LQR baseline on a scenario (the scenario's sources close the loop).

    Parameters
    ----------
    scenario : nsvctl.studies.scenario.Scenario, optional
        Default: the paper's §5 case.  Its step and method are used.
    baseline : str or LQRBaseline
        A key of :data:`BASELINES` or an :class:`LQRBaseline`.
    options : nsvctl.CascadeOptions, optional
        Moment saturation levels.
    engine : str
        ``"auto"``, ``"compiled"`` or ``"blocks"``, as in :func:`nsvctl.simulate` (the loop
        is compiled by default).
    progress : bool
        Show a progress bar (python-control path).
    design : LQRDesign, optional
        The baseline's design for ``options`` (:func:`design_baseline`), to
        reuse one design over many cases.
    **recording
        ``record_every``, ``signals``, ``max_bytes`` of :func:`nsvctl.simulate`.

    Returns
    -------
    control.TimeResponseData
        Signals of :func:`lqr_loop` and of :func:`nsvctl.studies.scenario.scenario_loop`
        (commands, disturbances, true D); plant at the scenario's initial
        state, integrators at zero.
    """
    scenario = resolve("scenario", scenario, Scenario)
    loop = scenario_loop(baseline_loop(baseline, scenario.vehicle, options, design), scenario)
    x0 = initial_state(loop, plant_state_values(loop, scenario.initial_state))
    return simulate(
        loop,
        scenario.timepts,
        0.0,
        x0,
        method=scenario.method,
        engine=engine,
        progress=progress,
        **recording,
    )


def winged_cone_model(vehicle, options=None):
    """The linear model an LQR for a winged cone is designed on: its nominal vehicle at the
    design condition (:attr:`~nsvctl.WingedCone.design_vehicle`) trimmed in level flight (:func:`~nsvctl.analysis.trim.trim_winged_cone`, with the loop's
    actuation) and linearized there (:func:`~nsvctl.analysis.linear.linearize_trim`).

    Parameters
    ----------
    vehicle : WingedCone
    options : CascadeOptions, optional
        The loop's options (its actuation).

    Returns
    -------
    LinearModel
    """
    options = resolve("options", options, CascadeOptions)
    point = trim_winged_cone(vehicle.design_vehicle, actuation=options.actuation, options=options)
    system = linearize_trim(point, options=options)
    return LinearModel(point, system, np.linalg.eigvals(system.A), controllability(system, options))


def baseline_of(baseline):
    """The :class:`LQRBaseline` of a key of :data:`BASELINES` (or the baseline itself).

    Parameters
    ----------
    baseline : str or LQRBaseline

    Returns
    -------
    LQRBaseline
    """
    if isinstance(baseline, str):
        if baseline not in BASELINES:
            raise ValueError(
                f"baseline={baseline!r}: must be one of {sorted(BASELINES)} or an LQRBaseline"
            )
        baseline = BASELINES[baseline]
    if not isinstance(baseline, LQRBaseline):
        raise ValueError(f"baseline={baseline!r}: must be an LQRBaseline")
    return baseline


def tune_lqr(
    scenario=None,
    *,
    attitude_deg=(0.05, 0.1, 0.3, 1.0),
    rate_deg=(20.0,),
    integral_time=(0.3, 1.0, 10.0, 100.0),
    tracking_time=(None,),
    max_pole=50.0,
    options=None,
    t_skip=5.0,
):
    """Grid search of the Bryson sizes (and anti-windup time) on one scenario.

    Each combination whose fastest closed-loop linear pole is within
    ``max_pole`` is simulated on the *nonlinear* loop and scored by the sum of
    the α, β, μ RMS tracking errors after ``t_skip`` (deg).

    Parameters
    ----------
    scenario : nsvctl.studies.scenario.Scenario, optional
        Default: the paper's §5 case (the one the TSM gains were tuned on).
    attitude_deg, rate_deg, integral_time : sequence of float
        Values of the :class:`BrysonWeights` fields to combine.
    tracking_time : sequence of (float or None)
        Anti-windup time constants (``None``: no anti-windup).
    max_pole : float
        Bandwidth bound (rad/s, > 0): designs with a closed-loop eigenvalue
        |λ| > max_pole are not simulated (status ``"too fast"``).
    options : nsvctl.CascadeOptions, optional
    t_skip : float
        Start of the scored window (s).

    Returns
    -------
    list of dict
        One per combination, best first: the four settings, ``fastest_pole``
        (rad/s), ``status`` (``"ok"``, ``"diverged"`` or ``"too fast"``),
        ``score`` (``inf`` unless ok) and the
        :func:`nsvctl.studies.scenario.tracking_metrics` of the runs that finished.
    """
    scenario = Scenario() if scenario is None else scenario
    options = resolve("options", options, CascadeOptions)
    check_positive("max_pole", max_pole)
    model = linear_models(vehicles={"nominal": Vehicle()}, options=options)["nominal"]
    rows = []
    for weights in (
        BrysonWeights(a, r, i) for a in attitude_deg for r in rate_deg for i in integral_time
    ):
        fastest = float(np.abs(design_lqr(weights, model, options).closed_loop_eigenvalues).max())
        for tt in tracking_time:
            row = {
                "attitude_deg": weights.attitude_deg,
                "rate_deg": weights.rate_deg,
                "integral_time": weights.integral_time,
                "tracking_time": tt,
                "fastest_pole": fastest,
                "status": "too fast",
                "score": float("inf"),
            }
            rows.append(row)
            if fastest > max_pole:
                continue
            try:
                response = simulate_lqr(scenario, LQRBaseline("tuning", weights, tt), options)
            except SimulationDiverged:
                row["status"] = "diverged"
                continue
            metrics = tracking_metrics(response, options.moment_limits, t_skip)
            row.update(
                status="ok",
                score=sum(metrics[f"{a}_rms_deg"] for a in ("alpha", "beta", "mu")),
                **metrics,
            )
    return sorted(rows, key=lambda r: r["score"])
