"""Progress bars for long runs (tqdm), or a silent stand-in when they are off."""

import importlib.util

__all__ = ["progress_bar"]


class _Silent:
    def update(self, n):
        pass

    def close(self):
        pass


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
        return _Silent()
    if importlib.util.find_spec("ipywidgets") is None:
        from tqdm.std import tqdm
    else:
        from tqdm.auto import tqdm
    return tqdm(total=total, desc=desc, unit=unit, unit_scale=True)
