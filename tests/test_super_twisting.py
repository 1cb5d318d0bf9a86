"""The super-twisting variant of the TSM law (21) on the plain loop of §3: it reaches and
keeps a neighbourhood of s = 0 whose size shrinks with the step (O(dt²) unperturbed, O(dt)
against a residual that switches every step), with a command v whose jumps per step shrink
with the step too; and its options refuse bad values."""

import numba
import numpy as np
import pytest

from nsvctl import (
    CascadeGains,
    CascadeOptions,
    LawGains,
    LoopGains,
    SaturationLimits,
    initial_state,
    simulate,
    time_grid,
    tsm_loop,
    tsm_controller_blocks,
)
from nsvctl.blocks.params import GAIN_SETS
from nsvctl.studies.scenario import Scenario, winged_cone_scenario


@numba.njit(cache=True)
def drift(x, out):
    out[0] = x[1] - 0.3 * x[0] ** 3
    out[1] = -np.sin(x[0]) - 0.5 * x[1]


@numba.njit(cache=True)
def gain(x, out):
    out[0, 0], out[0, 1] = 1.0 + 0.2 * np.cos(x[1]), 0.1
    out[1, 0], out[1, 1] = 0.0, 1.5


T_SETTLED = 3.0  # s: both laws have reached their steady regime by then


def run(law, dt, tau_d, T=6.0):
    """The §3 loop, exact sign() everywhere, tracking two sinusoids against a disturbance
    whose rate is bounded (|ḋ| <= 2.4, 0.6); the saturation levels are never reached."""
    gains = LoopGains(law=LawGains(k1=3.0, k2=4.0))
    loop = tsm_loop(
        2, drift, gain, gains, SaturationLimits(20.0, -20.0), law=law, tau_d=tau_d, phi=0.0
    )
    t = time_grid(T, dt)
    yd = np.vstack([0.5 * np.sin(t), 0.2 * np.cos(2 * t)])
    dyd = np.vstack([0.5 * np.cos(t), -0.4 * np.sin(2 * t)])
    d = np.vstack([0.8 * np.sin(3 * t), 0.5 + 0.3 * np.sin(2 * t)])
    x0 = initial_state(loop, {"x[0]": 0.4, "x[1]": -0.3, "z[0]": 0.4, "z[1]": -0.3})
    r = simulate(loop, t, np.vstack([yd, dyd, d]), x0, method="euler", engine="compiled")
    o = dict(zip(r.output_labels, r.outputs))
    settled = r.time >= T_SETTLED
    s = np.vstack([o["s[0]"], o["s[1]"]])[:, settled]
    v = np.vstack([o["v[0]"], o["v[1]"]])[:, settled]
    u = np.vstack([o["u[0]"], o["u[1]"]])
    assert np.array_equal(u, np.vstack([o["v[0]"], o["v[1]"]]))  # never saturated
    return np.max(np.abs(s)), np.max(np.abs(np.diff(v, axis=1)))


def test_super_twisting_reaches_a_neighbourhood_of_s_0_that_shrinks_with_the_step():
    """D̂ filtered (τ_d = 0.1 s, continuous): the sliding dynamics are perturbed by
    ρ = D̂_raw - D̂, which carries the observer's exact sign(σ) switching every step, so the
    sampled super-twisting law holds max |s| after the transient to O(dt) (halved with the
    step), where (21) with the same D̂ keeps |s| at the size of ρ / B whatever the step."""
    st = [run("super_twisting", dt, 0.1)[0] for dt in (1e-3, 5e-4)]
    tsm = [run("tsm", dt, 0.1)[0] for dt in (1e-3, 5e-4)]
    assert st[0] < 5e-3 and 1.7 < st[0] / st[1] < 2.3, st  # first order in dt
    assert min(tsm) > 10 * st[0], (tsm, st)


def test_unperturbed_super_twisting_is_second_order_in_the_step():
    """With the raw D̂ (τ_d = 0) the law cancels it exactly (ρ = 0): what is left is the
    sampled super-twisting algorithm, whose accuracy is O(dt²) (Levant 1993), so max |s|
    after the transient falls by about 4 when the step halves."""
    st = [run("super_twisting", dt, 0.0)[0] for dt in (1e-3, 5e-4)]
    assert st[0] < 1e-4 and 3.3 < st[0] / st[1] < 4.7, st  # second order in dt


def test_super_twisting_command_is_continuous_where_the_papers_law_jumps():
    """The paper's law reaches s ≈ 0 only with the raw D̂ of (11) (τ_d = 0), whose exact
    sign(σ) makes v jump by a step-independent amount; the super-twisting law gets there
    with the filtered D̂ and a v whose largest jump per step shrinks as dt → 0."""
    st = [run("super_twisting", dt, 0.1)[1] for dt in (1e-3, 2.5e-4)]
    paper = [run("tsm", dt, 0.0) for dt in (1e-3, 2.5e-4)]
    assert max(s for s, _ in paper) < 1e-4  # it does reach s = 0
    assert min(jump for _, jump in paper) > 0.5  # by jumps of O(1)
    assert st[1] < 0.6 * st[0] and st[0] < 0.25 * min(j for _, j in paper), (st, paper)


def test_law_options_refuse_bad_values_by_name():
    with pytest.raises(
        ValueError,
        match=r"CascadeOptions.law='twisting'.*'tsm', "
        r"'super_twisting'",
    ):
        CascadeOptions(law="twisting")
    with pytest.raises(ValueError, match=r"law='STA'.*'tsm', 'super_twisting'"):
        tsm_loop(2, drift, gain, LoopGains(), SaturationLimits(1.0, -1.0), law="STA")
    with pytest.raises(ValueError, match=r"law='STA'"):
        tsm_controller_blocks(2, drift, gain, LoopGains(), SaturationLimits(1.0, -1.0), law="STA")
    for name in ("k1", "k2"):
        with pytest.raises(ValueError, match=rf"LawGains.{name}=0.0.*> 0"):
            LawGains(**{name: 0.0})
    with pytest.raises(
        ValueError,
        match=r"Scenario.servo_rate_degps=60.0: only for "
        r"vehicle_model='winged-cone'",
    ):
        Scenario(servo_rate_degps=60.0)
    with pytest.raises(ValueError, match=r"Scenario.servo_rate_degps=0.0: only for "):
        Scenario(servo_rate_degps=0.0)  # a falsy value is a value too
    with pytest.raises(ValueError, match=r"Scenario.servo_wn=-50.0.*> 0"):
        winged_cone_scenario(servo_wn=-50.0)


def test_servo_fields_set_the_winged_cones_servos():
    actuators = winged_cone_scenario(
        servo_wn=50.0, servo_zeta=0.7, servo_rate_degps=60.0
    ).vehicle.actuators
    assert (actuators.wn, actuators.zeta) == (50.0, 0.7)
    np.testing.assert_allclose(actuators.rate_limits, np.radians([60.0] * 3))
    assert winged_cone_scenario().vehicle.actuators == type(actuators)()


def test_a_gains_file_from_before_the_super_twisting_law_loads_with_its_defaults():
    data = GAIN_SETS["tuned"].to_dict()
    for loop in ("slow", "fast"):
        del data[loop]["law"]["k1"], data[loop]["law"]["k2"]
    loaded = CascadeGains.from_dict(data, name="tuned")
    assert loaded == GAIN_SETS["tuned"]
    del data["slow"]["law"]["B"]
    with pytest.raises(ValueError, match=r"gains.slow.law: missing keys \['B'\]"):
        CascadeGains.from_dict(data)
