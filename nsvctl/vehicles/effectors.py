"""Effectors of the winged cone: control allocation, surface servos, the moment produced.

A controller of nsvctl commands three moments v_M (N·m).  On the winged cone
with ``actuation="surfaces"`` they reach the vehicle through

    v_M → control allocation → δ_cmd → servos (position, rate limits) → δ → plant

and the moment the surfaces produce (:func:`surface_moments`, the
controller's effectiveness model at the measured surface positions) is the
applied moment M_c the observers and the auxiliary system see: the auxiliary
system (16) takes Δ = M_produced - v_M (the ``"measured"`` reading), which
generalises the paper's Δ = sat(v) - v.  With ``actuation="moments"`` the
paper's moment saturation stands in for all of it (:func:`plant_side`).

The allocation (``docs/winged_cone.md``) solves, at each evaluation, the
nonlinear least-squares problem

    min over lower <= δ <= upper of  Σ_i (w_i (M_i(δ) - v_i) / M̄_i)²

(each axis's error relative to its command limit M̄_i) by Gauss-Newton steps, each an exact
box-constrained linear least squares over the three surfaces
(:func:`box_least_squares`): a feasible command is reproduced exactly, an
infeasible one degrades to a local least-error moment (the better of the
Gauss-Newton points from the current positions and from zero) with the
saturated surfaces at their limits.
"""

import numpy as np
from numba import njit

from ..engine.registry import FunctionTable
from ..blocks.paper import saturation
from ..engine.compiled import COMPILE
from ..blocks.kernels import linear_solve, saturate
from ..blocks.library import second_order_actuator
from ..blocks.params import CascadeOptions
from .nsv import MOMENT_NAMES
from .protocol import FlownVehicle
from ..engine.system import CompiledSystem
from ..validate import InvalidValue, check_type
from .winged_cone import (
    WingedCone,
    winged_cone_plant,
    SURFACE_NAMES,
    SURFACE_COMMAND_NAMES,
    SURFACE_RATE_NAMES,
    CONDITION_NAMES,
    DIRECT_MOMENT_NAMES,
    winged_cone_update,
    winged_cone_output,
    monitor_output_direct,
    monitor_output_surfaces,
)
from .winged_cone_aero import surface_increments, surface_moment_slopes

__all__ = [
    "box_least_squares",
    "allocate",
    "control_allocation",
    "surface_moment",
    "surface_moments",
    "surface_actuators",
    "plant_side",
    "surface_side",
    "NEWTON_STEPS",
    "ACTIVE_SET_FACES",
    "KKT_TOLERANCE",
    "check_actuation",
]

NEWTON_STEPS = 12
"""Largest number of Gauss-Newton steps of one allocation (it stops when a step moves no
surface by more than 1e-10 deg)."""
_CONVERGED_DEG = 1e-10
ACTIVE_SET_FACES = 6
"""Most faces :func:`box_least_squares` tries by active-set moves (the unconstrained one
included) before it enumerates all 27."""
KKT_TOLERANCE = 1e-10
"""Relative tolerance of the Karush-Kuhn-Tucker certificate of :func:`box_least_squares`."""


@njit(**COMPILE, inline="always")
def _outside(x, lower, upper):
    """-1 if x is below ``lower``, +1 if above ``upper``, 0 if inside (to 1e-12 relative):
    the feasibility test of a face's minimiser."""
    if x < lower - 1e-12 * (1.0 + abs(lower)):
        return -1
    if x > upper + 1e-12 * (1.0 + abs(upper)):
        return 1
    return 0


