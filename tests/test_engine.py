"""The compiled engine (nsvctl.engine) against the block path, its batches and its cache.

Both paths run with the same grid, inputs, initial state and method.  Where every
sign() is smooth (boundary layer) or before the first switching event (exact sign)
the responses must agree to 1e-9 of each signal's scale; over whole exact-sign
runs the metrics of cascade_metrics within 1 %.  A switching event is a grid step
over which an argument of a discontinuous sign() -- σ of (10)-(11), ξ of (16) and
(21) -- reverses sign.
"""

import os
import subprocess
import sys

import numba
import numpy as np
import pytest

from nsvctl import (LoopGains, ObserverGains, AuxiliaryGains, LawGains, CascadeGains,
                    SaturationLimits, CascadeOptions, GAIN_SETS, initial_state, simulate, tsm_loop)
from nsvctl.engine import (simulate_nsv_cascade, simulate_tsm_loop, CaseBatch, simulate_batch,
                           batch_memory)
from nsvctl.loops import nsv_cascade
from nsvctl.scenario import Scenario, Sinusoids, cascade_metrics, scenario_inputs
from nsvctl.simulate import SimulationDiverged
from nsvctl.compiled import drop_stale_cache
from nsvctl.study import ENGINES, cascade_initial_state, run_scenario, simulate_cascade

RTOL = 1e-9


def run_both(scenario, gains="tuned", options=None, sigma0=(0.0, 0.0)):
    """Fast and block responses of one scenario; observers start at z = x + sigma0 (slow, fast)."""
    options = CascadeOptions() if options is None else options
    loop = nsv_cascade(gains, options, scenario.vehicle)
    x0 = cascade_initial_state(loop, scenario.initial_state)
    for i, label in enumerate(loop.state_labels):
        x0[i] += sigma0[0] * ("_z_s[" in label) + sigma0[1] * ("_z_f[" in label)
    args = (scenario.timepts, scenario_inputs(scenario), x0)
    fast = simulate_nsv_cascade(*args, gains=gains, options=options, vehicle=scenario.vehicle,
                                method=scenario.method)
    return fast, simulate(loop, *args, method=scenario.method)


def assert_agree(fast, blocks, upto=None):
    """Same labels; every output and state within RTOL of its scale over points [0, upto)."""
    for attr in ("output_labels", "state_labels", "input_labels"):
        assert list(getattr(fast, attr)) == list(getattr(blocks, attr))
    np.testing.assert_array_equal(fast.time, blocks.time)
    for which, labels in (("outputs", fast.output_labels), ("states", fast.state_labels)):
        a, b = getattr(fast, which)[:, :upto], getattr(blocks, which)[:, :upto]
        scale = np.max(np.abs(b), axis=1, keepdims=True) + 1e-300
        bad = np.abs(a - b) > RTOL * scale
        assert not bad.any(), f"{which} {[labels[i] for i in np.flatnonzero(bad.any(axis=1))]}"


def first_switch(signals, names):
    """First grid index at which any of the named signals has reversed sign (None if never)."""
    S = np.sign(np.vstack([signals[n] for n in names]))
    reversed_ = np.any(S[:, 1:] * S[:, :-1] < 0, axis=0)
    return int(np.argmax(reversed_)) + 1 if reversed_.any() else None


def cascade_switching_arguments(response):
    o = dict(zip(response.output_labels, response.outputs))
    args = {f"sigma_s[{i}]": o[f"z_s[{i}]"] - o[n] for i, n in enumerate(("alpha", "beta", "mu"))}
    args.update({f"sigma_f[{i}]": o[f"z_f[{i}]"] - o[n] for i, n in enumerate("pqr")})
    args.update({n: o[n] for n in [f"xi_{t}[{i}]" for t in "sf" for i in range(3)]})
    return args


# ------------------------------------------------------------------ the NSV cascade

def test_cascade_agrees_before_first_switch_exact_sign():
    """Paper scenario, exact sign, observers started off the state: identical until a switch."""
    scenario = Scenario(T=0.02, dt=2e-4)
    fast, blocks = run_both(scenario, options=CascadeOptions(phi=0.0), sigma0=(0.05, 0.5))
    args = cascade_switching_arguments(blocks)
    k = first_switch(args, list(args))
    assert k is not None and k >= 10, k
    assert_agree(fast, blocks, upto=k)


