"""A user's compiled block cannot corrupt a run, and a block that fails is named.

Each case here was a silent corruption, a crash or an anonymous error before: a
function that writes too few entries, one that writes past its array, one that raises
in a run; a block that runs on python-control's path and meets a singular matrix.
"""

import subprocess
import sys

import control
import numba
import numpy as np
import pytest

import nsvctl
from nsvctl import LoopGains, SaturationLimits, compiled_system, simulate, tsm_loop
from nsvctl.engine.blockcheck import BlockError
from nsvctl.engine.simulate import SimulationDiverged

T = nsvctl.time_grid(0.5, 1e-3)


@numba.njit
def lag_update(t, x, u, p, dx):
    dx[0] = (u[0] - x[0]) / p[0]


@numba.njit
def writes_one_of_two(t, x, u, p, y):
    y[0] = x[0]


@numba.njit
def writes_past_its_output(t, x, u, p, y):
    for i in range(4):  # y has 2 entries
        y[i] = x[0]


@numba.njit
def update_writes_none(t, x, u, p, dx):
    pass


@numba.njit
def both_outputs(t, x, u, p, y):
    y[0] = x[0]
    y[1] = 2.0 * x[0]


@numba.njit
def raises_past_half(t, x, u, p, y):
    if x[0] > 0.5:
        raise ValueError("the lag left its range")
    y[0] = x[0]


def lag(update=lag_update, output=both_outputs, outputs=("y", "y2")):
    return compiled_system(
        update,
        output,
        inputs=["u"],
        outputs=list(outputs),
        states=["x"],
        params={"tau": 0.1},
        name="user_lag",
        feedthrough=False,
    )


WRONG_BLOCKS = [
    (lambda: lag(output=writes_one_of_two), r"block 'user_lag': its outfcn left entries \[1\]"),
    (
        lambda: lag(output=writes_past_its_output),
        r"block 'user_lag': its outfcn writes or "
        r"reads outside its arrays",
    ),
    (lambda: lag(update=update_writes_none), r"block 'user_lag': its updfcn left entries \[0\]"),
]


@pytest.mark.parametrize(
    "engine", ["linked", pytest.param("fused", marks=pytest.mark.slow), "blocks"]
)  # the fused tier compiles each new loop
@pytest.mark.parametrize("block, message", WRONG_BLOCKS)
def test_a_block_that_writes_wrongly_is_refused_before_it_runs(engine, block, message):
    with pytest.raises(BlockError, match=message):
        simulate(block(), T, 1.0, 0.0, engine=engine)


def with_python_block(block):
    """``block`` in a loop with a python-control block that cannot compile (a loop that
    falls back to python-control's evaluation with ``engine="auto"``)."""
    gain = control.nlsys(
        None, lambda t, x, u, p: 2.0 * u, inputs=["y"], outputs=["z"], name="plain_gain"
    )
    return control.interconnect([block, gain], inputs=["u"], outputs=[*block.output_labels, "z"])


@pytest.mark.parametrize("block, message", WRONG_BLOCKS)
def test_the_fallback_to_python_controls_path_checks_the_block_before_it_runs(block, message):
    loop = with_python_block(block())
    with pytest.warns(nsvctl.SlowPathWarning), pytest.raises(BlockError, match=message):
        simulate(loop, T, 1.0, 0.0)


@pytest.mark.parametrize("block, message", WRONG_BLOCKS)
def test_python_controls_own_simulation_checks_the_block_before_it_runs(block, message):
    """`control.input_output_response` calls a compiled block's functions itself: the
    block checks itself at its first call, alone and inside an interconnection."""
    with pytest.raises(BlockError, match=message):
        control.input_output_response(block(), T, 1.0, 0.0)
    with pytest.raises(BlockError, match=message):
        control.input_output_response(with_python_block(block()), T, 1.0, 0.0)


def test_a_checked_block_runs_and_every_output_is_what_it_wrote():
    resp = simulate(lag(), T, 1.0, 0.0, engine="linked")
    y, y2 = resp.outputs
    np.testing.assert_array_equal(y2, 2.0 * y)
    assert abs(y[-1] - (1.0 - np.exp(-5.0))) < 0.01  # the lag's step response


@pytest.mark.parametrize(
    "engine", ["linked", pytest.param("fused", marks=pytest.mark.slow), "blocks"]
)  # the fused tier compiles each new loop
def test_a_block_that_raises_in_a_run_is_named_with_its_message(engine):
    block = lag(output=raises_past_half, outputs=("y",))
    with pytest.raises(
        SimulationDiverged,
        match=r"block 'user_lag' raised ValueError: the lag "
        r"left its range",
    ) as info:
        simulate(block, T, 1.0, 0.0, engine=engine)
    assert info.value.block == "user_lag"
    assert 0.06 < info.value.t < 0.08  # 1 - exp(-t/0.1) = 0.5 at t = 0.069 s


