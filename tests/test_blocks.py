"""Blocks as NonlinearIOSystems: names, kernels, gain binding, validation."""

import numba
import numpy as np
import pytest
import control
from hypothesis import given, settings, strategies as st

import nsvctl
from nsvctl.blocks import kernels

F = lambda x: np.array([x[0] * x[1], -np.sin(x[0])])  # noqa: E731
G = lambda x: np.array([[1.0 + 0.5 * np.cos(x[1]), 0.2], [0.0, 2.0]])  # noqa: E731


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-1e9, 1e9, allow_nan=False), min_size=3, max_size=3))
def test_saturation_block_never_exceeds_its_limits(v):
    lim = nsvctl.SaturationLimits((1.4e6, 1.0, 2.0), (-1.5e6, -3.0, -0.5))
    sat = nsvctl.saturation(3, lim)
    u = sat.output(0, [], np.array(v))
    assert np.all(u <= np.array(lim.upper)) and np.all(u >= np.array(lim.lower))
    inside = (np.array(v) <= lim.upper) & (np.array(v) >= lim.lower)
    np.testing.assert_array_equal(u[inside], np.array(v)[inside])


def test_observer_block_signals_and_kernel():
    gains = nsvctl.ObserverGains(K=(3.0, 4.0), Lambda=0.5, Gamma=1.0)
    obs = nsvctl.tsm_observer(2, F, G, gains, phi=0.0)
    assert list(obs.input_labels) == ["x[0]", "x[1]", "u[0]", "u[1]"]
    assert list(obs.output_labels) == ["Dhat[0]", "Dhat[1]", "z[0]", "z[1]"]
    x, z, u = np.array([0.3, -0.2]), np.array([0.35, -0.1]), np.array([1.0, -2.0])
    y = obs.output(0, z, np.concatenate([x, u]))
    injection = kernels.observer_injection(
        z - x, F(x), np.array([3.0, 4.0]), np.full(2, 0.5), np.ones(2), 5, 9, 0.0
    )
    dhat = kernels.observer_estimate(injection, F(x))
    np.testing.assert_allclose(y[:2], dhat)
    np.testing.assert_allclose(y[2:], z)
    np.testing.assert_allclose(obs.dynamics(0, z, np.concatenate([x, u])), dhat + F(x) + G(x) @ u)


def test_each_block_keeps_its_own_gains_inside_one_interconnection():
    # python-control shares one parameter namespace: blocks must bind their gains themselves
    fast = nsvctl.tsm_observer(
        1,
        lambda x: np.zeros(1),
        lambda x: np.eye(1),
        nsvctl.ObserverGains(K=100.0),
        phi=0.0,
        outputs={"z": "za", "Dhat": "Da"},
        name="obs_a",
    )
    slow = nsvctl.tsm_observer(
        1,
        lambda x: np.zeros(1),
        lambda x: np.eye(1),
        nsvctl.ObserverGains(K=1.0),
        phi=0.0,
        outputs={"z": "zb", "Dhat": "Db"},
        name="obs_b",
    )
    both = control.interconnect(
        [fast, slow],
        inplist=["x[0]", "u[0]"],
        outlist=["Da[0]", "Db[0]"],
        inputs=["x", "u"],
        outputs=["Da", "Db"],
    )
    y = both.output(0, [1.0, 1.0], [0.0, 0.0])  # σ = 1 for both
    kernel = lambda k: kernels.observer_injection(
        np.ones(1),
        np.zeros(1),
        np.array([k]),  # noqa
        np.full(1, 0.5),
        np.full(1, 0.5),
        5,
        9,
        0.0,
    )[0]
    assert y[0] == pytest.approx(kernel(100.0)) and y[1] == pytest.approx(kernel(1.0))


def test_auxiliary_readings():
    lim = nsvctl.SaturationLimits(1.0, -1.0)
    gains = nsvctl.AuxiliaryGains(M=2.0, W=0.5, theta=0.1)
    sat = nsvctl.auxiliary_system(2, G, gains, limits=lim)
    meas = nsvctl.auxiliary_system(2, G, gains, delta="measured")
    assert sat.ninputs == 4 and meas.ninputs == 6
    x, xi, v = np.array([0.1, 0.2]), np.array([0.0, 0.0]), np.array([3.0, -0.5])
    du = np.array([1.0, -0.5]) - v
    np.testing.assert_allclose(sat.dynamics(0, xi, np.concatenate([x, v])), G(x) @ du)
    u_meas = np.array([0.2, 0.3])
    np.testing.assert_allclose(
        meas.dynamics(0, xi, np.concatenate([x, v, u_meas])), G(x) @ (u_meas - v)
    )
    # the damping term h of (16), which the law (21) takes as an input
    xi = np.array([0.3, -0.2])
    h = sat.output(0, xi, np.concatenate([x, v]))[2:]
    expected = kernels.auxiliary_damping(
        xi,
        np.linalg.norm(G(x), axis=1),
        np.full(2, 2.0),
        np.full(2, 0.5),
        np.full(2, 0.1),
        5,
        9,
        nsvctl.blocks.paper.DEFAULT_PHI,
    )
    np.testing.assert_allclose(h, expected, rtol=1e-14)
    np.testing.assert_allclose(sat.dynamics(0, xi, np.concatenate([x, v])), -h + G(x) @ du)
    with pytest.raises(ValueError, match="limits"):
        nsvctl.auxiliary_system(2, G, gains)


