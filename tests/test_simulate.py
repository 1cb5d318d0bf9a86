"""The fixed-step simulator: agreement with python-control, order of accuracy, divergence."""

import numpy as np
import pytest
import control

import nsvctl
from nsvctl.engine.methods import TABLE
from nsvctl.engine.simulate import SOLVERS


def pendulum():
    return control.nlsys(
        lambda t, x, u, p: [x[1], -np.sin(x[0]) - 0.3 * x[1] + u[0]],
        None,
        inputs=["torque"],
        states=["theta", "omega"],
        outputs=["theta", "omega"],
        name="pendulum",
    )


def exact(T):
    sys = pendulum()
    resp = control.input_output_response(
        sys, [0.0, T], 0.5, [1.0, 0.0], solve_ivp_kwargs=dict(rtol=1e-12, atol=1e-12)
    )
    return resp.states[:, -1]


def test_matches_input_output_response_on_a_smooth_system():
    sys, t = pendulum(), np.linspace(0, 5, 501)
    ours = nsvctl.simulate(sys, t, 0.5, [1.0, 0.0], method="rk4")
    ref = control.input_output_response(
        sys, t, 0.5, [1.0, 0.0], solve_ivp_kwargs=dict(rtol=1e-12, atol=1e-12)
    )
    np.testing.assert_allclose(ours.outputs, ref.outputs, atol=1e-9)
    assert list(ours.output_labels) == ["theta", "omega"]
    assert list(ours.state_labels) == ["theta", "omega"]


@pytest.mark.parametrize("method, order", [(m.name, m.order) for m in TABLE.values()])
def test_convergence_order(method, order):
    ref = exact(2.0)
    errors = []
    for n in (50, 100, 200):
        resp = nsvctl.simulate(pendulum(), np.linspace(0, 2, n + 1), 0.5, [1.0, 0.0], method=method)
        errors.append(np.max(np.abs(resp.states[:, -1] - ref)))
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    np.testing.assert_allclose(rates, order, atol=0.15)


@pytest.mark.parametrize("solver", SOLVERS.values(), ids=SOLVERS.keys())
def test_ode_solver_classes_inside_input_output_response(solver):
    t = np.linspace(0, 2, 201)
    inside = control.input_output_response(
        pendulum(),
        t,
        0.5,
        [1.0, 0.0],
        solve_ivp_method=solver,
        solve_ivp_kwargs={"first_step": 0.01},
    )
    ours = nsvctl.simulate(pendulum(), t, 0.5, [1.0, 0.0], method=solver.method.name)
    np.testing.assert_allclose(inside.states, ours.states, atol=1e-12)
    with pytest.raises(ValueError, match="first_step"):
        control.input_output_response(pendulum(), t, 0.5, [1.0, 0.0], solve_ivp_method=solver)


def test_zero_order_hold_of_inputs():
    # ẋ = u with u a step at t = 0.5: ZOH integrates the held value over each step
    sys = control.nlsys(lambda t, x, u, p: u, None, inputs=1, states=1, outputs=1)
    t = np.linspace(0, 1, 11)
    u = (t >= 0.5).astype(float)
    resp = nsvctl.simulate(sys, t, u, 0.0, method="rk4")
    np.testing.assert_allclose(resp.outputs, np.maximum(0, t - 0.5), atol=1e-12)


def test_divergence_stops_with_time_and_state():
    blowup = control.nlsys(
        lambda t, x, u, p: x**2, None, inputs=0, states=["x"], outputs=1, name="blowup"
    )  # x(t) = 1/(1 - t) from x(0) = 1
    with pytest.raises(nsvctl.SimulationDiverged, match=r"diverged at t = .*'x'") as info:
        nsvctl.simulate(blowup, np.linspace(0, 2, 2001), 0.0, 1.0, method="euler")
    assert 1.0 < info.value.t < 2.0
    assert np.all(np.isfinite(info.value.state))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(timepts=[0, 0.3, 0.1]), "uniformly spaced"),
        (dict(method="rk45"), "method='rk45'"),
        (dict(initial_state=[1.0, 0.0, 2.0]), "initial_state: 3 values"),
        (dict(ignore_errors=True), "ignore_errors=True"),
        (dict(inputs=np.zeros((2, 11))), "inputs: shape"),
        (dict(initial_state=[np.nan, 0.0]), "must be finite"),
    ],
)
def test_bad_arguments(kwargs, match):
    args = dict(timepts=np.linspace(0, 1, 11), inputs=0.0, initial_state=[1.0, 0.0])
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        nsvctl.simulate(pendulum(), **args)


