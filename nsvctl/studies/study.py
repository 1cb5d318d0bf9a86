"""Running the paper scenario: one call from scenario to metrics, figures and files."""

from dataclasses import dataclass, asdict
from functools import lru_cache
import os
import time

import numpy as np
import control

from ..blocks.params import CascadeOptions, cascade_gains
from ..blocks.loops import initial_state
from ..vehicles.cascade import nsv_cascade, plant_state_values
from .scenario import Scenario, Sinusoids, scenario_loop, cascade_metrics
from ..engine.signals import signals
from ..engine.simulate import simulate, check_step, compiled_loop, ENGINES
from ..engine.integrate import Recording
from ..validate import check_integer, check_positive
from ..files.columnar import write_response, read_response
from ..files.jsonio import write_json

__all__ = [
    "ENGINES",
    "MEMORY_LIMIT_BYTES",
    "check_results_memory",
    "cascade_initial_state",
    "scenario_system",
    "simulate_cascade",
    "run_scenario",
    "ScenarioResult",
    "load_result",
    "signal_unit",
    "si_unit",
]


MEMORY_LIMIT_BYTES = 4 * 2**30
"""Default cap (bytes) on the results a study keeps in memory (4 GiB): ``nsvctl paper``,
``compare`` and ``bounds`` (:func:`check_results_memory`)."""


def check_results_memory(
    loop, scenario, runs=1, *, record_every=1, memory_limit=MEMORY_LIMIT_BYTES
):
    """What ``runs`` runs of ``loop`` on ``scenario`` record, refused at once if too large.

    The size is that of :meth:`nsvctl.engine.integrate.Recording.check_memory`: 8
    bytes per output and state and recorded step, per run kept.

    Parameters
    ----------
    loop : control.InterconnectedSystem
        The loop run (e.g. :func:`scenario_system`); the largest one if the
        runs differ.
    scenario : Scenario
        Its ``T`` and ``dt`` give the steps.
    runs : int
        Runs whose results are kept together.
    record_every : int
        Keep every k-th step.
    memory_limit : float
        Largest size (bytes) of all the kept results.

    Returns
    -------
    nsvctl.engine.integrate.Recording
        With ``record_every`` and ``max_bytes = memory_limit``, for the runs.

    Raises
    ------
    ValueError
        ``T=..., dt=...: the results would need ... GiB ...``: before
        anything is compiled or run.
    """
    recording = Recording(
        check_integer("record_every", record_every, 1),
        max_bytes=check_positive("memory_limit", memory_limit),
    )
    try:
        recording.check_memory(
            int(round(scenario.T / scenario.dt)) + 1, loop.noutputs + loop.nstates, runs
        )
    except ValueError as exc:
        raise ValueError(
            f"T={scenario.T!r}, dt={scenario.dt!r}: {exc} (--record-every, a "
            "shorter --T or a larger --dt)"
        ) from None
    return recording


def cascade_initial_state(loop, x0, sigma0=None):
    """Initial state of :func:`nsv_cascade` (or of its :func:`scenario_loop`): plant at
    ``x0`` (SI), observers at z(0) = x(0) + σ0 (default σ0 = 0: on their surface),
    filters, ω_d and auxiliary states at zero.

    Parameters
    ----------
    loop : control.InterconnectedSystem
        From :func:`nsv_cascade` or :func:`scenario_system`.
    x0 : array_like
        α, β, μ (rad), p, q, r (rad/s) (and V, h, γ for a winged cone with
        translational states).
    sigma0 : array_like, optional
        σ_s(0) (rad) then σ_f(0) (rad/s), 6 values: start the TSMDOs off their
        surfaces, e.g. to see their finite-time transient.

    Returns
    -------
    ndarray
        The loop's state vector, in its state order.
    """
    x0 = np.asarray(x0, dtype=float)
    sigma0 = np.zeros(6) if sigma0 is None else np.asarray(sigma0, dtype=float)
    if sigma0.shape != (6,) or not np.all(np.isfinite(sigma0)):
        raise ValueError(f"sigma0={sigma0!r}: must be 6 finite values (σ_s in rad, σ_f in rad/s)")
    values = plant_state_values(loop, x0)
    values.update({f"z_s[{i}]": x0[i] + sigma0[i] for i in range(3)})
    values.update({f"z_f[{i}]": x0[3 + i] + sigma0[3 + i] for i in range(3)})
    return initial_state(loop, values)


