"""TSM against the LQR baselines on the same scenarios: metrics, tables, plots.

:func:`compare` runs every controller of :data:`CONTROLLERS` (the TSM cascade
with the ``tuned`` gains, and the baselines of :data:`nsvctl.analysis.lqr.BASELINES`)
on every scenario of :func:`comparison_scenarios`, and collects
:func:`run_metrics` per run.  ``nsvctl compare`` on the command line writes
the table (CSV and Markdown) and one overlay figure per scenario
(:mod:`nsvctl.analysis.compare_cli`).
"""

import os
from dataclasses import dataclass, field

import numpy as np

import control

from nsvctl import CascadeGains, CascadeOptions, SimulationDiverged
from nsvctl.studies.figures import ERROR_LINTHRESH
from nsvctl.files.gains_file import display_name
from nsvctl.studies.plotting import (
    COLORS,
    OKABE_ITO,
    figure_axes,
    label_panels,
    envelope_indices,
    plot_signals,
    save_figure,
    symlog_axis,
)
from nsvctl.engine.progress import progress_bar
from nsvctl.studies.metrics import envelope_fraction, surface_metrics
from nsvctl.studies.scenario import Scenario, tracking_metrics
from nsvctl.vehicles.protocol import vehicle_model, vehicle_names
from nsvctl.engine.signals import signals
from nsvctl.studies.study import (
    MEMORY_LIMIT_BYTES,
    check_results_memory,
    scenario_system,
    simulate_cascade,
)
from nsvctl.files.tables import write_table
from nsvctl.validate import check_choice
from nsvctl.vehicles.winged_cone import SURFACE_NAMES, SURFACE_RATE_NAMES

from .choices import COMPARISON_SCENARIOS, CONTROLLERS  # CONTROLLERS re-exported
from .lqr import LQRBaseline, simulate_lqr
from .trim import resolve

__all__ = [
    "CONTROLLERS",
    "comparison_scenarios",
    "simulate_controller",
    "run_metrics",
    "Comparison",
    "compare",
    "format_table",
    "overlay_figure",
    "surface_overlay_figure",
    "save_comparison",
]

#: Controllers of the comparison: the TSM cascade (``tuned`` gains) and the LQR baselines.
_ANGLES = ("alpha", "beta", "mu")
_MOMENTS = ("l_ctrl", "m_ctrl", "n_ctrl")


def comparison_scenarios(T=30.0, dt=None, vehicle="paper", cg_aft=0.0):
    """The scenarios of the comparison, all built from the §5 case of a vehicle.

    ``paper`` (§5: ε = +10 %, disturbances (40)-(41)); ``nominal`` (ε = 0, no
    disturbance); ``eps_minus10`` (ε_F = ε_M = -10 %); ``disturbance_x2``
    (both disturbances doubled); ``large_error`` (α0, β0, μ0 = 12°, -6°, -20°
    against the commands -10°, 2°, 5° at t = 0).

    Parameters
    ----------
    T : float
        Horizon (s).
    dt : float, optional
        Fixed step (s); default that of :class:`nsvctl.studies.scenario.Scenario`.
    vehicle : str
        The vehicle model (:attr:`nsvctl.studies.scenario.Scenario.vehicle_model`): the
        winged cone's §5 case has its own α command (inside the fits'
        validity), the large-error case then starts 10° from it.
    cg_aft : float
        Winged cone only: the c.g. this far (m) behind the moment reference
        point (:attr:`nsvctl.studies.scenario.Scenario.cg_aft`; 4.4668: the statically
        unstable airframe).

    Returns
    -------
    dict of str to Scenario
    """
    check_choice("vehicle", vehicle, vehicle_names())
    base = Scenario(vehicle_model=vehicle, cg_aft=cg_aft).replace(
        T=T, **({} if dt is None else {"dt": dt})
    )
    return {name: base.replace(**changes) for name, changes in COMPARISON_SCENARIOS.items()}


def _controller_name(controller):
    if isinstance(controller, LQRBaseline):
        return controller.name
    if isinstance(controller, CascadeGains):
        return f"tsm_{controller.name}"
    if controller not in CONTROLLERS:
        raise ValueError(
            f"controller={controller!r}: must be one of {CONTROLLERS} "
            "or an nsvctl.analysis.lqr.LQRBaseline"
        )
    return controller


