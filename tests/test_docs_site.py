"""The documentation stands alone: the API site builds in strict mode, and no page, nor the
README, nor the command line's help points outside the repository."""

import argparse
import ast
import importlib.util
import os
import pathlib
import re
import shutil
import subprocess
import sys

import pytest
import yaml

from nsvctl.cli import build_parser

ROOT = pathlib.Path(__file__).resolve().parents[1]
PAGES = sorted((ROOT / "docs").rglob("*.md")) + [ROOT / "README.md"]
#: Words that name material kept outside the repository.
OUTSIDE = re.compile(
    r"shared/|design notes?\b|paper notes?\b|nsv_model|paper_notes|"
    r"python_control_notes|winged_cone_polynomials",
    re.I,
)
_LINK = re.compile(r"\]\(([^)\s]+)\)")
_DIRECTIVE = re.compile(r"^::: (\S+)$", re.M)


def _documented_site_command():
    """The README's command that builds the site (after its ``pip install``), as arguments."""
    readme = (ROOT / "README.md").read_text()
    section = readme[readme.index("## Documentation site") :]
    block = re.search(r"```bash\n(.*?)```", section, re.S).group(1)
    command = block.split("#")[0].split("&&")[-1].split()
    assert command[:2] == ["mkdocs", "build"], command
    return command


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """The README's command, as it is, in a copy of what the site is built from: (log, site)."""
    tmp_path = tmp_path_factory.mktemp("site")
    for name in ("docs", "nsvctl", "analysis"):
        shutil.copytree(ROOT / name, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "mkdocs.yml", tmp_path)
    build = subprocess.run(
        _documented_site_command(),
        cwd=tmp_path,
        capture_output=True,
        text=True,
        env={
            **os.environ,
            "PATH": os.path.dirname(sys.executable) + os.pathsep + os.environ["PATH"],
        },
    )
    log = build.stdout + build.stderr
    assert build.returncode == 0, log
    return log, tmp_path / "site"


@pytest.mark.slow
def test_docs_site_builds_as_documented_without_a_warning(site):
    log, site = site
    assert "WARNING" not in log, log
    api = (site / "api" / "simulation" / "index.html").read_text()
    assert 'id="nsvctl.signals"' in api and "Parameters:" in api  # as users import it
    assert ":func:" not in api  # the Sphinx roles are dropped
    tour = (site / "tour" / "index.html").read_text()  # executed: text and figures
    assert "fastest closed-loop pole:" in tour and tour.count("data:image/png;base64,") >= 2
    cache = os.environ.get("NSVCTL_CACHE_DIR") or os.path.expanduser("~/.cache")
    assert cache not in tour and "nsvctl.notices" not in tour  # notices: one line, no path
    user = (site / "python_control_user" / "index.html").read_text()
    assert "largest difference:" in user and user.count("data:image/png;base64,") == 1


#: Modules of the command line and of the compiler's inside, left out of the API pages.
INTERNAL = {
    "nsvctl.__main__",
    "nsvctl.cli",
    "nsvctl.cli_options",
    "nsvctl.engine.progress",
    "nsvctl.engine.compiled",
    "nsvctl.engine.loop_template",
    "nsvctl.files.example_files",
    "nsvctl.analysis.campaign_cli",
    "nsvctl.analysis.tune_cli",
    "nsvctl.analysis.__init__",
    "nsvctl.__init__",
    "nsvctl.studies.paper_cli",
    "nsvctl.analysis.compare_cli",
    "nsvctl.analysis.bounds_cli",
    "nsvctl._deprecated",
}


def _module_files():
    """Every source of nsvctl and analysis, the subpackages' included."""
    return sorted((ROOT / "nsvctl").rglob("*.py")) + sorted((ROOT / "analysis").glob("*.py"))


def _module_name(path):
    """``nsvctl.engine.system`` of nsvctl/engine/system.py (``nsvctl.analysis.tune`` of
    analysis/tune.py, as installed)."""
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(("nsvctl",) + parts if parts[0] == "analysis" else parts)


def _shown_modules():
    """The objects the API pages' ``::: <object>`` lines name."""
    return set(
        _DIRECTIVE.findall("\n".join(p.read_text() for p in (ROOT / "docs" / "api").glob("*.md")))
    )


def test_every_public_module_has_an_api_page():
    shown = _shown_modules()
    modules = {_module_name(path) for path in _module_files()}
    packages = {m for m in modules if m.endswith(".__init__")}  # docstrings only, no API
    assert len(modules) > 40
    assert modules - INTERNAL - packages - shown == set()
    assert shown <= modules


@pytest.mark.slow
def test_the_gain_dataclasses_show_their_fields(site):
    import dataclasses
    import html

    from nsvctl.blocks import params

    page = html.unescape((site[1] / "api" / "core" / "index.html").read_text())
    for cls in (
        params.ObserverGains,
        params.AuxiliaryGains,
        params.LawGains,
        params.LoopGains,
        params.CascadeGains,
        params.SaturationLimits,
    ):
        start = page.index(f'id="nsvctl.{cls.__name__}"')
        section = page[start : page.index('class="doc doc-heading"', start + 30)]
        table = section[section.index("Parameters:") :]
        for f in dataclasses.fields(cls):
            assert f"<code>{f.name}</code>" in table, (cls.__name__, f.name)


