"""The batch of §5 scenarios: validated scenarios stacked into one compiled batch.

:func:`scenario_batch` closes the cascade of the first case by its scenario
(:func:`nsvctl.studies.scenario.scenario_loop`) once per structure and process, so batches
of one structure share one system object, its preparation and its compiled loop
(:func:`nsvctl.engine.codegen.prepared`).  Each case's parameter vector is assembled
from three parts, each made by the factories that own its numbers: the controller's
blocks, built once per gains, options and design model (:func:`~nsvctl.vehicles.cascade.cascade_blocks`);
the scenario's sources, once per set of signals (:func:`~nsvctl.studies.scenario.scenario_sources`);
and the blocks of the vehicle flown, from the parameters the vehicle declares
(:meth:`~nsvctl.vehicles.protocol.FlownVehicle.flown_params`) without building them (a
vehicle that declares none has its blocks built per vehicle).  Cases differ by vehicle
uncertainty, initial state, commands, disturbances, gains and saturation levels without
recompiling; :func:`nsvctl.engine.batch.simulate_batch` runs them with the metrics of
:mod:`nsvctl.studies.metrics` accumulated in the loop.
"""

import numpy as np

from ..vehicles.cascade import cascade_blocks, nsv_cascade
from ..blocks.params import CascadeGains, CascadeOptions, cascade_gains
from ..engine import codegen
from ..engine.batch import CaseBatch, register_scenario_batch
from ..engine.simulate import check_step
from .scenario import Scenario, scenario_loop, scenario_sources
from .study import cascade_initial_state

__all__ = ["scenario_batch"]

#: Entries each memo of this module keeps (the oldest go first).
MEMO_SIZE = 64

_SYSTEMS, _CONTROLLERS, _SOURCES = {}, {}, {}


def _memo(table, key, make):
    """``table[key]``, made by ``make()`` the first time (at most :data:`MEMO_SIZE` kept)."""
    if key not in table:
        if len(table) >= MEMO_SIZE:
            del table[next(iter(table))]
        table[key] = make()
    return table[key]


def _per_case(name, value, n, cls):
    values = list(value) if isinstance(value, (list, tuple)) else [value] * n
    if len(values) != n or not all(isinstance(v, cls) for v in values):
        raise ValueError(f"{name}: must be one {cls} or a sequence of {n} of them")
    return values


def _signature(block):
    """What fixes a block's program in a compiled loop (its functions and model stage,
    signals, work and parameter layout): equal for the blocks of equal structures."""
    model = block.model
    return (
        block.name,
        type(block),
        block.compiled_update,
        block.compiled_output,
        None if model is None else (model.compiled, model.size, model.reads, model.writes),
        None if model is None else model.parts,
        tuple(block.input_labels),
        tuple(block.output_labels),
        tuple(block.state_labels),
        tuple((k, offset, shape) for k, (offset, shape) in block.param_layout().items()),
        block.work,
        tuple(block.feedthrough_inputs),
        block.named_params,
        block.update_after_output,
    )


def _vector(params):
    """A block's parameter vector from its parameter dict, as the block makes it."""
    if not params:
        return np.zeros(0)
    return np.concatenate([np.array(v, dtype=float).ravel() for v in params.values()])


class _Part:
    """Blocks built once for many cases: each one's signature and parameter vector; the
    step checked once."""

    def __init__(self, blocks, dt, method):
        check_step(blocks, dt, method)
        self.signatures = tuple(_signature(b) for b in blocks)
        self.vectors = {b.name: b.param_vector() for b in blocks}


def _controller(gains, options, vehicle, design, flown, dt, method):
    """The :class:`_Part` of the cascade's blocks and the disturbance monitor for these
    gains and options: one per design model and vehicle structure (per vehicle when
    the vehicle declares no ``flown_params``)."""
    key = (
        gains,
        options,
        type(vehicle),
        design,
        vehicle if flown is None else flown[0],
        dt,
        method,
    )
    return _memo(
        _CONTROLLERS,
        key,
        lambda: _Part(
            cascade_blocks(gains, options, vehicle)
            + [vehicle.disturbance_monitor(options.actuation)],
            dt,
            method,
        ),
    )