def simulate_controller(controller, scenario, options=None, *, engine=None, **recording):
    """Simulate one controller on a scenario.

    Parameters
    ----------
    controller : str, nsvctl.CascadeGains or nsvctl.analysis.lqr.LQRBaseline
        ``"tsm"`` (:func:`nsvctl.studies.study.simulate_cascade`, ``tuned`` gains), the
        TSM cascade with other gains (e.g. from a gains file,
        :func:`nsvctl.files.gains_file.load_gains`), a key of
        :data:`nsvctl.analysis.lqr.BASELINES`, or any LQR baseline
        (:func:`nsvctl.analysis.lqr.simulate_lqr`).
    scenario : nsvctl.studies.scenario.Scenario
    options : nsvctl.CascadeOptions, optional
    engine : str, optional
        Simulation engine of both controllers: ``"auto"`` (default: compiled),
        ``"compiled"`` or ``"blocks"``.
    **recording
        ``record_every``, ``signals``, ``max_bytes`` of :func:`nsvctl.simulate`.

    Returns
    -------
    control.TimeResponseData
    """
    engine = "auto" if engine is None else engine
    if isinstance(controller, CascadeGains):
        if controller.law is not None:  # flown with its law (a gains file's)
            options = (CascadeOptions() if options is None else options).flying(controller)
        return simulate_cascade(scenario, controller, options, engine=engine, **recording)
    if isinstance(controller, LQRBaseline) or _controller_name(controller) != "tsm":
        return simulate_lqr(scenario, controller, options, engine=engine, **recording)
    return simulate_cascade(scenario, "tuned", options, engine=engine, **recording)


def run_metrics(response, moment_limits, *, t_skip=5.0, band_deg=0.2, actuators=None):
    """Metrics of one attitude response: :func:`nsvctl.studies.scenario.tracking_metrics` and more.

    Parameters
    ----------
    response : control.TimeResponseData
        Needs ``alpha, beta, mu``, ``alpha_d, beta_d, mu_d``, ``l_ctrl,
        m_ctrl, n_ctrl`` and ``v_M[0..2]``.
    moment_limits : nsvctl.SaturationLimits
    t_skip : float
        Start (s) of the "after the transient" window.
    band_deg : float
        Settling band (deg, > 0).
    actuators : nsvctl.SurfaceActuators, optional
        For a run flown by the winged cone's surfaces: add
        :func:`nsvctl.studies.metrics.surface_metrics` and
        :func:`nsvctl.studies.metrics.envelope_fraction`.

    Returns
    -------
    dict
        The keys of ``tracking_metrics`` (errors after ``t_skip``), plus per
        angle ``{a}_rms_all_deg``, ``{a}_max_all_deg`` (whole run),
        ``{a}_overshoot_deg`` (the largest error of the sign opposite to the
        initial error; the largest |error| if the run starts on the command)
        and ``{a}_settle_s`` (first time after which |error| stays <=
        band_deg; ``inf`` if it never does); per moment ``{m}_sat_time_s`` (time
        with v_M outside the limits).  The effort ``{m}_rms_Nm`` and the
        chattering index ``{m}_chatter_Nmps`` come with ``tracking_metrics``
        (:mod:`nsvctl.studies.metrics`).
    """
    if not (np.isfinite(band_deg) and band_deg > 0):
        raise ValueError(f"band_deg={band_deg!r}: must be > 0 and finite")
    out = tracking_metrics(response, moment_limits, t_skip)
    overall = tracking_metrics(response, moment_limits, 0.0)
    t = response.time
    err = np.degrees(signals(response, *_ANGLES) - signals(response, *[f"{a}_d" for a in _ANGLES]))
    for i, a in enumerate(_ANGLES):
        out[f"{a}_rms_all_deg"] = overall[f"{a}_rms_deg"]
        out[f"{a}_max_all_deg"] = overall[f"{a}_max_deg"]
        start = np.sign(err[i, 0])
        out[f"{a}_overshoot_deg"] = (
            float(max(0.0, np.max(-start * err[i]))) if start else overall[f"{a}_max_deg"]
        )
        outside = np.flatnonzero(np.abs(err[i]) > band_deg)
        out[f"{a}_settle_s"] = (
            0.0
            if outside.size == 0
            else float("inf")
            if outside[-1] == t.size - 1
            else float(t[outside[-1] + 1])
        )
    for m in _MOMENTS:
        out[f"{m}_sat_time_s"] = out[f"{m}_sat_fraction"] * float(t[-1] - t[0])
    if actuators is not None:
        out.update(surface_metrics(response, actuators, t_skip))
        out["envelope_fraction"] = envelope_fraction(response)
    return out


