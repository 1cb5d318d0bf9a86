"""The paper-style figures of a §5 run: attitude, moments and disturbance estimates.

Figure 1 (attitude), Figure 2 (moments) and Figure 3 (disturbance estimates) of the paper.

Each function takes a :class:`nsvctl.studies.study.ScenarioResult` or any
`control.TimeResponseData` carrying the signals it draws, returns a
`matplotlib.figure.Figure` and draws into ``ax`` when given (see
:mod:`nsvctl.studies.plotting`: no pyplot state, decimated long series,
Okabe–Ito colours, panel letters).
"""

from collections import namedtuple

import numpy as np
import control

from ..blocks.params import CascadeOptions
from .plotting import (
    OKABE_ITO,
    COLORS,
    figure_axes,
    label_panels,
    mark_clipping,
    plot_signals,
    save_figure,
    DPI,
)
from ..engine.signals import signals
from ..vehicles.winged_cone import SurfaceActuators, SURFACE_RATE_NAMES

__all__ = [
    "attitude_figure",
    "moment_figure",
    "disturbance_figure",
    "surface_figure",
    "FIGURES",
    "ERROR_LINTHRESH",
    "ERROR_DECADES",
    "FigureJob",
    "figure_jobs",
    "figure_cost",
    "draw_figure",
    "save_figures",
]

_DEG = float(np.degrees(1.0))
# Per panel: (signal drawn first, signal drawn over it, axis label)
_ANGLES = (
    ("alpha_d", "alpha", r"$\alpha$ (°)"),
    ("beta_d", "beta", r"$\beta$ (°)"),
    ("mu_d", "mu", r"$\mu$ (°)"),
)
_RATES = (
    ("omega_d[0]", "p", r"$p$ (°/s)"),
    ("omega_d[1]", "q", r"$q$ (°/s)"),
    ("omega_d[2]", "r", r"$r$ (°/s)"),
)
_MOMENTS = (
    ("v_M[0]", "l_ctrl", r"$l$ (MN·m)"),
    ("v_M[1]", "m_ctrl", r"$m$ (MN·m)"),
    ("v_M[2]", "n_ctrl", r"$n$ (MN·m)"),
)
# Per panel: (true D, filtered estimate, raw estimate, axis label)
_SLOW_D = tuple(
    (f"D_s[{i}]", f"Dhat_s[{i}]", f"Dhat_raw_s[{i}]", rf"$D_{{s,{i + 1}}}$ (°/s)") for i in range(3)
)
_FAST_D = tuple(
    (f"D_f[{i}]", f"Dhat_f[{i}]", f"Dhat_raw_f[{i}]", rf"$D_{{f,{i + 1}}}$ (°/s²)")
    for i in range(3)
)


ERROR_DECADES = 1e-5
"""The lowest error Figure 1's log axes show, relative to the largest: five decades."""

ERROR_LINTHRESH = 0.01
"""Linear range of the comparison figures' symlog error axes: ±0.01° (°/s for rates), about the
error the tuned gains hold after their transient."""


_DELTA_READINGS = {"saturation": "Δ = sat(v) − v", "measured": "Δ = ω − v_ω (measured)"}
"""How a title names the reading of Δ in the auxiliary system (:attr:`CascadeOptions.delta`)."""


_Drawn = namedtuple("_Drawn", "response limits configuration")
"""What a figure of :func:`figure_jobs` draws: the signals it needs (a response of them),
the moment limits and the configuration its title names."""


def _response(source):
    """(response, moment limits, configuration) of a ScenarioResult or a TimeResponseData;
    the configuration is what a title says of the run (None for a bare response)."""
    if isinstance(source, _Drawn):
        return source
    if isinstance(source, control.TimeResponseData):
        return source, CascadeOptions().moment_limits, None
    options = source.options
    words = [f"{source.gains} gains", _DELTA_READINGS.get(options.delta, options.delta)]
    if options.law != CascadeOptions().law:
        words.insert(0, f"{options.law.replace('_', '-')} law")
    if source.scenario.model.label:
        words.insert(0, source.scenario.model.label)
    return source.response, options.moment_limits, ", ".join(words)


def _title(what, configuration):
    """A figure's title: what it shows, and of which run."""
    return what if configuration is None else f"{what} ({configuration})"


