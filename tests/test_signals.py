"""nsvctl.signals: signals by name on any TimeResponseData."""

import numpy as np
import pytest
import control

import nsvctl


@pytest.fixture(scope="module")
def response():
    sys = control.nlsys(
        lambda t, x, u, p: np.array([x[1], -x[0] + u[0]]),
        lambda t, x, u, p: x[:1],
        inputs=["u"],
        states=["x0", "v"],
        outputs=["pos"],
    )
    t = np.linspace(0, 2, 21)
    return control.input_output_response(sys, t, np.sin(t), X0=[1.0, 0.0])


def test_outputs_inputs_and_states_by_name(response):
    pos, u, v = nsvctl.signals(response, "pos", "u", "v")
    np.testing.assert_array_equal(pos, response.outputs)
    np.testing.assert_array_equal(u, response.inputs)
    np.testing.assert_array_equal(v, response.states[1])
    assert nsvctl.signals(response, "v", "pos").shape == (2, response.time.size)
    assert nsvctl.list_signals(response) == ["pos", "u", "x0", "v"]


def test_missing_names_are_named(response):
    with pytest.raises(ValueError, match=r"no signal \['alpha', 'w'\].*'pos'"):
        nsvctl.signals(response, "pos", "alpha", "w")
    with pytest.raises(ValueError, match="at least one"):
        nsvctl.signals(response)


def test_select_builds_a_response_of_the_named_signals(response):
    sub = nsvctl.select(response, "v", "u", indices=[0, 5, 20])
    assert isinstance(sub, control.TimeResponseData)
    assert sub.output_labels == ["v", "u"]
    np.testing.assert_array_equal(sub.time, response.time[[0, 5, 20]])
    np.testing.assert_array_equal(sub.outputs[1], response.inputs[[0, 5, 20]])
    # python-control's overlay accepts two such responses
    both = control.combine_time_responses(
        [sub, nsvctl.select(response, "x0", "u", indices=[0, 5, 20])]
    )
    assert both.ntraces == 2


def test_multi_trace_response_is_refused(response):
    sub = nsvctl.select(response, "pos")
    both = control.combine_time_responses([sub, sub])
    with pytest.raises(ValueError, match="2 traces"):
        nsvctl.signals(both, "pos")
