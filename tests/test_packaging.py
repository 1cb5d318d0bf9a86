"""Packaging: what a fresh install from the README command brings, the license and the citation."""

import pathlib
import re

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib
import yaml

ROOT = pathlib.Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def _names(requirements):
    return {re.split(r"[<>=;\[ ]", r, maxsplit=1)[0].lower() for r in requirements}


def test_plain_install_brings_what_to_pandas_and_the_result_files_need():
    # The README installs with `pip install -e .`: no extra, so these must be base dependencies.
    assert "pip install -e . &&" in (ROOT / "README.md").read_text()
    assert {"pandas", "pyarrow", "control", "matplotlib"} <= _names(PROJECT["dependencies"])


def test_docs_tools_are_an_extra_and_in_the_tests():
    extras = PROJECT["optional-dependencies"]
    assert {"mkdocs", "mkdocstrings"} <= _names(extras["docs"])
    assert _names(extras["docs"]) <= _names(extras["test"])
    assert {"nbclient", "ipykernel", "jupytext"} <= _names(extras["test"])


def test_one_console_script_and_an_mit_license():
    assert list(PROJECT["scripts"]) == ["nsvctl"]
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")


def test_citation_names_nsvctl_and_the_paper():
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["cff-version"].startswith("1.2") and cff["license"] == "MIT"
    assert cff["title"].startswith("nsvctl") and cff["version"] == PROJECT["version"]
    (paper,) = cff["references"]
    assert [a["family-names"] for a in paper["authors"]] == ["Chen", "Ren", "Wu", "Jiang"]
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert paper["title"] in readme  # the README cites the same title
