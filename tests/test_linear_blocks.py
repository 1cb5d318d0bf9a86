"""python-control linear systems as compiled blocks (nsvctl.blocks.linear).

Each kind of continuous-time LTI system python-control makes (state space, transfer function,
the results of series, parallel, feedback, interconnect and linearize, a static gain from lqr,
an ndarray gain) becomes a compiled block whose dynamics and output are the system's, with its
signal names and name, and whose matrices are parameters.  Closed loops of a nonlinear compiled
plant and a converted controller run to the same numbers on the compiled path, on
python-control's evaluation of the blocks and in control.input_output_response with the
original LTI systems.
"""

import control
import numba
import numpy as np
import pytest

import nsvctl
from nsvctl.engine import codegen
from nsvctl.blocks.linear import as_compiled, linear_block
from nsvctl.engine.system import CompiledSystem
from nsvctl.validate import InvalidValue

RTOL = 1e-12
DT, T_END = 1e-3, 4.0


def close(actual, expected, terms):
    """actual == expected to RTOL of ``terms``, the sum of the magnitudes of the products
    summed into each entry (the scale of a sum's rounding)."""
    bad = np.abs(np.asarray(actual) - np.asarray(expected)) > RTOL * (terms + 1e-300)
    assert not bad.any(), (actual, expected)


# ------------------------------------------------------------------ a nonlinear compiled plant


def pendulums(n, name="plant"):
    """n damped pendulums, each coupled to the next: θ̇_i = ω_i,
    ω̇_i = -sin θ_i - c ω_i + κ sin(θ_{i+1} - θ_i) + τ_i; outputs the states."""

    @numba.njit
    def update(t, x, u, p, dx):
        for i in range(n):
            j = (i + 1) % n
            dx[i] = x[n + i]
            dx[n + i] = -np.sin(x[i]) - p[0] * x[n + i] + p[1] * np.sin(x[j] - x[i]) + u[i]

    states = [f"theta[{i}]" for i in range(n)] + [f"omega[{i}]" for i in range(n)]
    return nsvctl.compiled_system(
        update,
        None,
        inputs=[f"tau[{i}]" for i in range(n)],
        outputs=states,
        states=states,
        params={"c": 0.3, "kappa": 0.5},
        name=name,
        feedthrough=False,
    )


# ------------------------------------------------------------------ the kinds of LTI system


def random_ss(rng, n, m, q, direct=True, **names):
    A = rng.normal(size=(n, n)) - 3.0 * np.eye(n)
    D = rng.normal(size=(q, m)) if direct else np.zeros((q, m))
    return control.ss(A, rng.normal(size=(n, m)), rng.normal(size=(q, n)), D, **names)


def lti_kinds():
    """{kind: (system given to linear_block, its state-space form as python-control makes it)}."""
    rng = np.random.default_rng(21)
    mimo = random_ss(
        rng, 3, 2, 2, inputs=["a", "b"], outputs=["p", "q"], states=["s0", "s1", "s2"], name="mimo"
    )
    proper = random_ss(
        rng,
        2,
        2,
        1,
        direct=False,
        inputs=["a", "b"],
        outputs="y",
        states=["z0", "z1"],
        name="strict",
    )
    lead = control.tf([2.0, 3.0, 1.0], [1.0, 4.0, 5.0], inputs="e", outputs="v", name="lead")
    first = random_ss(rng, 2, 1, 1, inputs="u", outputs="y", name="first")
    second = control.tf([1.0, 2.0], [1.0, 3.0, 7.0], inputs="y", outputs="z", name="second")
    series = control.series(first, second, name="series")
    parallel = control.parallel(first, random_ss(rng, 3, 1, 1), name="parallel")
    feedback = control.feedback(random_ss(rng, 2, 2, 2), random_ss(rng, 1, 2, 2), name="feedback")
    joined = control.interconnect([first, second], inputs="u", outputs="z", name="joined")
    plant = pendulums(2)
    x_eq = np.array([0.2, -0.1, 0.0, 0.0])
    linearized = control.linearize(plant, x_eq, [0.0, 0.0], copy_names=True)
    K, _, _ = control.lqr(linearized, np.eye(4), np.eye(2))
    lqr = control.ss(
        [], [], [], -K, inputs=linearized.state_labels, outputs=linearized.input_labels, name="lqr"
    )
    gain = rng.normal(size=(2, 3))
    return {
        "MIMO state space": (mimo, mimo),
        "strictly proper state space": (proper, proper),
        "transfer function with a direct term": (lead, control.ss(lead)),
        "series": (series, control.ss(series)),
        "parallel": (parallel, control.ss(parallel)),
        "feedback": (feedback, control.ss(feedback)),
        "interconnect of linear systems": (joined, joined),
        "linearize": (linearized, linearized),
        "state feedback from lqr": (lqr, lqr),
        "ndarray gain": (gain, control.ss([], [], [], gain)),
    }


