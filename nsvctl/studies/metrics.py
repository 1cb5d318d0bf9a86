"""The metrics of an attitude run, defined once.

One compiled accumulator (:func:`accumulate`) takes the signals of one time
point; the compiled loops call it at every grid point while they run (it is the
per-step hook registered with the engine, :mod:`nsvctl.engine.registry`, so a batch can
keep nothing but the metrics), and :func:`response_metrics` feeds it the samples of a stored
response.  :func:`finalize` turns accumulators into the dict of :data:`KEYS`.

Definitions (errors in deg, moments in N·m):

* ``{angle}_rms_deg``, ``{angle}_max_deg``: RMS and maximum of the tracking
  error α - α_d (β, μ) over t >= t_skip;
* ``{moment}_peak_pos_Nm``, ``_peak_neg_Nm``: largest and smallest applied
  moment over the whole run;
* ``{moment}_sat_fraction``: fraction of the grid points at which the command
  v_M is outside the moment limits;
* ``{moment}_rms_Nm``: RMS of the applied moment over the whole run (control
  effort);
* ``{moment}_chatter_Nmps``: the chattering index, RMS of the applied moment's
  rate dM/dt (finite differences between grid points) over the steps that end
  at t >= t_skip (N·m/s);
* ``finite``: every signal finite;
* with the observer signals, ``D_s[i]_rms_err`` and ``D_f[i]_rms_err``: RMS of
  D - D̂ (filtered estimate, SI units) over t >= t_skip, and ``..._rel_err``:
  that over the peak |D_i| after t_skip.
"""

import numpy as np
from numba import njit

from ..engine.compiled import COMPILE
from ..engine.registry import StepHook, register_step_hook
from ..vehicles.nsv import MOMENT_NAMES, DISTURBANCE_NAMES

__all__ = [
    "TRACKING_SIGNALS",
    "OBSERVER_SIGNALS",
    "KEYS",
    "TRACKING_KEYS",
    "NACC",
    "accumulate",
    "finalize",
    "metric_unit",
    "metric_label",
    "metric_settings",
    "response_metrics",
    "surface_metrics",
    "envelope_fraction",
]

ANGLES = ("alpha", "beta", "mu")
"""The attitude angles whose tracking errors the metrics measure."""
TRACKING_SIGNALS = (
    ANGLES + ("alpha_d", "beta_d", "mu_d") + MOMENT_NAMES + tuple(f"v_M[{i}]" for i in range(3))
)
"""Signals of the tracking metrics, in the order the accumulator reads them."""
OBSERVER_SIGNALS = (
    DISTURBANCE_NAMES
    + tuple(f"Dhat_s[{i}]" for i in range(3))
    + tuple(f"Dhat_f[{i}]" for i in range(3))
)
"""Signals of the observer metrics: the true D, then the estimates D̂."""

# Layout of one accumulator.
_N_ALL, _N_LATE, _FINITE = 0, 1, 2
_ERR2, _ERRMAX, _PEAKPOS, _PEAKNEG, _NSAT, _DERR2, _DMAX = 3, 6, 9, 12, 15, 18, 24
_M2, _DM2, _PREVM, _PREVT, _N_RATE = 30, 33, 36, 39, 40
NACC = 41
"""Length of one accumulator."""

TRACKING_KEYS = tuple(
    [f"{a}_{m}" for a in ANGLES for m in ("rms_deg", "max_deg")]
    + [
        f"{n}_{m}"
        for n in MOMENT_NAMES
        for m in ("peak_pos_Nm", "peak_neg_Nm", "sat_fraction", "rms_Nm", "chatter_Nmps")
    ]
    + ["finite"]
)
"""Keys of the tracking metrics of a run: errors of the angles (deg), moments (N·m), saturation
fractions and chatter, and whether the run stayed finite."""
KEYS = TRACKING_KEYS + tuple(
    f"{label}_{m}" for label in DISTURBANCE_NAMES for m in ("rms_err", "rel_err")
)
"""Keys of :func:`finalize`, in order."""


_UNITS = (("_deg", "°"), ("_Nmps", "N·m/s"), ("_Nm", "N·m"), ("_fraction", ""))
"""Units of the metrics, by the ending of their names."""


def metric_unit(key):
    """The unit of a metric of :data:`KEYS` (``"°"``, ``"N·m"``, ``"N·m/s"``; ``""``
    for a fraction or an SI estimation error).

    Parameters
    ----------
    key : str

    Returns
    -------
    str
    """
    return next((unit for end, unit in _UNITS if key.endswith(end)), "")