@njit(**COMPILE, inline="always")
def _face_minimiser(code, A, r, x0, lower, upper, work):
    """The minimiser of ½ dᵀ (H + ρ I) d + gᵀ d (H = AᵀA, g = Aᵀr, ρ the ridge, all in
    ``work`` as :func:`box_least_squares` lays them out) on face ``code`` of the box of
    d = x - x0: variable i is free, at its lower or at its upper bound as the base-3 digit
    i of ``code`` is 0, 1 or 2; one linear solve, into ``work[24:27]``.  Returns
    ½‖A d + r‖², or inf if x0 + d leaves the box (:func:`_outside`)."""
    H, M = work[0:9].reshape((3, 3)), work[9:18].reshape((3, 3))
    g, rhs, d, ridge = work[18:21], work[21:24], work[24:27], work[31]
    status = code
    for i in range(3):
        s = status % 3
        status //= 3
        for j in range(3):
            M[i, j] = (H[i, j] + (ridge if i == j else 0.0)) if s == 0 else (1.0 if i == j else 0.0)
        rhs[i] = -g[i] if s == 0 else (lower[i] - x0[i] if s == 1 else upper[i] - x0[i])
    linear_solve(M, rhs, d, M)
    for i in range(3):
        if _outside(x0[i] + d[i], lower[i], upper[i]) != 0:
            return np.inf
    cost = 0.0
    for k in range(3):
        e = r[k]
        for j in range(3):
            e += A[k, j] * d[j]
        cost += 0.5 * e * e
    return cost


@njit(**COMPILE, inline="always")
def _write_minimiser(x0, lower, upper, d, out):
    """x0 + d, clipped to the box (it may be outside by the feasibility test's 1e-12)."""
    for i in range(3):
        out[i] = saturate(x0[i] + d[i], upper[i], lower[i])


@njit(**COMPILE)
def _enumerate_faces(A, r, x0, lower, upper, out, work):
    """The best of the 27 faces' minimisers (:func:`_face_minimiser`) that are feasible,
    into ``out``; returns its cost.  The unconstrained one first: when it is feasible it
    is the answer."""
    best = np.inf
    for code in range(27):
        cost = _face_minimiser(code, A, r, x0, lower, upper, work)
        if cost < best:
            best = cost
            _write_minimiser(x0, lower, upper, work[24:27], out)
            if code == 0:
                break  # the unconstrained minimiser is feasible
    return best


@njit(**COMPILE)
def _certified_face(A, r, x0, lower, upper, out, work):
    """The face whose minimiser satisfies the Karush-Kuhn-Tucker conditions, found by
    primal-dual active-set moves from the unconstrained face (whose feasible minimiser is
    the answer without a check, as in :func:`_enumerate_faces`), at most
    :data:`ACTIVE_SET_FACES` faces; its minimiser into ``out`` and its cost, or -1.0 (and
    ``out`` untouched) if none of them is certified (see :func:`box_least_squares`)."""
    H, g, d = work[0:9].reshape((3, 3)), work[18:21], work[24:27]
    norms, residual_norm = work[27:30], work[30]
    code = 0
    for _ in range(ACTIVE_SET_FACES):
        cost = _face_minimiser(code, A, r, x0, lower, upper, work)
        if code == 0 and cost < np.inf:
            _write_minimiser(x0, lower, upper, d, out)
            return cost  # as the enumeration: the unconstrained minimiser
        size = residual_norm
        for j in range(3):
            size += norms[j] * abs(d[j])
        following, status, place, certain = 0, code, 1, cost < np.inf
        for i in range(3):
            s = status % 3
            status //= 3
            gradient = g[i]
            for j in range(3):
                gradient += H[i, j] * d[j]
            tolerance = KKT_TOLERANCE * norms[i] * size
            if s == 0:
                side = _outside(x0[i] + d[i], lower[i], upper[i])
                following += place * (1 if side < 0 else (2 if side > 0 else 0))
                certain = certain and abs(gradient) <= tolerance
            elif not (
                lower[i] < upper[i] and (gradient < -tolerance if s == 1 else gradient > tolerance)
            ):
                following += place * s  # else its multiplier has the wrong sign: free it
            place *= 3
        if following == code:
            if not certain:
                return -1.0  # a free gradient above the tolerance, or a held
                # variable the solve's rounding put outside
            _write_minimiser(x0, lower, upper, d, out)
            return cost
        code = following
    return -1.0


