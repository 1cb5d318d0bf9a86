"""The NSV attitude plant, eqs. (1)-(2), as ``docs/model.md`` gives it.

State x = [α, β, μ, p, q, r] (rad, rad/s); control moments M_c = [l, m, n]
(N·m); optional disturbances d_s (rad/s, added to Ω̇) and d_f (N·m, entering
ω̇ as J⁻¹ d_f).  The slow-loop functions F_s, G_s and the fast-loop functions
F_f, G_f are plain compiled functions of the state and of the vehicle's
:class:`AeroConstants`; :func:`nsv_plant` wraps them as a python-control
`NonlinearIOSystem`.
"""

from dataclasses import dataclass
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from numba import njit

from ..engine.registry import FunctionTable
from ..engine.compiled import BLOCK_JIT, COMPILE, matrix_view
from ..blocks.kernels import affine_derivative, matvec, model_residual
from ..engine.system import CompiledSystem, ModelStage
from ..validate import check_finite, check_positive
from .protocol import FlownVehicle, VehicleModel

__all__ = [
    "AeroConstants",
    "Vehicle",
    "gravity_at",
    "attitude_trig",
    "wind_axis_drift",
    "slow_drift",
    "rigid_body_drift",
    "slow_gain",
    "fast_drift",
    "fast_gain",
    "plant_derivative",
    "nsv_plant",
    "controller_model",
    "constants_from_vector",
    "compound_disturbance",
    "model_residuals",
    "residuals_of_model",
    "disturbance_monitor",
    "DISTURBANCE_NAMES",
    "DISTURBANCE_WORK",
    "RESIDUAL_WORK",
    "MONITOR_MODEL",
    "STATE_NAMES",
    "MOMENT_NAMES",
    "SLOW_DISTURBANCE_NAMES",
    "FAST_DISTURBANCE_NAMES",
    "PLANT_WORK_ROWS",
]

STATE_NAMES = ("alpha", "beta", "mu", "p", "q", "r")
"""The plant's states and outputs: the attitude angles α, β, μ (rad) and the body rates p, q,
r (rad/s)."""
MOMENT_NAMES = ("l_ctrl", "m_ctrl", "n_ctrl")
"""The plant's control inputs: the roll, pitch and yaw moments l, m, n (N·m)."""
SLOW_DISTURBANCE_NAMES = ("d_s[0]", "d_s[1]", "d_s[2]")
"""The plant's disturbance inputs of the attitude (slow) loop, d_s (rad/s)."""
FAST_DISTURBANCE_NAMES = ("d_f[0]", "d_f[1]", "d_f[2]")
"""The plant's disturbance inputs of the rate (fast) loop, d_f (N·m)."""
DISTURBANCE_NAMES = tuple(f"D_s[{i}]" for i in range(3)) + tuple(f"D_f[{i}]" for i in range(3))
"""The signals of the true compound disturbances D_s, D_f that a scenario records beside the
observers' estimates."""
"""The compound disturbances the observers estimate (true D of :func:`compound_disturbance`)."""


class AeroConstants(NamedTuple):
    """Numbers the plant kernels need (SI), as a tuple numba can pass around."""

    m: float  # mass, kg
    V: float  # airspeed, m/s
    g: float  # gravity at altitude, m/s^2
    gamma: float  # flight-path angle, rad
    qS: float  # dynamic pressure times reference area, N
    b: float  # span, m
    cbar: float  # mean chord, m
    Ixx: float
    Iyy: float
    Izz: float
    CLa: float  # lift slope, 1/rad
    CYb: float  # side-force slope, 1/rad
    Clp: float
    Clr: float
    Cmq: float
    Cnp: float
    Cnr: float


@njit(**COMPILE, inline="always")
def gravity_at(h):
    """Gravity at altitude h (m): g0 (r0 / (r0 + h))², g0 = 9.80665 m/s², r0 = 6 356 766 m.

    Parameters
    ----------
    h : float
        Altitude (m).

    Returns
    -------
    float
        g (m/s²).
    """
    r0 = 6356766.0
    return 9.80665 * (r0 / (r0 + h)) ** 2


