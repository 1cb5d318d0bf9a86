"""TSM (tuned gains) against the two LQR baselines on the comparison scenarios.

Prints the linear models and the LQR designs the baselines rest on, runs
:func:`nsvctl.analysis.compare.compare` on the five scenarios of
:func:`nsvctl.analysis.compare.comparison_scenarios`, prints the table and writes
``comparison.csv``, ``comparison.json``, ``comparison.md`` and one overlay figure per scenario
(what ``nsvctl compare`` does, plus the design printout).

Run: ``python examples/compare_tsm_lqr.py [--T 30] [--t-skip 5] [--out compare-out]``.
"""

import argparse

from nsvctl.analysis.compare import compare, comparison_scenarios, format_table, save_comparison
from nsvctl.analysis.linear import linear_models
from nsvctl.analysis.lqr import BASELINES, design_lqr

parser = argparse.ArgumentParser(description="TSM against the LQR baselines")
parser.add_argument("--T", type=float, default=30.0, help="horizon (s)")
parser.add_argument("--t-skip", type=float, default=5.0, help="start of the late window (s)")
parser.add_argument("--out", default="compare-out", help="output folder")
parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
args = parser.parse_args()

for label, model in linear_models().items():
    print(
        f"{label}: eigenvalues {model.eigenvalues.round(4)}; controllability "
        f"{model.controllability}"
    )
for name, baseline in BASELINES.items():
    design = design_lqr(baseline.weights)
    print(
        f"{name}: {baseline.weights}, T_t = {baseline.tracking_time} s, fastest closed-loop "
        f"pole {abs(design.closed_loop_eigenvalues).max():.1f} rad/s"
    )

result = compare(comparison_scenarios(T=args.T), t_skip=args.t_skip, verbose=True)
print(format_table(result, markdown=False))
for path in save_comparison(result, args.out, figures=not args.no_figures):
    print("wrote", path)
