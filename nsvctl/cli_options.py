"""Command-line options that several ``nsvctl`` subcommands share, spelled once."""

import sys

from .cli import RESULT_FAILED, option_type
from .studies.choices import FORMATS

__all__ = [
    "add_figure_options",
    "add_progress_option",
    "show_progress",
    "add_cg_option",
    "add_overwrite_option",
    "existing_outputs",
    "result_code",
]


def add_figure_options(parser):
    """``--no-figures`` and ``--format FMT [FMT ...]`` (stored as ``formats``)."""
    parser.add_argument("--no-figures", action="store_true", help="skip the figures")
    parser.add_argument(
        "--format",
        nargs="+",
        default=["png"],
        choices=FORMATS,
        dest="formats",
        help="figure formats (default: %(default)s)",
    )


def add_progress_option(parser):
    """``--no-progress``; read it with :func:`show_progress`."""
    parser.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress bar (default: shown when stderr is a terminal)",
    )


def show_progress(args):
    """Whether to show progress: stderr is a terminal and ``--no-progress`` was not given."""
    return not args.no_progress and sys.stderr.isatty()


def add_cg_option(parser):
    """``--cg-aft METRES`` (inside the vehicle, default 0; stored as ``cg_aft``): the winged
    cone's c.g. behind its aerodynamic moment reference point (:attr:`nsvctl.WingedCone.cg_aft`,
    the same rule: :func:`nsvctl.vehicles.winged_cone.check_cg_aft`)."""
    parser.add_argument(
        "--cg-aft",
        type=_cg_aft,
        default=0.0,
        metavar="METRES",
        help="winged cone: c.g. this far behind the aerodynamic moment "
        "reference point; 4.4668 is the public simulations' statically "
        "unstable airframe, docs/winged_cone.md (default: %(default)s, the "
        "moments about the reference point)",
    )


def _cg_aft(text):
    """``--cg-aft``: the rule of :func:`nsvctl.vehicles.winged_cone.check_cg_aft`, whose
    module (numba, scipy) loads only when the option is given."""
    from .vehicles.winged_cone import check_cg_aft

    return option_type(check_cg_aft)(text)


def add_overwrite_option(parser):
    """``--overwrite``: replace this command's earlier outputs in ``--out``
    (:func:`nsvctl.files.outputs.output_folder`); read it with :func:`existing_outputs`."""
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace this command's earlier outputs in --out (default: refuse "
        "them; a folder holding anything else is always refused)",
    )


def existing_outputs(args):
    """``existing`` of :func:`nsvctl.files.outputs.output_folder` for ``--overwrite``."""
    return "replace" if args.overwrite else "refuse"


def result_code(command, finished, total, what="configuration", how="diverged"):
    """The exit code of a command that ran ``total`` configurations: 0 if any finished,
    else :data:`nsvctl.cli.RESULT_FAILED`, with one line on stderr saying so
    (``nsvctl paper: no configuration finished (all 4 diverged): exit code 1``)."""
    if finished:
        return 0
    print(
        f"nsvctl {command}: no {what} finished (all {total} {how}): exit code {RESULT_FAILED}",
        file=sys.stderr,
    )
    return RESULT_FAILED