@dataclass(frozen=True)
class Vehicle(FlownVehicle):
    """Winged-cone NSV at a flight condition (defaults: ``docs/model.md``, §5).

    Parameters
    ----------
    eps_F, eps_M : float
        Relative uncertainty of the force slopes (C_Lα, C_Yβ) and of the five
        damping derivatives: the simulated ("true") vehicle uses the scaled
        coefficients, the controller the nominal ones (``eps = 0``).
        Must be > -1.
    inertia_scale : float
        Factor on I_xx, I_yy, I_zz of this vehicle (> 0).
    mass : float
        Mass (kg, > 0).
    airspeed, altitude, density : float
        The flight condition: V (m/s, > 0), h (m) and the air density ρ (kg/m³, > 0).
    flight_path_angle : float
        γ (rad, |γ| < π/2).
    S, b, cbar : float
        Reference area (m²), span and mean aerodynamic chord (m), all > 0.
    Ixx, Iyy, Izz : float
        Moments of inertia (kg·m², > 0), before ``inertia_scale``.
    CLa, CYb : float
        Nominal force slopes C_Lα and C_Yβ (per rad).
    Clp, Clr, Cmq, Cnp, Cnr : float
        Nominal damping derivatives of the roll, pitch and yaw moments.

    Notes
    -----
    The default values are the physical numbers of ``docs/model.md``.
    """

    eps_F: float = 0.0
    eps_M: float = 0.0
    inertia_scale: float = 1.0
    mass: float = 63500.0
    airspeed: float = 2500.0
    altitude: float = 30000.0
    density: float = 0.018410
    flight_path_angle: float = 0.0
    S: float = 334.73
    b: float = 18.288
    cbar: float = 24.384
    Ixx: float = 637234.0
    Iyy: float = 6101181.0
    Izz: float = 6101181.0
    CLa: float = 0.8179
    CYb: float = -0.466
    Clp: float = -0.0565
    Clr: float = 0.0705
    Cmq: float = -0.2636
    Cnp: float = 0.0588
    Cnr: float = -0.5448

    def __post_init__(self):
        for name in ("eps_F", "eps_M"):
            value = getattr(self, name)
            check_finite(name, value)
            if value <= -1.0:
                raise ValueError(
                    f"{name}={value!r}: must be > -1 (a coefficient cannot change sign)"
                )
        for name in (
            "inertia_scale",
            "mass",
            "airspeed",
            "density",
            "S",
            "b",
            "cbar",
            "Ixx",
            "Iyy",
            "Izz",
        ):
            check_positive(name, getattr(self, name))
        for name in (
            "altitude",
            "flight_path_angle",
            "CLa",
            "CYb",
            "Clp",
            "Clr",
            "Cmq",
            "Cnp",
            "Cnr",
        ):
            check_finite(name, getattr(self, name))
        if abs(self.flight_path_angle) >= np.pi / 2:
            raise ValueError(f"flight_path_angle={self.flight_path_angle!r}: |γ| must be < π/2 rad")

    @property
    def gravity(self):
        """Gravity at the altitude (m/s²), :func:`gravity_at`."""
        return gravity_at(self.altitude)

    @property
    def dynamic_pressure(self):
        """q̄ = ½ ρ V² (Pa)."""
        return 0.5 * self.density * self.airspeed**2

    @property
    def nominal(self):
        """The same vehicle with no uncertainty (what the controller knows)."""
        return Vehicle(**{**self.__dict__, "eps_F": 0.0, "eps_M": 0.0, "inertia_scale": 1.0})

    def design_model(self):
        """The model the controller is designed with: :attr:`nominal`."""
        return self.nominal

    def plant(self, name="nsv_plant"):
        """The plant (1)-(2) of this vehicle: :func:`nsv_plant`."""
        return nsv_plant(self, name=name)

    def disturbance_monitor(self, actuation="moments"):
        """The true compound disturbances of this vehicle: :func:`disturbance_monitor`."""
        return disturbance_monitor(self)

    def flown_params(self, actuation="moments"):
        """The parameters of :meth:`plant` and :meth:`disturbance_monitor`: both the
        :meth:`constants` of this vehicle (see
        :meth:`nsvctl.vehicles.protocol.FlownVehicle.flown_params`)."""
        constants = self.constants()._asdict()
        return (), {"nsv_plant": constants, "disturbance": constants}

    @property
    def inertia(self):
        """Principal inertias (I_xx, I_yy, I_zz) of this vehicle, kg·m²."""
        return np.array([self.Ixx, self.Iyy, self.Izz]) * self.inertia_scale

    def constants(self):
        """The :class:`AeroConstants` of this vehicle, uncertainty applied."""
        kF, kM = 1.0 + self.eps_F, 1.0 + self.eps_M
        Ixx, Iyy, Izz = self.inertia
        return AeroConstants(
            m=self.mass,
            V=self.airspeed,
            g=self.gravity,
            gamma=self.flight_path_angle,
            qS=self.dynamic_pressure * self.S,
            b=self.b,
            cbar=self.cbar,
            Ixx=Ixx,
            Iyy=Iyy,
            Izz=Izz,
            CLa=kF * self.CLa,
            CYb=kF * self.CYb,
            Clp=kM * self.Clp,
            Clr=kM * self.Clr,
            Cmq=kM * self.Cmq,
            Cnp=kM * self.Cnp,
            Cnr=kM * self.Cnr,
        )


