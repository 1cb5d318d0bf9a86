"""Figures of a tuning: the convergence history and the Pareto plot.

The Pareto plot marks the Pareto front (:func:`pareto_front`).

Both take a :class:`nsvctl.analysis.tune.TuningResult`, return a
`matplotlib.figure.Figure` (no pyplot state, no backend change) and draw into
``ax=`` when given.
"""

import numpy as np
from matplotlib.ticker import MaxNLocator

from nsvctl.studies.metrics import metric_label, metric_unit
from nsvctl.studies.plotting import COLORS, OKABE_ITO, figure_axes, label_panels

__all__ = ["pareto_front", "objective_label", "convergence_figure", "pareto_figure"]


def pareto_front(points):
    """Indices of the non-dominated points (all coordinates minimized).

    Parameters
    ----------
    points : array_like, shape (n, k)
        One row per point; a row with a non-finite coordinate is never on the front.

    Returns
    -------
    list of int
        The rows no other row dominates (no worse in every coordinate, better in one).
    """
    points = np.asarray(points, dtype=float)
    keep = []
    for i, p in enumerate(points):
        if not np.all(np.isfinite(p)):
            continue
        dominated = np.any(np.all(points <= p, axis=1) & np.any(points < p, axis=1))
        if not dominated:
            keep.append(i)
    return keep


def objective_label(definition):
    """The axis label of a tuning's objective: its unit, statistic and metrics in words.

    Parameters
    ----------
    definition : dict
        :meth:`nsvctl.analysis.tune.TuningDefinition.to_dict`.

    Returns
    -------
    str
        Three lines, e.g. ``"objective (°)"``, ``"95 % quantile over the cases of"`` and
        ``"RMS α error + RMS β error + RMS μ error"`` (:func:`nsvctl.studies.metrics.metric_label`).
    """
    objective = definition["tune"]["objective"]
    metrics = objective["metrics"]
    statistic = objective["statistic"]
    if statistic == "quantile":
        statistic = f"{100 * objective['quantile']:g} % quantile"
    units = {metric_unit(m) for m in metrics}
    unit = units.pop() if len(units) == 1 else "mixed units"
    names = " + ".join(metric_label(m, unit=False) for m in metrics)
    return (
        "objective" + (f" ({unit})" if unit else "") + f"\n{statistic} over the cases of\n{names}"
    )


def _start(history):
    """The start's row (trial 0, the gains the tuning starts from), or None."""
    return next((r for r in history if r["start"]), None)


def _start_marker(ax, row, x, y):
    """The start as a black diamond, hollow when it does not meet a constraint."""
    feasible = bool(row["feasible"])
    ax.plot(
        [x],
        [y],
        "D",
        color=OKABE_ITO["black"],
        ms=7,
        mfc=None if feasible else "white",
        mew=1.5,
        label="start" if feasible else "start (constraint not met)",
    )


def convergence_figure(result, ax=None):
    """Each trial's objective and the best feasible value so far, against the trial number.

    Infeasible trials (a constraint not met) are drawn hollow; the start
    (trial 0) as a black diamond, hollow and so labelled when it is
    infeasible.  The objective is labelled with its statistic, metrics and
    unit (:func:`objective_label`).

    Parameters
    ----------
    result : nsvctl.analysis.tune.TuningResult
    ax : matplotlib.axes.Axes, optional
        Draw there instead of a new figure.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, axes = figure_axes(ax, (1, 1), figsize=(6.4, 3.6), margins={"left": 0.14, "top": 0.9})
    ax = axes[0, 0]
    h = result.history
    trial = np.array([r["trial"] for r in h])
    value = np.array([r["value"] for r in h], dtype=float)
    feasible = np.array([r["feasible"] for r in h], dtype=bool)
    best = np.array(
        [np.nan if r["best_value"] is None else r["best_value"] for r in h], dtype=float
    )
    if feasible.any():
        ax.plot(trial[feasible], value[feasible], "o", ms=4, color=COLORS[0], label="trial")
    if (~feasible).any():
        ax.plot(
            trial[~feasible],
            value[~feasible],
            "o",
            ms=4,
            mfc="none",
            color=COLORS[1],
            label="trial (constraint not met)",
        )
    if np.isfinite(best).any():
        ax.step(trial, best, where="post", color=COLORS[2], lw=1.5, label="best so far")
    start = _start(h)
    if start is not None:
        _start_marker(ax, start, start["trial"], start["value"])
    ax.set_yscale("log")
    ax.set_xlabel("trial")
    ax.set_ylabel(objective_label(result.definition), fontsize=8)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))  # trials are whole numbers
    ax.set_title(
        f"Tuning “{result.definition.get('name', '')}”: each trial's objective and the best so far",
        fontsize=10,
    )
    ax.legend(fontsize=8)
    return fig


def pareto_figure(result, ax=None):
    """Tracking (the objective) against control effort and against chattering, per trial.

    The non-dominated feasible trials of each pair are joined (the Pareto
    front: a trial that does not meet a constraint is no candidate, it is drawn
    hollow), the start (hollow when infeasible) and the best trial marked.
    Effort and chattering are the objective's statistic over the cases of the
    summed per-axis metrics (chattering on a log scale: a bang-bang trial
    chatters orders of magnitude more).

    Parameters
    ----------
    result : nsvctl.analysis.tune.TuningResult
    ax : array_like of 2 matplotlib.axes.Axes, optional
        Draw there instead of a new figure.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, axes = figure_axes(
        ax, (1, 2), figsize=(9.6, 3.8), margins={"left": 0.1}, sharey=True
    )  # three lines of y label
    h = result.history
    tracking = np.array([r["tracking"] for r in h], dtype=float)
    feasible = np.array([r["feasible"] for r in h], dtype=bool)
    for panel, (key, scale, label, xscale) in zip(
        axes[0],
        (
            ("effort", 1e-3, "control effort: RMS moments l+m+n (kN·m)", "linear"),
            ("chatter", 1e-6, "chattering: RMS dM/dt l+m+n (MN·m/s)", "log"),
        ),
    ):
        x = np.array([np.nan if r[key] is None else r[key] for r in h], dtype=float) * scale
        if feasible.any():
            panel.plot(
                x[feasible],
                tracking[feasible],
                "o",
                ms=4,
                color=COLORS[0],
                alpha=0.6,
                label="trial",
            )
        if (~feasible).any():
            panel.plot(
                x[~feasible],
                tracking[~feasible],
                "o",
                ms=4,
                mfc="none",
                color=COLORS[1],
                label="trial (constraint not met)",
            )
        candidates = np.flatnonzero(feasible)
        front = candidates[pareto_front(np.column_stack([x, tracking])[candidates])]
        front = sorted(front, key=lambda i: x[i])
        if front:
            panel.plot(x[front], tracking[front], "-o", ms=4, color=COLORS[2], label="Pareto front")
        trials = [r["trial"] for r in h]
        start = _start(h)
        if start is not None:
            i = trials.index(start["trial"])
            _start_marker(panel, start, x[i], tracking[i])
        if result.best is not None:
            i = trials.index(result.best["trial"])
            panel.plot([x[i]], [tracking[i]], "*", color=OKABE_ITO["black"], ms=8, label="best")
        panel.set_xlabel(label)
        panel.set_xscale(xscale)
        panel.set_yscale("log")
    axes[0, 0].set_ylabel(objective_label(result.definition), fontsize=8)
    axes[0, 0].legend(fontsize=8)
    label_panels(axes)
    return fig