def test_a_singular_gain_on_python_controls_path_is_a_divergence_naming_the_block():
    """Plain Python F, G: G(x) = x crosses zero, the law's solve of (21) fails."""
    loop = tsm_loop(
        1,
        lambda x: np.zeros(1),
        lambda x: np.array([[x[0]]]),
        LoopGains(),
        SaturationLimits(5.0, -5.0),
        plant_G=lambda x: np.eye(1),
    )
    t = nsvctl.time_grid(2.0, 1e-3)
    U = np.vstack([-np.ones_like(t), np.zeros_like(t), np.zeros_like(t)])
    with pytest.warns(nsvctl.SlowPathWarning):
        with pytest.raises(
            SimulationDiverged,
            match=r"block 'tsm_law' raised LinAlgError: "
            r"linear_solve: the matrix is singular",
        ):
            simulate(loop, t, U, nsvctl.initial_state(loop, {"x[0]": 0.5, "z[0]": 0.5}))


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(states=[]), r"an updfcn with states=\[\] would never be called"),
        (dict(outputs=None), r"outputs=None: must be a list of non-empty signal names"),
        (dict(inputs=["u", "u"]), r"inputs \['u'\] appear more than once"),
        (dict(params={"tau": "fast"}), r"params\[user_lag.'tau'\]='fast': must be a real number"),
        (dict(params={"tau": 1 + 2j}), r"params\[user_lag.'tau'\]=\(1\+2j\): must be real numbers"),
        (dict(named_params="yes"), r"named_params='yes': must be True or False"),
        (dict(params=None, named_params=True), r"named_params=True needs params \(it has none\)"),
    ],
)
def test_compiled_system_refuses_what_would_misbehave(kwargs, message):
    args = dict(
        inputs=["u"],
        outputs=["y"],
        states=["y"],
        params={"tau": 0.1},
        name="user_lag",
        feedthrough=False,
    )
    with pytest.raises(ValueError, match=message):
        compiled_system(lag_update, None, **{**args, **kwargs})


@pytest.mark.parametrize(
    "argument, value, message",
    [
        ("timepts", ["0", "a"], r"timepts=\['0', 'a'\]: must be a real number"),
        ("timepts", np.array([0, 1j]), r"timepts=.*must be real numbers, not complex"),
        ("initial_state", "zero", r"initial_state='zero': must be a real number"),
        ("inputs", 1 + 1j, r"inputs=\(1\+1j\): must be real numbers, not complex"),
    ],
)
def test_simulate_names_an_argument_that_is_not_real_numbers(argument, value, message):
    call = dict(timepts=T, inputs=1.0, initial_state=0.0)
    call[argument] = value
    with pytest.raises(ValueError, match=message):
        simulate(lag(), **call)


@numba.njit
def lag_by_name(t, x, u, p, dx):
    dx[0] = (p["gain"][1] * u[0] - x[0]) / p.tau


@numba.njit
def lag_by_index(t, x, u, p, dx):
    dx[0] = (p[2] * u[0] - x[0]) / p[0]


@numba.njit
def reads_a_missing_name(t, x, u, p, y):
    y[0] = p["tua"] * x[0]


@pytest.mark.slow
def test_parameters_read_by_name_are_the_vector_s_entries_on_every_path():
    """``named_params=True``: ``p["gain"]`` (an array) and ``p.tau`` read the entries that
    ``p[1:3]`` and ``p[0]`` read in the vector form, in both tiers and on python-control's
    path, with run-time ``params=`` changing them."""
    common = dict(
        inputs=["u"],
        outputs=["y"],
        states=["y"],
        feedthrough=False,
        params={"tau": 0.5, "gain": [1.0, 2.0]},
    )
    named = compiled_system(lag_by_name, None, name="named", named_params=True, **common)
    plain = compiled_system(lag_by_index, None, name="plain", **common)
    assert named.param_dtype.names == ("tau", "gain")
    runs = {}
    for engine in ("linked", "fused", "blocks"):
        for block in (named, plain):
            runs[engine, block.name] = simulate(
                block,
                T,
                1.0,
                0.0,
                method="rk4",
                engine=engine,
                params={f"{block.name}.tau": 0.25, f"{block.name}.gain": [0.0, 3.0]},
            ).outputs
    first = runs["linked", "plain"]
    assert abs(first[..., -1] - 3.0 * (1.0 - np.exp(-0.5 / 0.25))) < 1e-6
    for key, outputs in runs.items():
        np.testing.assert_array_equal(outputs, first, err_msg=str(key))