@njit(**COMPILE, inline="always")
def attitude_trig(Omega):
    """The trigonometry of F_s and G_s in (1): sin α, cos α, cos β, tan β, sin μ, cos μ.

    Computed once, it can be passed (``trig=``) to :func:`slow_drift`,
    :func:`slow_gain` and :func:`plant_derivative` at the same Ω.

    Parameters
    ----------
    Omega : ndarray (3,)
        α, β, μ (rad).

    Returns
    -------
    tuple of 6 float
    """
    alpha, beta, mu = Omega[0], Omega[1], Omega[2]
    return np.sin(alpha), np.cos(alpha), np.cos(beta), np.tan(beta), np.sin(mu), np.cos(mu)


@njit(**COMPILE, inline="always")
def wind_axis_drift(Omega, L, Y, m, V, g, gamma, out, trig):
    """F_s(Ω) of eq. (1) (``docs/model.md``) for a lift L and side force Y (N),
    mass m, airspeed V, gravity g and flight-path angle γ; rad/s, into ``out`` (3,).
    ``trig`` is :func:`attitude_trig` of Ω.

    Parameters
    ----------
    Omega : ndarray (3,)
        α, β, μ (rad).
    L, Y : float
        Lift and side force (N).
    m : float
        Mass (kg).
    V : float
        Airspeed (m/s).
    g : float
        Gravity (m/s²).
    gamma : float
        Flight-path angle (rad).
    out : ndarray (3,)
        Where the result is written.
    trig : tuple
        :func:`attitude_trig` of ``Omega``.

    Returns
    -------
    ndarray (3,)
        ``out``.
    """
    _, _, cb, tb, sm, cm = trig
    mV = m * V
    cg, tg = np.cos(gamma), np.tan(gamma)
    out[0] = (-L + m * g * cg * cm) / (mV * cb)
    out[1] = (Y * cb + m * g * cg * sm) / mV
    out[2] = (L * (tg * sm + tb) + Y * tg * cm * cb) / mV - (g / V) * cg * cm * tb
    return out


@njit(**COMPILE, inline="always")
def slow_drift(Omega, c, out=None, trig=None):
    """F_s(Ω) of eq. (1) with the linear lift and side force L = q̄S C_Lα α,
    Y = q̄S C_Yβ β of the constants ``c``; rad/s, written into ``out`` (3,) if
    given; ``trig``: :func:`attitude_trig` of Ω, if the caller has it.

    Parameters
    ----------
    Omega : ndarray (3,)
        The attitude angles α, β, μ (rad).
    c : AeroConstants
        The vehicle's constants.
    out : ndarray (3,), optional
        Where to write the result.
    trig : tuple, optional
        :func:`attitude_trig` of ``Omega``.

    Returns
    -------
    ndarray (3,)
        ``out`` if given, else a new array.
    """
    if trig is None:
        trig = attitude_trig(Omega)
    if out is None:
        out = np.empty(3)
    return wind_axis_drift(
        Omega, c.qS * c.CLa * Omega[0], c.qS * c.CYb * Omega[1], c.m, c.V, c.g, c.gamma, out, trig
    )


