"""Running the paper scenario: one call from scenario to metrics, figures and files."""

from dataclasses import dataclass, asdict
import json
import os
import time

import numpy as np
import control

from . import codegen
from .params import CascadeOptions, cascade_gains
from .loops import nsv_cascade, initial_state, ATTITUDE, RATES
from .scenario import Scenario, scenario_loop, cascade_metrics, response_signals
from .simulate import simulate, ENGINES
from .jsonio import write_json

__all__ = ["ENGINES", "cascade_initial_state", "scenario_system", "simulate_cascade",
           "run_scenario", "ScenarioResult", "load_result", "signal_unit"]


def cascade_initial_state(loop, x0, sigma0=None):
    """Initial state of :func:`nsv_cascade` (or of its :func:`scenario_loop`): plant at
    ``x0`` (SI), observers at z(0) = x(0) + σ0 (default σ0 = 0: on their surface),
    filters, ω_d and auxiliary states at zero.

    Parameters
    ----------
    loop : control.InterconnectedSystem
        From :func:`nsv_cascade` or :func:`scenario_system`.
    x0 : array_like
        α, β, μ (rad), p, q, r (rad/s).
    sigma0 : array_like, optional
        σ_s(0) (rad) then σ_f(0) (rad/s), 6 values: start the TSMDOs off their
        surfaces, e.g. to see their finite-time transient.
    """
    x0 = np.asarray(x0, dtype=float)
    sigma0 = np.zeros(6) if sigma0 is None else np.asarray(sigma0, dtype=float)
    if sigma0.shape != (6,) or not np.all(np.isfinite(sigma0)):
        raise ValueError(f"sigma0={sigma0!r}: must be 6 finite values (σ_s in rad, σ_f in rad/s)")
    values = {f"nsv_plant.{name}": value for name, value in zip(ATTITUDE + RATES, x0)}
    values.update({f"z_s[{i}]": x0[i] + sigma0[i] for i in range(3)})
    values.update({f"z_f[{i}]": x0[3 + i] + sigma0[3 + i] for i in range(3)})
    return initial_state(loop, values)


def scenario_system(scenario=None, gains="tuned", options=None):
    """The §4 cascade closed by a scenario (:func:`scenario_loop`): no inputs."""
    scenario = Scenario() if scenario is None else scenario
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario={scenario!r}: must be an nsvctl Scenario")
    return scenario_loop(nsv_cascade(gains, options, scenario.vehicle), scenario)


