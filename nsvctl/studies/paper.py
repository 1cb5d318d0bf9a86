"""The paper's §5 study in one call: every configuration, its figures, files and metrics table.

``nsvctl paper`` on the command line (:mod:`nsvctl.studies.paper_cli`) runs :func:`run_paper`.
"""

import contextlib
import os
import sys

from ..files.gains_file import is_gains_file, resolve_gains
from ..blocks.params import DELTA_READINGS
from .scenario import Scenario
from ..engine.simulate import SimulationDiverged
from .study import run_scenario, scenario_system, check_results_memory, MEMORY_LIMIT_BYTES
from ..validate import check_choice, check_nonnegative, check_output_folder
from ..extras import require
from ..interrupts import raise_if_interrupted
from ..files.outputs import staged
from .plotting import check_formats, recycled_figures
from .figures import figure_cost, figure_jobs
from .figure_worker import FigureWorker
from ..engine.progress import progress_bar
from ..files.tables import write_table

__all__ = ["run_paper", "metrics_table", "MEMORY_LIMIT_BYTES"]

_TABLE_COLUMNS = [
    # (header, function of a metrics dict)
    ("α rms/max (°)", lambda m: f"{m['alpha_rms_deg']:.4f} / {m['alpha_max_deg']:.4f}"),
    ("β rms/max (°)", lambda m: f"{m['beta_rms_deg']:.4f} / {m['beta_max_deg']:.4f}"),
    ("μ rms/max (°)", lambda m: f"{m['mu_rms_deg']:.4f} / {m['mu_max_deg']:.4f}"),
    (
        "peak l/m/n (MN·m)",
        lambda m: " ".join(
            f"{m[f'{a}_peak_pos_Nm'] / 1e6:+.2f}/{m[f'{a}_peak_neg_Nm'] / 1e6:+.2f}"
            for a in ("l_ctrl", "m_ctrl", "n_ctrl")
        ),
    ),
    (
        "sat. time l/m/n (%)",
        lambda m: "/".join(
            f"{100 * m[f'{a}_sat_fraction']:.1f}" for a in ("l_ctrl", "m_ctrl", "n_ctrl")
        ),
    ),
    (
        "RMS(D_s−D̂_s)/peak (%)",
        lambda m: "/".join(f"{100 * m[f'D_s[{i}]_rel_err']:.2f}" for i in range(3)),
    ),
    (
        "RMS(D_f−D̂_f)/peak (%)",
        lambda m: "/".join(f"{100 * m[f'D_f[{i}]_rel_err']:.2f}" for i in range(3)),
    ),
]