def scenario_system(scenario=None, gains="tuned", options=None):
    """The §4 cascade closed by a scenario (:func:`scenario_loop`): no inputs.

    Built once per (scenario, gains, options) and process: python-control takes
    about 10 ms to build the interconnection, a third of a 30 s compiled run.
    The system is shared by the calls that ask for the same configuration.

    Parameters
    ----------
    scenario, gains, options
        As in :func:`simulate_cascade`.

    Returns
    -------
    control.InterconnectedSystem
        The closed loop, shared by the calls with the same arguments.
    """
    scenario = Scenario() if scenario is None else scenario
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario={scenario!r}: must be an nsvctl Scenario")
    return _scenario_system(scenario, gains, options)


@lru_cache(maxsize=32)
def _scenario_system(scenario, gains, options):
    return scenario_loop(nsv_cascade(gains, options, scenario.vehicle), scenario)


def simulate_cascade(
    scenario=None,
    gains="tuned",
    options=None,
    *,
    engine="auto",
    sigma0=None,
    progress=False,
    **recording,
):
    """Simulate the §4 cascade on a scenario; returns `control.TimeResponseData`.

    The response's outputs are those of :func:`nsv_cascade`, then the commands,
    their rates and the disturbances (SI), and the true compound disturbances
    ``D_s[i]``, ``D_f[i]`` (:func:`scenario_loop`).

    Parameters
    ----------
    scenario : Scenario, optional
        Default: the paper's §5 case.
    gains : str or CascadeGains
        ``"tuned"`` (default) or ``"paper"``.
    options : CascadeOptions, optional
    engine : str
        ``"auto"``, ``"compiled"``, ``"linked"``, ``"fused"`` or ``"blocks"``, as in
        :func:`nsvctl.simulate`: compiled (the compiler picks the tier unless ``"linked"``
        or ``"fused"`` is asked) or python-control's evaluation (``"blocks"``); every
        engine gives the same response (``docs/engine.md``).
    sigma0 : array_like, optional
        Start the observers off their surfaces, see :func:`cascade_initial_state`.
    progress : bool
        Show a progress bar (python-control path).
    **recording
        ``record_every``, ``signals``, ``max_bytes``, ``max_state`` of
        :func:`nsvctl.simulate`.

    Returns
    -------
    control.TimeResponseData
    """
    scenario = Scenario() if scenario is None else scenario
    loop = scenario_system(scenario, gains, options)
    return _simulate(loop, scenario, engine, sigma0, progress, recording)


def _simulate(loop, scenario, engine, sigma0, progress, recording):
    if engine not in ENGINES:
        raise ValueError(f"engine={engine!r}: must be one of {ENGINES}")
    return simulate(
        loop,
        scenario.timepts,
        0.0,
        cascade_initial_state(loop, scenario.initial_state, sigma0),
        method=scenario.method,
        engine=engine,
        progress=progress,
        **recording,
    )