def _derived(response, names, data):
    """A response of computed signals (rows of ``data``) on the time points of ``response``."""
    return control.TimeResponseData(response.time, data, output_labels=list(names), issiso=False)


def _pairs(axes, response, groups, scale, first, second):
    """Per column of axes (one group of panels each): two signals per panel, in two styles."""
    for col, (rows, factor) in enumerate(zip(groups, scale)):
        for k, style in enumerate((first, second)):
            plot_signals(axes[:, col], response, [r[k] for r in rows], scale=factor, **style)
        for ax, row in zip(axes[:, col], rows):
            ax.set_ylabel(row[2])


def _finish(fig, axes, made, title, legend_axes=None, ncols=None):
    """Time labels, grids, panel letters and one legend (below the panels of a new figure)
    of the labelled lines of ``legend_axes`` (default the first panel)."""
    for ax in axes.reshape(-1):
        ax.grid(alpha=0.3, lw=0.5)
        ax.set_xlabel("")
    for ax in axes[-1]:
        ax.set_xlabel(r"$t$ (s)")
    label_panels(axes)
    handles, labels = [], []
    for ax in [axes[0, 0]] if legend_axes is None else legend_axes:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            if label not in labels:
                handles.append(handle)
                labels.append(label)
    if made:
        fig.legend(
            handles,
            labels,
            loc="lower center",
            ncols=ncols or len(labels),
            frameon=False,
            fontsize=9,
        )
        if title:
            fig.suptitle(title, fontsize=9, y=0.995)
    else:
        axes[0, 0].legend(handles, labels, loc="upper right", fontsize=8)
    return fig


def _error_panel(ax, response, pairs, symbols, unit, scale=_DEG):
    """Tracking errors |response − command| (``pairs`` of (command, response) names, times
    ``scale``) on one log axes, five decades (:data:`ERROR_DECADES`) below the largest;
    a legend when there is more than one."""
    error = signals(response, *[r[1] for r in pairs]) - signals(response, *[r[0] for r in pairs])
    names = [f"{r[1]} error" for r in pairs]
    errors = _derived(response, names, np.abs(error) * scale)
    for k, (name, symbol) in enumerate(zip(names, symbols)):
        plot_signals(
            [ax], errors, [name], color=COLORS[2 + k], linewidth=0.8, label=f"|{symbol} error|"
        )
    ax.set_yscale("log", nonpositive="mask")  # an exact zero is left out
    peak = float(np.nanmax(np.abs(error), initial=0.0)) * scale
    if np.isfinite(peak) and peak > 0:  # the dips where an error crosses zero
        ax.set_ylim(peak * ERROR_DECADES, peak * 3)  # would take most of the axis
    ax.set_ylabel(f"|error| ({unit})" if unit else "|error|")
    if len(pairs) > 1:
        ax.legend(fontsize=7, loc="upper right", ncols=len(pairs), framealpha=0.8)


def _limit_panel(ax, time, command, upper, lower, name, unit, color):
    """Saturation levels (dotted) of one channel, the vertical range they span (with a
    margin) and marks where the unsaturated ``command`` leaves it."""
    for level in (upper, lower):
        ax.axhline(
            level,
            color=OKABE_ITO["black"],
            ls=":",
            lw=0.9,
            label="saturation" if level == upper else None,
        )
    span = upper - lower
    ax.set_ylim(lower - 0.15 * span, upper + 0.15 * span)
    if command is not None:
        mark_clipping(ax, time, command, name, unit, color)


