"""What nsvctl writes, it can verify: the error of a damaged file and the hash that finds it.

Every file kind nsvctl writes and reads back (a saved result's Parquet
file, a gains file, a campaign journal's rows) carries a SHA-256 of its
content, computed by :func:`content_hash` (the engine's hash,
:func:`nsvctl.engine.compiled.content_hash`) when it is written and compared
when it is read.  A file whose content no longer matches, or that lacks
what nsvctl wrote into it, raises :class:`DamagedFile`: it is never loaded
as if whole.
"""

from ..engine.compiled import content_hash
from .jsonio import to_json

__all__ = ["DamagedFile", "content_hash", "document_hash"]


class DamagedFile(ValueError):
    """A file nsvctl wrote that is no longer what it wrote.

    ``str(exc)`` is ``"{path}: damaged: {problem}"``.

    Parameters
    ----------
    path : str
        The file.
    problem : str
        What is wrong, e.g. ``"30001 rows recorded, 12000 found"``.
    """

    def __init__(self, path, problem):
        super().__init__(f"{path}: damaged: {problem}")
        self.path, self.problem = path, problem


def document_hash(document):
    """SHA-256 (hex) of a JSON document, over its sorted-key standard JSON
    (:func:`nsvctl.files.jsonio.to_json`): equal documents give equal hashes, whatever
    their key order or indentation in a file.

    Parameters
    ----------
    document : dict or list
        Plain JSON values.

    Returns
    -------
    str
        64 hexadecimal digits.

    Examples
    --------
    >>> document_hash({"b": 1, "a": [2.5]}) == document_hash({"a": [2.5], "b": 1})
    True
    """
    return content_hash([to_json(document, sort_keys=True).encode()])
