"""The engine: compiled blocks and the loop compiler that runs any interconnection of them.

:mod:`~nsvctl.engine.system` (compiled blocks), the compiler's fused tier
(:mod:`~nsvctl.engine.codegen`) and linked tier (:mod:`~nsvctl.engine.linking`, with the
runners of ``loop_template``), the compile cache (``compiled``), the fixed-step runs
(:mod:`~nsvctl.engine.integrate`, :mod:`~nsvctl.engine.simulate`, :mod:`~nsvctl.engine.batch`),
the checks of a loop's blocks (:mod:`~nsvctl.engine.blockcheck`), signals by name on any
response (:mod:`~nsvctl.engine.signals`), the notices and progress bars of long runs, and
what the blocks, vehicles and metrics register with the engine
(:mod:`~nsvctl.engine.registry`): the engine imports nothing of them.
"""

__all__ = ["add_registrant_loader", "load_registrants"]

_LOADERS = []


def add_registrant_loader(load):
    """Have the registry call ``load()`` (no arguments) when a registration it needs is
    missing: what imports the modules that register (``nsvctl`` adds the load of its
    public API, which loads on first use).  This module imports nothing, so that adding
    a loader is cheap."""
    if load not in _LOADERS:
        _LOADERS.append(load)


def load_registrants():
    """Call every loader of :func:`add_registrant_loader`, in the order they were added."""
    for load in list(_LOADERS):
        load()