KINDS = lti_kinds()


@pytest.mark.parametrize("kind", list(KINDS))
def test_block_has_the_systems_dynamics_output_and_names(kind):
    system, reference = KINDS[kind]
    block = linear_block(system)
    assert isinstance(block, CompiledSystem) and block.compiled
    if not isinstance(system, np.ndarray):
        assert block.name == system.name
        assert block.input_labels == system.input_labels
        assert block.output_labels == system.output_labels
    assert block.state_labels == reference.state_labels
    A, B, C, D = reference.A, reference.B, reference.C, reference.D
    rng = np.random.default_rng(len(kind))
    for _ in range(5):
        t = rng.uniform(0, 10)
        x, u = rng.normal(size=reference.nstates), rng.normal(size=reference.ninputs)
        y_terms = np.abs(C) @ np.abs(x) + np.abs(D) @ np.abs(u)
        close(block.output(t, x, u), reference.output(t, x, u), y_terms)
        y = np.empty(block.noutputs)
        block.compiled_output(t, x, u, block.param_vector(), y)  # the compiled form
        close(y, reference.output(t, x, u), y_terms)
        if reference.nstates:
            dx_terms = np.abs(A) @ np.abs(x) + np.abs(B) @ np.abs(u)
            close(block.dynamics(t, x, u), reference.dynamics(t, x, u), dx_terms)
            dx = np.empty(block.nstates)
            block.compiled_update(t, x, u, block.param_vector(), dx)
            close(dx, reference.dynamics(t, x, u), dx_terms)


def test_transfer_function_block_has_the_transfer_function():
    lead, _ = KINDS["transfer function with a direct term"]
    values = linear_block(lead).param_values()
    realized = control.ss(values["A"], values["B"], values["C"], values["D"])
    for s in (0.0, 0.3j, 2.0 + 1.0j, 40.0j):
        assert abs(realized(s) - lead(s)) <= RTOL * abs(lead(s))


def test_matrices_are_parameters_and_feedthrough_follows_D():
    mimo, _ = KINDS["MIMO state space"]
    block = linear_block(mimo)
    assert block.param_names == ["A", "B", "C", "D"] and block.feedthrough
    for key, matrix in zip("ABCD", (mimo.A, mimo.B, mimo.C, mimo.D)):
        np.testing.assert_array_equal(block.param_values()[key], matrix)
    D2 = 2.0 * mimo.D
    x, u = np.ones(3), np.array([1.0, -2.0])
    expected = mimo.C @ x + D2 @ u
    y = np.empty(2)
    block.compiled_output(0.0, x, u, block.param_vector({"mimo.D": D2}), y)
    close(y, expected, np.abs(mimo.C) @ x + np.abs(D2) @ np.abs(u))

    strict = linear_block(KINDS["strictly proper state space"][0])
    assert strict.param_names == ["A", "B", "C"] and not strict.feedthrough
    with pytest.raises(ValueError, match=r"'strict\.D'.*has no parameter 'D'"):
        strict.param_vector({"strict.D": np.ones((1, 2))})
    assert linear_block(KINDS["state feedback from lqr"][0]).param_names == ["D"]


def test_name_argument_names_the_block_and_its_parameters():
    block = linear_block(KINDS["MIMO state space"][0], name="controller")
    assert block.name == "controller" and "controller.A" in block.params
    with pytest.raises(InvalidValue, match=r"name=3: must be a non-empty string"):
        linear_block(KINDS["MIMO state space"][0], name=3)


# ------------------------------------------------------------------ refused systems


def test_discrete_time_system_is_refused():
    discrete = control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=0.1, name="zoh")
    with pytest.raises(ValueError, match=r"'zoh'.*discrete-time \(dt=0\.1\).*continuous-time"):
        linear_block(discrete)
    with pytest.raises(ValueError, match=r"'zoh'.*discrete-time"):
        linear_block(control.tf([1.0], [1.0, -0.5], dt=0.1, name="zoh"))


