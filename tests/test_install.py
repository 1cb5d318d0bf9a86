"""The core install and its extras: what runs without the optional packages, the one-line
error that names the extra when a feature needs one, and no POSIX-only module on the way.

Each case runs in a fresh interpreter whose import system refuses the hidden packages (a
``sys.meta_path`` finder), as on a machine where they were never installed."""

import pathlib
import pkgutil
import subprocess
import sys
import textwrap

import pytest

import nsvctl
import nsvctl.analysis
from nsvctl.extras import EXTRAS

#: Every optional package: those nsvctl imports, dask, and pandas (python-control's
#: ``to_pandas``).
OPTIONAL = sorted(set(EXTRAS) | {"dask", "pandas"})

HIDE = textwrap.dedent("""
    import sys

    class Hidden:
        '''Refuse to import the packages {names}, as if they were not installed.'''
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in {names!r}:
                raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
            return None

    sys.meta_path.insert(0, Hidden())
""")


def run_hidden(names, code, cwd):
    """Run ``code`` in a fresh interpreter with the packages ``names`` hidden."""
    script = HIDE.format(names=sorted(names)) + textwrap.dedent(code)
    return subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, cwd=cwd, timeout=600
    )


def run_cli_hidden(names, argv, cwd):
    return run_hidden(
        names,
        f"""
        from nsvctl.cli import main
        sys.exit(main({argv!r}))
    """,
        cwd,
    )


def _modules():
    for package in (nsvctl, nsvctl.analysis):
        for info in pkgutil.walk_packages(package.__path__, f"{package.__name__}."):
            yield info.name


@pytest.mark.slow
def test_every_module_imports_without_the_extras_and_without_fcntl(tmp_path):
    """On Windows there is no fcntl; without an extra, only its feature is refused."""
    modules = [m for m in _modules() if m != "nsvctl.__main__"]
    done = run_hidden(
        OPTIONAL + ["fcntl"],
        f"""
        import importlib
        for name in {modules!r}:
            importlib.import_module(name)
        loaded = sorted(m for m in sys.modules if m.split(".")[0] in {OPTIONAL + ["fcntl"]!r})
        print("loaded:", loaded)
    """,
        tmp_path,
    )
    assert done.returncode == 0, done.stderr
    assert "loaded: []" in done.stdout
    assert len(modules) > 30


@pytest.mark.slow
def test_the_core_install_simulates_compares_and_runs_campaigns(tmp_path):
    """The blocks, nsvctl.simulate, `compare` and a process campaign need no extra."""
    (tmp_path / "c.toml").write_text(
        'name = "core"\ncases = 2\nseed = 1\nbatch_size = 1\nt_skip = 0.5\n[scenario]\nT = 1.0\n'
    )
    compare = run_cli_hidden(
        OPTIONAL,
        [
            "compare",
            "--scenarios",
            "paper",
            "--T",
            "1",
            "--t-skip",
            "0.5",
            "--no-progress",
            "--out",
            "cmp",
        ],
        tmp_path,
    )
    assert compare.returncode == 0, compare.stderr
    assert (tmp_path / "cmp" / "comparison.csv").exists()
    campaign = run_cli_hidden(
        OPTIONAL,
        [
            "campaign",
            "c.toml",
            "--executor",
            "processes",
            "--workers",
            "2",
            "--no-progress",
            "--out",
            "camp",
        ],
        tmp_path,
    )
    assert campaign.returncode == 0, campaign.stderr
    assert len((tmp_path / "camp" / "core.jsonl").read_text().splitlines()) == 2


@pytest.mark.slow
@pytest.mark.parametrize(
    "hidden, argv, extra, files",
    [
        (
            ["pyarrow"],
            ["paper", "--T", "1", "--t-skip", "0.5", "--out", "out"],
            "results",
            "writing timeseries.parquet needs pyarrow",
        ),
        (
            ["distributed", "dask"],
            ["campaign", "c.toml", "--executor", "dask", "--out", "out"],
            "dask",
            "the Dask executor (--executor dask, --scheduler) needs distributed",
        ),
        (["optuna"], ["tune", "t.toml", "--out", "out"], "tune", "nsvctl tune needs optuna"),
        (
            ["pyarrow"],
            ["replay", "c.toml", "1", "--out", "out"],
            "results",
            "replay --out (its timeseries.parquet) needs pyarrow",
        ),
    ],
    ids=["paper-results", "campaign-dask", "tune-tune", "replay-results"],
)
def test_a_missing_extra_is_one_line_naming_it_before_anything_runs(
    tmp_path, hidden, argv, extra, files
):
    (tmp_path / "c.toml").write_text(
        'name = "c"\ncases = 2\nseed = 1\nt_skip = 0.5\n[scenario]\nT = 1.0\n'
    )
    (tmp_path / "t.toml").write_text(
        'name = "t"\ncases = 2\nseed = 1\nt_skip = 0.5\n[scenario]\nT = 1.0\n'
        '[tune]\ntrials = 2\ngeneration = 1\nstartup_trials = 1\nheldout_cases = 2\n'
        '[tune.parameters]\n"slow.law.B" = { low = 0.2, high = 20.0, log = true }\n'
    )
    done = run_cli_hidden(hidden, argv, tmp_path)
    assert done.returncode == 2, done.stderr
    (line,) = done.stderr.strip().splitlines()
    command = argv[0]
    assert line == (
        f"nsvctl {command}: error: {files}, which nsvctl's \"{extra}\" extra "
        f"installs: pip install \"nsvctl[{extra}]\""
    )
    written = (
        [p for p in (tmp_path / "out").rglob("*") if p.is_file()]
        if (tmp_path / "out").exists()
        else []
    )
    assert written == []  # nothing simulated, nothing written


@pytest.mark.slow
def test_reading_a_result_without_pyarrow_names_the_extra(tmp_path):
    done = run_hidden(
        ["pyarrow"],
        """
        from nsvctl.extras import MissingExtra
        from nsvctl.studies.study import load_result
        try:
            load_result("somewhere")
        except MissingExtra as exc:
            print(exc)
    """,
        tmp_path,
    )
    assert done.returncode == 0, done.stderr
    assert 'pip install "nsvctl[results]"' in done.stdout and "pyarrow" in done.stdout


@pytest.mark.slow
def test_a_broken_optional_package_is_not_reported_as_missing(tmp_path):
    """Only the absence of the package itself is a missing extra."""
    (tmp_path / "optuna").mkdir()
    (tmp_path / "optuna" / "__init__.py").write_text("import a_module_optuna_lacks\n")
    done = run_hidden(
        [],
        """
        sys.path.insert(0, ".")
        from nsvctl.extras import require
        require("optuna", "tuning")
    """,
        tmp_path,
    )
    assert "No module named 'a_module_optuna_lacks'" in done.stderr
    assert "MissingExtra" not in done.stderr and "nsvctl[" not in done.stderr


def test_each_extra_of_the_error_messages_is_an_extra_of_the_package():
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib
    pyproject = pathlib.Path(__file__).resolve().parents[1] / "pyproject.toml"
    extras = tomllib.loads(pyproject.read_text())["project"]["optional-dependencies"]
    for module, extra in EXTRAS.items():
        names = " ".join(extras[extra]).lower()
        assert module in names or (module == "distributed" and "dask[distributed]" in names)