CONFIGS = {
    "euler, defaults": (Scenario(T=0.5), "tuned", CascadeOptions()),
    "rk4": (Scenario(T=0.25, method="rk4"), "tuned", CascadeOptions()),
    "tau_d=0": (Scenario(T=0.5), "tuned", CascadeOptions(tau_d=0.0)),
    "delta=measured": (Scenario(T=0.5), "tuned", CascadeOptions(delta="measured")),
    "paper gains": (Scenario(T=0.5), "paper", CascadeOptions()),
    "per-channel gains, inertia, limits": (
        Scenario(T=0.5, eps_F=-0.2, eps_M=0.3, inertia_scale=1.2),
        CascadeGains(slow=LoopGains(ObserverGains(k=(20, 30, 25)), AuxiliaryGains(),
                                    LawGains(b=(2.0, 3.0, 2.5))),
                     fast=GAIN_SETS["tuned"].fast),
        CascadeOptions(rate_limit_deg=(15.0, 20.0, 25.0), moment_upper=(1.2e6, 1.4e6, 1.6e6))),
}


@pytest.mark.parametrize("config", CONFIGS)
def test_cascade_agrees_with_boundary_layer(config):
    """phi > 0 makes every sign() continuous: the whole run agrees."""
    scenario, gains, options = CONFIGS[config]
    assert_agree(*run_both(scenario, gains, options))


@pytest.mark.parametrize("method, gains, options", [
    ("euler", "tuned", CascadeOptions(phi=0.0)),
    ("rk4", "paper", CascadeOptions(phi=0.0, tau_d=0.0, delta="measured")),
])
def test_cascade_metrics_agree_over_exact_sign_run(method, gains, options):
    scenario = Scenario(T=2.5 if method == "euler" else 1.2, method=method)
    fast, blocks = run_both(scenario, gains, options)
    mf = cascade_metrics(fast, scenario, options, t_skip=0.5)
    mb = cascade_metrics(blocks, scenario, options, t_skip=0.5)
    assert list(mf) == list(mb)
    for key in mb:
        np.testing.assert_allclose(mf[key], mb[key], rtol=0.01, atol=1e-12, err_msg=key)


def test_cascade_divergence_raises_with_time_and_last_finite_state():
    scenario = Scenario(T=3.0, disturbance_scale=1000.0)     # (40)-(41) a thousand times over
    with pytest.raises(SimulationDiverged) as info:
        simulate_cascade(scenario)
    err = info.value
    assert 0.0 < err.t <= scenario.T and np.all(np.isfinite(err.state))
    assert err.labels == list(nsv_cascade(vehicle=scenario.vehicle).state_labels)
    # the batch reports the same case the same way, without raising
    result = simulate_batch(CaseBatch.from_scenarios([scenario, scenario.replace(
        disturbance_scale=1.0)]), metrics_only=True, t_skip=0.5)
    np.testing.assert_array_equal(result.completed, [False, True])
    np.testing.assert_array_equal(result.metrics["finite"], [False, True])
    assert result.diverged_at[0] == err.t and np.isnan(result.diverged_at[1])
    np.testing.assert_array_equal(result.final_state[0], err.state)
    assert np.isnan(result.metrics["alpha_rms_deg"][0])
    assert np.isfinite(result.metrics["alpha_rms_deg"][1])


def test_study_defaults_to_the_fast_engine():
    assert ENGINES == ("fast", "blocks")
    result = run_scenario(Scenario(T=0.6), t_skip=0.5)
    assert result.engine == "fast" and "fast engine" in result.response.title
    assert result.metrics["finite"]


# ------------------------------------------------------------------ the generic loop of §3

@numba.njit(cache=True)
def toy_F(x):
    return np.array([x[1] - 0.3 * x[0] ** 3, -np.sin(x[0]) - 0.5 * x[1]])


