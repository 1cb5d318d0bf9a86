"""``nsvctl --help`` and ``nsvctl <command> --help`` import none of the heavy dependencies.

The parsers are built from light modules (the rules of :mod:`nsvctl.validate`, the
choices modules); numba, python-control and scipy load only in the command that runs.
Which modules a fresh process imported is a robust proxy for how fast it starts
(docs/performance.md has the measured times), and fails for a heavy import at once.
"""

import subprocess
import sys

import pytest

from nsvctl.cli import build_parser

HEAVY = ("numba", "control", "scipy", "matplotlib")

# Runs nsvctl's entry point as the console script does, then prints the heavy modules loaded.
_HELP = """
import sys
from nsvctl.cli import main
try:
    code = main(sys.argv[1:])
finally:
    print("LOADED", sorted({m.split('.')[0] for m in sys.modules} & set(%r)))
""" % (HEAVY,)


def _loaded(*argv):
    out = subprocess.run(
        [sys.executable, "-c", _HELP, *argv], capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("LOADED")][-1]
    return out.stdout, line


def _commands():
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    return sorted(sub.choices)


def test_help_imports_no_heavy_module():
    stdout, loaded = _loaded("--help")
    assert "usage: nsvctl" in stdout
    assert loaded == "LOADED []"


@pytest.mark.parametrize("command", _commands())
def test_command_help_imports_no_heavy_module(command):
    stdout, loaded = _loaded(command, "--help")
    assert f"usage: nsvctl {command}" in stdout
    assert loaded == "LOADED []"


@pytest.mark.slow
def test_import_nsvctl_is_light_and_its_first_name_loads_the_api():
    code = (
        "import sys, nsvctl\n"
        "print('numba' in sys.modules)\n"
        "nsvctl.simulate\n"
        "print('numba' in sys.modules, sorted(set(nsvctl.__all__) - set(vars(nsvctl))))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split("\n")[:2] == ["False", "True []"]


@pytest.mark.slow
def test_a_process_that_imports_only_submodules_finds_the_engines_registrations():
    # the metrics' hook and the blocks' leaf conversion register in modules of a higher
    # layer than the engine, which asks the package to load them
    code = (
        "from nsvctl.engine.registry import step_hook, as_compiled\n"
        "import control\n"
        "print(step_hook().size > 0, type(as_compiled(control.ss(-1, 1, 1, 0))).__name__)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "True CompiledSystem"