def test_law_is_equation_21():
    gains = nsvctl.LawGains(B=(2.0, 3.0), L=0.5)
    law = nsvctl.tsm_law(2, F, G, gains)
    x, z, dhat, xi, h = (
        np.array(v) for v in ([0.1, 0.2], [0.15, 0.1], [0.3, -0.1], [0.02, -0.01], [0.5, 0.2])
    )
    yd, dyd = np.array([0.05, 0.0]), np.array([0.1, -0.2])
    y = law.output(0, [], np.concatenate([x, z, dhat, xi, h, yd, dyd]))
    s = z - yd - xi
    total = F(x) - dyd + dhat + h + np.array([2.0, 3.0]) * s + 0.5 * kernels.odd_power(s, 5, 9)
    np.testing.assert_allclose(y[2:], s)
    np.testing.assert_allclose(y[:2], -np.linalg.solve(G(x), total), rtol=1e-13)


def test_filter_pass_through_and_rate():
    off = nsvctl.first_order_filter(2, 0.0)
    assert off.nstates == 0
    np.testing.assert_allclose(off.output(0, [], [1.0, 2.0]), [1.0, 2.0])
    cmd = nsvctl.first_order_filter(
        1, 0.5, rate=True, inputs="w_c", outputs={"y": "w_d", "dy": "dw_d"}
    )
    np.testing.assert_allclose(cmd.output(0, [0.2], [1.2]), [0.2, 2.0])


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: nsvctl.ObserverGains(p=4), "ObserverGains.p=4: must be an odd"),
        (lambda: nsvctl.ObserverGains(p=9, q=5), "p < q"),
        (lambda: nsvctl.ObserverGains(K=0.0), "ObserverGains.K=0.0: must be > 0"),
        (lambda: nsvctl.AuxiliaryGains(theta=-1), "theta"),
        (lambda: nsvctl.LawGains(B=(1.0, float("inf"))), "LawGains.B"),
        (lambda: nsvctl.LawGains(q=10), "LawGains.q=10"),
        (lambda: nsvctl.SaturationLimits(0.0, -1.0), "upper limit must be > 0"),
        (lambda: nsvctl.SaturationLimits(1.0, 0.5), "lower limit must be < 0"),
        (lambda: nsvctl.CascadeOptions(delta="literal"), "delta='literal'"),
        (lambda: nsvctl.CascadeOptions(phi=-0.1), "phi"),
        (lambda: nsvctl.CascadeOptions(tau_c=0.0), "tau_c"),
        (lambda: nsvctl.cascade_gains("best"), "gains='best'"),
        (lambda: nsvctl.tsm_observer(0, F, G, nsvctl.ObserverGains()), "n=0"),
        (lambda: nsvctl.tsm_observer(2, F, G, nsvctl.LawGains()), "gains="),
        (lambda: nsvctl.tsm_observer(2, "F", G, nsvctl.ObserverGains()), "F="),
        (
            lambda: nsvctl.tsm_observer(2, F, G, nsvctl.ObserverGains(), outputs={"zz": "a"}),
            r"unknown group\(s\) \['zz'\]",
        ),
        (lambda: nsvctl.saturation(2, nsvctl.SaturationLimits(1.0, -1.0), inputs=["a"]), "inputs="),
        (lambda: nsvctl.first_order_filter(2, -1.0), "tau=-1.0"),
    ],
)
def test_bad_parameters_raise_naming_the_parameter(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_gain_channel_count_is_checked():
    with pytest.raises(ValueError, match="3 channels, the loop has n=2"):
        nsvctl.tsm_observer(2, F, G, nsvctl.ObserverGains(K=(1.0, 2.0, 3.0)))


def test_wrong_shape_of_user_F_is_reported():
    obs = nsvctl.tsm_observer(2, lambda x: np.zeros(3), G, nsvctl.ObserverGains())
    with pytest.raises(ValueError, match=r"F\(x\) returned shape \(3,\)"):
        obs.output(0, np.zeros(2), np.zeros(4))


@pytest.mark.parametrize("engine", ["linked", pytest.param("fused", marks=pytest.mark.slow)])
def test_a_compiled_F_of_the_wrong_shape_stops_the_run_naming_the_block(engine, capfd):
    """F, G returning arrays are copied element by element into the block's work: a shape
    that turns wrong in a run (at x[0] >= 0.2) raises in compiled code, and the run stops
    there naming the block and the shape, with nothing else on stderr (on the linked tier
    numba printed "Exception ignored in: '<numba.core.cpu.CPUContext>'" with a traceback
    at every call, and the block counted as run).  A shape wrong from the start is refused
    before the run (test_block_safety.py)."""

    @numba.njit
    def F_turns_wrong(x):
        return np.zeros(2) if x[0] < 0.2 else np.zeros(3)

    @numba.njit
    def G_array(x):
        return np.eye(2)

    loop = nsvctl.tsm_loop(
        2, F_turns_wrong, G_array, nsvctl.LoopGains(), nsvctl.SaturationLimits(1.0, -1.0)
    )
    t = nsvctl.time_grid(0.5, 1e-3)
    U = np.zeros((loop.ninputs, t.size))
    U[0] = 1.0  # yd[0] = 1: x[0] rises through 0.2
    capfd.readouterr()
    with pytest.raises(nsvctl.SimulationDiverged, match=r"F\(x\) returned shape \(3,\)") as info:
        nsvctl.simulate(loop, t, U, 0.0, engine=engine)
    assert info.value.block in ("plant", "tsm_observer", "tsm_law")
    assert dict(zip(info.value.labels, info.value.state))["plant_x[0]"] <= 0.2 + 1e-9
    assert "Exception ignored" not in capfd.readouterr().err
