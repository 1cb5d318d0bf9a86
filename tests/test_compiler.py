"""The loop compiler against python-control's own evaluation, parameters, caching, batches.

Both paths run the same interconnection with the same grid, initial state and method.
Where every sign() is smooth (boundary layer) or before the first switching event
(exact sign) each signal must agree to 1e-12 of its scale.  A switching event is a
grid step over which an argument of a discontinuous sign() -- σ of (10)-(11), ξ of
(16) and (21) -- reverses sign.
"""

import ast
import importlib.util
import os
import pathlib
import subprocess
import sys
import textwrap

import control
import numba
import numpy as np
import pytest

import nsvctl
from nsvctl import (
    LoopGains,
    ObserverGains,
    AuxiliaryGains,
    LawGains,
    CascadeGains,
    SaturationLimits,
    CascadeOptions,
    GAIN_SETS,
    initial_state,
    simulate,
    tsm_loop,
)
from nsvctl.engine import codegen, linking, registry
from nsvctl.engine.batch import CaseBatch, simulate_batch, batch_memory, case_vector
from nsvctl.vehicles.cascade import cascade_blocks
from nsvctl.studies.scenario_batch import scenario_batch
from nsvctl.analysis.lqr import simulate_lqr
from nsvctl.studies.scenario import Scenario, Sinusoids, cascade_metrics, scenario_blocks
from nsvctl.engine.simulate import SimulationDiverged, MAX_STATE
from nsvctl.studies.study import (
    cascade_initial_state,
    run_scenario,
    scenario_system,
    simulate_cascade,
)

RTOL = 1e-12
ROOT = pathlib.Path(__file__).resolve().parents[1]


def assert_agree(compiled, blocks, upto=None):
    """Same labels; every output and state within RTOL of its scale over points [0, upto)."""
    for attr in ("output_labels", "state_labels"):
        assert list(getattr(compiled, attr)) == list(getattr(blocks, attr))
    np.testing.assert_array_equal(compiled.time, blocks.time)
    for which, labels in (("outputs", compiled.output_labels), ("states", compiled.state_labels)):
        a, b = getattr(compiled, which)[:, :upto], getattr(blocks, which)[:, :upto]
        scale = np.max(np.abs(b), axis=1, keepdims=True) + 1e-300
        bad = np.abs(a - b) > RTOL * scale
        assert not bad.any(), f"{which} {[labels[i] for i in np.flatnonzero(bad.any(axis=1))]}"


def first_switch(signals):
    """First grid index at which any of the signals has reversed sign (None if never)."""
    S = np.sign(np.vstack(list(signals.values())))
    reversed_ = np.any(S[:, 1:] * S[:, :-1] < 0, axis=0)
    return int(np.argmax(reversed_)) + 1 if reversed_.any() else None


def cascade_switching_arguments(response):
    o = dict(zip(response.output_labels, response.outputs))
    args = {f"sigma_s[{i}]": o[f"z_s[{i}]"] - o[n] for i, n in enumerate(("alpha", "beta", "mu"))}
    args.update({f"sigma_f[{i}]": o[f"z_f[{i}]"] - o[n] for i, n in enumerate("pqr")})
    args.update({n: o[n] for n in [f"xi_{t}[{i}]" for t in "sf" for i in range(3)]})
    return args


def both(scenario, gains="tuned", options=None, sigma0=None):
    return tuple(
        simulate_cascade(scenario, gains, options, engine=e, sigma0=sigma0)
        for e in ("compiled", "blocks")
    )


# ------------------------------------------------------------------ the NSV cascade

CONFIGS = {
    "euler, defaults": (Scenario(T=0.2), "tuned", CascadeOptions()),
    "rk4": (Scenario(T=0.1, method="rk4"), "tuned", CascadeOptions()),
    "tau_d=0": (Scenario(T=0.2), "tuned", CascadeOptions(tau_d=0.0)),
    "delta=measured": (Scenario(T=0.2), "tuned", CascadeOptions(delta="measured")),
    "paper gains": (Scenario(T=0.2), "paper", CascadeOptions()),
    "per-channel gains, inertia, limits": (
        Scenario(T=0.2, eps_F=-0.2, eps_M=0.3, inertia_scale=1.2),
        CascadeGains(
            slow=LoopGains(
                ObserverGains(K=(20, 30, 25)), AuxiliaryGains(), LawGains(B=(2.0, 3.0, 2.5))
            ),
            fast=GAIN_SETS["tuned"].fast,
        ),
        CascadeOptions(rate_limit_deg=(15.0, 20.0, 25.0), moment_upper=(1.2e6, 1.4e6, 1.6e6)),
    ),
}


@pytest.mark.parametrize(
    "config",
    [
        c if c in ("euler, defaults", "rk4") else pytest.param(c, marks=pytest.mark.slow)
        for c in CONFIGS
    ],
)
def test_cascade_agrees_with_boundary_layer(config):
    """phi > 0 makes every sign() continuous: the whole run agrees."""
    assert_agree(*both(*CONFIGS[config]))


def test_cascade_agrees_before_first_switch_exact_sign():
    """Exact sign, observers started off the state: identical until a switch."""
    compiled, blocks = both(
        Scenario(T=0.02, dt=2e-4), options=CascadeOptions(phi=0.0), sigma0=[0.05] * 3 + [0.5] * 3
    )
    k = first_switch(cascade_switching_arguments(blocks))
    assert k is not None and k >= 10, k
    assert_agree(compiled, blocks, upto=k)


@pytest.mark.parametrize("baseline", [pytest.param("lqr", marks=pytest.mark.slow), "lqr_aw"])
def test_lqr_baselines_agree(baseline):
    scenario = Scenario(T=0.3)
    assert_agree(*(simulate_lqr(scenario, baseline, engine=e) for e in ("compiled", "blocks")))


@pytest.mark.slow
def test_cascade_metrics_agree_over_exact_sign_run():
    """The compiled tier and python-control's path give the same metrics: a check of the
    wiring (both feed the same accumulator, :func:`nsvctl.studies.metrics.accumulate`), not
    of the metrics' definitions (tests/test_independent.py, ``test_metric_*``)."""
    scenario, options = Scenario(T=1.5), CascadeOptions(phi=0.0)
    compiled, blocks = both(scenario, options=options)
    mc = cascade_metrics(compiled, scenario, options, t_skip=0.5)
    mb = cascade_metrics(blocks, scenario, options, t_skip=0.5)
    assert list(mc) == list(mb)
    for key in mb:
        np.testing.assert_allclose(mc[key], mb[key], rtol=0.01, atol=1e-12, err_msg=key)


def test_divergence_stops_with_time_state_and_offending_states():
    scenario = Scenario(T=3.0, disturbance_scale=1000.0)  # (40)-(41) a thousand times over
    with pytest.raises(SimulationDiverged) as info:
        simulate_cascade(scenario)
    err = info.value
    assert 0.0 < err.t <= scenario.T and np.all(np.abs(err.state) <= MAX_STATE)
    assert err.labels == list(scenario_system(scenario).state_labels)
    assert err.offending and set(err.offending) <= set(err.labels)
    assert str(err.t)[:4] in str(err) or f"{err.t:.6g}" in str(err)
    # the batch reports the same case the same way, without raising
    result = simulate_batch(
        scenario_batch([scenario, scenario.replace(disturbance_scale=1.0)]),
        metrics_only=True,
        t_skip=0.5,
    )
    np.testing.assert_array_equal(result.completed, [False, True])
    np.testing.assert_array_equal(result.metrics["finite"], [False, True])
    assert result.diverged_at[0] == err.t and np.isnan(result.diverged_at[1])
    np.testing.assert_array_equal(result.final_state[0], err.state)
    assert np.isnan(result.metrics["alpha_rms_deg"][0])
    assert np.isfinite(result.metrics["alpha_rms_deg"][1])


