"""The notices of long work (nsvctl.engine.notices): INFO records, one line on stderr where
logging is not configured, silenced by a level or NSVCTL_NOTICES=0."""

import os
import subprocess
import sys

import pytest

SAY = "from nsvctl.engine.notices import notice; notice('compiling a loop: about 2 s')\n"


def stderr_of(code, **env):
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env={**os.environ, **env}
    )
    assert out.returncode == 0, out.stderr
    return out.stderr


def test_with_no_logging_configured_a_notice_is_one_line_on_stderr():
    assert stderr_of(SAY) == "nsvctl: compiling a loop: about 2 s\n"


def test_a_notice_is_an_info_record_where_logging_is_configured():
    configured = (
        "import logging; logging.basicConfig(level=logging.INFO, "
        "format='%(levelname)s %(name)s %(message)s')\n"
    )
    assert stderr_of(configured + SAY) == "INFO nsvctl.notices compiling a loop: about 2 s\n"
    warnings_only = "import logging; logging.basicConfig(level=logging.WARNING)\n"
    assert stderr_of(warnings_only + SAY) == ""  # information, not a warning


@pytest.mark.parametrize(
    "silence",
    [
        "import logging; logging.getLogger('nsvctl.notices').setLevel(logging.WARNING)\n",
        "import logging; logging.getLogger('nsvctl').setLevel(logging.ERROR)\n",
    ],
)
def test_a_level_above_info_silences_the_notices(silence):
    assert stderr_of(silence + SAY) == ""


def test_the_environment_variable_silences_the_notices():
    assert stderr_of(SAY, NSVCTL_NOTICES="0") == ""


def test_the_command_line_shows_a_notice_with_its_prefix():
    code = "from nsvctl.cli import _notes\n_notes('paper')\n" + SAY
    assert stderr_of(code) == "nsvctl paper: compiling a loop: about 2 s\n"
