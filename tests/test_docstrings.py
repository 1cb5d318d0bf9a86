"""Every module of nsvctl, analysis, benchmarks and examples says what it is, in its docstring.

The docstring is the module's first statement; its first line is a one-line summary (a blank
line or the end follows it), and the rest says what the module holds.  It describes the
module as it is: the words that tell a story of its past (:data:`HISTORY`) belong in
``docs/decisions.md``, not here.
"""

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = ("nsvctl", "analysis", "benchmarks", "examples")

#: Phrases of a module's history, not of what it is.
HISTORY = re.compile(
    r"\b(used to be|since stop|stop \d+|formerly|previously|no longer exists|"
    r"now|(it|they|which|that) replaced|was (replaced|renamed|moved))\b",
    re.IGNORECASE,
)


def _modules():
    return [
        path
        for folder in FOLDERS
        for path in sorted((ROOT / folder).rglob("*.py"))
        if "__pycache__" not in path.parts
    ]


def _docstring(path):
    return ast.get_docstring(ast.parse(path.read_text(), str(path)))


def test_the_modules_are_found():
    names = {str(path.relative_to(ROOT)) for path in _modules()}
    assert {
        "nsvctl/__init__.py",
        "nsvctl/engine/loop_template.py",
        "analysis/__init__.py",
        "benchmarks/mutation_check.py",
        "examples/custom_loop.py",
    } <= names


@pytest.mark.parametrize("path", _modules(), ids=lambda path: str(path.relative_to(ROOT)))
def test_module_starts_with_a_summary_of_what_it_is(path):
    docstring = _docstring(path)
    assert docstring, f"{path.relative_to(ROOT)}: no module docstring"
    lines = docstring.splitlines()
    assert lines[0].strip(), "the docstring starts with a blank line"
    assert len(lines) == 1 or not lines[1].strip(), (
        f"the summary is one line, then a blank line: {lines[:2]}"
    )
    history = HISTORY.search(docstring)
    assert history is None, f"a story of the past ({history.group(0)!r}): docs/decisions.md"


@pytest.mark.parametrize(
    "text, history",
    [
        ("The blocks.\n\nThis module used to be two.", True),
        ("The engine, now compiled.", True),
        ("The loop compiler and the hand-wired engine it replaced.", True),
        ("The file whose content no longer matches its checksum is refused.", False),
        ("Earlier outputs are never replaced silently.", False),
    ],
)
def test_history_is_told_apart_from_description(text, history):
    assert (HISTORY.search(text) is not None) == history
