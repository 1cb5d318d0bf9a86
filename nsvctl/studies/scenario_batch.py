"""The batch of §5 scenarios: validated scenarios stacked into one compiled batch.

:func:`scenario_batch` builds the cascade closed by each scenario
(:func:`nsvctl.studies.scenario.scenario_loop`), compiles the first case's loop once
and reads every case's initial state and parameter vector from its own blocks, so
cases differ by vehicle uncertainty, initial state, commands, disturbances, gains and
saturation levels without recompiling; :func:`nsvctl.engine.batch.simulate_batch` runs
them with the metrics of :mod:`nsvctl.studies.metrics` accumulated in the loop.
"""

import numpy as np

from ..vehicles.cascade import cascade_blocks, nsv_cascade
from ..blocks.params import CascadeGains, CascadeOptions, cascade_gains
from ..engine import codegen
from ..engine.batch import CaseBatch, case_vector
from ..engine.simulate import check_step
from .scenario import Scenario, scenario_blocks, scenario_loop
from .study import cascade_initial_state

__all__ = ["scenario_batch"]


def _per_case(name, value, n, cls):
    values = list(value) if isinstance(value, (list, tuple)) else [value] * n
    if len(values) != n or not all(isinstance(v, cls) for v in values):
        raise ValueError(f"{name}: must be one {cls} or a sequence of {n} of them")
    return values


def scenario_batch(scenarios, gains="tuned", options=None):
    """Stack validated :class:`~nsvctl.studies.scenario.Scenario` objects into one batch.

    Parameters
    ----------
    scenarios : sequence of Scenario
        One per case.  ``T``, ``dt``, ``method`` and the number of
        sinusoid terms of each signal must be equal.
    gains : str, CascadeGains or sequence of them
        One for all cases or one per case.
    options : CascadeOptions or sequence of them, optional
        One or one per case; per case, everything but ``tau_d > 0`` (the
        D̂ filter on or off) and the actuation may differ.

    Returns
    -------
    nsvctl.engine.batch.CaseBatch
        For :func:`nsvctl.engine.batch.simulate_batch`.
    """
    scenarios = list(scenarios)
    if not scenarios or not all(isinstance(s, Scenario) for s in scenarios):
        raise ValueError(f"scenarios={scenarios!r}: must be a non-empty sequence of Scenario")
    n = len(scenarios)
    for name in ("T", "dt", "method"):
        values = {getattr(s, name) for s in scenarios}
        if len(values) != 1:
            raise ValueError(
                f"scenarios: {name} must be the same in every case, got {sorted(values)}"
            )
    options = _per_case(
        "options", CascadeOptions() if options is None else options, n, CascadeOptions
    )
    gains = [cascade_gains(g) for g in _per_case("gains", gains, n, (str, CascadeGains))]
    designs = {s.vehicle.design_model() for s in scenarios}
    if len(designs) != 1:
        raise ValueError(
            "scenarios: the controller's design model (the flight condition "
            "it is designed at) must be the same in every case of a batch; "
            "fix it with Scenario.design_mach and design_altitude_km"
        )
    s0 = scenarios[0]
    system = scenario_loop(nsv_cascade(gains[0], options[0], s0.vehicle), s0)
    loop = codegen.compile_system(system, runner="serial")  # the batch's runner
    vectors = []
    for s, g, o in zip(scenarios, gains, options):
        blocks = cascade_blocks(g, o, s.vehicle) + scenario_blocks(s, o.actuation == "surfaces")
        check_step(blocks, s.dt, s.method)
        vectors.append(case_vector(loop, blocks))
    params = np.array(vectors)
    x0 = np.array([cascade_initial_state(system, s.initial_state) for s in scenarios])
    return CaseBatch(system, x0, params, [o.moment_limits for o in options], s0.T, s0.dt, s0.method)
