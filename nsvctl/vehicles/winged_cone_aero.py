"""Aerodynamic coefficients of the winged-cone hypersonic vehicle, Mach >= 4 fits.

The polynomials are those of the function ``high_speed`` in
``GHV_model/Aerodynamic_coefficients.m`` of the public repository
blueWALL-E/GHV_open (commit 38309eb2a51709f287d1268b6166069333614ab3), which
cites AIAA 2007-6626 (doi 10.2514/6.2007-6626) for them; the data go back to
the NASA Langley winged-cone configuration (Shaughnessy et al., NASA
TM-102610, 1990).  A second public transcription is
shizhuozhang/winged-cone-HFV-model-YkZ (``funC_*.m``).  Each helper below
names the variable of ``high_speed`` it evaluates; the code is our own.

Units, as in the source: ``A`` = angle of attack in degrees, ``M`` = Mach
number, elevon deflections (right ``d_re``, left ``d_le``) and rudder ``d_r``
in degrees, sideslip ``beta`` in radians, and the nondimensional rates
p̂ = p b/(2V), q̂ = q c̄/(2V), r̂ = r b/(2V) (p, q, r in rad/s).  The fits are
stated valid for 4 <= Mach <= 24 and 0 <= α <= 12 deg (:func:`in_envelope`,
:func:`check_envelope`).

The coefficients are the positive lift and drag coefficients C_L, C_D, the
side-force coefficient C_Y and the rolling, pitching and yawing moment
coefficients C_l, C_m, C_n, summed as ``high_speed`` sums them (the source
returns the vector [-C_D, C_Y, -C_L, C_l, C_m, C_n]; here C_L and C_D keep
their usual signs).  Some surface polynomials have terms free of the deflection
(e.g. ``Cll_RE`` at 0 deg is 3.57e-4 - ...): they belong to the δ = 0 part,
which is why :func:`surface_increments` subtracts the polynomials at zero
deflection.
"""

from numba import njit

from ..engine.compiled import COMPILE

__all__ = [
    "aero_coefficients",
    "surface_increments",
    "surface_moment_slopes",
    "in_envelope",
    "check_envelope",
    "MACH_RANGE",
    "ALPHA_RANGE_DEG",
]

MACH_RANGE = (4.0, 24.0)
"""Mach range over which the fits are stated valid."""
ALPHA_RANGE_DEG = (0.0, 12.0)
"""Angle-of-attack range (deg) over which the fits are stated valid."""


# --- lift --------------------------------------------------------------------


@njit(**COMPILE, inline="always")
def _cl_basic(M, A):
    """``CLbv`` of ``high_speed``: the lift coefficient of the clean vehicle."""
    AM = A * M
    return (
        -8.19e-02
        + 4.70e-02 * M
        + 1.86e-02 * A
        - 4.73e-04 * AM
        - 9.19e-03 * M**2
        - 1.52e-04 * A**2
        + 5.99e-07 * AM**2
        + 7.74e-04 * M**3
        + 4.08e-06 * A**3
        - 2.93e-05 * M**4
        - 3.91e-07 * A**4
        + 4.12e-07 * M**5
        + 1.30e-08 * A**5
    )


@njit(**COMPILE, inline="always")
def _cl_elevon(M, A, d):
    """``CL_RE`` (``CL_LE`` with d = δ_LE) of ``high_speed``: one elevon's lift."""
    AM = A * M
    return (
        -1.45e-05
        + 1.01e-04 * A
        + 7.10e-06 * M
        - 4.14e-04 * d
        - 3.51e-06 * A * d
        + 4.70e-06 * AM
        + 8.72e-06 * M * d
        - 1.70e-07 * AM * d
    )


# --- drag --------------------------------------------------------------------