@njit(**COMPILE, inline="always")
def slow_gain(Omega, out=None, trig=None):
    """G_s(Ω) of eq. (1); det G_s = -1/cos β.  Written into ``out`` (3, 3) if given;
    ``trig`` as in :func:`slow_drift`.

    Parameters
    ----------
    Omega : ndarray (3,)
        The attitude angles α, β, μ (rad).
    out : ndarray (3, 3), optional
        Where to write the result.
    trig : tuple, optional
        :func:`attitude_trig` of ``Omega``.

    Returns
    -------
    ndarray (3, 3)
        ``out`` if given, else a new array.
    """
    if trig is None:
        trig = attitude_trig(Omega)
    sa, ca, cb, tb, _, _ = trig
    G = np.empty((3, 3)) if out is None else out
    G[0, 0], G[0, 1], G[0, 2] = -tb * ca, 1.0, -tb * sa
    G[1, 0], G[1, 1], G[1, 2] = sa, 0.0, -ca
    G[2, 0], G[2, 1], G[2, 2] = ca / cb, 0.0, sa / cb
    return G


@njit(**COMPILE, inline="always")
def rigid_body_drift(omega, la, ma, na, Ixx, Iyy, Izz, out):
    """F_f(ω) of eq. (2) for aerodynamic moments l_a, m_a, n_a (N·m): gyroscopic
    coupling plus the moments over the principal inertias; rad/s², into ``out`` (3,).

    Parameters
    ----------
    omega : ndarray (3,)
        p, q, r (rad/s).
    la, ma, na : float
        The aerodynamic moments (N·m).
    Ixx, Iyy, Izz : float
        The principal moments of inertia (kg·m²).
    out : ndarray (3,)
        Where the result is written.

    Returns
    -------
    ndarray (3,)
        ``out``.
    """
    p, q, r = omega[0], omega[1], omega[2]
    out[0] = ((Iyy - Izz) * q * r + la) / Ixx
    out[1] = ((Izz - Ixx) * p * r + ma) / Iyy
    out[2] = ((Ixx - Iyy) * p * q + na) / Izz
    return out


@njit(**COMPILE, inline="always")
def fast_drift(omega, c, out=None):
    """F_f(ω) of eq. (2) with the rate-damping moments of the constants ``c``,
    rad/s²; written into ``out`` (3,) if given.

    Parameters
    ----------
    omega : ndarray (3,)
        The body rates p, q, r (rad/s).
    c : AeroConstants
        The vehicle's constants.
    out : ndarray (3,), optional
        Where to write the result.

    Returns
    -------
    ndarray (3,)
        ``out`` if given, else a new array.
    """
    p, q, r = omega[0], omega[1], omega[2]
    half_V = 2.0 * c.V
    ph, qh, rh = p * c.b / half_V, q * c.cbar / half_V, r * c.b / half_V
    la = c.qS * c.b * (c.Clp * ph + c.Clr * rh)
    ma = c.qS * c.cbar * c.Cmq * qh
    na = c.qS * c.b * (c.Cnp * ph + c.Cnr * rh)
    if out is None:
        out = np.empty(3)
    return rigid_body_drift(omega, la, ma, na, c.Ixx, c.Iyy, c.Izz, out)


@njit(**COMPILE, inline="always")
def fast_gain(c, out=None):
    """G_f = J⁻¹ = diag(1/I_xx, 1/I_yy, 1/I_zz) of eq. (2); written into ``out`` (3, 3) if given.

    Parameters
    ----------
    c : AeroConstants
        The vehicle's constants (the moments of inertia).
    out : ndarray (3, 3), optional
        Where to write the result.

    Returns
    -------
    ndarray (3, 3)
        ``out`` if given, else a new array.
    """
    G = np.empty((3, 3)) if out is None else out
    G[:, :] = 0.0
    G[0, 0], G[1, 1], G[2, 2] = 1.0 / c.Ixx, 1.0 / c.Iyy, 1.0 / c.Izz
    return G


