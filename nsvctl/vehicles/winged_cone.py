"""The winged-cone vehicle over its envelope: aerodynamics in Mach, α, β, surfaces and rates.

The plant of eqs. (1)-(2) with the aerodynamic forces and moments of the
winged-cone coefficient fits (:mod:`nsvctl.vehicles.winged_cone_aero`) instead of the linear
fits of :mod:`nsvctl.vehicles.nsv`, the standard atmosphere (:mod:`nsvctl.vehicles.atmosphere`)
for density and speed of sound, and the elevons and rudder as inputs
(``docs/winged_cone.md``).  The same kernels of eq. (1) (:func:`wind_axis_drift`)
and eq. (2) (:func:`rigid_body_drift`) serve both vehicles.

Optionally the translational states V, h, γ are integrated too (point mass
over a flat, non-rotating Earth, thrust along the velocity):

    V̇ = (T - D)/m - g sin γ,   ḣ = V sin γ,   γ̇ = (L cos μ - Y sin μ)/(m V) - g cos γ / V

so that q̄ and Mach drift during a manoeuvre; otherwise they are held at the
vehicle's flight condition.

The aerodynamic moments of the fits are about the moment reference point; the
c.g. can lie ``cg_aft`` metres behind it on the body x axis, and the moment
about the c.g. is then that about the reference point plus r × F
(:func:`cg_moment_transfer`, ``docs/winged_cone.md``).
"""

from dataclasses import dataclass, fields
from functools import cached_property
from typing import NamedTuple

import numpy as np
from numba import njit
from scipy.optimize import brentq

from .atmosphere import (
    ALTITUDE_RANGE,
    atmosphere_at,
    standard_atmosphere,
    TABLE_H0,
    TABLE_DH,
    TABLE_LOG_RHO,
    TABLE_SOUND_SPEED,
)
from ..engine.compiled import COMPILE, matrix_view
from ..blocks.kernels import matvec
from ..blocks.params import CascadeOptions
from .nsv import (
    Vehicle,
    attitude_trig,
    wind_axis_drift,
    rigid_body_drift,
    slow_gain,
    gravity_at,
    model_residuals,
    RESIDUAL_WORK,
    STATE_NAMES,
    MOMENT_NAMES,
    SLOW_DISTURBANCE_NAMES,
    FAST_DISTURBANCE_NAMES,
    DISTURBANCE_NAMES,
    constants_from_vector,
)
from ..engine.system import CompiledSystem
from ..validate import InvalidValue, check_finite, check_positive, check_type
from .protocol import FlownVehicle, VehicleModel
from .winged_cone_aero import (
    aero_coefficients,
    surface_increments,
    check_envelope,
    MACH_RANGE,
    ALPHA_RANGE_DEG,
)

__all__ = [
    "WingedCone",
    "SurfaceActuators",
    "WingedConeConstants",
    "winged_cone_derivative",
    "winged_cone_plant",
    "winged_cone_disturbance_monitor",
    "SURFACE_NAMES",
    "SURFACE_COMMAND_NAMES",
    "SURFACE_RATE_NAMES",
    "DIRECT_MOMENT_NAMES",
    "TRANSLATIONAL_NAMES",
    "CONDITION_NAMES",
    "DEFAULT_MACH",
    "cg_moment_transfer",
    "SOURCE_CG_AFT",
    "LENGTH",
    "check_cg_aft",
]

SURFACE_NAMES = ("delta_RE", "delta_LE", "delta_R")
"""Surface positions (rad): right elevon, left elevon, rudder, as the coefficient fits take
them: an elevon positive trailing edge up (nose-up pitching moment, less lift), the rudder
positive trailing edge left (nose-left yawing moment)."""
SURFACE_COMMAND_NAMES = tuple(f"{n}_cmd" for n in SURFACE_NAMES)
"""Surface commands (rad), from the control allocation to the actuators."""
SURFACE_RATE_NAMES = tuple(f"{n}_rate" for n in SURFACE_NAMES)
"""Surface rates (rad/s), outputs of the servos."""
TRANSLATIONAL_NAMES = ("V", "h", "gamma")
"""The translational states, when integrated: airspeed (m/s), altitude (m), flight-path angle
(rad)."""
CONDITION_NAMES = ("mach", "qbar")
"""Flight-condition outputs of the plant: Mach number and dynamic pressure (Pa)."""
DEFAULT_MACH = 2500.0 / float(standard_atmosphere(30000.0)[1])
"""Mach number of the paper's flight condition: 2500 m/s at 30 km."""
SOURCE_CG_AFT = 4.4668
"""Distance (m) the c.g. lies aft of the aerodynamic moment reference point in the public
winged-cone simulations: ``Xcg = 4.4668`` of shizhuozhang/winged-cone-HFV-model-YkZ
(``HFV_main.m``, used in ``cal_F_M.m``), the model whose mass (63 500 kg, the empty tanks of
the end of the flight) and inertias nsvctl uses; blueWALL-E/GHV_open gives 14.6 ft (4.45 m)
at that mass and 2.9 m at its full 136 077 kg (``GHV_model/Get_Aerodynamic.m``,
``GHV_Configuration.m``)."""
LENGTH = 60.96
"""Length (m) of the winged cone, nose to tail: 200 ft (Shaughnessy, Pinckney, McMinn, Cruz and
Kelley, *Hypersonic vehicle simulation model: winged-cone configuration*, NASA TM-102610, 1990)."""