@njit(**COMPILE, inline="always")
def _cd_basic(M, A):
    """``CDbv`` of ``high_speed``: the drag coefficient of the clean vehicle."""
    AM = A * M
    return (
        8.717e-02
        - 3.307e-02 * M
        + 3.179e-03 * A
        - 1.250e-04 * AM
        + 5.036e-03 * M**2
        - 1.100e-03 * A**2
        + 1.405e-07 * AM**2
        - 3.658e-04 * M**3
        + 3.175e-04 * A**3
        + 1.274e-05 * M**4
        - 2.985e-05 * A**4
        - 1.705e-07 * M**5
        + 9.766e-07 * A**5
    )


@njit(**COMPILE, inline="always")
def _cd_elevon(M, A, d):
    """``CD_RE`` (``CD_LE`` with d = δ_LE) of ``high_speed``: one elevon's drag."""
    AMd = A * M * d
    return (
        4.5548e-04
        + 2.5411e-05 * A
        - 1.1436e-04 * M
        - 3.6417e-05 * d
        - 5.3015e-07 * AMd
        + 3.2187e-06 * A**2
        + 3.0140e-06 * M**2
        + 6.9629e-06 * d**2
        + 2.1026e-12 * AMd**2
    )


@njit(**COMPILE, inline="always")
def _cd_rudder(M, A, d):
    """``CD_RUD`` of ``high_speed``: the rudder's drag."""
    AMd = A * M * d
    return (
        7.50e-04
        - 2.29e-05 * A
        - 9.69e-05 * M
        - 1.83e-06 * d
        + 9.13e-09 * AMd
        + 8.76e-07 * A**2
        + 2.70e-06 * M**2
        + 1.97e-06 * d**2
        - 1.77e-11 * AMd**2
    )


# --- side force ----------------------------------------------------------------


@njit(**COMPILE, inline="always")
def _cy_beta(M, A):
    """``CYB`` of ``high_speed``: the side-force derivative C_Yβ, per radian."""
    AM = A * M
    return (
        -2.9253e-01 * M
        + 2.8803e-03 * A
        - 2.8943e-04 * AM
        + 5.4822e-02 * M**2
        + 7.3535e-04 * A**2
        - 4.6490e-09 * (A * M**2) ** 2
        - 2.0675e-08 * (A**2 * M) ** 2
        + 4.6205e-06 * AM**2
        + 2.6144e-11 * (A**2 * M**2) ** 2
        - 4.3203e-03 * M**3
        - 3.7405e-04 * A**3
        + 1.5495e-04 * M**4
        + 2.8183e-05 * A**4
        - 2.0829e-06 * M**5
        - 5.2083e-07 * A**5
    )


@njit(**COMPILE, inline="always")
def _cy_elevon(M, A, d):
    """``CY_RE`` of ``high_speed`` (``CY_LE`` is minus this at d = δ_LE)."""
    AMd = A * M * d
    return (
        -1.02e-06
        - 1.12e-07 * A
        + 4.48e-07 * M
        + 2.27e-07 * d
        + 4.11e-09 * AMd
        + 2.82e-09 * A**2
        - 2.36e-08 * M**2
        - 5.04e-08 * d**2
        + 4.50e-14 * AMd**2
    )


@njit(**COMPILE, inline="always")
def _cy_rudder(M, A, d):
    """``CY_RUD`` of ``high_speed``: the rudder's side force."""
    return (
        -1.43e-18
        + 4.86e-20 * A
        + 1.86e-19 * M
        + 3.84e-04 * d
        - 1.17e-05 * A * d
        - 1.07e-05 * M * d
        + 2.60e-07 * A * M * d
    )


# --- rolling moment --------------------------------------------------------------


@njit(**COMPILE, inline="always")
def _cll_beta(M, A):
    """``Cllbv`` of ``high_speed``: the dihedral derivative C_lβ, per radian."""
    AM = A * M
    return (
        -1.402e-01
        + 3.326e-02 * M
        - 7.590e-04 * A
        + 8.596e-06 * AM
        - 3.794e-03 * M**2
        + 2.354e-06 * A**2
        - 1.044e-08 * AM**2
        + 2.219e-04 * M**3
        - 8.964e-18 * A**3
        - 6.462e-06 * M**4
        + 3.803e-19 * A**4
        + 7.419e-08 * M**5
        - 3.353e-21 * A**5
    )