PLANT_WORK_ROWS = 10
"""Rows of 3 floats that :func:`plant_derivative` needs as ``work``."""


@njit(**COMPILE, inline="always")
def plant_derivative(x, moments, d_s, d_f, c, out=None, work=None, trig=None):
    """Eqs. (1)-(2): ẋ = [F_s + G_s ω + d_s ; F_f + G_f (M_c + d_f)].

    Each loop is the affine plant (6).  ``out`` (6,) and ``work``
    (:data:`PLANT_WORK_ROWS`, 3) let a compiled caller run it without
    allocating; ``trig`` is :func:`attitude_trig` of x[0:3], if the caller has it.

    Parameters
    ----------
    x : ndarray (6,)
        α, β, μ (rad), p, q, r (rad/s).
    moments : ndarray (3,)
        M_c (N·m).
    d_s : ndarray (3,)
        The slow loop's disturbance (rad/s).
    d_f : ndarray (3,)
        The fast loop's disturbance moment (N·m).
    c : AeroConstants
        The vehicle's constants.
    out : ndarray (6,), optional
        Where the result is written.
    work : ndarray (PLANT_WORK_ROWS, 3), optional
        Scratch.
    trig : tuple, optional
        :func:`attitude_trig` of ``x[0:3]``.

    Returns
    -------
    ndarray (6,)
        ẋ: ``out`` if given, else a new array.
    """
    if out is None:
        out = np.empty(6)
    if work is None:
        work = np.empty((PLANT_WORK_ROWS, 3))
    Omega, omega = x[0:3], x[3:6]
    if trig is None:
        trig = attitude_trig(Omega)
    F_s, G_s = slow_drift(Omega, c, work[0], trig), slow_gain(Omega, work[1:4], trig)
    F_f, G_f = fast_drift(omega, c, work[4]), fast_gain(c, work[5:8])
    Gu, load = work[8], work[9]
    matvec(G_s, omega, Gu)
    for i in range(3):
        out[i] = affine_derivative(F_s[i], Gu[i], d_s[i])  # (1)
        load[i] = moments[i] + d_f[i]
    matvec(G_f, load, Gu)
    for i in range(3):
        out[3 + i] = affine_derivative(F_f[i], Gu[i], 0.0)  # (2)
    return out


_AERO_FIELDS = len(AeroConstants._fields)


@njit(**COMPILE, inline="always")
def constants_from_vector(p):
    """The :class:`AeroConstants` held in the first fields of a parameter vector.

    Field by field: numba's generic array-to-tuple conversion costs about 50 ns
    per call, this about 1 ns.

    Parameters
    ----------
    p : ndarray
        A parameter vector whose first 17 values are the constants, in the order of the
        fields.

    Returns
    -------
    AeroConstants
    """
    return AeroConstants(
        p[0],
        p[1],
        p[2],
        p[3],
        p[4],
        p[5],
        p[6],
        p[7],
        p[8],
        p[9],
        p[10],
        p[11],
        p[12],
        p[13],
        p[14],
        p[15],
        p[16],
    )


@njit(error_model=COMPILE["error_model"])
def nsv_plant_update(t, x, u, p, work, dx):
    """The update function of :func:`nsv_plant` (its parameters the :class:`AeroConstants`)."""
    plant_derivative(
        x,
        u[0:3],
        u[3:6],
        u[6:9],
        constants_from_vector(p),
        dx,
        matrix_view(work, PLANT_WORK_ROWS, 3),
    )  # (1)-(2)