def check_cg_aft(name, value):
    """A c.g. position ``cg_aft`` (m) the vehicle can have: finite, and shorter than the
    vehicle (|cg_aft| < :data:`LENGTH`), since the c.g. and the moment reference point
    both lie inside it.  The rule of :attr:`WingedCone.cg_aft` and of ``--cg-aft``.

    Parameters
    ----------
    name : str
        The parameter or option, for the message.
    value : object
        The distance (m), positive aft.

    Returns
    -------
    float
        ``value``, refused (:class:`~nsvctl.validate.InvalidValue`) if it is not a finite
        real number or if |value| >= :data:`LENGTH`.

    Examples
    --------
    >>> check_cg_aft("cg_aft", 1e6)
    Traceback (most recent call last):
    ...
    nsvctl.validate.InvalidValue: cg_aft=1000000.0: must lie inside the vehicle: |cg_aft| < 60.96 m, its length (the c.g. and the moment reference point are both in it)
    """
    if abs(check_finite(name, value)) >= LENGTH:
        raise InvalidValue(
            name,
            value,
            f"must lie inside the vehicle: |cg_aft| < {LENGTH:g} m, "
            "its length (the c.g. and the moment reference point are both in it)",
        )
    return float(value)


@dataclass(frozen=True)
class SurfaceActuators:
    """The elevon and rudder servos: second-order, with position and rate limits.

    Parameters
    ----------
    wn : float
        Natural frequency (rad/s, > 0).
    zeta : float
        Damping ratio (> 0).
    elevon_limit_deg, rudder_limit_deg : float
        Position limits ±(deg, > 0).
    elevon_rate_degps, rudder_rate_degps : float
        Rate limits ±(deg/s, > 0).

    Notes
    -----
    The defaults are those of the one public winged-cone simulation that models
    its servos (``docs/winged_cone.md``): ±20°, 10 rad/s, and the lag
    1/(3e-5 s² + 0.02 s + 1), i.e. ω_n = 182.57 rad/s, ζ = 1.8257.
    """

    wn: float = 182.57
    zeta: float = 1.8257
    elevon_limit_deg: float = 20.0
    rudder_limit_deg: float = 20.0
    elevon_rate_degps: float = 572.96
    rudder_rate_degps: float = 572.96

    def __post_init__(self):
        for f in fields(self):
            check_positive(f"SurfaceActuators.{f.name}", getattr(self, f.name))

    @property
    def position_limits(self):
        """(lower, upper) position limits of (δ_RE, δ_LE, δ_R), rad."""
        upper = np.radians([self.elevon_limit_deg, self.elevon_limit_deg, self.rudder_limit_deg])
        return -upper, upper

    @property
    def rate_limits(self):
        """Rate limits of (δ_RE, δ_LE, δ_R), rad/s."""
        return np.radians([self.elevon_rate_degps, self.elevon_rate_degps, self.rudder_rate_degps])


class WingedConeConstants(NamedTuple):
    """Numbers the winged-cone kernels need (SI), as a tuple numba passes around."""

    m: float
    V: float  # airspeed, m/s (held, or the initial value)
    h: float  # altitude, m
    gamma: float  # flight-path angle, rad
    rho: float  # density at h, kg/m^3 (used when V, h are held)
    a: float  # speed of sound at h, m/s (idem)
    S: float
    b: float
    cbar: float
    Ixx: float
    Iyy: float
    Izz: float
    kF: float  # 1 + ε_F on C_L, C_D, C_Y
    kM: float  # 1 + ε_M on the clean moment coefficients C_l, C_m, C_n
    kS: float  # 1 + ε_S on the surfaces' moment increments
    thrust: float  # N, along the velocity (translational states only)
    cg_aft: float  # m, c.g. behind the aerodynamic moment reference point