def test_non_finite_matrices_are_refused():
    A = np.array([[-1.0, np.nan], [0.0, -2.0]])
    bad = control.ss(A, np.ones((2, 1)), np.ones((1, 2)), [[0.0]], name="bad")
    with pytest.raises(InvalidValue, match=r"bad\.A\[0, 1\]=nan: must be finite"):
        linear_block(bad)
    with pytest.raises(InvalidValue, match=r"gain\.D\[1, 0\]=inf: must be finite"):
        linear_block(np.array([[1.0], [np.inf]]), name="gain")


def test_unconvertible_systems_are_refused_with_the_reason():
    with pytest.raises(ValueError, match=r"'improper'.*cannot be converted.*non-proper"):
        linear_block(control.tf([1.0, 2.0, 3.0], [1.0, 1.0], name="improper"))
    frd = control.frd([1.0, 0.5], [1.0, 10.0], name="measured")
    with pytest.raises(ValueError, match=r"FrequencyResponseData"):
        linear_block(frd)
    with pytest.raises(InvalidValue, match=r"must be a real matrix"):
        linear_block(np.ones((2, 2, 2)))


def test_as_compiled_passes_compiled_blocks_and_converts_linear_systems():
    plant = pendulums(1)
    assert as_compiled(plant) is plant
    lead, _ = KINDS["transfer function with a direct term"]
    block = as_compiled(lead)
    assert isinstance(block, CompiledSystem) and block.name == "lead"
    assert as_compiled(KINDS["state feedback from lqr"][0]).param_names == ["D"]


def test_as_compiled_names_a_block_that_cannot_compile_and_the_remedy():
    pid = control.nlsys(
        lambda t, x, u, params: u,
        lambda t, x, u, params: x + u,
        inputs="e",
        outputs="u",
        states="i",
        name="pid",
    )
    with pytest.raises(
        ValueError,
        match=r"block 'pid'.*Python functions.*numba\.njit.*"
        r"nsvctl\.compiled_system",
    ):
        as_compiled(pid)
    python_model = nsvctl.affine_plant(1, lambda x: -x, lambda x: np.eye(1), name="python_F")
    with pytest.raises(ValueError, match=r"block 'python_F'.*not a numba\.njit function"):
        as_compiled(python_model)
    with pytest.raises(ValueError, match=r"not a python-control system"):
        as_compiled("pid")


# ------------------------------------------------------------------ closed loops


def siso_loop(convert):
    """One pendulum held at r by a lead controller with a direct term (a transfer function)."""
    controller = control.tf(
        [8.0, 20.0], [0.05, 1.0], inputs="e", outputs="tau[0]", name="controller"
    )
    error = control.summing_junction(["r", "-theta[0]"], "e", name="error")
    return control.interconnect(
        [pendulums(1), convert(controller), convert(error)],
        inputs="r",
        outputs=["theta[0]", "tau[0]"],
        ignore_outputs=["omega[0]"],
        name="siso",
    ), 0.5


def mimo_loop(convert):
    """Two pendulums, a MIMO state-space PID (integrator states, direct terms, coupling)."""
    Ki, Kp, Kd = (
        np.array([[4.0, 0.5], [0.0, 3.0]]),
        9.0 * np.eye(2),
        np.array([[4.0, 0.2], [0.1, 5.0]]),
    )
    controller = control.ss(
        np.zeros((2, 2)),
        np.hstack([np.eye(2), np.zeros((2, 2))]),
        Ki,
        np.hstack([Kp, -Kd]),
        inputs=["e[0]", "e[1]", "omega[0]", "omega[1]"],
        outputs=["tau[0]", "tau[1]"],
        states=["ie[0]", "ie[1]"],
        name="controller",
    )
    error = control.summing_junction(["r", "-theta"], "e", dimension=2, name="error")
    return control.interconnect(
        [pendulums(2), convert(controller), convert(error)],
        inputs=["r[0]", "r[1]"],
        outputs=["theta[0]", "theta[1]", "tau[0]", "tau[1]"],
        name="mimo",
    ), [0.4, -0.3]


def lqr_loop(convert):
    """Two pendulums regulated from an offset by an LQR state feedback (a static gain)."""
    plant = pendulums(2)
    lin = control.linearize(plant, np.zeros(4), np.zeros(2), copy_names=True)
    K, _, _ = control.lqr(lin, np.diag([10.0, 10.0, 1.0, 1.0]), np.eye(2))
    feedback = control.ss(
        [], [], [], -K, inputs=lin.state_labels, outputs=lin.input_labels, name="lqr"
    )
    return control.interconnect(
        [plant, convert(feedback)],
        inputs=[],
        outputs=["theta[0]", "theta[1]", "tau[0]", "tau[1]"],
        name="regulated",
    ), 0.0