def _sources(scenario, dt, method):
    """The :class:`_Part` of the scenario's sources, one per set of signals."""
    key = (
        scenario.command,
        scenario.slow_disturbance,
        scenario.fast_disturbance,
        scenario.disturbance_scale,
        dt,
        method,
    )
    return _memo(_SOURCES, key, lambda: _Part(scenario_sources(scenario), dt, method))


def _flown_vector(leaf, params):
    """The vector of block ``leaf`` from the parameters its vehicle declares, checked
    against the loop's layout."""
    if leaf.max_step is not None:  # a step limit is checked on a block: build it
        raise ValueError(
            f"block {leaf.name!r}: a vehicle's flown_params cannot declare a block with a "
            "step limit"
        )
    layout = leaf.param_layout()
    if list(params) != list(layout) or any(np.shape(v) != layout[k][1] for k, v in params.items()):
        raise ValueError(
            f"case: block {leaf.name!r} differs in structure from the batch's first case "
            f"(its vehicle declares parameters {list(params)}, the loop has {list(layout)})"
        )
    return _vector(params)


class _CaseLoops:
    """Each case's own loop, built when asked (a batch's ``case_systems``; picklable)."""

    def __init__(self, scenarios, gains, options):
        self.scenarios, self.gains, self.options = scenarios, gains, options

    def __call__(self, c):
        scenario = self.scenarios[c]
        return scenario_loop(
            nsv_cascade(self.gains[c], self.options[c], scenario.vehicle), scenario
        )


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
        For :func:`nsvctl.engine.batch.simulate_batch`.  Its ``system`` is shared by the
        batches of one structure made in this process (its defaults are no case's in
        particular); ``case_system(c)`` builds case ``c``'s own loop when asked.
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
    vehicles = [s.vehicle for s in scenarios]
    designs = [v.design_model() for v in vehicles]
    if len(set(designs)) != 1:
        raise ValueError(
            "scenarios: the controller's design model (the flight condition "
            "it is designed at) must be the same in every case of a batch; "
            "fix it with Scenario.design_mach and design_altitude_km"
        )
    s0, dt, method = scenarios[0], scenarios[0].dt, scenarios[0].method
    flown = [v.flown_params(o.actuation) for v, o in zip(vehicles, options)]
    controllers = [
        _controller(g, o, v, designs[0], f, dt, method)
        for g, o, v, f in zip(gains, options, vehicles, flown)
    ]
    sources = [_sources(s, dt, method) for s in scenarios]
    structure = (controllers[0].signatures, sources[0].signatures)
    system = _memo(
        _SYSTEMS,
        structure,
        lambda: scenario_loop(nsv_cascade(gains[0], options[0], vehicles[0]), s0),
    )
    flat = codegen.prepared(system).flat  # once per system object
    leaves = {leaf.name: leaf for leaf in flat.leaves}
    rows = []
    for c in range(n):
        part, source, declared = controllers[c], sources[c], flown[c]
        if (part.signatures, source.signatures) != structure:
            raise ValueError(
                f"case {c}: differs in structure from the batch's first case "
                "(the switching of the D̂ filter, the Δ reading, the law, the actuation "
                "and the number of sinusoid terms must be the same in every case)"
            )
        by_name = {**part.vectors, **source.vectors}
        if declared is not None:
            for name, values in declared[1].items():
                by_name[name] = _flown_vector(leaves[name], values)
        rows.append(np.concatenate([by_name[name] for name in leaves]))
    params = np.array(rows)
    states = {}  # the loop's state vector of each distinct plant state, made once
    x0 = np.empty((n, system.nstates))
    for c, s in enumerate(scenarios):
        plant = s.initial_state
        key = tuple(plant)
        if key not in states:
            states[key] = cascade_initial_state(system, plant)
        x0[c] = states[key]
    return CaseBatch(
        system,
        x0,
        params,
        [o.moment_limits for o in options],
        s0.T,
        dt,
        method,
        case_systems=_CaseLoops(scenarios, gains, options),
    )


register_scenario_batch(scenario_batch)  # for the deprecated CaseBatch.from_scenarios
