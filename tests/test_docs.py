"""The README's Python examples and the example scripts run as documented."""

import pathlib
import re
import subprocess
import sys

import pytest


ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.mark.slow
@pytest.mark.parametrize("page", ["README.md", "docs/usage.md"])
def test_readme_python_blocks_run(page, tmp_path, monkeypatch):
    """The Python blocks of the README and of the usage page, in order, in one namespace."""
    monkeypatch.chdir(tmp_path)
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / page).read_text(), re.S)
    assert len(blocks) >= 2
    namespace = {}
    for code in blocks:
        exec(compile(code, page, "exec"), namespace)


@pytest.mark.slow
def test_assemble_by_hand_example_runs():
    out = subprocess.run([sys.executable, str(ROOT / "examples" / "assemble_by_hand.py")],
                         capture_output=True, text=True, check=True).stdout
    assert "max tracking error" in out


def test_analysis_docstring_examples_run():
    """The doctests of nsvctl.analysis (installed from the top-level analysis/ folder)."""
    import doctest
    import importlib
    import pkgutil

    import nsvctl.analysis
    failed = 0
    for info in pkgutil.iter_modules(nsvctl.analysis.__path__):
        module = importlib.import_module(f"nsvctl.analysis.{info.name}")
        failed += doctest.testmod(module, optionflags=doctest.ELLIPSIS).failed
    assert failed == 0


def test_engine_page_shows_simulate_with_its_true_defaults():
    """docs/engine.md prints nsvctl.simulate's signature: its defaults are the function's."""
    import ast
    import inspect

    import nsvctl
    page = (ROOT / "docs" / "engine.md").read_text()
    shown = re.search(r"```python\n(nsvctl\.simulate\(.*?\)) -> [\w.]+\n```", page, re.S).group(1)
    tree = ast.parse("def " + shown.removeprefix("nsvctl.") + ": pass")
    args = tree.body[0].args
    documented = dict(zip([a.arg for a in args.args][-len(args.defaults):], args.defaults))
    documented.update({a.arg: d for a, d in zip(args.kwonlyargs, args.kw_defaults)})
    actual = inspect.signature(nsvctl.simulate).parameters
    assert set(documented) | {"sys", "timepts", "kwargs"} == set(actual)
    for name, node in documented.items():
        assert eval(compile(ast.Expression(node), "engine.md", "eval")) == actual[name].default, name


def _returns_a_value(function):
    """True if ``function``'s own body (not a nested function's) returns a value."""
    import ast
    import inspect
    import textwrap
    tree = ast.parse(textwrap.dedent(inspect.getsource(function))).body[0]
    nested = {id(node) for inner in ast.walk(tree) if inner is not tree
              and isinstance(inner, (ast.FunctionDef, ast.Lambda)) for node in ast.walk(inner)}
    return any(isinstance(node, ast.Return) and node.value is not None
               and id(node) not in nested for node in ast.walk(tree))


def test_every_public_function_that_returns_says_what_in_a_returns_section():
    """numpydoc, as python-control: each function of nsvctl's namespace that returns a
    value has a Returns section."""
    import inspect
    import nsvctl
    missing = []
    for name in dir(nsvctl):
        function = getattr(getattr(nsvctl, name), "py_func", getattr(nsvctl, name))
        if name.startswith("_") or not inspect.isfunction(function):
            continue
        doc = inspect.getdoc(function) or ""
        if _returns_a_value(function) and "Returns\n-------" not in doc:
            missing.append(name)
    assert not missing, missing
