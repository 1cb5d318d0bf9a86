"""A new vehicle is one module plus its registration: a third vehicle, defined here, flies the
§4 cascade through the public API without any change to nsvctl."""

import pathlib
import pickle
import re

import numpy as np
import pytest

import nsvctl
from nsvctl.studies.scenario import Scenario
from nsvctl.studies.study import simulate_cascade
from nsvctl.engine.signals import signals
from nsvctl.vehicles import protocol
from nsvctl.vehicles.protocol import (
    FlownVehicle,
    VehicleModel,
    register_vehicle,
    vehicle_model,
    vehicle_names,
)

HEAVY = 1.5
"""The factor on the paper's vehicle's inertias of the third vehicle."""


class HeavyNSV(VehicleModel):
    """The paper's NSV with 1.5 times its inertias (the controller knows them)."""

    name = "heavy-nsv"

    def vehicle(self, scenario):
        v = nsvctl.Vehicle
        return v(
            eps_F=scenario.eps_F,
            eps_M=scenario.eps_M,
            inertia_scale=scenario.inertia_scale,
            Ixx=HEAVY * v.Ixx,
            Iyy=HEAVY * v.Iyy,
            Izz=HEAVY * v.Izz,
        )


@pytest.fixture
def heavy(monkeypatch):
    monkeypatch.setattr(protocol, "_MODELS", dict(protocol._MODELS))  # undone after the test
    return register_vehicle(HeavyNSV())


def test_the_built_in_vehicles_implement_the_protocol():
    assert vehicle_names()[:2] == ("paper", "winged-cone")
    for name in ("paper", "winged-cone"):
        vehicle = Scenario(vehicle_model=name).vehicle
        assert isinstance(vehicle, FlownVehicle)
        assert list(vehicle.plant().state_labels)[:6] == list(nsvctl.STATE_NAMES)
        assert isinstance(vehicle.design_model(), nsvctl.Vehicle)
    assert vehicle_model("winged-cone").options.actuation == "surfaces"


def test_an_incomplete_vehicle_is_refused_when_built_naming_what_it_lacks():
    class PlantOnly(FlownVehicle):
        def plant(self, name="nsv_plant"):
            return nsvctl.Vehicle().plant(name)

    with pytest.raises(TypeError, match="PlantOnly") as refused:
        PlantOnly()
    assert "design_model" in str(refused.value)
    assert "disturbance_monitor" in str(refused.value)
    assert "plant" not in str(refused.value).replace("PlantOnly", "")

    class Nameless(VehicleModel):
        name = "nameless"

    with pytest.raises(TypeError, match="vehicle"):
        Nameless()


@pytest.mark.parametrize("name", ["paper", "winged-cone"])
def test_the_built_in_vehicles_pickle_as_campaign_workers_receive_them(name):
    vehicle = Scenario(vehicle_model=name, eps_F=0.2).vehicle
    copy = pickle.loads(pickle.dumps(vehicle))
    assert type(copy) is type(vehicle) and copy == vehicle
    assert copy.design_model() == vehicle.design_model()


def test_the_old_table_of_vehicle_options_is_a_warning_view_of_the_registry(heavy):
    from nsvctl.blocks import params

    with pytest.warns(DeprecationWarning, match=r"vehicle_model\(name\)\.options"):
        table = params.VEHICLE_OPTIONS
    assert table == {name: vehicle_model(name).options for name in vehicle_names()}
    assert table["heavy-nsv"] == nsvctl.CascadeOptions()
    assert table["winged-cone"].actuation == "surfaces"
    with pytest.raises(AttributeError, match="VEHICLE_OPTION"):
        params.VEHICLE_OPTION


def test_a_registered_vehicle_is_a_scenario_s_choice(heavy):
    assert "heavy-nsv" in vehicle_names() and vehicle_model("heavy-nsv") is heavy
    with pytest.raises(ValueError, match="'heavy-nsv' is registered already"):
        register_vehicle(HeavyNSV())
    with pytest.raises(
        ValueError,
        match=r"Scenario.mach=6.0: only for "
        r"vehicle_model='winged-cone'",
    ):
        Scenario(vehicle_model="heavy-nsv", mach=6.0)
    with pytest.raises(ValueError, match=r"vehicle_model='light-nsv': must be one of"):
        Scenario(vehicle_model="light-nsv")


def test_a_registered_vehicle_flies_the_cascade_with_its_own_dynamics(heavy):
    """With no uncertainty and no disturbance the controller's model is the heavy vehicle
    itself, so the true compound disturbance D = ẋ - F - G u it estimates is zero to
    rounding; the paper's vehicle scaled to the same inertias (its controller knowing the
    paper's) has a D_f of the size of the moments over the inertia error."""
    quiet = dict(eps_F=0.0, eps_M=0.0, disturbance_scale=0.0, T=2.0)
    heavy_run = simulate_cascade(Scenario(vehicle_model="heavy-nsv", **quiet))
    scaled_run = simulate_cascade(Scenario(inertia_scale=HEAVY, **quiet))
    moments = signals(heavy_run, "l_ctrl", "m_ctrl", "n_ctrl")
    D_f = signals(heavy_run, "D_f[0]", "D_f[1]", "D_f[2]")
    inertia = HEAVY * np.array([[nsvctl.Vehicle.Ixx], [nsvctl.Vehicle.Iyy], [nsvctl.Vehicle.Izz]])
    assert np.max(np.abs(moments / inertia)) > 1e-3  # the controller works
    assert np.max(np.abs(D_f)) < 1e-9 * np.max(np.abs(moments / inertia))
    scaled_D_f = signals(scaled_run, "D_f[0]", "D_f[1]", "D_f[2]")
    expected = signals(scaled_run, "l_ctrl", "m_ctrl", "n_ctrl") / inertia * (1 - HEAVY)
    assert np.max(np.abs(scaled_D_f)) > 1e-3
    np.testing.assert_allclose(
        scaled_D_f[:, 1:], expected[:, 1:], rtol=0.05, atol=0.05 * np.max(np.abs(expected))
    )
    alpha, alpha_d = signals(heavy_run, "alpha", "alpha_d")
    error = np.abs(alpha - alpha_d)  # 12° at t = 0 (α0 = 2°, α_d = -10°)
    assert error[-1] < 0.5 * error[0]


def test_a_registered_vehicle_runs_alike_compiled_and_in_python_control(heavy):
    scenario = Scenario(vehicle_model="heavy-nsv", T=0.05)
    compiled = simulate_cascade(scenario, engine="compiled")
    blocks = simulate_cascade(scenario, engine="blocks")
    np.testing.assert_array_equal(compiled.states, blocks.states)


def test_the_engine_page_s_example_of_a_new_vehicle_runs(monkeypatch, capsys):
    page = (pathlib.Path(__file__).resolve().parents[1] / "docs" / "engine.md").read_text()
    section = page[page.index("## Adding a vehicle") : page.index("## Performance")]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    monkeypatch.setattr(protocol, "_MODELS", dict(protocol._MODELS))
    exec(compile(code, "docs/engine.md", "exec"), {})
    alpha = float(capsys.readouterr().out)
    assert "heavy-nsv" in vehicle_names() and abs(alpha) < 0.5