@dataclass(frozen=True)
class WingedCone(FlownVehicle):
    """The winged-cone vehicle at a flight condition, with its control surfaces.

    Parameters
    ----------
    mach : float
        Mach number, within the fits' validity 4-24 (default: 2500 m/s at 30 km).
    altitude : float
        Altitude (m), within the standard atmosphere's range.
    flight_path_angle : float
        γ (rad), |γ| < π/2.
    eps_F, eps_M, eps_S : float
        Relative uncertainty (> -1) of the simulated vehicle's force
        coefficients C_L, C_D, C_Y, of its clean moment coefficients C_l, C_m,
        C_n (static and damping) and of the surfaces' moment increments; the
        controller knows the nominal vehicle (all zero).
    inertia_scale : float
        Factor (> 0) on the inertias of the simulated vehicle.
    translational : bool
        Integrate V, h, γ (q̄ and Mach drift) instead of holding them.
    thrust : float
        Thrust along the velocity (N, >= 0); only with ``translational``
        (0: an unpowered glide).
    actuators : SurfaceActuators
        The servos of the elevons and the rudder.
    cg_aft : float
        Distance (m) the centre of gravity lies behind the aerodynamic moment
        reference point on the body x axis, inside the vehicle (|cg_aft| <
        :data:`LENGTH`, :func:`check_cg_aft`); the plant adds
        the moment of the aerodynamic force about the c.g.
        (:func:`cg_moment_transfer`).  0 (the default): the moments are taken
        about the reference point, as before this option existed;
        :data:`SOURCE_CG_AFT` (4.4668 m): the public simulations' c.g., which
        makes the airframe statically unstable in pitch and yaw wherever it trims
        (Mach 6-15, 25-35 km; ``docs/winged_cone.md``, "Where the airframe is
        statically unstable").
    design_mach, design_altitude : float, optional
        The flight condition the controller is designed at (its model,
        :meth:`design_model`; an LQR's trim): default this vehicle's own.  A
        campaign over the envelope fixes them, so that one design flies every
        case.
    mass, S, b, cbar, Ixx, Iyy, Izz : float
        Mass (kg), reference area (m²), span and mean chord (m), principal
        inertias (kg·m²): the numbers of :class:`nsvctl.Vehicle`.
    """

    mach: float = DEFAULT_MACH
    altitude: float = 30000.0
    flight_path_angle: float = 0.0
    eps_F: float = 0.0
    eps_M: float = 0.0
    eps_S: float = 0.0
    inertia_scale: float = 1.0
    translational: bool = False
    thrust: float = 0.0
    actuators: SurfaceActuators = SurfaceActuators()
    cg_aft: float = 0.0
    design_mach: float = None
    design_altitude: float = None
    mass: float = Vehicle.mass
    S: float = Vehicle.S
    b: float = Vehicle.b
    cbar: float = Vehicle.cbar
    Ixx: float = Vehicle.Ixx
    Iyy: float = Vehicle.Iyy
    Izz: float = Vehicle.Izz

    def __post_init__(self):
        check_finite("WingedCone.mach", self.mach)
        lo, hi = MACH_RANGE
        if not lo <= self.mach <= hi:
            raise InvalidValue(
                "WingedCone.mach",
                self.mach,
                f"the winged-cone fits are valid for {lo:g} <= Mach <= {hi:g}",
            )
        check_finite("WingedCone.altitude", self.altitude)
        h_lo, h_hi = ALTITUDE_RANGE
        if not h_lo <= self.altitude <= h_hi:
            raise InvalidValue(
                "WingedCone.altitude",
                self.altitude,
                f"must be within the standard atmosphere, {h_lo:g} m to {h_hi:g} m",
            )
        check_finite("WingedCone.flight_path_angle", self.flight_path_angle)
        if abs(self.flight_path_angle) >= np.pi / 2:
            raise ValueError(
                f"WingedCone.flight_path_angle={self.flight_path_angle!r}: |γ| must be < π/2 rad"
            )
        for name in ("eps_F", "eps_M", "eps_S"):
            value = getattr(self, name)
            check_finite(f"WingedCone.{name}", value)
            if value <= -1.0:
                raise InvalidValue(
                    f"WingedCone.{name}", value, "must be > -1 (a coefficient cannot change sign)"
                )
        for name in ("inertia_scale", "mass", "S", "b", "cbar", "Ixx", "Iyy", "Izz"):
            check_positive(f"WingedCone.{name}", getattr(self, name))
        check_type("WingedCone.translational", self.translational, bool, "True or False")
        check_finite("WingedCone.thrust", self.thrust)
        if self.thrust < 0:
            raise ValueError(f"WingedCone.thrust={self.thrust!r}: must be >= 0 N")
        check_type("WingedCone.actuators", self.actuators, SurfaceActuators, "a SurfaceActuators")
        check_cg_aft("WingedCone.cg_aft", self.cg_aft)
        if self.design_mach is not None or self.design_altitude is not None:
            try:
                self.design_vehicle  # validates the design condition
            except InvalidValue as exc:  # named as the design condition
                raise InvalidValue(
                    exc.name.replace("WingedCone.", "WingedCone.design_"), exc.value, exc.rule
                ) from None

    @cached_property
    def density(self):
        """ρ at the altitude (kg/m³), US Standard Atmosphere 1976."""
        return float(standard_atmosphere(self.altitude)[0])

    @cached_property
    def speed_of_sound(self):
        """a at the altitude (m/s)."""
        return float(standard_atmosphere(self.altitude)[1])

    @property
    def airspeed(self):
        """V = Mach · a (m/s)."""
        return self.mach * self.speed_of_sound

    @property
    def dynamic_pressure(self):
        """q̄ = ½ ρ V² (Pa)."""
        return 0.5 * self.density * self.airspeed**2

    @property
    def nominal(self):
        """The same vehicle without uncertainty (what the controller knows)."""
        return self.replace(eps_F=0.0, eps_M=0.0, eps_S=0.0, inertia_scale=1.0)

    @property
    def design_vehicle(self):
        """The nominal vehicle at the design condition (:attr:`design_mach`,
        :attr:`design_altitude`): what the controller is designed on."""
        mach = self.mach if self.design_mach is None else self.design_mach
        altitude = self.altitude if self.design_altitude is None else self.design_altitude
        return self.replace(
            eps_F=0.0,
            eps_M=0.0,
            eps_S=0.0,
            inertia_scale=1.0,
            mach=mach,
            altitude=altitude,
            design_mach=None,
            design_altitude=None,
        )

    def replace(self, **changes):
        """A copy with some fields changed (validated again)."""
        return WingedCone(**{**{f.name: getattr(self, f.name) for f in fields(self)}, **changes})

    def constants(self):
        """The :class:`WingedConeConstants` of this vehicle, uncertainty applied."""
        rho, a = self.density, self.speed_of_sound
        k = self.inertia_scale
        return WingedConeConstants(
            m=self.mass,
            V=self.airspeed,
            h=self.altitude,
            gamma=self.flight_path_angle,
            rho=rho,
            a=a,
            S=self.S,
            b=self.b,
            cbar=self.cbar,
            Ixx=k * self.Ixx,
            Iyy=k * self.Iyy,
            Izz=k * self.Izz,
            kF=1.0 + self.eps_F,
            kM=1.0 + self.eps_M,
            kS=1.0 + self.eps_S,
            thrust=self.thrust,
            cg_aft=self.cg_aft,
        )

    @property
    def n_states(self):
        """Plant states: 6 (attitude and rates), 9 with the translational states."""
        return 9 if self.translational else 6

    actuations = ("moments", "surfaces")
    surface_names = SURFACE_NAMES

    def plant(self, name="nsv_plant", *, moment_inputs=MOMENT_NAMES):
        """The plant of this vehicle: :func:`winged_cone_plant`."""
        return winged_cone_plant(self, moment_inputs=moment_inputs, name=name)

    def disturbance_monitor(self, actuation="moments"):
        """The true compound disturbances of this vehicle against its design model, for a
        loop flown with ``actuation``: :func:`winged_cone_disturbance_monitor`."""
        return winged_cone_disturbance_monitor(
            self, self.design_model(), surfaces=actuation == "surfaces"
        )

    def flown_params(self, actuation="moments"):
        """The parameters of :meth:`plant` (its :meth:`constants`) and
        :meth:`disturbance_monitor` flown by the moments; None for the surfaces (whose
        allocation, servos and effectiveness blocks a batch builds per vehicle).  See
        :meth:`nsvctl.vehicles.protocol.FlownVehicle.flown_params`."""
        if actuation != "moments":
            return None
        return (self.translational,), {
            "nsv_plant": self.constants()._asdict(),
            "disturbance": _monitor_params(self, self.design_model()),
        }

    @property
    def design_point(self):
        """:attr:`design_vehicle`: the designs of the cases that share it are the same."""
        return self.design_vehicle

    def actuation_of(self, plant):
        """``"surfaces"`` if the direct moment inputs of ``plant`` are the undriven
        :data:`DIRECT_MOMENT_NAMES` (the surfaces fly it), else ``"moments"``."""
        return "surfaces" if DIRECT_MOMENT_NAMES[0] in plant.input_labels else "moments"

    def initial_state(self, attitude):
        """The attitude and rates, then (with :attr:`translational`) V, h, γ."""
        if not self.translational:
            return attitude
        return np.concatenate([attitude, [self.airspeed, self.altitude, self.flight_path_angle]])

    def lift_coefficient(self, alpha):
        """C_L of the clean vehicle (surfaces at 0, no rates, β = 0) at α (rad)."""
        out = np.empty(6)
        aero_coefficients(
            self.mach, float(np.degrees(alpha)), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, out
        )
        return float(out[0])

    def level_alpha(self):
        """α (rad) at which the clean vehicle's lift carries its weight, L = m g cos γ.

        Raises
        ------
        ValueError
            If no α within the fits' validity (0-12°) does.
        """
        weight = self.mass * gravity_at(self.altitude) * np.cos(self.flight_path_angle)
        qS = self.dynamic_pressure * self.S
        lo, hi = np.radians(ALPHA_RANGE_DEG)
        excess = lambda a: qS * self.lift_coefficient(a) - weight
        if excess(lo) * excess(hi) > 0:
            raise ValueError(
                f"WingedCone(mach={self.mach:.4g}, altitude={self.altitude:.6g}): no angle of "
                f"attack within {ALPHA_RANGE_DEG[0]:g}-{ALPHA_RANGE_DEG[1]:g}° carries the "
                f"weight (lift {qS * self.lift_coefficient(lo):.4g} to "
                f"{qS * self.lift_coefficient(hi):.4g} N against {weight:.4g} N)"
            )
        return float(brentq(excess, lo, hi, xtol=1e-14))

    def design_model(self, alpha=None):
        """The light model of :class:`nsvctl.Vehicle` fitted to :attr:`design_vehicle` at α.

        The controller's model of a winged-cone flight (``docs/winged_cone.md``):
        the lift slope is the secant C_L(α)/α of the clean vehicle (so the
        model's lift is right at α), C_Yβ and the five damping derivatives are
        the fits' at (Mach, α); everything else the model omits (the static
        moments, the surfaces' forces, the nonlinearity) is compound
        disturbance for the observers.

        Parameters
        ----------
        alpha : float, optional
            Angle of attack (rad, > 0 and within 0-12°); default
            :meth:`level_alpha`.

        Returns
        -------
        nsvctl.Vehicle
        """
        self = self.design_vehicle
        alpha = self.level_alpha() if alpha is None else alpha
        check_finite("alpha", alpha)
        alpha_deg = float(np.degrees(alpha))
        check_envelope(self.mach, alpha_deg, where="design_model")
        if alpha <= 0:
            raise ValueError(f"alpha={alpha!r}: the secant lift slope needs α > 0")
        small = 1e-6  # β (rad) and rates for the slopes, linear in them
        V = self.airspeed
        base, dbeta, dp, dq, dr = (np.empty(6) for _ in range(5))
        aero_coefficients(self.mach, alpha_deg, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, base)
        aero_coefficients(self.mach, alpha_deg, small, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, dbeta)
        aero_coefficients(self.mach, alpha_deg, 0.0, 0.0, 0.0, 0.0, small, 0.0, 0.0, dp)
        aero_coefficients(self.mach, alpha_deg, 0.0, 0.0, 0.0, 0.0, 0.0, small, 0.0, dq)
        aero_coefficients(self.mach, alpha_deg, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, small, dr)
        slope = lambda d, i: float((d[i] - base[i]) / small)
        return Vehicle(
            mass=self.mass,
            airspeed=V,
            altitude=self.altitude,
            density=self.density,
            flight_path_angle=self.flight_path_angle,
            S=self.S,
            b=self.b,
            cbar=self.cbar,
            Ixx=self.Ixx,
            Iyy=self.Iyy,
            Izz=self.Izz,
            CLa=float(base[0] / alpha),
            CYb=slope(dbeta, 2),
            Clp=slope(dp, 3),
            Clr=slope(dr, 3),
            Cmq=slope(dq, 4),
            Cnp=slope(dp, 5),
            Cnr=slope(dr, 5),
        )


