"""What nsvctl asks of a vehicle, and the vehicles it can fly by name.

Two parts make a vehicle:

- the vehicle object (:class:`FlownVehicle`: :class:`nsvctl.Vehicle`, :class:`nsvctl.WingedCone`),
  which gives the §4 cascade (:mod:`nsvctl.vehicles.cascade`) its plant and the actuations
  it can be flown with (:func:`nsvctl.vehicles.effectors.plant_side`), the scenario the monitor of its true compound disturbance and
  its full initial state, a trim and an LQR design their inputs and design condition;
- its model (:class:`VehicleModel`), registered by name (:func:`register_vehicle`): how a
  :class:`~nsvctl.studies.scenario.Scenario` builds the vehicle from its fields, which of the
  Scenario's vehicle fields it reads, its default command and cascade options
  (``--vehicle`` of the command line, ``vehicle`` of campaign files).

This module imports nothing heavy (the command line's parser reads :func:`vehicle_names`):
the built-in models are named by module and attribute, and import when first asked for.
"""

from abc import ABCMeta, abstractmethod
import importlib

__all__ = ["FlownVehicle", "VehicleModel", "register_vehicle", "vehicle_model", "vehicle_names"]


class FlownVehicle(metaclass=ABCMeta):
    """What the cascade, scenarios, trims and LQR designs ask of a vehicle object.

    A vehicle subclasses this (as :class:`nsvctl.Vehicle` and :class:`nsvctl.WingedCone` do)
    and implements :meth:`plant`, :meth:`design_model` and :meth:`disturbance_monitor` (an
    abstract base class: a subclass that leaves one out cannot be built, and the `TypeError`
    names the missing methods); the rest has the defaults of a vehicle flown by its moments
    directly.

    Attributes
    ----------
    actuations : tuple of str
        The :attr:`nsvctl.CascadeOptions.actuation` values it can be flown with.
    surface_names : tuple of str
        The names of the plant's surface position inputs (none: the moments act directly).
    """

    actuations = ("moments",)
    surface_names = ()

    @abstractmethod
    def plant(self, name="nsv_plant"):
        """The plant block (named ``nsv_plant``): inputs the moments ``l_ctrl, m_ctrl,
        n_ctrl``, ``d_s[i]``, ``d_f[i]`` and :attr:`surface_names`; outputs its states (the
        attitude ``alpha .. r`` first), then any other signal."""

    @abstractmethod
    def design_model(self):
        """The model the controller is designed with: an :class:`nsvctl.Vehicle` (the
        paper's model of eqs. (1)-(2), whose F and G the cascade's observers and laws
        evaluate) at the design condition, without uncertainty."""

    @abstractmethod
    def disturbance_monitor(self, actuation="moments"):
        """The static block of the true compound disturbances ``D_s[i]``, ``D_f[i]`` that the
        observers estimate, for a loop flown with ``actuation``."""

    def flown_params(self, actuation="moments"):
        """What a batch of cases reads of this vehicle without building its blocks:
        ``(structure, {block name: {param: value}})``, the parameters of every block of a
        loop flown with ``actuation`` whose values follow from this vehicle rather than
        from its design model (the plant, the disturbance monitor, under their default
        names), as its factories give them; ``structure`` is hashable and, with the
        vehicle's type and design model, fixes those blocks' signals and states.  None
        (the default): not declared, a batch builds the blocks of each vehicle.

        Parameters
        ----------
        actuation : str
            One of :attr:`actuations`.

        Returns
        -------
        tuple or None
        """
        return None

    @property
    def design_point(self):
        """The condition a design is made at, shared by every case that has it (a hashable
        vehicle), or None when the design model does not depend on the flight condition."""
        return None

    def actuation_of(self, plant):
        """The actuation a loop whose plant block is ``plant`` is flown with."""
        return "moments"

    def initial_state(self, attitude):
        """The plant's initial state from the attitude and rates ``attitude`` (6, SI)."""
        return attitude


class VehicleModel(metaclass=ABCMeta):
    """A vehicle a :class:`~nsvctl.studies.scenario.Scenario` flies by name.

    Subclass it, implement :meth:`vehicle` (abstract: a model without it cannot be built),
    and register an instance with :func:`register_vehicle`.

    Attributes
    ----------
    name : str
        ``Scenario.vehicle_model``, ``--vehicle``.
    scenario_fields : tuple of str
        The vehicle fields of the Scenario (``mach``, ``translational``, ...) it reads; the
        others must keep their defaults.
    field_names : dict
        The vehicle's parameter name in its errors -> (the Scenario field that sets it, the
        factor from the Scenario's unit to the vehicle's), to name a refused value as given.
    command : tuple or None
        The default command (``offset, amplitude, frequency, phase`` of a
        :class:`~nsvctl.studies.scenario.Sinusoids`, deg), or None for the paper's §5 one.
    label : str
        What a figure's title calls it ("" for none; default the name, "-" read as " ").
    """

    name = None
    scenario_fields = ()
    field_names = {}
    command = None

    @abstractmethod
    def vehicle(self, scenario):
        """The simulated ("true") vehicle (a :class:`FlownVehicle`) of ``scenario``."""

    def check_scenario(self, scenario):
        """Refuse (ValueError) a scenario this vehicle cannot fly, before it is built."""

    @property
    def label(self):
        return self.name.replace("-", " ")

    @property
    def options(self):
        """The cascade options it is flown with by default (a CascadeOptions)."""
        from ..blocks.params import CascadeOptions

        return CascadeOptions()

    def design_fields(self, scenario):
        """Scenario fields that fix the design of every case of a campaign whose base is
        ``scenario`` (default none: the design does not change from case to case)."""
        return {}


_MODELS = {
    "paper": "nsvctl.vehicles.nsv:PAPER_MODEL",
    "winged-cone": "nsvctl.vehicles.winged_cone:WINGED_CONE_MODEL",
}
"""Name -> a registered :class:`VehicleModel`, or ``"module:attribute"`` of a built-in one."""


def register_vehicle(model):
    """Register ``model`` (a :class:`VehicleModel`) under ``model.name``; returns it.

    A name already registered is refused (ValueError), so that a model never replaces
    another silently.

    Parameters
    ----------
    model : VehicleModel
        The model; its ``name`` becomes a ``--vehicle`` choice.

    Returns
    -------
    VehicleModel
        ``model``.
    """
    if not isinstance(model, VehicleModel):
        raise TypeError(f"model={model!r}: must be a VehicleModel")
    if not isinstance(model.name, str) or not model.name:
        raise ValueError(f"{type(model).__name__}.name={model.name!r}: must be a non-empty string")
    if model.name in _MODELS:
        raise ValueError(f"vehicle {model.name!r} is registered already")
    _MODELS[model.name] = model
    return model


def vehicle_names():
    """The names of the registered vehicle models, in order of registration.

    Returns
    -------
    tuple of str
    """
    return tuple(_MODELS)


def vehicle_model(name):
    """The registered :class:`VehicleModel` ``name`` (ValueError naming the choices).

    Parameters
    ----------
    name : str
        A name of :func:`vehicle_names`.

    Returns
    -------
    VehicleModel
    """
    model = _MODELS.get(name) if isinstance(name, str) else None
    if model is None:
        raise ValueError(f"vehicle_model={name!r}: must be one of {vehicle_names()}")
    if isinstance(model, str):
        module, attribute = model.split(":")
        model = _MODELS[name] = getattr(importlib.import_module(module), attribute)
    return model
