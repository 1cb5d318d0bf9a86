"""The wheel ships the example files, and ``nsvctl examples --out DIR`` writes them, never over a
user's file."""

import pathlib
import subprocess
import sys
import zipfile

import pytest

from nsvctl.cli import main

ROOT = pathlib.Path(__file__).resolve().parents[1]
EXAMPLES = sorted(
    p.name
    for p in (ROOT / "examples").iterdir()
    if p.suffix in (".py", ".toml") and p.name != "__init__.py"
)


@pytest.mark.slow
def test_the_wheel_holds_every_example_file(tmp_path):
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-w", str(tmp_path), str(ROOT)],
        check=True,
        capture_output=True,
    )
    (wheel,) = tmp_path.glob("nsvctl-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    shipped = sorted(
        n.split("/")[-1]
        for n in names
        if n.startswith("nsvctl/examples/") and not n.endswith("__init__.py")
    )
    assert shipped == EXAMPLES
    assert len(EXAMPLES) >= 10 and "campaign_paper_eps30.toml" in shipped
    assert "nsvctl/analysis/campaign.py" in names
    subpackages = {n.split("/")[1] for n in names if n.count("/") == 2 and n.startswith("nsvctl/")}
    tree = {p.parent.name for p in (ROOT / "nsvctl").glob("*/__init__.py")}
    assert tree <= subpackages and {"engine", "blocks", "vehicles", "studies", "files"} <= tree


def test_examples_writes_the_files_as_they_are(tmp_path, capsys):
    assert main(["examples", "--out", str(tmp_path / "mine")]) == 0
    written = sorted(p.name for p in (tmp_path / "mine").iterdir())
    assert written == EXAMPLES
    for name in EXAMPLES:
        assert (tmp_path / "mine" / name).read_bytes() == (ROOT / "examples" / name).read_bytes()
    assert f"wrote {len(EXAMPLES)} example files" in capsys.readouterr().out


def test_examples_never_overwrites_a_users_file(tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "tune_tsm.toml").write_text("my own tuning\n")
    assert main(["examples", "--out", str(mine)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        f"nsvctl examples: error: out={str(mine)!r}: already holds tune_tsm.toml: "
        "nothing was written (remove them or choose another folder)"
    )
    assert (mine / "tune_tsm.toml").read_text() == "my own tuning\n"
    assert [p.name for p in mine.iterdir()] == ["tune_tsm.toml"]


def test_examples_refuses_a_file_as_its_folder(tmp_path, capsys):
    (tmp_path / "f").write_text("x")
    assert main(["examples", "--out", str(tmp_path / "f")]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err