@pytest.mark.parametrize("engine", ["compiled", "blocks"])
def test_state_bound_stops_both_paths_at_the_same_step(engine):
    grow = nsvctl.compiled_system(
        _grow, None, inputs=[], outputs=["x"], states=["x"], name="grow", feedthrough=False
    )
    t = np.arange(2001) * 1e-2
    with pytest.raises(SimulationDiverged) as info:
        simulate(grow, t, 0.0, 1.0, method="euler", engine=engine, max_state=1e3)
    err = info.value
    assert list(err.offending) == ["x"] and err.offending["x"] > 1e3 >= err.state[0]
    assert err.t == pytest.approx(np.log(1e3) / np.log1p(1e-2) * 1e-2, abs=1.1e-2)


@numba.njit
def _grow(t, x, u, p, dx):
    dx[0] = x[0]


# ------------------------------------------------------------------ the generic loop of §3


@numba.njit(cache=True)
def toy_F(x):
    return np.array([x[1] - 0.3 * x[0] ** 3, -np.sin(x[0]) - 0.5 * x[1]])


@numba.njit(cache=True)
def toy_G(x, out):
    out[0, 0], out[0, 1] = 1.0 + 0.2 * np.cos(x[1]), 0.1
    out[1, 0], out[1, 1] = 0.0, 1.5


@numba.njit(cache=True)
def toy_true_F(x):
    return 1.2 * toy_F(x) + np.array([0.1 * x[1], 0.0])


TOY = dict(gains=LoopGains(), limits=SaturationLimits((3.0, 2.0), (-2.0, -3.0)))


def toy_inputs(t):
    yd = np.vstack([0.5 * np.sin(t), 0.2 * np.cos(2 * t)])
    dyd = np.vstack([0.5 * np.cos(t), -0.4 * np.sin(2 * t)])
    d = np.vstack([0.2 * np.sin(3 * t), 0.1 + 0.0 * t])
    return np.vstack([yd, dyd, d])


def toy_both(T, dt, method, sigma0=0.0, engines=("compiled", "blocks"), **options):
    loop = tsm_loop(2, toy_F, toy_G, TOY["gains"], TOY["limits"], plant_F=toy_true_F, **options)
    x0 = initial_state(
        loop, {"x[0]": 0.4, "x[1]": -0.3, "z[0]": 0.4 + sigma0, "z[1]": -0.3 + sigma0}
    )
    t = np.arange(int(round(T / dt)) + 1) * dt
    return tuple(simulate(loop, t, toy_inputs(t), x0, method=method, engine=e) for e in engines)


def test_generic_loop_agrees_before_first_switch_exact_sign():
    compiled, blocks = toy_both(0.5, 1e-3, "euler", sigma0=0.3, phi=0.0)
    o = dict(zip(blocks.output_labels, blocks.outputs))
    args = {f"sigma[{i}]": o[f"z[{i}]"] - o[f"x[{i}]"] for i in range(2)}
    args.update({f"xi[{i}]": o[f"xi[{i}]"] for i in range(2)})
    k = first_switch(args)
    assert k is not None and k >= 10, k
    assert_agree(compiled, blocks, upto=k)


@pytest.mark.parametrize(
    "method, options",
    [("rk4", dict(phi=0.05, tau_d=0.02)), ("euler", dict(phi=0.05, tau_d=0.0, delta="measured"))],
)
def test_generic_loop_agrees_with_boundary_layer(method, options):
    assert_agree(*toy_both(1.0, 1e-3, method, **options))


@pytest.mark.slow
@pytest.mark.parametrize("method", ["euler", "rk4"])
def test_super_twisting_loop_agrees_on_every_tier(method):
    """The super-twisting law (a block with a state, w) on python-control's evaluation and
    on both compiled tiers; its switching is smooth (boundary layer), its w moves."""
    linked, fused, blocks = toy_both(
        1.0,
        1e-3,
        method,
        engines=("linked", "fused", "blocks"),
        phi=0.05,
        tau_d=0.02,
        law="super_twisting",
    )
    assert [s for s in blocks.state_labels if "w[" in s] == [
        "super_twisting_law_w[0]",
        "super_twisting_law_w[1]",
    ]
    assert (
        np.max(np.abs(blocks.states[[list(blocks.state_labels).index("super_twisting_law_w[0]")]]))
        > 1e-3
    )
    for which in ("outputs", "states"):
        np.testing.assert_array_equal(getattr(linked, which), getattr(fused, which))
    assert_agree(linked, blocks)


@pytest.mark.slow
def test_super_twisting_cascade_agrees_on_every_tier():
    scenario, options = Scenario(T=0.2), CascadeOptions(law="super_twisting")
    linked, fused, blocks = (
        simulate_cascade(scenario, "tuned", options, engine=e)
        for e in ("linked", "fused", "blocks")
    )
    assert "super_twisting_law_f_w_f[0]" in blocks.state_labels
    for which in ("outputs", "states"):
        np.testing.assert_array_equal(getattr(linked, which), getattr(fused, which))
    assert_agree(linked, blocks)


def test_python_model_functions_run_on_the_python_control_path():
    F = lambda x: np.array([-x[0]])  # noqa: E731  (plain Python)
    G = lambda x: np.array([[2.0]])  # noqa: E731
    loop = tsm_loop(1, F, G, LoopGains(), SaturationLimits(5.0, -5.0))
    t = np.arange(101) * 1e-3
    with pytest.warns(nsvctl.SlowPathWarning, match="python-control's evaluation"):
        resp = simulate(loop, t, 0.0, 0.0)  # auto: blocks
    assert resp.title == f"Input/output response for {loop.name}"
    with pytest.raises(
        ValueError, match=r"cannot be compiled: block 'plant' cannot compile: F .* numba"
    ):
        simulate(loop, t, 0.0, 0.0, engine="compiled")


def test_algebraic_loop_is_refused_with_the_blocks_on_it():
    a, b = (
        nsvctl.gain(2.0, inputs="ea", outputs="ya", name="a"),
        nsvctl.gain(0.5, inputs="eb", outputs="yb", name="b"),
    )
    loop = control.interconnect(
        [a, b], connections=[["a.ea", "b.yb"], ["b.eb", "a.ya"]], outlist=["a.ya"], outputs=1
    )
    with pytest.raises(ValueError, match=r"algebraic loop.*\['a', 'b'\]"):
        simulate(loop, np.arange(3) * 1e-3, engine="compiled")


# ------------------------------------------------------------------ a loop the user assembles


