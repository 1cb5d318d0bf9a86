"""No two modules of nsvctl (nsvctl.analysis included) import each other.

Read statically from the sources (``ast``, nothing imported): every ``import`` and
``from ... import`` anywhere in a module counts, those inside a function too (a lazy
import only hides a cycle until the function runs). ``from package import name``
counts as importing the module ``package.name`` when that is a module, else the
package's ``__init__``. A package's ``__init__`` that a module's own import path
runs is not counted (it is not the module's choice).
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


def _imported(name, path, is_package, known):
    """The nsvctl modules that module ``name`` (file ``path``) imports."""
    package = name if is_package else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module
            for alias in node.names:
                child = f"{source}.{alias.name}"
                found.add(child if child in known else source)
    return {m for m in found if m in known and m != name}


def import_graph():
    """``{module: set of nsvctl modules it imports}``."""
    known = _modules()
    return {name: _imported(name, path, is_package, known)
            for name, (path, is_package) in known.items()}


def test_graph_sees_lazy_and_relative_imports():
    graph = import_graph()
    assert "nsvctl.analysis.tune" in graph
    # tune draws its figures with tune_report's functions, imported inside _finish.
    assert "nsvctl.analysis.tune_report" in graph["nsvctl.analysis.tune"]
    assert all(m in graph for targets in graph.values() for m in targets)


def test_no_two_modules_import_each_other():
    graph = import_graph()
    pairs = sorted({tuple(sorted((a, b))) for a, targets in graph.items() for b in targets
                    if a in graph.get(b, ())})
    assert not pairs, f"modules that import each other: {pairs}"