@njit(**COMPILE, inline="always")
def _cll_elevon(M, A, d):
    """``Cll_RE`` of ``high_speed`` (``Cll_LE`` is minus this at d = δ_LE)."""
    AMd = A * M * d
    return (
        3.570e-04
        - 9.569e-05 * A
        - 3.598e-05 * M
        + 1.170e-04 * d
        + 2.794e-08 * AMd
        + 4.950e-06 * A**2
        + 1.411e-06 * M**2
        - 1.160e-06 * d**2
        - 4.641e-11 * AMd**2
    )


@njit(**COMPILE, inline="always")
def _cll_elevon_slope(M, A, d):
    """∂``Cll_RE``/∂d of ``high_speed``, per degree."""
    AM = A * M
    return 1.170e-04 + 2.794e-08 * AM - 2.0 * 1.160e-06 * d - 2.0 * 4.641e-11 * AM**2 * d


@njit(**COMPILE, inline="always")
def _cll_rudder(M, A, d):
    """``Cll_RUD`` of ``high_speed``: the rudder's rolling moment."""
    return (
        -5.0103e-19
        + 6.2723e-20 * A
        + 2.3418e-20 * M
        + 1.1441e-04 * d
        - 2.6824e-06 * A * d
        - 3.4201e-21 * A * M
        - 3.5496e-06 * M * d
        + 5.5547e-08 * A * M * d
    )


@njit(**COMPILE, inline="always")
def _cll_rudder_slope(M, A):
    """∂``Cll_RUD``/∂d of ``high_speed``, per degree (independent of d)."""
    return 1.1441e-04 - 2.6824e-06 * A - 3.5496e-06 * M + 5.5547e-08 * A * M


@njit(**COMPILE, inline="always")
def _cll_p(M, A):
    """``Cllp`` of ``high_speed``: the roll damping C_lp (multiplies p̂)."""
    AM = A * M
    return (
        -2.99e-01
        + 7.47e-02 * M
        + 1.38e-03 * A
        - 8.78e-05 * AM
        - 9.13e-03 * M**2
        - 2.04e-04 * A**2
        - 1.52e-07 * AM**2
        + 5.73e-04 * M**3
        - 3.86e-05 * A**3
        - 1.79e-05 * M**4
        + 4.21e-06 * A**4
        + 2.20e-07 * M**5
        - 1.15e-07 * A**5
    )


@njit(**COMPILE, inline="always")
def _cll_r(M, A):
    """``Cllr`` of ``high_speed``: the cross derivative C_lr (multiplies r̂)."""
    AM = A * M
    return (
        3.82e-01
        - 1.06e-01 * M
        + 1.94e-03 * A
        - 8.15e-05 * AM
        + 1.45e-02 * M**2
        - 9.76e-06 * A**2
        + 4.49e-08 * AM**2
        - 1.02e-03 * M**3
        - 2.70e-07 * A**3
        + 3.56e-05 * M**4
        + 3.19e-08 * A**4
        - 4.81e-07 * M**5
        - 1.06e-09 * A**5
    )


# --- pitching moment -------------------------------------------------------------


@njit(**COMPILE, inline="always")
def _cm_basic(M, A):
    """``Cmbv`` of ``high_speed``: the pitching moment of the clean vehicle."""
    AM = A * M
    return (
        -2.192e-02
        + 7.739e-03 * M
        - 2.260e-03 * A
        + 1.808e-04 * AM
        - 8.849e-04 * M**2
        + 2.616e-04 * A**2
        - 2.880e-07 * AM**2
        + 4.617e-05 * M**3
        - 7.887e-05 * A**3
        - 1.143e-06 * M**4
        + 8.288e-06 * A**4
        + 1.082e-08 * M**5
        - 2.789e-07 * A**5
    )


