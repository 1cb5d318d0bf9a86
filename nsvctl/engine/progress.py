"""Progress bars for long runs (tqdm), or a silent stand-in when they are off.

Each step of a bar is also a checkpoint of :func:`nsvctl.interrupts.raise_if_interrupted`:
a Ctrl-C that a finalizer swallowed ends the run at its next step.
"""

import importlib.util

from ..interrupts import raise_if_interrupted

__all__ = ["progress_bar"]


class _Steps:
    """``update(n)`` and ``close()`` of a tqdm bar, or of none; each step a checkpoint."""

    def __init__(self, bar):
        self._bar = bar

    def update(self, n):
        raise_if_interrupted()
        if self._bar is not None:
            self._bar.update(n)

    def close(self):
        if self._bar is not None:
            self._bar.close()


def progress_bar(total, enabled, desc, unit):
    """A tqdm bar (rate and ETA) with ``update(n)``/``close()``, or a silent one.

    In Jupyter the bar is a widget when ipywidgets is installed, else tqdm's text bar
    (tqdm.auto would warn ``IProgress not found`` and fall back to it anyway).

    Parameters
    ----------
    total : int
        Steps of the work.
    enabled : bool
        False: a bar that shows nothing.
    desc : str
        The bar's label.
    unit : str
        What a step is (``"step"``, ``"case"``).

    Returns
    -------
    object
        With ``update(n)`` and ``close()``.
    """
    if not enabled:
        return _Steps(None)
    if importlib.util.find_spec("ipywidgets") is None:
        from tqdm.std import tqdm
    else:
        from tqdm.auto import tqdm
    return _Steps(tqdm(total=total, desc=desc, unit=unit, unit_scale=True))