_WHAT = (
    ("_rms_deg", "RMS {} error"),
    ("_max_deg", "max |{} error|"),
    ("_peak_pos_Nm", "largest {}"),
    ("_peak_neg_Nm", "smallest {}"),
    ("_sat_fraction", "{} saturated (time fraction)"),
    ("_rms_Nm", "RMS {}"),
    ("_chatter_Nmps", "chattering of {} (RMS rate)"),
    ("_rms_err", "RMS error of the estimate of {}"),
    ("_rel_err", "relative error of the estimate of {}"),
)
"""What a metric is, by the ending of its name; ``{}`` is the signal (:func:`metric_label`)."""
_SYMBOLS = {
    "alpha": "α",
    "beta": "β",
    "mu": "μ",
    "l_ctrl": "roll moment l",
    "m_ctrl": "pitch moment m",
    "n_ctrl": "yaw moment n",
}
"""The signals of the metrics' names as a figure writes them."""


def metric_label(key, unit=True):
    """What metric ``key`` of :data:`KEYS` is, in words, e.g. ``"RMS α error (°)"``.

    Errors are those after the transient (t >= t_skip); the unit is that of
    :func:`metric_unit`.

    Parameters
    ----------
    key : str
    unit : bool
        Append the unit in parentheses (none for a fraction).

    Returns
    -------
    str
        ``key`` itself for a name that is not a metric's.
    """
    end, what = next(((e, w) for e, w in _WHAT if key.endswith(e)), (None, None))
    if end is None:
        return key
    signal = key[: -len(end)]
    text = what.format(_SYMBOLS.get(signal, signal))
    return f"{text} ({metric_unit(key)})" if unit and metric_unit(key) else text


def metric_settings(moment_limits, t_skip, observer=True):
    """The settings vector of :func:`accumulate`: t_skip, moment limits, observer flag.

    Parameters
    ----------
    moment_limits : SaturationLimits
        The moment limits (N·m) the saturation fractions count against.
    t_skip : float
        Time (s) before which the tracking errors are not counted.
    observer : bool
        Whether the observer metrics are accumulated too.

    Returns
    -------
    ndarray (8,)
        t_skip, the three upper limits, the three lower limits, the observer flag (1 or 0).
    """
    upper, lower = moment_limits.arrays(3)
    return np.concatenate([[float(t_skip)], upper, lower, [1.0 if observer else 0.0]])


def new_accumulators(n):
    """``n`` accumulators, ready for :func:`accumulate`."""
    acc = np.zeros((n, NACC))
    acc[:, _FINITE] = 1.0
    acc[:, _PEAKPOS : _PEAKPOS + 3], acc[:, _PEAKNEG : _PEAKNEG + 3] = -np.inf, np.inf
    return acc


@njit(**COMPILE)
def accumulate(acc, t, w, mp):
    """Add the time point (t, w) to the accumulator ``acc``.

    ``mp = (positions, settings)``: the positions in ``w`` of
    :data:`TRACKING_SIGNALS` then (if the settings' observer flag is set)
    :data:`OBSERVER_SIGNALS`, and :func:`metric_settings`.  Nothing is done
    if ``acc`` is empty.

    Parameters
    ----------
    acc : ndarray (NACC,)
        The accumulator, updated in place (empty: nothing to do).
    t : float
        Time of the point (s).
    w : ndarray
        The loop's signals at ``t``.
    mp : tuple (ndarray of int, ndarray)
        The positions in ``w`` and the :func:`metric_settings`.
    """
    if acc.size == 0:
        return
    idx, settings = mp
    t_skip, observer = settings[0], settings[7] > 0.0
    acc[_N_ALL] += 1.0
    for j in range(idx.size):
        if not np.isfinite(w[idx[j]]):
            acc[_FINITE] = 0.0
    for i in range(3):
        moment, v_M = w[idx[6 + i]], w[idx[9 + i]]
        acc[_PEAKPOS + i] = max(acc[_PEAKPOS + i], moment)
        acc[_PEAKNEG + i] = min(acc[_PEAKNEG + i], moment)
        if v_M > settings[1 + i] or v_M < settings[4 + i]:
            acc[_NSAT + i] += 1.0
        acc[_M2 + i] += moment * moment
    if acc[_N_ALL] > 1.0 and t >= t_skip:  # the step that ends at t
        h = t - acc[_PREVT]
        acc[_N_RATE] += 1.0
        for i in range(3):
            rate = (w[idx[6 + i]] - acc[_PREVM + i]) / h
            acc[_DM2 + i] += rate * rate
    acc[_PREVT] = t
    for i in range(3):
        acc[_PREVM + i] = w[idx[6 + i]]
    if t >= t_skip:
        acc[_N_LATE] += 1.0
        for i in range(3):
            e = w[idx[i]] - w[idx[3 + i]]
            acc[_ERR2 + i] += e * e
            acc[_ERRMAX + i] = max(acc[_ERRMAX + i], abs(e))
        if observer:
            for i in range(6):
                D = w[idx[12 + i]]
                e = D - w[idx[18 + i]]
                acc[_DERR2 + i] += e * e
                acc[_DMAX + i] = max(acc[_DMAX + i], abs(D))


