"""Running the paper scenario: one call from scenario to metrics, figures and files."""

from dataclasses import dataclass, asdict, field
import json
import os
import time

import numpy as np
import control

from .params import CascadeOptions, cascade_gains
from .loops import nsv_cascade, initial_state, ATTITUDE, RATES
from .scenario import (Scenario, scenario_inputs, cascade_metrics, true_disturbance,
                       response_signals)
from .simulate import simulate
from .engine import simulate_scenario, simulate_nsv_cascade
from .jsonio import write_json

__all__ = ["ENGINES", "cascade_initial_state", "simulate_cascade", "run_scenario",
           "ScenarioResult", "load_result", "signal_unit"]

ENGINES = ("fast", "blocks")


def cascade_initial_state(loop, x0, sigma0=None):
    """Initial state of :func:`nsv_cascade`: plant at ``x0`` (SI), observers at
    z(0) = x(0) + σ0 (default σ0 = 0: on their surface), filters, ω_d and
    auxiliary states at zero.

    Parameters
    ----------
    loop : control.InterconnectedSystem
        From :func:`nsv_cascade`.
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
    values = dict(zip(ATTITUDE + RATES, x0))
    values.update({f"z_s[{i}]": x0[i] + sigma0[i] for i in range(3)})
    values.update({f"z_f[{i}]": x0[3 + i] + sigma0[3 + i] for i in range(3)})
    return initial_state(loop, values)


def simulate_cascade(scenario=None, gains="tuned", options=None, *, engine="fast",
                     sigma0=None, progress=False):
    """Simulate the §4 cascade on a scenario; returns `control.TimeResponseData`.

    The response's outputs are those of :func:`nsv_cascade` and its inputs the
    commands and disturbances (SI).

    Parameters
    ----------
    scenario : Scenario, optional
        Default: the paper's §5 case.
    gains : str or CascadeGains
        ``"tuned"`` (default) or ``"paper"``.
    options : CascadeOptions, optional
    engine : {"fast", "blocks"}
        ``"fast"`` (default): the compiled engine
        (:func:`nsvctl.engine.simulate_scenario`); ``"blocks"``: the
        python-control interconnection with the fixed-step simulator.  Both
        give the same response (``docs/engine.md``).
    sigma0 : array_like, optional
        Start the observers off their surfaces, see :func:`cascade_initial_state`.
    progress : bool
        Show a progress bar (block engine only).
    """
    scenario = Scenario() if scenario is None else scenario
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario={scenario!r}: must be an nsvctl Scenario")
    options = CascadeOptions() if options is None else options
    if engine not in ENGINES:
        raise ValueError(f"engine={engine!r}: must be one of {ENGINES}")
    if engine == "fast" and sigma0 is None:
        return simulate_scenario(scenario, gains, options)
    loop = nsv_cascade(gains, options, scenario.vehicle)
    t = scenario.timepts
    run = (t, scenario_inputs(scenario, t),
           cascade_initial_state(loop, scenario.initial_state, sigma0))
    if engine == "fast":
        return simulate_nsv_cascade(*run, gains=gains, options=options, vehicle=scenario.vehicle,
                                    method=scenario.method)
    return simulate(loop, *run, method=scenario.method, progress=progress)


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
    engine: str = "blocks"
    D_true: np.ndarray = field(default=None, repr=False)

    @property
    def label(self):
        """Short configuration label, e.g. ``tuned/saturation``."""
        return f"{self.gains}/{self.options.delta}"

    def signal(self, name):
        """One signal (SI) by output or input name, or ``D_s[i]``/``D_f[i]`` (true D)."""
        if name.startswith(("D_s[", "D_f[")):
            row = int(name[4]) + (3 if name.startswith("D_f") else 0)
            return self.D_true[row]
        return response_signals(self.response, [name])[0]

    def table(self):
        """The time series as (header, array) with units in the column names."""
        names = (list(self.response.output_labels) + list(self.response.input_labels)
                 + [f"D_s[{i}]" for i in range(3)] + [f"D_f[{i}]" for i in range(3)])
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


def run_scenario(scenario=None, gains="tuned", options=None, *, engine="fast", t_skip=5.0,
                 progress=False):
    """Run the cascade on a scenario and compute its metrics.

    Returns
    -------
    ScenarioResult
    """
    scenario = Scenario() if scenario is None else scenario
    options = CascadeOptions() if options is None else options
    gains_name = cascade_gains(gains).name
    start = time.perf_counter()
    response = simulate_cascade(scenario, gains, options, engine=engine, progress=progress)
    wall = time.perf_counter() - start
    metrics = cascade_metrics(response, scenario, options, t_skip=t_skip)
    D_s, D_f = true_disturbance(response, scenario.vehicle)
    return ScenarioResult(response, scenario, gains_name, options, metrics, wall, engine,
                          np.vstack([D_s, D_f]))