@dataclass
class Comparison:
    """The runs of :func:`compare`.

    Attributes
    ----------
    rows : list of dict
        One per (scenario, controller): ``scenario``, ``controller``,
        ``finite``, ``t_diverged`` (s, NaN if it finished) and the
        :func:`run_metrics` (absent for a diverged run).
    responses : dict
        ``{(scenario, controller): control.TimeResponseData}`` of the runs that
        finished.
    scenarios : dict of str to Scenario
    engine : str
        The TSM engine used.
    t_skip, band_deg : float
        Start (s) of the "late" window and settling band (deg) of the metrics.
    options : nsvctl.CascadeOptions, optional
        The options every controller flew with (saturation levels).
    """

    rows: list
    responses: dict = field(repr=False)
    scenarios: dict
    engine: str
    t_skip: float
    band_deg: float
    options: CascadeOptions = None


def compare(
    scenarios=None,
    controllers=CONTROLLERS,
    options=None,
    *,
    engine=None,
    t_skip=5.0,
    band_deg=0.2,
    verbose=False,
    progress=False,
    memory_limit=MEMORY_LIMIT_BYTES,
):
    """Run each controller on each scenario and collect the metrics.

    Parameters
    ----------
    scenarios : dict of str to Scenario, optional
        Default :func:`comparison_scenarios` (30 s).
    controllers : sequence of (str, nsvctl.CascadeGains or nsvctl.analysis.lqr.LQRBaseline)
        Names from :data:`CONTROLLERS`, TSM gains (rows labelled
        ``tsm_<name>``) or LQR baselines (their ``name`` labels the rows).
    options : nsvctl.CascadeOptions, optional
        Saturation levels, actuation (and TSM options); the same for every
        controller.  Default the options of the scenarios' vehicle
        (:attr:`nsvctl.vehicles.protocol.VehicleModel.options`).
    engine : str, optional
        Simulation engine (default ``"auto"``: compiled).
    t_skip, band_deg : float
        See :func:`run_metrics`.
    verbose : bool
        Print one line per finished run.
    progress : bool
        Show a progress bar over the runs (:func:`nsvctl.engine.progress.progress_bar`).
    memory_limit : float
        Largest size (bytes) of the responses kept, every run counted at the
        size of the TSM cascade on the longest scenario
        (:func:`nsvctl.studies.study.check_results_memory`).

    Returns
    -------
    Comparison
        A run that diverges (:class:`nsvctl.SimulationDiverged`) is recorded
        with ``finite=False`` and the time it diverged.

    Raises
    ------
    ValueError
        Results larger than ``memory_limit``: before anything is compiled or run.
    """
    scenarios = comparison_scenarios() if scenarios is None else scenarios
    if options is None:
        models = {s.vehicle_model for s in scenarios.values()}
        if len(models) != 1:
            raise ValueError(f"scenarios fly {sorted(models)}: pass the options for all")
        options = vehicle_model(models.pop()).options
    options = resolve("options", options, CascadeOptions)
    engine = "auto" if engine is None else engine
    names = [_controller_name(c) for c in controllers]
    longest = max(scenarios.values(), key=lambda s: s.T / s.dt)
    recording = check_results_memory(
        scenario_system(longest, options=options),
        longest,
        len(scenarios) * len(names),
        memory_limit=memory_limit,
    )
    rows, responses = [], {}
    bar = progress_bar(len(scenarios) * len(names), progress, "compare", "run")
    for sname, scenario in scenarios.items():
        resolve(f"scenarios[{sname!r}]", scenario, Scenario)
        for c, name in zip(controllers, names):
            row = {"scenario": sname, "controller": name}
            try:
                response = simulate_controller(
                    c, scenario, options, engine=engine, max_bytes=recording.max_bytes
                )
            except SimulationDiverged as exc:
                rows.append({**row, "finite": False, "t_diverged": exc.t})
            else:
                responses[sname, name] = response
                surfaces = options.actuation == "surfaces"
                metrics = run_metrics(
                    response,
                    options.moment_limits,
                    t_skip=t_skip,
                    band_deg=band_deg,
                    actuators=scenario.vehicle.actuators if surfaces else None,
                )
                rows.append({**row, "t_diverged": float("nan"), **metrics})
            bar.update(1)
            if verbose:
                print(
                    f"compare: {sname} / {name}: {'finite' if rows[-1]['finite'] else 'diverged'}"
                )
    bar.close()
    return Comparison(rows, responses, scenarios, engine, t_skip, band_deg, options)