LOOPS = {
    "transfer function with a direct term": siso_loop,
    "MIMO state space": mimo_loop,
    "static gain from lqr": lqr_loop,
}


def assert_same_run(a, b):
    """Every output and state within RTOL of its largest magnitude over the run."""
    np.testing.assert_array_equal(a.time, b.time)
    for which in ("outputs", "states"):
        x, y = np.atleast_2d(getattr(a, which)), np.atleast_2d(getattr(b, which))
        scale = np.max(np.abs(y), axis=1, keepdims=True)
        assert np.all(np.abs(x - y) <= RTOL * scale), which


@pytest.mark.slow  # each kind a new loop to compile
@pytest.mark.parametrize("kind", list(LOOPS))
def test_closed_loop_runs_compiled_as_python_control_does(kind):
    loop, r = LOOPS[kind](linear_block)
    original, _ = LOOPS[kind](lambda system: system)
    t = nsvctl.time_grid(T_END, DT)
    x0 = np.zeros(loop.nstates)
    x0[0] = 1.0
    compiled = nsvctl.simulate(loop, t, r, x0, method="rk4", engine="compiled")
    blocks = nsvctl.simulate(loop, t, r, x0, method="rk4", engine="blocks")
    assert_same_run(compiled, blocks)
    assert list(compiled.state_labels) == list(original.state_labels)
    U = np.broadcast_to(np.reshape(r, (-1, 1)), (original.ninputs, t.size))
    reference = control.input_output_response(
        original,
        t,
        U,
        x0,
        solve_ivp_method=nsvctl.FixedStepRK4,
        solve_ivp_kwargs={"first_step": DT},
    )
    assert_same_run(compiled, reference)
    theta = compiled.outputs[: loop.noutputs // 2]
    assert np.all(np.abs(theta[:, -1] - r) < 0.05 * (1.0 + np.abs(r)))  # the loop does regulate


def test_one_compiled_loop_serves_every_value_of_the_matrices():
    """A loop built with other controller matrices is the same compiled module, and
    params= on the first loop gives the second loop's run."""
    loop, r = mimo_loop(linear_block)
    controller = next(s for s in loop.syslist if s.name == "controller")
    values = controller.param_values()
    other = control.ss(
        values["A"] - 0.5 * np.eye(2),
        values["B"],
        1.5 * values["C"],
        0.8 * values["D"],
        inputs=controller.input_labels,
        outputs=controller.output_labels,
        states=controller.state_labels,
        name="controller",
    )
    error = next(s for s in loop.syslist if s.name == "error")
    loop2 = control.interconnect(
        [pendulums(2), linear_block(other), error],
        inputs=loop.input_labels,
        outputs=loop.output_labels,
        name="mimo",
    )
    assert codegen.compile_system(loop2).key == codegen.compile_system(loop).key
    t = nsvctl.time_grid(T_END, DT)
    params = {f"controller.{k}": v for k, v in zip("ABCD", (other.A, other.B, other.C, other.D))}
    changed = nsvctl.simulate(loop, t, r, 0.1, method="rk4", params=params, engine="compiled")
    built = nsvctl.simulate(loop2, t, r, 0.1, method="rk4", engine="compiled")
    assert_same_run(changed, built)
    unchanged = nsvctl.simulate(loop, t, r, 0.1, method="rk4", engine="compiled")
    assert np.max(np.abs(unchanged.outputs - built.outputs)) > 1e-3


@pytest.mark.parametrize("kind", list(LOOPS))
def test_python_control_linear_blocks_compile_automatically(kind, recwarn):
    """A loop holding python-control's own linear systems runs compiled with no warning and
    the numbers of the loop built with linear_block, on both tiers."""
    original, r = LOOPS[kind](lambda system: system)
    converted, _ = LOOPS[kind](linear_block)
    t = nsvctl.time_grid(T_END, DT)
    x0 = np.zeros(original.nstates)
    x0[0] = 1.0
    reference = nsvctl.simulate(converted, t, r, x0, method="rk4", engine="compiled")
    for engine in ("auto", "linked", "fused"):
        run = nsvctl.simulate(original, t, r, x0, method="rk4", engine=engine)
        np.testing.assert_array_equal(run.outputs, reference.outputs)
    assert not [w for w in recwarn if issubclass(w.category, nsvctl.SlowPathWarning)]