def metrics_table(rows):
    """Markdown table of the paper metrics.

    Parameters
    ----------
    rows : list of (label, metrics dict or None, wall time s, note)
        ``None`` metrics mark a run that did not finish (the note says why).

    Returns
    -------
    str
        The table (Markdown), one row per run.
    """
    header = ["configuration"] + [h for h, _ in _TABLE_COLUMNS] + ["wall (s)"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for label, metrics, wall, note in rows:
        if metrics is None:
            cells = [note] + [""] * (len(_TABLE_COLUMNS) - 1)
        else:
            cells = [f(metrics) for _, f in _TABLE_COLUMNS]
        lines.append("| " + " | ".join([label] + cells + [f"{wall:.2f}"]) + " |")
    return "\n".join(lines)


def run_paper(
    out="nsvctl-paper",
    gains=("tuned", "paper"),
    deltas=DELTA_READINGS,
    scenario=None,
    options=None,
    engine=None,
    figures=True,
    progress=False,
    verbose=True,
    t_skip=5.0,
    memory_limit=MEMORY_LIMIT_BYTES,
    *,
    formats=("png",),
    csv=False,
    record_every=1,
):
    """Run the §5 scenario for every (gain set, Δ reading) and write its files.

    Each configuration gets a folder ``{out}/{gains}-{delta}/`` with what
    :meth:`nsvctl.studies.study.ScenarioResult.save` writes (``timeseries.parquet``,
    ``metrics.json``, the figures ``figure1_attitude``, ``figure2_moments``,
    ``figure3_disturbance`` and, on request, ``timeseries.csv``); ``{out}``
    gets the table of all runs as ``metrics.md``, ``metrics.csv`` and
    ``metrics.json`` (one row per configuration).

    Parameters
    ----------
    out : str
        Output folder.
    gains : sequence of str
        Gain sets (``"tuned"``, ``"paper"``) or gains files written by ``nsvctl
        tune`` (:mod:`nsvctl.files.gains_file`; a file's configurations are named
        by its file name without ``.json``).
    deltas : sequence of str
        Δ readings of the auxiliary system (``"saturation"``, ``"measured"``).
    scenario : Scenario, optional
        Default: the paper's §5 case (30 s, dt = 1e-3 s, Euler).
    options : CascadeOptions, optional
        Base options (the Δ reading is overridden per run); default those of
        the scenario's vehicle (:attr:`nsvctl.vehicles.protocol.VehicleModel.options`).  The ``"paper"``
        gain set always runs with exact sign (phi = 0), the paper's own
        sign() (``docs/reading.md``).
    engine : str, optional
        Simulation engine (default: that of :func:`nsvctl.studies.study.run_scenario`).
    figures, progress, verbose : bool
        Write the figures; show a progress bar over the configurations;
        print the table.
    formats : sequence of {"png", "pdf", "svg"}
        Figure formats.
    csv : bool
        Also write ``timeseries.csv`` per configuration.
    record_every : int
        Keep every k-th time point (the metrics use every step).
    t_skip : float
        Metrics "after the transient" use t >= t_skip (s); must be < T.
    memory_limit : int
        Largest size (bytes) of the kept results
        (:func:`nsvctl.studies.study.check_results_memory`); a longer or finer run is
        refused before it starts.

    Returns
    -------
    list of ScenarioResult
        The finished runs (a diverged run is reported in the table instead).

    Raises
    ------
    ValueError
        A bad value, ``t_skip >= T``, results larger than ``memory_limit``,
        or an output folder that cannot be written: all before any simulation.
    MissingExtra
        pyarrow (the "results" extra) is not installed: before any simulation.
    """
    scenario = Scenario() if scenario is None else scenario
    base = scenario.model.options if options is None else options
    resolved = {}
    for g in gains:
        label = os.path.splitext(os.path.basename(g))[0] if is_gains_file(g) else g
        if label in resolved:
            raise ValueError(f"gains={g!r}: a second configuration named {label!r}")
        resolved[label] = resolve_gains(g, "tsm")
    gains = list(resolved)
    for d in deltas:
        check_choice("delta", d, DELTA_READINGS)
    if check_nonnegative("t_skip", t_skip) >= scenario.T:
        raise ValueError(
            f"t_skip={t_skip!r}: must be < T={scenario.T!r} (the metrics use t >= t_skip)"
        )
    check_results_memory(
        scenario_system(scenario, options=base),
        scenario,
        len(gains) * len(deltas),
        record_every=record_every,
        memory_limit=memory_limit,
    )
    check_output_folder("out", out)  # a configuration's folder appears when complete
    for folder in [os.path.join(out, f"{g}-{d}") for g in gains for d in deltas]:
        if os.path.lexists(folder) and not os.path.isdir(folder):
            raise ValueError(f"out={folder!r}: is a file, not a folder")
    if figures:
        check_formats(formats)
    require("pyarrow.parquet", "writing timeseries.parquet")  # before any simulation
    kwargs = {} if engine is None else {"engine": engine}
    results, rows = [], []
    bar = progress_bar(len(gains) * len(deltas), progress, "paper", "run")
    # The figures of a configuration are drawn by a second process (FigureWorker) while
    # the next one runs; its folder is moved in place once they are written.
    folders = {}  # configuration -> ExitStack of its staged folder, not yet complete
    with (
        recycled_figures(),  # the twelve figures are three layouts
        contextlib.ExitStack() as unfinished,
        FigureWorker(parallel=figures, cost=figure_cost) as worker,
    ):

        def complete(label, exc):
            stack = folders.pop(label)
            if exc is None:
                stack.close()
            else:  # raised where the folder is staged: it is removed, a path named as asked
                try:
                    raise exc
                except BaseException:
                    if not stack.__exit__(*sys.exc_info()):
                        raise

        for g in gains:
            for d in deltas:
                opts = base.replace(delta=d, **({"phi": 0.0} if resolved[g] == "paper" else {}))
                opts = opts.flying(resolved[g])  # a gains file's law
                label = f"{g}-{d}"
                try:
                    res = run_scenario(
                        scenario,
                        resolved[g],
                        opts,
                        t_skip=t_skip,
                        record_every=record_every,
                        **kwargs,
                    )
                except SimulationDiverged as exc:
                    rows.append((label, None, float("nan"), f"diverged at t = {exc.t:.3f} s"))
                    if verbose:
                        print(f"{label}: {exc}")
                else:
                    stack = contextlib.ExitStack()
                    unfinished.push(stack)  # removed if the run stops before it is complete
                    folders[label] = stack
                    partial = stack.enter_context(staged(os.path.join(out, label)))
                    try:
                        res.save(partial, figures=False, csv=csv)
                    except BaseException:
                        if not stack.__exit__(*sys.exc_info()):
                            raise
                    if figures:
                        worker.submit(label, figure_jobs(res, partial, formats))
                    else:
                        complete(label, None)
                    results.append(res)
                    rows.append((label, res.metrics, res.wall_time, ""))
                for done in worker.finished():
                    complete(*done)
                bar.update(1)
        for done in worker.finish():
            complete(*done)
    bar.close()
    raise_if_interrupted()  # the summary says the run finished: not after a lost Ctrl-C
    table = metrics_table(rows)
    with open(os.path.join(out, "metrics.md"), "w") as fh:
        fh.write(
            f"Scenario: T = {scenario.T} s, dt = {scenario.dt} s, {scenario.method}; "
            f"metrics after {t_skip:g} s.\n\n{table}\n"
        )
    write_table(
        [
            {"configuration": label, "wall_s": wall, "note": note, **(m or {})}
            for label, m, wall, note in rows
        ],
        os.path.join(out, "metrics"),
    )
    if verbose:
        print(table)
        print(f"\nwrote {os.path.abspath(out)}")
    return results