def load_example(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "examples" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # importable by name, as numba's cache needs
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_user_assembled_loop_agrees_and_respects_actuator_limits():
    """Cascade + 2nd-order actuator + sensor noise + a state-dependent disturbance block."""
    example = load_example("custom_loop")
    scenario = Scenario(T=0.25)
    loop = example.custom_loop(scenario)
    x0 = cascade_initial_state(loop, scenario.initial_state)
    compiled, blocks = (
        simulate(loop, scenario.timepts, 0.0, x0, method="euler", engine=e)
        for e in ("compiled", "blocks")
    )
    assert_agree(compiled, blocks)
    o = dict(zip(compiled.output_labels, compiled.outputs))
    limits = CascadeOptions().moment_limits
    upper, lower = limits.arrays(3)
    for i, m in enumerate(("l_ctrl", "m_ctrl", "n_ctrl")):
        assert np.all(o[m] <= upper[i]) and np.all(o[m] >= lower[i])
    noise = np.degrees(o["alpha_m"] - o["alpha"])
    assert 0.003 < np.std(noise) < 0.03 and len(np.unique(noise)) > 100  # 0.01 deg, seeded
    assert np.any(o["D_f[1]"] != 0.0)


def test_actuator_position_and_rate_never_exceed_their_limits():
    act = nsvctl.second_order_actuator(
        1, 40.0, 0.5, (-0.3, 0.2), 1.5, inputs="u", outputs={"y": "y", "rate": "r"}
    )
    src = nsvctl.sinusoid_source([0.0], [[1.0]], [[6.0]], outputs="u", name="cmd")
    lag = nsvctl.first_order_actuator(
        1, 0.05, (-0.1, 0.1), 0.5, inputs="u", outputs="y1", name="lag"
    )
    loop = control.interconnect([src, act, lag], inplist=[], outlist=["y[0]", "r[0]", "y1[0]"])
    t = np.arange(3001) * 1e-3
    for engine in ("compiled", "blocks"):
        y, r, y1 = simulate(loop, t, method="euler", engine=engine).outputs
        assert y.max() <= 0.2 and y.min() >= -0.3 and np.abs(r).max() <= 1.5
        assert y.max() > 0.199 and np.abs(r).max() > 1.49  # the limits are reached
        assert np.abs(y1).max() <= 0.1 + 1e-12 and np.abs(np.diff(y1)).max() <= 0.5e-3 + 1e-15


def test_noise_source_is_seeded_and_the_same_on_both_paths():
    noise = nsvctl.noise_source(2, (0.5, 2.0), 1e-3, 7, name="noise")
    t = np.arange(20001) * 1e-3
    a = simulate(noise, t, engine="compiled").outputs
    np.testing.assert_array_equal(a[:, :500], simulate(noise, t[:500], engine="blocks").outputs)
    np.testing.assert_allclose(np.std(a, axis=1), (0.5, 2.0), rtol=0.03)
    assert abs(np.mean(a[0])) < 0.02 and abs(np.corrcoef(a[0, 1:], a[0, :-1])[0, 1]) < 0.03
    other = simulate(noise, t, engine="compiled", params={"noise.seed": 8.0}).outputs
    assert not np.allclose(a, other)


# ------------------------------------------------------------------ parameters at run time


@pytest.mark.slow
def test_params_change_a_gain_identically_on_both_paths_without_recompiling():
    scenario = Scenario(T=0.2)
    loop = scenario_system(scenario)
    x0 = cascade_initial_state(loop, scenario.initial_state)
    run = lambda engine, params=None: simulate(
        loop,
        scenario.timepts,
        0.0,
        x0,  # noqa: E731
        method="euler",
        engine=engine,
        params=params,
    )
    default = run("compiled")
    compiled_loop = codegen.compile_system(loop)
    signatures = len(compiled_loop.module.integrate.signatures)
    changed = {"tsm_law_f.B": [30.0, 30.0, 30.0], "tsm_observer_s.K": [50.0, 40.0, 30.0]}
    compiled = run("compiled", changed)
    assert len(compiled_loop.module.integrate.signatures) == signatures  # nothing compiled
    assert_agree(compiled, run("blocks", changed))
    assert not np.allclose(compiled.outputs, default.outputs)
    np.testing.assert_array_equal(compiled.params["tsm_law_f.B"], [30.0, 30.0, 30.0])
    assert compiled.params["tsm_law_s.B"].tolist() == [2.0, 2.0, 2.0]  # defaults recorded
    # the same change through the factory gives the same run
    gains = GAIN_SETS["tuned"]
    by_factory = CascadeGains(
        slow=LoopGains(
            ObserverGains(K=(50.0, 40.0, 30.0), Lambda=0.5), gains.slow.auxiliary, gains.slow.law
        ),
        fast=LoopGains(gains.fast.observer, gains.fast.auxiliary, LawGains(B=30.0, L=0.5)),
    )
    np.testing.assert_array_equal(simulate_cascade(scenario, by_factory).outputs, compiled.outputs)


@pytest.mark.parametrize("engine", ["compiled", "blocks"])
@pytest.mark.parametrize(
    "params, message",
    [
        ({"tsm_law_f.Q": 1.0}, r"unknown key\(s\) \['tsm_law_f.Q'\]"),
        ({"Kx": 1.0}, r"unknown key\(s\) \[.Kx.\]"),
        ({"tsm_law_f.B": [1.0, 2.0]}, r"shape \(3,\)"),
        ({"tsm_law_f.B": [np.nan] * 3}, "finite"),
    ],
)
def test_bad_params_are_refused_before_running(engine, params, message):
    scenario = Scenario(T=0.01)
    loop = scenario_system(scenario)
    with pytest.raises(ValueError, match=message):
        simulate(
            loop,
            scenario.timepts,
            0.0,
            cascade_initial_state(loop, scenario.initial_state),
            engine=engine,
            params=params,
        )


def test_input_output_response_honours_params_of_compiled_blocks():
    lag = nsvctl.first_order_filter(1, 0.5, name="lag")
    t = np.linspace(0, 1, 101)
    fast = control.input_output_response(lag, t, 1.0, 0.0, params={"lag.tau": 0.1})
    slow = control.input_output_response(lag, t, 1.0, 0.0)
    assert fast.outputs[-1] == pytest.approx(1 - np.exp(-10), rel=1e-4)
    assert slow.outputs[-1] == pytest.approx(1 - np.exp(-2), rel=1e-4)


# ------------------------------------------------------------------ recording


def test_recording_options_keep_what_was_asked():
    """Every 7th point of every chosen signal, across the runner's chunks of
    ``integrate.CHUNK`` points (not multiples of 7)."""
    scenario = Scenario(T=5.0)
    assert scenario.timepts.size > 2 * nsvctl.engine.integrate.CHUNK
    full = simulate_cascade(scenario)
    sparse = simulate_cascade(scenario, record_every=7, signals=["alpha", "v_M[1]", "D_f[2]"])
    np.testing.assert_array_equal(sparse.time, full.time[::7])
    assert list(sparse.output_labels) == ["alpha", "v_M[1]", "D_f[2]"]
    for name, row in zip(sparse.output_labels, sparse.outputs):
        np.testing.assert_array_equal(row, full.outputs[list(full.output_labels).index(name), ::7])
    with pytest.raises(ValueError, match=r"GiB .*signals × \d+ steps × 8 bytes\), above the limit"):
        simulate_cascade(Scenario(T=100.0, dt=1e-5))
    with pytest.raises(ValueError, match="signals: unknown"):
        simulate_cascade(scenario, signals=["alpha", "nope"])


# ------------------------------------------------------------------ batches


def varied_cases():
    """Three cases that differ in everything a batch may vary."""
    base = Scenario(T=1.0)
    slow = Sinusoids(
        (0.1, 0.2, 0.3),
        ((0.5,), (1.0,), (2.0,)),
        ((0.3,), (0.7,), (1.1,)),
        ((0.1,), (0.5,), (1.0,)),
    )
    fast = Sinusoids(
        (1e4, 2e4, 3e4),
        ((1e5,), (2e5,), (3e5,)),
        ((1.0,), (2.5,), (4.0,)),
        ((0.3,), (0.0,), (2.0,)),
    )
    cases = [
        base,
        base.replace(
            eps_F=-0.2,
            eps_M=0.25,
            inertia_scale=0.9,
            slow_disturbance=slow,
            initial_state_deg=(1, -1, 2, 0, 1, 0),
        ),
        base.replace(disturbance_scale=1.5, fast_disturbance=fast),
    ]
    gains = ["tuned", "paper", CONFIGS["per-channel gains, inertia, limits"][1]]
    options = [
        CascadeOptions(),
        CascadeOptions(moment_upper=1.0e6, phi=0.0),
        CascadeOptions(rate_limit_deg=(15.0, 20.0, 25.0), tau_c=0.05),
    ]
    return cases, gains, options


def _vectors_built_block_by_block(batch, scenarios, gains, options):
    """Each case's parameter vector read from its own blocks, built as a single run builds
    them (the cascade's and the scenario's factories)."""
    loop = codegen.prepared(batch.system)
    return np.array(
        [
            case_vector(
                loop,
                cascade_blocks(g, o, s.vehicle) + scenario_blocks(s, o.actuation == "surfaces"),
            )
            for s, g, o in zip(scenarios, gains, options)
        ]
    )


@pytest.mark.parametrize("vehicle_model", ["nsv", "winged-cone", "winged-cone surfaces"])
def test_batch_parameter_vectors_equal_those_of_each_case_built_block_by_block(vehicle_model):
    """A batch assembles its vectors from parts built once and the parameters a vehicle
    declares: the same bits as each case's own blocks give, on random cases."""
    rng = np.random.default_rng(20261224)
    wing = vehicle_model.startswith("winged-cone")
    actuation = "surfaces" if vehicle_model.endswith("surfaces") else "moments"
    base = Scenario(T=1.0, **({"vehicle_model": "winged-cone"} if wing else {}))
    scenarios, gains, options = [], [], []
    for k in range(6):
        u = rng.uniform(size=8)
        changes = dict(
            eps_F=-0.3 + 0.6 * u[0],
            eps_M=-0.3 + 0.6 * u[1],
            inertia_scale=0.8 + 0.4 * u[2],
            disturbance_scale=0.5 + u[3],
            initial_state_deg=(rng.uniform(1, 5), *rng.uniform(-3, 3, size=5)),
        )
        if wing:
            changes.update(eps_S=-0.2 + 0.4 * u[4], cg_aft=0.3 * u[5])
        scenarios.append(base.replace(**changes))
        gains.append(["tuned", "paper"][k % 2])
        options.append(
            CascadeOptions(
                phi=0.005 + 0.02 * u[6], moment_upper=(1.0 + u[7]) * 1.4e6, actuation=actuation
            )
        )
    batch = scenario_batch(scenarios, gains, options)
    np.testing.assert_array_equal(
        batch.params, _vectors_built_block_by_block(batch, scenarios, gains, options)
    )
    again = scenario_batch(scenarios[::-1], gains[::-1], options[::-1])
    assert again.system is batch.system  # one system object per structure
    np.testing.assert_array_equal(again.params, batch.params[::-1])


def test_batch_equals_single_runs_and_streaming_metrics_equal_post_hoc_ones():
    cases, gains, options = varied_cases()
    batch = scenario_batch(cases, gains, options)
    result = simulate_batch(batch, t_skip=0.5, threads=2)
    assert result.completed.all()
    for i, (scenario, g, o) in enumerate(zip(cases, gains, options)):
        single = run_scenario(scenario, g, o, t_skip=0.5)
        for name, row in zip(single.response.output_labels, single.response.outputs):
            np.testing.assert_allclose(
                result.signals[name][i],
                row,
                rtol=RTOL,
                atol=RTOL * np.max(np.abs(row)),
                err_msg=name,
            )
        assert list(result.metrics) == list(single.metrics)
        for key, value in single.metrics.items():
            np.testing.assert_allclose(result.metrics[key][i], value, rtol=1e-12, err_msg=key)


@pytest.mark.slow
def test_batch_recording_options_and_threads():
    cases, gains, options = varied_cases()
    batch = scenario_batch(cases, gains, options)
    full = simulate_batch(batch, t_skip=0.5, threads=1)
    sparse = simulate_batch(
        batch, t_skip=0.5, threads=2, record_every=7, signals=["alpha", "v_M[1]", "D_f[2]"]
    )
    bare = simulate_batch(batch, t_skip=0.5, metrics_only=True)
    np.testing.assert_array_equal(sparse.time, full.time[::7])
    for name in sparse.signals:
        assert sparse.signals[name].shape == (len(cases), full.time[::7].size)
        np.testing.assert_array_equal(sparse.signals[name], full.signals[name][:, ::7])
    for other in (sparse, bare):
        for key in full.metrics:
            np.testing.assert_array_equal(other.metrics[key], full.metrics[key])
    assert bare.signals == {} and bare.bytes_per_case < 1024
    assert full.bytes_per_case == batch_memory(full.time.size, len(full.signals))


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(record_every=0), "record_every"),
        (dict(threads=0), "threads"),
        (dict(signals=["alpha", "nope"]), "unknown"),
        (dict(t_skip=2.0), "t_skip"),
        (dict(max_bytes=1000), "max_bytes"),
    ],
)
def test_batch_rejects_bad_arguments(change, message):
    batch = scenario_batch([Scenario(T=1.0)])
    with pytest.raises(ValueError, match=message):
        simulate_batch(batch, **{"t_skip": 0.5, **change})