@njit(**COMPILE, inline="always")
def _normal_equations(A, r, work):
    """AᵀA, Aᵀr, the column norms of A, ‖r‖ and the ridge ρ = 1e-12 trace(AᵀA)/3 into
    ``work`` as :func:`box_least_squares` lays them out."""
    H, g = work[0:9].reshape((3, 3)), work[18:21]
    ridge, residual = 0.0, 0.0
    for i in range(3):
        g[i] = 0.0
        for k in range(3):
            g[i] += A[k, i] * r[k]
        for j in range(3):
            H[i, j] = 0.0
            for k in range(3):
                H[i, j] += A[k, i] * A[k, j]
        ridge += H[i, i]
        work[27 + i] = np.sqrt(H[i, i])
        residual += r[i] * r[i]
    work[30], work[31] = np.sqrt(residual), ridge * (1e-12 / 3.0)


@njit(**COMPILE)
def box_least_squares(A, r, x0, lower, upper, out, work):
    """min ½‖A (x - x0) + r‖² over lower <= x <= upper, for 3 variables, exactly.

    The minimum of a convex quadratic over a box lies on one face; on each of
    the 27 faces (each variable free, at its lower or at its upper bound) the
    face's minimiser is one linear solve (:func:`_face_minimiser`), of the
    normal equations with a ridge ρ = 1e-12 trace(AᵀA)/3 that keeps a singular
    A solvable.

    Fast path (:func:`_certified_face`): the unconstrained face first (when its
    minimiser is feasible it is the answer, as in the enumeration); then
    primal-dual active-set moves, each to the face that clamps the free
    variables whose minimiser left the box and frees the held ones whose
    multiplier has the wrong sign, at most :data:`ACTIVE_SET_FACES` faces in
    all.  A face is accepted only with a Karush-Kuhn-Tucker certificate: its
    minimiser x = x0 + d is feasible (the enumeration's test, :func:`_outside`)
    and the gradient G = AᵀA d + Aᵀr of the objective has

        G_i >= -tol_i at a lower bound,  G_i <= tol_i at an upper bound,
        |G_i| <= tol_i free,
        tol_i = τ ‖a_i‖ (‖r‖ + Σ_j ‖a_j‖ |d_j|),  τ = :data:`KKT_TOLERANCE`

    (a_i the columns of A; no sign is asked of a variable whose bounds are
    equal).  G_i = a_iᵀ (A d + r), so the bracket bounds |G_i| (Cauchy-Schwarz);
    its rounding errors (forming AᵀA and Aᵀr, the solve's residual) are a few
    ε = 2.2e-16 times it, and τ = 1e-10 is 10⁴-10⁵ times that, so a face that
    meets the conditions is not refused for rounding.  The ridge leaves
    G_i = -ρ d_i on a free variable, at most 1e-12 (trace(AᵀA)/3) / ‖a_i‖² of the
    bracket: a face where it dominates (a column 100 times weaker in ‖a_i‖² than
    the mean) is refused and falls back, as is one whose held variable the
    solve's rounding puts outside the box.  The objective is
    convex, so f(x*) >= f(x) + G·(x* - x) bounds a certified x's excess over the
    minimum by Σ_i tol_i (upper_i - lower_i), a relative τ of the problem's
    scale (‖r‖ + Σ_j ‖a_j‖ |d_j|) Σ_i ‖a_i‖ (upper_i - lower_i): its cost is at most
    the enumeration's plus that.  The face solve is the enumeration's own, so
    a certified face gives the bits the enumeration gives when it picks that
    face.  If no face is certified within the cap, the 27-face enumeration
    (:func:`_enumerate_faces`) gives the answer: the best feasible face, the
    unconstrained one first.

    Parameters
    ----------
    A : ndarray (3, 3)
        Not zero (a zero A makes every face's system singular:
        ``numpy.linalg.LinAlgError``).
    r, x0, lower, upper : ndarray (3,)
        lower <= upper.
    out : ndarray (3,)
        Written with the minimiser.
    work : ndarray (36,)
        Scratch: AᵀA in ``work[0:9]``, a face's system in ``[9:18]``, Aᵀr in
        ``[18:21]``, its right-hand side in ``[21:24]``, its minimiser d in
        ``[24:27]``, the column norms ‖a_i‖ in ``[27:30]``, ‖r‖ in ``[30]``, ρ
        in ``[31]``.

    Returns
    -------
    float
        The minimum ½‖A (x - x0) + r‖².
    """
    _normal_equations(A, r, work)
    cost = _certified_face(A, r, x0, lower, upper, out, work)
    if cost < 0.0:
        cost = _enumerate_faces(A, r, x0, lower, upper, out, work)
    return cost


