"""Command-line options that several ``nsvctl`` subcommands share, spelled once."""

import sys

from .plotting import FORMATS

__all__ = ["add_figure_options", "add_progress_option", "show_progress"]


def add_figure_options(parser):
    """``--no-figures`` and ``--format FMT [FMT ...]`` (stored as ``formats``)."""
    parser.add_argument("--no-figures", action="store_true", help="skip the figures")
    parser.add_argument("--format", nargs="+", default=["png"], choices=FORMATS, dest="formats",
                        help="figure formats (default: %(default)s)")


def add_progress_option(parser):
    """``--no-progress``; read it with :func:`show_progress`."""
    parser.add_argument("--no-progress", action="store_true",
                        help="no progress bar (default: shown when stderr is a terminal)")


def show_progress(args):
    """Whether to show progress: stderr is a terminal and ``--no-progress`` was not given."""
    return not args.no_progress and sys.stderr.isatty()
