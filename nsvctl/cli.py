"""The ``nsvctl`` command line.

Each subcommand lives next to the code it runs: a module listed in
:data:`COMMAND_MODULES` defines ``add_cli(subparsers)``, which adds its parser
and sets ``func`` (called with the parsed arguments; returns an exit code).
"""

import argparse
import importlib
import sys

from . import __version__

COMMAND_MODULES = [
    "nsvctl.paper",
    "nsvctl.analysis.bounds",
    "nsvctl.analysis.campaign_cli",
    "nsvctl.analysis.compare",
]


def build_parser():
    parser = argparse.ArgumentParser(
        prog="nsvctl", description="TSM disturbance-observer attitude control of a near-space "
        "vehicle (Chen, Ren, Wu, Jiang): paper scenario and analyses.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    for module in COMMAND_MODULES:
        importlib.import_module(module).add_cli(sub)
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ValueError as exc:  # bad user input: one clear line, no traceback
        print(f"nsvctl {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