@njit(**COMPILE, inline="always")
def wc_constants_from_vector(p):
    """The :class:`WingedConeConstants` held in the first fields of a parameter vector."""
    return WingedConeConstants(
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


WC_WORK = 27
"""Floats of scratch :func:`winged_cone_derivative` needs as ``work``."""


@njit(**COMPILE, inline="always")
def flight_condition(x, c, translational):
    """(V, h, γ, ρ, a) of the state ``x``: its translational states, or the held ones of ``c``."""
    if translational:
        V, h, gamma = x[6], x[7], x[8]
        rho, a = atmosphere_at(h, TABLE_H0, TABLE_DH, TABLE_LOG_RHO, TABLE_SOUND_SPEED)
        return V, h, gamma, rho, a
    return c.V, c.h, c.gamma, c.rho, c.a


@njit(**COMPILE, inline="always")
def cg_moment_transfer(cg_aft, alpha, beta, L, D, Y):
    """The pitching and yawing moments (N·m) the aerodynamic force adds about the c.g.

    M_cg = M_ref + r × F_b with r = (cg_aft, 0, 0), the moment reference
    point seen from a c.g. ``cg_aft`` metres behind it, and F_b the force in
    body axes (x forward, z down) of the lift L, drag D and side force Y (N,
    wind axes: F_b = -D x_w + Y y_w - L z_w):

        Y_b = Y cos β - D sin β,   Z_b = -L cos α - D sin α cos β - Y sin α sin β,
        r × F_b = (0, -cg_aft Z_b, cg_aft Y_b)

    (``docs/winged_cone.md``, "The centre of gravity", eqs. (C1)-(C3)).
    The rolling moment is unchanged.

    Parameters
    ----------
    cg_aft : float
        How far the c.g. is behind the moment reference point (m).
    alpha, beta : float
        Angles of attack and sideslip (rad).
    L, D, Y : float
        Lift, drag and side force (N).

    Returns
    -------
    (float, float)
        Δm (nose-up positive) and Δn (nose-right positive).
    """
    sa, ca, sb, cb = np.sin(alpha), np.cos(alpha), np.sin(beta), np.cos(beta)
    side = Y * cb - D * sb
    normal = -L * ca - D * sa * cb - Y * sa * sb
    return -cg_aft * normal, cg_aft * side


@njit(**COMPILE)  # not inlined: compiled once for the plant and the monitors
def winged_cone_derivative(x, moments, d_s, d_f, surfaces, c, translational, out, work):
    """ẋ of the winged-cone vehicle: eqs. (1)-(2) with the fits' forces and moments.

    x = [α, β, μ, p, q, r] (+ [V, h, γ] with ``translational``); ``moments``
    (N·m) are applied directly (0 when the surfaces do the work); ``surfaces``
    = [δ_RE, δ_LE, δ_R] (rad); d_s (rad/s) and d_f (N·m) as in
    :func:`nsvctl.vehicles.nsv.plant_derivative`.  ``work`` holds :data:`WC_WORK` floats.
    The moments are about the c.g. (:func:`cg_moment_transfer` of the same forces).

    Parameters
    ----------
    x : ndarray (6,) or (9,)
        The state.
    moments : ndarray (3,)
        Moments applied directly (N·m).
    d_s, d_f : ndarray (3,)
        The external disturbances (rad/s and N·m).
    surfaces : ndarray (3,)
        δ_RE, δ_LE, δ_R (rad).
    c : tuple
        The vehicle's constants (its parameter record).
    translational : bool
        Whether V, h, γ are states.
    out : ndarray
        Where ẋ is written (the size of ``x``).
    work : ndarray (WC_WORK,)
        Scratch.

    Returns
    -------
    ndarray
        ``out``.
    """
    V, h, gamma, rho, a = flight_condition(x, c, translational)
    g = gravity_at(h)
    qS = 0.5 * rho * V * V * c.S
    mach = V / a
    Omega, omega = x[0:3], x[3:6]
    half_V = 2.0 * V
    clean, inc = work[0:6], work[6:12]
    F, G, Gu = work[12:15], matrix_view(work[15:24], 3, 3), work[24:27]
    alpha_deg = np.degrees(x[0])
    aero_coefficients(
        mach,
        alpha_deg,
        x[1],
        0.0,
        0.0,
        0.0,
        x[3] * c.b / half_V,
        x[4] * c.cbar / half_V,
        x[5] * c.b / half_V,
        clean,
    )
    surface_increments(
        mach,
        alpha_deg,
        np.degrees(surfaces[0]),
        np.degrees(surfaces[1]),
        np.degrees(surfaces[2]),
        inc,
    )
    L = qS * c.kF * (clean[0] + inc[0])
    D = qS * c.kF * (clean[1] + inc[1])
    Y = qS * c.kF * (clean[2] + inc[2])
    trig = attitude_trig(Omega)
    wind_axis_drift(Omega, L, Y, c.m, V, g, gamma, F, trig)  # (1)
    matvec(slow_gain(Omega, G, trig), omega, Gu)
    for i in range(3):
        out[i] = F[i] + Gu[i] + d_s[i]
    la = qS * c.b * (c.kM * clean[3] + c.kS * inc[3])
    ma = qS * c.cbar * (c.kM * clean[4] + c.kS * inc[4])
    na = qS * c.b * (c.kM * clean[5] + c.kS * inc[5])
    dm, dn = cg_moment_transfer(c.cg_aft, x[0], x[1], L, D, Y)  # (C3)
    ma += dm
    na += dn
    rigid_body_drift(omega, la, ma, na, c.Ixx, c.Iyy, c.Izz, F)  # (2)
    out[3] = F[0] + (moments[0] + d_f[0]) / c.Ixx
    out[4] = F[1] + (moments[1] + d_f[1]) / c.Iyy
    out[5] = F[2] + (moments[2] + d_f[2]) / c.Izz
    if translational:
        _, _, _, _, sm, cm = trig
        out[6] = (c.thrust - D) / c.m - g * np.sin(gamma)
        out[7] = V * np.sin(gamma)
        out[8] = (L * cm - Y * sm) / (c.m * V) - g * np.cos(gamma) / V
    return out


def _plant_inputs(moment_inputs):
    return list(moment_inputs) + list(
        SLOW_DISTURBANCE_NAMES + FAST_DISTURBANCE_NAMES + SURFACE_NAMES
    )


@njit(error_model=COMPILE["error_model"])
def winged_cone_update(t, x, u, p, work, dx):
    """The update function of :func:`winged_cone_plant` (translational: 9 states)."""
    winged_cone_derivative(
        x, u[0:3], u[3:6], u[6:9], u[9:12], wc_constants_from_vector(p), x.size == 9, dx, work
    )


@njit(error_model=COMPILE["error_model"])
def winged_cone_output(t, x, u, p, work, y):
    """The output function of :func:`winged_cone_plant`: the states, Mach and q̄."""
    n = x.size
    V, _, _, rho, a = flight_condition(x, wc_constants_from_vector(p), n == 9)
    for i in range(n):
        y[i] = x[i]
    y[n], y[n + 1] = V / a, 0.5 * rho * V * V


def winged_cone_plant(vehicle=None, *, moment_inputs=MOMENT_NAMES, name="nsv_plant"):
    """The winged-cone vehicle as a compiled `control.NonlinearIOSystem`.

    Parameters
    ----------
    vehicle : WingedCone, optional
        The simulated vehicle (default ``WingedCone()``).  Its
        :class:`WingedConeConstants` are the block's parameters (``mach`` is
        not: change ``V`` and ``a``, or make a new vehicle).
    moment_inputs : sequence of 3 str
        Names of the directly applied moments (N·m).  A loop that flies the
        surfaces gives them names nothing drives (they stay 0).
    name : str

    Returns
    -------
    nsvctl.engine.system.CompiledSystem
        States ``alpha .. r`` (and ``V, h, gamma`` if translational);
        outputs the states then ``mach``, ``qbar`` (Pa); inputs the three
        moments, ``d_s[0..2]`` (rad/s), ``d_f[0..2]`` (N·m) and the surface
        positions ``delta_RE, delta_LE, delta_R`` (rad).

    Examples
    --------
    >>> import numpy as np, nsvctl
    >>> plant = nsvctl.winged_cone_plant(nsvctl.WingedCone())
    >>> plant.ninputs, plant.nstates, plant.noutputs
    (12, 6, 8)
    """
    vehicle = WingedCone() if vehicle is None else vehicle
    check_type("vehicle", vehicle, WingedCone, "an nsvctl.WingedCone")
    states = list(STATE_NAMES) + (list(TRANSLATIONAL_NAMES) if vehicle.translational else [])
    return CompiledSystem(
        winged_cone_update,
        winged_cone_output,
        python=(winged_cone_update.py_func, winged_cone_output.py_func),
        name=name,
        inputs=_plant_inputs(moment_inputs),
        states=states,
        outputs=states + list(CONDITION_NAMES),
        params=vehicle.constants()._asdict(),
        feedthrough=False,
        work=WC_WORK,
    )


_MONITOR_WORK = 9 + WC_WORK + RESIDUAL_WORK
"""Floats of scratch the disturbance monitor needs."""
DIRECT_MOMENT_NAMES = tuple(f"{m}_direct" for m in MOMENT_NAMES)
"""Names of the winged cone's direct moment inputs when the surfaces fly it (nothing drives
them)."""


_NT = len(WingedConeConstants._fields)


@njit(**COMPILE)  # not inlined: compiled once for both monitors
def _monitor(u, p, work, y, ns, i_direct):
    """D of :func:`winged_cone_disturbance_monitor` for ``ns`` states, direct moments at
    ``u[i_direct:]`` and the surface positions last."""
    state, applied = u[0:ns], u[ns : ns + 3]
    i_surf = u.size - 3
    dx = work[0:9]
    winged_cone_derivative(
        state,
        u[i_direct : i_direct + 3],
        u[ns + 3 : ns + 6],
        u[ns + 6 : ns + 9],
        u[i_surf : i_surf + 3],
        wc_constants_from_vector(p),
        ns == 9,
        dx,
        work[9 : 9 + WC_WORK],
    )
    model_residuals(
        dx,
        state,
        applied,
        constants_from_vector(p[_NT:]),
        y,
        work[9 + WC_WORK :],
        attitude_trig(state[0:3]),
    )


@njit(error_model=COMPILE["error_model"])
def monitor_output_direct(t, x, u, p, work, y):
    """The monitor's output when the plant's direct moments are M_c (inputs: states, M_c,
    d_s, d_f, surfaces)."""
    ns = u.size - 12
    _monitor(u, p, work, y, ns, ns)


@njit(error_model=COMPILE["error_model"])
def monitor_output_surfaces(t, x, u, p, work, y):
    """The monitor's output when the surfaces fly the plant (inputs: states, M_c, d_s, d_f,
    the undriven direct moments, surfaces)."""
    ns = u.size - 15
    _monitor(u, p, work, y, ns, ns + 9)


def _monitor_params(vehicle, design_vehicle):
    """The parameters of :func:`winged_cone_disturbance_monitor`: the true vehicle's
    constants, then the design model's as ``nominal_<field>``."""
    return {
        **vehicle.constants()._asdict(),
        **{f"nominal_{k}": v for k, v in design_vehicle.constants()._asdict().items()},
    }


def winged_cone_disturbance_monitor(vehicle, design_vehicle, *, surfaces=False, name="disturbance"):
    """The true compound disturbances D_s, D_f of a winged-cone flight, as a static block.

    D = ẋ(true winged cone) - F(x; design model) - G(x; design model) M_c, with
    M_c the applied moments the controller sees (``l_ctrl, m_ctrl, n_ctrl``):
    what the observers estimate.

    Parameters
    ----------
    vehicle : WingedCone
        The simulated vehicle.
    design_vehicle : nsvctl.Vehicle
        The controller's light model (:meth:`WingedCone.design_model`).
    surfaces : bool
        The loop flies the surfaces: the plant's direct moments are the
        (undriven) :data:`DIRECT_MOMENT_NAMES` and M_c is the surfaces'
        moment.  Otherwise M_c is the plant's direct moment input.
    name : str

    Returns
    -------
    nsvctl.engine.system.CompiledSystem
        Inputs the plant's states, ``l_ctrl, m_ctrl, n_ctrl``, ``d_s[0..2]``,
        ``d_f[0..2]``, (with ``surfaces``) the direct moments, and the surface
        positions; outputs ``D_s[0..2]``, ``D_f[0..2]``.
    """
    check_type("vehicle", vehicle, WingedCone, "an nsvctl.WingedCone")
    check_type("design_vehicle", design_vehicle, Vehicle, "an nsvctl.Vehicle")
    states = list(STATE_NAMES) + (list(TRANSLATIONAL_NAMES) if vehicle.translational else [])
    params = _monitor_params(vehicle, design_vehicle)
    output = monitor_output_surfaces if surfaces else monitor_output_direct
    return CompiledSystem(
        None,
        output,
        python=(None, output.py_func),
        name=name,
        inputs=states
        + list(MOMENT_NAMES + SLOW_DISTURBANCE_NAMES + FAST_DISTURBANCE_NAMES)
        + (list(DIRECT_MOMENT_NAMES) if surfaces else [])
        + list(SURFACE_NAMES),
        outputs=list(DISTURBANCE_NAMES),
        params=params,
        work=_MONITOR_WORK,
    )


class WingedConeModel(VehicleModel):
    """The winged cone (:class:`WingedCone`) as a scenario flies it
    (``vehicle_model="winged-cone"``): at the Scenario's flight condition (default
    :data:`DEFAULT_MACH` at 30 km), flown by its surfaces, its α inside the fits' validity."""

    name = "winged-cone"
    scenario_fields = (
        "mach",
        "altitude_km",
        "translational",
        "eps_S",
        "design_mach",
        "design_altitude_km",
        "cg_aft",
        "servo_wn",
        "servo_zeta",
        "servo_rate_degps",
    )
    field_names = {
        "WingedCone.mach": ("mach", 1.0),
        "WingedCone.altitude": ("altitude_km", 1e3),
        "WingedCone.design_mach": ("design_mach", 1.0),
        "WingedCone.design_altitude": ("design_altitude_km", 1e3),
        "WingedCone.eps_F": ("eps_F", 1.0),
        "WingedCone.eps_M": ("eps_M", 1.0),
        "WingedCone.eps_S": ("eps_S", 1.0),
        "WingedCone.inertia_scale": ("inertia_scale", 1.0),
        "WingedCone.translational": ("translational", 1.0),
        "WingedCone.cg_aft": ("cg_aft", 1.0),
        "SurfaceActuators.wn": ("servo_wn", 1.0),
        "SurfaceActuators.zeta": ("servo_zeta", 1.0),
        "SurfaceActuators.elevon_rate_degps": ("servo_rate_degps", 1.0),
    }
    command = (
        (5.0, 2.0, 5.0),
        ((0.6, -3.0), (0.0, 0.0), (0.0, 0.0)),
        ((0.5, 0.2), (0.0, 0.0), (0.0, 0.0)),
        ((0.0, np.pi / 2), (0.0, 0.0), (0.0, 0.0)),
    )
    """The §5 α command moved into the fits' validity (``WINGED_CONE_COMMAND`` of
    :mod:`nsvctl.studies.scenario`)."""

    def vehicle(self, scenario):
        return WingedCone(
            mach=DEFAULT_MACH if scenario.mach is None else scenario.mach,
            altitude=30000.0 if scenario.altitude_km is None else 1e3 * scenario.altitude_km,
            eps_F=scenario.eps_F,
            eps_M=scenario.eps_M,
            eps_S=scenario.eps_S,
            inertia_scale=scenario.inertia_scale,
            translational=scenario.translational,
            cg_aft=scenario.cg_aft,
            design_mach=scenario.design_mach,
            design_altitude=None
            if scenario.design_altitude_km is None
            else 1e3 * scenario.design_altitude_km,
            actuators=self.actuators(scenario),
        )

    @staticmethod
    def actuators(scenario):
        """The :class:`SurfaceActuators`: the defaults with the Scenario's ``servo_*`` fields
        given."""
        changes = {
            name: value
            for name, value in (
                ("wn", scenario.servo_wn),
                ("zeta", scenario.servo_zeta),
                ("elevon_rate_degps", scenario.servo_rate_degps),
                ("rudder_rate_degps", scenario.servo_rate_degps),
            )
            if value is not None
        }
        return SurfaceActuators(**changes)

    def check_scenario(self, scenario):
        """``translational`` a boolean; the initial α and the α command's range inside the
        fits' validity (0-12°)."""
        check_type(
            "Scenario.translational", scenario.translational, bool, "a boolean (true or false)"
        )
        lo, hi = ALPHA_RANGE_DEG
        alpha0 = scenario.initial_state_deg[0]
        if not lo <= alpha0 <= hi:
            raise ValueError(
                f"Scenario.initial_state_deg: α0={alpha0!r}°: the winged-cone fits "
                f"are valid for {lo:g}° <= α <= {hi:g}°"
            )
        reach = float(np.sum(np.abs(scenario.command.amplitude[0])))
        a_lo, a_hi = scenario.command.offset[0] - reach, scenario.command.offset[0] + reach
        if a_lo < lo or a_hi > hi:
            raise ValueError(
                f"Scenario.command: α_d spans [{a_lo:.4g}°, {a_hi:.4g}°]; the "
                f"winged-cone fits are valid for {lo:g}° <= α <= {hi:g}° "
                "(winged_cone_scenario() gives the §5 manoeuvre moved into it)"
            )

    options = CascadeOptions(
        actuation="surfaces", moment_upper=(1.5e6, 5e6, 2e6), moment_lower=(-1.5e6, -5e6, -2e6)
    )
    """Flown by its surfaces, with the commanded moments limited to about 90 % of the
    surfaces' single-axis authority at Mach 8.3, 30 km (``docs/winged_cone.md``)."""

    def design_fields(self, scenario):
        """The design condition of ``scenario``'s vehicle: one design flies every case."""
        design = scenario.vehicle.design_vehicle
        return {"design_mach": design.mach, "design_altitude_km": design.altitude / 1e3}


WINGED_CONE_MODEL = WingedConeModel()
"""The winged cone's vehicle model, registered as ``"winged-cone"``
(:mod:`nsvctl.vehicles.protocol`)."""
