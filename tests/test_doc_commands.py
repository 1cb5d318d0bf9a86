"""Every command that README.md and docs/*.md show in their ```bash blocks runs as shown.

The blocks are parsed line by line (``a && b`` is two commands, ``# ...`` a comment).
``nsvctl`` commands run in full through the real command line in a scratch folder, with
``--T 1`` (and ``--t-skip 0.5``) where the command takes a horizon; the few whose run is
minutes long whatever the horizon (a 1000-case campaign, a 100-trial tuning, their Dask
variants) are parsed by nsvctl's own parser, which checks every option and value, and
their definition file is loaded and checked.  Example scripts run with ``--help`` (they
import everything they use); ``pip install`` names only extras that exist; the site
command is the one tests/test_docs_site.py builds.
"""

import pathlib
import re
import shlex
import subprocess
import sys

import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from nsvctl.analysis.campaign import load_campaign
from nsvctl.analysis.lqr import BASELINES
from nsvctl.analysis.tune import load_tuning
from nsvctl.cli import build_parser, main
from nsvctl.files.gains_file import write_gains
from nsvctl.blocks.params import GAIN_SETS

ROOT = pathlib.Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md"] + sorted((ROOT / "docs").glob("*.md"))
EXTRAS = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
#: Documented commands too long to run here whatever --T: parsed and their file checked.
PARSED_ONLY = {"campaign", "tune"}
#: What the shell lines of the README's install steps are, besides nsvctl and the scripts.
SETUP = {
    ("python3", "-m", "venv", ".venv"),
    (".", ".venv/bin/activate"),
    ("python", "-m", "pytest", "-q"),
    ("python", "-m", "pytest", "-q", "-n", "2"),  # the full suite on both cores (.ci/run)
    ("python", "-m", "pytest", "-q", "-m", "not slow"),
    ("python", "-m", "pytest", "-q", "-m", "not slow", "-n", "2"),  # pytest-xdist
}


def documented_commands():
    """``(page, argv)`` for every command of every ```bash block."""
    for page in PAGES:
        for block in re.findall(r"```bash\n(.*?)```", page.read_text(), re.S):
            for line in block.splitlines():
                for command in line.split("#")[0].split("&&"):
                    if command.strip():
                        yield page.relative_to(ROOT), shlex.split(command)


COMMANDS = list(documented_commands())
#: Each nsvctl command once (a page may repeat another's).
NSVCTL = list(dict.fromkeys(tuple(argv[1:]) for _, argv in COMMANDS if argv[0] == "nsvctl"))


def test_the_docs_show_commands_of_every_kind():
    kinds = {argv[0] for _, argv in COMMANDS}
    assert {"nsvctl", "pip", "python", "mkdocs"} <= kinds
    assert {argv[0] for argv in NSVCTL} >= {
        "paper",
        "compare",
        "bounds",
        "campaign",
        "replay",
        "tune",
        "examples",
    }


@pytest.mark.slow
@pytest.mark.parametrize(
    "page, argv", COMMANDS, ids=lambda v: " ".join(map(str, v)) if isinstance(v, list) else str(v)
)
def test_every_shell_command_is_one_the_tests_check(page, argv):
    if argv[0] == "nsvctl":
        return  # run below
    if argv[0] == "pip":
        assert argv[:2] == ["pip", "install"] and argv[2] == "-e", argv
        spec = argv[3]
        extras = re.fullmatch(r"\.(?:\[([\w,]+)\])?", spec).group(1)
        assert extras is None or set(extras.split(",")) <= set(EXTRAS), argv
    elif argv[:2] == ["mkdocs", "build"]:
        assert argv == ["mkdocs", "build", "--strict"]  # what test_docs_site builds
    elif argv[0] == "python" and argv[1].startswith("examples/"):
        # the documented options, then --help: the script imports all it uses and exits
        done = subprocess.run(
            [sys.executable, str(ROOT / argv[1]), *argv[2:], "--help"],
            capture_output=True,
            text=True,
            cwd=ROOT,
            timeout=600,
        )
        assert done.returncode == 0, done.stderr
    elif argv[0] == "jupytext":
        assert argv[-1] == "docs/tour.md" and (ROOT / argv[-1]).exists()
    else:
        assert tuple(argv) in SETUP, argv


def _takes(command, option):
    sub = next(a for a in build_parser()._actions if a.dest == "command").choices[command]
    return any(option in a.option_strings for a in sub._actions)


def _short(argv):
    """``argv`` with a horizon of 1 s (late window from 0.5 s) where the command takes one."""
    argv = list(argv)
    for option, value in (("--T", "1"), ("--t-skip", "0.5")):
        if _takes(argv[0], option):
            if option in argv:
                argv[argv.index(option) + 1] = value
            else:
                argv += [option, value]
    return argv


def _example_file(argv):
    """A documented placeholder FILE stands for the matching example file."""
    example = {"campaign": "examples/campaign_paper_eps30.toml", "tune": "examples/tune_tsm.toml"}[
        argv[0]
    ]
    return [
        str(ROOT / example) if a == "FILE" else str(ROOT / a) if a.startswith("examples/") else a
        for a in argv
    ]


@pytest.mark.slow
@pytest.mark.parametrize("argv", NSVCTL, ids=" ".join)
def test_every_documented_nsvctl_command_runs(argv, tmp_path, monkeypatch, capsys):
    argv = list(argv)
    monkeypatch.chdir(tmp_path)
    if argv[0] in PARSED_ONLY:
        argv = _example_file(argv)
        args = build_parser().parse_args(argv)  # every option and value as documented
        (load_tuning if argv[0] == "tune" else load_campaign)(args.file)
        return
    for a in argv:  # the gains files that `nsvctl tune` writes, where a command reads them
        if a.endswith("best_gains.json"):
            pathlib.Path(a).parent.mkdir(parents=True, exist_ok=True)
            write_gains(a, BASELINES["lqr_aw"] if "lqr" in a else GAIN_SETS["tuned"])
    argv = [str(ROOT / a) if a.startswith("examples/") else a for a in _short(argv)]
    if _takes(argv[0], "--no-progress"):
        argv.append("--no-progress")
    code = main(argv)
    assert code == 0, capsys.readouterr().err


def test_no_progress_is_taken_by_exactly_the_commands_the_readme_names():
    """The README names the commands that show a progress bar (and take --no-progress)."""
    readme = " ".join((ROOT / "README.md").read_text().split())
    sentence = next(s for s in readme.split(". ") if "--no-progress" in s)
    commands = next(a for a in build_parser()._actions if a.dest == "command").choices
    named = {w for w in re.findall(r"`(?:nsvctl )?([a-z]+)`", sentence) if w in commands}
    assert named == {c for c in commands if _takes(c, "--no-progress")}
