"""``nsvctl compare``: the command line of the comparison of TSM with the LQR baselines.

It runs :mod:`nsvctl.analysis.compare`.
"""

import argparse
import os

from nsvctl.cli import add_time_options
from nsvctl.cli_options import (
    add_cg_option,
    add_figure_options,
    add_overwrite_option,
    add_progress_option,
    existing_outputs,
    result_code,
    show_progress,
)
from nsvctl.engine.choices import ENGINES
from nsvctl.studies.choices import DEFAULT_DT, DEFAULT_T, vehicle_names

from .choices import COMPARISON_SCENARIOS, CONTROLLERS

__all__ = ["add_cli"]


def add_cli(subparsers):
    """``nsvctl compare``: TSM against the LQR baselines on the comparison scenarios."""
    names = list(COMPARISON_SCENARIOS)
    p = subparsers.add_parser(
        "compare",
        help="compare TSM with the LQR baselines",
        description="Run the TSM cascade and the LQR baselines on the "
        "same scenarios; print the table, write CSV, JSON, Markdown "
        "and one figure per scenario.",
    )
    p.add_argument("--out", default="nsvctl-compare", help="output folder (default: %(default)s)")
    p.add_argument(
        "--scenarios",
        nargs="+",
        default=names,
        choices=names,
        help="scenarios to run (default: all)",
    )
    p.add_argument(
        "--controllers",
        nargs="+",
        default=list(CONTROLLERS),
        choices=CONTROLLERS,
        help="controllers to run (default: all)",
    )
    p.add_argument(
        "--vehicle",
        default="paper",
        choices=vehicle_names(),
        help="vehicle model: the paper's light model, or the winged cone flown by "
        "its surfaces (default: %(default)s)",
    )
    add_cg_option(p)
    p.add_argument(
        "--gains",
        nargs="+",
        default=[],
        type=_gains_file_option,
        metavar="FILE",
        help="gains files (.json, written by nsvctl tune): one more controller each "
        "(TSM rows labelled tsm_<name>, LQR rows <name>)",
    )
    add_time_options(p, DEFAULT_T, DEFAULT_DT, t_skip=5.0)
    p.add_argument(
        "--engine",
        default=None,
        choices=ENGINES,
        help="simulation engine (default: auto, compiled)",
    )
    add_figure_options(p)
    add_progress_option(p)
    add_overwrite_option(p)
    p.set_defaults(func=_main)


def _gains_file_option(text):
    """``--gains FILE``: read and checked where it enters."""
    from nsvctl.files.gains_file import load_gains

    try:
        return load_gains(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(" ".join(str(exc).split())) from None


def _main(args):
    from nsvctl.files.outputs import output_folder
    from .compare import (
        comparison_scenarios,
        compare,
        format_table,
        save_comparison,
        _controller_name,
    )

    if args.t_skip >= args.T:
        raise ValueError(
            f"--t-skip={args.t_skip!r}: must be < --T={args.T!r} (the late-error "
            "window starts at t_skip)"
        )
    scenarios = {
        k: v
        for k, v in comparison_scenarios(args.T, args.dt, args.vehicle, args.cg_aft).items()
        if k in args.scenarios
    }
    controllers = list(args.controllers) + list(args.gains)
    names = [_controller_name(c) for c in controllers]
    if len(set(names)) < len(names):
        raise ValueError(
            f"--gains: two controllers named alike {names}: rename a gains file's \"name\""
        )
    with output_folder(args.out, "nsvctl compare", existing=existing_outputs(args)):
        result = compare(
            scenarios,
            controllers,
            engine=args.engine,
            t_skip=args.t_skip,
            progress=show_progress(args),
        )
        print(format_table(result, markdown=False))
        save_comparison(result, args.out, figures=not args.no_figures, formats=args.formats)
    print(f"\nwrote {os.path.abspath(args.out)}")
    return result_code(
        "compare", sum(row["finite"] for row in result.rows), len(result.rows), "run"
    )