@njit(**COMPILE, inline="always")
def _moment_error(x, mach, alpha_deg, target, W, inc, res):
    """The weighted errors W (ΔC(x) - target) into ``res``; returns ½ Σ res²."""
    surface_increments(mach, alpha_deg, x[0], x[1], x[2], inc)
    cost = 0.0
    for i in range(3):
        res[i] = W[i] * (inc[3 + i] - target[i])
        cost += 0.5 * res[i] * res[i]
    return cost


@njit(**COMPILE)
def _gauss_newton(x, mach, alpha_deg, target, W, lo, up, work):
    """Damped Gauss-Newton from ``x`` (deg, in place): each step the exact box-constrained
    least squares of the linearized moment model, shortened (halved, at most 6 times)
    until the true error decreases (Armijo, factor 1e-4); it stops after
    :data:`NEWTON_STEPS` or when no surface moves by 1e-10° (an infeasible command, where
    Gauss-Newton converges only linearly, usually takes all the steps).  Returns ½ Σ res²
    at the end."""
    inc, slopes = work[51:57], work[57:66].reshape((3, 3))
    A, res, nxt = work[66:75].reshape((3, 3)), work[75:78], work[78:81]
    trial = work[84:87]
    cost = _moment_error(x, mach, alpha_deg, target, W, inc, res)
    for _ in range(NEWTON_STEPS):
        surface_moment_slopes(mach, alpha_deg, x[0], x[1], x[2], slopes)
        for i in range(3):
            for j in range(3):
                A[i, j] = W[i] * slopes[i, j]
        model = box_least_squares(A, res, x, lo, up, nxt, work[0:36])
        decrease, t, accepted = cost - model, 1.0, False
        for _ in range(7):
            for i in range(3):
                trial[i] = x[i] + t * (nxt[i] - x[i])
            candidate = _moment_error(trial, mach, alpha_deg, target, W, inc, res)
            if candidate <= cost - 1e-4 * t * decrease:
                accepted = True
                break
            t *= 0.5
        step = 0.0
        if accepted:
            for i in range(3):
                step = max(step, abs(trial[i] - x[i]))
                x[i] = trial[i]
            cost = candidate
        else:
            _moment_error(x, mach, alpha_deg, target, W, inc, res)
        if step < _CONVERGED_DEG:
            break
    return cost


