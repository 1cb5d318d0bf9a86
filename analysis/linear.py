"""Linearization of the NSV plant around a trim, with `control.linearize`.

`control.linearize` takes one-sided differences with one absolute step for
every variable (``eps``, default 1e-6).  The NSV's variables differ by
six orders of magnitude (rad against N·m): a 1e-6 N·m step on a moment moves
ẋ by 1e-13, at the level of round-off.  :func:`linearize_trim` therefore
linearizes a *scaled* copy of the plant, whose state and input are the
plant's divided by a per-variable scale (1 rad, 1 rad/s, the moment
saturation level in N·m), and takes the mean of a forward (``eps = +h``) and a
backward (``eps = -h``) linearization: a central difference, error O(h²).
"""

from dataclasses import dataclass

import numpy as np
import control

from nsvctl import CascadeOptions, Vehicle
from nsvctl.vehicles.nsv import (
    STATE_NAMES,
    MOMENT_NAMES,
    SLOW_DISTURBANCE_NAMES,
    FAST_DISTURBANCE_NAMES,
)
from nsvctl.validate import check_positive

from .trim import TrimPoint, plant_of, resolve, trim

__all__ = ["LinearModel", "linearize_trim", "controllability", "linear_models", "VEHICLE_CASES"]

VEHICLE_CASES = {
    "nominal": Vehicle(),
    "eps-10%": Vehicle(eps_F=-0.1, eps_M=-0.1),
    "eps+10%": Vehicle(eps_F=0.1, eps_M=0.1),
}
"""The vehicles of the linear study: nominal and the ±10 % uncertainty of §5."""


def _moment_scale(options):
    """Per-axis moment scale (N·m): the larger saturation level in magnitude."""
    upper, lower = options.moment_limits.arrays(3)
    return np.maximum(upper, -lower)


def linearize_trim(point, *, step=1e-5, options=None, name="nsv_linear"):
    """The plant (1)-(2) linearized at a trim: a labelled `control.StateSpace`.

    Parameters
    ----------
    point : TrimPoint
        The operating point (its vehicle is the plant linearized).  For the
        winged cone the surfaces (and V, h, γ) are held at the trim and the
        inputs are its direct moments, which enter as the surfaces' moment
        does: the model a moment-commanding controller is designed on.
    step : float
        Relative difference step h (> 0) on the scaled variables: h rad,
        h rad/s, h times the saturation level in N·m.
    options : nsvctl.CascadeOptions, optional
        Supplies the moment scale (saturation levels).
    name : str
        System name.

    Returns
    -------
    control.StateSpace
        States and outputs ``alpha .. r``, inputs ``l_ctrl, m_ctrl, n_ctrl,
        d_s[0..2], d_f[0..2]`` (the plant's signals, as deviations from the
        trim); C = I, D = 0.
    """
    if not isinstance(point, TrimPoint):
        raise ValueError(f"point={point!r}: must be an nsvctl.analysis.trim.TrimPoint")
    check_positive("step", step)
    options = resolve("options", options, CascadeOptions)
    plant = plant_of(point.vehicle)
    moment = _moment_scale(options)
    input_scale = np.concatenate([moment, np.ones(3), moment])
    held_inputs, held_states = point.inputs[9:], point.extra_states  # surfaces; V, h, γ

    def scaled_rhs(t, z, w, params):
        u = np.concatenate([input_scale * np.asarray(w, dtype=float), held_inputs])
        return plant.dynamics(t, np.concatenate([z, held_states]), u)[:6]

    scaled = control.nlsys(scaled_rhs, lambda t, z, w, params: z, states=6, inputs=9, outputs=6)
    w0 = point.inputs[:9] / input_scale
    forward, backward = (
        control.linearize(scaled, point.state, w0, eps=eps) for eps in (step, -step)
    )
    A = (forward.A + backward.A) / 2
    B = (forward.B + backward.B) / 2 / input_scale
    return control.ss(
        A,
        B,
        np.eye(6),
        np.zeros((6, 9)),
        name=name,
        states=list(STATE_NAMES),
        outputs=list(STATE_NAMES),
        inputs=list(MOMENT_NAMES + SLOW_DISTURBANCE_NAMES + FAST_DISTURBANCE_NAMES),
    )


def controllability(system, options=None):
    """Controllability of a linear NSV model from the three control moments.

    The moments are scaled by their saturation levels (one unit = full
    authority) so that the numbers compare rad/s with N·m on equal terms.

    Parameters
    ----------
    system : control.StateSpace
        From :func:`linearize_trim` (the first three inputs are the moments).
    options : nsvctl.CascadeOptions, optional
        Saturation levels.

    Returns
    -------
    dict
        ``rank`` (of the scaled controllability matrix), ``condition`` (its
        2-norm condition number σ_max/σ_min, ``inf`` if singular),
        ``pbh_margin`` (min over the eigenvalues λ of A of σ_min([A - λI, B̃]):
        the distance, in scaled units, to losing a mode's controllability).
    """
    options = resolve("options", options, CascadeOptions)
    A = system.A
    B = system.B[:, :3] * _moment_scale(options)
    matrix = control.ctrb(A, B)
    sv = np.linalg.svd(matrix, compute_uv=False)
    n = A.shape[0]
    pbh = min(
        np.linalg.svd(np.hstack([A - lam * np.eye(n), B]), compute_uv=False)[-1]
        for lam in np.linalg.eigvals(A)
    )
    return {
        "rank": int(np.linalg.matrix_rank(matrix)),
        "condition": float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf"),
        "pbh_margin": float(pbh),
    }


@dataclass(frozen=True)
class LinearModel:
    """A trim and the plant linearized there.

    Attributes
    ----------
    point : TrimPoint
    system : control.StateSpace
        From :func:`linearize_trim`.
    eigenvalues : ndarray
        Eigenvalues of A (1/s).
    controllability : dict
        From :func:`controllability`.
    """

    point: TrimPoint
    system: control.StateSpace
    eigenvalues: np.ndarray
    controllability: dict


def linear_models(
    alpha=0.0, beta=np.radians(2.0), mu=np.radians(5.0), *, vehicles=None, options=None, step=1e-5
):
    """Trim and linearize each vehicle at one attitude.

    Parameters
    ----------
    alpha, beta, mu : float
        Attitude (rad); ``alpha=None`` for the level trim (q = 0).  Default:
        the means of the §5 commands (α_d averages 0; β_d = 2°, μ_d = 5°).
    vehicles : dict of str to nsvctl.Vehicle, optional
        Default :data:`VEHICLE_CASES` (nominal, ε = ±10 %).
    options : nsvctl.CascadeOptions, optional
        Limits the trims must respect, and the moment scale.
    step : float
        Relative difference step of :func:`linearize_trim`.

    Returns
    -------
    dict of str to LinearModel
    """
    vehicles = VEHICLE_CASES if vehicles is None else vehicles
    out = {}
    for label, vehicle in vehicles.items():
        point = trim(vehicle, alpha, beta, mu, options=options)
        system = linearize_trim(point, step=step, options=options, name=f"nsv_linear_{label}")
        out[label] = LinearModel(
            point, system, np.linalg.eigvals(system.A), controllability(system, options)
        )
    return out