def _triple(fmt, scale=1.0):
    return lambda row, keys: " / ".join(format(row[k] * scale, fmt) for k in keys)


_TABLE = [  # (header, metric keys, cell formatter); {t}: t_skip, {b}: band_deg
    ("RMS err after {t:g} s α/β/μ (°)", [f"{a}_rms_deg" for a in _ANGLES], _triple(".4f")),
    ("max err after {t:g} s α/β/μ (°)", [f"{a}_max_deg" for a in _ANGLES], _triple(".4f")),
    ("overshoot α/β/μ (°)", [f"{a}_overshoot_deg" for a in _ANGLES], _triple(".2f")),
    ("settle to ±{b:g}° α/β/μ (s)", [f"{a}_settle_s" for a in _ANGLES], _triple(".2f")),
    ("RMS M l/m/n (kN·m)", [f"{m}_rms_Nm" for m in _MOMENTS], _triple(".0f", 1e-3)),
    ("sat. time l/m/n (s)", [f"{m}_sat_time_s" for m in _MOMENTS], _triple(".2f")),
    (
        "chatter after {t:g} s l/m/n (MN·m/s)",
        [f"{m}_chatter_Nmps" for m in _MOMENTS],
        _triple(".3f", 1e-6),
    ),
    ("surface max / RMS (°)", ["surface_max_deg", "surface_rms_deg"], _triple(".1f")),
    (
        "at position / rate limit (%)",
        ["position_limit_fraction", "rate_limit_fraction"],
        _triple(".0f", 100.0),
    ),
    ("surface rate RMS after {t:g} s (°/s)", ["surface_rate_rms_degps"], _triple(".0f")),
    ("outside fits (%)", ["envelope_fraction"], _triple(".1f", 100.0)),
]


def format_table(comparison, markdown=True):
    """The comparison as a Markdown table, or as aligned plain text.

    Columns: scenario, controller, then errors after ``t_skip`` and overall,
    settling time, RMS moment, time in saturation and chattering index (per
    angle or axis), and for runs flown by surfaces their usage (largest and
    RMS deflection, time at the position and rate limits, RMS surface rate)
    and the time outside the fits' validity; a diverged run shows the time
    it diverged.

    Parameters
    ----------
    comparison : Comparison
    markdown : bool
        Markdown (default) or plain text with aligned columns.

    Returns
    -------
    str
    """
    columns = [c for c in _TABLE if any(c[1][0] in row for row in comparison.rows)]
    header = ["scenario", "controller"] + [
        h.format(t=comparison.t_skip, b=comparison.band_deg) for h, _, _ in columns
    ]
    lines = []
    for row in comparison.rows:
        cells = [row["scenario"], row["controller"]]
        if row["finite"]:
            cells += [f(row, keys) for _, keys, f in columns]
        else:
            cells += [f"diverged at t = {row['t_diverged']:.3f} s"] + [""] * (len(columns) - 1)
        lines.append(cells)
    if markdown:
        return "\n".join(
            ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
            + ["| " + " | ".join(c) + " |" for c in lines]
        )
    widths = [max(len(r[j]) for r in [header] + lines) for j in range(len(header))]
    return "\n".join(
        "  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in [header] + lines
    )


def _overlay(runs, transform, labels, columns):
    """One multi-trace response (a trace per controller) of transformed signals."""
    time = runs[0][1].time
    data = [transform(response) for _, response in runs]
    keep = envelope_indices(time, np.vstack(data), columns)
    return control.combine_time_responses(
        [
            control.TimeResponseData(time[keep], d[:, keep], output_labels=labels, issiso=False)
            for d in data
        ],
        trace_labels=[c for c, _ in runs],
    )


