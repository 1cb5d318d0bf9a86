"""``nsvctl paper``: the command line of the paper's §5 study.

It runs :func:`nsvctl.studies.paper.run_paper`.
"""

import argparse

from ..cli import add_time_options, option_type
from ..cli_options import (
    add_cg_option,
    add_figure_options,
    add_overwrite_option,
    add_progress_option,
    existing_outputs,
    result_code,
    show_progress,
)
from ..blocks.params import GAIN_SETS, DELTA_READINGS
from ..engine.choices import ENGINES
from ..engine.methods import DEFAULT_METHOD, METHODS
from ..extras import require
from ..validate import check_integer
from .choices import DEFAULT_DT, DEFAULT_T, vehicle_names

__all__ = ["add_cli"]


def add_cli(subparsers):
    """``nsvctl paper``: run the §5 scenario with its figures.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The command line's subcommands.
    """
    p = subparsers.add_parser("paper", help="run the paper's §5 scenario and write its Figures 1-3")
    p.add_argument("--out", default="nsvctl-paper", help="output folder (default: %(default)s)")
    p.add_argument(
        "--gains",
        nargs="+",
        default=["tuned", "paper"],
        type=_gains_option,
        metavar="GAINS",
        help=f"gain sets {sorted(GAIN_SETS)} or gains files "
        "(.json, written by nsvctl tune) to run (default: %(default)s)",
    )
    p.add_argument(
        "--delta",
        nargs="+",
        default=list(DELTA_READINGS),
        choices=DELTA_READINGS,
        help="readings of Δ in the auxiliary system, docs/reading.md (default: %(default)s)",
    )
    p.add_argument(
        "--vehicle",
        default="paper",
        choices=vehicle_names(),
        help="vehicle model: the paper's light model, or the winged cone flown by "
        "its surfaces, docs/winged_cone.md (default: %(default)s)",
    )
    add_cg_option(p)
    add_time_options(p, DEFAULT_T, DEFAULT_DT, t_skip=5.0)
    p.add_argument(
        "--method",
        default=DEFAULT_METHOD,
        choices=METHODS,
        help="fixed-step integrator (default: %(default)s)",
    )
    p.add_argument(
        "--engine",
        default=None,
        choices=ENGINES,
        help="simulation engine (default: auto, the compiled loop)",
    )
    p.add_argument(
        "--record-every",
        type=option_type(check_integer, int, minimum=1),
        default=1,
        metavar="N",
        help="keep every N-th time point of the results (default: %(default)s; "
        "the metrics use every step)",
    )
    add_figure_options(p)
    p.add_argument(
        "--csv",
        action="store_true",
        help="also write timeseries.csv per configuration (for spreadsheets)",
    )
    add_progress_option(p)
    add_overwrite_option(p)
    p.set_defaults(func=_main)


def _gains_option(text):
    """``--gains``: a gain-set name, or a gains file (read and checked here)."""
    from ..files.gains_file import resolve_gains

    try:
        resolve_gains(text, "tsm")
    except ValueError as exc:
        raise argparse.ArgumentTypeError(" ".join(str(exc).split())) from None
    return text


def _main(args):
    from ..files.outputs import output_folder
    from .paper import run_paper
    from .scenario import Scenario

    scenario = Scenario(
        vehicle_model=args.vehicle, dt=args.dt, T=args.T, method=args.method, cg_aft=args.cg_aft
    )
    require("pyarrow.parquet", "writing timeseries.parquet")  # before the folder is claimed
    with output_folder(args.out, "nsvctl paper", existing=existing_outputs(args)):
        results = run_paper(
            args.out,
            args.gains,
            args.delta,
            scenario,
            engine=args.engine,
            figures=not args.no_figures,
            progress=show_progress(args),
            t_skip=args.t_skip,
            formats=args.formats,
            csv=args.csv,
            record_every=args.record_every,
        )
    return result_code("paper", len(results), len(args.gains) * len(args.delta))
