"""``nsvctl examples --out DIR``: write the example scripts and campaign and tuning files.

The files are those of the repository's ``examples/`` folder, installed with
nsvctl as the package data ``nsvctl.examples``, so that a user of the wheel has
the TOML files the docs run (``nsvctl campaign campaign_paper_eps30.toml``, ...).
"""

from importlib import resources
import os

from ..validate import check_output_folder

__all__ = ["EXAMPLE_SUFFIXES", "example_names", "write_examples", "add_cli"]

EXAMPLE_SUFFIXES = (".py", ".toml")
"""The kinds of example files: scripts and campaign/tuning definitions."""


def _examples():
    return resources.files("nsvctl.examples")


def example_names():
    """The names of the example files, sorted (``assemble_by_hand.py``, ...).

    Returns
    -------
    list of str
    """
    return sorted(
        entry.name
        for entry in _examples().iterdir()
        if entry.name.endswith(EXAMPLE_SUFFIXES) and entry.name != "__init__.py"
    )


def write_examples(folder):
    """Write every example file into ``folder``, refusing to overwrite any file there.

    Parameters
    ----------
    folder : str
        Output folder (created if needed).

    Returns
    -------
    list of str
        The paths written.

    Raises
    ------
    ValueError
        ``folder`` is a file or cannot be written, or already holds a file of
        an example's name (they are listed); nothing is written then.
    """
    check_output_folder("out", folder)
    names = example_names()
    taken = [n for n in names if os.path.lexists(os.path.join(folder, n))]
    if taken:
        raise ValueError(
            f"out={folder!r}: already holds {', '.join(taken)}: nothing was "
            "written (remove them or choose another folder)"
        )
    written = []
    for name in names:
        path = os.path.join(folder, name)
        with open(path, "xb") as fh:  # "x": never over a file made meanwhile
            fh.write(_examples().joinpath(name).read_bytes())
        written.append(path)
    return written


def add_cli(subparsers):
    """Add ``nsvctl examples [--out DIR]`` to the command line's subcommands.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The command line's subcommands.
    """
    p = subparsers.add_parser(
        "examples",
        help="write the example scripts and campaign and tuning files into a folder",
        description="Write the example scripts and the campaign and "
        "tuning files the docs use into the --out folder (created if "
        "needed); a file already there is never overwritten.",
    )
    p.add_argument(
        "--out",
        default="nsvctl-examples",
        help="folder to write the examples into (default: %(default)s)",
    )
    p.set_defaults(func=_main)


def _main(args):
    written = write_examples(args.out)
    print(f"wrote {len(written)} example files into {args.out}")
    return 0
