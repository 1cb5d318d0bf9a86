"""The engines a simulation can choose, in a module that imports nothing.

So the command line lists them without loading the engine (:mod:`nsvctl.engine.simulate`
re-exports them; the integrators are :mod:`nsvctl.engine.methods`, which imports only
numpy).
"""

__all__ = ["ENGINES"]

ENGINES = ("auto", "compiled", "linked", "fused", "blocks")
"""``"auto"``: compiled when every block is (else python-control's evaluation, with a
:class:`~nsvctl.engine.simulate.SlowPathWarning`); ``"compiled"``: compiled or an error;
``"linked"``, ``"fused"``: that tier of the compiler (:data:`nsvctl.engine.codegen.TIERS`);
``"blocks"``: python-control's evaluation of the interconnection."""
