"""Batches of a loop of one's own: named per-case parameters and initial states, one
preparation per system object, the responses nsvctl.simulate gives case by case."""

import control
import numba
import numpy as np
import pytest

import nsvctl
from nsvctl.engine import codegen


@numba.njit
def F(x, out):
    out[0] = -np.sin(x[0])


@numba.njit
def G(x, out):
    out[0, 0] = 2.0 + np.cos(x[0])


def readme_loop():
    """The README's "Assembling a loop by hand" §3 loop, its grid, inputs and state."""
    gains = nsvctl.LoopGains.from_values(
        K=20, Lambda=1.0, Gamma=0.5, M=10, W=0.5, theta=0.5, B=3, L=0.5
    )
    limits = nsvctl.SaturationLimits(upper=1.5, lower=-1.0)
    blocks = [
        nsvctl.affine_plant(1, F, G),
        nsvctl.saturation(1, limits, inputs="v", outputs="u"),
        nsvctl.tsm_observer(1, F, G, gains.observer),
        nsvctl.auxiliary_system(1, G, gains.auxiliary, limits=limits),
        nsvctl.tsm_law(1, F, G, gains.law),
    ]
    with pytest.warns(UserWarning, match="Unused output"):
        loop = control.interconnect(
            blocks,
            inplist=["yd[0]", "dyd[0]", "d[0]"],
            outlist=["x[0]", "u[0]", "Dhat[0]"],
            inputs=["yd", "dyd", "d"],
            outputs=["x", "u", "Dhat"],
        )
    t = nsvctl.time_grid(4.0, 1e-3)
    U = np.vstack([0.5 * np.sin(t), 0.5 * np.cos(t), 0.3 + 0.2 * np.sin(2 * t)])
    return loop, t, U, nsvctl.initial_state(loop, {"x[0]": 1.0, "z[0]": 1.0})


def lag_loop(a=1.0, compiled=True):
    """ẏ = -a y + u, y(0) = 0: a unit step gives y = (1 - exp(-a t)) / a; as an nsvctl block
    whose matrices are parameters (``lag.A``), or python-control's own (``compiled=False``),
    whose matrices are fixed for a run (python-control gives a StateSpace no parameters)."""
    lag = control.ss(
        [[-a]], [[1.0]], [[1.0]], [[0.0]], inputs="u", outputs="y", states="y", name="lag"
    )
    block = nsvctl.linear_block(lag) if compiled else lag
    return lag, control.interconnect([block], inputs="u", outputs="y", name="lagloop")


def test_a_batch_of_the_readme_loop_equals_each_case_simulated_to_the_last_bit():
    loop, t, U, X0 = readme_loop()
    cases = [
        {"tsm_observer.K": [k], "tsm_law.B": [b]}
        for k, b in ((15.0, 3.0), (25.0, 2.0), (35.0, 4.0))
    ]
    states = np.array([X0, 0.5 * X0, -X0])
    per_case_inputs = np.array([U, 0.5 * U, U[::-1]])
    batches = [
        nsvctl.simulate_batch(loop, t, U, states, params=cases),
        nsvctl.simulate_batch(
            loop,
            t,
            U,
            states,
            params={"tsm_observer.K": [[15.0], [25.0], [35.0]], "tsm_law.B": [[3.0], [2.0], [4.0]]},
        ),
    ]
    for responses in batches:
        assert isinstance(responses, control.TimeResponseList) and len(responses) == 3
        for case, x0, r in zip(cases, states, responses):
            single = nsvctl.simulate(loop, t, U, x0, params=case)
            for attr in ("time", "outputs", "states", "inputs"):
                np.testing.assert_array_equal(getattr(r, attr), getattr(single, attr))
            assert r.title == single.title and list(r.params) == list(single.params)
            for key, value in single.params.items():
                np.testing.assert_array_equal(r.params[key], value)
    assert not np.array_equal(batches[0][0].outputs, batches[0][1].outputs)
    frame = batches[0][2].to_pandas()
    assert list(frame.columns[:4]) == ["time", "yd", "dyd", "d"] and len(frame) == t.size
    for u, r in zip(per_case_inputs, nsvctl.simulate_batch(loop, t, per_case_inputs, X0)):
        np.testing.assert_array_equal(r.outputs, nsvctl.simulate(loop, t, u, X0).outputs)
    named = [{"x[0]": 1.0, "z[0]": 1.0}, {"x[0]": -0.5, "tsm_observer.z[0]": -0.5}]
    for values, r in zip(named, nsvctl.simulate_batch(loop, t, U, named)):
        x0 = nsvctl.initial_state(loop, values)
        np.testing.assert_array_equal(r.states[:, 0], x0)
        np.testing.assert_array_equal(r.outputs, nsvctl.simulate(loop, t, U, x0).outputs)