@njit(**COMPILE, inline="always")
def _cm_elevon(M, A, d):
    """``Cm_RE`` (``Cm_LE`` with d = δ_LE) of ``high_speed``: one elevon's pitching moment."""
    AM = A * M
    return (
        -5.67e-05
        - 6.59e-05 * A
        - 1.51e-06 * M
        + 2.89e-04 * d
        + 4.48e-06 * A * d
        - 4.46e-06 * AM
        - 5.87e-06 * M * d
        + 9.72e-08 * AM * d
    )


@njit(**COMPILE, inline="always")
def _cm_elevon_slope(M, A):
    """∂``Cm_RE``/∂d of ``high_speed``, per degree (independent of d)."""
    return 2.89e-04 + 4.48e-06 * A - 5.87e-06 * M + 9.72e-08 * A * M


@njit(**COMPILE, inline="always")
def _cm_rudder(M, A, d):
    """``Cm_RUD`` of ``high_speed``: the rudder's pitching moment (with the
    source's terms in α and M alone, which do not vanish at d = 0)."""
    return (
        -2.79e-05 * A
        - 5.89e-08 * A**2
        + 1.58e-03 * M**2
        + 6.42e-08 * A**3
        - 6.69e-04 * M**3
        - 2.10e-08 * A**4
        + 1.05e-04 * M**4
        + 1.43e-07 * d**4
        + 3.14e-09 * A**5
        - 7.74e-06 * M**5
        - 4.77e-22 * d**5
        - 2.18e-10 * A**6
        + 2.70e-07 * M**6
        - 3.38e-10 * d**6
        + 5.74e-12 * A**7
        - 3.58e-09 * M**7
        + 2.63e-24 * d**7
    )


@njit(**COMPILE, inline="always")
def _cm_rudder_slope(d):
    """∂``Cm_RUD``/∂d of ``high_speed``, per degree (a function of d alone)."""
    return (
        4.0 * 1.43e-07 * d**3
        - 5.0 * 4.77e-22 * d**4
        - 6.0 * 3.38e-10 * d**5
        + 7.0 * 2.63e-24 * d**6
    )


@njit(**COMPILE, inline="always")
def _cm_q(M, A):
    """``Cm_q`` of ``high_speed``: the pitch damping C_mq (multiplies q̂)."""
    AM = A * M
    return (
        -1.36
        + 3.86e-01 * M
        + 7.85e-04 * A
        + 1.40e-04 * AM
        - 5.42e-02 * M**2
        + 2.36e-03 * A**2
        - 1.95e-06 * AM**2
        + 3.80e-03 * M**3
        - 1.48e-03 * A**3
        - 1.30e-04 * M**4
        + 1.69e-04 * A**4
        + 1.71e-06 * M**5
        - 5.93e-06 * A**5
    )


# --- yawing moment ---------------------------------------------------------------


@njit(**COMPILE, inline="always")
def _cn_beta(M, A):
    """``Cnbv`` of ``high_speed``: the directional derivative C_nβ, per radian."""
    AM = A * M
    return (
        6.9980e-04 * A
        + 5.9115e-02 * M
        - 7.5250e-05 * AM
        + 2.5160e-04 * A**2
        - 1.4824e-02 * M**2
        - 2.1924e-07 * AM**2
        - 1.0777e-04 * A**3
        + 1.2692e-03 * M**3
        + 1.0707e-08 * AM**3
        + 9.4989e-06 * A**4
        - 4.7098e-05 * M**4
        - 5.5472e-11 * AM**4
        - 2.5953e-07 * A**5
        + 6.4284e-07 * M**5
        + 8.5863e-14 * AM**5
    )


@njit(**COMPILE, inline="always")
def _cn_elevon(M, A, d):
    """``Cn_RE`` of ``high_speed`` (``Cn_LE`` is minus this at d = δ_LE)."""
    AMd = A * M * d
    return (
        2.10e-04
        + 1.83e-05 * A
        - 3.56e-05 * M
        - 1.30e-05 * d
        - 8.93e-08 * AMd
        - 6.39e-07 * A**2
        + 8.16e-07 * M**2
        + 1.97e-06 * d**2
        + 1.41e-11 * AMd**2
    )