@numba.njit(cache=True)
def toy_G(x):
    return np.array([[1.0 + 0.2 * np.cos(x[1]), 0.1], [0.0, 1.5]])


@numba.njit(cache=True)
def toy_true_F(x):
    return 1.2 * toy_F(x) + np.array([0.1 * x[1], 0.0])


@numba.njit(cache=True)
def cubic(x):
    return x ** 3


TOY = dict(n=2, gains=LoopGains(), limits=SaturationLimits((3.0, 2.0), (-2.0, -3.0)))


def toy_inputs(t):
    yd = np.vstack([0.5 * np.sin(t), 0.2 * np.cos(2 * t)])
    dyd = np.vstack([0.5 * np.cos(t), -0.4 * np.sin(2 * t)])
    d = np.vstack([0.2 * np.sin(3 * t), 0.1 + 0.0 * t])
    return np.vstack([yd, dyd, d])


def toy_both(T, dt, method, sigma0=0.0, **options):
    loop = tsm_loop(toy_F, toy_G, TOY["n"], TOY["gains"], TOY["limits"], plant_F=toy_true_F,
                    **options)
    x0 = initial_state(loop, {"x[0]": 0.4, "x[1]": -0.3, "z[0]": 0.4 + sigma0,
                              "z[1]": -0.3 + sigma0})
    t = np.arange(int(round(T / dt)) + 1) * dt
    fast = simulate_tsm_loop(toy_F, toy_G, TOY["n"], TOY["gains"], TOY["limits"], t, toy_inputs(t),
                             x0, plant_F=toy_true_F, method=method, **options)
    return fast, simulate(loop, t, toy_inputs(t), x0, method=method)


def test_generic_loop_agrees_before_first_switch_exact_sign():
    fast, blocks = toy_both(0.5, 1e-3, "euler", sigma0=0.3, phi=0.0)
    o = dict(zip(blocks.output_labels, blocks.outputs))
    args = {f"sigma[{i}]": o[f"z[{i}]"] - o[f"x[{i}]"] for i in range(2)}
    args.update({f"xi[{i}]": o[f"xi[{i}]"] for i in range(2)})
    k = first_switch(args, list(args))
    assert k is not None and k >= 10, k
    assert_agree(fast, blocks, upto=k)


@pytest.mark.parametrize("method, options", [
    ("rk4", dict(phi=0.05, tau_d=0.02)),
    ("euler", dict(phi=0.05, tau_d=0.0, delta="measured")),
])
def test_generic_loop_agrees_with_boundary_layer(method, options):
    assert_agree(*toy_both(3.0, 1e-3, method, **options))


def test_generic_loop_tracking_agrees_over_exact_sign_run():
    fast, blocks = toy_both(5.0, 1e-3, "rk4", phi=0.0, tau_d=0.02)
    late = fast.time >= 1.0

    def rms_error(r):
        o = dict(zip(r.output_labels, r.outputs))
        return [np.sqrt(np.mean((o[f"x[{i}]"] - r.inputs[i])[late] ** 2)) for i in range(2)]

    np.testing.assert_allclose(rms_error(fast), rms_error(blocks), rtol=0.01)


def test_generic_loop_divergence_matches_block_path():
    """A cubic plant the saturated input cannot hold.  The fast path stops with the time of
    the first non-finite state; up to there it ran the block path's trajectory, and the
    block path fails there too (its solve in (21) refuses the overflowed model)."""
    args = (cubic, toy_G, 2, TOY["gains"], TOY["limits"])
    loop = tsm_loop(*args, plant_F=cubic)
    t, x0 = np.arange(301) * 1e-2, initial_state(loop, {"x[0]": 2.0, "z[0]": 2.0})
    with pytest.raises(SimulationDiverged) as info:
        simulate_tsm_loop(*args, t, 0.0, x0, plant_F=cubic, method="euler")
    err = info.value
    k = int(np.flatnonzero(t == err.t)[0])
    assert 0 < k < t.size - 1 and np.all(np.isfinite(err.state))
    assert err.labels == list(loop.state_labels)
    before = t[:k - 1]
    assert_agree(simulate_tsm_loop(*args, before, 0.0, x0, plant_F=cubic, method="euler"),
                 simulate(loop, before, 0.0, x0, method="euler"))
    with pytest.raises((SimulationDiverged, np.linalg.LinAlgError)):
        simulate(loop, t[:k + 1], 0.0, x0, method="euler")


