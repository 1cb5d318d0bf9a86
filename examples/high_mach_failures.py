"""Where TSM loses on the 2 m airframe: a few held-out cases flown and diagnosed.

Flies the `tuned` TSM gains (the start of examples/tune_wc_tsm.toml, which its four
95th-percentile tunings all returned) on held-out cases of that file with the c.g. 2.0 m
aft, and prints per case its flight condition and uncertainty, the open-loop unstable
poles of the nominal airframe trimmed there (all modes, and the pitch (α, q) block), when it
diverged, and up to then the share of the run each moment command spent saturated and the
surfaces at their position and their rate limits: which of moment saturation, the surfaces'
limits or an unstable pole beyond the loop's bandwidth (the fast observer's K_f = 200 1/s, B_f = 10 1/s) fails first
(docs/winged_cone.md, "Where TSM loses").  About 15 s of CPU for three cases.

With ``--figures DIR`` it also draws, for the first lost and the first flown of the cases,
one figure per failure mode into DIR: the moment commands against their saturation
(``wc_failure_moments.png``), the surfaces' positions and rates against their limits
(``wc_failure_surfaces.png``) and the observers' D̂ against the true D
(``wc_failure_observer.png``), each the figure of nsvctl.studies.figures for one run, the
lost case on the left (or above), the flown one on the right (or below).

With ``--scheduled`` each case's controller is designed at the case's own flight condition
(the TSM's light model, an LQR's trim and gains: the point of a schedule on Mach and
altitude) instead of the tuning's one design condition (Mach 8.29, 30 km); ``--controller
lqr_aw`` flies LQR with anti-windup (its start weights) instead of TSM.

Run:  python examples/high_mach_failures.py [--cases 8 14 3] [--figures docs/img]
      python examples/high_mach_failures.py --scheduled --cases 8 14 20
"""

import argparse
from dataclasses import replace
import os

import numpy as np

from nsvctl import SimulationDiverged
from nsvctl.analysis.campaign import case_parameters, configure_case
from nsvctl.analysis.compare import run_metrics, simulate_controller
from nsvctl.analysis.linear import linearize_trim
from nsvctl.analysis.lqr import BASELINES
from nsvctl.analysis.paired import lost_cases
from nsvctl.analysis.trim import trim_winged_cone
from nsvctl.analysis.tune import load_tuning
from nsvctl.studies.figures import disturbance_figure, moment_figure, surface_figure
from nsvctl.studies.plotting import InlineFigure, save_figure

HERE = os.path.dirname(os.path.abspath(__file__))


def fly(campaign, index, controller="tsm", scheduled=False):
    """One held-out case flown by ``controller`` (``"tsm"``: the `tuned` gains; or a key of
    nsvctl.analysis.lqr.BASELINES), designed at the tuning's one design condition or, with
    ``scheduled``, at the case's own flight condition: its parameters, scenario, options,
    the open-loop max Re λ (all modes, pitch block), the response (up to 0.3 s before the
    divergence if it diverged) and the divergence time (None if it flies)."""
    parameters, _ = case_parameters(campaign, index)
    scenario, options, _, _ = configure_case(campaign, parameters)
    if scheduled:  # the design a schedule on Mach and altitude would give at this point
        scenario = scenario.replace(
            design_mach=parameters["mach"], design_altitude_km=parameters["altitude_km"]
        )
    nominal = scenario.vehicle.replace(eps_F=0.0, eps_M=0.0, eps_S=0.0)
    A = linearize_trim(trim_winged_cone(nominal)).A
    poles = (
        np.linalg.eigvals(A).real.max(),
        np.linalg.eigvals(A[np.ix_([0, 4], [0, 4])]).real.max(),
    )
    try:
        response, diverged = simulate_controller(controller, scenario, options), None
    except SimulationDiverged as exc:  # fly again to just before the divergence
        diverged = exc.t
        response = simulate_controller(
            controller, scenario.replace(T=max(exc.t - 0.3, 1.0)), options
        )
    T = float(response.time[-1])
    metrics = run_metrics(
        response,
        options.moment_limits,
        t_skip=min(5.0, T / 2),
        actuators=scenario.vehicle.actuators,
    )
    return dict(
        index=index,
        parameters=parameters,
        scenario=scenario,
        options=options,
        poles=poles,
        response=response,
        diverged=diverged,
        metrics=metrics,
    )


def case_value(run, failure_value):
    """The tuning objective's per-case value: RMS α + β + μ after 5 s (°), the failure value
    for a diverged run."""
    if run["diverged"] is not None:
        return failure_value
    return sum(run["metrics"][f"{a}_rms_deg"] for a in ("alpha", "beta", "mu"))


def table_row(run, failure_value):
    """The markdown row of one flown case."""
    parameters, m = run["parameters"], run["metrics"]
    sat = " / ".join(f"{100 * m[f'{a}_sat_fraction']:.0f}" for a in ("l_ctrl", "m_ctrl", "n_ctrl"))
    diverged = run["diverged"]
    error = "–" if diverged is not None else f"{case_value(run, failure_value):.3g}"
    return (
        f"| {run['index']} | {parameters['mach']:.2f} | {parameters['altitude_km']:.1f} | "
        f"{parameters['eps_F']:+.2f} / {parameters['eps_M']:+.2f} / "
        f"{parameters['eps_S']:+.2f} | {run['poles'][0]:+.2f} / {run['poles'][1]:+.2f} | "
        f"{'flies' if diverged is None else f'{diverged:.2f} s'} | {error} | {sat} | "
        f"{100 * m['position_limit_fraction']:.0f} / {100 * m['rate_limit_fraction']:.0f} |"
    )


