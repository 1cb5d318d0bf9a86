"""Trim of the NSV attitude plant (1)-(2) with `control.find_operating_point`.

A trim is an equilibrium ẋ = 0 of the plant with zero disturbances for a
requested attitude (α, β, μ).  In this attitude-only model (V, h, γ held
constant) every attitude with |β| < 90° has exactly one trim: the body rates
that cancel the slow drift, ω = -G_s⁻¹(Ω) F_s(Ω), and the moments that hold
them, M_c = -J F_f(ω).  With α left free the extra condition is q = 0
("level" trim: the lift balances the weight's component, L = m g cos μ for
β = 0).

:func:`trim` finds the point numerically with python-control (so that it works
for any plant variant) and checks it against the rules of the loops: the
residual max |ẋ|, the rate limit and the moment saturation of
:class:`nsvctl.CascadeOptions`.
"""

from dataclasses import dataclass, field

import numpy as np
import control

from scipy.optimize import root

from nsvctl import CascadeOptions, Vehicle, WingedCone
from nsvctl.vehicles.protocol import FlownVehicle
from nsvctl.vehicles.effectors import surface_moment
from nsvctl.vehicles.winged_cone_aero import ALPHA_RANGE_DEG, in_envelope
from nsvctl.vehicles.nsv import STATE_NAMES, MOMENT_NAMES
from nsvctl.validate import check_choice, check_finite, check_type
from nsvctl.vehicles.winged_cone import SURFACE_NAMES

__all__ = [
    "TrimPoint",
    "trim",
    "trim_winged_cone",
    "trim_grid",
    "plant_of",
    "resolve",
    "RESIDUAL_TOLERANCE",
    "GRID_TOLERANCE",
]

RESIDUAL_TOLERANCE = 1e-9
"""Largest accepted max |ẋ| at a trim (rad/s and rad/s²)."""

_ALPHA, _BETA, _MU, _Q = 0, 1, 2, 4
_DISTURBANCE_INPUTS = list(range(3, 9))  # d_s[0..2], d_f[0..2]: held at zero


def resolve(name, value, cls):
    """``cls()`` if ``value`` is None, else ``value`` checked to be a ``cls``.

    Parameters
    ----------
    name : str
        The parameter's name, for the error.
    value : object or None
        The value given.
    cls : type
        The class it must be an instance of (called with no arguments for the default).

    Returns
    -------
    cls

    Raises
    ------
    ValueError
        Naming the parameter when ``value`` is neither None nor a ``cls``.
    """
    if value is None:
        return cls()
    if not isinstance(value, cls):
        raise ValueError(f"{name}={value!r}: must be an instance of nsvctl.{cls.__name__}")
    return value


@dataclass(frozen=True)
class TrimPoint:
    """An equilibrium of the NSV plant with zero disturbances.

    Attributes
    ----------
    vehicle : nsvctl.Vehicle
        The vehicle that was trimmed.
    state : ndarray, shape (6,)
        α, β, μ (rad), p, q, r (rad/s).
    moments : ndarray, shape (3,)
        l_ctrl, m_ctrl, n_ctrl (N·m) that hold the state.
    residual : float
        max |ẋ| of the plant at (state, moments), rad/s or rad/s².
    surfaces : ndarray, shape (3,)
        Winged cone: δ_RE, δ_LE, δ_R (rad) at the trim (zero for the paper's model).
    actuation : {"moments", "surfaces"}
        What holds the trim: the direct moments, or the winged cone's surfaces
        (``moments`` is then the moment they produce, the controller's M_c at
        the trim).
    extra_states : ndarray
        Winged cone with translational states: V, h, γ at the trim.
    """

    vehicle: object
    state: np.ndarray
    moments: np.ndarray
    residual: float
    surfaces: np.ndarray = field(default_factory=lambda: np.zeros(3))
    actuation: str = "moments"
    extra_states: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def inputs(self):
        """The plant input vector: the direct moments, six zero disturbances (and, for the
        winged cone, the surface positions)."""
        direct = np.zeros(3) if self.actuation == "surfaces" else self.moments
        u = np.concatenate([direct, np.zeros(6)])
        return np.concatenate([u, self.surfaces]) if self.vehicle.surface_names else u

    @property
    def plant_state(self):
        """The plant state vector: :attr:`state` then :attr:`extra_states`."""
        return np.concatenate([self.state, self.extra_states])

    def summary(self):
        """The trim in engineering units: ``{alpha_deg, ..., r_degps, l_ctrl_Nm, ..., residual}``."""
        out = {f"{n}_deg": float(np.degrees(v)) for n, v in zip(STATE_NAMES[:3], self.state[:3])}
        out.update(
            {f"{n}_degps": float(np.degrees(v)) for n, v in zip(STATE_NAMES[3:], self.state[3:])}
        )
        out.update({f"{n}_Nm": float(v) for n, v in zip(MOMENT_NAMES, self.moments)})
        out.update(
            {
                f"{n}_deg": float(np.degrees(v))
                for n, v in zip(self.vehicle.surface_names, self.surfaces)
            }
        )
        out["residual"] = self.residual
        return out


