"""An `OSError` that names its file: what a full disk raises without one gets the path.

Used by every writer of :mod:`nsvctl.files` (and re-exported by
:mod:`nsvctl.files.outputs`, where the command line's writing rule lives).
"""

from contextlib import contextmanager

__all__ = ["naming_path"]


@contextmanager
def naming_path(path):
    """Re-raise an `OSError` raised without a file name (a full disk at ``write``
    or ``close``, ``No space left on device``) as one that names ``path``.

    Parameters
    ----------
    path : str
        The file being written.

    Yields
    ------
    str
        ``path``.
    """
    try:
        yield path
    except OSError as exc:
        if exc.filename is not None:
            raise
        raise OSError(exc.errno, exc.strerror or " ".join(str(exc).split()), path) from None
