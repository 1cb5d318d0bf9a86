"""nsvctl.simulate as a drop-in for control.input_output_response: the same arguments give
the same response (type, labels, shapes, values), one params rule under both, python-control's
signal names, and python-control's arguments on nsvctl's factories."""

import numpy as np
import pytest
import control

import nsvctl
from nsvctl.engine.simulate import InputOutputResponseWarning, SharedParameterWarning

DT = 0.01
T = np.arange(1001) * DT  # 10 s: the loops settle within 1e-3


def mixed_loop():
    """A python-control plant x' = -a x + u + d (parameter a), nsvctl's gain u = K e
    (parameter K) and python-control's summing junction e = r - y, joined by name."""
    plant = control.nlsys(
        lambda t, x, u, p: -p["a"] * x[0] + u[0] + u[1],
        None,
        inputs=["u", "d"],
        outputs="y",
        states="x",
        name="plant",
        params={"a": 1.0},
    )
    controller = nsvctl.gain(2.0, inputs="e", outputs="u", name="ctrl")
    error = control.summing_junction(["r", "-y"], "e", name="error")
    return control.interconnect(
        [plant, controller, error],
        inplist=["r", "d"],
        outlist="y",
        inputs=["r", "d"],
        outputs="y",
        name="loop",
    )


def fixed_step(**kwargs):
    """python-control's call integrating with nsvctl's RK4 on the same grid (with inputs
    constant in time, its linear interpolation is the zero-order hold)."""
    return dict(solve_ivp_method=nsvctl.FixedStepRK4, solve_ivp_kwargs={"first_step": DT}, **kwargs)


def assert_same_response(ours, theirs):
    assert type(ours) is type(theirs)
    for attr in (
        "output_labels",
        "input_labels",
        "state_labels",
        "title",
        "plot_inputs",
        "sysname",
        "issiso",
    ):
        assert getattr(ours, attr) == getattr(theirs, attr), attr
    for a, b in zip(ours, theirs):
        assert np.shape(a) == np.shape(b)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-10)


def test_the_same_arguments_give_the_same_response():
    """python-control's aliases T=, U=, X0=, return_x=, a list input and a stacked X0."""
    args = dict(T=T, U=[1.0, 0], X0=[np.array([0.5])], params={"a": 2.0, "K": 3.0}, return_x=True)
    ours = nsvctl.simulate(mixed_loop(), method="rk4", engine="blocks", **args)
    theirs = control.input_output_response(mixed_loop(), **args, **fixed_step())
    assert_same_response(ours, theirs)
    assert ours.title == "Input/output response for loop" and ours.plot_inputs
    # the closed loop x' = -(a + K) x + K r: its equilibrium K r / (a + K) = 3/5
    assert ours.outputs[0, -1] == pytest.approx(0.6, abs=1e-3)


@pytest.mark.parametrize("params", [{"K": 3.0}, {"ctrl.K": 3.0}, {"a": 2.0, "ctrl.K": 3.0}])
def test_one_params_rule_under_both_simulators(params):
    """A plain key reaches every block with that parameter, nsvctl's gain too; a dotted
    key the one nsvctl block; the same run under both simulators."""
    ours = nsvctl.simulate(mixed_loop(), T, [1.0, 0.0], 0.0, params, method="rk4", engine="blocks")
    theirs = control.input_output_response(mixed_loop(), T, [1.0, 0.0], 0.0, params, **fixed_step())
    np.testing.assert_allclose(ours.outputs, theirs.outputs, rtol=0, atol=1e-10)
    a = params.get("a", 1.0)
    assert ours.outputs[0, -1] == pytest.approx(3.0 / (a + 3.0), abs=1e-3)
    assert ours.params["ctrl.K"].item() == 3.0 and ours.params["plant.a"] == a


def test_keys_no_block_takes_are_refused():
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['Kp'\].*'ctrl.K'.*'a'"):
        nsvctl.simulate(mixed_loop(), T, 1.0, 0.0, {"Kp": 3.0})
    with pytest.raises(ValueError, match=r"'plant' is a python-control block.*give 'a'"):
        nsvctl.simulate(mixed_loop(), T, 1.0, 0.0, {"plant.a": 3.0})
    # under input_output_response nsvctl's blocks refuse their own unknown keys
    with pytest.raises(ValueError, match=r"block 'ctrl' has no parameter 'Q'"):
        control.input_output_response(mixed_loop(), T, 1.0, 0.0, {"ctrl.Q": 3.0})