@pytest.mark.slow
def test_a_closed_loop_batch_runs_on_threads_and_matches_single_runs():
    source = nsvctl.sinusoid_source([0.0], [[1.0]], [[2.0]], outputs="r", name="ref")
    lag = nsvctl.linear_block(
        control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]], inputs="r[0]", outputs="y", name="lag")
    )
    loop = control.interconnect([source, lag], outputs="y", name="closed")
    assert loop.connect_map.any()  # the source drives the lag
    t = nsvctl.time_grid(2.0, 1e-3)
    params = {"lag.A": [[[-a]] for a in (0.5, 1.0, 2.0, 4.0)]}
    responses = nsvctl.simulate_batch(loop, t, initial_state=[0.1], params=params, threads=2)
    for a, r in zip((0.5, 1.0, 2.0, 4.0), responses):
        single = nsvctl.simulate(loop, t, 0.0, [0.1], params={"lag.A": [[-a]]})
        np.testing.assert_array_equal(r.outputs, single.outputs)
        np.testing.assert_array_equal(r.states, single.states)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(params=[{"lag.a": 1.0}]), r"case 0: params: unknown key\(s\) \['lag.a'\]"),
        (dict(params=[{"lag.A": [1.0, 2.0]}]), r"params\['lag.A'\].*shape \(1, 1\)"),
        (dict(params={"lag.A": -1.0}), r"params\['lag.A'\].*one value per case"),
        (dict(params={"lag.A": [[[-1.0]], [[-2.0]]], "lag.B": [[[1.0]]]}), "every key"),
        (dict(params=[{"lag.A": [[np.nan]]}]), "finite"),
        (dict(initial_state=np.zeros((2, 3))), r"initial_state: 3 values, the system has 1 state"),
        (dict(initial_state=[{"lag.q": 1.0}]), r"initial_state: 'lag.q' matches 0 states"),
        (dict(initial_state=[{"y": 1.0}, [1.0, 2.0]]), "every item"),
        (dict(initial_state=np.zeros((2, 1)), params=[{}, {}, {}]), "disagree"),
        (dict(inputs=np.zeros((2, 1, 5))), r"inputs: shape \(1, 5\)"),
        (dict(inputs=[[1.0, np.inf]]), "inputs"),
        (dict(params=np.zeros((1, 2))), r"params: an array of parameter vectors.*\(1, 3\)"),
        (dict(method="midpoint"), "method"),
        (dict(metrics_only=True), "metrics_only"),
    ],
)
def test_a_wrong_key_or_shape_is_refused_in_one_line_before_running(kwargs, message):
    _, loop = lag_loop()
    with pytest.raises(ValueError, match=message) as info:
        nsvctl.simulate_batch(loop, nsvctl.time_grid(0.01, 1e-3), **{"inputs": 1.0, **kwargs})
    assert "\n" not in str(info.value)


def test_repeated_batches_and_runs_of_one_object_prepare_it_once():
    _, loop = lag_loop()
    t = nsvctl.time_grid(0.5, 1e-3)
    nsvctl.simulate_batch(loop, t, 1.0, params=[{"lag.A": [[-1.0]]}])
    prep, made = codegen.prepared(loop), codegen.Preparation.made
    for a in (1.0, 2.0, 3.0):
        nsvctl.simulate_batch(loop, t, 1.0, params=[{"lag.A": [[-a]]}, {"lag.A": [[-2 * a]]}])
        nsvctl.simulate(loop, t, 1.0, params={"lag.A": [[-a]]})
        nsvctl.simulate(loop, t, 1.0, engine="auto")
    assert codegen.Preparation.made == made
    converted = codegen.prepared(prep.system)  # its python-control lag compiled
    assert codegen.prepared(loop) is prep and converted.flattenings == 1
    assert len(converted.loops) == 1