def _check_limits(point, options, where):
    """Raise ValueError if the trim needs a rate beyond the rate limit or a moment beyond saturation."""
    rate_up, rate_lo = options.rate_limits.arrays(3)
    for name, value, up, lo in zip(STATE_NAMES[3:], point.state[3:], rate_up, rate_lo):
        if not lo <= value <= up:
            raise ValueError(
                f"trim {where}: needs {name} = {np.degrees(value):.4g} deg/s, beyond the rate "
                f"limit [{np.degrees(lo):.4g}, {np.degrees(up):.4g}] deg/s "
                "(CascadeOptions.rate_limit_deg): constraint 'rate limit'"
            )
    m_up, m_lo = options.moment_limits.arrays(3)
    for name, value, up, lo in zip(MOMENT_NAMES, point.moments, m_up, m_lo):
        if not lo <= value <= up:
            raise ValueError(
                f"trim {where}: needs {name} = {value:.4g} N·m, beyond the moment saturation "
                f"[{lo:.4g}, {up:.4g}] N·m (CascadeOptions.moment_upper/moment_lower): "
                "constraint 'moment saturation'"
            )


def trim(vehicle=None, alpha=None, beta=0.0, mu=0.0, *, options=None):
    """Equilibrium of the NSV plant for a requested attitude, disturbances zero.

    Solves ẋ = f(x, M_c, 0) = 0 with `control.find_operating_point`
    (``return_result=True``; its success flag is checked) for the free states
    and the three moments, the requested angles being fixed outputs.

    Parameters
    ----------
    vehicle : nsvctl.Vehicle, optional
        Vehicle to trim (default nominal).  Its ε_F, ε_M change the trim.
    alpha : float or None
        Angle of attack (rad).  ``None``: free, with the extra condition q = 0
        (the level-flight trim; α ≈ 2.24° for the nominal vehicle at β = μ = 0).
    beta, mu : float
        Sideslip and bank angle (rad); |β| < π/2.
    options : nsvctl.CascadeOptions, optional
        Rate limit and moment saturation the trim must respect (default
        ``CascadeOptions()``: ±20 °/s, +1.4e6/-1.5e6 N·m).

    Returns
    -------
    TrimPoint
        With ``residual`` = max |ẋ| <= :data:`RESIDUAL_TOLERANCE`.

    Raises
    ------
    ValueError
        For a non-finite angle; for an unreachable attitude (|β| >= 90°, where
        G_s is singular); when the root finder fails; when the trim needs a body
        rate beyond the rate limit or a moment beyond the saturation.  The
        message names the constraint.

    Examples
    --------
    >>> import numpy as np
    >>> from nsvctl.analysis.trim import trim
    >>> level = trim()
    >>> round(float(np.degrees(level.state[0])), 3), float(np.max(np.abs(level.moments)))
    (2.244, 0.0)
    """
    vehicle = resolve("vehicle", vehicle, Vehicle)
    options = resolve("options", options, CascadeOptions)
    for name, value in (("alpha", alpha), ("beta", beta), ("mu", mu)):
        if value is not None:
            check_finite(name, value)
    if abs(beta) >= np.pi / 2:
        raise ValueError(
            f"beta={beta!r} rad ({np.degrees(beta):.4g}°): |β| must be < 90°, "
            "G_s is singular at |β| = 90°: constraint 'unreachable attitude'"
        )
    where = (
        f"at alpha={'free' if alpha is None else f'{np.degrees(alpha):.4g}°'}, "
        f"beta={np.degrees(beta):.4g}°, mu={np.degrees(mu):.4g}°"
    )
    plant = vehicle.plant()
    if alpha is None:
        c = vehicle.constants()  # start from the lift balance L = m g cos μ
        x0 = np.array([c.m * c.g * np.cos(mu) / (c.qS * c.CLa), beta, mu, 0.0, 0.0, 0.0])
        fixed_outputs, fixed_states = [_BETA, _MU], [_Q]
    else:
        x0 = np.array([alpha, beta, mu, 0.0, 0.0, 0.0])
        fixed_outputs, fixed_states = [_ALPHA, _BETA, _MU], None
    op = control.find_operating_point(
        plant,
        x0,
        np.zeros(9),
        y0=x0,
        iy=fixed_outputs,
        ix=fixed_states,
        iu=_DISTURBANCE_INPUTS,
        return_result=True,
    )
    if not op.result.success:
        raise ValueError(f"trim {where}: find_operating_point failed ({op.result.message})")
    state, inputs = np.asarray(op.states, dtype=float), np.asarray(op.inputs, dtype=float)
    residual = float(np.max(np.abs(plant.dynamics(0.0, state, inputs))))
    if residual > RESIDUAL_TOLERANCE:
        raise ValueError(
            f"trim {where}: residual max|ẋ| = {residual:.3g} exceeds "
            f"{RESIDUAL_TOLERANCE:g}: constraint 'equilibrium'"
        )
    point = TrimPoint(vehicle, state, inputs[:3].copy(), residual)
    _check_limits(point, options, where)
    return point


