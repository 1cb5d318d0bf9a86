"""The documentation stands alone: the API site builds in strict mode, and no page, nor the
README, nor the command line's help points outside the repository."""

import argparse
import os
import pathlib
import re
import shutil
import subprocess
import sys

import pytest

from nsvctl.cli import build_parser

ROOT = pathlib.Path(__file__).resolve().parents[1]
PAGES = sorted((ROOT / "docs").rglob("*.md")) + [ROOT / "README.md"]
#: Words that name material kept outside the repository.
OUTSIDE = re.compile(r"shared/|design notes?\b|paper notes?\b|nsv_model|paper_notes|"
                     r"python_control_notes|winged_cone_polynomials", re.I)
_LINK = re.compile(r"\]\(([^)\s]+)\)")


def _documented_site_command():
    """The README's command that builds the site (after its ``pip install``), as arguments."""
    readme = (ROOT / "README.md").read_text()
    section = readme[readme.index("## Documentation site"):]
    block = re.search(r"```bash\n(.*?)```", section, re.S).group(1)
    command = block.split("#")[0].split("&&")[-1].split()
    assert command[:2] == ["mkdocs", "build"], command
    return command


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """The README's command, as it is, in a copy of what the site is built from: (log, site)."""
    tmp_path = tmp_path_factory.mktemp("site")
    for name in ("docs", "nsvctl", "analysis"):
        shutil.copytree(ROOT / name, tmp_path / name,
                        ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "mkdocs.yml", tmp_path)
    build = subprocess.run(_documented_site_command(), cwd=tmp_path, capture_output=True,
                           text=True, env={**os.environ, "PATH": os.path.dirname(sys.executable)
                                           + os.pathsep + os.environ["PATH"]})
    log = build.stdout + build.stderr
    assert build.returncode == 0, log
    return log, tmp_path / "site"


@pytest.mark.slow
def test_docs_site_builds_as_documented_without_a_warning(site):
    log, site = site
    assert "WARNING" not in log, log
    api = (site / "api" / "simulation" / "index.html").read_text()
    assert 'id="nsvctl.engine.signals.signals"' in api and "Parameters:" in api
    assert ":func:" not in api  # the Sphinx roles are dropped
    tour = (site / "tour" / "index.html").read_text()   # executed: text and figures
    assert "fastest closed-loop pole:" in tour and tour.count("data:image/png;base64,") >= 2
    user = (site / "python_control_user" / "index.html").read_text()
    assert "largest difference:" in user and user.count("data:image/png;base64,") == 1


#: Modules of the command line and of the compiler's inside, left out of the API pages.
INTERNAL = {"nsvctl.__main__", "nsvctl.cli", "nsvctl.cli_options", "nsvctl.engine.progress",
            "nsvctl.engine.compiled", "nsvctl.engine.loop_template", "nsvctl.files.example_files",
            "analysis.campaign_cli", "analysis.tune_cli", "analysis.__init__",
            "nsvctl.__init__", "nsvctl.studies.paper_cli", "analysis.compare_cli",
            "analysis.bounds_cli", "nsvctl._deprecated"}


def _module_files():
    """Every source of nsvctl and analysis, the subpackages' included."""
    return sorted((ROOT / "nsvctl").rglob("*.py")) + sorted((ROOT / "analysis").glob("*.py"))


def _module_name(path):
    """``nsvctl.engine.system`` of nsvctl/engine/system.py (``analysis.tune`` of analysis/)."""
    return ".".join(path.relative_to(ROOT).with_suffix("").parts)


def test_every_public_module_has_an_api_page():
    shown = set(re.findall(r"^::: (\S+)$", "\n".join(
        p.read_text() for p in (ROOT / "docs" / "api").glob("*.md")), re.M))
    modules = {_module_name(path) for path in _module_files()}
    packages = {m for m in modules if m.endswith(".__init__")}   # docstrings only, no API
    assert len(modules) > 40
    assert modules - INTERNAL - packages - shown == set()
    assert shown <= modules


@pytest.mark.slow
def test_the_gain_dataclasses_show_their_fields(site):
    import dataclasses
    import html

    from nsvctl.blocks import params
    page = html.unescape((site[1] / "api" / "core" / "index.html").read_text())
    for cls in (params.ObserverGains, params.AuxiliaryGains, params.LawGains,
                params.LoopGains, params.CascadeGains, params.SaturationLimits):
        start = page.index(f'id="nsvctl.blocks.params.{cls.__name__}"')
        section = page[start:page.index('id="nsvctl.blocks.params.', start + 30)]
        table = section[section.index("Parameters:"):]
        for f in dataclasses.fields(cls):
            assert f"<code>{f.name}</code>" in table, (cls.__name__, f.name)


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_pages_refer_only_to_the_repository(page):
    text = page.read_text()
    assert not OUTSIDE.findall(text)
    for target in _LINK.findall(text):
        if re.match(r"[a-z]+:", target) or target.startswith("#"):
            continue  # a web address or an anchor
        path = (page.parent / target.split("#")[0]).resolve()
        assert path.is_relative_to(ROOT) and path.exists(), target


def _help_texts(parser):
    yield parser.description or ""
    for action in parser._actions:
        yield action.help or ""
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                yield from _help_texts(sub)
            yield from (a.help or "" for a in action._choices_actions)


def test_cli_help_refers_only_to_the_repository():
    texts = list(_help_texts(build_parser()))
    assert len(texts) > 40
    assert not [t for t in texts if OUTSIDE.search(t)]


@pytest.mark.parametrize("source", _module_files(),
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_docstrings_refer_only_to_the_repository(source):
    """The API pages are made from the docstrings: they must stand alone too."""
    hits = [f"{source.relative_to(ROOT)}:{i}: {line.strip()}"
            for i, line in enumerate(source.read_text().splitlines(), 1) if OUTSIDE.search(line)]
    assert not hits
