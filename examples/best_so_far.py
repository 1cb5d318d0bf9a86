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
import math

from nsvctl.analysis.tune import (
    TuningResult,
    best_so_far,
    budget_index,
    controller_label,
    seed_folders,
)

QUARTERS = (0.25, 0.5, 0.75, 1.0)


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
            at = [budget_index(n, q) for q in QUARTERS]
            fall = curve["tail_fall"]
            lines.append(
                f"| {controller_label(result.definition)} | {'-' if seed is None else seed} | {n} | "
                f"{sum(bool(r['feasible']) for r in result.history)} | "
                + " / ".join(
                    f"{curve['values'][i]:.4g}{'' if curve['feasible'][i] else '*'}" for i in at
                )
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
    try:
        for folder in args.folders:
            seed_folders(folder)  # each seed's tuning is there, before any is read
        text = table(args.folders, args.stalled)
    except (ValueError, OSError) as exc:
        parser.error(str(exc))
    print(text)
    print("\n(* the best at that point misses a constraint on the training cases)")


if __name__ == "__main__":
    main()