def attitude_figure(source, *, ax=None, title=None):
    """Figure 1: α, β, μ (°) and p, q, r (°/s), each against its command (dashed), and
    the tracking errors |response − command| (bottom row, log axes).

    The rate commands are the filtered ω_d that the rate loop tracks.  The
    error axes are logarithmic, so that a bang-bang band of a few hundredths
    of a degree and a transient of degrees are both visible; they show five
    decades (:data:`ERROR_DECADES`) below the largest error, where the dips of
    an error through zero are cut.

    Parameters
    ----------
    source : ScenarioResult or control.TimeResponseData
        Needs ``alpha, beta, mu, alpha_d, beta_d, mu_d, p, q, r`` and
        ``omega_d[0..2]`` (SI).
    ax : array_like of 8 matplotlib.axes.Axes, optional
        Draw there (4 rows × 2 columns) instead of a new figure.
    title : str, optional
        Figure title (default: what the figure shows, and a ScenarioResult's
        gains, reading of Δ, law and vehicle).

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ValueError
        If a signal is missing or ``ax`` does not hold 8 axes.
    """
    response, _, label = _response(source)
    fig, axes = figure_axes(
        ax, (4, 2), (9, 7.8), dict(left=0.09, bottom=0.1, wspace=0.25), sharex=True
    )
    _pairs(
        axes[:3],
        response,
        (_ANGLES, _RATES),
        (_DEG, _DEG),
        dict(color=OKABE_ITO["black"], linestyle="--", linewidth=1.1, label="command"),
        dict(color=COLORS[0], linewidth=0.9, label="response"),
    )
    _error_panel(axes[3, 0], response, _ANGLES, (r"$\alpha$", r"$\beta$", r"$\mu$"), "°")
    _error_panel(axes[3, 1], response, _RATES, ("$p$", "$q$", "$r$"), "°/s")
    what = "Attitude and rates against their commands, and the tracking errors"
    return _finish(fig, axes, ax is None, title or _title(what, label))


def moment_figure(source, *, ax=None, moment_limits=None, title=None):
    """Figure 2: the applied moments l, m, n (MN·m), the unsaturated command v_M
    (dashed) and the saturation levels (dotted).

    The vertical range is that of the saturation levels (with a margin): where
    the command v_M leaves it the saturation is active, and the figure marks
    it (triangles on the edge of the panel at those times, and a note of v_M's
    true range).

    Parameters
    ----------
    source : ScenarioResult or control.TimeResponseData
        Needs ``l_ctrl, m_ctrl, n_ctrl`` and ``v_M[0..2]`` (N·m).
    ax : array_like of 3 matplotlib.axes.Axes, optional
    moment_limits : nsvctl.SaturationLimits, optional
        Default: those of the ScenarioResult, else of ``CascadeOptions()``.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ValueError
        If a signal is missing or ``ax`` does not hold 3 axes.
    """
    response, limits, label = _response(source)
    upper, lower = (moment_limits or limits).arrays(3)
    fig, axes = figure_axes(ax, (3, 1), (7, 5.6), dict(bottom=0.15, top=0.94), sharex=True)
    _pairs(
        axes,
        response,
        (_MOMENTS,),
        (1e-6,),
        dict(color=COLORS[1], linestyle="--", linewidth=0.8, label="command $v_M$"),
        dict(color=COLORS[0], linewidth=0.9, label="applied moment"),
    )
    command = signals(response, *[m[0] for m in _MOMENTS]) / 1e6
    for i, ax_i in enumerate(axes[:, 0]):
        _limit_panel(
            ax_i,
            response.time,
            command[i],
            upper[i] / 1e6,
            lower[i] / 1e6,
            "command",
            "MN·m",
            COLORS[1],
        )
    what = "Control moments: applied, and the unsaturated command"
    return _finish(fig, axes, ax is None, title or _title(what, label))


