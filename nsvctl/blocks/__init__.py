"""The blocks of the controller and the loops built from them.

The paper's blocks (:mod:`~nsvctl.blocks.paper`), the paper's equations each once as
compiled functions (:mod:`~nsvctl.blocks.kernels`), the blocks' update and output functions
(:mod:`~nsvctl.blocks.functions`), a small standard library of compiled blocks
(:mod:`~nsvctl.blocks.library`), python-control linear systems as compiled blocks
(:mod:`~nsvctl.blocks.linear`), a TSM loop's controller and the §3 loop (:mod:`~nsvctl.blocks.loops`)
and the validated gains, limits and options (:mod:`~nsvctl.blocks.params`).
"""

from .._deprecated import package_getattr as _package_getattr

__getattr__ = _package_getattr(__name__)
"""``from nsvctl.blocks import tsm_law``, the paper's blocks' 0.2.0 path, warns and works"""