def test_generic_loop_rejects_uncompiled_or_misshapen_functions():
    t = np.arange(11) * 1e-3
    with pytest.raises(ValueError, match="numba-compiled"):
        simulate_tsm_loop(lambda x: -x, toy_G, 2, TOY["gains"], TOY["limits"], t)
    with pytest.raises(ValueError, match=r"G\(x\) returned"):
        simulate_tsm_loop(toy_F, toy_F, 2, TOY["gains"], TOY["limits"], t)
    with pytest.raises(ValueError, match="method"):
        simulate_tsm_loop(toy_F, toy_G, 2, TOY["gains"], TOY["limits"], t, method="rk45")


# ------------------------------------------------------------------ batches

def varied_cases():
    """Three cases that differ in everything a batch may vary."""
    base = Scenario(T=1.0)
    slow = Sinusoids((0.1, 0.2, 0.3), ((0.5,), (1.0,), (2.0,)), ((0.3,), (0.7,), (1.1,)),
                     ((0.1,), (0.5,), (1.0,)))
    fast = Sinusoids((1e4, 2e4, 3e4), ((1e5,), (2e5,), (3e5,)), ((1.0,), (2.5,), (4.0,)),
                     ((0.3,), (0.0,), (2.0,)))
    cases = [base,
             base.replace(eps_F=-0.2, eps_M=0.25, inertia_scale=0.9, slow_disturbance=slow,
                          initial_state_deg=(1, -1, 2, 0, 1, 0)),
             base.replace(disturbance_scale=1.5, fast_disturbance=fast)]
    gains = ["tuned", "paper", CONFIGS["per-channel gains, inertia, limits"][1]]
    options = [CascadeOptions(), CascadeOptions(moment_upper=1.0e6),
               CascadeOptions(rate_limit_deg=(15.0, 20.0, 25.0))]
    return cases, gains, options


def test_batch_equals_single_runs():
    """Batch cases make their inputs in the compiled loop; single runs get scenario_inputs."""
    cases, gains, options = varied_cases()
    batch = CaseBatch.from_scenarios(cases, gains, options)
    result = simulate_batch(batch, t_skip=0.5, threads=2)
    assert result.completed.all()
    for i, (scenario, g, o) in enumerate(zip(cases, gains, options)):
        loop = nsv_cascade(g, o, scenario.vehicle)
        single = simulate_nsv_cascade(scenario.timepts, scenario_inputs(scenario),
                                      cascade_initial_state(loop, scenario.initial_state),
                                      gains=g, options=o, vehicle=scenario.vehicle,
                                      method=scenario.method)
        for labels, data in ((single.output_labels, single.outputs),
                             (single.input_labels, single.inputs)):
            for name, row in zip(labels, data):
                np.testing.assert_allclose(result.signals[name][i], row, rtol=RTOL,
                                           atol=RTOL * np.max(np.abs(row)), err_msg=name)
        metrics = cascade_metrics(single, scenario, o, t_skip=0.5)
        assert list(result.metrics) == list(metrics)
        for key, value in metrics.items():
            np.testing.assert_allclose(result.metrics[key][i], value, rtol=1e-9, err_msg=key)


def test_batch_recording_options_and_threads():
    cases, gains, options = varied_cases()
    batch = CaseBatch.from_scenarios(cases, gains, options)
    full = simulate_batch(batch, t_skip=0.5, threads=1)
    sparse = simulate_batch(batch, t_skip=0.5, threads=2, record_every=7,
                            signals=["alpha", "v_M[1]", "D_f[2]"])
    bare = simulate_batch(batch, t_skip=0.5, metrics_only=True)
    np.testing.assert_array_equal(sparse.time, full.time[::7])
    for name in sparse.signals:
        assert sparse.signals[name].shape == (len(cases), full.time[::7].size)
        np.testing.assert_array_equal(sparse.signals[name], full.signals[name][:, ::7])
    for other in (sparse, bare):
        for key in full.metrics:
            np.testing.assert_array_equal(other.metrics[key], full.metrics[key])
    assert bare.signals == {} and bare.bytes_per_case < 1024
    assert sparse.bytes_per_case >= 8 * 3 * sparse.time.size
    assert full.bytes_per_case >= 8 * len(full.signals) * full.time.size
    assert full.bytes_per_case == batch_memory(full.time.size, len(full.signals))