_UNITS = [  # (signal-name prefix, CSV unit suffix, factor from SI, SI unit)
    (("alpha", "beta", "mu", "z_s", "xi_s", "s_s"), "deg", np.degrees(1.0), "rad"),
    (
        (
            "p",
            "q",
            "r",
            "v_omega",
            "omega_c",
            "omega_d",
            "z_f",
            "xi_f",
            "s_f",
            "Dhat_s",
            "Dhat_raw_s",
            "D_s",
            "d_s",
            "dalpha_d",
            "dbeta_d",
            "dmu_d",
        ),
        "degps",
        np.degrees(1.0),
        "rad/s",
    ),
    (("domega_d", "Dhat_f", "Dhat_raw_f", "D_f"), "degps2", np.degrees(1.0), "rad/s^2"),
    (("l_ctrl", "m_ctrl", "n_ctrl", "v_M", "d_f", "M_cmd"), "Nm", 1.0, "N*m"),
    (
        ("delta_RE", "delta_LE", "delta_R", "delta_RE_cmd", "delta_LE_cmd", "delta_R_cmd", "gamma"),
        "deg",
        np.degrees(1.0),
        "rad",
    ),
    (("delta_RE_rate", "delta_LE_rate", "delta_R_rate"), "degps", np.degrees(1.0), "rad/s"),
    (("mach",), "", 1.0, ""),
    (("qbar",), "Pa", 1.0, "Pa"),
    (("V",), "mps", 1.0, "m/s"),
    (("h",), "m", 1.0, "m"),
]


def _unit_row(name):
    base = name.split("[")[0]
    if base in ("alpha_d", "beta_d", "mu_d"):
        base = "alpha"
    for row in _UNITS:
        if base in row[0]:
            return row
    raise KeyError(f"no unit known for signal {name!r}")


def signal_unit(name):
    """(CSV unit suffix, factor from SI) of a cascade signal, e.g. ``alpha -> ("deg", 57.3)``.

    Parameters
    ----------
    name : str
        A signal of the cascade (``alpha``, ``l_ctrl``, ...).

    Returns
    -------
    tuple of (str, float)
        The unit of the CSV column and the factor from SI to it.
    """
    return _unit_row(name)[1:3]


def si_unit(name):
    """SI unit of a cascade signal (``"rad"``, ``"rad/s"``, ``"rad/s^2"``, ``"N*m"``).

    States are named after their block (``nsv_plant_alpha``,
    ``tsm_observer_s_z_s[0]``): the unit is that of the signal they end with.
    ``""`` when the name is not a cascade signal.

    Parameters
    ----------
    name : str
        A signal or state name.

    Returns
    -------
    str
    """
    for candidate in (name,) + tuple(name[i + 1 :] for i, c in enumerate(name) if c == "_"):
        try:
            return _unit_row(candidate)[3]
        except KeyError:
            continue
    return ""


def _column(name, unit):
    bare = name.replace('[', '').replace(']', '')
    return f"{bare}_{unit}" if unit else bare


@dataclass
class ScenarioResult:
    """A finished scenario run: the response, its metrics and what produced it."""

    response: control.TimeResponseData
    scenario: Scenario
    gains: str
    options: CascadeOptions
    metrics: dict
    wall_time: float
    engine: str = "auto"

    @property
    def label(self):
        """Short configuration label, e.g. ``tuned/saturation``."""
        return f"{self.gains}/{self.options.delta}"

    def signal(self, name):
        """One signal (SI) by output or input name (``D_s[i]``/``D_f[i]``: the true D)."""
        return signals(self.response, name)[0]

    def table(self):
        """The time series as (header, array) with units in the column names."""
        names = list(self.response.output_labels) + list(self.response.input_labels or [])
        header, cols = ["time_s"], [self.response.time]
        for n in names:
            unit, factor = signal_unit(n)
            header.append(_column(n, unit))
            cols.append(self.signal(n) * factor)
        return header, np.column_stack(cols)

    def metadata(self):
        """What produced the run, as JSON-ready data (gains, options, scenario, engine,
        wall time, metrics)."""
        return {
            "gains": self.gains,
            "options": asdict(self.options),
            "scenario": asdict(self.scenario),
            "engine": self.engine,
            "wall_time_s": self.wall_time,
            "metrics": self.metrics,
        }

    def save(self, folder, figures=True, *, csv=False, formats=("png",)):
        """Write the run into ``folder``.

        Files: ``timeseries.parquet`` (every signal under its own name, SI,
        float64 as computed, units in the column metadata; reload with
        :func:`load_result`), ``metrics.json``, optionally ``timeseries.csv``
        (units in the column names, for spreadsheets) and the figures of
        :data:`nsvctl.studies.figures.FIGURES`.

        Parameters
        ----------
        folder : str
            Created if needed.
        figures : bool
            Write the figures.
        csv : bool
            Also write ``timeseries.csv`` (slow and large for long runs).
        formats : sequence of {"png", "pdf", "svg"}
            Figure formats.

        Returns
        -------
        list of str
            The paths written.
        """
        os.makedirs(folder, exist_ok=True)
        series = os.path.join(folder, "timeseries.parquet")
        columns = (
            list(self.response.output_labels)
            + list(self.response.input_labels or [])
            + list(self.response.state_labels or [])
        )
        info = self.metadata()
        write_response(series, self.response, units={n: si_unit(n) for n in columns}, metadata=info)
        meta = write_json(os.path.join(folder, "metrics.json"), info)
        paths = [series, meta]
        if csv:
            header, data = self.table()
            paths.append(os.path.join(folder, "timeseries.csv"))
            np.savetxt(
                paths[-1], data, delimiter=",", header=",".join(header), comments="", fmt="%.9g"
            )
        if figures:
            from .figures import save_figures

            paths += save_figures(self, folder, formats)
        return paths