@njit(**COMPILE)
def allocate(command, delta, alpha, mach, qbar, geometry, weights, scale, lower, upper, out, work):
    """Surface commands (rad) that produce the commanded moments, or come closest.

    Gauss-Newton (:func:`_gauss_newton`) from the current surface positions;
    when that leaves an error (the command is not feasible), also from zero
    deflection, keeping the better.  The moment model is not convex (the
    rudder's pitching-moment fit is of degree 7), and for an infeasible command
    Gauss-Newton converges only linearly, so the :data:`NEWTON_STEPS` cap can
    stop it before it converges: the result is then the better of the two
    end points, an error never above either starting point's, not necessarily
    a stationary (KKT) point of the constrained problem.

    Parameters
    ----------
    command : ndarray (3,)
        v_M = (l, m, n), N·m.
    delta : ndarray (3,)
        Current surface positions (rad): the first Gauss-Newton point.
    alpha, mach, qbar : float
        Flight condition (rad, -, Pa).
    geometry : ndarray (3,)
        S, b, c̄ of the controller's model.
    weights : ndarray (3,)
        Weights w_i of the roll, pitch and yaw errors.
    scale : ndarray (3,)
        M̄_i, the moment (N·m) each axis's error is measured against (the
        command limits).
    lower, upper : ndarray (3,)
        Position limits (rad).
    out : ndarray (3,)
        Written with δ_cmd (rad).
    work : ndarray (90,)
        Scratch.

    Returns
    -------
    float
        The remaining weighted error ½ Σ (w_i ΔM_i / M̄_i)².
    """
    S, b, cbar = geometry[0], geometry[1], geometry[2]
    qS = qbar * S
    x, lo, up = work[36:39], work[39:42], work[42:45]
    target, W, other = work[45:48], work[48:51], work[81:84]
    for i in range(3):
        arm = cbar if i == 1 else b
        target[i] = command[i] / (qS * arm)  # moment as a coefficient
        W[i] = weights[i] * qS * arm / scale[i]  # coefficient → relative moment
        lo[i], up[i] = np.degrees(lower[i]), np.degrees(upper[i])
        x[i] = saturate(np.degrees(delta[i]), up[i], lo[i])
    alpha_deg = np.degrees(alpha)
    cost = _gauss_newton(x, mach, alpha_deg, target, W, lo, up, work)
    if cost > 1e-24:
        for i in range(3):
            other[i] = saturate(0.0, up[i], lo[i])
        second = _gauss_newton(other, mach, alpha_deg, target, W, lo, up, work)
        if second < cost:
            cost = second
            for i in range(3):
                x[i] = other[i]
    for i in range(3):
        out[i] = np.radians(x[i])
    return cost


def _geometry(vehicle):
    nominal = vehicle.nominal
    return np.array([nominal.S, nominal.b, nominal.cbar])


@njit(error_model=COMPILE["error_model"])
def allocation_output(t, x, u, p, work, y):
    """The output function of :func:`control_allocation`."""
    allocate(u[0:3], u[3:6], u[6], u[7], u[8], p[0:3], p[3:6], p[6:9], p[9:12], p[12:15], y, work)


def control_allocation(
    vehicle, limits, weights=(1.0, 1.0, 1.0), *, command="v_M", name="allocation"
):
    """The control allocation (:func:`allocate`) as a static compiled block.

    Parameters
    ----------
    vehicle : WingedCone
        Its nominal geometry and its surfaces' position limits are used.
    limits : nsvctl.SaturationLimits
        The moment command limits; each axis's error is measured relative to
        the larger of its two levels (parameter ``scale``).
    weights : sequence of 3 float
        Weights (> 0) of the roll, pitch and yaw errors when the command is
        not feasible (parameter ``weights``).
    command : str
        Base name of the moment command (``<command>[0..2]``).
    name : str

    Returns
    -------
    nsvctl.engine.system.CompiledSystem
        Inputs ``<command>[0..2]`` (N·m), the surface positions ``delta_RE, delta_LE,
        delta_R`` (rad), ``alpha`` (rad), ``mach``, ``qbar`` (Pa); outputs the
        commands ``delta_RE_cmd, delta_LE_cmd, delta_R_cmd`` (rad).
    """
    check_type("vehicle", vehicle, WingedCone, "an nsvctl.WingedCone")
    w = np.asarray(weights, dtype=float)
    if w.shape != (3,) or not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise ValueError(f"weights={weights!r}: must be 3 positive numbers (roll, pitch, yaw)")
    lower, upper = vehicle.actuators.position_limits
    m_upper, m_lower = limits.arrays(3)
    params = {
        "geometry": _geometry(vehicle),
        "weights": w,
        "scale": np.maximum(m_upper, -m_lower),
        "lower": lower,
        "upper": upper,
    }

    return CompiledSystem(
        None,
        allocation_output,
        python=(None, allocation_output.py_func),
        name=name,
        inputs=[f"{command}[{i}]" for i in range(3)]
        + list(SURFACE_NAMES)
        + ["alpha"]
        + list(CONDITION_NAMES),
        outputs=list(SURFACE_COMMAND_NAMES),
        params=params,
        work=90,
    )


