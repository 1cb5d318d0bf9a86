"""The compiler: one fused, compiled right-hand side for any interconnection of compiled blocks.

:func:`compile_system` takes a `control.InterconnectedSystem` (nested ones are
flattened) or a single :class:`~nsvctl.engine.system.CompiledSystem` and

1. reads python-control's connection maps (``connect_map``, ``input_map``,
   ``output_map``): every leaf input is a linear combination of leaf outputs
   and system inputs, every system output one of leaf outputs and system
   inputs (:func:`flatten`);
2. orders the output evaluations: a block whose output feeds through from its
   input comes after the blocks that drive it; a cycle of such blocks is an
   algebraic loop and is refused with their names (:func:`evaluation_order`);
3. writes a Python module with one right-hand side that calls the blocks'
   ``outfcn`` in that order, gathers each block's inputs by the connection
   maps, then calls every ``updfcn`` — with the integrators of
   :mod:`nsvctl.engine.integrate` bound to it — and imports it.

The module's file name is a hash of everything the machine code depends on
(the generated text, the bytecode, constants and closure values of every block
function, nsvctl's own sources), and numba caches its machine code next to it,
so a second process that builds the same loop compiles nothing.  The files live
in ``$NSVCTL_CACHE_DIR`` (default ``$XDG_CACHE_HOME/nsvctl`` or
``~/.cache/nsvctl``).
"""

import copy
import hashlib
import importlib.util
import json
import logging
import os
from pathlib import Path
import sys
import tempfile
import time
import types

import numpy as np
import control

from .system import CompiledSystem, is_jitted
from . import integrate, linking, registry
from .compiled import (
    cache_entry_files,
    checked_entry,
    entry_lock,
    has_cache_entry,
    hash_key,
    numba_cache_folder,
    record_entry,
    sources_hash,
    verify_entry,
)
from .notices import notice

__all__ = [
    "Flat",
    "flatten",
    "evaluation_order",
    "compile_system",
    "CompiledLoop",
    "TIERS",
    "RUNNERS",
    "choose_tier",
    "tier_costs",
    "count_work",
    "fused_ready",
    "cache_dir",
    "registered_functions",
    "why_not_compilable",
    "with_compiled_leaves",
    "fingerprint",
    "load_module",
    "functions_estimate",
    "prepared",
    "Preparation",
    "stamp",
]

log = logging.getLogger("nsvctl")

_REGISTRY = {}  # structure hash -> block functions, read by the generated module
_LOADED = {}  # structure hash -> CompiledLoop


def cache_dir():
    """Folder of the generated loop modules and their numba cache.

    Returns
    -------
    pathlib.Path
        ``NSVCTL_CACHE_DIR``, else ``$XDG_CACHE_HOME/nsvctl`` or ``~/.cache/nsvctl``.
    """
    root = os.environ.get("NSVCTL_CACHE_DIR")
    if not root:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        root = os.path.join(base, "nsvctl")
    return Path(root)


