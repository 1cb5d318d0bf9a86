"""Every public function of nsvctl and nsvctl.analysis documents its parameters and what it
returns, in numpydoc sections (as python-control does): a ``Parameters`` section when it
takes arguments, a ``Returns`` (or ``Yields``) section when it gives a value back.

The functions are the names ``import nsvctl`` provides (``nsvctl.simulate``, ...: the table
``_API`` of nsvctl/__init__.py) and those of the ``__all__`` of every module of nsvctl, its
subpackages and nsvctl.analysis, read from the sources without importing them."""

import ast
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
#: The command line's modules: their functions are the commands, documented by their help
#: (``nsvctl <command> --help``), not an API.
COMMANDS = {
    "cli.py",
    "cli_options.py",
    "campaign_cli.py",
    "tune_cli.py",
    "paper_cli.py",
    "compare_cli.py",
    "bounds_cli.py",
}


def _section(docstring, *titles):
    """Whether the numpydoc ``docstring`` has a section of one of ``titles``."""
    return any(
        re.search(rf"^\s*{title}\n\s*-{{{len(title)}}}\s*$", docstring, re.M) for title in titles
    )


def _own_nodes(function):
    """The nodes of ``function``'s body, not those of the functions and classes in it."""
    stack = list(function.body)
    while stack:
        node = stack.pop()
        yield node
        if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef, ast.Lambda)):
            stack.extend(ast.iter_child_nodes(node))


def _returns_a_value(function):
    """Whether ``function`` returns something other than None (or yields)."""
    return any(
        isinstance(node, (ast.Yield, ast.YieldFrom))
        or (
            isinstance(node, ast.Return)
            and node.value is not None
            and not (isinstance(node.value, ast.Constant) and node.value.value is None)
        )
        for node in _own_nodes(function)
    )


def _takes_arguments(function):
    a = function.args
    return bool(a.posonlyargs or a.args or a.kwonlyargs or a.vararg or a.kwarg)


def _assigned(tree, name):
    """The literal value assigned to ``name`` at the top of the module ``tree``, or None."""
    for node in tree.body:
        if (
            isinstance(node, ast.Assign)
            and len(node.targets) == 1
            and getattr(node.targets[0], "id", None) == name
        ):
            return ast.literal_eval(node.value)
    return None


def _exported():
    """``{module file: names}``: nsvctl's table, and every module's ``__all__``."""
    table = _assigned(ast.parse((ROOT / "nsvctl" / "__init__.py").read_text()), "_API")
    exported = {
        ROOT / (module.replace(".", "/") + ".py"): set(names) for module, names in table.items()
    }
    for path in sorted((ROOT / "nsvctl").rglob("*.py")) + sorted((ROOT / "analysis").glob("*.py")):
        if path.name not in COMMANDS and not path.name.startswith("_"):
            names = _assigned(ast.parse(path.read_text()), "__all__") or ()
            exported[path] = exported.get(path, set()) | set(names)
    return exported


def public_functions():
    """``(module file, function node)`` of every exported function."""
    for path, names in _exported().items():
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.FunctionDef) and node.name in names:
                yield path.relative_to(ROOT), node


def missing_sections(function):
    """The sections ``function``'s docstring lacks."""
    docstring = ast.get_docstring(function) or ""
    missing = []
    if _takes_arguments(function) and not _section(docstring, "Parameters"):
        missing.append("Parameters")
    if _returns_a_value(function) and not _section(docstring, "Returns", "Yields"):
        missing.append("Returns")
    return missing


def test_there_are_public_functions_to_check():
    functions = {f.name for _, f in public_functions()}
    assert len(functions) > 300 and {"simulate", "run_scenario", "trim"} <= functions


def test_the_check_sees_a_missing_section():
    undocumented = ast.parse('def f(x):\n    """Twice x."""\n    return 2 * x\n').body[0]
    documented = ast.parse(
        'def f(x):\n    """Twice x.\n\n    Parameters\n    ----------\n'
        '    x : float\n\n    Returns\n    -------\n    float\n    """\n'
        '    return 2 * x\n'
    ).body[0]
    assert missing_sections(undocumented) == ["Parameters", "Returns"]
    assert missing_sections(documented) == []


@pytest.mark.parametrize(
    "where, function",
    list(public_functions()),
    ids=lambda x: x.name if isinstance(x, ast.FunctionDef) else str(x),
)
def test_a_public_function_documents_its_parameters_and_returns(where, function):
    assert not missing_sections(function), f"{where}:{function.lineno} {function.name}"