@njit(**COMPILE, inline="always")
def produced_moments(delta, alpha, mach, qbar, geometry, out, work):
    """The moments (N·m) the surfaces at ``delta`` (rad) produce: q̄ S (b, c̄, b) × the
    fits' moment increments (:func:`~nsvctl.vehicles.winged_cone_aero.surface_increments`)."""
    surface_increments(
        mach,
        np.degrees(alpha),
        np.degrees(delta[0]),
        np.degrees(delta[1]),
        np.degrees(delta[2]),
        work,
    )
    qS = qbar * geometry[0]
    out[0] = qS * geometry[1] * work[3]
    out[1] = qS * geometry[2] * work[4]
    out[2] = qS * geometry[1] * work[5]
    return out


def surface_moment(vehicle, surfaces, alpha):
    """The moment (N·m) the surfaces at ``surfaces`` (rad) make at α (rad) and the vehicle's
    flight condition, by the effectiveness model (:func:`produced_moments`).

    Parameters
    ----------
    vehicle : WingedCone
    surfaces : array_like (3,)
        δ_RE, δ_LE, δ_R (rad).
    alpha : float
        Angle of attack (rad).

    Returns
    -------
    ndarray (3,)
        l, m, n (N·m).
    """
    return produced_moments(
        np.asarray(surfaces, dtype=float),
        alpha,
        vehicle.mach,
        vehicle.dynamic_pressure,
        _geometry(vehicle),
        np.empty(3),
        np.empty(6),
    )


@njit(error_model=COMPILE["error_model"])
def effectiveness_output(t, x, u, p, work, y):
    """The output function of :func:`surface_moments`."""
    produced_moments(u[0:3], u[3], u[4], u[5], p, y, work)


WINGED_CONE_BLOCKS = FunctionTable(
    __name__,
    (
        winged_cone_update,
        winged_cone_output,
        monitor_output_direct,
        monitor_output_surfaces,
        allocation_output,
        effectiveness_output,
    ),
    (6.5, 1.0, 4.9, 0.8, 9.3, 0.8),
)
"""The winged cone's block functions, each compiled on its own the first time a
loop calls it (:class:`~nsvctl.engine.registry.FunctionTable`); the estimates are each
function's compile CPU seconds."""


def surface_moments(vehicle, *, name="effectiveness"):
    """The moment produced by the surfaces, by the controller's effectiveness model.

    Inputs the surface positions (rad), ``alpha``, ``mach``, ``qbar``; outputs
    ``l_ctrl, m_ctrl, n_ctrl`` (N·m): the applied moment M_c the controller's
    observers and auxiliary system take.  Parameter ``geometry`` (S, b, c̄).

    Parameters
    ----------
    vehicle : WingedCone
        The vehicle whose geometry and effectiveness fits the block uses.
    name : str, optional
        The block's name.

    Returns
    -------
    CompiledSystem
        Static.
    """
    check_type("vehicle", vehicle, WingedCone, "an nsvctl.WingedCone")

    return CompiledSystem(
        None,
        effectiveness_output,
        python=(None, effectiveness_output.py_func),
        name=name,
        inputs=list(SURFACE_NAMES) + ["alpha"] + list(CONDITION_NAMES),
        outputs=list(MOMENT_NAMES),
        params={"geometry": _geometry(vehicle)},
        work=6,
    )


def surface_actuators(vehicle, *, name="surface_actuators"):
    """The three servos (:func:`nsvctl.blocks.library.second_order_actuator`) of ``vehicle.actuators``:
    inputs ``delta_*_cmd``, outputs the positions ``delta_RE, delta_LE, delta_R`` and rates
    ``delta_*_rate`` (rad, rad/s), never beyond their limits.

    Parameters
    ----------
    vehicle : WingedCone
        The vehicle whose ``actuators`` (natural frequency, damping, position and rate
        limits) the servos have.
    name : str, optional
        The block's name.

    Returns
    -------
    CompiledSystem
    """
    act = vehicle.actuators
    return second_order_actuator(
        3,
        act.wn,
        act.zeta,
        act.position_limits,
        act.rate_limits,
        inputs=list(SURFACE_COMMAND_NAMES),
        outputs={"y": list(SURFACE_NAMES), "rate": list(SURFACE_RATE_NAMES)},
        name=name,
    )


