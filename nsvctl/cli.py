"""The ``nsvctl`` command line.

The command line sits on top of every other layer: nothing below it imports it.
Each subcommand is a module listed in :data:`COMMAND_MODULES`, named ``*_cli`` beside
the code it runs (``nsvctl.studies.paper_cli`` runs ``nsvctl.studies.paper``), that
defines ``add_cli(subparsers)``, which adds its parser and sets ``func`` (called with
the parsed arguments; returns an exit code).

A user error never shows a traceback: a bad option, value, file, folder or
network address ends in one line ``nsvctl <command>: error: ...`` on stderr
and exit code 2, and so does a feature whose optional dependency is missing
(naming the extra to install, :mod:`nsvctl.extras`); Ctrl-C ends with exit
code 130.  A command that ran but whose result fails (a violated bound, a
campaign in which no case finished, a tuning in which no case of any trial
finished, a ``paper`` or ``compare`` in which every configuration diverged, a
``bounds`` or ``replay`` whose run diverged) exits with code 1, with one line
on stderr saying so.  Options are checked where
they enter, by the ``type=`` functions of :func:`option_type`, before anything
runs.
"""

import argparse
import logging
import importlib
import re
import sys

from . import __version__
from .extras import MissingExtra
from .interrupts import remembered_interrupts
from .validate import InvalidValue, check_nonnegative, check_positive

__all__ = [
    "COMMAND_MODULES",
    "build_parser",
    "main",
    "option_type",
    "add_time_options",
    "USAGE_ERROR",
    "INTERRUPTED",
    "RESULT_FAILED",
]

COMMAND_MODULES = [
    "nsvctl.studies.paper_cli",
    "nsvctl.analysis.bounds_cli",
    "nsvctl.analysis.campaign_cli",
    "nsvctl.analysis.compare_cli",
    "nsvctl.analysis.tune_cli",
    "nsvctl.files.example_files",
]

#: Exit code of a command that ran but whose result fails: ``bounds`` found a violation,
#: no case of a ``campaign`` finished (every one diverged or raised), no case of any trial
#: of a ``tune`` finished, no configuration of a ``paper`` or ``compare`` finished, the run
#: of a ``bounds`` or ``replay`` diverged.
RESULT_FAILED = 1
#: Exit code of a user error (bad option, value, file, folder, address).
USAGE_ERROR = 2
#: Exit code after Ctrl-C (128 + SIGINT).
INTERRUPTED = 130


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line, and that reads ``-1e-3`` as a value.

    argparse takes an argument that starts with ``-`` for an option unless it
    looks like a negative number, and its test misses exponents (``-1e-3``):
    the value is then refused by its rule instead of being misread.
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(
            r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE
        )

    def error(self, message):
        self.exit(USAGE_ERROR, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def option_type(check, convert=float, **rule):
    """An argparse ``type=`` function: ``convert`` the text, then apply a check.

    Parameters
    ----------
    check : callable
        ``check(name, value, **rule)`` from :mod:`nsvctl.validate`: returns
        the value or raises :class:`nsvctl.validate.InvalidValue`.
    convert : callable
        Text to value, e.g. ``float`` or ``int``.
    **rule
        More arguments of ``check``, e.g. ``minimum=1`` for ``check_integer``.

    Returns
    -------
    callable
        For ``parser.add_argument(..., type=...)``: a refused value gives
        ``argument --dt: '-1e-3': must be > 0``.
    """

    def parse(text):
        try:
            value = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{text!r}: must be {'an integer' if convert is int else 'a number'}"
            ) from None
        try:
            return check("value", value, **rule)
        except InvalidValue as exc:
            raise argparse.ArgumentTypeError(f"{text!r}: {exc.rule}") from None

    return parse


def add_time_options(parser, T, dt, t_skip=None):
    """Add ``--T``, ``--dt`` (both > 0) and, if ``t_skip`` is given, ``--t-skip`` (>= 0).

    Parameters
    ----------
    parser : argparse.ArgumentParser
    T, dt : float
        Default horizon and fixed step (s).
    t_skip : float, optional
        Default start (s) of the window of the late metrics; the command
        checks ``t_skip < T`` before it runs.
    """
    parser.add_argument(
        "--T", type=option_type(check_positive), default=T, help="horizon (s, default: %(default)s)"
    )
    parser.add_argument(
        "--dt",
        type=option_type(check_positive),
        default=dt,
        help="fixed step (s, default: %(default)s)",
    )
    if t_skip is not None:
        parser.add_argument(
            "--t-skip",
            type=option_type(check_nonnegative),
            default=t_skip,
            help="metrics after this time (s, < T; default: %(default)s)",
        )


def build_parser():
    """The ``nsvctl`` parser with every subcommand of :data:`COMMAND_MODULES`."""
    parser = _Parser(
        prog="nsvctl",
        description="TSM disturbance-observer attitude control of a near-space "
        "vehicle (Chen, Ren, Wu, Jiang): paper scenario and analyses.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    for module in COMMAND_MODULES:
        importlib.import_module(module).add_cli(sub)
    return parser


def _one_line(exc):
    """The message of a user error (`ValueError`, `OSError`, or a missing extra) on one
    line."""
    if isinstance(exc, OSError) and exc.filename:
        return f"{exc.filename}: {exc.strerror or exc}"
    return " ".join(str(exc).split())


def main(argv=None):
    """Run ``nsvctl`` with ``argv`` (default: ``sys.argv[1:]``); returns the exit code.

    A refused option returns 2 (argparse's exit is caught), ``--help`` 0.
    """
    try:
        args, unknown = build_parser().parse_known_args(argv)
    except SystemExit as exc:
        return exc.code
    if unknown:
        print(
            f"nsvctl {args.command}: error: unrecognized arguments: {' '.join(unknown)} "
            f"(see nsvctl {args.command} --help)",
            file=sys.stderr,
        )
        return USAGE_ERROR
    from .engine.integrate import SimulationDiverged  # numba: only for a command that runs

    notes, level = _notes(args.command)
    try:
        with remembered_interrupts():  # a Ctrl-C a finalizer swallows still ends it
            return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print(f"nsvctl {args.command}: interrupted", file=sys.stderr)
        return INTERRUPTED
    except SimulationDiverged as exc:  # the one run of the command: its result
        where = f": {exc.offending}" if exc.offending else ""
        print(
            f"nsvctl {args.command}: the run diverged at t = {exc.t:.6g} s ({exc.reason}"
            f"{where}): exit code {RESULT_FAILED}",
            file=sys.stderr,
        )
        return RESULT_FAILED
    except (ValueError, OSError, MissingExtra) as exc:
        print(f"nsvctl {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return USAGE_ERROR
    finally:
        logging.getLogger("nsvctl").removeHandler(notes)
        logging.getLogger("nsvctl").setLevel(level)


def _notes(command):
    """Show nsvctl's informational log lines (the first compilation of a loop) on stderr
    while the command runs; returns the handler and the logger's level to restore."""
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter(f"nsvctl {command}: %(message)s"))
    handler.setLevel(logging.INFO)
    logger = logging.getLogger("nsvctl")
    level = logger.level
    logger.addHandler(handler)
    if logger.getEffectiveLevel() > logging.INFO:
        logger.setLevel(logging.INFO)
    return handler, level


if __name__ == "__main__":
    sys.exit(main())