@pytest.mark.parametrize(
    "engine, message",
    [
        ("linked", r"block 'misspelt': its functions do not compile with numba: .*'tua'"),
        ("fused", r"block 'misspelt': its outfcn raised ValueError: .*tua"),
    ],
)
def test_a_parameter_name_the_block_does_not_have_is_named_before_it_runs(engine, message):
    """The linked tier compiles a user's block as it links it (numba names the field); the
    fused tier checks the block in Python first (numpy names it)."""
    block = compiled_system(
        None,
        reads_a_missing_name,
        inputs=["u"],
        outputs=["y"],
        params={"tau": 0.5},
        name="misspelt",
        named_params=True,
    )
    with pytest.raises(BlockError, match=message):
        simulate(block, T, 1.0, engine=engine)


#: Statements that end the test run if they ever run (no '.': python-control refuses it).
INJECTED = "\nraise SystemExit('INJECTED')\n#"


@pytest.mark.parametrize("where", ["name", "inputs", "outputs", "states", "params"])
@pytest.mark.parametrize("line_break", ["\n", "\r", "\u2028"])
def test_a_name_that_would_reach_generated_code_must_be_printable(where, line_break):
    """Names reach the text of generated modules that nsvctl imports from its cache:
    ``name="blk\\nimport os\\n#"`` gave an IndentationError, and "\\r" ran the statements."""
    bad = "x" + INJECTED.replace("\n", line_break)
    args = dict(
        inputs=["u"],
        outputs=["y"],
        states=["y"],
        params={"tau": 0.1},
        name="user_lag",
        feedthrough=False,
    )
    args[where] = {"params": {bad: 0.1}, "name": bad}.get(where, [bad])
    if where == "outputs":
        args["states"] = [bad]
    with pytest.raises(ValueError) as info:
        compiled_system(lag_update, None, **args)
    message = str(info.value)
    assert repr(bad) in message and "\n" not in message and "\r" not in message
    assert ("Python identifier" if where == "params" else "printable") in message


@pytest.mark.parametrize("engine", ["linked", pytest.param("fused", marks=pytest.mark.slow)])
def test_a_python_control_system_named_with_a_line_break_is_refused(engine):
    """python-control takes a name with line breaks; its linear systems compile."""
    lin = control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]], name="lin" + INJECTED.replace("\n", "\r"))
    with pytest.raises(
        ValueError,
        match=r"name=.lin\\rraise SystemExit.*must be a non-empty "
        r"string of printable characters",
    ):
        simulate(lin, T, 1.0, 0.0, engine=engine)


@pytest.mark.parametrize("engine", ["linked", pytest.param("fused", marks=pytest.mark.slow)])
def test_a_printable_name_with_quotes_and_hashes_runs_as_any_other(engine):
    """What a name may hold (quotes, '#', brackets, spaces) cannot end a comment of the
    generated text either."""
    name = "lag # \"'); import os #"
    block = compiled_system(
        lag_update,
        None,
        inputs=["u"],
        outputs=["y"],
        states=["y"],
        params={"tau": 0.1},
        name=name,
        feedthrough=False,
    )
    resp = simulate(block, T, 1.0, 0.0, engine=engine, params={f"{name}.tau": 0.25})
    assert abs(resp.outputs[-1] - (1.0 - (1.0 - 1e-3 / 0.25) ** 500)) < 1e-12


@numba.njit
def F_of_three(x):
    return np.zeros(3)


@numba.njit
def F_zero(x):
    return np.zeros(2)


@numba.njit
def G_eye(x):
    return np.eye(2)


@numba.njit
def G_singular(x):
    return np.array([[1.0, 2.0], [2.0, 4.0]])


@pytest.mark.parametrize(
    "engine, F, G, message",
    [
        *[
            (
                engine,
                F_of_three,
                G_eye,
                r"block '\w+': F\(x\) returned shape \(3,\): must be "
                r"\(2,\)",
            )
            for engine in ("linked", "fused", "blocks")
        ],
        *[
            (
                engine,
                F_zero,
                G_singular,
                r"block 'tsm_law': G\(x\) at x=\[0.0, 0.0\]: .* is "
                r"singular",
            )
            for engine in ("linked", "fused")
        ],
    ],
)
def test_a_wrong_F_or_G_is_refused_before_the_run_naming_it(engine, F, G, message):
    """Was "SimulationDiverged at t = 0.001 s": a ValueError naming F or G, before the run
    (on python-control's path a singular G is the divergence naming the block, at the
    step its solve fails: python-control calls the law first with inputs of its own
    iteration, where G may be singular though it is not at the run's initial point)."""
    loop = tsm_loop(2, F, G, LoopGains(), SaturationLimits(1.0, -1.0))
    with pytest.raises(BlockError, match=message):
        simulate(loop, nsvctl.time_grid(0.01, 1e-3), 0.0, 0.0, engine=engine)