def nsv_plant(vehicle=None, name="nsv_plant"):
    """The NSV attitude dynamics (1)-(2) as a compiled `control.NonlinearIOSystem`.

    Parameters
    ----------
    vehicle : Vehicle, optional
        The simulated vehicle (default: nominal ``Vehicle()``).  Pass e.g.
        ``Vehicle(eps_F=0.1, eps_M=0.1)`` for the "true" vehicle of §5.
        Its :class:`AeroConstants` are the block's parameters (``m``, ``V``,
        ``qS``, ``CLa``, ...; SI), changeable per run with
        ``params={"nsv_plant.CLa": ...}``.
    name : str
        System name.

    Returns
    -------
    nsvctl.engine.system.CompiledSystem
        States and outputs ``alpha, beta, mu, p, q, r``; inputs
        ``l_ctrl, m_ctrl, n_ctrl`` (N·m), ``d_s[0..2]`` (rad/s) and
        ``d_f[0..2]`` (N·m).

    Examples
    --------
    >>> import numpy as np, nsvctl
    >>> plant = nsvctl.nsv_plant(nsvctl.Vehicle(eps_F=0.1))
    >>> dx = plant.dynamics(0, np.radians([2, 1, 0, 0, 0, 0]), np.zeros(9))
    >>> dx.shape
    (6,)
    """
    vehicle = Vehicle() if vehicle is None else vehicle
    if not isinstance(vehicle, Vehicle):
        raise ValueError(f"vehicle={vehicle!r}: must be an nsvctl.Vehicle")

    def python_update(t, x, u, p, work, dx):
        plant_derivative(
            x, u[0:3], u[3:6], u[6:9], AeroConstants(*p), dx, matrix_view(work, PLANT_WORK_ROWS, 3)
        )

    return CompiledSystem(
        nsv_plant_update,
        None,
        python=(python_update, None),
        name=name,
        inputs=list(MOMENT_NAMES + SLOW_DISTURBANCE_NAMES + FAST_DISTURBANCE_NAMES),
        states=list(STATE_NAMES),
        outputs=list(STATE_NAMES),
        params=vehicle.constants()._asdict(),
        feedthrough=False,
        work=3 * PLANT_WORK_ROWS,
    )


RESIDUAL_WORK = 27
"""Floats of scratch that :func:`model_residuals` needs as ``work``."""
DISTURBANCE_WORK = 6 + RESIDUAL_WORK + 3 * PLANT_WORK_ROWS
"""Floats of scratch that :func:`compound_disturbance` needs as ``work``."""

MONITOR_MODEL = 24
"""The floats of the controller's model F_s, G_s, F_f, G_f at the front of the work of
:func:`disturbance_monitor` (its model stage writes them), then its own scratch."""
_MONITOR_WORK = MONITOR_MODEL + 9 + 3 * PLANT_WORK_ROWS


@njit(**COMPILE, inline="always")
def residuals_of_model(dx, x, moments, F_s, G_s, F_f, G_f, out, Gu):
    """D = ẋ - F(x) - G(x) u of (1)-(2) from the true ẋ ``dx`` and the model's values
    F_s, G_s (of Ω) and F_f, G_f (of ω): D_s (rad/s) in ``out[0:3]``, D_f (rad/s²) in
    ``out[3:6]``; ``Gu`` 3 floats of scratch.

    Parameters
    ----------
    dx : ndarray (6,)
        The true ẋ.
    x : ndarray (6,)
        The state.
    moments : ndarray (3,)
        M_c (N·m).
    F_s, F_f : ndarray (3,)
        The model's drifts.
    G_s, G_f : ndarray (3, 3)
        The model's input gains.
    out : ndarray (6,)
        Where D is written.
    Gu : ndarray (3,)
        Scratch.

    Returns
    -------
    ndarray (6,)
        ``out``.
    """
    matvec(G_s, x[3:6], Gu)
    for i in range(3):
        out[i] = model_residual(dx[i], F_s[i], Gu[i])  # D_s
    matvec(G_f, moments, Gu)
    for i in range(3):
        out[3 + i] = model_residual(dx[3 + i], F_f[i], Gu[i])  # D_f
    return out