def disturbance_figure(source, *, ax=None, title=None):
    """Figure 3: the compound disturbances D_s (°/s), D_f (°/s²), their estimates, and
    the estimation errors |D − D̂| (log scale).

    Per channel, a panel of the true D (solid), the filtered estimate D̂ the
    laws use (dashed) and the raw observer output (thin), on the range of
    the true D: where an estimate leaves it, the edge of the panel is marked
    and a note gives its true range.  Beside it, a panel of |D − D̂| of both
    estimates on a log scale, where the observers' convergence shows (exact
    zeros are left out).

    Parameters
    ----------
    source : ScenarioResult or control.TimeResponseData
        Needs ``D_s[i], D_f[i]`` (the true disturbance, see
        :attr:`nsvctl.studies.study.ScenarioResult.response`), ``Dhat_s[i], Dhat_f[i]``
        (filtered) and ``Dhat_raw_s[i], Dhat_raw_f[i]`` (raw), i = 0, 1, 2 (SI).
    ax : array_like of 12 matplotlib.axes.Axes, optional
        Draw there (3 rows × 4 columns: D_s, its error, D_f, its error).
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ValueError
        If a signal is missing or ``ax`` does not hold 12 axes.
    """
    response, _, label = _response(source)
    fig, axes = figure_axes(ax, (3, 4), (13, 6.6), dict(left=0.06, wspace=0.32), sharex=True)
    for col, (rows, unit) in enumerate(((_SLOW_D, "°/s"), (_FAST_D, "°/s²"))):
        true, filtered, raw = (signals(response, *[r[k] for r in rows]) * _DEG for k in range(3))
        estimates = [
            (raw, r"raw $\hat D$", COLORS[5], "-", 0.6),
            (filtered, r"filtered $\hat D$", COLORS[1], "--", 0.9),
        ]
        for i, row in enumerate(rows):
            value, error = axes[i, 2 * col], axes[i, 2 * col + 1]
            names = ["D", "raw", "filtered", "raw error", "filtered error"]
            data = np.vstack(
                [
                    true[i],
                    raw[i],
                    filtered[i],
                    np.abs(true[i] - raw[i]),
                    np.abs(true[i] - filtered[i]),
                ]
            )
            derived = _derived(response, names, data)
            for (_, name, color, style, width), key in zip(estimates, ("raw", "filtered")):
                plot_signals(
                    [value],
                    derived,
                    [key],
                    color=color,
                    linestyle=style,
                    linewidth=width,
                    label=name,
                )
                plot_signals(
                    [error],
                    derived,
                    [f"{key} error"],
                    color=color,
                    linestyle=style,
                    linewidth=width,
                    label=name,
                )
            plot_signals(
                [value], derived, ["D"], color=OKABE_ITO["black"], linewidth=1.1, label="true $D$"
            )
            low, high = true[i].min(), true[i].max()
            margin = 0.15 * (high - low) if high > low else max(1.0, abs(high))
            value.set_ylim(low - margin, high + margin)
            for (series, _, color, _, _), key in zip(estimates, ("raw", "filtered")):
                mark_clipping(value, response.time, series[i], f"{key} estimate", unit, color)
            value.set_ylabel(row[3])
            error.set_yscale("log", nonpositive="mask")
            error.set_ylabel(f"$|D - \\hat D|$ ({unit})")
    what = "Compound disturbances against the observers' estimates"
    return _finish(fig, axes, ax is None, title or _title(what, label), legend_axes=[axes[0, 0]])


_SURFACES = (
    ("delta_RE_cmd", "delta_RE", r"$\delta_{RE}$ (°)"),
    ("delta_LE_cmd", "delta_LE", r"$\delta_{LE}$ (°)"),
    ("delta_R_cmd", "delta_R", r"$\delta_R$ (°)"),
)
_SURFACE_RATES = tuple(
    (None, rate, label.replace("(°)", "(°/s)").replace(r"$\delta", r"$\dot\delta"))
    for (_, _, label), rate in zip(_SURFACES, SURFACE_RATE_NAMES)
)


