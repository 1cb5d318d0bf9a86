"""Ctrl-C that is never lost: a SIGINT handler that remembers it, and checkpoints that raise it.

Python raises :class:`KeyboardInterrupt` wherever the main thread is when the signal
arrives.  Inside a finalizer (a ``__del__`` method or a weakref callback: matplotlib's
transforms use them, so drawing a figure runs many) the exception is printed as
"Exception ignored in ..." and the program goes on as if no key had been pressed.
:func:`remembered_interrupts`, which the command line puts around a command, installs a
handler that raises as Python's own does and also remembers the interrupt;
:func:`raise_if_interrupted`, called where a command commits its results (a folder's
outputs marked finished, a progress bar's step, the next figure of ``nsvctl paper``), raises
it again if it was lost.
Outside :func:`remembered_interrupts` (a user's script or a notebook) nothing changes: the
process' handlers are left alone and the checkpoints never raise.
"""

import contextlib
import signal
import threading

__all__ = ["raise_if_interrupted", "remembered_interrupts"]

_pressed = []  # one entry per Ctrl-C received under remembered_interrupts, in this process


def _remember(signum, frame):
    _pressed.append(signum)
    raise KeyboardInterrupt


@contextlib.contextmanager
def remembered_interrupts():
    """Remember each Ctrl-C that arrives while the block runs.

    Installed only in the main thread and only over Python's default SIGINT handler: a
    SIGINT that is ignored (a command started in the background of a non-interactive
    shell) stays ignored, and a handler someone else installed is kept.

    Returns
    -------
    contextlib.AbstractContextManager
        The block during which a Ctrl-C is remembered; it is forgotten when the block ends.
    """
    if (
        threading.current_thread() is not threading.main_thread()
        or signal.getsignal(signal.SIGINT) is not signal.default_int_handler
    ):
        yield
        return
    signal.signal(signal.SIGINT, _remember)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        _pressed.clear()


def raise_if_interrupted():
    """Raise :class:`KeyboardInterrupt` if a remembered Ctrl-C arrived.

    The interrupt raised when the key was pressed normally ends the command before it
    gets here; this catches one that a finalizer swallowed.

    Raises
    ------
    KeyboardInterrupt
        A Ctrl-C arrived under :func:`remembered_interrupts` and the command went on.
    """
    if _pressed:
        raise KeyboardInterrupt("Ctrl-C pressed earlier, lost where it arrived")
