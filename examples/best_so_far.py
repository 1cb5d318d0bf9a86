"""Best-so-far curves of tunings over seeds: has each seed's best stopped improving?

For each tuning folder (a ``--seeds`` folder of examples/fair_comparison.py, one
``seed-<n>`` folder per seed, or one tuning folder) it prints, per seed, the tuner's
best objective after a quarter, half, three quarters and all of the budget, the trial
that found the final best, and the relative fall of the best over the last quarter of the
budget (:func:`nsvctl.analysis.tune.best_so_far`).  A seed has stopped improving within
its budget when that fall is below ``--stalled`` (default 1 %).  Nothing is simulated: it
reads each folder's summary.json.

Run:  python examples/best_so_far.py fair-wc-cg2-fair/tsm fair-wc-cg2-fair/lqr_aw
"""

import argparse
import glob
import math
import os

from nsvctl.analysis.tune import TuningResult, best_so_far, controller_label


def seed_folders(folder):
    """``[(seed label, folder)]`` of a tune_seeds folder, or the folder itself."""
    folders = sorted(
        glob.glob(os.path.join(folder, "seed-*")), key=lambda p: int(p.rsplit("-", 1)[1])
    )
    return [(os.path.basename(f)[len("seed-") :], f) for f in folders] or [("-", folder)]


def table(folders, stalled=0.01):
    """The Markdown table of the seeds of every folder."""
    lines = [
        "| controller | seed | trials | feasible trials | best after 25 / 50 / 75 / 100 % "
        "of the budget | final best found at trial | fall over the last quarter | "
        "stopped improving |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for folder in folders:
        for seed, path in seed_folders(folder):
            result = TuningResult.load(path)
            curve = best_so_far(result.history)
            n = curve["trials"]
            at = [curve["values"][max(0, math.ceil(n * q) - 1)] for q in (0.25, 0.5, 0.75, 1.0)]
            marks = [
                "" if curve["feasible"][max(0, math.ceil(n * q) - 1)] else "*"
                for q in (0.25, 0.5, 0.75, 1.0)
            ]
            fall = curve["tail_fall"]
            lines.append(
                f"| {controller_label(result.definition)} | {seed} | {n} | "
                f"{sum(bool(r['feasible']) for r in result.history)} | "
                + " / ".join(f"{v:.4g}{m}" for v, m in zip(at, marks))
                + f" | {curve['last_improvement']} | "
                + ("–" if math.isnan(fall) else f"{100 * fall:.1f} %")
                + " | "
                + ("–" if math.isnan(fall) else "yes" if fall < stalled else "no")
                + " |"
            )
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", help="tuning folders (with seed-* folders or not)")
    parser.add_argument(
        "--stalled",
        type=float,
        default=0.01,
        help="a fall below this share over the last quarter is a stop (default 0.01)",
    )
    args = parser.parse_args()
    if not 0 < args.stalled < 1:
        parser.error(f"--stalled={args.stalled}: must be in (0, 1)")
    for folder in args.folders:
        if not glob.glob(os.path.join(folder, "seed-*", "summary.json")) and not os.path.exists(
            os.path.join(folder, "summary.json")
        ):
            parser.error(f"{folder}: no summary.json there or in its seed-* folders")
    print(table(args.folders, args.stalled))
    print("\n(* the best at that point misses a constraint on the training cases)")


if __name__ == "__main__":
    main()