@pytest.mark.parametrize(
    "scenarios, kwargs, message",
    [
        ([Scenario(T=1.0), Scenario(T=2.0)], {}, "T must be the same"),
        (
            [Scenario(), Scenario()],
            dict(options=[CascadeOptions(), CascadeOptions(tau_d=0.0)]),
            "differs in structure",
        ),
        ([Scenario(), Scenario()], dict(gains=["tuned"]), "sequence of 2"),
        (
            [
                Scenario(),
                Scenario(command=Sinusoids((0, 0, 0), ((1,), (1,), (1,)), ((1,), (1,), (1,)))),
            ],
            {},
            "differs in structure",
        ),
        ([], {}, "non-empty"),
    ],
)
def test_case_batch_rejects_inconsistent_cases(scenarios, kwargs, message):
    with pytest.raises(ValueError, match=message):
        scenario_batch(scenarios, **kwargs)


def test_case_batch_from_scenarios_is_a_deprecated_alias_of_scenario_batch():
    cases = [Scenario(T=1.0, eps_F=e) for e in (-0.1, 0.1)]
    with pytest.warns(
        DeprecationWarning,
        match="scenario_batch.*removed in 0.5.0|removed in 0.5.0.*scenario_batch",
    ):
        old = CaseBatch.from_scenarios(cases)
    new = scenario_batch(cases)
    assert np.array_equal(old.params, new.params)
    assert np.array_equal(old.initial_state, new.initial_state)