def prepared_cache_dir():
    """:func:`cache_dir`, created private (mode 0700) if it does not exist.

    The cache holds code that nsvctl loads and runs (generated modules, numba's
    machine code and pickles), so a folder that others can write is refused, as
    is one that belongs to another user.

    Raises
    ------
    ValueError
        Naming the folder and the rule: not a folder, cannot be created, writable
        by group or others, or owned by another user.
    """
    path = cache_dir()
    where = "NSVCTL_CACHE_DIR" if os.environ.get("NSVCTL_CACHE_DIR") else "the compile cache"
    if path.exists() and not path.is_dir():
        raise ValueError(
            f"{where}={str(path)!r}: is a file; must be a folder (nsvctl keeps its "
            "compiled loops there)"
        )
    try:
        path.mkdir(mode=0o700, parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(
            f"{where}={str(path)!r}: cannot be created ({exc.strerror}); set "
            "NSVCTL_CACHE_DIR to a folder you can write"
        ) from None
    if os.name == "posix":
        info = path.stat()
        if info.st_uid != os.getuid():
            raise ValueError(
                f"{where}={str(path)!r}: belongs to another user (uid "
                f"{info.st_uid}); the compile cache holds code nsvctl runs, so it "
                "must be yours"
            )
        if info.st_mode & 0o022:
            raise ValueError(
                f"{where}={str(path)!r}: is writable by group or others (mode "
                f"{info.st_mode & 0o777:o}); the compile cache holds code nsvctl "
                f"runs, so only you may write it (chmod go-w {path})"
            )
    return path


def registered_functions(key):
    """The block functions of the loop with structure hash ``key`` (for the generated module).

    Parameters
    ----------
    key : str
        The structure hash of the loop.

    Returns
    -------
    list
        Its block functions, as registered by :func:`load_module`.
    """
    return _REGISTRY[key]


# ------------------------------------------------------------------ flattening


class Flat:
    """A system as leaf blocks and linear maps between their signals.

    Attributes
    ----------
    leaves : list of CompiledSystem
        In python-control's state order.
    leaf_input, leaf_output, state, params : ndarray of int
        Offsets of each leaf's inputs, outputs, states and parameters in the
        stacked vectors LU, LY, x and P.
    work : ndarray of int
        Offsets of each leaf's scratch in the work array W = [LY | LU | scratch].
    Cin, Ein : ndarray
        LU = Cin @ LY + Ein @ u (u: the system's inputs).
    Cout, Dout : ndarray
        y = Cout @ LY + Dout @ u.
    """

    def __init__(self, leaves, Cin, Ein, Cout, Dout):
        self.leaves, self.Cin, self.Ein, self.Cout, self.Dout = leaves, Cin, Ein, Cout, Dout
        self.leaf_input = np.cumsum([0] + [b.ninputs for b in leaves])
        self.leaf_output = np.cumsum([0] + [b.noutputs for b in leaves])
        self.state = np.cumsum([0] + [b.nstates for b in leaves])
        self.params = np.cumsum([0] + [len(b.param_vector()) for b in leaves])
        self.nly, self.nlu = int(self.leaf_output[-1]), int(self.leaf_input[-1])
        self.work = self.nly + self.nlu + np.cumsum([0] + [b.work for b in leaves])

    def input_terms(self, i):
        """Leaf input ``i`` as [(j, c)]: the sum of c · [LY | u]_j, in this order."""
        return _terms(np.concatenate([self.Cin[i], self.Ein[i]]))

    def output_terms(self, i):
        """System output ``i`` as [(j, c)] over [LY | u]."""
        return _terms(np.concatenate([self.Cout[i], self.Dout[i]]))


def _terms(row):
    return [(int(j), float(row[j])) for j in np.flatnonzero(row)]


def _block_diag(mats, rows, cols):
    out = np.zeros((sum(rows), sum(cols)))
    r = c = 0
    for m, nr, nc in zip(mats, rows, cols):
        out[r : r + nr, c : c + nc] = m
        r, c = r + nr, c + nc
    return out


def _is_linear_leaf(system):
    return isinstance(system, (control.StateSpace, control.TransferFunction)) and not isinstance(
        system, control.InterconnectedSystem
    )


def with_compiled_leaves(system):
    """``system`` with every python-control linear leaf (``StateSpace``,
    ``TransferFunction``) replaced by its compiled form
    (by the conversion registered with the engine, :func:`nsvctl.engine.registry.as_compiled`:
    same sizes, names and numbers, so the
    interconnection's maps hold as they are); ``system`` itself when nothing
    changes.  Other leaves are kept.  Made once per system object and
    :func:`stamp` (:func:`prepared`).

    Parameters
    ----------
    system
        As in :func:`prepared`.

    Returns
    -------
    control.InputOutputSystem
    """
    return prepared(system).system


def _converted(system):
    """:func:`with_compiled_leaves` of ``system``, made anew."""
    if _is_linear_leaf(system):
        return registry.as_compiled(system)
    if isinstance(system, control.InterconnectedSystem):
        subs = [with_compiled_leaves(sub) for sub in system.syslist]
        if all(a is b for a, b in zip(subs, system.syslist)):
            return system
        converted = copy.copy(system)
        converted.__dict__.pop("_nsvctl_prepared", None)  # the copy is prepared on its own
        converted.syslist = subs
        return converted
    return system


def stamp(system):
    """What a compiled run of ``system`` reads from the object and the object could still
    change after construction: the identity and stamp of every subsystem, the
    connection maps of an interconnection, the matrices of a linear leaf, the
    functions, model stage, work size and parameter shapes of a compiled block.  Two
    equal stamps of one object mean the same program and the same defaults.

    Parameters
    ----------
    system : control.InputOutputSystem

    Returns
    -------
    tuple
        Compared by :func:`prepared`; cheap (no fingerprint, no flattening).
    """
    if isinstance(system, control.InterconnectedSystem) and not _is_linear_leaf(system):
        return (
            "loop",
            system.dt,
            system.name,
            tuple((id(s), stamp(s)) for s in system.syslist),
            system.connect_map.tobytes(),
            system.input_map.tobytes(),
            system.output_map.tobytes(),
            system.connect_map.shape,
            system.input_map.shape,
            system.output_map.shape,
        )
    if isinstance(system, control.StateSpace):
        return (
            "ss",
            system.dt,
            system.name,
            tuple(system.input_labels),
            tuple(system.output_labels),
            tuple(system.state_labels),
            *(
                (M.shape, M.tobytes())
                for M in (
                    np.asarray(system.A),
                    np.asarray(system.B),
                    np.asarray(system.C),
                    np.asarray(system.D),
                )
            ),
        )
    if isinstance(system, control.TransferFunction):
        return (
            "tf",
            system.dt,
            system.name,
            tuple(system.input_labels),
            tuple(system.output_labels),
            repr([[np.asarray(c).tolist() for c in row] for row in system.num]),
            repr([[np.asarray(c).tolist() for c in row] for row in system.den]),
        )
    if isinstance(system, CompiledSystem):
        return (
            "block",
            id(system.compiled_update),
            id(system.compiled_output),
            id(system.model),
            system.work,
            system.named_params,
            id(system.feedthrough_inputs),
            id(system._defaults),
        )  # set in __init__
    return ("other", id(system))


class Preparation:
    """What running one system object compiled takes once: its compiled leaves, why it
    cannot compile (if so), its :class:`Flat` form and evaluation order, the key of
    its fused module, the tier chosen for it and its :class:`CompiledLoop` per hook and
    tier.  Made by :func:`prepared` for one :func:`stamp` of the object.

    Attributes
    ----------
    system : control.InputOutputSystem
        :func:`with_compiled_leaves` of the object.
    stamp : tuple
    loops : dict
        ``{(observe, tier): CompiledLoop}``.
    flattenings : int
        How many times this preparation flattened the system (0 or 1: a test hook).
    linked_work : int
        Grid points :func:`choose_tier` sent to the linked tier for this object in this
        process (the rent paid so far, by which repeated calls end on the fused tier).
    """

    #: Preparations made in this process (a test hook: repeated runs of one object make one).
    made = 0

    def __init__(self, system, stamp_):
        Preparation.made += 1
        self.stamp, self.system, self.loops = stamp_, _converted(system), {}
        self.flattenings, self._flat, self._order, self._reason = 0, None, None, False
        self._plan = None
        self.linked_work = 0
        self._fused, self._ready = {}, {}

    @property
    def reason(self):
        """None if the system compiles, else why not (:func:`why_not_compilable`)."""
        if self._reason is False:
            self._reason = _why_not(self.system)
        return self._reason

    @property
    def flat(self):
        """:func:`flatten` of the system."""
        if self._flat is None:
            self.flattenings += 1
            self._flat = flatten(self.system)
        return self._flat

    @property
    def order(self):
        """:func:`evaluation_order` of :attr:`flat`."""
        if self._order is None:
            self._order = evaluation_order(self.flat)
        return self._order

    @property
    def plan(self):
        """:func:`model_plan` of :attr:`flat` and :attr:`order`."""
        if self._plan is None:
            self._plan = model_plan(self.flat, self.order)
        return self._plan

    def fused_key(self, observe):
        """``(key, cacheable)`` of the fused module of the system with the hook ``observe``."""
        if observe not in self._fused:
            flat, order = self.flat, self.order
            text, cacheable = fingerprint(_loop_functions(flat))
            self._fused[observe] = (
                hash_key(text, generate_source(flat, order, "", observe), cacheable),
                cacheable,
            )
        return self._fused[observe]

    def fused_ready(self, observe):
        """True if the fused loop is compiled in this process (any runner) or was on disk
        when first asked."""
        loop = self.loops.get((observe, "fused"))
        if loop is not None and any(_runner(loop.module, kind).signatures for kind in RUNNERS):
            return True
        if observe not in self._ready:
            if self.reason:
                self._ready[observe] = False
            else:
                key, cacheable = self.fused_key(observe)
                self._ready[observe] = cacheable and cached_on_disk(f"nsvctl_loop_{key}")
        return self._ready[observe]


def prepared(system):
    """The :class:`Preparation` of ``system`` for its current :func:`stamp`: the one made
    before when the object did not change since, else a new one (kept on the object,
    replacing the old: stale code is never served).  A :class:`Preparation` is returned
    as it is (the functions that take a system take one just looked up).

    Parameters
    ----------
    system : control.InputOutputSystem or Preparation
        A compiled block, an interconnection of blocks, or its :func:`prepared` form.

    Returns
    -------
    Preparation
    """
    if isinstance(system, Preparation):  # already looked up by the caller
        return system
    now = stamp(system)
    prep = getattr(system, "_nsvctl_prepared", None)
    if prep is None or prep.stamp != now:
        prep = Preparation(system, now)
        try:
            system._nsvctl_prepared = prep
        except AttributeError:  # pragma: no cover - systems take attributes
            pass
    return prep


def why_not_compilable(system):
    """None if every leaf of ``system`` is a compiled block (or a python-control linear
    system, which the registered conversion compiles:
    :func:`nsvctl.engine.registry.as_compiled`), else the reason, naming the block.  Found once per system object (:func:`prepared`).

    Parameters
    ----------
    system
        As in :func:`prepared`.

    Returns
    -------
    str or None
    """
    return prepared(system).reason


def _why_not(system):
    """:func:`why_not_compilable`, found anew."""
    if isinstance(system, control.InterconnectedSystem) and not _is_linear_leaf(system):
        for sub in system.syslist:
            reason = _why_not(sub)
            if reason:
                return reason
        return None
    if _is_linear_leaf(system):
        return None
    try:
        registry.as_compiled(system)
    except ValueError as exc:
        return str(exc)
    return None


def flatten(system):
    """The :class:`Flat` form of a compiled block or a (nested) interconnection of them.

    Parameters
    ----------
    system
        As in :func:`prepared`.

    Returns
    -------
    Flat
    """
    system = with_compiled_leaves(system)
    if isinstance(system, CompiledSystem):
        return Flat(
            [system],
            np.zeros((system.ninputs, system.noutputs)),
            np.eye(system.ninputs),
            np.eye(system.noutputs),
            np.zeros((system.noutputs, system.ninputs)),
        )
    if not isinstance(system, control.InterconnectedSystem):
        raise ValueError(why_not_compilable(system))
    subs = [flatten(s) for s in system.syslist]
    nu = [s.Ein.shape[1] for s in subs]  # inputs of each subsystem
    ny = [s.Cout.shape[0] for s in subs]
    nlu = [s.Cin.shape[0] for s in subs]
    nly = [s.Cin.shape[1] for s in subs]
    Cin = _block_diag([s.Cin for s in subs], nlu, nly)
    Ein = _block_diag([s.Ein for s in subs], nlu, nu)
    Cout = _block_diag([s.Cout for s in subs], ny, nly)
    Dout = _block_diag([s.Dout for s in subs], ny, nu)
    CM, IM, OM = system.connect_map, system.input_map, system.output_map
    # u_sub = CM (Cout LY + Dout u_sub) + IM u  ->  u_sub = A LY + B u
    lhs = np.eye(sum(nu)) - _product(CM, Dout)
    try:
        A, B = (
            (_product(CM, Cout), IM)
            if not Dout.any()
            else (np.linalg.solve(lhs, _product(CM, Cout)), np.linalg.solve(lhs, IM))
        )
    except np.linalg.LinAlgError:
        raise ValueError(
            f"{system.name}: the inputs of its subsystems are an algebraic loop "
            "through their direct input-to-output paths"
        ) from None
    OMy, OMu = OM[:, : sum(ny)], OM[:, sum(ny) :]
    return Flat(
        [leaf for s in subs for leaf in s.leaves],
        Cin + _product(Ein, A),
        _product(Ein, B),
        _product(OMy, Cout + _product(Dout, A)) + _product(OMu, A),
        _product(_product(OMy, Dout), B) + _product(OMu, B),
    )


def _product(a, b):
    """The matrix product a b of two connection maps, without BLAS.

    The maps are small and mostly zeros; BLAS's threads cost far more than the
    product on a loaded machine (a §5 cascade flattened in 290 ms instead of 3 ms at
    load 8, in every new batch of a campaign).  The sums run in index order."""
    return np.einsum("ij,jk->ik", np.asarray(a, dtype=float), np.asarray(b, dtype=float))


def evaluation_order(flat):
    """Order of the leaves' output evaluations: a feedthrough block after its drivers.

    Parameters
    ----------
    flat : Flat
        The loop's flattened blocks.

    Returns
    -------
    list of int
        Indices of ``flat.leaves``.

    Raises
    ------
    ValueError
        An algebraic loop: names the feedthrough blocks on it.
    """
    leaves = flat.leaves
    drivers = []
    for b, leaf in enumerate(leaves):
        rows = flat.Cin[flat.leaf_input[b] + np.array(leaf.feedthrough_inputs, dtype=int)]
        used = np.flatnonzero(np.any(rows != 0, axis=0)) if len(rows) else []
        drivers.append({int(np.searchsorted(flat.leaf_output, j, side="right")) - 1 for j in used})
    order, done = [], set()
    while len(order) < len(leaves):
        ready = [b for b in range(len(leaves)) if b not in done and drivers[b] <= done]
        if not ready:
            stuck = [leaves[b].name for b in range(len(leaves)) if b not in done]
            raise ValueError(
                f"algebraic loop: the outputs of blocks {stuck} feed through "
                "to each other (a block whose output does not read its input "
                "must say feedthrough=False)"
            )
        order += ready
        done.update(ready)
    return order


# ------------------------------------------------------------------ code generation


def _linear(flat, terms):
    """The text of a sum of terms over [LY | u] (see :meth:`Flat.input_terms`)."""
    text = []
    for j, c in terms:
        name = f"LY[{j}]" if j < flat.nly else f"u[{j - flat.nly}]"
        text.append(name if c == 1.0 else f"-{name}" if c == -1.0 else f"{c!r} * {name}")
    return " + ".join(text) if text else "0.0"


def _gather(flat, b, lines, indent, which):
    for i in flat.leaf_input[b] + np.asarray(which, dtype=int):
        lines.append(f"{indent}LU[{i}] = {_linear(flat, flat.input_terms(i))}")


def _model_signals(flat, b):
    """What leaf ``b``'s model stage reads, as one tuple per value: its terms over the
    states (``"x"``), the links (``"y"``) and the system inputs (``"u"``), a link that
    is a block's state read as that state."""
    leaf = flat.leaves[b]
    if leaf.model.reads == "state":
        return tuple((("x", int(flat.state[b]) + k, 1.0),) for k in range(leaf.model.size))
    signals = []
    for i in flat.leaf_input[b] + np.arange(leaf.model.size):
        terms = []
        for j, c in flat.input_terms(i):
            if j >= flat.nly:
                terms.append(("u", j - flat.nly, c))
                continue
            source = int(np.searchsorted(flat.leaf_output, j, side="right")) - 1
            terms.append(
                ("x", int(flat.state[source] + j - flat.leaf_output[source]), c)
                if flat.leaves[source].compiled_output is None
                else ("y", j, c)
            )
        signals.append(tuple(terms))
    return tuple(signals)


def model_sequence(flat, order):
    """The leaves whose model stage runs in one evaluation, in the order both tiers run
    them: before a block's first function (its output if it has one, else its update)."""
    return [
        b
        for b in order
        if flat.leaves[b].model is not None and flat.leaves[b].compiled_output is not None
    ] + [
        b
        for b, leaf in enumerate(flat.leaves)
        if leaf.model is not None and leaf.compiled_output is None and leaf.nstates
    ]


def model_plan(flat, order):
    """Which model stages a compiled loop need not run: ``{b: [(source, target, count)]}``,
    the copies within the work array W that give leaf ``b`` every part
    (:attr:`ModelStage.parts`) of its model values, because an earlier stage of the same
    evaluation computed the same function of the same signals.  A stage missing from
    the result runs (the one that computes a part first, or one with a part no earlier
    stage has)."""
    known, plan, texts = {}, {}, {}

    def text(f):
        if id(f) not in texts:
            texts[id(f)] = fingerprint([f])[0]
        return texts[id(f)]

    for b in model_sequence(flat, order):
        stage, start = flat.leaves[b].model, int(flat.work[b])
        signals = _model_signals(flat, b)
        keys = [
            (text(f), count, signals[first : first + size])
            for f, _, count, first, size in stage.parts
        ]
        if stage.parts and all(key in known for key in keys):
            plan[b] = [
                (known[key], start + part[1], part[2]) for key, part in zip(keys, stage.parts)
            ]
            continue
        for key, part in zip(keys, stage.parts):
            known.setdefault(key, start + part[1])
    return plan


def _model_call(flat, b, plan):
    """The fused loop's call of leaf ``b``'s model stage (see :class:`ModelStage`), or the
    copies of its values from an earlier stage (:func:`model_plan`)."""
    if b in plan:
        return [
            f"    for i in range({count}):\n        W[{target} + i] = W[{source} + i]"
            for source, target, count in plan[b]
        ]
    leaf = flat.leaves[b]
    a = (
        _view("x", flat.state[b], flat.state[b + 1])
        if leaf.model.reads == "state"
        else _view(
            "W", flat.nly + flat.leaf_input[b], flat.nly + flat.leaf_input[b] + leaf.model.size
        )
    )
    return [f"    b{b}_model({a}, {_view('W', flat.work[b], flat.work[b + 1])})"]


def _view(array, start, stop):
    """The text of the view ``array[start:stop]`` with a length the compiler sees."""
    return f"vector_view({array}, {int(start)}, {int(stop) - int(start)})"


def _call(flat, b, role):
    leaf = flat.leaves[b]
    x = _view("x", flat.state[b], flat.state[b + 1])
    u = _view("W", flat.nly + flat.leaf_input[b], flat.nly + flat.leaf_input[b + 1])
    p = (
        f"param_record(P, {int(flat.params[b])}, _R{b})"
        if leaf.named_params
        else _view("P", flat.params[b], flat.params[b + 1])
    )
    w = _view("W", flat.work[b], flat.work[b + 1]) + ", " if leaf.work else ""
    out = (
        _view("dx", flat.state[b], flat.state[b + 1])
        if role == "update"
        else _view("W", flat.leaf_output[b], flat.leaf_output[b + 1])
    )
    return f"    b{b}_{role}(t, {x}, {u}, {p}, {w}{out})"


def module_header(key, observe):
    """The first lines of a generated module: imports, the per-step hook, constants."""
    return "\n".join(
        [
            f"# nsvctl loop module {key}: generated by nsvctl.engine.codegen, do not edit.",
            "import numpy as np",
            "from numba import njit, prange",
            "from nsvctl.engine.codegen import registered_functions",
            "from nsvctl.engine.integrate import bounded, flush_records, unowned",
            "from nsvctl.engine.compiled import param_record, vector_view",
            f"from {observe[0]} import {observe[1]} as _observe",
            f"CHUNK = {integrate.CHUNK}",
        ]
    )


def generate_source(flat, order, key, observe):
    """The text of a fused loop module (see the module docstring)."""
    leaves, plan = flat.leaves, model_plan(flat, order)
    lines = [module_header(key, observe), f"_f = registered_functions({key!r})"]
    for b, leaf in enumerate(leaves):
        lines.append(
            f"b{b}_update, b{b}_output, b{b}_model = _f[{3 * b}], _f[{3 * b + 1}], "
            f"_f[{3 * b + 2}]   # {leaf.name!r}"
        )
        if leaf.named_params:
            lines.append(f"_R{b} = {linking.record_like(leaf)}")
    lines += [
        "",
        f"NY, NLY, NLU, NW = {flat.Cout.shape[0]}, {flat.nly}, {flat.nlu}, {int(flat.work[-1])}",
        "",
        "@njit(cache=True, error_model='numpy', inline='always')",
        "def sizes(prog):",
        "    return NY, NW",
        "",
        "@njit(cache=True, error_model='numpy')",
        "def rhs(t, x, u, P, W, dx, y, full, prog):",
        "    LY, LU = W[0:NLY], W[NLY:NLY + NLU]",
    ]
    for b in order:
        leaf = leaves[b]
        lines.append(f"    # {leaf.name!r}: output")
        _gather(flat, b, lines, "    ", leaf.feedthrough_inputs)
        if leaf.model is not None and leaf.compiled_output is not None:
            lines += _model_call(flat, b, plan)
        if leaf.compiled_output is None:
            for i in range(leaf.nstates):
                lines.append(f"    LY[{flat.leaf_output[b] + i}] = x[{flat.state[b] + i}]")
        else:
            lines.append(_call(flat, b, "output"))
    for b, leaf in enumerate(leaves):
        if leaf.nstates:
            lines.append(f"    # {leaf.name!r}: state derivative")
            _gather(
                flat,
                b,
                lines,
                "    ",
                [i for i in range(leaf.ninputs) if i not in leaf.feedthrough_inputs],
            )
            if leaf.model is not None and leaf.compiled_output is None:
                lines += _model_call(flat, b, plan)
            lines.append(_call(flat, b, "update"))
    lines.append("    if full:")
    for i in range(flat.Cout.shape[0]):
        lines.append(f"        y[{i}] = {_linear(flat, flat.output_terms(i))}")
    lines.append("")
    lines.append(integrate.TEMPLATE)
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ fingerprints


def _fingerprint(value, seen):
    """Text that changes when anything a compiled function bakes in changes."""
    if is_jitted(value):
        value = value.py_func
    if isinstance(value, types.FunctionType):
        if id(value) in seen:
            return f"<recursion {value.__qualname__}>"
        seen.add(id(value))
        if value.__globals__.get("__name__") not in sys.modules:
            seen.add("uncacheable")
        parts = [value.__module__ or "", value.__qualname__, _code(value.__code__, seen)]
        for cell in value.__closure__ or ():
            parts.append(_fingerprint(cell.cell_contents, seen))
        for name in _names(value.__code__):
            if name in value.__globals__:
                parts.append(f"{name}={_fingerprint(value.__globals__[name], seen)}")
        return "(" + "|".join(parts) + ")"
    if isinstance(value, types.ModuleType):
        return f"<module {value.__name__}>"
    if isinstance(value, np.ndarray):
        return f"<array {value.dtype} {value.shape} {hashlib.sha256(value.tobytes()).hexdigest()}>"
    if isinstance(value, (tuple, list)):
        return "(" + ",".join(_fingerprint(v, seen) for v in value) + ")"
    if isinstance(value, (bool, int, float, complex, str, bytes, type(None), np.number)):
        return repr(value)
    return f"<{type(value).__module__}.{type(value).__qualname__} {value!r}>"


def _names(code):
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _names(const)
    return sorted(names)


def _code(code, seen):
    consts = [
        (_code(c, seen) if isinstance(c, types.CodeType) else repr(c)) for c in code.co_consts
    ]
    return f"{code.co_code.hex()}:{consts}:{code.co_names}"


_SOURCES = sources_hash()


def fingerprint(functions):
    """``(text, cacheable)``: text that changes when anything the machine code of
    ``functions`` (block functions or None) depends on changes, nsvctl's own
    sources included; ``cacheable`` is False when a function's module cannot be
    imported again (numba could not reload its machine code from disk).

    Parameters
    ----------
    functions : sequence of callable or None
        Block functions (numba dispatchers).

    Returns
    -------
    text : str
    cacheable : bool
    """
    seen = set()
    text = "|".join([_SOURCES] + [_fingerprint(f, seen) for f in functions])
    return text, "uncacheable" not in seen


def _numba_cache_folder():
    """Where numba keeps the machine code of the generated modules."""
    return numba_cache_folder(cache_dir())


def cached_on_disk(stem):
    """True if numba has machine code on disk for the generated module ``stem``, recorded
    with its checksums (:func:`record_cache`; an unrecorded entry is discarded when the
    module loads, :func:`verify_cache`).

    The files are found by the names the record holds, not by listing numba's cache
    folder, which grows with every loop a user compiles (a preparation asks about each
    part of a loop).
    """
    try:
        recorded = json.loads(_manifest(stem).read_text())
    except (OSError, ValueError):
        return False
    if not isinstance(recorded, dict):
        return False
    folder = _numba_cache_folder()
    indexes = [name for name in recorded if name.endswith(".nbi")]
    return bool(indexes) and all((folder / name).is_file() for name in indexes)


# ------------------------------------------------------------------ compile-time estimates

#: The model of a compile's CPU time, fitted by ``benchmarks/bench_compile.py`` on this
#: project's blocks: a compiled function costs ``BASE + PER_KB`` × its size (the length of its
#: fingerprint, which holds the bytecode of the function, of what it closes over and of
#: every function it calls, in kB); a fused loop costs ``FUSED_FACTOR`` × the sum over its
#: blocks' functions; the runner of the linked loops, compiled once per install, a fixed
#: time (nsvctl's own block functions carry theirs: ``TableFunction.seconds``); a second
#: Python process, which compiles a share of those functions (:func:`linking.compile_tables`),
#: ``PROCESS`` seconds to start and import nsvctl, a forked one ``FORK`` seconds (numba's
#: first compile in it).
COMPILE_MODEL = {
    "base": 0.45,
    "per_kb": 0.10,
    "fused_factor": 0.8,
    "interpreter": 3.5,
    "process": 3.0,
    "fork": 0.5,
}


def seconds_text(estimate):
    """An estimate as a notice states it: one decimal below 10 s, whole seconds above."""
    return f"{estimate:.1f} s" if estimate < 10 else f"{estimate:.0f} s"


def functions_estimate(functions):
    """Estimated CPU seconds to compile ``functions`` (None entries skipped) on their own.

    Parameters
    ----------
    functions : sequence of callable or None
        Block functions (numba dispatchers).

    Returns
    -------
    float
        Seconds.
    """
    functions = [f for f in functions if f is not None]
    size = sum(len(fingerprint([f])[0]) - len(_SOURCES) for f in functions) / 1000
    return len(functions) * COMPILE_MODEL["base"] + COMPILE_MODEL["per_kb"] * size


def _pending_estimate(pending, runner=0.0):
    """Estimated seconds to wait for the parts ``pending`` (:func:`linking.pending`) and
    ``runner`` seconds of the interpreter's runner (:func:`_shared_estimate`)."""
    keys, rest = _pending_split(pending)
    return _shared_estimate(keys, rest + runner)


def _shared_estimate(keys, rest):
    """Estimated seconds to wait for nsvctl's table functions ``keys`` as :func:`linking.compile_tables`
    shares them between two processes, with ``rest`` seconds compiled here meanwhile."""
    start = _start_estimate()
    here, there = linking.table_shares(keys, rest, start)
    return max(
        rest + sum(t.seconds for t in here), sum(t.seconds for t in there) + start if there else 0.0
    )


def _start_estimate():
    """Estimated seconds before the second process of :func:`linking.compile_tables`
    compiles: forked (:func:`linking.forks`) or a new Python process."""
    return COMPILE_MODEL["fork" if linking.forks() else "process"]


def _pending_split(pending):
    """The keys of nsvctl's table functions among ``pending``, and the estimated seconds
    of the other parts."""
    return (
        [key for _, _, key, _ in pending if registry.table_function(key) is not None],
        sum(
            functions_estimate(functions)
            for _, _, key, functions in pending
            if registry.table_function(key) is None
        ),
    )


def compile_estimate(flat, tier, kind):
    """Estimated CPU seconds to compile the runner ``kind`` of a loop of tier ``tier``."""
    if tier == "linked":
        return COMPILE_MODEL["interpreter"]
    return COMPILE_MODEL["fused_factor"] * functions_estimate(_loop_functions(flat))


# ------------------------------------------------------------------ compiled loops

#: The tiers of the compiler: ``"linked"`` (blocks compiled one by one, cached per
#: block, called through their addresses: a new structure compiles only blocks no
#: loop used before) and ``"fused"`` (the whole loop as one compiled function: the
#: fastest step, a compile per structure).
TIERS = ("linked", "fused")


#: The runners of a loop module, by kind: one run, cases one after the other, cases in
#: threads.
RUNNERS = {"single": "integrate", "serial": "run_cases", "parallel": "run_cases_parallel"}


class CompiledLoop:
    """A compiled interconnection: its runners and what runs need to know.

    Attributes
    ----------
    system : control.InputOutputSystem
        The system it was compiled from (labels of the responses).
    flat : Flat
    order : list of int
        The output evaluation order (:func:`evaluation_order`).
    tier : {"linked", "fused"}
    module : module
        The module of the runners (``integrate``, ``run_cases``,
        ``run_cases_parallel``): the loop's own (fused) or the interpreter
        shared by every linked loop.
    program : tuple of ndarray
        The runners' ``prog`` argument: the wiring tables of a linked loop
        (:func:`nsvctl.engine.linking.program`), a placeholder for a fused one.
    key : str
        Structure hash (of the block functions and the wiring).
    compile_seconds : float
        CPU time spent compiling in this process (0 when the disk cache served).
    """

    def __init__(self, system, flat, order, tier, module, program, key):
        self.system, self.flat, self.order, self.tier = system, flat, order, tier
        self.module, self.program, self.key = module, program, key
        self.compile_seconds = 0.0

    @property
    def work_size(self):
        return int(self.flat.work[-1])

    def param_vector(self, params=None):
        """The loop's parameter vector: every leaf's defaults, updated by the keys of
        ``params`` that name it (checked by :func:`nsvctl.engine.simulate.system_params`)."""
        return np.concatenate(
            [leaf.param_vector(params) for leaf in self.flat.leaves] or [np.zeros(0)]
        )

    def ensure_compiled(self, kind="single", announce=True):
        """Compile (or load from numba's disk cache) the runner ``kind`` (``"single"``,
        ``"serial"`` or ``"parallel"``) for the types of the loop's runs; returns the CPU
        seconds it took (0 when it was ready), also added to :attr:`compile_seconds`.
        A compile over a second is announced (:func:`nsvctl.engine.notices.notice`)
        unless ``announce`` is False (the caller announced it)."""
        runner = _runner(self.module, kind)
        if runner.signatures:
            return 0.0
        stem = Path(runner.py_func.__code__.co_filename).stem
        if announce and not _runner_ready(runner):
            estimate = compile_estimate(self.flat, self.tier, kind)
            if estimate > 1.0:
                what = (
                    f"the fused runner ({kind}) of loop {self.system.name!r}"
                    if self.tier == "fused"
                    else f"nsvctl's runner ({kind}) of linked "
                    f"loops, once per install, for loop {self.system.name!r}"
                )
                where = runner.stats.cache_path  # None: compiled without the disk cache
                notice(
                    f"compiling {what}: about {seconds_text(estimate)}"
                    + (
                        ""
                        if where
                        else " (not cached: a block function's module cannot be imported again)"
                    )
                )
                log.debug("loop %r: the runner's cache: %s", self.system.name, where)
        start = time.process_time()
        if self.tier == "fused":
            with entry_lock(_numba_cache_folder(), stem):
                verify_cache(stem)  # whole, unless another process was writing it
                integrate.warm_up(self, kind)
                record_cache(stem)  # what the warm-up compiled is on disk now
        else:  # nsvctl's runners: numba's files checksummed,
            checked_entry(
                runner.py_func, lambda: integrate.warm_up(self, kind), whole_module=True
            )  # one entry (they call one another)
        spent = time.process_time() - start
        self.compile_seconds += spent
        log.debug(
            "loop %r: %s runner (%s) ready in %.2f s", self.system.name, self.tier, kind, spent
        )
        return spent


def _runner(module, kind):
    """The runner ``kind`` (:data:`RUNNERS`) of a loop module."""
    return getattr(module, RUNNERS[kind])


def _runner_ready(runner):
    """True if the runner ``runner`` is compiled in this process or has machine code on disk."""
    return bool(runner.signatures) or has_cache_entry(runner.py_func)


def _unique_names(flat, system):
    names = [leaf.name for leaf in flat.leaves]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(
            f"{system.name}: block names {dup} appear more than once; the compiler "
            "and params= address blocks by name (rename them)"
        )


def _cache_files(stem):
    return cache_entry_files(_numba_cache_folder(), stem)


def _manifest(stem):
    return cache_dir() / f"{stem}.sha256"  # in the folder load_module prepares


def record_cache(stem):
    """Write the checksums of numba's cache files of the generated module ``stem`` beside
    them (:func:`nsvctl.engine.compiled.record_entry`)."""
    record_entry(_numba_cache_folder(), stem, _manifest(stem))


def verify_cache(stem):
    """Discard numba's cache files of the generated module ``stem`` unless they have the
    checksums :func:`record_cache` wrote (:func:`nsvctl.engine.compiled.verify_entry`); True if
    it discarded them."""
    return verify_entry(_numba_cache_folder(), stem, _manifest(stem))


def load_module(name, source, functions=None, key=None):
    """Write (once) and import the generated module ``nsvctl_<name>``; ``functions``
    are registered under ``key`` first, for the module to read.

    A file whose text is not ``source`` (damaged) is written again, numba's cache
    files of the module are checked first (:func:`verify_cache`), and their
    checksums recorded once the module is imported (what a block module compiles
    then is on disk already).

    Parameters
    ----------
    name : str
        The module's name after ``nsvctl_`` (a hash of what it holds).
    source : str
        Its text.
    functions : list, optional
        Block functions the module reads (:func:`registered_functions`).
    key : str, optional
        The key they are registered under.

    Returns
    -------
    types.ModuleType
        The imported module.
    """
    if functions is not None:
        _REGISTRY[key] = functions
    path = prepared_cache_dir() / f"nsvctl_{name}.py"
    try:
        intact = path.read_text() == source
    except (OSError, UnicodeDecodeError):
        intact = False
    if not intact:
        if path.exists():
            notice(
                f"compile cache: the generated module {path.name} was damaged; it is written again"
            )
            log.debug("compile cache: rewriting %s", path)
            for stale in _cache_files(path.stem):
                stale.unlink(missing_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "w") as fh:
            fh.write(source)
        os.replace(tmp, path)  # atomic: concurrent processes write the same text
    with entry_lock(_numba_cache_folder(), path.stem):  # not while another writes it
        verify_cache(path.stem)
        spec = importlib.util.spec_from_file_location(path.stem, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[path.stem] = module
        spec.loader.exec_module(module)
        record_cache(path.stem)
    return module


# nsvctl's function tables generate their functions' modules in this cache too
registry.register_module_loader(load_module, fingerprint, cached_on_disk)


#: The per-step hook every loop module calls: the function of the hook registered with
#: the engine (:func:`nsvctl.engine.registry.step_hook`; nsvctl's streaming metrics, a
#: no-op for runs that pass no accumulator).
OBSERVE = ("nsvctl.engine.registry", "observe")


def _interpreter(observe):
    """The runners of every linked loop: ``nsvctl.engine.loop_template`` (cached by numba with
    nsvctl's own modules, compiled once per install)."""
    if observe != OBSERVE:
        raise ValueError(
            f"observe={observe!r}: the linked tier runs the hook {OBSERVE} "
            "only; compile with tier='fused' for another hook"
        )
    return importlib.import_module("nsvctl.engine.loop_template")


def _link(system, flat, order, observe, runner=None):
    """The linked :class:`CompiledLoop`: each block's functions compiled (or loaded), and
    the interpreter's ``runner`` (a kind of :data:`RUNNERS`) while nsvctl's tables compile
    in a second process.  A model stage whose values the loop copies from an earlier one
    (:func:`model_plan`) is not compiled."""
    plan = model_plan(flat, order)
    pending = linking.pending(flat.leaves, fingerprint, cached_on_disk, plan)
    keys, rest = _pending_split(pending)
    interpreter = _interpreter(observe)
    if runner is not None and keys and not _runner_ready(_runner(interpreter, runner)):
        rest += COMPILE_MODEL["interpreter"]  # it compiles meanwhile too
    else:
        runner = None
    estimate = _shared_estimate(keys, rest)
    if estimate > 1.0:
        names = [f"{kind} of {name}" for name, kind, key, _ in pending if key not in keys] + [
            f"nsvctl's block functions {', '.join(registry.table_function(key).name for key in keys)} "
            "(once per install)"
        ] * bool(keys)
        names += [f"nsvctl's runner ({runner}) of linked loops (once per install)"] * bool(runner)
        notice(
            f"compiling {len(pending) + bool(runner)} new part(s) of loop {system.name!r} "
            f"({', '.join(names)}): about {seconds_text(estimate)}, once (cached)"
        )
        log.debug("loop %r: compile cache %s", system.name, cache_dir())

    def meanwhile():  # while a second process compiles its share of the tables
        spent = sum(
            linking.block_addresses(
                leaf, load_module, fingerprint, tables=False, model=b not in plan
            )[1]
            for b, leaf in enumerate(flat.leaves)
        )
        if runner is not None:  # its types are every linked loop's: addresses not needed
            stand_in = linking.program(flat, order, [{"model": 0}] * len(flat.leaves), plan)
            spent += CompiledLoop(
                system, flat, order, "linked", interpreter, stand_in, ""
            ).ensure_compiled(runner, announce=False)
        return spent

    spent, addresses = linking.compile_tables(keys, meanwhile, rest, _start_estimate()), []
    for b, leaf in enumerate(flat.leaves):
        address, seconds = linking.block_addresses(
            leaf, load_module, fingerprint, model=b not in plan
        )
        addresses.append(address)
        spent += seconds
    program = linking.program(flat, order, addresses, plan)
    blocks = [[key for _, key, _, _ in linking.parts(leaf, fingerprint)] for leaf in flat.leaves]
    wiring = [array.tobytes().hex() for array in program[2:]] + [
        np.delete(program[1], 1, axis=1).tobytes().hex()
    ]  # not the addresses
    loop = CompiledLoop(
        system, flat, order, "linked", interpreter, program, hash_key(blocks, wiring, observe)
    )
    loop.compile_seconds = spent
    return loop


def _loop_functions(flat):
    """Every function a fused loop calls: each leaf's update, output and model stage."""
    return [
        f
        for leaf in flat.leaves
        for f in (leaf.compiled_update, leaf.compiled_output, leaf.model and leaf.model.compiled)
    ]


def _fuse(prep, observe):
    """The fused :class:`CompiledLoop` of a :class:`Preparation` (its module written and
    imported, not yet compiled)."""
    system, flat, order = prep.system, prep.flat, prep.order
    functions = _loop_functions(flat)
    key, cacheable = prep.fused_key(observe)
    if key not in _LOADED:
        source = generate_source(flat, order, key, observe)
        if not cacheable:  # a block function from a module numba cannot import again
            source = source.replace("cache=True", "cache=False")
            log.info(
                "loop %s: a block function's module is not importable (not in "
                "sys.modules); compiled without the disk cache",
                system.name,
            )
        _LOADED[key] = load_module(f"loop_{key}", source, functions, key)
    return CompiledLoop(
        system, flat, order, "fused", _LOADED[key], np.zeros(0, dtype=np.int64), key
    )


def fused_ready(system, observe=OBSERVE):
    """True if the fused loop of ``system`` is compiled, in this process (any of its
    runners) or on disk (looked up once per system object).

    Parameters
    ----------
    system
        As in :func:`prepared`.
    observe : tuple of (str, str)
        The per-step hook (:data:`OBSERVE`).

    Returns
    -------
    bool
    """
    return prepared(system).fused_ready(observe)


#: What the linked tier costs per grid point more than the fused one (CPU s; about 0.2 µs on
#: the README's §3 loop and 1-2 µs on the §5 cascade, ``benchmarks/bench_compile.py``).
LINKED_EXTRA_PER_POINT = 1e-6


def choose_tier(system, observe=OBSERVE, work=0, expected_work=0):
    """The tier that gives the results of ``system`` soonest, by :data:`COMPILE_MODEL`:
    ``"fused"`` when its machine code is at hand, else whichever costs less, the fused
    compile or the linked tier's (the blocks no loop compiled before, the interpreter if
    it is not compiled) plus its extra cost per point (:data:`LINKED_EXTRA_PER_POINT`)
    over the work that counts.

    That work is the larger of ``expected_work`` (what the caller declares it will run
    on this structure in all) and, by the ski-rental rule, the points this object ran on
    the linked tier in this process (:attr:`Preparation.linked_work`) plus ``work``: a
    caller that repeats calls on one system object ends on the fused tier once the
    linked tier's extra cost so far reaches the fused compile, which costs at most twice
    the best choice in hindsight (the runs count themselves: :func:`count_work`).
    What the choice reads of the system is found once per system object
    (:func:`prepared`).

    Parameters
    ----------
    system
        As in :func:`prepared`.
    observe : tuple of (str, str)
        The per-step hook (:data:`OBSERVE`).
    work : int
        Grid points (cases times steps) this call integrates.
    expected_work : int
        Grid points the caller will integrate on this structure in all, this call's
        included (0: not known).

    Returns
    -------
    str
        ``"fused"`` or ``"linked"``.
    """
    prep = prepared(system)
    if observe != OBSERVE or prep.fused_ready(observe):  # the linked tier runs OBSERVE only
        return "fused"
    costs = tier_costs(system, observe, work, expected_work)
    return "fused" if costs["fused"] < costs["linked"] else "linked"


def tier_costs(system, observe=OBSERVE, work=0, expected_work=0):
    """What each compiled tier costs before and beyond the fused run of ``system``, by
    :data:`COMPILE_MODEL` (CPU s): ``"fused"`` its compile (0 when its machine code is
    at hand), ``"linked"`` the blocks no loop compiled before, the interpreter if it is
    not compiled, and :data:`LINKED_EXTRA_PER_POINT` over the work that counts (as in
    :func:`choose_tier`, which compares them).

    Parameters
    ----------
    system, observe, work, expected_work
        As in :func:`choose_tier`.

    Returns
    -------
    dict
        ``{"fused": seconds, "linked": seconds}``.
    """
    prep = prepared(system)
    flat = prep.flat
    if "interpreter_ready" not in prep.__dict__:  # looked up once per object
        prep.interpreter_ready = _runner_ready(_interpreter(observe).integrate)
    runner = 0.0 if prep.interpreter_ready else COMPILE_MODEL["interpreter"]
    counted = max(prep.linked_work + work, expected_work)
    linked = (
        runner
        if (observe, "linked") in prep.loops
        else _pending_estimate(
            linking.pending(flat.leaves, fingerprint, cached_on_disk, prep.plan), runner
        )
    ) + counted * LINKED_EXTRA_PER_POINT
    if "fused_estimate" not in prep.__dict__:
        prep.fused_estimate = compile_estimate(flat, "fused", "single")
    fused = (
        0.0
        if (observe, "fused") in prep.loops or prep.fused_ready(observe)
        else prep.fused_estimate
    )
    return {"fused": fused, "linked": linked}


def count_work(system, loop, work):
    """Count ``work`` grid points run on ``loop``, the :class:`CompiledLoop` of ``system``:
    on the linked tier they add to :attr:`Preparation.linked_work`, which
    :func:`choose_tier` reads.

    Parameters
    ----------
    system
        As in :func:`prepared`.
    loop : CompiledLoop
    work : int
        Grid points (cases times steps) run.
    """
    if loop.tier == "linked":
        prepared(system).linked_work += int(work)


def compile_system(system, observe=OBSERVE, tier="linked", runner=None):
    """The :class:`CompiledLoop` of a compiled block or an interconnection of them.

    Parameters
    ----------
    system : CompiledSystem or control.InterconnectedSystem
        Every leaf must be a compiled block.
    observe : (module, function)
        The per-step hook the integrators call, ``f(acc, t, w, mp)``
        (default: the registered hook, :data:`OBSERVE`).
    tier : {"linked", "fused"}
        See :data:`TIERS`.
    runner : {None, "single", "serial", "parallel"}
        The runner (:data:`RUNNERS`) the caller runs first: a linked loop whose blocks
        wait for nsvctl's tables compiles it meanwhile (otherwise
        :meth:`CompiledLoop.ensure_compiled` does, as for any other).

    Returns
    -------
    CompiledLoop
        Built once per system object (and :func:`stamp`), hook and tier.

    Raises
    ------
    ValueError
        A leaf that is not compiled (named), duplicate block names, or an
        algebraic loop.
    """
    if tier not in TIERS:
        raise ValueError(f"tier={tier!r}: must be one of {TIERS}")
    prep = prepared(system)
    cached = prep.loops.get((observe, tier))
    if cached is not None:
        return cached
    system = prep.system
    reason = prep.reason
    if reason:
        raise ValueError(f"{system.name}: cannot compile: {reason}")
    if system.isdtime(strict=True):
        raise ValueError(f"{system.name}: must be continuous-time (dt=0), got dt={system.dt}")
    flat = prep.flat
    _unique_names(flat, system)
    order = prep.order
    loop = _link(system, flat, order, observe, runner) if tier == "linked" else _fuse(prep, observe)
    prep.loops[(observe, tier)] = loop
    return loop
