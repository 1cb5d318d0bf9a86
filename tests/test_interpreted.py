"""The interpreted tier: the same bits as the compiled tiers, chosen by cost, compiling nothing."""

import control
import numba
import numpy as np
import pytest

import nsvctl
from nsvctl.engine import codegen, interpreted
from nsvctl.engine import simulate as simulate_module
from nsvctl.engine.integrate import Recording

from test_batch_any_loop import readme_loop  # the README's §3 loop, its grid, inputs, state


def linear_loop():
    """A lag and a PI controller of python-control's linear systems (compiled blocks)
    closing a loop through a summing junction."""
    plant = control.ss(
        [[-1.0, 0.5], [0.0, -2.0]],
        [[0.0], [1.0]],
        [[1.0, 0.0]],
        0.0,
        inputs="u",
        outputs="y",
        name="plant",
    )
    pi = control.tf([2.0, 1.0], [1.0, 0.0], inputs="e", outputs="u", name="pi")
    error = control.summing_junction(["r", "-y"], "e", name="error")
    return control.interconnect(
        [plant, pi, error], inplist="r", outlist=["y", "u"], inputs="r", outputs=["y", "u"]
    )


def interpreted_response(sys, t, U, x0, method):
    """The loop's response on the interpreted tier, as ``nsvctl.simulate`` runs it."""
    sys = codegen.with_compiled_leaves(sys)
    used = simulate_module.system_params(sys)
    resp = simulate_module.interpreted_run(
        sys, t, t[1] - t[0], U, x0, method, used, Recording(1, None, 2**31), 1e6, False
    )
    assert resp is not None  # every function of these blocks runs as Python
    return resp


@pytest.mark.parametrize("method", ["euler", "heun", "rk4"])
def test_readme_loop_same_bits_as_compiled(method):
    loop, t, U, x0 = readme_loop()
    compiled = nsvctl.simulate(loop, t, U, x0, method=method, engine="linked", return_states=True)
    ours = interpreted_response(loop, t, U, x0, method)
    assert np.array_equal(ours.outputs, compiled.outputs)
    assert np.array_equal(ours.states, compiled.states)
    # the loop tracks: the run is not trivially zero
    assert np.ptp(compiled.outputs[0]) > 0.5


def test_linear_loop_same_bits_as_compiled():
    loop = linear_loop()
    t = nsvctl.time_grid(30.0, 1e-2)
    U = np.where(t > 1.0, 1.0, 0.0).reshape(1, -1)
    x0 = np.zeros(loop.nstates)
    compiled = nsvctl.simulate(loop, t, U, x0, method="rk4", engine="linked", return_states=True)
    ours = interpreted_response(loop, t, U, x0, "rk4")
    assert np.array_equal(ours.outputs, compiled.outputs)
    assert np.array_equal(ours.states, compiled.states)
    # the PI's integral action: the output settles at the reference (slowest closed-loop
    # pole -0.206/s: within 0.5 % after 29 s)
    assert abs(compiled.outputs[0, -1] - 1.0) < 5e-3


def test_python_function_calls_no_dispatcher():
    """A block function's Python form reaches its kernels as Python: nothing compiles."""
    loop = codegen.with_compiled_leaves(readme_loop()[0])
    observer = next(leaf for leaf in loop.syslist if leaf.name == "tsm_observer")
    py = interpreted.python_function(observer.compiled_output)
    dispatchers = [
        v for v in py.__globals__.values() if isinstance(v, numba.core.dispatcher.Dispatcher)
    ]
    assert dispatchers == []
    assert interpreted.python_function(None) is None


def test_choice_by_cost_and_ski_rental(monkeypatch):
    key = "a structure of this test"
    blocks, per = 5, interpreted.PER_BLOCK_EVALUATION
    compile_seconds = 2.0
    # interpreting costs less than the compile: interpret
    short = int(0.5 * compile_seconds / (blocks * per))
    assert interpreted.worth_interpreting(key, short, blocks, compile_seconds)
    # it costs more: compile
    long = int(2.0 * compile_seconds / (blocks * per))
    assert not interpreted.worth_interpreting(key, long, blocks, compile_seconds)
    # once a compile's worth was spent interpreting this structure: compile
    monkeypatch.setitem(interpreted._SPENT, key, compile_seconds)
    assert not interpreted.worth_interpreting(key, short, blocks, compile_seconds)
    assert interpreted.worth_interpreting("another structure", short, blocks, compile_seconds)
    # machine code at hand (nothing to wait for): never interpret
    assert not interpreted.worth_interpreting("another structure", 10, blocks, 0.0)


def test_a_short_run_with_nothing_compiled_is_interpreted_and_announces_no_compile(
    tmp_path, monkeypatch, caplog
):
    """Right after install (an empty compile cache) a short run of a new loop runs in
    Python: no compile, so no notice of one, and the same response as python-control's
    evaluation of the blocks gives."""
    monkeypatch.setenv("NSVCTL_CACHE_DIR", str(tmp_path))

    @numba.njit
    def F(x, out):  # a model no other test compiles in this process
        out[0] = -1.7 * np.sin(x[0])

    @numba.njit
    def G(x, out):
        out[0, 0] = 2.3 + np.cos(x[0])

    limits = nsvctl.SaturationLimits(upper=1.5, lower=-1.0)
    loop = nsvctl.tsm_loop(1, F, G, nsvctl.LoopGains(), limits, name="first_result")
    t = nsvctl.time_grid(0.5, 1e-3)
    U = np.vstack([0.5 * np.sin(t), 0.5 * np.cos(t), 0.3 + 0.2 * np.sin(2 * t)])
    x0 = nsvctl.initial_state(loop, {"x[0]": 1.0, "z[0]": 1.0})
    with caplog.at_level("INFO", logger="nsvctl.notices"):
        resp = nsvctl.simulate(loop, t, U, x0, method="euler")
    assert not [r for r in caplog.records if r.name == "nsvctl.notices"]
    sys = codegen.with_compiled_leaves(loop)
    prep = codegen.prepared(sys)
    assert prep.loops == {}  # no compiled loop was made
    assert interpreted.spent(prep.fused_key(codegen.OBSERVE)[0]) > 0.0
    # python-control's evaluation of the same blocks (the same bits as the compiled tiers)
    reference = nsvctl.simulate(loop, t, U, x0, method="euler", engine="blocks")
    assert np.array_equal(resp.outputs, reference.outputs)