def test_time_grid():
    np.testing.assert_allclose(nsvctl.time_grid(1.0, 0.25), [0, 0.25, 0.5, 0.75, 1.0])
    with pytest.raises(ValueError, match="dt=0"):
        nsvctl.time_grid(1.0, 0)


def _pid_and_lag(kp=2.0):
    """A python-control loop whose two blocks both have a parameter ``kp``."""
    pid = control.nlsys(
        lambda t, x, u, p: u,
        lambda t, x, u, p: -p["kp"] * u - x,
        inputs=["e"],
        outputs=["u"],
        states=["i"],
        name="pid",
        params={"kp": kp},
    )
    lag = control.nlsys(
        lambda t, x, u, p: -p["kp"] * x + u,
        lambda t, x, u, p: x,
        inputs=["u"],
        outputs=["y"],
        states=["y"],
        name="lag",
        params={"kp": 1.0},
    )
    return control.interconnect(
        [pid, lag],
        connections=[["lag.u", "pid.u"], ["pid.e", "-lag.y"]],
        inplist=["pid.e"],
        outlist=["lag.y"],
    )


def test_a_plain_key_sets_every_python_control_block_with_it_and_a_dotted_one_is_refused():
    """python-control's rule for its blocks: a plain key reaches every block with that
    parameter, under nsvctl.simulate as under input_output_response; "<block>.<param>"
    naming a python-control block (which input_output_response would not give it) is
    refused with the plain name to use."""
    t = np.linspace(0.0, 1.0, 101)
    run = nsvctl.simulate(_pid_and_lag(2.0), t, 1.0, 0.0, method="rk4", params={"kp": 8.0})
    theirs = control.input_output_response(
        _pid_and_lag(2.0),
        t,
        1.0,
        0.0,
        params={"kp": 8.0},
        solve_ivp_method=nsvctl.FixedStepRK4,
        solve_ivp_kwargs={"first_step": 0.01},
    )
    np.testing.assert_allclose(run.outputs, theirs.outputs, rtol=0, atol=1e-12)
    assert run.params == {"pid.kp": 8.0, "lag.kp": 8.0}
    with pytest.raises(ValueError, match=r"'pid' is a python-control block.*give 'kp'"):
        nsvctl.simulate(_pid_and_lag(), t, 1.0, 0.0, params={"pid.kp": 8.0})
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['kq'\].*'kp'"):
        nsvctl.simulate(_pid_and_lag(), t, 1.0, 0.0, params={"kq": 8.0})


def test_a_python_control_block_parameter_agrees_with_input_output_response():
    """python-control's flat key runs the same system under both simulators
    (python-control integrating with the same fixed-step RK4)."""
    lag = control.nlsys(
        lambda t, x, u, p: -p["a"] * x + u,
        None,
        inputs=["u"],
        outputs=["y"],
        states=["y"],
        name="lag",
        params={"a": 1.0},
    )
    t = np.linspace(0.0, 2.0, 201)
    ours = nsvctl.simulate(lag, t, 1.0, 0.0, method="rk4", params={"a": 3.0})
    theirs = control.input_output_response(
        lag,
        t,
        1.0,
        0.0,
        params={"a": 3.0},
        solve_ivp_method=nsvctl.FixedStepRK4,
        solve_ivp_kwargs={"first_step": 0.01},
    )
    np.testing.assert_allclose(ours.outputs, theirs.outputs, rtol=0, atol=1e-12)


def test_simulate_takes_input_output_responses_arguments_with_the_same_shapes():
    """params positionally, return_states, squeeze and transpose as in python-control: the
    same arrays with the same shapes (python-control integrating with nsvctl's RK4)."""
    lag = control.nlsys(
        lambda t, x, u, p: -p["a"] * x + u,
        None,
        inputs=["u"],
        outputs=["y"],
        states=["y"],
        name="lag",
        params={"a": 1.0},
    )
    t = np.linspace(0.0, 1.0, 11)
    fixed = {"solve_ivp_method": nsvctl.FixedStepRK4, "solve_ivp_kwargs": {"first_step": 0.1}}
    for options in (
        {"return_states": True, "squeeze": False},
        {"transpose": True},
        {"squeeze": True},
    ):
        ours = nsvctl.simulate(lag, t, 1.0, 0.0, {"a": 2.0}, method="rk4", **options)
        theirs = control.input_output_response(lag, t, 1.0, 0.0, {"a": 2.0}, **options, **fixed)
        for a, b in zip(ours, theirs):
            assert np.shape(a) == np.shape(b), options
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