@njit(**COMPILE, inline="always")
def _cn_elevon_slope(M, A, d):
    """∂``Cn_RE``/∂d of ``high_speed``, per degree."""
    AM = A * M
    return -1.30e-05 - 8.93e-08 * AM + 2.0 * 1.97e-06 * d + 2.0 * 1.41e-11 * AM**2 * d


@njit(**COMPILE, inline="always")
def _cn_rudder(M, A, d):
    """``Cn_RUD`` of ``high_speed``: the rudder's yawing moment."""
    return (
        2.85e-18
        - 3.59e-19 * A
        - 1.26e-19 * M
        - 5.28e-04 * d
        + 1.39e-05 * A * d
        + 1.57e-20 * A * M
        + 1.65e-05 * M * d
        - 3.13e-07 * A * M * d
    )


@njit(**COMPILE, inline="always")
def _cn_rudder_slope(M, A):
    """∂``Cn_RUD``/∂d of ``high_speed``, per degree (independent of d)."""
    return -5.28e-04 + 1.39e-05 * A + 1.65e-05 * M - 3.13e-07 * A * M


@njit(**COMPILE, inline="always")
def _cn_p(M, A):
    """``Cnp`` of ``high_speed``: the cross derivative C_np (multiplies p̂)."""
    return (
        3.68e-01
        - 9.79e-02 * M
        + 7.61e-16 * A
        + 1.24e-02 * M**2
        - 4.64e-16 * A**2
        - 8.05e-04 * M**3
        + 1.01e-16 * A**3
        + 2.57e-05 * M**4
        - 9.18e-18 * A**4
        - 3.20e-07 * M**5
        + 2.96e-19 * A**5
    )


@njit(**COMPILE, inline="always")
def _cn_r(M, A):
    """``Cnr`` of ``high_speed``: the yaw damping C_nr (multiplies r̂)."""
    AM = A * M
    return (
        -2.41
        + 5.96e-01 * M
        - 2.74e-03 * A
        + 2.09e-04 * AM
        - 7.57e-02 * M**2
        + 1.15e-03 * A**2
        - 6.53e-08 * AM**2
        + 4.90e-03 * M**3
        - 3.87e-04 * A**3
        - 1.57e-04 * M**4
        + 3.60e-05 * A**4
        + 1.96e-06 * M**5
        - 1.18e-06 * A**5
    )


# --- public kernels -------------------------------------------------------------