def simulate_cascade(scenario=None, gains="tuned", options=None, *, engine="auto",
                     sigma0=None, progress=False, **recording):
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
    engine : {"auto", "compiled", "blocks"}
        ``"auto"``/``"compiled"``: one compiled right-hand side; ``"blocks"``:
        python-control's evaluation with the fixed-step simulator.  Both give
        the same response (``docs/engine.md``).
    sigma0 : array_like, optional
        Start the observers off their surfaces, see :func:`cascade_initial_state`.
    progress : bool
        Show a progress bar (python-control path).
    **recording
        ``record_every``, ``signals``, ``max_bytes``, ``max_state`` of
        :func:`nsvctl.simulate`.
    """
    scenario = Scenario() if scenario is None else scenario
    loop = scenario_system(scenario, gains, options)
    return _simulate(loop, scenario, engine, sigma0, progress, recording)


def _simulate(loop, scenario, engine, sigma0, progress, recording):
    if engine not in ENGINES:
        raise ValueError(f"engine={engine!r}: must be one of {ENGINES}")
    return simulate(loop, scenario.timepts, 0.0,
                    cascade_initial_state(loop, scenario.initial_state, sigma0),
                    method=scenario.method, engine=engine, progress=progress, **recording)


_UNITS = [  # (signal-name prefix, unit suffix, factor from SI)
    (("alpha", "beta", "mu", "z_s", "xi_s", "s_s"), "deg", np.degrees(1.0)),
    (("p", "q", "r", "v_omega", "omega_c", "omega_d", "z_f", "xi_f", "s_f", "Dhat_s",
      "Dhat_raw_s", "D_s", "d_s", "dalpha_d", "dbeta_d", "dmu_d"), "degps", np.degrees(1.0)),
    (("domega_d", "Dhat_f", "Dhat_raw_f", "D_f"), "degps2", np.degrees(1.0)),
    (("l_ctrl", "m_ctrl", "n_ctrl", "v_M", "d_f"), "Nm", 1.0),
]


def signal_unit(name):
    """(unit suffix, factor from SI) of a cascade signal, e.g. ``alpha -> ("deg", 57.3)``."""
    base = name.split("[")[0]
    if base in ("alpha_d", "beta_d", "mu_d"):
        base = "alpha"
    for prefixes, unit, factor in _UNITS:
        if base in prefixes:
            return unit, factor
    raise KeyError(f"no unit known for signal {name!r}")


def _column(name, unit):
    return f"{name.replace('[', '').replace(']', '')}_{unit}"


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
        return response_signals(self.response, [name])[0]

    def table(self):
        """The time series as (header, array) with units in the column names."""
        names = list(self.response.output_labels) + list(self.response.input_labels or [])
        header, cols = ["time_s"], [self.response.time]
        for n in names:
            unit, factor = signal_unit(n)
            header.append(_column(n, unit))
            cols.append(self.signal(n) * factor)
        return header, np.column_stack(cols)

    def save(self, folder, figures=True):
        """Write ``timeseries.csv``, ``metrics.json`` and (optionally) the two figures.

        Returns the list of paths written.
        """
        os.makedirs(folder, exist_ok=True)
        header, data = self.table()
        csv = os.path.join(folder, "timeseries.csv")
        np.savetxt(csv, data, delimiter=",", header=",".join(header), comments="", fmt="%.9g")
        meta = write_json(os.path.join(folder, "metrics.json"),
                          {"gains": self.gains, "options": asdict(self.options),
                           "scenario": asdict(self.scenario), "engine": self.engine,
                           "wall_time_s": self.wall_time, "metrics": self.metrics})
        paths = [csv, meta]
        if figures:
            from .figures import attitude_figure, moment_figure
            for fname, make in (("figure1_attitude.png", attitude_figure),
                                ("figure2_moments.png", moment_figure)):
                fig = make(self)
                path = os.path.join(folder, fname)
                fig.savefig(path, dpi=120)
                paths.append(path)
                import matplotlib.pyplot as plt
                plt.close(fig)
        return paths


_UNIT_FACTORS = {unit: factor for _, unit, factor in _UNITS}


def load_result(folder):
    """Read back what :meth:`ScenarioResult.save` wrote: (time series dict in SI, metadata).

    The time series is ``{signal name: array}`` with the units removed.

    Raises
    ------
    ValueError
        A file is missing or malformed: the message names the file, and a CSV
        whose rows do not have one value per header column is refused.
    """
    csv = os.path.join(folder, "timeseries.csv")
    meta_path = os.path.join(folder, "metrics.json")
    try:
        with open(csv) as fh:
            header = fh.readline().strip().split(",")
        data = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
        with open(meta_path) as fh:
            meta = json.load(fh)
    except OSError as exc:
        raise ValueError(f"{exc.filename}: cannot be read ({exc.strerror})") from None
    except ValueError as exc:  # numpy's ragged rows, json's syntax errors
        name = meta_path if isinstance(exc, json.JSONDecodeError) else csv
        raise ValueError(f"{name}: malformed ({exc})") from None
    if data.shape[1] != len(header) or header[0] != "time_s":
        raise ValueError(f"{csv}: {len(header)} header columns starting {header[0]!r}, "
                         f"rows of {data.shape[1]} values: need one value per column, "
                         "time_s first")
    series = {"time": data[:, 0]}
    for j, col in enumerate(header[1:], start=1):
        name, _, unit = col.rpartition("_")
        if unit not in _UNIT_FACTORS:
            raise ValueError(f"{csv}: column {col!r}: unit {unit!r} is not one of "
                             f"{sorted(_UNIT_FACTORS)}")
        series[name] = data[:, j] / _UNIT_FACTORS[unit]
    return series, meta


def run_scenario(scenario=None, gains="tuned", options=None, *, engine="auto", t_skip=5.0,
                 progress=False, **recording):
    """Run the cascade on a scenario and compute its metrics.

    ``wall_time`` is the time of the run alone: the loop is compiled (or
    loaded from the disk cache) before it starts.  ``**recording`` as in
    :func:`simulate_cascade`.

    Returns
    -------
    ScenarioResult
    """
    scenario = Scenario() if scenario is None else scenario
    options = CascadeOptions() if options is None else options
    gains_name = cascade_gains(gains).name
    loop = scenario_system(scenario, gains, options)
    if engine != "blocks" and codegen.why_not_compilable(loop) is None:
        codegen.compile_system(loop).ensure_compiled()
    start = time.perf_counter()
    response = _simulate(loop, scenario, engine, None, progress, recording)
    wall = time.perf_counter() - start
    metrics = cascade_metrics(response, scenario, options, t_skip=t_skip)
    return ScenarioResult(response, scenario, gains_name, options, metrics, wall, engine)
