"""A figure of any response of a §3 TSM loop, its signals selected by name.

:func:`loop_figure` draws, one column per channel, the rows a response carries:
the states against their references, the tracking errors |x − y_d| on a log
axis, the applied inputs against their saturation levels (with the unsaturated
command, marked where it leaves the band), the sliding variables and the
observer's estimate D̂ against the disturbance.  The default names are those
of a loop built with :func:`nsvctl.tsm_loop` or by hand from nsvctl's blocks:
``x``, ``yd``, ``u``, ``v``, ``s``, ``Dhat`` and ``D`` (else ``d``), each as one
signal (``x``) or indexed (``x[0]``, ``x[1]``, ...).  It is drawn with the
helpers of :mod:`nsvctl.studies.plotting` (no pyplot state, decimated long
series, Okabe–Ito colours, panel letters).
"""

import re

import numpy as np
import control

from ..blocks.params import SaturationLimits
from ..engine.signals import list_signals, signals
from .figures import _error_panel, _finish, _limit_panel
from .plotting import COLORS, OKABE_ITO, figure_axes, mark_clipping, plot_signals

__all__ = ["loop_figure", "ROWS", "DEFAULT_NAMES"]

ROWS = ("states", "errors", "inputs", "sliding", "estimates")
"""The rows of :func:`loop_figure`, top to bottom (each drawn when its signals are there)."""

DEFAULT_NAMES = {
    "states": ("x",),
    "references": ("yd",),
    "inputs": ("u",),
    "commands": ("v",),
    "sliding": ("s",),
    "estimates": ("Dhat",),
    "disturbances": ("D", "d"),
}
"""Signal groups :func:`loop_figure` looks for when a selection is not given, in order of
preference (``D``, the compound disturbance, before ``d``, the additive input)."""


def _group(names, group):
    """The signals ``group`` or ``group[0]``, ``group[1]``, ... of ``names``, in index order."""
    if group in names:
        return [group]
    pattern = re.compile(rf"{re.escape(group)}\[(\d+)\]")
    found = sorted((int(m.group(1)), n) for n in names if (m := pattern.fullmatch(n)))
    return [n for _, n in found]


def _selection(kind, given, names, count=None):
    """The signal names of one kind: those given (each must exist), or the default group.

    ``()`` leaves the kind out.  With ``count`` a default group of another length
    is left out, a given list of another length refused.
    """
    if given is None:
        for group in DEFAULT_NAMES[kind]:
            found = _group(names, group)
            if found and (count is None or len(found) == count):
                return found
        return []
    given = [given] if isinstance(given, str) else list(given)
    if not all(isinstance(n, str) for n in given):
        raise ValueError(f"{kind}={given!r}: must be signal names (str)")
    missing = [n for n in given if n not in names]
    if missing:
        raise ValueError(f"{kind}: the response has no signal {missing} (it has: {names})")
    if count is not None and given and len(given) != count:
        raise ValueError(f"{kind}={given!r}: needs {count} names, one per channel of its row")
    return given


def _limits(limits, response, n):
    """(upper, lower) arrays of ``n`` channels, or None: the given SaturationLimits, else
    those a run of a loop with a block named ``saturation`` recorded in its params."""
    if limits is None:
        params = getattr(response, "params", None) or {}
        if "saturation.upper" not in params or "saturation.lower" not in params:
            return None
        limits = SaturationLimits(
            np.ravel(params["saturation.upper"]), np.ravel(params["saturation.lower"])
        )
    if not isinstance(limits, SaturationLimits):
        raise ValueError(f"limits={limits!r}: must be a SaturationLimits or None")
    return limits.arrays(n)


def _unit(name, units):
    """The unit of a signal in ``units`` (by name, else by group), or ``""``."""
    return units.get(name, units.get(name.split("[")[0], ""))


def _label(text, unit):
    """Axis text: ``text (unit)``, or the text alone."""
    return f"{text} ({unit})" if unit else text