@njit(**COMPILE)
def _accumulate_series(acc, t, W, mp):
    for k in range(t.size):
        accumulate(acc, t[k], W[k], mp)


def finalize(acc, failed=None, observer=True):
    """The metrics of accumulators ``acc`` (N, :data:`NACC`): dict of arrays (N,).

    ``failed`` (bool (N,)) marks runs that diverged: their metrics are NaN and
    ``finite`` False.  Each metric is computed for every channel at once (one array
    operation per kind of metric, the same arithmetic per element).

    Parameters
    ----------
    acc : ndarray (N, NACC)
        One accumulator per run.
    failed : ndarray of bool (N,), optional
        Runs that diverged (default: none).
    observer : bool
        Whether the observer metrics are included.

    Returns
    -------
    dict of str to ndarray (N,)
        :data:`KEYS` (:data:`TRACKING_KEYS` without the observer) to the values of each run.
    """
    a = np.ascontiguousarray(np.asarray(acc, dtype=float).T)  # (NACC, N): rows per case
    failed = np.zeros(a.shape[1], dtype=bool) if failed is None else failed
    late, total = a[_N_LATE], a[_N_ALL]
    finite = (a[_FINITE] > 0) & ~failed
    with np.errstate(invalid="ignore", divide="ignore"):
        rms_deg = np.degrees(np.sqrt(a[_ERR2 : _ERR2 + 3] / late))
        max_deg = np.degrees(a[_ERRMAX : _ERRMAX + 3])
        peak_pos, peak_neg = a[_PEAKPOS : _PEAKPOS + 3].copy(), a[_PEAKNEG : _PEAKNEG + 3].copy()
        sat = a[_NSAT : _NSAT + 3] / total
        rms_Nm = np.sqrt(a[_M2 : _M2 + 3] / total)
        chatter = np.sqrt(a[_DM2 : _DM2 + 3] / a[_N_RATE])
        blocks = [rms_deg, max_deg, peak_pos, peak_neg, sat, rms_Nm, chatter]
        if observer:
            err, amp = np.sqrt(a[_DERR2 : _DERR2 + 6] / late), a[_DMAX : _DMAX + 6]
            rel = np.divide(err, amp, out=np.full_like(err, np.nan), where=amp > 0)
            blocks += [err, rel]
    for block in blocks:
        block[:, ~finite] = np.nan
    out = {}
    for i, name in enumerate(ANGLES):
        out[f"{name}_rms_deg"], out[f"{name}_max_deg"] = rms_deg[i], max_deg[i]
    for i, name in enumerate(MOMENT_NAMES):
        out[f"{name}_peak_pos_Nm"], out[f"{name}_peak_neg_Nm"] = peak_pos[i], peak_neg[i]
        out[f"{name}_sat_fraction"], out[f"{name}_rms_Nm"] = sat[i], rms_Nm[i]
        out[f"{name}_chatter_Nmps"] = chatter[i]
    out["finite"] = finite
    if observer:
        for i, label in enumerate(DISTURBANCE_NAMES):
            out[f"{label}_rms_err"], out[f"{label}_rel_err"] = err[i], rel[i]
    return out


