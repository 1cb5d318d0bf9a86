"""One behaviour for the whole command line: the memory rule, the output-folder rule, a full
disk that names the path, refusals at load time and the exit code of a study in which every
case fails (README, "Command line")."""

import json
import os
import resource
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from nsvctl.cli import main
from nsvctl.files.jsonio import write_json
from nsvctl.files.outputs import MARKER, output_folder


def _error(capsys):
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


# ---------------------------------------------------------------- memory: one rule, one limit


@pytest.mark.parametrize("command", [["paper"], ["compare", "--scenarios", "paper"], ["bounds"]])
def test_too_long_a_run_is_refused_at_once_with_the_same_rule(command, tmp_path, capsys):
    start = time.perf_counter()
    code = main(command + ["--T", "1e5", "--out", str(tmp_path / "out")])
    elapsed = time.perf_counter() - start
    err = _error(capsys)
    assert code == 2 and "T=100000.0, dt=0.001: the results would need" in err
    assert "above the limit max_bytes = 4 GiB" in err
    assert elapsed < 10  # before any compile or run (25 s before)
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------- the output-folder rule


def test_a_folder_becomes_its_owners_and_lists_what_it_wrote(tmp_path):
    folder = str(tmp_path / "out")
    with output_folder(folder, "nsvctl paper"):
        write_json(os.path.join(folder, "a.json"), {})
    marker = json.loads((tmp_path / "out" / MARKER).read_text())
    assert marker == {"owner": "nsvctl paper", "written": ["a.json"]}
    with pytest.raises(
        ValueError, match="holds the outputs of an earlier nsvctl paper .*pass --overwrite"
    ):
        with output_folder(folder, "nsvctl paper"):
            pass
    with pytest.raises(
        ValueError,
        match="holds the outputs of nsvctl paper; nsvctl compare "
        "writes only into an empty folder or its own",
    ):
        with output_folder(folder, "nsvctl compare", existing="replace"):
            pass
    with output_folder(folder, "nsvctl paper", existing="replace"):  # --overwrite
        assert os.listdir(folder) == [MARKER]  # earlier outputs gone
        write_json(os.path.join(folder, "b.json"), {})
    assert json.loads((tmp_path / "out" / MARKER).read_text())["written"] == ["b.json"]


def test_files_nsvctl_did_not_write_are_never_touched(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match=r"holds files nsvctl did not write \(notes.txt\)"):
        with output_folder(str(tmp_path), "nsvctl paper", existing="replace"):
            pass
    folder = tmp_path / "own"
    with output_folder(str(folder), "nsvctl paper"):
        write_json(str(folder / "a.json"), {})
    (folder / "later.txt").write_text("mine")
    with pytest.raises(ValueError, match=r"holds files nsvctl paper did not write \(later.txt\)"):
        with output_folder(str(folder), "nsvctl paper", existing="replace"):
            pass
    assert (tmp_path / "notes.txt").read_text() == "mine" == (folder / "later.txt").read_text()


def test_a_refused_run_leaves_no_folder_behind(tmp_path):
    with pytest.raises(ValueError, match="refused"):
        with output_folder(str(tmp_path / "new"), "nsvctl paper"):
            raise ValueError("refused")
    assert not (tmp_path / "new").exists()


#: The files of one finished configuration of ``nsvctl paper`` (with its figures).
CONFIGURATION_FILES = {
    "timeseries.parquet",
    "metrics.json",
    "figure1_attitude.png",
    "figure2_moments.png",
    "figure3_disturbance.png",
}