def test_changed_params_between_calls_give_each_its_own_response():
    _, loop = lag_loop()
    t = nsvctl.time_grid(3.0, 1e-4)
    for a in (1.0, 3.0, 0.5, 1.0):
        (r,) = nsvctl.simulate_batch(loop, t, 1.0, params=[{"lag.A": [[-a]]}], method="rk4")
        np.testing.assert_allclose(r.outputs, (1 - np.exp(-a * t)) / a, atol=1e-9)


def test_an_object_changed_in_place_is_prepared_again_never_stale():
    lag, loop = lag_loop(1.0, compiled=False)
    t = nsvctl.time_grid(3.0, 1e-4)
    (before,) = nsvctl.simulate_batch(loop, t, 1.0, method="rk4")
    lag.A[0, 0] = -2.0  # python-control's matrices can be written
    (after,) = nsvctl.simulate_batch(loop, t, 1.0, method="rk4")
    np.testing.assert_allclose(before.outputs, 1 - np.exp(-t), atol=1e-9)
    np.testing.assert_allclose(after.outputs, (1 - np.exp(-2 * t)) / 2, atol=1e-9)
    np.testing.assert_array_equal(
        nsvctl.simulate(loop, t, 1.0, method="rk4").outputs, after.outputs
    )


def test_metrics_of_a_loop_without_their_signals_are_refused_naming_one():
    """A batch that asks for the metrics of a loop that lacks the signals they read gets one
    line naming the first missing signal, before any run."""
    lag = nsvctl.linear_block(
        control.ss(
            [[-1.0]], [[1.0]], [[1.0]], [[0.0]], inputs="u", outputs="y", states="y", name="lag"
        )
    )
    loop = control.interconnect(
        [lag], connections=[["lag.u", "-lag.y"]], outlist=["lag.y"], outputs=["y"], name="closedlag"
    )
    params = codegen.compile_system(loop).param_vector()[None]
    batch = nsvctl.CaseBatch(
        loop,
        np.ones((1, 1)),
        params,
        [nsvctl.SaturationLimits(upper=1.0, lower=-1.0)],
        0.01,
        1e-3,
        "euler",
    )
    with pytest.raises(
        ValueError,
        match=r"loop 'closedlag' has no signal 'alpha' that the "
        r"metrics read; pass metrics=False",
    ):
        nsvctl.simulate_batch(batch, metrics_only=True, t_skip=0.0)


def test_repeated_batches_of_one_loop_move_to_the_fused_tier_with_the_same_bits():
    """The ski-rental rule: batches too small to pay for the fused compile run on the linked
    tier until the linked tier's extra cost so far reaches the compile; the batch after
    runs fused, and both tiers give the same numbers to the last bit."""

    def lag(name):
        return nsvctl.linear_block(
            control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]], inputs="u", outputs="y", name=name)
        )

    t = nsvctl.time_grid(2.0, 1e-3)
    nsvctl.simulate(lag("lag"), t, 1.0, engine="linked")  # its linked parts: once per install
    name = f"lag_{np.random.default_rng().integers(2**62):x}"  # a new fused module
    loop = control.interconnect([lag(name)], inputs="u", outputs="y")
    prep = codegen.prepared(loop)
    assert codegen.choose_tier(loop, work=t.size) == "linked"
    assert codegen.choose_tier(loop, expected_work=10**9) == "fused"  # declared: exact
    assert prep.linked_work == 0  # a choice is not a run
    # each batch pays 0.4 of the fused compile on the linked tier
    cases = int(0.4 * prep.fused_estimate / codegen.LINKED_EXTRA_PER_POINT / t.size) + 1
    gains = np.linspace(0.5, 1.5, cases)
    fused, finals = [], []
    for _ in range(3):
        responses = nsvctl.simulate_batch(loop, t, 1.0, params={f"{name}.B": gains[:, None, None]})
        fused.append((codegen.OBSERVE, "fused") in prep.loops)
        finals.append(np.array([r.outputs[-1] for r in responses]))
    assert fused == [False, False, True]  # rent 0.4, 0.8, then 1.2 > the compile: fused
    assert prep.linked_work == 2 * cases * t.size
    np.testing.assert_array_equal(finals[2], finals[0])  # the tiers agree to the bit
    euler = gains * (1.0 - 0.999 ** (t.size - 1))  # y_{n+1} = 0.999 y_n + B dt
    np.testing.assert_allclose(finals[0], euler, rtol=1e-12)
