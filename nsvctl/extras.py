"""Optional dependencies: a feature that needs one says which extra installs it.

The core install (``pip install nsvctl``) runs the blocks, ``nsvctl.simulate``,
``nsvctl compare``, ``nsvctl bounds``, ``nsvctl replay`` (without ``--out``)
and the serial and process campaigns.
The extras of :data:`EXTRAS` add one feature each; a feature used without its
extra raises :class:`MissingExtra`, whose one-line message names the package,
the feature and the command that installs it, e.g.::

    writing Parquet time series needs pyarrow, which nsvctl's "results" extra
    installs: pip install "nsvctl[results]"
"""

import importlib

__all__ = ["EXTRAS", "MissingExtra", "require"]

EXTRAS = {"pyarrow": "results", "distributed": "dask", "optuna": "tune"}
"""The extra that installs each optional package (by its top-level module)."""


class MissingExtra(ImportError):
    """An optional package is not installed; the message names the extra to install."""


def require(module, feature):
    """Import an optional module, or refuse the feature naming the extra to install.

    Parameters
    ----------
    module : str
        Module to import, e.g. ``"pyarrow.parquet"``; its top-level package
        must be a key of :data:`EXTRAS`.
    feature : str
        What needs it, as the message should say (``"the Dask executor"``).

    Returns
    -------
    module
        The imported module.

    Raises
    ------
    MissingExtra
        The top-level package is not installed.  Any other import error (a
        broken install) is raised as it is.
    """
    top = module.split(".")[0]
    extra = EXTRAS[top]
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name != top:
            raise
        raise MissingExtra(
            f"{feature} needs {top}, which nsvctl's \"{extra}\" extra installs: "
            f"pip install \"nsvctl[{extra}]\"",
            name=top,
        ) from None