@pytest.mark.parametrize("value", [True, np.True_, [True], np.array([False])])
@pytest.mark.parametrize("key, engine", [("user_lag.tau", "linked"), ("plain_gain.k", "blocks")])
def test_a_boolean_is_never_a_run_time_parameter(key, engine, value):
    """nsvctl.validate's rule (a boolean is never a number) for params= of a run, for
    nsvctl's blocks and python-control's alike; True was flown as 1.0."""
    gain = control.nlsys(
        None,
        lambda t, x, u, p: p["k"] * u,
        inputs=["x"],
        outputs=["z"],
        name="plain_gain",
        params={"k": 2.0},
    )
    block = lag(output=None, outputs=("x",))
    loop = (
        block
        if engine == "linked"
        else control.interconnect([block, gain], inputs=["u"], outputs=["x", "z"])
    )
    with pytest.raises(
        ValueError,
        match=rf"params\['{key}'\]=.*must be real numbers, "
        r"not booleans",
    ):
        simulate(loop, T, 1.0, 0.0, engine=engine, params={key: value})


DEEP_RECURSION = """
import numba, nsvctl

@numba.njit
def depth(n):
    return 0.0 if n == 0 else 1.0 + depth(n - 1)

@numba.njit
def deep_output(t, x, u, p, y):
    y[0] = depth(int(p[0]))

block = nsvctl.compiled_system(None, deep_output, inputs=["u"], outputs=["y"],
                               params={"n": 1e9}, name="deep_block")
nsvctl.simulate(block, nsvctl.time_grid(0.01, 1e-3), 0.0, engine="linked")
"""


@pytest.mark.slow
def test_a_block_that_overflows_the_stack_in_its_check_is_named_as_the_process_dies():
    """A recursion 10⁹ deep in compiled code the block calls overflows the C stack in the
    check before the run (Python raises nothing there: numba's code has no recursion
    limit); the process died with SIGSEGV and not a word.  Now stderr names the block."""
    out = subprocess.run(
        [sys.executable, "-c", DEEP_RECURSION], capture_output=True, text=True, timeout=600
    )
    assert out.returncode != 0
    assert "<block 'deep_block' outfcn>" in out.stderr, out.stderr


@numba.njit
def needs_the_saturated_input(t, x, u, p, y):
    if u[0] != 1.5:
        raise ValueError("its input is not the saturation's output")
    y[0] = x[0]


def test_the_check_evaluates_what_feeds_a_user_block_and_nothing_else():
    """Before the first compiled run a user block is checked at the values nsvctl's blocks
    give it (here the saturation of a constant 3 to its upper limit 1.5), so those are
    evaluated; in the §3 loop on a user's F, G the checks (the model stages) read only the
    plant's output, its state, so none of nsvctl's block functions is evaluated."""
    limits = SaturationLimits(upper=1.5, lower=-1.0)
    user = compiled_system(
        lag_update,
        needs_the_saturated_input,
        inputs=["u[0]"],
        outputs=["y[0]"],
        states=["x"],
        params={"tau": 0.1},
        name="user_lag",
        feedthrough=True,
    )
    loop = control.interconnect(
        [nsvctl.saturation(1, limits, inputs="v", outputs="u"), user],
        inplist=["v[0]"],
        outlist=["y[0]"],
        inputs=["v"],
        outputs=["y"],
    )
    resp = simulate(loop, T, 3.0, 0.0, engine="fused")
    assert abs(resp.outputs[-1] - 1.5 * (1.0 - np.exp(-T[-1] / 0.1))) < 0.02
    from nsvctl.engine import blockcheck, codegen

    flat = codegen.flatten(tsm_loop(2, F_zero, G_eye, LoopGains(), limits))
    names = [flat.leaves[b].name for b in blockcheck._feeding_checks(flat)]
    assert (
        names == ["plant"]
        and flat.leaves[[leaf.name for leaf in flat.leaves].index("plant")].compiled_output is None
    )


def test_the_check_of_a_loop_warns_nothing():
    """The check walks the loop with the blocks it does not evaluate left at the sentinel
    (a signalling NaN): gathering them into other blocks' inputs is no floating-point
    error of the user's, and the user sees no RuntimeWarning for it."""
    import warnings

    from nsvctl.engine import blockcheck, codegen

    loop = tsm_loop(2, F_zero, G_eye, LoopGains(), SaturationLimits(upper=1.5, lower=-1.0))
    flat = codegen.flatten(loop)
    order = codegen.evaluation_order(flat)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        blockcheck.check_loop(flat, order, 0.0, np.full(loop.nstates, 0.5), np.zeros(loop.ninputs))
