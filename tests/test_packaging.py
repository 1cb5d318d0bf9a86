"""Packaging: what the core install and each extra bring, what the README's commands
install, the license and the citation."""

import pathlib
import re

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib
import yaml

from nsvctl.extras import EXTRAS

ROOT = pathlib.Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def _names(requirements):
    return {re.split(r"[<>=;\[ ]", r, maxsplit=1)[0].lower() for r in requirements}


def _installed_by(extras):
    """Package names that ``nsvctl[extras]`` installs beyond the core (extras of extras too)."""
    names, todo = set(), list(extras)
    while todo:
        for requirement in PROJECT["optional-dependencies"][todo.pop()]:
            own = re.fullmatch(r"nsvctl\[([\w,]+)\]", requirement)
            if own:
                todo += own.group(1).split(",")
            else:
                names |= _names([requirement])
    return names


def _readme_install(marker):
    """The extras of the README's ``pip install -e .[...]`` on the line that has ``marker``."""
    line = next(
        ln
        for ln in (ROOT / "README.md").read_text().splitlines()
        if marker in ln and "pip install" in ln
    )
    spec = re.search(r"pip install -e (\S+)", line).group(1).strip('"')
    extras = re.fullmatch(r"\.(?:\[([\w,]+)\])?", spec).group(1)
    return extras.split(",") if extras else []


def test_the_core_install_leaves_the_heavy_optional_packages_to_extras():
    core = _names(PROJECT["dependencies"])
    assert {"control", "numpy", "scipy", "matplotlib", "numba"} <= core
    assert not core & {"pyarrow", "pandas", "dask", "optuna", "sqlalchemy"}
    for module, extra in EXTRAS.items():  # each error's extra installs its package
        assert ("dask" if module == "distributed" else module) in _installed_by([extra])


def test_the_readme_main_command_installs_what_nsvctl_paper_needs():
    extras = _readme_install("nsvctl paper")
    assert EXTRAS["pyarrow"] in extras  # paper writes timeseries.parquet


def test_the_test_command_and_ci_install_every_extra():
    everything = set(PROJECT["optional-dependencies"])
    assert _installed_by(_readme_install("pytest")) == _installed_by(everything)
    assert 'pip install --quiet -e ".[test]"' in (ROOT / ".ci" / "run").read_text()
    assert _readme_install("pytest") == ["test"]


def test_docs_tools_are_an_extra_and_in_the_tests():
    assert {"mkdocs", "mkdocstrings", "jupytext", "nbclient", "ipykernel"} <= _installed_by(
        ["docs"]
    )
    assert "nbconvert" in _installed_by(["docs"])  # `jupytext --execute` runs with it
    assert _installed_by(["docs"]) <= _installed_by(["test"])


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