@njit(**COMPILE)  # not inlined: compiled once, called by every block that flies
def aero_coefficients(mach, alpha_deg, beta, d_re, d_le, d_r, p_hat, q_hat, r_hat, out):
    """The six aerodynamic coefficients of the winged cone, Mach >= 4 fits.

    The sums of ``high_speed`` in blueWALL-E/GHV_open
    ``GHV_model/Aerodynamic_coefficients.m``:
    C_L = CLbv + CL_RE + CL_LE, C_D = CDbv + CD_RE + CD_LE + CD_RUD,
    C_Y = CYB β + CY_RE + CY_LE + CY_RUD,
    C_l = Cllbv β + Cll_RE + Cll_LE + Cll_RUD + Cllr r̂ + Cllp p̂,
    C_m = Cmbv + Cm_RE + Cm_LE + Cm_RUD + Cm_q q̂,
    C_n = Cnbv β + Cn_RE + Cn_LE + Cn_RUD + Cnr r̂ + Cnp p̂.

    Parameters
    ----------
    mach : float
        Mach number (fits valid for 4 to 24).
    alpha_deg : float
        Angle of attack, deg (fits valid for 0 to 12).
    beta : float
        Sideslip angle, rad.
    d_re, d_le, d_r : float
        Right elevon, left elevon and rudder deflections, deg.
    p_hat, q_hat, r_hat : float
        Nondimensional rates p b/(2V), q c̄/(2V), r b/(2V) (p, q, r in rad/s).
    out : ndarray, shape (6,)
        Receives C_L, C_D, C_Y, C_l, C_m, C_n (C_L and C_D positive in the
        usual sense; the source returns their negatives).

    Returns
    -------
    ndarray
        ``out``.
    """
    M, A = mach, alpha_deg
    out[0] = _cl_basic(M, A) + _cl_elevon(M, A, d_re) + _cl_elevon(M, A, d_le)
    out[1] = (
        _cd_basic(M, A) + _cd_elevon(M, A, d_re) + _cd_elevon(M, A, d_le) + _cd_rudder(M, A, d_r)
    )
    out[2] = (
        _cy_beta(M, A) * beta
        + _cy_elevon(M, A, d_re)
        - _cy_elevon(M, A, d_le)
        + _cy_rudder(M, A, d_r)
    )
    out[3] = (
        _cll_beta(M, A) * beta
        + _cll_elevon(M, A, d_re)
        - _cll_elevon(M, A, d_le)
        + _cll_rudder(M, A, d_r)
        + _cll_r(M, A) * r_hat
        + _cll_p(M, A) * p_hat
    )
    out[4] = (
        _cm_basic(M, A)
        + _cm_elevon(M, A, d_re)
        + _cm_elevon(M, A, d_le)
        + _cm_rudder(M, A, d_r)
        + _cm_q(M, A) * q_hat
    )
    out[5] = (
        _cn_beta(M, A) * beta
        + _cn_elevon(M, A, d_re)
        - _cn_elevon(M, A, d_le)
        + _cn_rudder(M, A, d_r)
        + _cn_r(M, A) * r_hat
        + _cn_p(M, A) * p_hat
    )
    return out


@njit(**COMPILE)  # not inlined: compiled once, called by every block that flies
def surface_increments(mach, alpha_deg, d_re, d_le, d_r, out):
    """The part of the six coefficients due to the control surfaces.

    C(δ) - C(δ = 0) at the same Mach and α, from the surface polynomials of
    ``high_speed`` (blueWALL-E/GHV_open ``GHV_model/Aerodynamic_coefficients.m``);
    their deflection-free terms stay in the δ = 0 part, so that
    :func:`aero_coefficients` at zero deflections plus these increments is the
    total up to rounding.  The increments do not depend on β or the rates.

    Parameters
    ----------
    mach : float
        Mach number.
    alpha_deg : float
        Angle of attack, deg.
    d_re, d_le, d_r : float
        Right elevon, left elevon and rudder deflections, deg.
    out : ndarray, shape (6,)
        Receives ΔC_L, ΔC_D, ΔC_Y, ΔC_l, ΔC_m, ΔC_n.

    Returns
    -------
    ndarray
        ``out``.
    """
    M, A = mach, alpha_deg
    out[0] = _cl_elevon(M, A, d_re) + _cl_elevon(M, A, d_le) - 2.0 * _cl_elevon(M, A, 0.0)
    out[1] = (
        _cd_elevon(M, A, d_re)
        + _cd_elevon(M, A, d_le)
        - 2.0 * _cd_elevon(M, A, 0.0)
        + _cd_rudder(M, A, d_r)
        - _cd_rudder(M, A, 0.0)
    )
    out[2] = (
        _cy_elevon(M, A, d_re)
        - _cy_elevon(M, A, d_le)
        + _cy_rudder(M, A, d_r)
        - _cy_rudder(M, A, 0.0)
    )
    out[3] = (
        _cll_elevon(M, A, d_re)
        - _cll_elevon(M, A, d_le)
        + _cll_rudder(M, A, d_r)
        - _cll_rudder(M, A, 0.0)
    )
    out[4] = (
        _cm_elevon(M, A, d_re)
        + _cm_elevon(M, A, d_le)
        - 2.0 * _cm_elevon(M, A, 0.0)
        + _cm_rudder(M, A, d_r)
        - _cm_rudder(M, A, 0.0)
    )
    out[5] = (
        _cn_elevon(M, A, d_re)
        - _cn_elevon(M, A, d_le)
        + _cn_rudder(M, A, d_r)
        - _cn_rudder(M, A, 0.0)
    )
    return out


