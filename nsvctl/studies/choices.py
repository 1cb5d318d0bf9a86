"""The vehicles, a scenario's default horizon and step, and the figure formats of the studies.

A module that imports nothing heavy (only the vehicles' registry,
:mod:`nsvctl.vehicles.protocol`), so that the command line lists them without loading the
studies (:mod:`nsvctl.studies.scenario` and :mod:`nsvctl.studies.plotting` re-export them).
"""

from ..vehicles.protocol import vehicle_names

__all__ = ["VEHICLE_MODELS", "DEFAULT_T", "DEFAULT_DT", "FORMATS", "vehicle_names"]

VEHICLE_MODELS = vehicle_names()
"""The built-in vehicles a scenario can fly
(:attr:`nsvctl.studies.scenario.Scenario.vehicle_model`); :func:`vehicle_names` gives those
registered since too."""
DEFAULT_T = 30.0
"""Horizon (s) of a :class:`nsvctl.studies.scenario.Scenario` unless told otherwise: §5's run."""
DEFAULT_DT = 1e-3
"""Fixed step (s) of a :class:`nsvctl.studies.scenario.Scenario` unless told otherwise."""
FORMATS = ("png", "pdf", "svg")
"""File formats :func:`nsvctl.studies.plotting.save_figure` writes."""