def _scenario_runs(comparison, scenario):
    """The (controller, response) pairs of one scenario of a comparison."""
    if scenario not in comparison.scenarios:
        raise ValueError(f"scenario={scenario!r}: must be one of {sorted(comparison.scenarios)}")
    return [(c, r) for (s, c), r in comparison.responses.items() if s == scenario]


def _plot_overlays(fig, axes, runs, panels, linewidth):
    """One column of axes per panel ``(transform, labels)``: every run's transformed signals
    overlaid (a trace per controller, in its colour), decimated to the axes' width."""
    if not runs:
        return
    columns = max(1, int(fig.get_figwidth() * fig.dpi / 3))
    props = [
        {
            "color": COLORS[CONTROLLERS.index(c) if c in CONTROLLERS else 3 + k],
            "linewidth": linewidth,
        }
        for k, (c, _) in enumerate(runs)
    ]
    for col, (transform, labels) in enumerate(panels):
        control.time_response_plot(
            _overlay(runs, transform, labels, columns),
            ax=axes[:, [col]],
            overlay_traces=True,
            plot_inputs=False,
            show_legend=False,
            trace_props=props,
        )


def _grid_and_labels(axes):
    """Grids, the time label on the bottom row only, panel letters."""
    for a in axes.reshape(-1):
        a.grid(alpha=0.3, lw=0.5)
        a.set_xlabel("")
    for a in axes[-1]:
        a.set_xlabel("$t$ (s)")
    label_panels(axes)


def overlay_figure(comparison, scenario, *, ax=None):
    """Figure of one scenario: attitudes, tracking errors and moments of every controller.

    The controllers' responses are overlaid with `control.combine_time_responses`
    and `control.time_response_plot` (one trace per controller, in the colours of
    :data:`nsvctl.studies.plotting.COLORS`, named in the legend by
    :func:`nsvctl.files.gains_file.display_name`), decimated to the width of the axes.

    Parameters
    ----------
    comparison : Comparison
    scenario : str
        A key of ``comparison.scenarios``.
    ax : array_like of 9 matplotlib.axes.Axes, optional
        Draw there (3 × 3) instead of a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        3 × 3 axes: angle (with the command, dashed), error (°, symlog: linear
        within ±:data:`nsvctl.studies.figures.ERROR_LINTHRESH`),
        moment (MN·m, with the saturation levels dotted) for α/l, β/m, μ/n.
    """
    runs = _scenario_runs(comparison, scenario)
    fig, axes = figure_axes(
        ax, (3, 3), (13, 8), dict(left=0.06, top=0.92, wspace=0.32), sharex=True
    )
    commands = [f"{a}_d" for a in _ANGLES]
    _plot_overlays(
        fig,
        axes,
        runs,
        [
            (lambda r: np.degrees(signals(r, *_ANGLES)), _ANGLES),
            (
                lambda r: np.degrees(signals(r, *_ANGLES) - signals(r, *commands)),
                [f"{a}_err" for a in _ANGLES],
            ),
            (lambda r: signals(r, *_MOMENTS) / 1e6, _MOMENTS),
        ],
        linewidth=0.9,
    )
    if runs:
        plot_signals(
            axes[:, 0],
            runs[0][1],
            commands,
            scale=np.degrees(1.0),
            color=OKABE_ITO["black"],
            linestyle="--",
            linewidth=0.8,
            label="command",
        )
    limits = (comparison.options or CascadeOptions()).moment_limits.arrays(3)
    for i, (a, m) in enumerate(zip((r"\alpha", r"\beta", r"\mu"), ("l", "m", "n"))):
        axes[i, 0].set_ylabel(f"${a}$ (°)")
        symlog_axis(axes[i, 1], ERROR_LINTHRESH, f"${a} - {a}_d$ (°)")
        axes[i, 2].set_ylabel(f"${m}$ (MN·m)")
        for level in limits:
            axes[i, 2].axhline(level[i] / 1e6, color=OKABE_ITO["black"], lw=0.7, ls=":")
    _grid_and_labels(axes)
    lines = axes[0, 0].get_lines()
    handles = list(lines[: len(runs)]) + list(lines[-1:]) if runs else []
    labels = [display_name(c) for c, _ in runs] + ["command"] if runs else []
    diverged = [r for r in comparison.rows if r["scenario"] == scenario and not r["finite"]]
    note = "; ".join(
        f"{display_name(r['controller'])} diverged at t = {r['t_diverged']:.2f} s" for r in diverged
    )
    if ax is None:
        fig.legend(handles, labels, loc="lower center", ncols=len(labels), frameon=False)
        fig.suptitle(f"scenario {scenario}" + (f" ({note})" if note else ""), fontsize=10)
    else:
        axes[0, 0].legend(handles, labels, loc="upper right", fontsize=8)
    return fig


