"""nsvctl: TSM attitude control of a near-space vehicle, as python-control blocks.

The disturbance-observer-based terminal sliding mode attitude control of a hypersonic
near-space vehicle of Chen, Ren, Wu and Jiang, its plants, studies and analyses.

The public API (:data:`__all__`) loads on first use (PEP 562): ``import nsvctl`` alone
imports none of numba, python-control or scipy, so that the command line's parser
(``nsvctl --help``) starts at once.  The first name used imports every module of
:data:`_API` in its order, which registers the function tables, the metrics' per-step
hook and the blocks' leaf conversion with the engine; the engine's registry asks for the
same load (:func:`nsvctl.engine.add_registrant_loader`) when a loop needs a registration
in a process that imported only submodules.
"""

import importlib as _importlib
import sys as _sys

from . import engine as _engine

__version__ = "0.3.0"

#: Module -> the names of the public API it defines, in the order they import.
_API = {
    "nsvctl.blocks.params": (
        "ObserverGains",
        "AuxiliaryGains",
        "LawGains",
        "LoopGains",
        "CascadeGains",
        "SaturationLimits",
        "CascadeOptions",
        "GAIN_SETS",
        "cascade_gains",
    ),
    "nsvctl.engine.system": ("CompiledSystem", "compiled_system"),
    "nsvctl.vehicles.nsv": (
        "Vehicle",
        "AeroConstants",
        "nsv_plant",
        "slow_drift",
        "slow_gain",
        "fast_drift",
        "fast_gain",
        "STATE_NAMES",
        "MOMENT_NAMES",
    ),
    "nsvctl.vehicles.winged_cone": ("WingedCone", "SurfaceActuators", "winged_cone_plant"),
    "nsvctl.vehicles.effectors": ("control_allocation", "surface_moments", "surface_actuators"),
    "nsvctl.blocks.paper": (
        "affine_plant",
        "saturation",
        "tsm_observer",
        "auxiliary_system",
        "tsm_law",
        "super_twisting_law",
        "first_order_filter",
        "signal_names",
    ),
    "nsvctl.blocks.library": (
        "gain",
        "state_feedback",
        "integrator",
        "summing_junction",
        "first_order_actuator",
        "second_order_actuator",
        "noise_source",
        "sinusoid_source",
    ),
    "nsvctl.blocks.linear": ("linear_block", "as_compiled"),
    "nsvctl.blocks.loops": ("tsm_loop", "tsm_controller_blocks", "initial_state"),
    "nsvctl.vehicles.cascade": ("nsv_cascade",),
    "nsvctl.studies.metrics": (),  # registers the compiled loops' per-step hook
    "nsvctl.studies.scenario_batch": (),  # registers CaseBatch.from_scenarios's batch
    "nsvctl.engine.simulate": (
        "simulate",
        "SimulationDiverged",
        "SlowPathWarning",
        "FixedStepRK4",
        "FixedStepEuler",
        "FixedStepHeun",
        "time_grid",
        "InputOutputResponseWarning",
        "SharedParameterWarning",
    ),
    "nsvctl.engine.signals": ("signals", "list_signals", "select"),
    "nsvctl.engine.batch": ("simulate_batch", "CaseBatch"),
    "nsvctl.studies.loop_figure": ("loop_figure",),
}

__all__ = [name for names in _API.values() for name in names]

_LOADED = []  # [True] once _load_api has started (it runs once per process)


def _load_api():
    """Import every module of :data:`_API` (registering what they register with the engine)
    and bind the public names in the package."""
    if _LOADED:
        return
    _LOADED.append(True)
    package = _sys.modules[__name__]
    for module, names in _API.items():
        loaded = _importlib.import_module(module)
        for name in names:
            package.__dict__[name] = getattr(loaded, name)


_MODULE_OF = {name: module for module, names in _API.items() for name in names}


def __getattr__(name):
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    _load_api()
    # from its module (whose import lock waits for another thread that is loading it)
    return getattr(_importlib.import_module(module), name)


def __dir__():
    return sorted(set(globals()) | set(__all__))


_engine.add_registrant_loader(_load_api)

from . import _deprecated

_deprecated.install(_sys.modules[__name__])  # the 0.2.0 module paths, as warning aliases
