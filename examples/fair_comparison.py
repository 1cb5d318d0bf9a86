"""The fair comparison of docs/tuning.md: each controller tuned alike, then compared alike.

TSM, LQR and LQR with anti-windup, each tuned with the same objective and the same budget
(examples/tune_*.toml), then compared on the same held-out cases, on the paper's plant
(examples/tune_{tsm,lqr,lqr_aw}.toml) or on the winged cone flown by its surfaces
(examples/tune_wc_{tsm,lqr,lqr_aw,st}.toml).

    python examples/fair_comparison.py [--vehicle {paper,winged-cone}] [--out fair] [--workers 2]
                                       [--seeds 0 1 2 3] [--controllers tsm lqr lqr_aw st]
                                       [--servo60] [--cg-aft 2.0] [--statistic mean]
                                       [--resample-cases] [--trials-per-parameter 12]
                                       [--constraint-margin 0.9]

Rerunning on the same --out continues (or just reloads) the tunings.  With --seeds,
each controller is tuned once per sampler seed (the same training and held-out cases) and
the controllers are compared over the seeds (mean, spread, confidence intervals).
--servo60 flies the winged cone's 60 °/s servos (examples/tune_wc_*_servo60.toml: tsm, st,
lqr_aw); --cg-aft moves the winged cone's centre of gravity that far behind the moment
reference point in every tuning (2.0 m: unstable in yaw everywhere and in pitch over most of
the tuning envelope, docs/winged_cone.md, "Where the airframe is statically unstable");
--statistic replaces the objective's statistic over the cases; --constraint-margin M trains
under every constraint's limit times M (tune.constraint_margin) and checks the held-out cases
against the limits themselves.
"""

import argparse
from dataclasses import replace
import os
import sys

import optuna

from nsvctl.analysis.tune import (
    STATISTICS,
    controller_label,
    heldout_table,
    load_tuning,
    parameter_table,
    seed_summary,
    seed_table,
    tune,
    tune_seeds,
)

HERE = os.path.dirname(os.path.abspath(__file__))
FILES = {"paper": "tune_{}.toml", "winged-cone": "tune_wc_{}.toml"}  # by --vehicle
SERVO60_FILES = "tune_wc_{}_servo60.toml"


def tuning_file(controller, vehicle, servo60):
    """The tuning file of ``controller`` (a file name's key: tsm, lqr, lqr_aw, st)."""
    path = os.path.join(HERE, (SERVO60_FILES if servo60 else FILES[vehicle]).format(controller))
    if not os.path.exists(path):
        raise SystemExit(
            f"fair_comparison.py: error: --controllers {controller}: there is no "
            f"{os.path.basename(path)} in {HERE}"
        )
    return path