GRID_TOLERANCE = 1e-8
"""Largest accepted max |ẋ| of a winged-cone trim (rad/s, rad/s², and m/s² for V̇)."""


def plant_of(vehicle):
    """The plant block of a vehicle: its
    :meth:`~nsvctl.vehicles.protocol.FlownVehicle.plant` (:func:`nsvctl.nsv_plant`,
    :func:`nsvctl.winged_cone_plant`, ...).

    Parameters
    ----------
    vehicle : FlownVehicle, optional
        An :class:`nsvctl.Vehicle`, an :class:`nsvctl.WingedCone` or another registered
        vehicle. Default: the §5 NSV.

    Returns
    -------
    CompiledSystem
    """
    vehicle = Vehicle() if vehicle is None else vehicle
    return check_type(
        "vehicle",
        vehicle,
        FlownVehicle,
        "a vehicle (an nsvctl.Vehicle, an nsvctl.WingedCone or another FlownVehicle)",
    ).plant()


def trim_winged_cone(vehicle=None, *, actuation="surfaces", options=None):
    """Level-flight trim of the winged cone: β = μ = 0, no rates, ẋ = 0.

    Solves (``scipy.optimize.root``, hybrid Powell) for α and, with
    ``actuation="surfaces"``, the symmetric elevon δ_e, the differential δ_a
    and the rudder δ_r (δ_RE = δ_e + δ_a, δ_LE = δ_e - δ_a), or, with
    ``"moments"``, the three direct moments (surfaces at 0), so that α̇, ṗ, q̇,
    ṙ vanish; β̇ and μ̇ vanish with them by symmetry and are checked.  With the
    translational states the thrust that holds V (T = D) is part of the trim:
    the returned point's vehicle carries it.

    Parameters
    ----------
    vehicle : nsvctl.WingedCone, optional
        Default ``WingedCone()`` (nominal, Mach 8.29 at 30 km).
    actuation : {"surfaces", "moments"}
    options : nsvctl.CascadeOptions, optional
        Moment saturation for ``"moments"`` (surface limits come from the vehicle).

    Returns
    -------
    TrimPoint
        ``residual`` = max |ẋ| <= :data:`GRID_TOLERANCE`.

    Raises
    ------
    ValueError
        When the root finder fails, the residual is too large, α leaves the
        fits' validity (0-12°), or a surface or moment is beyond its limit;
        the message names the flight condition and the constraint.
    """
    vehicle = resolve("vehicle", vehicle, WingedCone)
    check_choice("actuation", actuation, ("surfaces", "moments"))
    options = resolve("options", options, CascadeOptions)
    where = f"at Mach {vehicle.mach:.4g}, {vehicle.altitude / 1e3:.4g} km"
    alpha0 = vehicle.level_alpha()
    plant = vehicle.plant()
    extra = (
        np.array([vehicle.airspeed, vehicle.altitude, vehicle.flight_path_angle])
        if vehicle.translational
        else np.zeros(0)
    )
    inertia = vehicle.inertia_scale * np.array([vehicle.Ixx, vehicle.Iyy, vehicle.Izz])

    def unpack(z):
        state = np.array([z[0], 0.0, 0.0, 0.0, 0.0, 0.0])
        if actuation == "surfaces":
            surfaces = np.array([z[1] + z[2], z[1] - z[2], z[3]])
            return state, np.zeros(3), surfaces
        return state, z[1:4] * inertia, np.zeros(3)

    def derivative(z):
        state, direct, surfaces = unpack(z)
        u = np.concatenate([direct, np.zeros(6), surfaces])
        return plant.dynamics(0.0, np.concatenate([state, extra]), u)

    residual_rows = [0, 3, 4, 5]
    solution = root(
        lambda z: derivative(z)[residual_rows],
        np.array([alpha0, 0.0, 0.0, 0.0]),
        method="hybr",
        options={"xtol": 1e-13},
    )
    if not np.all(np.isfinite(solution.x)):
        raise ValueError(f"trim {where}: the root finder failed ({solution.message})")
    state, direct, surfaces = unpack(solution.x)
    dx = derivative(solution.x)
    if vehicle.translational:  # T = D holds V; γ̇ = 0 is the lift balance α̇ = 0
        thrust = vehicle.thrust - vehicle.mass * dx[6]
        vehicle = vehicle.replace(thrust=max(thrust, 0.0))
        dx = vehicle.plant().dynamics(
            0.0, np.concatenate([state, extra]), np.concatenate([direct, np.zeros(6), surfaces])
        )
    residual = float(np.max(np.abs(dx)))
    if not residual <= GRID_TOLERANCE:
        raise ValueError(
            f"trim {where}: residual max|ẋ| = {residual:.3g} exceeds "
            f"{GRID_TOLERANCE:g} ({solution.message}): constraint 'equilibrium'"
        )
    alpha_deg = float(np.degrees(state[0]))
    if not in_envelope(vehicle.mach, alpha_deg):
        raise ValueError(
            f"trim {where}: α = {alpha_deg:.4g}° is outside the fits' validity "
            f"{ALPHA_RANGE_DEG[0]:g}-{ALPHA_RANGE_DEG[1]:g}°: constraint 'envelope'"
        )
    if actuation == "surfaces":
        lower, upper = vehicle.actuators.position_limits
        for name, value, lo, up in zip(SURFACE_NAMES, surfaces, lower, upper):
            if not lo <= value <= up:
                raise ValueError(
                    f"trim {where}: needs {name} = {np.degrees(value):.4g}°, "
                    f"beyond its limit ±{np.degrees(up):.4g}°: constraint "
                    "'surface limit'"
                )
        moments = surface_moment(vehicle, surfaces, state[0])
    else:
        moments = direct
    point = TrimPoint(
        vehicle,
        state,
        np.asarray(moments, dtype=float),
        residual,
        surfaces=surfaces,
        actuation=actuation,
        extra_states=extra,
    )
    if actuation == "moments":
        _check_limits(point, options, where)
    return point


def trim_grid(
    machs=(6.0, 8.0, 10.0, 12.0, 15.0),
    altitudes_km=(25.0, 30.0, 35.0),
    *,
    vehicle=None,
    actuation="surfaces",
    options=None,
):
    """:func:`trim_winged_cone` at every (Mach, altitude) of a grid.

    Parameters
    ----------
    machs, altitudes_km : sequence of float
        The grid (default Mach 6-15, 25-35 km).
    vehicle : nsvctl.WingedCone, optional
        Everything but the flight condition (default ``WingedCone()``).
    actuation, options
        As in :func:`trim_winged_cone`.

    Returns
    -------
    dict of (float, float) to TrimPoint
        Keyed by (Mach, altitude in km).
    """
    vehicle = resolve("vehicle", vehicle, WingedCone)
    return {
        (float(m), float(h)): trim_winged_cone(
            vehicle.replace(mach=float(m), altitude=1e3 * float(h)),
            actuation=actuation,
            options=options,
        )
        for m in machs
        for h in altitudes_km
    }