def response_metrics(response, moment_limits, t_skip=5.0, observer=True, extra=None):
    """The metrics of a stored response (the same accumulator as the compiled loops).

    Parameters
    ----------
    response : control.TimeResponseData
        With the signals of :data:`TRACKING_SIGNALS` (and of
        :data:`OBSERVER_SIGNALS` if ``observer``), as outputs or inputs.
    moment_limits : SaturationLimits
    t_skip : float
        Start of the tracking and observer metrics (s).
    observer : bool
        Include the observer metrics.
    extra : dict, optional
        ``{name: array}`` of signals the response lacks (e.g. the true D of a
        run that did not carry it).

    Returns
    -------
    dict
        :data:`KEYS` (or :data:`TRACKING_KEYS`) to floats (``finite`` a bool).
    """
    from ..engine.signals import signals

    if not response.time[-1] >= t_skip:
        raise ValueError(
            f"t_skip={t_skip!r}: leaves no samples (the run ends at t = {response.time[-1]:g} s)"
        )
    names = TRACKING_SIGNALS + (OBSERVER_SIGNALS if observer else ())
    extra = extra or {}
    stored = [n for n in names if n not in extra]
    found = dict(zip(stored, signals(response, *stored)))
    W = np.ascontiguousarray(np.array([found[n] if n in found else extra[n] for n in names]).T)
    acc = new_accumulators(1)
    _accumulate_series(
        acc[0],
        np.asarray(response.time, dtype=float),
        W,
        (np.arange(len(names), dtype=np.int64), metric_settings(moment_limits, t_skip, observer)),
    )
    return {
        k: (bool(v[0]) if k == "finite" else float(v[0]))
        for k, v in finalize(acc, observer=observer).items()
    }


def surface_metrics(response, actuators, t_skip=5.0):
    """Surface usage of a run flown by the winged cone's surfaces (post hoc, from a response).

    Definitions (over the three surfaces):

    * ``surface_max_deg``: largest |δ| of the run;
    * ``surface_rms_deg``: RMS of δ over the whole run;
    * ``position_limit_fraction``, ``rate_limit_fraction``: fraction of the
      grid points at which some surface is at its position limit (within
      1e-9 rad), or moves at its rate limit (within 1e-6 of it);
    * ``surface_rate_rms_degps``: RMS of the surface rates over t >= t_skip,
      the surfaces' chattering index.

    Parameters
    ----------
    response : control.TimeResponseData
        With the positions ``delta_RE, delta_LE, delta_R`` (rad) and rates
        ``delta_*_rate`` (rad/s).
    actuators : nsvctl.SurfaceActuators
    t_skip : float

    Returns
    -------
    dict
    """
    from ..engine.signals import signals
    from ..vehicles.winged_cone import SURFACE_NAMES, SURFACE_RATE_NAMES

    positions = signals(response, *SURFACE_NAMES)
    rates = signals(response, *SURFACE_RATE_NAMES)
    lower, upper = actuators.position_limits
    limit = actuators.rate_limits[:, None]
    at_position = np.any(
        (positions >= upper[:, None] - 1e-9) | (positions <= lower[:, None] + 1e-9), axis=0
    )
    at_rate = np.any(np.abs(rates) >= limit * (1 - 1e-6), axis=0)
    late = np.asarray(response.time) >= t_skip
    return {
        "surface_max_deg": float(np.degrees(np.max(np.abs(positions)))),
        "surface_rms_deg": float(np.degrees(np.sqrt(np.mean(positions**2)))),
        "position_limit_fraction": float(np.mean(at_position)),
        "rate_limit_fraction": float(np.mean(at_rate)),
        "surface_rate_rms_degps": float(np.degrees(np.sqrt(np.mean(rates[:, late] ** 2)))),
    }


def envelope_fraction(response):
    """Fraction of the grid points of a winged-cone run outside the fits' validity
    (α outside 0-12° or Mach outside 4-24): the run is flagged when it is not 0.

    Parameters
    ----------
    response : control.TimeResponseData
        A winged-cone run with the signals ``alpha`` and ``mach``.

    Returns
    -------
    float
        The fraction, in [0, 1].
    """
    from ..engine.signals import signals
    from ..vehicles.winged_cone_aero import ALPHA_RANGE_DEG, MACH_RANGE

    alpha, mach = signals(response, "alpha", "mach")
    alpha = np.degrees(alpha)
    outside = (
        (alpha < ALPHA_RANGE_DEG[0])
        | (alpha > ALPHA_RANGE_DEG[1])
        | (mach < MACH_RANGE[0])
        | (mach > MACH_RANGE[1])
    )
    return float(np.mean(outside))


register_step_hook(
    StepHook(
        accumulate,
        NACC,
        TRACKING_SIGNALS + OBSERVER_SIGNALS,
        metric_settings,
        new_accumulators,
        finalize,
    )
)
