"""The compiler: one fused, compiled right-hand side for any interconnection of compiled blocks.

:func:`compile_system` takes a `control.InterconnectedSystem` (nested ones are
flattened) or a single :class:`~nsvctl.system.CompiledSystem` and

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
   :mod:`nsvctl.integrate` bound to it — and imports it.

The module's file name is a hash of everything the machine code depends on
(the generated text, the bytecode, constants and closure values of every block
function, nsvctl's own sources), and numba caches its machine code next to it,
so a second process that builds the same loop compiles nothing.  The files live
in ``$NSVCTL_CACHE_DIR`` (default ``$XDG_CACHE_HOME/nsvctl`` or
``~/.cache/nsvctl``).
"""

import hashlib
import importlib.util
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
from . import integrate

__all__ = ["Flat", "flatten", "evaluation_order", "compile_system", "CompiledLoop",
           "cache_dir", "registered_functions", "why_not_compilable"]

log = logging.getLogger("nsvctl")

_REGISTRY = {}          # structure hash -> block functions, read by the generated module
_LOADED = {}            # structure hash -> CompiledLoop


def cache_dir():
    """Folder of the generated loop modules and their numba cache."""
    root = os.environ.get("NSVCTL_CACHE_DIR")
    if not root:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        root = os.path.join(base, "nsvctl")
    return Path(root)


def registered_functions(key):
    """The block functions of the loop with structure hash ``key`` (for the generated module)."""
    return _REGISTRY[key]


# ------------------------------------------------------------------ flattening

class Flat:
    """A system as leaf blocks and linear maps between their signals.

    Attributes
    ----------
    leaves : list of CompiledSystem
        In python-control's state order.
    leaf_input, leaf_output, state : ndarray of int
        Offsets of each leaf's inputs, outputs and states in the stacked
        vectors LU, LY and x.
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


def _block_diag(mats, rows, cols):
    out = np.zeros((sum(rows), sum(cols)))
    r = c = 0
    for m, nr, nc in zip(mats, rows, cols):
        out[r:r + nr, c:c + nc] = m
        r, c = r + nr, c + nc
    return out


def why_not_compilable(system):
    """None if every leaf of ``system`` is a compiled block, else the reason (naming the block)."""
    if isinstance(system, control.InterconnectedSystem):
        for sub in system.syslist:
            reason = why_not_compilable(sub)
            if reason:
                return reason
        return None
    if not isinstance(system, CompiledSystem):
        return (f"block {system.name!r} is a {type(system).__name__}, not a compiled block "
                "(make it with nsvctl.compiled_system)")
    if not system.compiled:
        return f"block {system.name!r}: {system.why_not_compiled}"
    return None


def flatten(system):
    """The :class:`Flat` form of a compiled block or a (nested) interconnection of them."""
    if isinstance(system, CompiledSystem):
        return Flat([system], np.zeros((system.ninputs, system.noutputs)), np.eye(system.ninputs),
                    np.eye(system.noutputs), np.zeros((system.noutputs, system.ninputs)))
    if not isinstance(system, control.InterconnectedSystem):
        raise ValueError(why_not_compilable(system))
    subs = [flatten(s) for s in system.syslist]
    nu = [s.Ein.shape[1] for s in subs]                 # inputs of each subsystem
    ny = [s.Cout.shape[0] for s in subs]
    nlu = [s.Cin.shape[0] for s in subs]
    nly = [s.Cin.shape[1] for s in subs]
    Cin = _block_diag([s.Cin for s in subs], nlu, nly)
    Ein = _block_diag([s.Ein for s in subs], nlu, nu)
    Cout = _block_diag([s.Cout for s in subs], ny, nly)
    Dout = _block_diag([s.Dout for s in subs], ny, nu)
    CM, IM, OM = system.connect_map, system.input_map, system.output_map
    # u_sub = CM (Cout LY + Dout u_sub) + IM u  ->  u_sub = A LY + B u
    lhs = np.eye(sum(nu)) - CM @ Dout
    try:
        A, B = ((CM @ Cout, IM) if not Dout.any() else
                (np.linalg.solve(lhs, CM @ Cout), np.linalg.solve(lhs, IM)))
    except np.linalg.LinAlgError:
        raise ValueError(f"{system.name}: the inputs of its subsystems are an algebraic loop "
                         "through their direct input-to-output paths") from None
    OMy, OMu = OM[:, :sum(ny)], OM[:, sum(ny):]
    return Flat([leaf for s in subs for leaf in s.leaves], Cin + Ein @ A, Ein @ B,
                OMy @ (Cout + Dout @ A) + OMu @ A, OMy @ Dout @ B + OMu @ B)


def evaluation_order(flat):
    """Order of the leaves' output evaluations: a feedthrough block after its drivers.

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
        drivers.append({int(np.searchsorted(flat.leaf_output, j, side="right")) - 1
                        for j in used})
    order, done = [], set()
    while len(order) < len(leaves):
        ready = [b for b in range(len(leaves)) if b not in done and drivers[b] <= done]
        if not ready:
            stuck = [leaves[b].name for b in range(len(leaves)) if b not in done]
            raise ValueError(f"algebraic loop: the outputs of blocks {stuck} feed through "
                             "to each other (a block whose output does not read its input "
                             "must say feedthrough=False)")
        order += ready
        done.update(ready)
    return order