def surface_overlay_figure(comparison, scenario, *, ax=None):
    """Figure of one scenario flown by surfaces: every controller's elevon and rudder
    positions (°) and rates (°/s), with the servo limits dotted.

    Parameters
    ----------
    comparison : Comparison
    scenario : str
    ax : array_like of 6 matplotlib.axes.Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    runs = _scenario_runs(comparison, scenario)
    fig, axes = figure_axes(
        ax, (3, 2), (10, 6.5), dict(left=0.08, top=0.92, wspace=0.28), sharex=True
    )
    _plot_overlays(
        fig,
        axes,
        runs,
        [
            (lambda r, n=names: np.degrees(signals(r, *n)), names)
            for names in (list(SURFACE_NAMES), list(SURFACE_RATE_NAMES))
        ],
        linewidth=0.8,
    )
    act = comparison.scenarios[scenario].vehicle.actuators
    for i, symbol in enumerate((r"\delta_{RE}", r"\delta_{LE}", r"\delta_R")):
        axes[i, 0].set_ylabel(f"${symbol}$ (°)")
        axes[i, 1].set_ylabel(f"$\\dot{symbol}$ (°/s)")
        for col, level in (
            (0, np.degrees(act.position_limits[1][i])),
            (1, np.degrees(act.rate_limits[i])),
        ):
            for sign in (1, -1):
                axes[i, col].axhline(sign * level, color=OKABE_ITO["black"], lw=0.7, ls=":")
    _grid_and_labels(axes)
    handles = list(axes[0, 0].get_lines()[: len(runs)])
    labels = [display_name(c) for c, _ in runs]
    if ax is None:
        fig.legend(handles, labels, loc="lower center", ncols=max(1, len(labels)), frameon=False)
        fig.suptitle(f"scenario {scenario}: surfaces", fontsize=10)
    return fig


def save_comparison(result, folder, *, figures=True, formats=("png",)):
    """Write the table as ``comparison.csv``, ``comparison.json`` and ``comparison.md``,
    and (optionally) one ``compare_{scenario}`` figure per scenario.

    The CSV and JSON hold every metric of every run (one row per run, SI
    units, empty / null where a diverged run has no value); the Markdown file
    the :func:`format_table` of the runs.

    Parameters
    ----------
    result : Comparison
    folder : str
        Output folder (created if needed).
    figures : bool
        Also write one :func:`overlay_figure` per scenario.
    formats : sequence of {"png", "pdf", "svg"}
        Figure formats.

    Returns
    -------
    list of str
        The paths written.
    """
    os.makedirs(folder, exist_ok=True)
    paths = write_table(result.rows, os.path.join(folder, "comparison"))
    paths.append(os.path.join(folder, "comparison.md"))
    first = next(iter(result.scenarios.values()))
    with open(paths[-1], "w") as fh:
        fh.write(
            f"T = {first.T:g} s, dt = {first.dt:g} s ({first.method}); TSM engine "
            f"{result.engine}; chattering index = RMS of dM/dt.\n\n"
            f"{format_table(result)}\n"
        )
    if figures:
        for name in result.scenarios:
            paths += save_figure(
                overlay_figure(result, name), os.path.join(folder, f"compare_{name}"), formats
            )
            if result.options is not None and result.options.actuation == "surfaces":
                paths += save_figure(
                    surface_overlay_figure(result, name),
                    os.path.join(folder, f"compare_{name}_surfaces"),
                    formats,
                )
    return paths
