"""A batch of the §5 cascade run on a given compiled tier, for the benchmarks' per-step rows.

``simulate_batch`` runs on the tier :func:`nsvctl.engine.codegen.choose_tier` names for the
batch's system (a :class:`~nsvctl.engine.batch.CaseBatch`'s own ``loop`` is not what it
runs); :func:`metrics_on_tier` replaces that choice by the tier asked for, for one call.
"""

from nsvctl.engine import codegen
from nsvctl.engine.batch import simulate_batch


def metrics_on_tier(batch, tier):
    """``simulate_batch(batch, metrics_only=True, threads=1)`` on ``tier``.

    Parameters
    ----------
    batch : nsvctl.engine.batch.CaseBatch
    tier : {"linked", "fused"}

    Returns
    -------
    nsvctl.engine.batch.BatchResult
    """
    chosen = codegen.choose_tier
    codegen.choose_tier = lambda *args, **kwargs: tier
    try:
        return simulate_batch(batch, metrics_only=True, threads=1)
    finally:
        codegen.choose_tier = chosen