# ------------------------------------------------------------------ code generation

def _linear_terms(row, name):
    terms = []
    for j in np.flatnonzero(row):
        c = float(row[j])
        terms.append(f"{name}[{j}]" if c == 1.0 else f"-{name}[{j}]" if c == -1.0
                     else f"{c!r} * {name}[{j}]")
    return terms


def _gather(flat, b, lines, indent, which):
    for i in flat.leaf_input[b] + np.asarray(which, dtype=int):
        terms = _linear_terms(flat.Cin[i], "LY") + _linear_terms(flat.Ein[i], "u")
        lines.append(f"{indent}LU[{i}] = {' + '.join(terms) if terms else '0.0'}")


def _call(flat, b, role, params, work):
    leaf = flat.leaves[b]
    x = f"x[{flat.state[b]}:{flat.state[b + 1]}]"
    u = f"LU[{flat.leaf_input[b]}:{flat.leaf_input[b + 1]}]"
    p = f"P[{params[b]}:{params[b + 1]}]"
    w = f"W[{work[b]}:{work[b + 1]}], " if leaf.work else ""
    out = (f"dx[{flat.state[b]}:{flat.state[b + 1]}]" if role == "update"
           else f"LY[{flat.leaf_output[b]}:{flat.leaf_output[b + 1]}]")
    return f"    b{b}_{role}(t, {x}, {u}, {p}, {w}{out})"


def generate_source(flat, order, key, observe):
    """The text of the loop module (see the module docstring)."""
    leaves = flat.leaves
    params = np.cumsum([0] + [len(b.param_vector()) for b in leaves])
    nly, nlu = int(flat.leaf_output[-1]), int(flat.leaf_input[-1])
    work = nly + nlu + np.cumsum([0] + [b.work for b in leaves])
    lines = [f"# nsvctl loop module {key}: generated by nsvctl.codegen, do not edit.",
             "import numpy as np",
             "from numba import njit, prange",
             "from nsvctl.codegen import registered_functions",
             "from nsvctl.integrate import bounded, flush_records, unowned",
             f"from {observe[0]} import {observe[1]} as _observe",
             f"_f = registered_functions({key!r})"]
    for b, leaf in enumerate(leaves):
        lines.append(f"b{b}_update, b{b}_output = _f[{2 * b}], _f[{2 * b + 1}]   "
                     f"# {leaf.name}")
    lines += ["", f"NY, NLY, NLU, NW = {flat.Cout.shape[0]}, {nly}, {nlu}, {int(work[-1])}",
              f"CHUNK = {integrate.CHUNK}", "",
              "@njit(cache=True, error_model='numpy')",
              "def rhs(t, x, u, P, W, dx, y, full):",
              "    LY, LU = W[0:NLY], W[NLY:NLY + NLU]"]
    for b in order:
        leaf = leaves[b]
        lines.append(f"    # {leaf.name}: output")
        _gather(flat, b, lines, "    ", leaf.feedthrough_inputs)
        if leaf.compiled_output is None:
            for i in range(leaf.nstates):
                lines.append(f"    LY[{flat.leaf_output[b] + i}] = x[{flat.state[b] + i}]")
        else:
            lines.append(_call(flat, b, "output", params, work))
    for b, leaf in enumerate(leaves):
        if leaf.nstates:
            lines.append(f"    # {leaf.name}: state derivative")
            _gather(flat, b, lines, "    ", [i for i in range(leaf.ninputs)
                                             if i not in leaf.feedthrough_inputs])
            lines.append(_call(flat, b, "update", params, work))
    lines.append("    if full:")
    for i in range(flat.Cout.shape[0]):
        terms = _linear_terms(flat.Cout[i], "LY") + _linear_terms(flat.Dout[i], "u")
        lines.append(f"        y[{i}] = {' + '.join(terms) if terms else '0.0'}")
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
    consts = [(_code(c, seen) if isinstance(c, types.CodeType) else repr(c))
              for c in code.co_consts]
    return f"{code.co_code.hex()}:{consts}:{code.co_names}"


def _nsvctl_sources():
    digest = hashlib.sha256()
    for path in sorted(Path(__file__).parent.glob("*.py")):
        digest.update(path.read_bytes())
    return digest.hexdigest()


_SOURCES = _nsvctl_sources()


# ------------------------------------------------------------------ compiled loops

