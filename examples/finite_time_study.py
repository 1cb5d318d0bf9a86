"""Which of the paper's finite-time conditions the §5 case meets (docs/reading.md, item 8).

Flies the §5 case with the `tuned` gains and prints, after the first 5 s and before:
max |s| and the observers' error against the disturbance's peak at two steps and two
boundary layers φ (their accuracy is set by φ, not by dt); the saturation deficits |Δu|
the auxiliary systems' θ would have to dominate; the raw D̂ error of the `paper` gains at
φ = 0; and, for the super-twisting law on both vehicles, the bound C on |ρ̇|, ρ = D̂_raw - D̂,
that its gains k₁ = 1.5 √C, k₂ = 1.1 C assume to be 0.01.  Seven runs of 30 s: 70 s of CPU,
compiling included (about 2 min on 2 free cores).

Run:  python examples/finite_time_study.py
"""

import argparse

import numpy as np

import nsvctl
from nsvctl.studies.scenario import Scenario, true_disturbance, winged_cone_scenario
from nsvctl.studies.study import simulate_cascade

T_SETTLED = 5.0


def loop_signals(response, base):
    return np.vstack(nsvctl.signals(response, *[f"{base}[{i}]" for i in range(3)]))


def observer_accuracy():
    print(
        "| φ | dt (s) | max \\|s_s\\| / \\|s_f\\| after 5 s | "
        "max \\|D̂ − D\\| / peak D, slow / fast |"
    )
    print("|---|---|---|---|")
    for phi, dt in ((0.01, 1e-3), (0.01, 5e-4), (0.005, 1e-3)):
        scenario = Scenario(dt=dt)
        r = simulate_cascade(scenario, "tuned", nsvctl.CascadeOptions(phi=phi))
        late = r.time >= T_SETTLED
        cells = [[], []]
        for tag, D in zip(("_s", "_f"), true_disturbance(r, scenario.vehicle)):
            s, dhat = loop_signals(r, f"s{tag}"), loop_signals(r, f"Dhat{tag}")
            cells[0].append(np.max(np.abs(s[:, late])))
            cells[1].append(
                np.max(np.abs(dhat - D)[:, late] / np.max(np.abs(D[:, late]), axis=1)[:, None])
            )
        print(
            f"| {phi} | {dt:g} | {cells[0][0]:.3g} / {cells[0][1]:.3g} | "
            f"{100 * cells[1][0]:.2f} % / {100 * cells[1][1]:.2f} % |"
        )


def saturation_deficits():
    r = simulate_cascade(Scenario(), "tuned", nsvctl.CascadeOptions())
    d_moment = np.vstack(nsvctl.signals(r, "l_ctrl", "m_ctrl", "n_ctrl")) - loop_signals(r, "v_M")
    d_rate = loop_signals(r, "omega_c") - loop_signals(r, "v_omega")
    saturated = np.abs(d_moment) > 1.0
    last = [float(r.time[np.nonzero(row)[0][-1]]) if row.any() else None for row in saturated]
    print(
        "max |Δu| of the fast loop (MN·m):",
        np.round(np.max(np.abs(d_moment), axis=1) / 1e6, 1),
        "(θ_f = 50 N·m); last saturated at t =",
        last,
        "s",
    )
    print(
        "max |Δu| of the slow loop (rad/s):",
        np.round(np.max(np.abs(d_rate), axis=1), 2),
        "(θ_s = 0.5 rad/s)",
    )


def paper_gains_raw_estimate():
    scenario = Scenario()
    r = simulate_cascade(scenario, "paper", nsvctl.CascadeOptions(phi=0.0))
    late = r.time >= T_SETTLED
    for tag, D in zip(("_s", "_f"), true_disturbance(r, scenario.vehicle)):
        peak = np.max(np.abs(D[:, late]), axis=1)
        raw = np.max(np.abs(loop_signals(r, f"Dhat_raw{tag}") - D)[:, late], axis=1) / peak
        filtered = np.max(np.abs(loop_signals(r, f"Dhat{tag}") - D)[:, late], axis=1) / peak
        print(
            f"`paper` gains, φ = 0, loop {tag[1]}: max |D̂_raw − D| / peak D =",
            np.round(raw, 1),
            "; filtered D̂:",
            np.round(filtered, 2),
        )


def super_twisting_rate_bound():
    print("| vehicle | loop | max \\|ρ̇\\| after 5 s | max \\|ρ̇\\| over 0-5 s |")
    print("|---|---|---|---|")
    for label, scenario in (("paper", Scenario()), ("winged cone", winged_cone_scenario())):
        r = simulate_cascade(scenario, "tuned", nsvctl.CascadeOptions(law="super_twisting"))
        rate_time = r.time[1:]
        for tag in ("_s", "_f"):
            rho = loop_signals(r, f"Dhat_raw{tag}") - loop_signals(r, f"Dhat{tag}")
            rate = np.abs(np.diff(rho, axis=1)) / np.diff(r.time)
            late = rate_time >= T_SETTLED
            print(
                f"| {label} | {tag[1]} | {np.max(rate[:, late]):.3g} | "
                f"{np.max(rate[:, ~late]):.3g} |"
            )


def main():
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    observer_accuracy()
    saturation_deficits()
    paper_gains_raw_estimate()
    super_twisting_rate_bound()


if __name__ == "__main__":
    main()