def _constants(path):
    """The public UPPERCASE names a module assigns at its top level."""
    names = []
    for node in ast.parse(path.read_text()).body:
        targets = (
            node.targets
            if isinstance(node, ast.Assign)
            else ([node.target] if isinstance(node, ast.AnnAssign) else [])
        )
        for target in targets:
            for name in ast.walk(target):
                if isinstance(name, ast.Name) and name.id.isupper() and not name.id.startswith("_"):
                    names.append(name.id)
    return names


@pytest.mark.slow
def test_every_public_constant_and_name_of_nsvctl_is_shown(site):
    """The constants (GAIN_SETS, LAWS, STATE_NAMES, ...) have an entry, under
    the name users import them by (``nsvctl.GAIN_SETS``) or in their module's section; every
    name of ``nsvctl`` has one under that name (``nsvctl.simulate``)."""
    pages = "\n".join(p.read_text() for p in (site[1] / "api").rglob("index.html"))
    missing = []
    for path in _module_files():
        module = _module_name(path)
        if module in INTERNAL or module.endswith(".__init__"):
            continue
        missing += [
            f"{module}.{name}"
            for name in _constants(path)
            if f'id="{module}.{name}"' not in pages and f'id="nsvctl.{name}"' not in pages
        ]
    assert not missing
    import nsvctl

    assert [name for name in nsvctl.__all__ if f'id="nsvctl.{name}"' not in pages] == []


def _hook(name):
    """The module of ``docs/hooks/<name>.py``, as mkdocs loads it."""
    spec = importlib.util.spec_from_file_location(
        f"docs_hook_{name}", ROOT / "docs" / "hooks" / f"{name}.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def api_model(tmp_path_factory):
    """The package as the API pages read it, without building them: griffe, with the pages'
    extension, on the sources laid out as installed (``docs/hooks/api.py``)."""
    import griffe

    scratch = tmp_path_factory.mktemp("api")
    _hook("api")._as_installed(ROOT, scratch)
    return griffe.load(
        "nsvctl",
        search_paths=[str(scratch)],
        extensions=griffe.load_extensions(str(ROOT / "docs" / "hooks" / "griffe_nsvctl.py")),
        docstring_parser="numpy",
        try_relative_path=False,  # not the folder nsvctl/ of the working directory
    )


def test_every_public_constant_and_name_of_nsvctl_has_an_entry(api_model):
    """The fast check of the test above, on what decides an entry rather than on the built
    pages: a public attribute of a module on an API page has an entry when it has a
    docstring (``show_if_no_docstring: false``), and a name of ``nsvctl`` has its own
    (``::: nsvctl.<name>``, ``docs/hooks/api.py``) when it is bound to its definition in a
    module on a page."""
    shown = _shown_modules()
    public = api_model.extra["nsvctl"].get("public", {})
    missing = []
    for path in _module_files():
        module = _module_name(path)
        if module in INTERNAL or module.endswith(".__init__"):
            continue
        members = api_model[module.removeprefix("nsvctl.")].members
        missing += [
            f"{module}.{name}"
            for name in _constants(path)
            if public.get(name) != module and not (name in members and members[name].docstring)
        ]
    assert not missing
    import nsvctl

    assert [name for name in nsvctl.__all__ if public.get(name) not in shown] == []


@pytest.mark.parametrize(
    "whole", [pytest.param(True, marks=pytest.mark.slow), False], ids=["site", "one-page"]
)
def test_an_unresolved_cross_reference_fails_the_build(tmp_path, whole):
    """A type no page and no inventory documents is a warning, which the strict build
    refuses (mkdocs-autorefs alone would log it at DEBUG): in the whole site, and in a site of
    the one API page that shows the module (the fast tier's)."""
    for name in ("docs", "nsvctl", "analysis"):
        shutil.copytree(ROOT / name, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__"))
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    config["hooks"].remove("docs/hooks/tour.py")
    if not whole:
        shutil.rmtree(tmp_path / "docs")
        shutil.copytree(ROOT / "docs" / "hooks", tmp_path / "docs" / "hooks")
        (tmp_path / "docs" / "api").mkdir()
        (tmp_path / "docs" / "api" / "files.md").write_text("# Checks\n\n::: nsvctl.validate\n")
        config["nav"] = [{"Checks": "api/files.md"}]
    (tmp_path / "mkdocs.yml").write_text(yaml.safe_dump(config, sort_keys=False))
    source = tmp_path / "nsvctl" / "validate.py"
    source.write_text(
        source.read_text() + '\n\ndef broken(x):\n    """A check.\n\n'
        '    Parameters\n    ----------\n    x : np.no_such_type\n'
        '        A value.\n    """\n'
    )
    build = subprocess.run(
        [os.path.join(os.path.dirname(sys.executable), "mkdocs"), "build"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    assert build.returncode != 0
    assert "WARNING" in build.stderr and "'numpy.no_such_type'" in build.stderr, build.stderr
    assert "'float'" not in build.stderr  # Python's names resolve (its inventory)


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


@pytest.mark.parametrize("source", _module_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_docstrings_refer_only_to_the_repository(source):
    """The API pages are made from the docstrings: they must stand alone too."""
    hits = [
        f"{source.relative_to(ROOT)}:{i}: {line.strip()}"
        for i, line in enumerate(source.read_text().splitlines(), 1)
        if OUTSIDE.search(line)
    ]
    assert not hits