@njit(**COMPILE, inline="always")
def surface_moment_slopes(mach, alpha_deg, d_re, d_le, d_r, out):
    """The control derivatives ∂(C_l, C_m, C_n)/∂(δ_RE, δ_LE, δ_R), per degree.

    Analytic derivatives of the surface polynomials of ``high_speed``
    (blueWALL-E/GHV_open ``GHV_model/Aerodynamic_coefficients.m``) at the given
    deflections; the left elevon enters C_l and C_n with the opposite sign of
    the right one (``Cll_LE``, ``Cn_LE`` of the source).

    Parameters
    ----------
    mach : float
        Mach number.
    alpha_deg : float
        Angle of attack, deg.
    d_re, d_le, d_r : float
        Right elevon, left elevon and rudder deflections, deg.
    out : ndarray, shape (3, 3)
        Receives the slopes: row = moment (C_l, C_m, C_n), column = surface
        (δ_RE, δ_LE, δ_R), per degree.

    Returns
    -------
    ndarray
        ``out``.
    """
    M, A = mach, alpha_deg
    out[0, 0] = _cll_elevon_slope(M, A, d_re)
    out[0, 1] = -_cll_elevon_slope(M, A, d_le)
    out[0, 2] = _cll_rudder_slope(M, A)
    out[1, 0] = _cm_elevon_slope(M, A)
    out[1, 1] = _cm_elevon_slope(M, A)
    out[1, 2] = _cm_rudder_slope(d_r)
    out[2, 0] = _cn_elevon_slope(M, A, d_re)
    out[2, 1] = -_cn_elevon_slope(M, A, d_le)
    out[2, 2] = _cn_rudder_slope(M, A)
    return out


@njit(**COMPILE, inline="always")
def in_envelope(mach, alpha_deg):
    """Whether (Mach, α) lies where the fits are stated valid.

    Parameters
    ----------
    mach : float
        Mach number.
    alpha_deg : float
        Angle of attack, deg.

    Returns
    -------
    bool
        ``True`` for 4 <= Mach <= 24 and 0 <= α <= 12 deg (``False`` for NaN).
    """
    return (
        MACH_RANGE[0] <= mach <= MACH_RANGE[1]
        and ALPHA_RANGE_DEG[0] <= alpha_deg <= ALPHA_RANGE_DEG[1]
    )


def check_envelope(mach, alpha_deg, where=""):
    """Raise ``ValueError`` unless (Mach, α) lies in the fits' stated envelope.

    Parameters
    ----------
    mach : float
        Mach number.
    alpha_deg : float
        Angle of attack, deg.
    where : str, optional
        What the values belong to, put before the message.

    Raises
    ------
    ValueError
        Naming the value and the rule, e.g. ``Mach=3.2: the winged-cone fits
        are valid for 4 <= Mach <= 24``.
    """
    prefix = f"{where}: " if where else ""
    if not MACH_RANGE[0] <= mach <= MACH_RANGE[1]:
        raise ValueError(
            f"{prefix}Mach={mach:g}: the winged-cone fits are valid for "
            f"{MACH_RANGE[0]:g} <= Mach <= {MACH_RANGE[1]:g}"
        )
    if not ALPHA_RANGE_DEG[0] <= alpha_deg <= ALPHA_RANGE_DEG[1]:
        raise ValueError(
            f"{prefix}alpha={alpha_deg:g} deg: the winged-cone fits are valid for "
            f"{ALPHA_RANGE_DEG[0]:g} <= alpha <= {ALPHA_RANGE_DEG[1]:g} deg"
        )
