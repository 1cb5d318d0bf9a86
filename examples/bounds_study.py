"""Lemma-1 finite-time bounds against simulation: the §5 scenario and a generic §3 loop.

Runs, with exact sign() (phi = 0) and the unfiltered D̂ (tau_d = 0, the only
setting in which (22) → (23) holds, see ``docs/bounds.md``):

1. the §5 NSV scenario with both observers started off their surface
   (``nsvctl.analysis.bounds.simulate_observer_transient``), for the two Δω readings
   of (31), and once more with the default D̂ filter (tau_d = 0.02 s) to show
   what the filter does to the s bounds;
2. :func:`nsvctl.tsm_loop` on a 3-state nonlinear system with a model error,
   an additive disturbance and input saturation.

For each it prints the Markdown table of ``nsvctl.analysis.bounds.check_bounds`` and
writes the plot of V(t) against the envelopes::

    python examples/bounds_study.py --out docs/img          # the figures of docs/bounds.md
    python examples/bounds_study.py --T 1.0                 # quick

The §5 loops run compiled (the first run compiles them, tens of seconds, then
they are cached on disk); ``--engine blocks`` runs python-control's evaluation,
a few ms per step.
"""

import argparse
import os

import numpy as np

import nsvctl
from nsvctl.studies.scenario import Scenario
from nsvctl.analysis import bounds

# ẋ = F(x) + G(x) u + D with D = ΔF(x) + d(t): three states, cubic and bilinear couplings.
F = lambda x: np.array([x[1] - x[0] ** 3 / 3, x[2] - np.sin(x[0]), -0.5 * x[2] + x[0] * x[1]])  # noqa: E731
G = lambda x: (
    np.eye(3)
    + 0.2
    * np.array(
        [
            [0.0, np.sin(x[2]), 0.0],  # noqa: E731
            [0.0, 0.0, np.cos(x[0])],
            [0.1, 0.0, 0.0],
        ]
    )
)
PLANT_F = lambda x: F(x) + np.array([0.1 * x[1], -0.1 * x[0], 0.05 * x[2] ** 2])  # noqa: E731
GAINS = nsvctl.LoopGains.from_values(K=10, Lambda=1.0, Gamma=1.0, M=5, W=1.0, theta=0.5, B=2, L=1.0)
LIMITS = nsvctl.SaturationLimits((3.0, 2.0, 2.0), (-3.0, -2.0, -2.0))


def generic_loop_report(T, dt=1e-3):
    """Simulate the 3-state loop from x(0) = (0.8, -0.4, 0.3), σ(0) = ±0.3, and check it."""
    loop = nsvctl.tsm_loop(3, F, G, GAINS, LIMITS, plant_F=PLANT_F, phi=0.0, tau_d=0.0)
    t = nsvctl.time_grid(T, dt)
    yd = np.vstack([0.5 * np.sin(t), np.zeros_like(t), 0.3 * np.cos(0.5 * t)])
    dyd = np.vstack([0.5 * np.cos(t), np.zeros_like(t), -0.15 * np.sin(0.5 * t)])
    d = np.vstack([0.2 * np.sin(t), np.full_like(t, 0.1), 0.15 * np.cos(2 * t)])
    x0 = dict(zip(["x[0]", "x[1]", "x[2]"], (0.8, -0.4, 0.3)))
    x0.update({"z[0]": 1.1, "z[1]": -0.7, "z[2]": 0.6})
    response = nsvctl.simulate(
        loop, t, np.vstack([yd, dyd, d]), nsvctl.initial_state(loop, x0), method="euler"
    )
    return bounds.check_bounds(bounds.tsm_loop_signals(response, GAINS, F, G, 3, plant_F=PLANT_F))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="bounds-study", help="folder for the PNGs")
    parser.add_argument("--T", type=float, default=3.0, help="horizon (s)")
    parser.add_argument("--engine", default="auto", choices=bounds.ENGINES)
    args = parser.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    scenario = Scenario(T=args.T)
    cases = [
        ("paper_measured", dict(tau_d=0.0, delta="measured")),
        ("paper_saturation", dict(tau_d=0.0, delta="saturation")),
        ("paper_saturation_filtered", dict(tau_d=0.02, delta="saturation")),
    ]
    violations = 0
    for name, change in cases:
        options = nsvctl.CascadeOptions(phi=0.0, **change)
        response = bounds.simulate_observer_transient(
            scenario, "tuned", options, engine=args.engine
        )
        report = bounds.check_cascade(response, "tuned", options, scenario.vehicle)
        print(
            f"\n### §5 scenario, tuned gains, phi = 0, tau_d = {options.tau_d:g} s, "
            f"Δ reading '{options.delta}', T = {args.T:g} s\n"
        )
        print(report.to_markdown())
        report.plot(os.path.join(args.out, f"bounds_{name}.png"))
        violations += len(report.violations)
    report = generic_loop_report(args.T)
    print(f"\n### generic §3 loop (3 states), phi = 0, tau_d = 0, T = {args.T:g} s\n")
    print(report.to_markdown())
    report.plot(os.path.join(args.out, "bounds_generic.png"))
    violations += len(report.violations)
    print(
        f"\nwrote the figures to {args.out}/; rows whose assumptions held but whose V "
        f"exceeded the bound: {violations}"
    )


if __name__ == "__main__":
    main()