def definitions(
    controllers,
    vehicle="paper",
    servo60=False,
    cg_aft=None,
    statistic=None,
    trials_per_parameter=None,
    constraint_margin=None,
):
    """``{controller: TuningDefinition}`` of the comparison: each controller's tuning file,
    with the c.g. moved, the objective's statistic replaced, the budget scaled with the
    number of tuned parameters (``trials_per_parameter`` trials each) and the training
    limits multiplied by ``constraint_margin`` when given (each checked by the
    definition's rules: a bad value raises ValueError naming it)."""
    out = {}
    for controller in controllers:
        definition = load_tuning(tuning_file(controller, vehicle, servo60))
        if cg_aft is not None:  # the campaign checks the value (Scenario's rule)
            campaign = definition.campaign
            definition = replace(
                definition,
                campaign=replace(campaign, scenario={**campaign.scenario, "cg_aft": cg_aft}),
            )
        if statistic is not None:
            definition = replace(
                definition, objective=replace(definition.objective, statistic=statistic)
            )
        if trials_per_parameter is not None:
            definition = replace(
                definition, trials=trials_per_parameter * len(definition.parameters)
            )
        if constraint_margin is not None:
            definition = replace(definition, constraint_margin=constraint_margin)
        out[controller] = definition
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--vehicle",
        choices=tuple(FILES),
        default="paper",
        help="the plant the tunings fly (default: paper)",
    )
    parser.add_argument("--out", default="fair")
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        default=None,
        help="sampler seeds: one tuning per seed and controller",
    )
    parser.add_argument(
        "--controllers",
        nargs="+",
        default=("tsm", "lqr", "lqr_aw"),
        help="the tuning files' keys (default: tsm lqr lqr_aw; st is the "
        "super-twisting law, winged cone only)",
    )
    parser.add_argument(
        "--servo60",
        action="store_true",
        help="the winged cone's 60 °/s servos (tune_wc_*_servo60.toml)",
    )
    parser.add_argument(
        "--cg-aft",
        type=float,
        default=None,
        metavar="M",
        help="the winged cone's centre of gravity M metres behind the moment reference point",
    )
    parser.add_argument(
        "--resample-cases",
        action="store_true",
        help="with --seeds: each seed draws its own training cases (tune.resample_cases)",
    )
    parser.add_argument(
        "--trials-per-parameter",
        type=int,
        default=None,
        metavar="N",
        help="budget N trials per tuned parameter instead of the files' "
        "trials (TSM's 9 parameters get 9 N, LQR-AW's 4 get 4 N)",
    )
    parser.add_argument(
        "--statistic",
        choices=STATISTICS,
        default=None,
        help="replace the files' objective statistic (e.g. mean, where the "
        "quantile is flat because every trial loses a few cases)",
    )
    parser.add_argument(
        "--constraint-margin",
        type=float,
        default=None,
        metavar="M",
        help="train under every constraint's limit times M, 0 < M <= 1 "
        "(tune.constraint_margin); the held-out check uses the limits themselves",
    )
    args = parser.parse_args()
    if (args.servo60 or args.cg_aft is not None) and args.vehicle != "winged-cone":
        parser.error("--servo60 and --cg-aft need --vehicle winged-cone")
    if args.trials_per_parameter is not None and args.trials_per_parameter < 1:
        parser.error(f"--trials-per-parameter={args.trials_per_parameter}: must be >= 1")
    if args.resample_cases and not args.seeds:
        parser.error("--resample-cases needs --seeds")
    optuna.logging.set_verbosity(optuna.logging.WARNING)  # one line per trial otherwise
    try:
        chosen = definitions(
            args.controllers,
            args.vehicle,
            args.servo60,
            args.cg_aft,
            args.statistic,
            args.trials_per_parameter,
            args.constraint_margin,
        )
    except ValueError as exc:  # the definition's one-line message, naming the value
        parser.error(str(exc))
    seeds = len(args.seeds) if args.seeds else 1
    print(
        f"{len(chosen) * seeds} tuning(s), each minutes to tens of minutes (docs/tuning.md "
        "gives the measured times); outputs in " + args.out,
        file=sys.stderr,
    )
    for controller, definition in chosen.items():
        print(
            f"  {controller_label(definition.to_dict())}: {definition.trials} trials of "
            f"{definition.campaign.cases} cases, {definition.heldout_cases} held out, "
            f"x {seeds} seed(s)",
            file=sys.stderr,
        )
    progress = sys.stderr.isatty()  # a bar per tuning, not in a redirected log
    results = []
    for controller, definition in chosen.items():
        folder = os.path.join(args.out, controller)
        if args.seeds:
            results.append(
                tune_seeds(
                    replace(
                        definition, seeds=tuple(args.seeds), resample_cases=args.resample_cases
                    ),
                    folder,
                    workers=args.workers,
                    progress=progress,
                )
            )
        else:
            results.append(tune(definition, folder, workers=args.workers, progress=progress))
    if args.seeds:
        print(seed_table([seed_summary(r) for r in results]))
        return
    print(heldout_table(results))
    for result in results:
        print(f"\n{controller_label(result.definition)}:\n{parameter_table(result)}")


if __name__ == "__main__":
    main()
