"""The method table: every integrator of ``nsvctl.engine.methods.TABLE`` (Heun included, the
entry added to prove that a new method is one entry) runs on every path that reads the table:
the compiled tiers and python-control's path (bit for bit), its `OdeSolver` class, the step
checks (its stability region) and the command line."""

import numpy as np
import pytest
import control

import nsvctl
from nsvctl.cli import build_parser
from nsvctl.engine.methods import METHODS, TABLE, max_stable_step, method
from nsvctl.engine.simulate import SOLVERS
from nsvctl.studies.scenario import Scenario


def _servo():
    return nsvctl.second_order_actuator(
        1, 30.0, 0.4, (-0.5, 0.5), 3.0, inputs="u", outputs={"y": "y", "rate": "r"}, name="actuator"
    )


def test_heun_is_one_entry_that_every_consumer_reads():
    heun = method("heun")
    assert "heun" in METHODS and heun.order == 2 and heun.stages == 2
    assert SOLVERS["heun"] is nsvctl.FixedStepHeun and nsvctl.FixedStepHeun.method is heun
    assert build_parser().parse_args(["paper", "--method", "heun"]).method == "heun"
    assert Scenario(method="heun").method == "heun"


def test_an_unknown_method_is_refused_by_the_command_line_and_the_api(capsys):
    with pytest.raises(SystemExit) as stop:
        build_parser().parse_args(["paper", "--method", "midpoint"])
    assert stop.value.code == 2 and "invalid choice: 'midpoint'" in capsys.readouterr().err
    with pytest.raises(ValueError, match=r"method='midpoint': must be one of \('euler', "):
        nsvctl.simulate(_servo(), np.linspace(0, 0.1, 11), 1.0, 0.0, method="midpoint")


@pytest.mark.parametrize("name", METHODS)
def test_every_method_agrees_to_the_last_bit_on_every_engine(name):
    """A nonlinear block (position and rate limits both reached): the compiled tiers and
    python-control's evaluation of the same blocks give identical numbers."""
    t = nsvctl.time_grid(0.5, 1e-3)
    u = np.where(t < 0.25, 1.0, -1.0)
    runs = {
        engine: nsvctl.simulate(_servo(), t, u, [0.0, 0.0], method=name, engine=engine)
        for engine in ("fused", "linked", "blocks")
    }
    y = runs["blocks"].outputs
    assert np.max(y[0]) == 0.5 and np.max(np.abs(y[1])) == 3.0  # both limits reached
    for engine in ("fused", "linked"):
        np.testing.assert_array_equal(runs[engine].outputs, y, err_msg=engine)
        np.testing.assert_array_equal(runs[engine].states, runs["blocks"].states, err_msg=engine)


def test_the_table_is_the_textbook_form_of_each_method():
    """One step of dx/dt = f(t, x) by the table against the methods written out by hand."""
    f = lambda t, x: np.array([np.cos(t) * x[1], -(x[0] ** 3)])  # noqa: E731
    t, x, h = 0.3, np.array([0.7, -1.1]), 0.05
    euler = x + h * f(t, x)
    k1 = f(t, x)
    heun = x + h / 2 * (k1 + f(t + h, x + h * k1))
    k2 = f(t + h / 2, x + h / 2 * k1)
    k3 = f(t + h / 2, x + h / 2 * k2)
    rk4 = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + f(t + h, x + h * k3))
    for name, expected in (("euler", euler), ("heun", heun), ("rk4", rk4)):
        np.testing.assert_array_equal(method(name).step(f, t, x, h), expected, err_msg=name)


@pytest.mark.parametrize("name", METHODS)
def test_the_stability_reach_is_where_a_decaying_mode_starts_to_grow(name):
    """dx/dt = -x integrated just inside and just outside the reach on the negative real
    axis: the first decays, the second grows."""
    reach = method(name).real_axis_reach
    decay = control.nlsys(lambda t, x, u, p: -x, None, inputs=0, states=1, outputs=1)
    for factor, grows in ((0.98, False), (1.02, True)):
        dt = factor * reach
        x = nsvctl.simulate(
            decay, np.arange(201) * dt, 0.0, 1.0, method=name, engine="blocks"
        ).states[0]
        assert (abs(x[-1]) > 1.0) == grows, (factor, x[-1])


def test_the_reach_of_euler_heun_and_rk4_is_the_known_one():
    # Euler and Heun: |1 - r| = 1 and |1 - r + r²/2| = 1 at r = 2; RK4: 2.7853 (Hairer-Wanner)
    assert TABLE["euler"].real_axis_reach == pytest.approx(2.0, rel=1e-12)
    assert TABLE["heun"].real_axis_reach == pytest.approx(2.0, rel=1e-12)
    assert TABLE["rk4"].real_axis_reach == pytest.approx(2.785293563, rel=1e-9)


def test_the_step_check_of_a_block_uses_the_stability_region_of_its_method():
    """The servo's eigenvalues ω_n(-ζ ± i√(1-ζ²)): at its limit step |R(λ dt)| = 1."""
    wn, zeta = 30.0, 0.4
    lam = wn * (-zeta + 1j * np.sqrt(1 - zeta**2))
    for name in METHODS:
        limit = max_stable_step(name, [lam, np.conj(lam)])
        assert abs(method(name).growth(lam * limit)) == pytest.approx(1.0, abs=1e-9)
        t = np.arange(101) * limit * 1.01
        with pytest.raises(ValueError, match=f"{name} is unstable for block 'actuator'"):
            nsvctl.simulate(_servo(), t, 0.0, [0.1, 0.0], method=name)