def loop_figure(
    response,
    *,
    states=None,
    references=None,
    inputs=None,
    commands=None,
    limits=None,
    sliding=None,
    estimates=None,
    disturbances=None,
    units=None,
    ax=None,
    title=None,
):
    """The states, tracking errors, inputs, sliding variables and D̂ of a TSM loop's response.

    One column per channel; top to bottom (:data:`ROWS`), the rows whose
    signals the response carries:

    * states (solid) against their references (dashed);
    * the tracking errors |state − reference| on a log axis, five decades
      below the largest (where an error's dips through zero are cut);
    * the applied inputs against the saturation levels (dotted) and the
      unsaturated command (dashed) on the range of the levels, with marks on
      the panel's edge where the command leaves it;
    * the sliding variables, with the line s = 0;
    * the estimates D̂ (dashed) against the disturbance (solid), on the
      disturbance's range, marked where the estimate leaves it.

    Each selection is a list of signal names (one per channel, as
    `nsvctl.signals` finds them among outputs, inputs and states), ``None`` for
    the default group of :data:`DEFAULT_NAMES` (``x`` or ``x[0]``, ``x[1]``, ...;
    left out when the response has none), or ``()`` to leave it out.

    Parameters
    ----------
    response : control.TimeResponseData
        One response (e.g. of `nsvctl.simulate` or `control.input_output_response`).
    states, references : sequence of str, optional
        The states and the references they track (default ``x``, ``yd``).
    inputs, commands : sequence of str, optional
        The applied (saturated) inputs and the unsaturated commands (default
        ``u``, ``v``).
    limits : nsvctl.SaturationLimits, optional
        Saturation levels of the inputs (default: those of a block named
        ``saturation``, as the run recorded them in ``response.params``; none
        drawn when there are none).
    sliding : sequence of str, optional
        Sliding variables (default ``s``).
    estimates, disturbances : sequence of str, optional
        The observer's estimates and what they estimate (default ``Dhat``, and
        ``D`` else ``d``: the additive disturbance input is the whole D when the
        controller's model F, G is the plant's).
    units : dict, optional
        Units for the axis labels, by signal name or group (``{"x": "rad"}``).
    ax : array_like of matplotlib.axes.Axes, optional
        Draw there (rows × channels, the rows drawn) instead of a new figure.
    title : str, optional
        Figure title (default: what it shows, of which system).

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ValueError
        If ``response`` is not one response, a named signal is missing (the
        message names it and the signals that exist), paired selections differ
        in length, nothing is left to draw, or ``ax`` has the wrong size.

    Examples
    --------
    >>> import numpy as np, nsvctl
    >>> F = lambda x: np.array([-np.sin(x[0])])
    >>> G = lambda x: np.array([[2.0 + np.cos(x[0])]])
    >>> loop = nsvctl.tsm_loop(1, F, G, nsvctl.LoopGains(), nsvctl.SaturationLimits(1.5, -1.0))
    >>> t = nsvctl.time_grid(1.0, 1e-3)
    >>> resp = nsvctl.simulate(loop, t, [0.5 * np.sin(t), 0.5 * np.cos(t), 0.3], method="euler",
    ...                        X0=nsvctl.initial_state(loop, {"x[0]": 1.0, "z[0]": 1.0}))
    >>> fig = nsvctl.loop_figure(resp, units={"x": "rad"})
    >>> len(fig.axes)
    5
    """
    if not isinstance(response, control.TimeResponseData) or response.ntraces > 1:
        raise ValueError(
            f"response={type(response).__name__}: must be one "
            "control.TimeResponseData (pick one of a TimeResponseList: resp[k])"
        )
    units = dict(units or {})
    names = list_signals(response)
    states = _selection("states", states, names)
    given_references, given_disturbances = references, disturbances
    references = _selection("references", references, names, len(states) or None)
    inputs = _selection("inputs", inputs, names)
    commands = _selection("commands", commands, names, len(inputs) or None)
    sliding = _selection("sliding", sliding, names)
    estimates = _selection("estimates", estimates, names)
    disturbances = _selection("disturbances", disturbances, names, len(estimates) or None)
    for kind, paired, first, given in (
        ("references", references, states, given_references),
        ("disturbances", disturbances, estimates, given_disturbances),
    ):
        if paired and not first and given is not None:
            raise ValueError(
                f"{kind}={paired!r}: there is nothing to compare them with "
                f"({'states' if kind == 'references' else 'estimates'} are none)"
            )
    references = references if states else []
    disturbances = disturbances if estimates else []
    rows = {
        "states": states,
        "errors": states if references else [],
        "inputs": inputs,
        "sliding": sliding,
        "estimates": estimates,
    }
    rows = {k: v for k, v in rows.items() if v}
    if not rows:
        raise ValueError(
            f"loop_figure: nothing to draw: the response has none of the default "
            f"signals {DEFAULT_NAMES} (it has: {names}); name them"
        )
    width = max(len(v) for v in rows.values())
    height = 1.75 * len(rows) + 1.25  # inches: panels, legend and title
    fig, axes = figure_axes(
        ax,
        (len(rows), width),
        (max(7.0, 4.2 * width), height),
        dict(
            left=0.1 if width == 1 else 0.07,
            bottom=1.05 / height,
            top=1 - 0.45 / height,
            hspace=0.35,
            wspace=0.28,
        ),
        sharex=True,
    )
    time = np.asarray(response.time, dtype=float)
    line = dict(color=COLORS[0], linewidth=0.9)
    dashed = dict(linestyle="--", linewidth=1.1)
    for r, kind in enumerate(rows):
        row = axes[r]
        count = len(rows[kind])
        for ax_k in row[count:]:
            ax_k.set_visible(False)
        if kind == "states":
            if references:
                plot_signals(
                    row[:count],
                    response,
                    references,
                    color=OKABE_ITO["black"],
                    label="reference",
                    **dashed,
                )
            plot_signals(row[:count], response, states, label="state", **line)
            for ax_k, name in zip(row, states):
                ax_k.set_ylabel(_label(name, _unit(name, units)))
        elif kind == "errors":
            for ax_k, state, ref in zip(row, states, references):
                unit = _unit(state, units)
                _error_panel(ax_k, response, [(ref, state)], [state], unit, scale=1.0)
                ax_k.set_ylabel(_label(f"|{state} − {ref}|", unit))
        elif kind == "inputs":
            if commands:
                plot_signals(
                    row[:count],
                    response,
                    commands,
                    color=COLORS[1],
                    label="unsaturated command",
                    linestyle="--",
                    linewidth=0.8,
                )
            plot_signals(row[:count], response, inputs, label="applied input", **line)
            levels = _limits(limits, response, count)
            command = signals(response, *commands) if commands else [None] * count
            for i, (ax_k, name) in enumerate(zip(row, inputs)):
                ax_k.set_ylabel(_label(name, _unit(name, units)))
                if levels is not None:
                    _limit_panel(
                        ax_k,
                        time,
                        command[i],
                        levels[0][i],
                        levels[1][i],
                        commands[i] if commands else "",
                        _unit(name, units),
                        COLORS[1],
                    )
        elif kind == "sliding":
            plot_signals(
                row[:count],
                response,
                sliding,
                label="sliding variable",
                color=COLORS[3],
                linewidth=0.9,
            )
            for ax_k, name in zip(row, sliding):
                ax_k.axhline(0.0, color=OKABE_ITO["black"], lw=0.6, alpha=0.6)
                ax_k.set_ylabel(_label(name, _unit(name, units)))
        else:
            if disturbances:
                plot_signals(
                    row[:count],
                    response,
                    disturbances,
                    color=OKABE_ITO["black"],
                    linewidth=1.1,
                    label="disturbance",
                )
            plot_signals(
                row[:count],
                response,
                estimates,
                color=COLORS[1],
                label=r"estimate $\hat D$",
                **dashed,
            )
            if disturbances:
                true, estimate = signals(response, *disturbances), signals(response, *estimates)
                for i, ax_k in enumerate(row[:count]):
                    low, high = true[i].min(), true[i].max()
                    margin = 0.15 * (high - low) if high > low else max(1.0, abs(high))
                    ax_k.set_ylim(low - margin, high + margin)
                    mark_clipping(ax_k, time, estimate[i], estimates[i], "", COLORS[1])
            for ax_k, name in zip(row, estimates):
                ax_k.set_ylabel(_label(name, _unit(name, units)))
    system = response.sysname or "the loop"
    words = {**_WORDS, "states": _WORDS["states"] if references else "states"}
    what = ", ".join(words[k] for k in rows)
    return _finish(
        fig,
        axes,
        ax is None,
        title or f"Response of {system}: {what}",
        legend_axes=[axes[r, 0] for r, k in enumerate(rows) if k != "errors"],
        ncols=4,
    )


_WORDS = {
    "states": "states against references",
    "errors": "errors",
    "inputs": "inputs",
    "sliding": "sliding variables",
    "estimates": r"$\hat D$",
}
"""What each row shows, for the title."""
