"""No module of nsvctl imports one of a higher layer.

The layers, from the ground up (:data:`LAYERS`): the base (``nsvctl.validate``,
``nsvctl.extras``, ``nsvctl.interrupts``), the engine, the blocks, the vehicles, the
studies and the files, the package's public API (``nsvctl`` itself), the analyses, and the command line
(``nsvctl.cli``, ``nsvctl.cli_options``, ``nsvctl.__main__`` and every ``*_cli``
module, which adds a subcommand). A module may import its own layer and those
below it.

The imports are read statically by :func:`test_import_cycles.import_statements`
(lazy imports inside functions count), and so are the module names that a module
writes into the code it generates or imports by name: a string (not a docstring)
that is an nsvctl module path (``"nsvctl.engine.loop_template"``) or holds an import
of one (``"from nsvctl.engine.compiled import param_record"``).

A deprecation alias of a name moved up a layer is excused
(:data:`DEPRECATED_ALIASES`): its import sits in a function that warns with
``DeprecationWarning``, and the alias goes with the release that removes it.  The test fails on any other upward edge.
"""

import ast
import re

from test_import_cycles import _modules, import_statements, is_deprecation_alias

#: The layers, lowest first.
LAYERS = (
    "base",
    "engine",
    "blocks",
    "vehicles",
    "studies and files",
    "public API",
    "analysis",
    "command line",
)

_SUBPACKAGE_LAYERS = {
    "engine": "engine",
    "blocks": "blocks",
    "vehicles": "vehicles",
    "studies": "studies and files",
    "files": "studies and files",
    "analysis": "analysis",
}
_COMMAND_LINE = {"nsvctl.cli", "nsvctl.cli_options", "nsvctl.__main__"}

#: Upward edges that only a deprecation alias makes (removed in 0.5.0), and the new home
#: of what they reach.
DEPRECATED_ALIASES = {
    (
        "nsvctl.blocks.loops",
        "nsvctl.vehicles.cascade",
    ): "the §4 cascade's names (nsv_cascade, ...): nsvctl.vehicles.cascade",
    (
        "nsvctl.blocks.lqr_weights",
        "nsvctl.analysis.lqr",
    ): "LQRBaseline.design, .loop: nsvctl.analysis.lqr.design_baseline, baseline_loop",
    (
        "nsvctl.blocks.params",
        "nsvctl.vehicles.protocol",
    ): "VEHICLE_OPTIONS: nsvctl.vehicles.protocol.vehicle_model(name).options",
}

#: Modules whose strings name modules as data, not as generated code: the table of the 0.2.0
#: paths (each imported only when a user imports its old path, by importlib).
PATH_TABLES = {"nsvctl._deprecated"}

_MODULE_PATH = re.compile(r"^\s*(nsvctl(?:\.\w+)+)\s*$")
_IMPORT_TEXT = re.compile(r"\b(?:from|import)\s+(nsvctl(?:\.\w+)+)")


def layer(module):
    """The layer (an entry of :data:`LAYERS`) of the nsvctl module ``module``."""
    if module in ("nsvctl.validate", "nsvctl.extras", "nsvctl.interrupts", "nsvctl._deprecated"):
        return "base"
    if module in _COMMAND_LINE or module.endswith("_cli"):
        return "command line"
    if module == "nsvctl":
        return "public API"
    parts = module.split(".")
    if len(parts) < 2 or parts[1] not in _SUBPACKAGE_LAYERS:
        raise ValueError(f"module {module!r} has no layer: give it one in tests/test_layering.py")
    return _SUBPACKAGE_LAYERS[parts[1]]


def _docstrings(tree):
    """The ids of the docstring nodes of a module, its classes and functions."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                out.add(id(body[0].value))
    return out


def named_modules(name, path, known):
    """The nsvctl modules (other than the package itself) that the strings of module
    ``name`` name as code: ``[(module, line)]``."""
    tree = ast.parse(path.read_text(), str(path))
    skip = _docstrings(tree)
    found = []
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Constant) and isinstance(node.value, str)) or id(node) in skip:
            continue
        texts = [m.group(1) for m in [_MODULE_PATH.match(node.value)] if m]
        texts += _IMPORT_TEXT.findall(node.value)
        for text in texts:
            parts = text.split(".")
            module = next(
                (
                    ".".join(parts[:k])
                    for k in range(len(parts), 1, -1)
                    if ".".join(parts[:k]) in known
                ),
                None,
            )
            if module is not None and module != name:
                found.append((module, node.lineno))
    return found


def upward_edges(modules=None):
    """Every import or named module that runs from a lower layer to a higher one:
    ``({(module, imported): [line, ...]}, {(module, imported): [line, ...]})``, the
    edges and, apart, those only a deprecation alias of :data:`DEPRECATED_ALIASES` makes."""
    known = _modules() if modules is None else modules
    edges, aliases = {}, {}
    for name, (path, is_package) in known.items():
        rank = LAYERS.index(layer(name))
        found = [
            (m, node.lineno, function)
            for m, node, function in import_statements(name, path, is_package, known)
        ]
        if name not in PATH_TABLES:
            found += [(m, line, None) for m, line in named_modules(name, path, known)]
        for target, line, function in found:
            if LAYERS.index(layer(target)) <= rank:
                continue
            alias = (name, target) in DEPRECATED_ALIASES and is_deprecation_alias(function)
            (aliases if alias else edges).setdefault((name, target), []).append(line)
    return edges, aliases


def test_every_module_has_a_layer():
    for name in _modules():
        assert layer(name) in LAYERS


def test_reader_sees_lazy_imports_and_generated_code(tmp_path):
    folder = tmp_path / "nsvctl"
    (folder / "engine").mkdir(parents=True)
    (folder / "studies").mkdir()
    for path in ("__init__.py", "engine/__init__.py", "studies/__init__.py", "studies/metrics.py"):
        (folder / path).write_text('"""A module."""\n')
    (folder / "engine" / "run.py").write_text(
        '"""Mentions nsvctl.studies.metrics in its docstring only."""\n'
        "def hook():\n"
        "    from ..studies import metrics\n"
        "    return metrics\n"
        'HEADER = ["from nsvctl.studies.metrics import accumulate as _observe"]\n'
        'HOOK = ("nsvctl.studies.metrics", "accumulate")\n'
    )
    known = {}
    for path in sorted(folder.rglob("*.py")):
        parts = list(path.relative_to(folder).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        known[".".join(["nsvctl", *(parts[:-1] if is_package else parts)])] = (path, is_package)
    edges, aliases = upward_edges(known)
    assert edges == {("nsvctl.engine.run", "nsvctl.studies.metrics"): [3, 5, 6]}
    assert aliases == {}


def test_no_module_imports_a_higher_layer():
    edges, _ = upward_edges()
    listed = [
        f"{a} ({layer(a)}) -> {b} ({layer(b)}), line {', '.join(map(str, sorted(set(lines))))}"
        for (a, b), lines in sorted(edges.items())
    ]
    assert not listed, "imports from a lower layer to a higher one:\n" + "\n".join(listed)


def test_the_engine_imports_only_itself_and_the_base():
    edges, _ = upward_edges()
    assert not [edge for edge in edges if layer(edge[0]) in ("base", "engine")]


def test_deprecation_aliases_are_listed_while_they_exist():
    _, aliases = upward_edges()
    assert set(aliases) == set(DEPRECATED_ALIASES), (
        "DEPRECATED_ALIASES lists an alias that is gone: remove it from the list"
    )