class CompiledLoop:
    """A compiled interconnection: its generated module and what runs need to know.

    Attributes
    ----------
    system : control.InputOutputSystem
        The system it was compiled from (labels of the responses).
    flat : Flat
    module : module
        The generated module (``rhs``, ``integrate``, ``run_cases``, ...).
    key : str
        Structure hash.
    path : pathlib.Path
        The generated file.
    compile_seconds : float
        Time spent compiling in this process (0 when numba's disk cache served).
    """

    def __init__(self, system, flat, module, key, path):
        self.system, self.flat, self.module, self.key, self.path = system, flat, module, key, path
        self.compile_seconds = 0.0

    @property
    def work_size(self):
        return self.module.NW

    def param_vector(self, params=None):
        """The loop's parameter vector: every leaf's defaults, updated by the keys of
        ``params`` that name it (checked by :func:`nsvctl.simulate.system_params`)."""
        return np.concatenate([leaf.param_vector(params) for leaf in self.flat.leaves]
                              or [np.zeros(0)])

    def ensure_compiled(self, kind="single"):
        """Compile (or load from numba's disk cache) the runner ``kind`` (``"single"``,
        ``"serial"`` or ``"parallel"``) with a one-point run; returns the seconds it took
        (0 when it was ready), also added to :attr:`compile_seconds`."""
        runner = {"single": self.module.integrate, "serial": self.module.run_cases,
                  "parallel": self.module.run_cases_parallel}[kind]
        if runner.signatures:
            return 0.0
        cache = Path(runner.stats.cache_path)
        if not list(cache.glob(f"{self.path.stem}.{runner.py_func.__name__}-*.nbi")):
            log.info("compiling loop %r for the first time (about %d s; cached after that in "
                     "%s)", self.system.name, 5 + 1.2 * len(self.flat.leaves), cache_dir())
        start = time.perf_counter()
        integrate.warm_up(self, kind)
        spent = time.perf_counter() - start
        self.compile_seconds += spent
        if spent > 1.0:
            log.info("compiled loop %r (%s runs) in %.1f s", self.system.name, kind, spent)
        return spent


def _unique_names(flat, system):
    names = [leaf.name for leaf in flat.leaves]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"{system.name}: block names {dup} appear more than once; the compiler "
                         "and params= address blocks by name (rename them)")


def _load(key, source):
    """Write (once) and import the loop module ``key``."""
    path = cache_dir() / f"nsvctl_loop_{key}.py"
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "w") as fh:
            fh.write(source)
        os.replace(tmp, path)                 # atomic: concurrent processes write the same text
    name = path.stem
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module, path


#: The per-step hook every loop module calls: the streaming metrics of
#: :mod:`nsvctl.metrics` (a no-op for runs that pass no accumulator).
OBSERVE = ("nsvctl.metrics", "accumulate")


def compile_system(system, observe=OBSERVE):
    """The :class:`CompiledLoop` of a compiled block or an interconnection of them.

    Parameters
    ----------
    system : CompiledSystem or control.InterconnectedSystem
        Every leaf must be a compiled block.
    observe : (module, function)
        The per-step hook the integrators call, ``f(acc, t, w, mp)``
        (e.g. the streaming metrics of :mod:`nsvctl.metrics`).

    Returns
    -------
    CompiledLoop
        Built once per system object and hook; the generated module once per
        process and structure.

    Raises
    ------
    ValueError
        A leaf that is not compiled (named), duplicate block names, or an
        algebraic loop.
    """
    cached = getattr(system, "_nsvctl_compiled", {}).get(observe)
    if cached is not None:
        return cached
    reason = why_not_compilable(system)
    if reason:
        raise ValueError(f"{system.name}: cannot compile: {reason}")
    if system.isdtime(strict=True):
        raise ValueError(f"{system.name}: must be continuous-time (dt=0), got dt={system.dt}")
    flat = flatten(system)
    _unique_names(flat, system)
    order = evaluation_order(flat)
    functions = [f for leaf in flat.leaves for f in (leaf.compiled_update, leaf.compiled_output)]
    seen = set()
    fingerprint = "|".join([_SOURCES, generate_source(flat, order, "", observe)]
                           + [_fingerprint(f, seen) for f in functions])
    cacheable = "uncacheable" not in seen
    key = hashlib.sha256(f"{fingerprint}|{cacheable}".encode()).hexdigest()[:24]
    if key not in _LOADED:
        _REGISTRY[key] = functions
        source = generate_source(flat, order, key, observe)
        if not cacheable:      # a block function from a module numba cannot import again
            source = source.replace("cache=True", "cache=False")
            log.info("loop %s: a block function's module is not importable (not in "
                     "sys.modules); compiled without the disk cache", system.name)
        module, path = _load(key, source)
        _LOADED[key] = CompiledLoop(system, flat, module, key, path)
        log.debug("loop %s: module %s", system.name, path)
    loop = _LOADED[key]
    if loop.system is not system:
        loop = CompiledLoop(system, flat, loop.module, key, loop.path)
    system._nsvctl_compiled = {**getattr(system, "_nsvctl_compiled", {}), observe: loop}
    return loop
