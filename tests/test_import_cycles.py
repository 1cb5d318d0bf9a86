"""No two modules of nsvctl (nsvctl.analysis included) import each other.

Read statically from the sources (``ast``, nothing imported): every ``import`` and
``from ... import`` anywhere in a module counts, those inside a function too (a lazy
import only hides a cycle until the function runs). ``from package import name``
counts as importing the module ``package.name`` when that is a module, else the
package's ``__init__``. A package's ``__init__`` that a module's own import path runs is
not counted (it is not the module's choice), nor is the import of a deprecation alias (in
a function that warns with ``DeprecationWarning``): it goes with the alias.
"""

import ast
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]
#: Source folder -> the package name it installs as (pyproject's package-dir).
PACKAGE_FOLDERS = {ROOT / "nsvctl": "nsvctl", ROOT / "analysis": "nsvctl.analysis"}


def _modules():
    """``{module name: (path, is_package)}`` of every source file of nsvctl."""
    modules = {}
    for folder, package in PACKAGE_FOLDERS.items():
        for path in sorted(folder.rglob("*.py")):
            parts = list(path.relative_to(folder).with_suffix("").parts)
            is_package = parts[-1] == "__init__"
            if is_package:
                parts = parts[:-1]
            modules[".".join([package, *parts])] = (path, is_package)
    return modules


def import_statements(name, path, is_package, known):
    """Every import of an nsvctl module in module ``name`` (file ``path``), as
    ``[(imported module, the import statement, the function it sits in or None)]``."""
    package = name if is_package else name.rpartition(".")[0]
    found = []

    def targets(node):
        if isinstance(node, ast.Import):
            return [alias.name for alias in node.names]
        if node.level:
            base = package.split(".")
            base = base[: len(base) - (node.level - 1)]
            source = ".".join(base + ([node.module] if node.module else []))
        else:
            source = node.module
        return [
            f"{source}.{alias.name}" if f"{source}.{alias.name}" in known else source
            for alias in node.names
        ]

    def visit(node, function):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                found.extend(
                    (m, child, function) for m in targets(child) if m in known and m != name
                )
            visit(
                child,
                child if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)) else function,
            )

    visit(ast.parse(path.read_text(), str(path)), None)
    return found


def is_deprecation_alias(function):
    """True if ``function`` (an ``ast`` function or None) warns with DeprecationWarning: the
    alias of a name that moved, whose import goes with the alias."""
    return function is not None and any(
        isinstance(node, ast.Name) and node.id == "DeprecationWarning"
        for node in ast.walk(function)
    )


def _imported(name, path, is_package, known):
    """The nsvctl modules that module ``name`` (file ``path``) imports, apart from the
    imports of its deprecation aliases (:func:`is_deprecation_alias`)."""
    return {
        m
        for m, _, function in import_statements(name, path, is_package, known)
        if not is_deprecation_alias(function)
    }


def import_graph():
    """``{module: set of nsvctl modules it imports}``."""
    known = _modules()
    return {
        name: _imported(name, path, is_package, known) for name, (path, is_package) in known.items()
    }


def test_graph_sees_lazy_and_relative_imports():
    graph = import_graph()
    assert "nsvctl.analysis.tune" in graph
    # tune draws its figures with tune_report's functions, imported inside _finish.
    assert "nsvctl.analysis.tune_report" in graph["nsvctl.analysis.tune"]
    assert all(m in graph for targets in graph.values() for m in targets)


def test_no_two_modules_import_each_other():
    graph = import_graph()
    pairs = sorted(
        {
            tuple(sorted((a, b)))
            for a, targets in graph.items()
            for b in targets
            if a in graph.get(b, ())
        }
    )
    assert not pairs, f"modules that import each other: {pairs}"
