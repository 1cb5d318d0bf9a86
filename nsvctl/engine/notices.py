"""One-line notices on stderr: what nsvctl is doing when it takes a while (compiling a loop).

A notice is an INFO record of the standard :mod:`logging` logger ``"nsvctl.notices"``: it
is information, not a warning.  Where logging is configured (a handler on that logger or
above it, as the command line adds), the record goes to those handlers and their levels
decide; the command line shows it with its prefix.  Where nothing is configured (a script,
a notebook), :func:`notice` writes the one line on stderr itself, prefixed ``nsvctl:``.
A notice names what is compiled and how long it should take, never a path of the compile
cache (where the cache is: :func:`nsvctl.engine.codegen.cache_dir`).

Silence notices with ``logging.getLogger("nsvctl.notices").setLevel(logging.WARNING)``
(or a level set on ``"nsvctl"``), or with the environment variable ``NSVCTL_NOTICES=0``.
"""

import logging
import os
import sys

__all__ = ["notice", "LOGGER"]

LOGGER = logging.getLogger("nsvctl.notices")
"""The logger of the notices (records at level INFO)."""


def _silenced():
    """Whether a level set on ``"nsvctl.notices"`` or ``"nsvctl"`` is above INFO (the root
    logger's default WARNING does not count: with nothing configured, notices show)."""
    logger = LOGGER
    while logger is not None and logger is not logging.root:
        if logger.level != logging.NOTSET:
            return logger.level > logging.INFO
        logger = logger.parent
    return False


def notice(message):
    """Show a one-line notice unless notices are silenced.

    Parameters
    ----------
    message : str
        One line saying what nsvctl is doing (no path of the compile cache).
    """
    if os.environ.get("NSVCTL_NOTICES", "1") == "0" or _silenced():
        return
    if LOGGER.hasHandlers():
        LOGGER.info(message)
    else:
        print(f"nsvctl: {message}", file=sys.stderr, flush=True)