@pytest.mark.parametrize("change, message", [
    (dict(record_every=0), "record_every"),
    (dict(threads=0), "threads"),
    (dict(signals=["alpha", "nope"]), "unknown"),
    (dict(t_skip=2.0), "t_skip"),
    (dict(max_bytes=1000), "max_bytes"),
])
def test_batch_rejects_bad_arguments(change, message):
    batch = CaseBatch.from_scenarios([Scenario(T=1.0)])
    with pytest.raises(ValueError, match=message):
        simulate_batch(batch, **{"t_skip": 0.5, **change})


@pytest.mark.parametrize("scenarios, kwargs, message", [
    ([Scenario(T=1.0), Scenario(T=2.0)], {}, "T must be the same"),
    ([Scenario(), Scenario()], dict(options=[CascadeOptions(), CascadeOptions(phi=0.0)]),
     "phi must be the same"),
    ([Scenario(), Scenario()], dict(gains=["tuned"]), "1 values for 2"),
    ([Scenario(), Scenario(command=Sinusoids((0, 0, 0), ((1,), (1,), (1,)), ((1,), (1,), (1,))))],
     {}, "same"),
    ([], {}, "non-empty"),
])
def test_case_batch_rejects_inconsistent_cases(scenarios, kwargs, message):
    with pytest.raises(ValueError, match=message):
        CaseBatch.from_scenarios(scenarios, **kwargs)


# ------------------------------------------------------------------ compilation is cached

def test_second_process_loads_the_compiled_cascade_from_cache():
    """Both compiled entry points of the cascade come from numba's cache in a new process."""
    simulate_cascade(Scenario(T=0.01))               # compiled (or loaded), hence cached
    simulate_nsv_cascade(np.arange(3) * 1e-3)
    probe = ("import numpy as np; from nsvctl import engine; from nsvctl.scenario import Scenario; "
             "from nsvctl.study import simulate_cascade; simulate_cascade(Scenario(T=0.01)); "
             "engine.simulate_nsv_cascade(np.arange(3) * 1e-3); "
             "print(*[sum(getattr(f.stats, k).values()) for f in (engine._cascade_cases, "
             "engine._integrate) for k in ('cache_hits', 'cache_misses')])")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True,
                         env={**os.environ, "PYTHONWARNINGS": "ignore"})
    hits_batch, misses_batch, hits_single, misses_single = map(int, out.stdout.split())
    assert (hits_batch, misses_batch, hits_single, misses_single) == (1, 0, 1, 0)


def test_a_cache_older_than_a_module_it_compiles_in_is_dropped(tmp_path, monkeypatch):
    """numba checks only a function's own file; nsvctl.compiled.drop_stale_cache the rest."""
    (tmp_path / "dependency.py").write_text("import numba\n\n@numba.njit\ndef f(x):\n"
                                            "    return 2.0 * x\n")
    (tmp_path / "user.py").write_text("import numba\nfrom dependency import f\n\n"
                                      "@numba.njit(cache=True)\ndef g(x):\n    return f(x) + 1.0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import dependency
    import user
    assert user.g(1.0) == 3.0
    cache = tmp_path / "__pycache__"
    index = sorted(cache.glob("user.*.nbi"))
    assert index, "numba wrote no cache for the test module"
    drop_stale_cache(user.g, [dependency])                  # the cache is newer: kept
    assert sorted(cache.glob("user.*.nbi")) == index
    later = index[0].stat().st_mtime + 10
    os.utime(tmp_path / "dependency.py", (later, later))    # the dependency is edited
    drop_stale_cache(user.g, [dependency])
    assert not list(cache.glob("user.*.nb[ic]"))