# ------------------------------------------------------------------ compilation is cached

PROBE = """
import numpy as np, numba, nsvctl
from nsvctl.engine import codegen
from nsvctl.studies.scenario import Scenario
from nsvctl.studies.study import scenario_system

@numba.njit
def F(x):
    return -x

@numba.njit
def G(x):
    return np.eye(1)

loops = [scenario_system(Scenario(T=0.01)),
         nsvctl.tsm_loop(1, F, G, nsvctl.LoopGains(), nsvctl.SaturationLimits(1.0, -1.0))]
for loop in loops:
    for tier in codegen.TIERS:
        codegen.compile_system(loop, tier=tier).ensure_compiled()
"""


@pytest.mark.slow
def test_second_process_compiles_nothing_user_loops_included(tmp_path):
    """The stock cascade and a user's loop (njit F, G defined in the script), on both tiers,
    come from the disk cache in a new process: it writes no machine code."""
    env = {**os.environ, "PYTHONWARNINGS": "ignore", "NSVCTL_CACHE_DIR": str(tmp_path)}
    subprocess.run([sys.executable, "-c", PROBE], check=True, env=env)
    before = {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*")}
    subprocess.run([sys.executable, "-c", PROBE], check=True, env=env)
    after = {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*")}
    assert after == before and any(p.suffix == ".nbc" for p in before)


@pytest.mark.slow
def test_a_changed_user_function_gets_its_own_compiled_loop():
    @numba.njit
    def F1(x):
        return -x

    @numba.njit
    def F2(x):
        return -2.0 * x

    G = numba.njit(lambda x: np.eye(1))
    keys = {
        codegen.compile_system(tsm_loop(1, F, G, LoopGains(), SaturationLimits(1.0, -1.0))).key
        for F in (F1, F2)
    }
    assert len(keys) == 2


# ------------------------------------------------------------------ unstable explicit steps


@pytest.mark.parametrize(
    "method, dt, ok",
    [("euler", 0.05, False), ("euler", 0.035, True), ("rk4", 0.05, True), ("rk4", 0.06, False)],
)
def test_a_step_unstable_for_the_filters_is_refused_before_running(method, dt, ok):
    """The D̂ and command filters (τ = 0.02 s) bound the step: 2τ for Euler, 2.785τ for RK4."""
    scenario = Scenario(T=10 * dt, dt=dt, method=method)
    if ok:
        simulate_batch(scenario_batch([scenario]), metrics_only=True, t_skip=0.0)
        return
    for run in (
        lambda: simulate_cascade(scenario),
        lambda: run_scenario(scenario),
        lambda: scenario_batch([scenario]),
    ):
        with pytest.raises(
            ValueError,
            match=rf"dt={dt:g} s: {method} is unstable for block "
            r"'(dhat|command)_filter",
        ):
            run()


def test_the_servo_step_limit_is_where_the_linear_step_stops_being_stable():
    from nsvctl.blocks.library import servo_max_step

    wn, zeta = 40.0, 0.5
    assert servo_max_step("euler", [wn], [zeta]) == pytest.approx(2 * zeta / wn, rel=1e-9)
    act = nsvctl.second_order_actuator(
        1,
        wn,
        zeta,
        (-10.0, 10.0),
        1e6,
        inputs="u",
        outputs={"y": "y", "rate": "r"},
        name="actuator",
    )
    limit = servo_max_step("rk4", [wn], [zeta])
    t = lambda dt: np.arange(int(2.0 / dt) + 1) * dt  # noqa: E731
    with pytest.raises(ValueError, match="unstable for block 'actuator'"):
        simulate(act, t(limit * 1.01), 0.0, [1.0, 0.0], method="rk4")
    y = simulate(act, t(limit * 0.99), 0.0, [1.0, 0.0], method="rk4").outputs[0]
    assert abs(y[-1]) < abs(y[0])  # decays: stable


def test_tsm_and_lqr_runs_share_the_common_outputs_python_control_overlays():
    from nsvctl.studies.scenario import COMMON_OUTPUTS

    scenario = Scenario(T=0.2)
    runs = [
        simulate_cascade(scenario, signals=COMMON_OUTPUTS),
        simulate_lqr(scenario, "lqr_aw", signals=COMMON_OUTPUTS),
    ]
    both_runs = control.combine_time_responses(runs, trace_labels=["tsm", "lqr_aw"])
    assert list(both_runs.output_labels) == list(COMMON_OUTPUTS) and both_runs.ntraces == 2
    np.testing.assert_array_equal(both_runs.outputs[0, 0], runs[0].outputs[0])  # alpha, tsm


@numba.njit
def _four_arguments(t, x, u, dx):
    dx[0] = u[0]


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (
            dict(updfcn=_four_arguments),
            r"updfcn=_four_arguments: takes 4 arguments, must take "
            r"\(t, x, u, p, out\)",
        ),
        (dict(updfcn=lambda t, x, u, p, dx: None), "must be a numba.njit function"),
        (dict(updfcn=_grow, work=3), r"takes 5 arguments, must take \(t, x, u, p, work, out\)"),
        (dict(updfcn=_grow, params={"a.b": 1.0}), r"params key 'a.b': must be a Python identifier"),
        (dict(updfcn=_grow, name=""), "needs a name; must be a non-empty string"),
    ],
)
def test_compiled_system_refuses_bad_functions_and_names(kwargs, message):
    args = dict(
        updfcn=None,
        outfcn=None,
        inputs=["u"],
        outputs=["x"],
        states=["x"],
        name="blk",
        feedthrough=False,
    )
    with pytest.raises(ValueError, match=message):
        nsvctl.compiled_system(**{**args, **kwargs})


# ------------------------------------------------------------------ tiers of the compiler


@pytest.mark.slow
def test_linked_gathers_of_runs_and_of_sums_give_the_fused_bits():
    """The linked tier gathers the inputs a block takes from consecutive outputs as one
    run of copies and every other input as the sum of its terms: a loop with both (a run
    of two, a difference with an external input, a negated signal, a sum as a system
    output, and the first external input right after the last link, which no run may
    join) gives the fused tier's bits, and agrees with python-control's evaluation."""
    plant = control.ss(
        [[-1.0, 0.5], [0.0, -2.0]], [[1.0, 0.0, 0.3], [0.0, 1.0, -0.2]], np.eye(2), 0.0,
        inputs=["u[0]", "u[1]", "u[2]"], outputs=["y[0]", "y[1]"], name="plant",
    )  # fmt: skip
    ctrl = control.ss(
        [[-3.0]], [[1.0, -0.5, 0.25]], [[2.0], [-1.0]], [[0.5, 0.2, 0.0], [0.1, 1.5, 1.0]],
        inputs=["e[0]", "e[1]", "w[0]"], outputs=["v[0]", "v[1]"], name="ctrl",
    )  # fmt: skip
    loop = control.interconnect(
        [plant, ctrl],  # the links: y[0], y[1], then v[0], v[1] (the last)
        connections=[
            ["ctrl.e[0]", "-plant.y[0]"],  # with the external r: a difference
            ["ctrl.e[1]", "-plant.y[1]"],  # a negated signal
            ["plant.u[0]", "ctrl.v[0]"],  # a run of two copies ...
            ["plant.u[1]", "ctrl.v[1]"],  # ... then u[2], the first external input
        ],
        inplist=["plant.u[2]", "ctrl.e[0]", "ctrl.w[0]"],
        outlist=["plant.y[0]", "plant.y[1]", ["ctrl.v[0]", "-plant.y[0]"]],
        inputs=["d", "r", "w"],
        outputs=["y0", "y1", "gap"],
    )
    t = nsvctl.time_grid(2.0, 1e-3)
    U = np.vstack([np.cos(5 * t), np.sin(3 * t), 0.5 * np.cos(t)])
    for method in ("euler", "rk4"):
        linked, fused, blocks = (
            simulate(loop, t, U, [0.2, -0.1, 0.0], method=method, engine=e)
            for e in ("linked", "fused", "blocks")
        )
        np.testing.assert_array_equal(linked.outputs, fused.outputs)
        np.testing.assert_array_equal(linked.states, fused.states)
        assert_agree(linked, blocks)
        gap = linked.outputs[2]
        assert np.max(np.abs(gap)) > 0.1  # the sum output is not trivially zero


