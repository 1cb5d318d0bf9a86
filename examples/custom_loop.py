"""Assemble the NSV cascade by hand with actuator, noise and disturbance, and run it compiled.

The cascade with a fin-actuator lag, sensor noise and a state-dependent disturbance, run
compiled and compared with the stock cascade.

The loop, wired by signal name:

    commands, d_s ──► attitude loop ─► rate saturation ─► command filter ─► rate loop ─►
    moment saturation ─► M_cmd ─► 2nd-order actuator ─► l, m, n ─► plant ─► α .. r
    α, β, μ + noise ─► α_m, β_m, μ_m (what the attitude loop measures)
    D(t, x) = 0.3 · 1e6 · sin(2t) · α  (N·m, a user's compiled block) ─► d_f

Every block is compiled, so ``nsvctl.simulate`` fuses the loop into one compiled
right-hand side.  Run: ``python examples/custom_loop.py``.
"""

import time

import control
import numba
import numpy as np

import nsvctl
from nsvctl.blocks.loops import tsm_controller_blocks
from nsvctl.vehicles.cascade import ATTITUDE, RATES, COMMAND_NAMES, COMMAND_RATE_NAMES
from nsvctl.vehicles.nsv import MOMENT_NAMES, controller_model
from nsvctl.studies.scenario import Scenario, scenario_blocks
from nsvctl.studies.study import cascade_initial_state, simulate_cascade

MEASURED = [f"{a}_m" for a in ATTITUDE]
COMMANDED = [f"{m}_cmd" for m in MOMENT_NAMES]


@numba.njit
def pitch_coupling_output(t, x, u, p, y):
    """d_f = [0, gain sin(ω t) α, 0]: a disturbance moment that grows with α (N·m); the
    parameters read by name (``named_params=True``)."""
    y[0], y[1], y[2] = 0.0, p["gain"] * np.sin(p["omega"] * t) * u[0], 0.0


def custom_blocks(
    scenario, gains="tuned", options=None, *, noise_deg=0.01, seed=1, actuator_hz=20.0
):
    """The blocks of the loop of the module docstring (not yet connected)."""
    options = nsvctl.CascadeOptions() if options is None else options
    gains = nsvctl.cascade_gains(gains)
    F_s, G_s, F_f, G_f = controller_model(scenario.vehicle.nominal)
    common = dict(phi=options.phi, tau_d=options.tau_d)
    limits = options.moment_limits
    wn = 2 * np.pi * actuator_hz
    return [
        nsvctl.nsv_plant(scenario.vehicle),
        nsvctl.noise_source(
            3, np.radians(noise_deg), scenario.dt, seed, outputs="n_att", name="attitude_noise"
        ),
        nsvctl.summing_junction(
            3, (1.0, 1.0), inputs=[ATTITUDE, "n_att"], outputs=MEASURED, name="attitude_sensor"
        ),
        *tsm_controller_blocks(
            3,
            F_s,
            G_s,
            gains.slow,
            options.rate_limits,
            delta=options.delta,
            x=MEASURED,
            u=RATES,
            v="v_omega",
            yd=COMMAND_NAMES,
            dyd=COMMAND_RATE_NAMES,
            tag="_s",
            **common,
        ),
        nsvctl.saturation(
            3, options.rate_limits, inputs="v_omega", outputs="omega_c", name="rate_saturation"
        ),
        nsvctl.first_order_filter(
            3,
            options.tau_c,
            rate=True,
            inputs="omega_c",
            outputs={"y": "omega_d", "dy": "domega_d"},
            name="command_filter",
        ),
        *tsm_controller_blocks(
            3,
            F_f,
            G_f,
            gains.fast,
            limits,
            x=RATES,
            u=list(MOMENT_NAMES),
            v="v_M",
            yd="omega_d",
            dyd="domega_d",
            tag="_f",
            **common,
        ),
        nsvctl.saturation(3, limits, inputs="v_M", outputs=COMMANDED, name="moment_saturation"),
        nsvctl.second_order_actuator(
            3,
            wn,
            0.7,
            limits,
            rate=4 * wn * 1.5e6,
            inputs=COMMANDED,
            outputs={"y": list(MOMENT_NAMES), "rate": "M_rate"},
            name="fin_actuator",
        ),
        nsvctl.compiled_system(
            None,
            pitch_coupling_output,
            inputs=["alpha"],
            outputs=["d_f_user[0]", "d_f_user[1]", "d_f_user[2]"],
            params={"gain": 3e5, "omega": 2.0},
            name="pitch_coupling",
            named_params=True,
        ),
        nsvctl.summing_junction(
            3,
            (1.0, 1.0),
            inputs=["d_f_scenario", "d_f_user"],
            outputs="d_f",
            name="fast_disturbance_sum",
        ),
    ]


def custom_loop(scenario, **kwargs):
    """The loop closed by the scenario: sources, the true-D monitor and the blocks above.

    The scenario's fast disturbance is renamed ``d_f_scenario[i]`` so that the
    sum block can add the user's state-dependent part.
    """
    sources = scenario_blocks(scenario)
    fast = next(b for b in sources if b.name == "fast_disturbance")
    fast.set_outputs([f"d_f_scenario[{i}]" for i in range(3)])
    outputs = (
        list(nsvctl.STATE_NAMES)
        + list(MOMENT_NAMES)
        + COMMANDED
        + MEASURED
        + [f"M_rate[{i}]" for i in range(3)]
        + [f"v_M[{i}]" for i in range(3)]
        + COMMAND_NAMES
        + [f"D_s[{i}]" for i in range(3)]
        + [f"D_f[{i}]" for i in range(3)]
        + [f"Dhat_{t}[{i}]" for t in "sf" for i in range(3)]
    )
    return control.interconnect(
        custom_blocks(scenario, **kwargs) + sources,
        inplist=[],
        outlist=outputs,
        outputs=outputs,
        name="custom_cascade",
        check_unused=False,
    )


def main():
    scenario = Scenario(T=30.0)
    loop = custom_loop(scenario)
    x0 = cascade_initial_state(loop, scenario.initial_state)
    start = time.perf_counter()
    custom = nsvctl.simulate(loop, scenario.timepts, 0.0, x0, method=scenario.method)
    print(
        f"custom loop, 30 s compiled: {time.perf_counter() - start:.2f} s "
        "(the first run in a fresh install includes compiling it)"
    )
    stock = simulate_cascade(scenario)
    for label, resp in (("stock cascade", stock), ("with actuator, noise, D(t, x)", custom)):
        sig = dict(zip(resp.output_labels, resp.outputs))
        late = resp.time >= 5.0
        err = np.degrees(sig["alpha"] - sig["alpha_d"])[late]
        print(
            f"{label:32s} alpha error after 5 s: RMS {np.sqrt(np.mean(err**2)):.4f} deg, "
            f"max {np.max(np.abs(err)):.4f} deg; peak |m| {np.max(np.abs(sig['m_ctrl'])):.3g} N·m"
        )
    rate = dict(zip(custom.output_labels, custom.outputs))["M_rate[1]"]
    print(
        f"pitch fin rate: peak {np.max(np.abs(rate)):.3g} N·m/s (limit {4 * 2 * np.pi * 20 * 1.5e6:.3g})"
    )


if __name__ == "__main__":
    main()