def _scenario(data):
    return Scenario(**{k: Sinusoids(**v) if isinstance(v, dict) else v for k, v in data.items()})


def load_result(folder):
    """Read back what :meth:`ScenarioResult.save` wrote.

    Parameters
    ----------
    folder : str

    Returns
    -------
    ScenarioResult
        Its ``response`` equals the saved one to the last bit (time, outputs,
        inputs, states, labels, title); scenario, options, gains, metrics,
        engine and wall time are those of the saved run.

    Raises
    ------
    ValueError
        ``timeseries.parquet`` is missing, not a Parquet file, or not a saved
        scenario result; :class:`nsvctl.files.integrity.DamagedFile` (a
        `ValueError`) if it is damaged (:func:`nsvctl.files.columnar.read_response`).
        The message starts with the file's path.
    """
    path = os.path.join(folder, "timeseries.parquet")
    stored = read_response(path)
    meta = stored.metadata
    try:
        return ScenarioResult(
            stored.response,
            _scenario(meta["scenario"]),
            meta["gains"],
            CascadeOptions(**meta["options"]),
            meta["metrics"],
            meta["wall_time_s"],
            meta["engine"],
        )
    except (KeyError, TypeError) as exc:
        raise ValueError(
            f"{path}: not a saved scenario result (its metadata lacks or mistypes {exc})"
        ) from None


def run_scenario(
    scenario=None,
    gains="tuned",
    options=None,
    *,
    engine="auto",
    t_skip=5.0,
    progress=False,
    **recording,
):
    """Run the cascade on a scenario and compute its metrics.

    ``wall_time`` is the time of the run alone: the loop is compiled (or
    loaded from the disk cache) before it starts.

    Parameters
    ----------
    scenario, gains, options, engine, progress, **recording
        As in :func:`simulate_cascade`.
    t_skip : float
        Time (s) before which the tracking errors are not counted in the metrics.

    Returns
    -------
    ScenarioResult
    """
    scenario = Scenario() if scenario is None else scenario
    options = CascadeOptions() if options is None else options
    gains_name = cascade_gains(gains).name
    loop = scenario_system(scenario, gains, options)
    check_step(loop, scenario.dt, scenario.method)  # before anything compiles
    compiled = compiled_loop(loop, engine, work=scenario.timepts.size)
    if compiled is not None:
        compiled.ensure_compiled()
    start = time.perf_counter()
    response = _simulate(loop, scenario, engine, None, progress, recording)
    wall = time.perf_counter() - start
    metrics = cascade_metrics(response, scenario, options, t_skip=t_skip)
    return ScenarioResult(response, scenario, gains_name, options, metrics, wall, engine)