@pytest.mark.slow
def test_an_interrupted_paper_leaves_nothing_that_looks_finished_and_a_rerun_finishes(tmp_path):
    """Ctrl-C (a real SIGINT) while one configuration is in place and another is still
    being written: every configuration folder left is complete, the marker says the run is
    incomplete, and the same command run again finishes it (not refused as 'outputs of an
    earlier nsvctl paper').

    Four configurations, because the figures are drawn by two processes: a configuration's
    folder can appear just before the last one's, and the signal must find work left."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "out"
    labels = [f"{g}-{d}" for g in ("tuned", "paper") for d in ("saturation", "measured")]
    argv = [
        sys.executable,
        "-m",
        "nsvctl",
        "paper",
        "--gains",
        "tuned",
        "paper",
        "--T",
        "2",
        "--t-skip",
        "0.5",
        "--no-progress",
        "--out",
        str(out),
    ]

    def one_complete_one_partial():  # and two configurations' figures left at least
        names = {p.name for p in out.iterdir()} if out.exists() else set()
        complete = len(names & set(labels))
        return 1 <= complete <= 2 and any(n.endswith(".partial") for n in names)

    # The default Ctrl-C in the command: a test run started in the background of a
    # non-interactive shell inherits SIGINT ignored, and the command would then finish.
    run = subprocess.Popen(
        argv,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 600
    while not one_complete_one_partial() and run.poll() is None:
        assert time.monotonic() < deadline
        time.sleep(0.005)
    run.send_signal(signal.SIGINT)
    _, err = run.communicate(timeout=600)
    assert run.returncode == 130, err.decode()
    left = {p.name for p in out.iterdir()}
    marker = json.loads((out / MARKER).read_text())
    configurations = {p for p in left if p != MARKER}
    # no partial folder, no metrics.md; every configuration may be there if the Ctrl-C was
    # lost in a finalizer and caught again only before the summary
    assert configurations and configurations <= set(labels), left
    for name in configurations:  # only whole configurations
        assert {p.name for p in (out / name).iterdir()} == CONFIGURATION_FILES, name
    assert marker["incomplete"] is True and set(marker["written"]) == configurations
    rerun = subprocess.run(argv, capture_output=True, timeout=600)
    assert rerun.returncode == 0, rerun.stderr.decode()
    assert "incomplete" in rerun.stderr.decode()  # said what it replaced
    marker = json.loads((out / MARKER).read_text())
    assert "incomplete" not in marker and "metrics.md" in marker["written"]
    for label in labels:
        assert {p.name for p in (out / label).iterdir()} == CONFIGURATION_FILES


def test_an_interrupted_run_is_marked_incomplete_and_its_rerun_replaces_only_its_files(tmp_path):
    folder = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        with output_folder(str(folder), "nsvctl compare"):
            write_json(str(folder / "comparison.json"), {})
            raise KeyboardInterrupt  # Ctrl-C before the figures
    marker = json.loads((folder / MARKER).read_text())
    assert marker == {"owner": "nsvctl compare", "written": ["comparison.json"], "incomplete": True}
    with pytest.raises(ValueError, match="holds the outputs of nsvctl compare"):
        with output_folder(str(folder), "nsvctl bounds"):  # another command: refused
            pass
    (folder / "mine.txt").write_text("mine")
    with pytest.raises(ValueError, match=r"did not write \(mine.txt\)"):
        with output_folder(str(folder), "nsvctl compare"):
            pass
    (folder / "mine.txt").unlink()
    with output_folder(str(folder), "nsvctl compare"):  # no --overwrite needed
        assert os.listdir(folder) == [MARKER]
        write_json(str(folder / "comparison.csv"), {})
    assert json.loads((folder / MARKER).read_text()) == {
        "owner": "nsvctl compare",
        "written": ["comparison.csv"],
    }


def test_a_staged_entry_appears_only_when_complete(tmp_path):
    from nsvctl.files.outputs import staged

    with output_folder(str(tmp_path / "out"), "nsvctl paper"):
        with pytest.raises(KeyboardInterrupt):
            with staged(str(tmp_path / "out" / "tuned-saturation")) as partial:
                write_json(os.path.join(partial, "metrics.json"), {})
                assert not (tmp_path / "out" / "tuned-saturation").exists()
                raise KeyboardInterrupt
        assert os.listdir(tmp_path / "out") == [MARKER]  # nothing half-written left
        with staged(str(tmp_path / "out" / "tuned-saturation")) as partial:
            write_json(os.path.join(partial, "metrics.json"), {})
        assert os.listdir(tmp_path / "out" / "tuned-saturation") == ["metrics.json"]


CAMPAIGN = 'name = "{name}"\ncases = 2\nseed = 1\nt_skip = 0.5\n[scenario]\nT = 1.0\n'


@pytest.fixture(scope="module")
def campaign_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("rules")
    for name in ("r", "s"):  # criteria every case meets: the campaign exits 0
        (folder / f"{name}.toml").write_text(
            CAMPAIGN.format(name=name) + "[criteria]\nmax_error_deg = 90.0\n"
        )
    assert (
        main(
            [
                "campaign",
                str(folder / "r.toml"),
                "--out",
                str(folder / "cr"),
                "--executor",
                "serial",
                "--no-progress",
            ]
        )
        == 0
    )
    return folder


def test_commands_refuse_another_commands_or_campaigns_folder(campaign_folder, capsys):
    capsys.readouterr()
    f = campaign_folder
    before = sorted(os.listdir(f / "cr"))
    for argv, owner in [
        (["campaign", str(f / "s.toml"), "--executor", "serial"], "nsvctl campaign 's'"),
        (["replay", str(f / "r.toml"), "0"], "nsvctl replay of case 0 of campaign 'r'"),
        (["paper", "--T", "1", "--t-skip", "0.5"], "nsvctl paper"),
        (["compare", "--T", "0.3", "--t-skip", "0.1"], "nsvctl compare"),
        (["bounds", "--T", "0.3"], "nsvctl bounds"),
    ]:
        assert main(argv + ["--out", str(f / "cr")]) == 2
        err = _error(capsys)
        assert (
            f"holds the outputs of nsvctl campaign 'r'; {owner} writes only into an "
            "empty folder or its own" in err
        )
    assert sorted(os.listdir(f / "cr")) == before


@pytest.mark.slow
def test_a_second_replay_is_refused_unless_overwrite(campaign_folder, capsys):
    out = campaign_folder / "replayed"
    replay = ["replay", str(campaign_folder / "r.toml"), "1", "--out", str(out)]
    assert main(replay) == 0
    written = {p: (out / p).stat().st_mtime_ns for p in os.listdir(out)}
    capsys.readouterr()
    assert main(replay) == 2
    assert "holds the outputs of an earlier nsvctl replay of case 1 of campaign 'r'" in _error(
        capsys
    )
    assert {p: (out / p).stat().st_mtime_ns for p in os.listdir(out)} == written
    assert main(["replay", str(campaign_folder / "r.toml"), "0", "--out", str(out)]) == 2
    assert "nsvctl replay of case 0 of campaign 'r' writes only into" in _error(capsys)
    assert main(replay + ["--overwrite"]) == 0
    assert (out / "timeseries.parquet").stat().st_mtime_ns > written["timeseries.parquet"]


# ---------------------------------------------------------------- a full disk names the path


def test_a_full_disk_names_the_file():
    with pytest.raises(OSError) as info:
        write_json("/dev/full", {"a": 1})
    assert info.value.filename == "/dev/full" and "No space left" in info.value.strerror


def _limit_file_size():
    """In the child: files may not grow beyond 64 KiB (the kernel refuses the write, as a
    full disk does, without a path)."""
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (65536, 65536))


@pytest.mark.slow
def test_a_write_the_system_refuses_names_the_file_on_the_command_line(tmp_path):
    command = [
        sys.executable,
        "-m",
        "nsvctl",
        "paper",
        "--T",
        "1",
        "--t-skip",
        "0.5",
        "--gains",
        "tuned",
        "--delta",
        "saturation",
        "--no-figures",
        "--out",
    ]
    warm = subprocess.run(command + [str(tmp_path / "warm")], capture_output=True, text=True)
    assert warm.returncode == 0, warm.stderr  # what it compiles is cached: the limited
    out = tmp_path / "p"  # run below writes only its results
    proc = subprocess.run(
        command + [str(out)], capture_output=True, text=True, preexec_fn=_limit_file_size
    )
    err = [line for line in proc.stderr.splitlines() if "error" in line]
    assert proc.returncode == 2 and len(err) == 1 and "Traceback" not in proc.stderr
    assert f"nsvctl paper: error: {out / 'tuned-saturation' / 'timeseries.parquet'}: " in err[0]


# ---------------------------------------------------------------- refusals at load time


def _load(tmp_path, body, cases=4):
    from nsvctl.analysis.campaign import load_campaign

    path = tmp_path / "c.toml"
    path.write_text(f'name = "c"\ncases = {cases}\nseed = 1\n{body}\n')
    return path, lambda: load_campaign(path)


@pytest.mark.parametrize(
    "body, message",
    [
        (
            'vehicle = "winged-cone"\n[scenario]\ndesign_mach = 30.0',
            "scenario.design_mach=30.0: the winged-cone fits are valid for 4 <= Mach <= 24",
        ),
        (
            'vehicle = "winged-cone"\n[scenario]\ndesign_altitude_km = 100.0',
            "scenario.design_altitude_km=100.0: must be within the standard atmosphere",
        ),
        (
            'vehicle = "winged-cone"\n[scenario]\nmach = 2.0',
            "scenario.mach=2.0: the winged-cone fits are valid",
        ),
        (
            'vehicle = "winged-cone"\n[scenario]\ntranslational = "yes"',
            "scenario.translational='yes': must be a boolean (true or false)",
        ),
        (
            '[options]\nactuation = "surfaces"',
            "options.actuation='surfaces': needs a WingedCone vehicle",
        ),
        (
            'vehicle = "winged-cone"\n[vary]\nmach = { dist = "normal", mean = 8.0, std = 30.0 }',
            "vary.mach = normal(mean=8.0, std=30.0): the value -172.0 at mean - 6 std in its support "
            "cannot be run: scenario.mach=-172.0: the winged-cone fits are valid for 4 <= Mach <= 24; "
            "give low and high to truncate it",
        ),
        (
            'vehicle = "winged-cone"\n[vary]\n'
            'mach = { dist = "normal", mean = 8.0, std = 3.0, low = 2.0, high = 12.0 }',
            "vary.mach = normal(mean=8.0, std=3.0, low=2.0, high=12.0): the value 2.0 in its support "
            "cannot be run",
        ),
        (
            '[vary]\neps_F = { dist = "normal", mean = 0.0, std = 0.1, low = -0.2 }',
            "a truncated normal needs both",
        ),
        (
            'vehicle = "winged-cone"\n[scenario]\ncg_aft = 1e6',
            "scenario.cg_aft=1000000.0: must lie inside the vehicle: |cg_aft| < 60.96 m",
        ),
        (
            'vehicle = "winged-cone"\n[vary]\ncg_aft = { dist = "uniform", low = 0.0, high = 100.0 }',
            "scenario.cg_aft=100.0: must lie inside the vehicle",
        ),
    ],
    ids=[
        "design_mach",
        "design_altitude_km",
        "mach",
        "translational a string",
        "surfaces on the paper vehicle",
        "normal beyond the fits",
        "truncated beyond the fits",
        "half truncated",
        "cg_aft outside the vehicle",
        "cg_aft drawn outside the vehicle",
    ],
)
def test_campaign_files_are_refused_at_load_naming_the_key(tmp_path, capsys, body, message):
    path, load = _load(tmp_path, body)
    with pytest.raises(ValueError) as info:
        load()
    assert str(info.value).startswith(f"{path}: ") and message in str(info.value)
    assert main(["campaign", str(path), "--out", str(tmp_path / "out")]) == 2
    assert message in _error(capsys) and not (tmp_path / "out").exists()


def test_a_truncated_normal_draws_inside_its_bounds(tmp_path):
    from nsvctl.analysis.campaign import case_parameters

    _, load = _load(
        tmp_path,
        'vehicle = "winged-cone"\n[vary]\n'
        'mach = { dist = "normal", mean = 8.0, std = 30.0, low = 4.0, high = 24.0 }',
        cases=2000,
    )
    campaign = load()
    draws = np.array([case_parameters(campaign, i)[0]["mach"] for i in range(campaign.cases)])
    assert draws.min() >= 4.0 and draws.max() <= 24.0
    # std 30 over [4, 24]: nearly uniform, slightly more mass near the mean 8
    assert abs(np.mean(draws < 14.0) - 0.5) < 0.1 and np.mean(draws < 14.0) > 0.5
    assert campaign.vary["mach"].to_dict() == {
        "dist": "normal",
        "mean": 8.0,
        "std": 30.0,
        "low": 4.0,
        "high": 24.0,
    }


# ---------------------------------------------------------------- every case fails: exit 1


def test_a_campaign_in_which_no_case_finishes_exits_1(tmp_path, capsys):
    path = tmp_path / "c.toml"
    path.write_text(CAMPAIGN.format(name="none") + "[vary]\ndisturbance_scale = 1e7\n")
    assert (
        main(
            [
                "campaign",
                str(path),
                "--out",
                str(tmp_path / "out"),
                "--executor",
                "serial",
                "--no-progress",
            ]
        )
        == 1
    )
    assert (
        "nsvctl campaign: no case finished (all 2 diverged or raised): exit code 1"
        in capsys.readouterr().err
    )


def _one_error(capsys):
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def test_a_paper_in_which_every_configuration_diverges_exits_1(tmp_path, capsys):
    from nsvctl.files.gains_file import write_gains
    from nsvctl.blocks.params import CascadeGains, GAIN_SETS

    data = GAIN_SETS["tuned"].to_dict()
    data["slow"]["observer"]["K"] = [1e308]  # finite, accepted, flies to infinity
    gains = write_gains(str(tmp_path / "huge.json"), CascadeGains.from_dict(data), "huge")
    assert (
        main(
            [
                "paper",
                "--gains",
                gains,
                "--T",
                "1",
                "--t-skip",
                "0.5",
                "--no-figures",
                "--no-progress",
                "--out",
                str(tmp_path / "out"),
            ]
        )
        == 1
    )
    err = capsys.readouterr().err
    assert "nsvctl paper: no configuration finished (all 2 diverged): exit code 1" in err
    assert (tmp_path / "out" / "metrics.md").exists()  # the table says how each ended


def test_a_compare_in_which_every_run_diverges_exits_1(tmp_path, capsys):
    # Euler at 35 ms, inside the filters' stability limit, is too coarse for the TSM cascade
    assert (
        main(
            [
                "compare",
                "--controllers",
                "tsm",
                "--scenarios",
                "paper",
                "--T",
                "2",
                "--dt",
                "0.035",
                "--t-skip",
                "0.5",
                "--no-figures",
                "--no-progress",
                "--out",
                str(tmp_path / "out"),
            ]
        )
        == 1
    )
    assert (
        "nsvctl compare: no run finished (all 1 diverged): exit code 1" in capsys.readouterr().err
    )


def test_a_replay_whose_run_diverges_exits_1_in_one_line(tmp_path, capsys):
    path = tmp_path / "c.toml"
    path.write_text(CAMPAIGN.format(name="none") + "[vary]\ndisturbance_scale = 1e7\n")
    assert main(["replay", str(path), "0", "--out", str(tmp_path / "out")]) == 1
    err = _one_error(capsys)
    assert err.startswith("nsvctl replay: the run diverged at t = ") and "exit code 1" in err
    assert not (tmp_path / "out").exists()  # nothing was written: no folder left


def test_a_tuning_in_which_every_case_fails_exits_1(tmp_path, capsys):
    path = tmp_path / "t.toml"
    path.write_text(
        CAMPAIGN.format(name="t") + '[vary]\ndisturbance_scale = 1e7\n'
        '[tune]\ntrials = 2\ngeneration = 2\nstartup_trials = 2\nheldout_cases = 2\n'
        '[tune.objective]\nmetrics = ["alpha_rms_deg"]\n[tune.parameters]\n'
        '"slow.observer.K" = { low = 2.0, high = 200.0 }\n'
    )
    assert (
        main(
            [
                "tune",
                str(path),
                "--out",
                str(tmp_path / "out"),
                "--executor",
                "serial",
                "--no-figures",
                "--no-progress",
            ]
        )
        == 1
    )
    assert (
        "nsvctl tune: no case of any of the 2 trials finished: exit code 1"
        in capsys.readouterr().err
    )


def test_a_campaign_folder_from_before_the_rule_is_resumed_by_its_campaign_only(
    campaign_folder, tmp_path, capsys
):
    import shutil

    legacy = tmp_path / "legacy"
    shutil.copytree(campaign_folder / "cr", legacy)
    os.remove(legacy / MARKER)  # as written before the rule
    for name in ("s", "r"):  # another campaign: no definition of its own
        argv = [
            "campaign",
            str(campaign_folder / f"{name}.toml"),
            "--out",
            str(legacy),
            "--executor",
            "serial",
            "--no-progress",
        ]
        if name == "s":
            assert main(argv + ["--resume"]) == 2
            assert "holds files nsvctl did not write" in _error(capsys)
    assert main(argv + ["--resume"]) == 0  # its own: adopted, the journal's rules check
    marker = json.loads((legacy / MARKER).read_text())
    assert marker["owner"] == "nsvctl campaign 'r'" and "r.jsonl" in marker["written"]