@njit(**COMPILE, inline="always")
def model_residuals(dx, x, moments, nominal_c, out, work, trig):
    """D = ẋ - F(x; nominal) - G(x; nominal) M_c of (1)-(2), given the true ẋ ``dx``:
    D_s (rad/s) in ``out[0:3]``, D_f (rad/s²) in ``out[3:6]``.  ``work`` holds
    :data:`RESIDUAL_WORK` floats; ``trig`` is :func:`attitude_trig` of x[0:3].

    Parameters
    ----------
    dx, x, moments
        As in :func:`residuals_of_model`.
    nominal_c : AeroConstants
        The constants of the controller's (nominal) model.
    out : ndarray (6,)
        Where D is written.
    work : ndarray (RESIDUAL_WORK,)
        Scratch.
    trig : tuple
        :func:`attitude_trig` of ``x[0:3]``.

    Returns
    -------
    ndarray (6,)
        ``out``.
    """
    Omega, omega = x[0:3], x[3:6]
    F_s, G_s = (
        slow_drift(Omega, nominal_c, work[0:3], trig),
        slow_gain(Omega, matrix_view(work[3:12], 3, 3), trig),
    )
    F_f, G_f = (
        fast_drift(omega, nominal_c, work[12:15]),
        fast_gain(nominal_c, matrix_view(work[15:24], 3, 3)),
    )
    return residuals_of_model(dx, x, moments, F_s, G_s, F_f, G_f, out, work[24:27])


@njit(**COMPILE, inline="always")
def compound_disturbance(x, moments, d_s, d_f, true_c, nominal_c, out, work):
    """The compound disturbances of (1)-(2) at one state: what the TSMDOs estimate.

    D = ẋ(true vehicle) - F(x; nominal) - G(x; nominal) u (:func:`model_residuals`):
    D_s = ΔF_s + d_s (rad/s) in ``out[0:3]`` and D_f = ΔF_f + J⁻¹ d_f + ΔG_f M_c
    (rad/s²) in ``out[3:6]``.  ``work`` holds :data:`DISTURBANCE_WORK` floats.

    Parameters
    ----------
    x : ndarray (6,)
        The state.
    moments : ndarray (3,)
        M_c (N·m).
    d_s, d_f : ndarray (3,)
        The external disturbances (rad/s and N·m).
    true_c, nominal_c : AeroConstants
        The constants of the simulated vehicle and of the controller's model.
    out : ndarray (6,)
        Where D is written.
    work : ndarray (DISTURBANCE_WORK,)
        Scratch.

    Returns
    -------
    ndarray (6,)
        ``out``.
    """
    dx = work[0:6]
    trig = attitude_trig(x[0:3])  # shared by the true plant and the model
    r = 6 + RESIDUAL_WORK
    plant_derivative(
        x, moments, d_s, d_f, true_c, dx, matrix_view(work[r:], PLANT_WORK_ROWS, 3), trig
    )
    return model_residuals(dx, x, moments, nominal_c, out, work[6:r], trig)


@njit(error_model=COMPILE["error_model"])
def disturbance_output(t, x, u, p, work, y):
    """The output function of :func:`disturbance_monitor`: D = ẋ(true) - F - G u with the
    true ẋ of (1)-(2) from the :class:`AeroConstants` in ``p`` and the controller's model
    F_s, G_s, F_f, G_f from the front of ``work`` (:data:`MONITOR_MODEL` floats)."""
    m, dx = MONITOR_MODEL, work[MONITOR_MODEL : MONITOR_MODEL + 6]
    plant_derivative(
        u[0:6],
        u[6:9],
        u[9:12],
        u[12:15],
        constants_from_vector(p),
        dx,
        matrix_view(work[m + 9 :], PLANT_WORK_ROWS, 3),
    )  # (1)-(2)
    residuals_of_model(
        dx,
        u[0:6],
        u[6:9],
        work[0:3],
        matrix_view(work[3:12], 3, 3),
        work[12:15],
        matrix_view(work[15:24], 3, 3),
        y,
        work[m + 6 : m + 9],
    )


NSV_BLOCKS = FunctionTable(__name__, (nsv_plant_update, disturbance_output), (3.0, 2.8))
"""The NSV's block functions, each compiled on its own the first time a
loop calls it (:class:`~nsvctl.engine.registry.FunctionTable`); the estimates are each
function's compile CPU seconds."""