def test_linked_and_fused_tiers_agree_to_the_last_bit():
    """One interconnection, one set of block functions: both tiers give the same bits,
    and python-control's evaluation agrees (boundary layer: the whole run)."""
    scenario = Scenario(T=0.3)
    linked, fused, blocks = (
        simulate_cascade(scenario, engine=e) for e in ("linked", "fused", "blocks")
    )
    for which in ("outputs", "states"):
        np.testing.assert_array_equal(getattr(linked, which), getattr(fused, which))
    assert_agree(linked, blocks)

    @numba.njit
    def F(x, out):
        out[0] = -np.sin(x[0])

    @numba.njit
    def G(x, out):
        out[0, 0] = 2.0 + np.cos(x[0])

    loop = tsm_loop(1, F, G, LoopGains(), SaturationLimits(1.5, -1.0), phi=0.0)
    t = nsvctl.time_grid(3.0, 1e-3)
    U = np.vstack([0.5 * np.sin(t), 0.5 * np.cos(t), 0.3 + 0.2 * np.sin(2 * t)])
    x0 = initial_state(loop, {"x[0]": 1.0, "z[0]": 1.0})
    runs = [simulate(loop, t, U, x0, engine=e) for e in ("linked", "fused")]
    np.testing.assert_array_equal(runs[0].outputs, runs[1].outputs)
    assert np.max(np.abs(runs[0].outputs[0] - U[0])[t >= 2]) < 0.05  # it tracks


def test_a_new_structure_of_compiled_blocks_compiles_nothing():
    """The linked tier compiles blocks, not loops: a loop wired differently from blocks
    that a loop already used needs no compilation."""

    F, G = _linear_model(-1.0, 1.0)

    limits = SaturationLimits(1.0, -1.0)
    first = codegen.compile_system(tsm_loop(1, F, G, LoopGains(), limits, name="first"))
    first.ensure_compiled()
    again = tsm_loop(1, F, G, LoopGains(), limits, name="again")  # same blocks
    rewired = control.interconnect(  # other wiring
        [
            nsvctl.affine_plant(1, F, G),
            nsvctl.saturation(1, limits, inputs="v", outputs="u"),
            nsvctl.tsm_observer(1, F, G, LoopGains().observer),
            nsvctl.auxiliary_system(1, G, LoopGains().auxiliary, limits=limits),
            nsvctl.tsm_law(1, F, G, LoopGains().law),
        ],
        inplist=["yd[0]", "dyd[0]", "d[0]"],
        outlist=["x[0]", "u[0]"],
        check_unused=False,
    )
    for system in (again, rewired):
        compiled = codegen.compile_system(system)
        assert compiled.tier == "linked" and compiled.compile_seconds == 0.0
    assert codegen.compile_system(rewired).key != first.key


def test_both_delta_readings_are_one_structure():
    """The reading of Δ is a parameter: nsvctl paper compiles one loop for both."""
    loops = [
        scenario_system(Scenario(T=0.01), "tuned", CascadeOptions(delta=d))
        for d in ("saturation", "measured")
    ]
    keys = {codegen.compile_system(loop).key for loop in loops}
    assert len(keys) == 1
    runs = [
        simulate_cascade(Scenario(T=0.5), "tuned", CascadeOptions(delta=d))
        for d in ("saturation", "measured")
    ]
    assert not np.array_equal(runs[0].outputs, runs[1].outputs)  # the readings differ


def test_a_block_that_cannot_compile_is_warned_once_naming_it():
    pid = control.nlsys(
        lambda t, x, u, p: u,
        lambda t, x, u, p: -2.0 * u - x,
        inputs=["e"],
        outputs=["u"],
        states=["i"],
        name="pid",
    )
    lag = nsvctl.first_order_actuator(
        1, 0.05, (-1.0, 1.0), 10.0, inputs="u", outputs="y", name="lag"
    )
    loop = control.interconnect(
        [pid, lag],
        connections=[["pid.e", "-lag.y"], ["lag.u[0]", "pid.u"]],
        inplist=["pid.e"],
        outlist=["lag.y"],
        inputs=["r"],
        outputs=["y"],
    )
    t = nsvctl.time_grid(0.05, 1e-3)
    with pytest.warns(nsvctl.SlowPathWarning, match="block 'pid'.*compiled_system") as record:
        simulate(loop, t, 1.0, 0.0)
    assert len(record) == 1
    with pytest.raises(ValueError, match="engine='compiled'.*'pid'"):
        simulate(loop, t, 1.0, 0.0, engine="compiled")


def _linear_model(a, g):
    """F(x) = a x, G(x) = g as numba functions made for the caller: a model that no loop of
    another test used (the constants are part of the functions' fingerprint)."""

    @numba.njit
    def F(x, out):
        out[0] = a * x[0]

    @numba.njit
    def G(x, out):
        out[0, 0] = g

    return F, G


@pytest.mark.slow
def test_a_compile_is_announced_with_an_estimate_and_can_be_silenced(tmp_path, monkeypatch, caplog):
    """A compile estimated at over a second (here two model stages: the plant's true model
    and the controller's) is announced once, with its estimate; NSVCTL_NOTICES=0 silences it."""
    monkeypatch.setenv("NSVCTL_CACHE_DIR", str(tmp_path))

    F, G = _linear_model(-3.0, 1.0)
    true_F, _ = _linear_model(-3.3, 1.0)

    loop = tsm_loop(
        1, F, G, LoopGains(), SaturationLimits(1.0, -1.0), plant_F=true_F, name="announced"
    )
    with caplog.at_level("INFO", logger="nsvctl.notices"):
        codegen.compile_system(loop)
    lines = [r.getMessage() for r in caplog.records if r.name == "nsvctl.notices"]
    assert len(lines) == 1 and "'announced'" in lines[0] and "about" in lines[0], lines
    caplog.clear()
    monkeypatch.setenv("NSVCTL_NOTICES", "0")
    F2, _ = _linear_model(-4.0, 1.0)  # two new stages again, as large as the first two
    true_F2, _ = _linear_model(-4.4, 1.0)

    with caplog.at_level("INFO", logger="nsvctl.notices"):
        codegen.compile_system(
            tsm_loop(1, F2, G, LoopGains(), SaturationLimits(1.0, -1.0), plant_F=true_F2)
        )
    assert not [r for r in caplog.records if r.name == "nsvctl.notices"]


