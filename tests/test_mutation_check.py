"""The substitutions of ``benchmarks/mutation_check.py`` find their code, laid out by hand or by
the formatter.

Each mutation must occur exactly once in its file and give a file that still compiles (a
mutation that breaks the syntax would be "caught" by any test), in the tree as it is and
after ``ruff format`` with the project's settings: the formatter wraps and joins lines, and
a substitution that no longer finds its code stops the whole check.
"""

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _mutation_check():
    spec = importlib.util.spec_from_file_location(
        "mutation_check", ROOT / "benchmarks" / "mutation_check.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


MUTATION_CHECK = _mutation_check()


def _formatted(path):
    """``path``'s text as ``ruff format`` with pyproject.toml's settings writes it."""
    return subprocess.run(
        [sys.executable, "-m", "ruff", "format", "--stdin-filename", str(path), "-"],
        input=path.read_text(),
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
    ).stdout


@pytest.mark.parametrize("layout", ["as written", "formatted"])
def test_every_mutation_applies_once_and_compiles(layout):
    texts = {}
    for m in MUTATION_CHECK.MUTATIONS:
        if m.path not in texts:
            path = ROOT / m.path
            texts[m.path] = path.read_text() if layout == "as written" else _formatted(path)
        text = texts[m.path]
        pattern = MUTATION_CHECK.layout_pattern(m.old)
        assert len(pattern.findall(text)) == 1, (m.name, m.path)
        mutated = pattern.sub(lambda _: m.new, text, count=1)
        assert mutated != text, m.name
        compile(mutated, m.path, "exec")


def test_a_pattern_finds_its_code_wrapped_or_joined():
    pattern = MUTATION_CHECK.layout_pattern("np.mean(rates ** 2) - w)")
    assert pattern.search("np.mean(rates**2) - w)")
    assert pattern.search("np.mean(\n        rates ** 2,\n    )\n    - w\n)")
    assert not pattern.search("np.mean(rates ** 2) + w)")
    indented = MUTATION_CHECK.layout_pattern("        if observer:\n            for i")
    assert not indented.search("    if observer:\n            for i")  # indentation counts