def case_label(run):
    p = run["parameters"]
    fate = (
        "flies"
        if run["diverged"] is None
        else f"lost: diverges at {run['diverged']:.2f} s, drawn to {run['response'].time[-1]:.2f} s"
    )
    return f"case {run['index']}, Mach {p['mach']:.2f}, {p['altitude_km']:.1f} km ({fate})"


# per figure: file, axes per case (rows, columns), size (in), cases one above the other
# (else side by side), what it shows, how one case is drawn
_FIGURES = (
    (
        "wc_failure_moments",
        (3, 1),
        (12, 5.6),
        False,
        "Moment commands against their saturation (yaw: bottom row)",
        lambda run, ax: moment_figure(
            run["response"], ax=ax, moment_limits=run["options"].moment_limits
        ),
    ),
    (
        "wc_failure_surfaces",
        (3, 2),
        (15, 5.6),
        False,
        "Surface positions and rates against their limits",
        lambda run, ax: surface_figure(
            run["response"], ax=ax, limits=run["scenario"].vehicle.actuators
        ),
    ),
    (
        "wc_failure_observer",
        (3, 4),
        (13, 12),
        True,
        "Observers: D̂ against the true D (slow loop °/s, fast loop °/s²) and their errors",
        lambda run, ax: disturbance_figure(run["response"], ax=ax),
    ),
)


def case_axes(fig, shape, stacked):
    """Two blocks of ``shape`` axes (one per case, x shared within a block), one above the
    other or side by side, with a gap for each block's heading."""
    rows, columns = shape
    grid = (
        fig.add_gridspec(
            2 * rows + 1,
            columns,
            height_ratios=[1] * rows + [0.45] + [1] * rows,
            hspace=0.35,
            wspace=0.32,
        )
        if stacked
        else fig.add_gridspec(
            rows,
            2 * columns + 1,
            width_ratios=[1] * columns + [0.12] + [1] * columns,
            hspace=0.35,
            wspace=0.38,
        )
    )
    blocks = []
    for k in range(2):
        first, axes = None, np.empty(shape, dtype=object)
        for i in range(rows):
            for j in range(columns):
                cell = grid[i + k * (rows + 1), j] if stacked else grid[i, j + k * (columns + 1)]
                axes[i, j] = first = fig.add_subplot(cell, sharex=first)
        blocks.append(axes)
    return blocks


def failure_figures(lost, flown, folder):
    """The three failure-mode figures of a lost and a flown run, saved into ``folder``;
    returns the paths."""
    paths = []
    for name, shape, size, stacked, what, draw in _FIGURES:
        fig = InlineFigure(figsize=size)
        fig.subplots_adjust(left=0.06, right=0.985, bottom=0.07, top=0.9 if not stacked else 0.93)
        for axes, run in zip(case_axes(fig, shape, stacked), (lost, flown)):
            draw(run, axes)
            axes[0, 0].text(
                0.0,
                1.18,
                case_label(run),
                transform=axes[0, 0].transAxes,
                fontsize=9,
                fontweight="bold",
                ha="left",
                va="bottom",
            )
        fig.suptitle(f"{what}: the tuned TSM gains, c.g. 2 m aft", fontsize=10, y=0.995)
        paths += save_figure(fig, os.path.join(folder, name), dpi=100)  # small PNGs for the docs
    return paths


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--cases",
        type=int,
        nargs="+",
        default=(8, 14, 3),
        help="held-out case indices (default: two lost ones and a flown one)",
    )
    parser.add_argument("--cg-aft", type=float, default=2.0, metavar="M")
    parser.add_argument(
        "--controller",
        default="tsm",
        choices=("tsm", *BASELINES),
        help="tsm (the `tuned` gains, default) or an LQR baseline's start",
    )
    parser.add_argument(
        "--scheduled",
        action="store_true",
        help="design each case's controller at its own flight condition (the "
        "point of a schedule on Mach and altitude) instead of the "
        "tuning's one design condition",
    )
    parser.add_argument(
        "--figures",
        metavar="DIR",
        help="draw the failure-mode figures of the first lost and the first flown case into DIR",
    )
    args = parser.parse_args()
    definition = load_tuning(os.path.join(HERE, "tune_wc_tsm.toml"))
    campaign = replace(
        definition.campaign, scenario={**definition.campaign.scenario, "cg_aft": args.cg_aft}
    )
    held_out = replace(definition, campaign=campaign).heldout_campaign
    print(
        "| case | Mach | h (km) | ε_F / ε_M / ε_S | open-loop max Re λ: all / pitch (1/s) | "
        "diverged | RMS α + β + μ after 5 s (°) | moment command saturated l / m / n (% of "
        "the run) | surfaces at their position / rate limit (% of the run) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    failure = definition.objective.failure_value
    runs = []
    for index in args.cases:
        runs.append(fly(held_out, index, args.controller, args.scheduled))
        print(table_row(runs[-1], failure), flush=True)
    values = np.array([case_value(r, failure) for r in runs])
    lost = np.asarray(args.cases)[lost_cases(values, failure)]
    print(
        f"\nlost (diverged, or RMS α + β + μ ≥ {failure:g}°): {len(lost)} of {len(runs)} "
        f"cases: {lost.tolist()}"
    )
    if args.figures:
        lost = [r for r in runs if r["diverged"] is not None]
        flown = [r for r in runs if r["diverged"] is None]
        if not (lost and flown):
            parser.error("--figures needs at least one lost and one flown case among --cases")
        for path in failure_figures(lost[0], flown[0], args.figures):
            print(f"wrote {path}")


if __name__ == "__main__":
    main()