def test_a_loop_on_a_new_model_compiles_only_its_model_stages():
    """nsvctl's block functions bind nothing (their tables are compiled once per install):
    a §3 loop on a model no loop used before has two model stages, F and G (shared by the
    plant, the observer and the law) and G (the auxiliary system), and nothing else; the
    loop copies the values of every stage but the observer's, which runs first (the same
    functions of the same state), and so compiles only that one."""

    F, G = _linear_model(-2.5, 1.5)

    flat = codegen.flatten(tsm_loop(1, F, G, LoopGains(), SaturationLimits(1.0, -1.0)))
    assert all(linking.own_table(leaf) is not None for leaf in flat.leaves)
    pending = linking.pending(flat.leaves, codegen.fingerprint, codegen.cached_on_disk)
    own = [(name, kind) for name, kind, key, _ in pending if registry.table_function(key) is None]
    assert own == [("plant", "model"), ("auxiliary_system", "model")], own
    plan = codegen.model_plan(flat, codegen.evaluation_order(flat))
    pending = linking.pending(flat.leaves, codegen.fingerprint, codegen.cached_on_disk, plan)
    own = [(name, kind) for name, kind, key, _ in pending if registry.table_function(key) is None]
    assert own == [("tsm_observer", "model")], own


def test_a_linked_loop_does_not_compile_a_model_stage_it_copies(tmp_path, monkeypatch):
    """The linked tier compiles no model stage whose values the loop copies from an
    earlier stage (it never calls it), and its run equals the fused tier's to the bit."""
    monkeypatch.setenv("NSVCTL_CACHE_DIR", str(tmp_path))

    F, G = _linear_model(-3.5, 1.25)

    loop = tsm_loop(1, F, G, LoopGains(), SaturationLimits(1.0, -1.0))
    flat = codegen.flatten(codegen.with_compiled_leaves(loop))
    keys = {
        leaf.name: key
        for leaf in flat.leaves
        for kind, key, _, _ in linking.parts(leaf, codegen.fingerprint)
        if kind == "model"
    }
    t = nsvctl.time_grid(0.2, 1e-3)
    U = np.vstack([np.sin(t), np.cos(t), 0.1 * np.ones_like(t)])
    x0 = nsvctl.initial_state(loop, {"x[0]": 0.2, "z[0]": 0.2})
    linked = nsvctl.simulate(loop, t, U, x0, method="euler", engine="linked")
    assert keys["plant"] == keys["tsm_observer"] != keys["auxiliary_system"]
    assert codegen.cached_on_disk(f"nsvctl_model_{keys['tsm_observer']}")
    assert not codegen.cached_on_disk(f"nsvctl_model_{keys['auxiliary_system']}")
    fused = nsvctl.simulate(loop, t, U, x0, method="euler", engine="fused")
    assert np.array_equal(linked.outputs, fused.outputs)
    assert np.array_equal(linked.states, fused.states)


@pytest.mark.slow
def test_every_function_table_is_registered_in_a_fresh_process():
    """The second process of linking.compile_tables starts from nothing: importing the
    engine alone registers every table (nsvctl's package imports the modules that make
    them), and a key finds its table, and a function's key its function, even before the
    table's module is imported."""
    here = sorted(table.key for table in registry.tables())
    assert len(here) == 4
    units = [unit.key for table in registry.tables() for unit in table.units]
    code = (
        "import sys\nfrom nsvctl.engine import registry\n"
        "print(sorted(t.key for t in registry.tables()))\n"
        "print(all(registry.table(k) is not None for k in sys.argv[1:5]))\n"
        "print([registry.table_function(k).name for k in sys.argv[5:]])"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, *here, *units], capture_output=True, text=True, check=True
    ).stdout.split("\n")
    names = [unit.name for table in registry.tables() for unit in table.units]
    assert out[:3] == [str(here), "True", str(names)]
    assert registry.table("nsvctl.engine.nothing_here.dispatch") is None
    last = registry.tables()[0]
    for key in (
        "nsvctl.engine.nothing_here.dispatch[0]",
        f"{last.key}[{len(last.units)}]",
        f"{last.key}[x]",
        last.key,
    ):
        assert registry.table_function(key) is None, key


@pytest.mark.parametrize(
    "unit",
    [unit for table in registry.tables() for unit in table.units],
    ids=lambda unit: f"{unit.key}-{unit.name}",
)
def test_each_table_function_calls_its_own_function(unit):
    """The generated module of a table's function k calls function k of the table (the
    only function it binds), with the work array if the function takes one: a mismatch
    would run the wrong block."""
    tree = ast.parse(unit.source("k"))
    bound = next(node for node in tree.body if isinstance(node, ast.Assign))
    assert [target.id for target in bound.targets[0].elts] == ["_f"]
    (call,) = [
        node
        for node in ast.walk(tree)
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "_f"
    ]
    table = registry.table(unit.key.partition("[")[0])
    k = int(unit.key.partition("[")[2][:-1])
    assert table.functions[k] is unit.function and table.unit(unit.function) is unit
    work = ["W"] if unit.function.py_func.__code__.co_argcount == 6 else []
    assert [a.id for a in call.args] == ["t", "X", "U", "P", *work, "O"]


@pytest.mark.parametrize("module", ["bad\rimport os", "a b", "", "x..y", 3])
def test_a_function_table_refuses_a_module_name_that_is_not_one(module):
    """The table's module name keys it and is written into its generated modules: a
    name with a line break would run as code when the cached module is imported."""
    from nsvctl.blocks import library
    from nsvctl.engine import registry

    with pytest.raises(ValueError, match="must be a module name"):
        registry.FunctionTable(module, (library.gain_output,), (1.0,))


@pytest.mark.parametrize("seconds", [1.0, (1.0, 2.0), (0.0,), (-1.0,), ("fast",), (float("nan"),)])
def test_a_function_table_needs_one_positive_estimate_per_function(seconds):
    """The estimates split the compile between two processes and give the notice's time:
    one per function, each positive."""
    from nsvctl.blocks import library
    from nsvctl.engine import registry

    with pytest.raises(ValueError, match="seconds="):
        registry.FunctionTable("test_estimates", (library.gain_output,), seconds)


def test_a_new_function_table_is_one_tuple_of_functions(tmp_path):
    """A table is its tuple of functions and nothing else: function k's C function,
    generated from it, runs function k (a gain: y = k u; a sum: y = u1 - u2); only the
    functions called compile, and a second process finds them in numba's cache and
    compiles nothing."""
    code = textwrap.dedent("""
        import ctypes, numpy as np
        from nsvctl.blocks import library
        from nsvctl.engine import registry
        table = registry.FunctionTable(
            "test_tables", (library.sum_output, library.gain_output, library.integrator_update),
            (1.0, 1.0, 1.0))
        assert registry.table("test_tables.dispatch") is table
        ready = [unit.is_compiled() for unit in table.units]
        def call(f, u, p, nout):
            unit = table.unit(f)
            c = ctypes.CFUNCTYPE(ctypes.c_int32, ctypes.c_double,
                                 *[ctypes.POINTER(ctypes.c_double)] * 5,
                                 ctypes.POINTER(ctypes.c_int64))(unit.address())
            x, w, out = np.zeros(1), np.zeros(1), np.full(nout, np.nan)
            u, p = np.asarray(u, float), np.asarray(p, float)
            dims = np.array([0, u.size, p.size, 0, nout], dtype=np.int64)
            ptr = lambda a: a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
            status = c(0.0, ptr(x), ptr(u), ptr(p), ptr(w), ptr(out),
                       dims.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)))
            return status, out.tolist(), unit._compiled.cache_hits
        print(ready, call(library.gain_output, [2.0], [3.0], 1),
              call(library.sum_output, [5.0, 1.5], [1.0, -1.0], 1),
              [unit.is_compiled() for unit in table.units])
    """)
    env = {
        **os.environ,
        "NSVCTL_CACHE_DIR": str(tmp_path / "nsvctl"),
        "NUMBA_CACHE_DIR": str(tmp_path / "numba"),
    }
    runs = [
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
        for _ in range(2)
    ]
    assert all(run.returncode == 0 for run in runs), [run.stderr for run in runs]
    first, second = (run.stdout.strip() for run in runs)
    assert first == ("[False, False, False] (0, [6.0], 0) (0, [3.5], 0) [True, True, False]"), first
    assert second == ("[True, True, False] (0, [6.0], 1) (0, [3.5], 1) [True, True, False]"), second


