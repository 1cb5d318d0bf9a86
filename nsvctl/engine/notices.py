"""One-line notices on stderr: what nsvctl is doing when it takes a while (compiling a loop).

Notices go through the standard :mod:`logging` logger ``"nsvctl.notices"`` at
level WARNING, so that with no logging configured Python prints them on
stderr (in a terminal as in Jupyter) and the command line shows them with its
prefix.  Silence them with
``logging.getLogger("nsvctl.notices").setLevel(logging.ERROR)`` or by setting
the environment variable ``NSVCTL_NOTICES=0``.
"""

import logging
import os

__all__ = ["notice", "LOGGER"]

#: The logger of the notices.
LOGGER = logging.getLogger("nsvctl.notices")


def notice(message):
    """Show ``message`` (one line) unless notices are silenced."""
    if os.environ.get("NSVCTL_NOTICES", "1") != "0":
        LOGGER.warning(message)
