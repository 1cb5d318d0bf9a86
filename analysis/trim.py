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

from dataclasses import dataclass

import numpy as np
import control

from nsvctl import CascadeOptions, Vehicle, nsv_plant
from nsvctl.plant import STATE_NAMES, MOMENT_NAMES
from nsvctl.validate import check_finite

__all__ = ["TrimPoint", "trim", "resolve", "RESIDUAL_TOLERANCE"]

#: Largest accepted max |ẋ| at a trim (rad/s and rad/s²).
RESIDUAL_TOLERANCE = 1e-9

_ALPHA, _BETA, _MU, _Q = 0, 1, 2, 4
_DISTURBANCE_INPUTS = list(range(3, 9))  # d_s[0..2], d_f[0..2]: held at zero


def resolve(name, value, cls):
    """``cls()`` if ``value`` is None, else ``value`` checked to be a ``cls``.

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
    """
    vehicle: Vehicle
    state: np.ndarray
    moments: np.ndarray
    residual: float

    @property
    def inputs(self):
        """The plant input vector (9,): the moments and six zero disturbances."""
        return np.concatenate([self.moments, np.zeros(6)])

    def summary(self):
        """The trim in engineering units: ``{alpha_deg, ..., r_degps, l_ctrl_Nm, ..., residual}``."""
        out = {f"{n}_deg": float(np.degrees(v)) for n, v in zip(STATE_NAMES[:3], self.state[:3])}
        out.update({f"{n}_degps": float(np.degrees(v))
                    for n, v in zip(STATE_NAMES[3:], self.state[3:])})
        out.update({f"{n}_Nm": float(v) for n, v in zip(MOMENT_NAMES, self.moments)})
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
                "(CascadeOptions.rate_limit_deg): constraint 'rate limit'")
    m_up, m_lo = options.moment_limits.arrays(3)
    for name, value, up, lo in zip(MOMENT_NAMES, point.moments, m_up, m_lo):
        if not lo <= value <= up:
            raise ValueError(
                f"trim {where}: needs {name} = {value:.4g} N·m, beyond the moment saturation "
                f"[{lo:.4g}, {up:.4g}] N·m (CascadeOptions.moment_upper/moment_lower): "
                "constraint 'moment saturation'")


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
        raise ValueError(f"beta={beta!r} rad ({np.degrees(beta):.4g}°): |β| must be < 90°, "
                         "G_s is singular at |β| = 90°: constraint 'unreachable attitude'")
    where = (f"at alpha={'free' if alpha is None else f'{np.degrees(alpha):.4g}°'}, "
             f"beta={np.degrees(beta):.4g}°, mu={np.degrees(mu):.4g}°")
    plant = nsv_plant(vehicle)
    if alpha is None:
        c = vehicle.constants()  # start from the lift balance L = m g cos μ
        x0 = np.array([c.m * c.g * np.cos(mu) / (c.qS * c.CLa), beta, mu, 0.0, 0.0, 0.0])
        fixed_outputs, fixed_states = [_BETA, _MU], [_Q]
    else:
        x0 = np.array([alpha, beta, mu, 0.0, 0.0, 0.0])
        fixed_outputs, fixed_states = [_ALPHA, _BETA, _MU], None
    op = control.find_operating_point(
        plant, x0, np.zeros(9), y0=x0, iy=fixed_outputs, ix=fixed_states,
        iu=_DISTURBANCE_INPUTS, return_result=True)
    if not op.result.success:
        raise ValueError(f"trim {where}: find_operating_point failed ({op.result.message})")
    state, inputs = np.asarray(op.states, dtype=float), np.asarray(op.inputs, dtype=float)
    residual = float(np.max(np.abs(plant.dynamics(0.0, state, inputs))))
    if residual > RESIDUAL_TOLERANCE:
        raise ValueError(f"trim {where}: residual max|ẋ| = {residual:.3g} exceeds "
                         f"{RESIDUAL_TOLERANCE:g}: constraint 'equilibrium'")
    point = TrimPoint(vehicle, state, inputs[:3].copy(), residual)
    _check_limits(point, options, where)
    return point