def test_a_model_stage_must_read_what_the_block_has_at_hand():
    stage = nsvctl.engine.system.ModelStage(None, lambda a, work: None, 2, "inputs", 6)
    with pytest.raises(ValueError, match="model stage reads 2 inputs"):
        nsvctl.CompiledSystem(
            None,
            nsvctl.blocks.functions.law_output,
            inputs=["a", "b"],
            outputs=["y"],
            feedthrough=["b"],
            work=6,
            model=stage,
        )


def _model_calls(loop):
    """Per leaf with a model: 'runs' or the leaves whose values it copies."""
    flat = codegen.flatten(codegen.with_compiled_leaves(loop))
    plan = codegen.model_plan(flat, codegen.evaluation_order(flat))
    owner = {
        int(flat.work[b]) + part[1]: flat.leaves[b].name
        for b, leaf in enumerate(flat.leaves)
        if leaf.model
        for part in leaf.model.parts
    }
    return {
        leaf.name: sorted({owner[s] for s, _, _ in plan[b]}) if b in plan else "runs"
        for b, leaf in enumerate(flat.leaves)
        if leaf.model
    }


@numba.njit
def _F3(x, out):
    for i in range(3):
        out[i] = -np.sin(x[i]) + 0.1 * x[(i + 1) % 3]


@numba.njit
def _G3(x, out):
    for i in range(3):
        for j in range(3):
            out[i, j] = (2.0 + np.cos(x[i])) if i == j else 0.1 * x[j]


@numba.njit
def _F3_true(x, out):
    for i in range(3):
        out[i] = -1.2 * np.sin(x[i])


@pytest.mark.slow
def test_each_model_value_is_computed_once_per_evaluation():
    """A model function of the same signals runs once per evaluation; the other blocks
    that read it copy it: on the §3 loop the observer's (the first to run) serves the
    auxiliary system, the law and the plant (its state is the signal the controller
    reads), but not a plant whose F differs; on the §5 cascade the slow and fast loops'
    auxiliary systems and laws copy their observers', and the true-disturbance monitor
    both observers' (its model of the six states is theirs)."""
    gains, limits = LoopGains(), SaturationLimits(1.5, -1.0)
    same = tsm_loop(3, _F3, _G3, gains, limits)
    shared = {
        "tsm_observer": "runs",
        "auxiliary_system": ["tsm_observer"],
        "tsm_law": ["tsm_observer"],
    }
    assert _model_calls(same) == {"plant": ["tsm_observer"], **shared}
    other = tsm_loop(3, _F3, _G3, gains, limits, plant_F=_F3_true)
    assert _model_calls(other) == {"plant": "runs", **shared}
    cascade = _model_calls(scenario_system(Scenario(T=0.1)))
    for loop in ("s", "f"):
        assert cascade[f"tsm_observer_{loop}"] == "runs"
        assert (
            cascade[f"auxiliary_system_{loop}"]
            == cascade[f"tsm_law_{loop}"]
            == [f"tsm_observer_{loop}"]
        )
    assert cascade["disturbance"] == ["tsm_observer_f", "tsm_observer_s"]
    t = nsvctl.time_grid(0.5, 1e-3)
    U = np.vstack(
        [
            np.tile(0.3 * np.sin(t), (3, 1)),
            np.tile(0.3 * np.cos(t), (3, 1)),
            np.tile(0.2 + 0.1 * np.sin(2 * t), (3, 1)),
        ]
    )
    x0 = initial_state(other, {f"x[{i}]": 0.5 for i in range(3)})
    linked, fused, blocks = (
        simulate(other, t, U, x0, engine=e) for e in ("linked", "fused", "blocks")
    )
    np.testing.assert_array_equal(linked.outputs, fused.outputs)
    np.testing.assert_allclose(fused.outputs, blocks.outputs, rtol=1e-9, atol=1e-9)


@pytest.mark.slow
def test_block_functions_leave_the_model_values_unchanged():
    """The sharing above relies on it: no block function writes the front of its work
    array, where its model stage put F(x) and G(x)."""
    rng = np.random.default_rng(3)
    loop = codegen.with_compiled_leaves(
        tsm_loop(3, _F3, _G3, LoopGains(), SaturationLimits(1.5, -1.0))
    )
    checked = 0
    for leaf in codegen.flatten(loop).leaves:
        if leaf.model is None:
            continue
        x, u = rng.normal(size=leaf.nstates), rng.normal(size=leaf.ninputs)
        work = rng.normal(size=leaf.work)
        front = work[: leaf.model.writes].copy()
        p = leaf.param_vector()
        if leaf.compiled_output is not None:
            leaf.compiled_output(0.0, x, u, p, work, np.empty(leaf.noutputs))
        if leaf.compiled_update is not None:
            leaf.compiled_update(0.0, x, u, p, work, np.empty(leaf.nstates))
        np.testing.assert_array_equal(work[: leaf.model.writes], front, err_msg=leaf.name)
        checked += 1
    assert checked == 4


@pytest.mark.slow
def test_a_loop_numba_cannot_cache_is_announced_as_not_cached(tmp_path, monkeypatch, caplog):
    """Functions defined where numba cannot import them again (here: code run by exec, as
    some tools do) compile without the disk cache; the compile notice says so."""
    monkeypatch.setenv("NSVCTL_CACHE_DIR", str(tmp_path))
    namespace = {"__name__": "not_importable", "numba": numba}
    exec(
        "@numba.njit\ndef F(x, out):\n    out[0] = -3.5 * x[0]\n\n"
        "@numba.njit\ndef G(x, out):\n    out[0, 0] = 1.25\n",
        namespace,
    )
    loop = tsm_loop(
        1, namespace["F"], namespace["G"], LoopGains(), SaturationLimits(1.0, -1.0), name="uncached"
    )
    t = nsvctl.time_grid(0.01, 1e-3)
    with caplog.at_level("INFO", logger="nsvctl.notices"):
        run = simulate(
            loop, t, np.zeros((3, t.size)), initial_state(loop, {"x[0]": 0.1}), engine="fused"
        )
    lines = [r.getMessage() for r in caplog.records if r.name == "nsvctl.notices"]
    assert any("'uncached'" in line and "not cached" in line for line in lines), lines
    assert np.all(np.isfinite(run.outputs))