def check_actuation(options, vehicle):
    """Refuse an actuation the vehicle cannot fly (one not in its
    :attr:`~nsvctl.vehicles.protocol.FlownVehicle.actuations`: ``"surfaces"`` needs a
    :class:`~nsvctl.vehicles.winged_cone.WingedCone`); returns ``options``.

    Parameters
    ----------
    options : CascadeOptions
    vehicle : Vehicle or WingedCone

    Returns
    -------
    CascadeOptions

    Raises
    ------
    nsvctl.validate.InvalidValue
        ``CascadeOptions.actuation='surfaces': needs a WingedCone vehicle ...``.
    """
    check_type(
        "vehicle",
        vehicle,
        FlownVehicle,
        "a vehicle (an nsvctl.Vehicle, an nsvctl.WingedCone or another FlownVehicle)",
    )
    if options.actuation not in vehicle.actuations:
        raise InvalidValue(
            "CascadeOptions.actuation",
            options.actuation,
            "needs a WingedCone "
            f"vehicle or another that flies it (the vehicle is "
            f"{type(vehicle).__name__}, which flies "
            f"{' or '.join(map(repr, vehicle.actuations))})",
        )
    return options


def plant_side(vehicle, options, command="v_M"):
    """The blocks from a controller's moment command to the vehicle's state.

    Parameters
    ----------
    vehicle : nsvctl.vehicles.protocol.FlownVehicle
    options : CascadeOptions
        ``actuation``: ``"moments"`` (the paper's moment saturation (7) makes
        M_c = sat(v_M) on the vehicle's :meth:`~nsvctl.vehicles.protocol.FlownVehicle.plant`,
        any vehicle) or ``"surfaces"`` (a vehicle that flies them, the winged cone:
        allocation, servos and the effectiveness model make M_c, :func:`surface_side`).
    command : str
        Base name of the moment command.

    Returns
    -------
    blocks : list of CompiledSystem
        The plant (named ``nsv_plant``) and the blocks that make M_c
        (outputs ``l_ctrl, m_ctrl, n_ctrl``).
    delta : str
        The Δ reading the fast loop's auxiliary system needs: ``"saturation"``
        (sat(v_M) - v_M) or ``"measured"`` (M_c - v_M).
    """
    check_actuation(check_type("options", options, CascadeOptions, "a CascadeOptions"), vehicle)
    if options.actuation == "surfaces":
        return surface_side(vehicle, options, command)
    return [
        vehicle.plant(),
        saturation(
            3,
            options.moment_limits,
            inputs=command,
            outputs=list(MOMENT_NAMES),
            name="moment_saturation",
        ),
    ], "saturation"


def surface_side(vehicle, options, command="v_M"):
    """The winged cone flown by its surfaces: its plant (direct moments undriven), the moment
    saturation, the allocation, the servos and the effectiveness model, which makes M_c;
    the Δ reading ``"measured"``.

    Parameters
    ----------
    vehicle : WingedCone
        The simulated airframe.
    options : CascadeOptions
        Its moment limits and allocation weights are read.
    command : str
        The base name of the moment command the saturation takes.

    Returns
    -------
    blocks : list of CompiledSystem
        The plant, moment saturation, allocation, servos and effectiveness model.
    delta : str
        ``"measured"``, the Δ reading of a loop flown by its surfaces.
    """
    weights = options.allocation_weights
    return [
        winged_cone_plant(vehicle, moment_inputs=DIRECT_MOMENT_NAMES),
        saturation(
            3, options.moment_limits, inputs=command, outputs="M_cmd", name="moment_saturation"
        ),
        control_allocation(vehicle, options.moment_limits, weights, command="M_cmd"),
        surface_actuators(vehicle),
        surface_moments(vehicle),
    ], "measured"
