"""The command line's surface: --version, --out on every subcommand, help on every option."""

import argparse
import json

import pytest

import nsvctl
from nsvctl.cli import build_parser, main

#: Subcommands whose options this project documents option by option.
DOCUMENTED = ("paper", "compare", "bounds")


def _subparsers():
    action = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices


def test_version(capsys):
    with pytest.raises(SystemExit) as exit_:
        build_parser().parse_args(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"nsvctl {nsvctl.__version__}"


def test_every_subcommand_takes_out():
    for name, parser in _subparsers().items():
        assert "--out" in parser._option_string_actions, name


@pytest.mark.parametrize("name", DOCUMENTED)
def test_every_option_has_help(name):
    parser = _subparsers()[name]
    for action in parser._actions:
        assert action.help, f"nsvctl {name} {'/'.join(action.option_strings) or action.dest}"


@pytest.mark.parametrize("name", DOCUMENTED)
def test_progress_is_turned_off_the_same_way(name):
    options = _subparsers()[name]._option_string_actions
    assert "--progress" not in options
    if name != "bounds":  # bounds is one short run
        assert "--no-progress" in options


@pytest.mark.slow
def test_paper_writes_its_table_as_csv_and_json(tmp_path):
    assert (
        main(
            [
                "paper",
                "--out",
                str(tmp_path),
                "--T",
                "6",
                "--gains",
                "tuned",
                "--delta",
                "saturation",
                "--no-figures",
                "--no-progress",
            ]
        )
        == 0
    )
    rows = json.loads((tmp_path / "metrics.json").read_text())
    assert [r["configuration"] for r in rows] == ["tuned-saturation"]
    header = (tmp_path / "metrics.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["configuration", "wall_s", "note"] and "alpha_max_deg" in header
    assert not list(tmp_path.glob("*/*.png"))
