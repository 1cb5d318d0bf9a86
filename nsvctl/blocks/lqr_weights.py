"""The LQR baselines' settings as data: Bryson sizes and the anti-windup time constant.

A baseline (:class:`LQRBaseline`) is a name, the sizes Bryson's rule makes Q and R of
(:class:`BrysonWeights`) and the back-calculation time constant; each is validated at
construction, with a `ValueError` that names the parameter, the value and the rule.  Gains
files (:mod:`nsvctl.files.gains_file`) read and write them; the design on the linearized
plant and the loop around a vehicle are :mod:`nsvctl.analysis.lqr`
(:func:`~nsvctl.analysis.lqr.design_baseline`, :func:`~nsvctl.analysis.lqr.baseline_loop`).
"""

from dataclasses import dataclass
import warnings

import numpy as np

from ..validate import check_positive

__all__ = [
    "BrysonWeights",
    "LQRBaseline",
    "WEIGHT_AXES",
    "TRACKING_AXES",
    "per_axis",
    "axis_values",
]


WEIGHT_AXES = {
    "attitude_deg": ("alpha", "beta", "mu"),
    "rate_deg": ("p", "q", "r"),
    "integral_time": ("alpha", "beta", "mu"),
}
"""The axes of each Bryson size: attitude errors and their integrals on α, β, μ, rate
deviations on p, q, r (the names of per-axis tuned weights, ``rate_deg.q``...)."""
TRACKING_AXES = ("l", "m", "n")
"""The axes of the anti-windup time constant: the moments l, m, n whose deficit it feeds back."""


def per_axis(name, value):
    """A positive size for every axis: a number (the same on the three axes, kept as a
    float) or three numbers (kept as a tuple).

    Parameters
    ----------
    name : str
        The parameter's name, for the error.
    value : float or sequence of 3 float
        The size.

    Returns
    -------
    float or tuple of 3 float

    Raises
    ------
    ValueError
        Not a positive number nor three of them; the message names ``name``.
    """
    if isinstance(value, (list, tuple, np.ndarray)):
        if len(value) != 3:
            raise ValueError(f"{name}={list(value)!r}: must be one number or three (one per axis)")
        return tuple(check_positive(f"{name}[{i}]", v) for i, v in enumerate(value))
    return check_positive(name, value)


def axis_values(value):
    """The three per-axis values of a :func:`per_axis` size.

    Parameters
    ----------
    value : float or tuple of 3 float
        A :func:`per_axis` size.

    Returns
    -------
    tuple of 3 float
    """
    return tuple(value) if isinstance(value, tuple) else (value,) * 3


@dataclass(frozen=True)
class BrysonWeights:
    """Q and R by Bryson's rule: each weight is 1 / (largest acceptable value)².

    Each size is one number (the same on the three axes) or three (per axis,
    :data:`WEIGHT_AXES`).

    Parameters
    ----------
    attitude_deg : float or sequence of 3 floats
        Acceptable attitude tracking error (deg) on α, β, μ.
    rate_deg : float or sequence of 3 floats
        Acceptable body-rate deviation from the reference (deg/s) on p, q, r.
    integral_time : float or sequence of 3 floats
        Acceptable integral of the attitude error, as a time (s): the integral
        states are weighted by 1 / (attitude_deg · integral_time)², axis by
        axis.  A shorter time means a stronger integral action.

    Raises
    ------
    ValueError
        A size that is not positive, or not one number or three.

    Notes
    -----
    The moments are weighted by 1 / M_max², M_max the smaller saturation level
    of each axis (1.4e6 N·m in §5): full authority costs as much as the
    acceptable errors.
    """

    attitude_deg: float = 0.1
    rate_deg: float = 20.0
    integral_time: float = 1.0

    def __post_init__(self):
        for name in WEIGHT_AXES:
            object.__setattr__(self, name, per_axis(f"BrysonWeights.{name}", getattr(self, name)))

    def sizes(self, moment_limits):
        """Bryson sizes in SI: (9,) for [α, β, μ, p, q, r, e_int] and (3,) for the moments."""
        att = np.radians(axis_values(self.attitude_deg))
        rate = np.radians(axis_values(self.rate_deg))
        upper, lower = moment_limits.arrays(3)
        return (
            np.concatenate([att, rate, att * np.array(axis_values(self.integral_time))]),
            np.minimum(upper, -lower),
        )

    def matrices(self, moment_limits):
        """(Q, R): Q (9, 9) on [α, β, μ, p, q, r, e_int], R (3, 3) on the moments (SI)."""
        state_sizes, moment_sizes = self.sizes(moment_limits)
        return np.diag(1.0 / np.square(state_sizes)), np.diag(1.0 / np.square(moment_sizes))


@dataclass(frozen=True)
class LQRBaseline:
    """A named LQR baseline: Bryson weights and the anti-windup setting.

    Its design is :func:`nsvctl.analysis.lqr.design_baseline`, its closed loop around a
    vehicle :func:`nsvctl.analysis.lqr.baseline_loop`.

    Parameters
    ----------
    name : str
        Label, also the loop's system name (non-empty, no ``"."``).
    weights : BrysonWeights
    tracking_time : float, sequence of 3 floats or None
        Back-calculation time constant (s), one or one per moment l, m, n;
        ``None`` = no anti-windup.
    """

    name: str
    weights: BrysonWeights
    tracking_time: float = None

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name or "." in self.name:
            raise ValueError(
                f"LQRBaseline.name={self.name!r}: must be a non-empty string "
                "without '.' (it names a python-control system)"
            )
        if not isinstance(self.weights, BrysonWeights):
            raise ValueError(f"LQRBaseline.weights={self.weights!r}: must be a BrysonWeights")
        if self.tracking_time is not None:
            object.__setattr__(
                self, "tracking_time", per_axis("LQRBaseline.tracking_time", self.tracking_time)
            )

    @property
    def controller(self):
        """The controller id: ``"lqr"``, or ``"lqr_aw"`` with anti-windup."""
        return "lqr" if self.tracking_time is None else "lqr_aw"

    def design(self, options=None, vehicle=None):
        """Deprecated (removed in 0.5.0): :func:`nsvctl.analysis.lqr.design_baseline`."""
        warnings.warn(
            "LQRBaseline.design is deprecated: use nsvctl.analysis.lqr.design_baseline",
            DeprecationWarning,
            stacklevel=2,
        )
        from nsvctl.analysis.lqr import design_baseline

        return design_baseline(self, options, vehicle)

    def loop(self, vehicle=None, options=None, design=None):
        """Deprecated (removed in 0.5.0): :func:`nsvctl.analysis.lqr.baseline_loop`."""
        warnings.warn(
            "LQRBaseline.loop is deprecated: use nsvctl.analysis.lqr.baseline_loop",
            DeprecationWarning,
            stacklevel=2,
        )
        from nsvctl.analysis.lqr import baseline_loop

        return baseline_loop(self, vehicle, options, design)