@lru_cache(maxsize=64)
def _monitor_stage(F_s, G_s, F_f, G_f):
    """The model stage of :func:`disturbance_monitor` for the controller's model ``F_s .. G_f``,
    made once per model (every monitor of that design shares its compiled function)."""

    def make(F_s, G_s, F_f, G_f):
        def stage(a, work):
            F_s(a[0:3], work[0:3])
            G_s(a[0:3], matrix_view(work[3:12], 3, 3))
            F_f(a[3:6], work[12:15])
            G_f(a[3:6], matrix_view(work[15:24], 3, 3))

        return stage

    return ModelStage(
        njit(**BLOCK_JIT)(make(F_s, G_s, F_f, G_f)),
        make(F_s.py_func, G_s.py_func, F_f.py_func, G_f.py_func),
        6,
        "inputs",
        MONITOR_MODEL,
        parts=((F_s, 0, 3, 0, 3), (G_s, 3, 9, 0, 3), (F_f, 12, 3, 3, 3), (G_f, 15, 9, 3, 3)),
    )


def disturbance_monitor(vehicle, name="disturbance"):
    """The true compound disturbances D_s, D_f along a run, as a static compiled block.

    Inputs the plant's state, moments and disturbances (the names of
    :func:`nsv_plant`); outputs ``D_s[0..2]`` (rad/s) and ``D_f[0..2]``
    (rad/s²): D = ẋ(true vehicle) - F(x) - G(x) u with the controller's model
    F, G (:func:`controller_model` of the nominal vehicle), what the observers
    estimate.  Parameters: the true vehicle's :class:`AeroConstants`
    (``<field>``).  The model values come from the block's model stage, so in a
    loop whose observers evaluate the same model of the same states the
    compiler copies theirs (:func:`nsvctl.engine.codegen.model_plan`).

    Parameters
    ----------
    vehicle : Vehicle, optional
        The simulated vehicle (default: the §5 vehicle); the model is its nominal one.
    name : str
        The block's name.

    Returns
    -------
    CompiledSystem
        Static.
    """
    vehicle = Vehicle() if vehicle is None else vehicle
    stage = _monitor_stage(*controller_model(vehicle.nominal))
    return CompiledSystem(
        None,
        disturbance_output,
        name=name,
        inputs=list(STATE_NAMES + MOMENT_NAMES + SLOW_DISTURBANCE_NAMES + FAST_DISTURBANCE_NAMES),
        outputs=list(DISTURBANCE_NAMES),
        params=vehicle.constants()._asdict(),
        work=_MONITOR_WORK,
        model=stage,
    )


@lru_cache(maxsize=64)
def controller_model(vehicle):
    """The controller's model of the cascade in the blocks' in-place form, made once per
    vehicle (equal vehicles share the functions: every case of a batch or campaign designs
    with one model, and each new set is four numba dispatchers to build).

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle whose constants the model has.

    Returns
    -------
    (F_s, G_s, F_f, G_f) : numba dispatchers
        ``F_s(Ω, out)``, ``G_s(Ω, out)`` of (1) and ``F_f(ω, out)``,
        ``G_f(ω, out)`` of (2) for the constants of ``vehicle`` (use the
        nominal vehicle: what the controller knows).
    """
    c = vehicle.constants()

    @njit(error_model=COMPILE["error_model"], inline="always")
    def F_s(Omega, out):
        slow_drift(Omega, c, out)

    @njit(error_model=COMPILE["error_model"], inline="always")
    def G_s(Omega, out):
        slow_gain(Omega, out)

    @njit(error_model=COMPILE["error_model"], inline="always")
    def F_f(omega, out):
        fast_drift(omega, c, out)

    @njit(error_model=COMPILE["error_model"], inline="always")
    def G_f(omega, out):
        fast_gain(c, out)

    return F_s, G_s, F_f, G_f


class NSVModel(VehicleModel):
    """The paper's NSV (:class:`Vehicle`) as a scenario flies it (``vehicle_model="paper"``):
    the §5 uncertainty of the Scenario's ``eps_F``, ``eps_M``, ``inertia_scale``, pinned at
    2500 m/s, 30 km."""

    name = "paper"
    label = ""

    def vehicle(self, scenario):
        return Vehicle(
            eps_F=scenario.eps_F, eps_M=scenario.eps_M, inertia_scale=scenario.inertia_scale
        )


PAPER_MODEL = NSVModel()
"""The paper's vehicle model, registered as ``"paper"`` (:mod:`nsvctl.vehicles.protocol`)."""