def test_the_interconnections_own_params_count_under_both():
    plant, controller, error = mixed_loop().syslist
    loop = control.interconnect(
        [plant, controller, error], inplist=["r", "d"], outlist="y", params={"K": 3.0}, name="loop"
    )
    ours = nsvctl.simulate(loop, T, [1.0, 0.0], 0.0, method="rk4", engine="blocks")
    theirs = control.input_output_response(loop, T, [1.0, 0.0], 0.0, **fixed_step())
    np.testing.assert_allclose(ours.outputs, theirs.outputs, rtol=0, atol=1e-10)
    assert ours.outputs[0, -1] == pytest.approx(0.75, abs=1e-3)


def test_a_short_initial_state_is_padded_with_python_controls_warning():
    sys = control.nlsys(
        lambda t, x, u, p: [x[1], -x[0]], None, inputs=0, states=2, outputs=2, name="oscillator"
    )
    with pytest.warns(UserWarning, match="X0 too short; padding with zeros"):
        ours = nsvctl.simulate(sys, T, X0=[1.0], method="rk4")
    with pytest.warns(UserWarning, match="X0 too short; padding with zeros"):
        theirs = control.input_output_response(sys, T, X0=[1.0], **fixed_step())
    assert_same_response(ours, theirs)
    np.testing.assert_allclose(ours.outputs[0], np.cos(T), atol=1e-8)


def test_a_list_of_systems_gives_a_time_response_list():
    ours = nsvctl.simulate([mixed_loop(), mixed_loop()], T, 1.0, method="rk4", engine="blocks")
    theirs = control.input_output_response([mixed_loop(), mixed_loop()], T, 1.0, **fixed_step())
    assert isinstance(ours, control.TimeResponseList) and len(ours) == 2
    for a, b in zip(ours, theirs):
        assert_same_response(a, b)


def test_evaluation_times_on_the_grid_are_the_runs_points():
    full = nsvctl.simulate(mixed_loop(), T, 1.0, method="rk4", engine="blocks")
    some = nsvctl.simulate(mixed_loop(), T, 1.0, method="rk4", engine="blocks", t_eval=T[::20])
    np.testing.assert_array_equal(some.time, T[::20])
    np.testing.assert_array_equal(some.outputs, full.outputs[..., ::20])


@pytest.mark.parametrize(
    "kwargs, why",
    [
        (dict(solve_ivp_method="RK45"), "solve_ivp_method='RK45'"),
        (dict(method="LSODA"), "solve_ivp_method='LSODA'"),
        (dict(solve_ivp_kwargs={"rtol": 1e-8}), "solve_ivp_kwargs"),
        (dict(timepts=np.r_[0.0, 0.3, 0.5, 2.0]), "not uniformly spaced"),
        (dict(t_eval=[0.005, 1.0]), "evaluation_times"),
    ],
)
def test_what_the_fixed_step_cannot_honour_runs_input_output_response(kwargs, why):
    args = dict(timepts=T, inputs=1.0, initial_state=0.0)
    args.update(kwargs)
    with pytest.warns(InputOutputResponseWarning, match=why):
        ours = nsvctl.simulate(mixed_loop(), **args)
    if "method" in args:
        args["solve_ivp_method"] = args.pop("method")
    theirs = control.input_output_response(mixed_loop(), **args)
    assert_same_response(ours, theirs)


def test_a_discrete_time_system_runs_input_output_response():
    sys = control.nlsys(
        lambda t, x, u, p: 0.5 * x + u, None, inputs=1, states=1, outputs=1, dt=1, name="halving"
    )
    t = np.arange(5.0)
    with pytest.warns(InputOutputResponseWarning, match="discrete-time"):
        ours = nsvctl.simulate(sys, t, 0.0, 1.0)
    np.testing.assert_allclose(ours.outputs, 0.5**t)


def test_arguments_neither_takes_are_refused():
    with pytest.raises(TypeError, match="unrecognized keyword"):
        nsvctl.simulate(mixed_loop(), T, 1.0, solver="euler")
    with pytest.raises(TypeError, match="multiple values for parameter `timepts`"):
        nsvctl.simulate(mixed_loop(), T, T=T)
    with pytest.raises(ValueError, match="record_every=2.*input_output_response"):
        nsvctl.simulate(mixed_loop(), T, 1.0, solve_ivp_method="RK45", record_every=2)


