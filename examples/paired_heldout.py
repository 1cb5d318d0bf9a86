"""Two controllers paired case by case on the held-out cases they share (docs/tuning.md).

With two tuning folders of examples/fair_comparison.py (``--seeds``: one ``seed-<n>``
folder per seed), it pairs the best trial of every seed of A with that of every seed of B
on the held-out cases (the same cases for all: check), and prints the cases each loses
apart, the accuracy on the cases both fly (per-case ratio, Wilcoxon's signed-rank test and
its floor), a two-level bootstrap over seeds and cases of the difference of the mean
per-case values, and the floor of a rank test of A's seeds against B's.  Nothing is
simulated: it reads each folder's heldout.json.

With ``--starts FILE_A FILE_B`` (two tuning files) it flies instead the two starting
controllers of the files on their held-out cases and pairs those: the 95th-percentile TSM
tunings on the 2 m airframe all returned their start, so this is their result.

Run:  python examples/paired_heldout.py fair-wc-cg2-mean-seeds/tsm fair-wc-cg2-mean-seeds/lqr_aw
      python examples/paired_heldout.py --starts examples/tune_wc_tsm.toml examples/tune_wc_lqr_aw.toml --cg-aft 2.0 --save starts.json
"""

import argparse
from dataclasses import replace
import json

import numpy as np

from nsvctl.analysis.executors import task_executor
from nsvctl.analysis.paired import (
    lost_cases,
    paired_cases,
    paired_table,
    rank_test_floor,
    seed_case_bootstrap,
)
from nsvctl.analysis.tune import (
    Objective,
    TuningResult,
    controller_label,
    controller_of,
    evaluate_controller,
    load_tuning,
    seed_folders,
    start_parameters,
)


def seed_results(folder):
    """The TuningResults of a tune_seeds folder (or of one tuning folder), by seed."""
    return [TuningResult.load(path) for _, path in seed_folders(folder)]


def from_folders(folder_a, folder_b):
    results = [seed_results(folder_a), seed_results(folder_b)]
    held = {(r.heldout["cases"], r.heldout["seed"]) for group in results for r in group}
    if len(held) != 1:
        raise SystemExit(
            f"paired_heldout.py: error: the tunings were held out on different "
            f"cases {sorted(held)}; pairing needs the same"
        )
    objective = Objective(**results[0][0].definition["tune"]["objective"])
    values = [np.array([r.heldout["best"]["case_values"] for r in group]) for group in results]
    labels = [controller_label(group[0].definition) for group in results]
    rows = []
    for i, a in enumerate(values[0]):
        for j, b in enumerate(values[1]):
            rows.append(
                (
                    f"{labels[0]} seed {i} vs {labels[1]} seed {j}",
                    paired_cases(a, b, objective.failure_value),
                )
            )
    print(paired_table(rows))
    both = seed_case_bootstrap(values[0], values[1])
    one, two = rank_test_floor(len(values[0]), len(values[1]))
    means = [v.mean(axis=1) for v in values]
    print(
        f"\nMean per-case value over seeds and cases: {labels[0]} {values[0].mean():.4g}, "
        f"{labels[1]} {values[1].mean():.4g}; difference {both['estimate']:.4g}, 95 % "
        f"interval over seeds and cases {both['ci'][0]:.4g} to {both['ci'][1]:.4g}."
    )
    print(
        f"Per-seed means: {np.round(means[0], 4).tolist()} against "
        f"{np.round(means[1], 4).tolist()}; the smallest p a rank test of "
        f"{len(means[0])} against {len(means[1])} seeds can give: {one:.4f} one-sided, "
        f"{two:.4f} two-sided."
    )


def from_starts(file_a, file_b, cg_aft, workers, save=None):
    definitions = []
    for path in (file_a, file_b):
        d = load_tuning(path)
        if cg_aft is not None:
            d = replace(
                d, campaign=replace(d.campaign, scenario={**d.campaign.scenario, "cg_aft": cg_aft})
            )
        definitions.append(d)
    held = [(d.heldout_campaign.cases, d.heldout_campaign.seed) for d in definitions]
    if held[0] != held[1]:
        raise SystemExit(
            f"paired_heldout.py: error: the files hold out different cases "
            f"{held}; pairing needs the same"
        )
    values = []
    with task_executor("processes", workers) as run:
        for d in definitions:
            start = controller_of(d, start_parameters(d), "start")
            (rows,) = evaluate_controller(run, d.heldout_campaign, [start])
            values.append(d.objective.case_values(rows))
    labels = [controller_label(d.to_dict()) for d in definitions]
    failure = definitions[0].objective.failure_value
    r = paired_cases(*values, failure)
    print(paired_table([(f"{labels[0]} start vs {labels[1]} start", r)]))
    print(
        f"\nlost by {labels[0]}: {r['lost_a']}; by {labels[1]}: {r['lost_b']} "
        f"(case indices of the {r['cases']} held-out cases)"
    )
    own = [v[~lost_cases(v, failure)].mean() for v in values]
    print(
        f"Unpaired, each over the cases it flies: {labels[0]} {own[0]:.4g}, {labels[1]} "
        f"{own[1]:.4g} (ratio {own[0] / own[1]:.3g}); paired on the {r['shared']} shared "
        f"cases: {r['mean_a']:.4g} against {r['mean_b']:.4g}."
    )
    if save:
        with open(save, "w") as fh:
            json.dump(
                {
                    "labels": labels,
                    "failure_value": failure,
                    "heldout": list(held[0]),
                    "values": [v.tolist() for v in values],
                },
                fh,
            )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "paths",
        nargs=2,
        metavar="PATH",
        help="two tuning folders (or, with --starts, two tuning files)",
    )
    parser.add_argument(
        "--starts",
        action="store_true",
        help="fly the two files' starting controllers on their held-out cases",
    )
    parser.add_argument(
        "--cg-aft",
        type=float,
        default=None,
        metavar="M",
        help="with --starts: the winged cone's c.g. M metres aft",
    )
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument(
        "--save",
        default=None,
        metavar="JSON",
        help="with --starts: write the per-case values to this file",
    )
    args = parser.parse_args()
    if args.starts:
        from_starts(*args.paths, args.cg_aft, args.workers, args.save)
    else:
        from_folders(*args.paths)


if __name__ == "__main__":
    main()
