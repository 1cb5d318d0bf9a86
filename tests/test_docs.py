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
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "assemble_by_hand.py")],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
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
    documented = dict(zip([a.arg for a in args.args][-len(args.defaults) :], args.defaults))
    documented.update({a.arg: d for a, d in zip(args.kwonlyargs, args.kw_defaults)})
    actual = inspect.signature(nsvctl.simulate).parameters
    assert set(documented) | {"sys", "timepts", "kwargs"} == set(actual)
    for name, node in documented.items():
        assert eval(compile(ast.Expression(node), "engine.md", "eval")) == actual[name].default, (
            name
        )