def test_signal_names_follow_python_control_for_one_signal():
    assert (
        nsvctl.gain(2.0, inputs="e").input_labels
        == control.nlsys(None, lambda t, x, u, p: u, inputs="e", outputs=1).input_labels
        == ["e"]
    )
    assert nsvctl.gain(2.0).input_labels == ["u[0]"]  # python-control's inputs=1
    assert nsvctl.gain(np.eye(2), inputs="e").input_labels == ["e[0]", "e[1]"]
    assert nsvctl.integrator(2, inputs=2).input_labels == ["u[0]", "u[1]"]
    # the n-channel blocks keep the names loops of them wire
    assert nsvctl.saturation(1, nsvctl.SaturationLimits(1.0, -1.0)).output_labels == ["u[0]"]


def test_two_default_named_blocks_connect():
    first, second = (
        nsvctl.gain(2.0, inputs="r", outputs="e"),
        nsvctl.gain(3.0, inputs="e", outputs="y"),
    )
    assert first.name != second.name
    loop = control.interconnect([first, second], inplist="r", outlist="y")
    resp = nsvctl.simulate(loop, T, 1.0)
    np.testing.assert_allclose(resp.outputs, 6.0)


def test_a_block_input_left_unconnected_is_refused_unless_allowed():
    plant = control.nlsys(
        lambda t, x, u, p: -x + u, None, inputs="xm", outputs="y", states="x", name="plant"
    )
    controller = nsvctl.gain(2.0, inputs="r", outputs="xm[0]", name="ctrl")  # not "xm"
    with pytest.warns(UserWarning, match="Unused input"):
        loop = control.interconnect([plant, controller], inplist="r", outlist="y")
    with pytest.raises(ValueError, match=r"\['plant.xm'\].*unconnected='allow'"):
        nsvctl.simulate(loop, T, 1.0)
    resp = nsvctl.simulate(loop, T, 1.0, unconnected="allow")
    np.testing.assert_array_equal(resp.outputs, 0.0)  # open: xm held at 0


def test_factories_take_python_controls_states_and_params():
    observer = nsvctl.tsm_observer(
        1,
        lambda x: np.zeros(1),
        lambda x: np.eye(1),
        nsvctl.ObserverGains(),
        states=["z_hat"],
        params={"K": 30.0},
    )
    assert observer.state_labels == ["z_hat"] and observer.param_values()["K"] == [30.0]
    assert nsvctl.second_order_actuator(1, 40.0, 0.5, (-1, 1), 2.0, states=2).state_labels == [
        "x[0]",
        "x[1]",
    ]
    with pytest.raises(ValueError, match=r"params: unknown key\(s\) \['Q'\].*\['K'\]"):
        nsvctl.gain(2.0, params={"Q": 1.0})
    with pytest.raises(ValueError, match="name them with outputs="):
        nsvctl.integrator(1, states=["w"])
    # a value given at construction is the one a run's params= would set
    lag = nsvctl.first_order_filter(1, 0.5, name="lag", params={"tau": 0.25})
    same = nsvctl.simulate(
        nsvctl.first_order_filter(1, 0.5, name="lag"), T, 1.0, params={"lag.tau": 0.25}
    )
    np.testing.assert_array_equal(nsvctl.simulate(lag, T, 1.0).outputs, same.outputs)


@pytest.mark.slow
def test_a_parameter_name_two_blocks_share_is_warned_where_the_simulators_would_differ():
    """python-control merges every block's defaults into the interconnection: a
    control.nlsys default 'K' reaches nsvctl's gain under input_output_response (the flat
    key), not under nsvctl.simulate, which says so; an explicit value is the same under
    both."""
    plant, controller, error = mixed_loop().syslist
    prefilter = control.nlsys(
        None,
        lambda t, x, u, p: p["K"] * u,
        inputs="w",
        outputs="r",
        name="prefilter",
        params={"K": 1.0},
    )
    loop = control.interconnect(
        [prefilter, plant, controller, error], inplist=["w", "d"], outlist="y", name="loop"
    )
    with pytest.warns(SharedParameterWarning, match="'K' of blocks"):
        ours = nsvctl.simulate(loop, T, [1.0, 0.0], method="rk4", engine="blocks")
    theirs = control.input_output_response(loop, T, [1.0, 0.0], **fixed_step())
    assert ours.outputs[0, -1] == pytest.approx(2.0 / 3.0, abs=1e-3)  # K = 2 in the gain
    assert theirs.outputs[0, -1] == pytest.approx(0.5, abs=1e-3)  # K = 1 in both
    ours = nsvctl.simulate(loop, T, [1.0, 0.0], 0.0, {"K": 1.0}, method="rk4", engine="blocks")
    np.testing.assert_allclose(ours.outputs, theirs.outputs, rtol=0, atol=1e-10)