def surface_figure(source, *, ax=None, limits=None, title=None):
    """Figure 4 (winged cone flown by its surfaces): the elevon and rudder positions (°)
    against the allocation's commands (dashed), and their rates (°/s), limits dotted.

    Parameters
    ----------
    source : ScenarioResult or control.TimeResponseData
        Needs ``delta_RE, delta_LE, delta_R``, their ``_cmd`` and ``_rate``
        signals (SI).
    ax : array_like of 6 matplotlib.axes.Axes, optional
    limits : nsvctl.SurfaceActuators, optional
        Position and rate limits to draw (default ``SurfaceActuators()``).
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    response, _, label = _response(source)
    limits = SurfaceActuators() if limits is None else limits
    fig, axes = figure_axes(ax, (3, 2), (8.5, 6.2), sharex=True)
    for col, rows in enumerate((_SURFACES, _SURFACE_RATES)):
        if col == 0:
            plot_signals(
                axes[:, 0],
                response,
                [r[0] for r in rows],
                scale=_DEG,
                color=COLORS[1],
                linestyle="--",
                linewidth=0.8,
                label="command",
            )
        plot_signals(
            axes[:, col],
            response,
            [r[1] for r in rows],
            scale=_DEG,
            color=COLORS[0],
            linewidth=0.9,
            label="surface",
        )
        for ax_i, row in zip(axes[:, col], rows):
            ax_i.set_ylabel(row[2])
    upper, rate = np.degrees(limits.position_limits[1]), np.degrees(limits.rate_limits)
    for i in range(3):
        for col, level in ((0, upper[i]), (1, rate[i])):
            for sign in (1, -1):
                axes[i, col].axhline(
                    sign * level,
                    color=OKABE_ITO["black"],
                    ls=":",
                    lw=0.9,
                    label="limit" if (sign > 0 and col == 0) else None,
                )
    what = "Control surfaces: positions against their commands, and rates"
    return _finish(fig, axes, ax is None, title or _title(what, label))


FIGURES = {
    "figure1_attitude": attitude_figure,
    "figure2_moments": moment_figure,
    "figure3_disturbance": disturbance_figure,
}
"""The figures :func:`save_figures` writes, by file name."""

# The signals each figure draws, from the tables of its panels (None: no such signal).
_SIGNALS = {
    attitude_figure: [n for rows in (_ANGLES, _RATES) for r in rows for n in r[:2]],
    moment_figure: [n for r in _MOMENTS for n in r[:2]],
    disturbance_figure: [n for rows in (_SLOW_D, _FAST_D) for r in rows for n in r[:3]],
    surface_figure: [n for rows in (_SURFACES, _SURFACE_RATES) for r in rows for n in r[:2] if n],
}

FigureJob = namedtuple("FigureJob", "make source options stem formats dpi")
"""One figure to draw and save: ``make(source, **options)`` written as ``stem.<format>``
for each of ``formats`` (:func:`draw_figure`).  ``source`` holds only the signals the
figure draws, so a job is small to send to another process."""


def figure_jobs(source, folder, formats=("png",), dpi=DPI):
    """The figures :func:`save_figures` writes, as jobs for :func:`draw_figure`.

    Parameters
    ----------
    source, folder, formats, dpi
        As for :func:`save_figures`.

    Returns
    -------
    list of FigureJob
        One per figure of :data:`FIGURES` (and ``figure4_surfaces`` for a run flown by
        surfaces), in that order.
    """
    response, limits, configuration = _response(source)
    made = dict(FIGURES)
    options = {moment_figure: {"moment_limits": limits}}
    if "delta_RE" in response.output_labels:
        vehicle = getattr(getattr(source, "scenario", None), "vehicle", None)
        made["figure4_surfaces"] = surface_figure
        options[surface_figure] = {"limits": getattr(vehicle, "actuators", None)}
    jobs = []
    for name, make in made.items():
        names = _SIGNALS[make]
        drawn = _Drawn(_derived(response, names, signals(response, *names)), limits, configuration)
        jobs.append(FigureJob(make, drawn, options.get(make, {}), f"{folder}/{name}", formats, dpi))
    return jobs


def figure_cost(job):
    """The expected drawing time of a :class:`FigureJob` of :func:`figure_jobs`, in the
    signals it draws (each signal a line or two and a panel's share of ticks and labels:
    Figure 3's 18 take two to three times as long as Figure 2's 6).

    Parameters
    ----------
    job : FigureJob

    Returns
    -------
    int
    """
    return len(_response(job.source)[0].output_labels)


def draw_figure(job):
    """Draw the figure of a :class:`FigureJob` and write its files; returns the paths.

    Parameters
    ----------
    job : FigureJob

    Returns
    -------
    list of str
        The paths written, one per format.
    """
    fig = job.make(job.source, **job.options)
    return save_figure(fig, job.stem, job.formats, job.dpi)


def save_figures(source, folder, formats=("png",), dpi=DPI):
    """Write every figure of :data:`FIGURES` into ``folder``, in each format (and
    ``figure4_surfaces``, :func:`surface_figure`, for a run flown by surfaces).

    Parameters
    ----------
    source : ScenarioResult or control.TimeResponseData
    folder : str
    formats : sequence of {"png", "pdf", "svg"}
    dpi : int
        Resolution of the PNGs.

    Returns
    -------
    list of str
        The paths written.
    """
    return [path for job in figure_jobs(source, folder, formats, dpi) for path in draw_figure(job)]
