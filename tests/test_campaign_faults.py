"""Campaign data under faults: killed workers, killed or interrupted runs, torn journals,
changed definitions, two runs on one folder.  Every test runs the real thing (processes,
signals, files); the campaigns are small (T = 2 s, dt = 1e-3 s)."""

import json
import multiprocessing
import os
import signal
import subprocess
import sys
import threading
import time

import psutil
import pytest

from nsvctl.analysis.campaign import Campaign, run_cases, case_parameters
from nsvctl.analysis.campaign_report import summarize
from nsvctl.analysis.executors import MAX_POOL_LOSSES, run_campaign
from nsvctl.analysis.journal import (
    LOCK_NAME,
    definition_path,
    folder_lock,
    journal_line,
    journal_path,
    read_journal,
)
from nsvctl.cli import main

DEFINITION = {
    "name": "faults",
    "seed": 7,
    "batch_size": 2,
    "t_skip": 1.0,
    "scenario": {"T": 2.0, "dt": 1e-3},
    "vary": {
        "eps_F": {"dist": "uniform", "low": -0.3, "high": 0.3},
        "moment_limit_scale": {"dist": "choice", "values": [0.05, 1.0]},
    },
}


def campaign(cases=12, **changes):
    return Campaign.from_dict({**DEFINITION, "cases": cases, **changes})


def write_toml(path, cases, **changes):
    """The definition as a TOML file for the command line."""
    d = {**DEFINITION, "cases": cases, **changes}
    path.write_text(
        f'name = "{d["name"]}"\ncases = {d["cases"]}\nseed = {d["seed"]}\n'
        f'batch_size = {d["batch_size"]}\nt_skip = {d["t_skip"]}\n'
        f'[scenario]\nT = {d["scenario"]["T"]}\ndt = {d["scenario"]["dt"]}\n'
        '[vary]\neps_F = { dist = "uniform", low = -0.3, high = 0.3 }\n'
        'moment_limit_scale = { dist = "choice", values = [0.05, 1.0] }\n'
    )
    return path


def start_campaign(tmp_path, cases, *options, stderr=subprocess.DEVNULL):
    """``nsvctl campaign`` of ``cases`` cases in a subprocess: (process, output folder)."""
    path = write_toml(tmp_path / "c.toml", cases=cases)
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "nsvctl",
            "campaign",
            str(path),
            "--out",
            str(out),
            "--no-progress",
            *options,
        ],
        stdout=subprocess.DEVNULL,
        stderr=stderr,
        text=True,
        preexec_fn=_default_sigint,
    )
    return proc, out


def _default_sigint():
    """Give the campaign process the default Ctrl-C: a test run started in the background
    of a non-interactive shell inherits SIGINT ignored, and Python then keeps ignoring it."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def journal_indices(path):
    with open(path) as fh:
        return [json.loads(line)["index"] for line in fh]


def wait_for_rows(journal, n, proc=None, timeout=120):
    deadline = time.time() + timeout
    while time.time() < deadline:
        if os.path.exists(journal) and len(read_journal(str(journal))) >= n:
            return
        assert proc is None or proc.poll() is None, "the run ended before it was interrupted"
        time.sleep(0.002)
    raise AssertionError(f"{journal}: fewer than {n} rows after {timeout} s")


def same_rows(a, b):
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """Serial rows of the 120-case campaign the fault tests interrupt."""
    return run_campaign(
        campaign(120), str(tmp_path_factory.mktemp("ref")), executor="serial", progress=False
    )


@pytest.mark.slow
def test_a_killed_process_worker_is_replaced_and_every_case_ends_once(reference, tmp_path):
    c = campaign(120)
    journal = journal_path(c, str(tmp_path))
    before = set(multiprocessing.active_children())
    killed = []

    def kill_a_worker():
        wait_for_rows(journal, 2)
        workers = [p for p in multiprocessing.active_children() if p not in before]
        os.kill(workers[0].pid, signal.SIGKILL)
        killed.append(len(read_journal(journal)))

    killer = threading.Thread(target=kill_a_worker)
    killer.start()
    rows = run_campaign(c, str(tmp_path), executor="processes", workers=2, progress=False)
    killer.join()
    assert killed and killed[0] < c.cases, "the worker was killed mid-campaign"
    assert sorted(journal_indices(journal)) == list(range(c.cases))  # each case once on disk
    same_rows(rows, reference)  # identical to the serial run of the same seed


@pytest.mark.slow
def test_workers_that_keep_dying_stop_the_run_with_one_clear_error(tmp_path):
    c = campaign(120)
    before = set(multiprocessing.active_children())
    running = threading.Event()
    running.set()

    def kill_every_worker():
        while running.is_set():
            for p in set(multiprocessing.active_children()) - before:
                try:
                    os.kill(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            time.sleep(0.001)

    killer = threading.Thread(target=kill_every_worker)
    killer.start()
    try:
        with pytest.raises(ChildProcessError, match=f"workers died {MAX_POOL_LOSSES} times"):
            run_campaign(c, str(tmp_path), executor="processes", workers=2, progress=False)
    finally:
        running.clear()
        killer.join()
    rows = read_journal(journal_path(c, str(tmp_path)), c.cases)  # what finished is intact
    assert len(rows) < c.cases


def _children(pid):
    return psutil.Process(pid).children(recursive=True)


def _gone(procs, timeout=15):
    deadline = time.time() + timeout
    alive = procs
    while time.time() < deadline:
        alive = [p for p in alive if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]
        if not alive:
            return []
        time.sleep(0.05)
    return alive


@pytest.mark.slow
def test_a_killed_main_process_takes_its_workers_with_it(tmp_path):
    proc, out = start_campaign(tmp_path, 2000, "--workers", "2")
    wait_for_rows(out / "faults.jsonl", 2, proc)
    workers = _children(proc.pid)
    assert len(workers) >= 2
    proc.kill()
    proc.wait()
    assert _gone(workers) == [], "workers outlived the main process"


@pytest.mark.slow
def test_ctrl_c_then_resume_loses_and_duplicates_nothing(reference, tmp_path):
    # one worker and the first row: the other 119 cases take most of a second, time for the
    # signal to land mid-run even when the compiled loops are already cached
    proc, out = start_campaign(tmp_path, 120, "--workers", "1", stderr=subprocess.PIPE)
    journal = out / "faults.jsonl"
    wait_for_rows(journal, 1, proc)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and err.strip() == "nsvctl campaign: interrupted", err
    before = read_journal(str(journal))
    assert len(before) < 120, "the run finished before the interrupt reached it"
    rows = run_campaign(campaign(120), str(out), executor="serial", resume=True, progress=False)
    assert sorted(journal_indices(journal)) == list(range(120))
    same_rows(rows, reference)
    for i, row in before.items():
        assert rows[i] == row  # kept as it was


def test_a_torn_last_line_is_repaired_before_appending(tmp_path):
    c = campaign(6)
    rows = run_campaign(c, str(tmp_path), executor="serial", progress=False)
    journal = journal_path(c, str(tmp_path))
    with open(journal, "rb") as fh:
        data = fh.read()
    last = data.rstrip(b"\n").rfind(b"\n") + 1
    torn_index = json.loads(data[last:])["index"]
    with open(journal, "wb") as fh:  # a write killed half-way through the last row
        fh.write(data[: last + (len(data) - last) // 2])
    assert torn_index not in read_journal(journal)
    again = run_campaign(c, str(tmp_path), executor="serial", resume=True, progress=False)
    assert sorted(journal_indices(journal)) == list(range(6))  # every line whole JSON, once
    same_rows(again, rows)


@pytest.mark.slow
def test_resume_with_a_changed_definition_is_refused(tmp_path, capsys):
    path = write_toml(tmp_path / "c.toml", cases=6)
    out = tmp_path / "out"
    assert (
        main(["campaign", str(path), "--out", str(out), "--executor", "serial", "--no-progress"])
        == 0
    )
    journal = out / "faults.jsonl"
    stored = journal.read_bytes()
    capsys.readouterr()
    for changes, said in [
        (dict(seed=8), "seed: 7 -> 8"),
        (dict(cases=4), "cases: 6 -> 4"),
        (dict(t_skip=0.5), "t_skip: 1.0 -> 0.5"),
    ]:
        write_toml(path, **{"cases": 6, **changes})
        assert main(["campaign", str(path), "--out", str(out), "--resume"]) == 2
        err = capsys.readouterr().err
        assert said in err and "different definition" in err and len(err.splitlines()) == 1
    changed = campaign(6, vary={"eps_F": {"dist": "uniform", "low": -0.3, "high": 0.4}})
    with pytest.raises(ValueError, match=r"vary\.eps_F\.high: 0\.3 -> 0\.4"):
        run_campaign(changed, str(out), executor="serial", resume=True, progress=False)
    assert journal.read_bytes() == stored  # nothing appended


def test_an_existing_journal_is_never_appended_to_without_resume(tmp_path, capsys):
    path = write_toml(tmp_path / "c.toml", cases=4)
    out = tmp_path / "out"
    assert (
        main(["campaign", str(path), "--out", str(out), "--executor", "serial", "--no-progress"])
        == 0
    )
    stored = (out / "faults.jsonl").read_bytes()
    capsys.readouterr()
    assert main(["campaign", str(path), "--out", str(out), "--executor", "serial"]) == 2
    err = capsys.readouterr().err
    assert "faults.jsonl exists" in err and "--resume" in err and "--out" in err
    assert (out / "faults.jsonl").read_bytes() == stored


@pytest.mark.parametrize("suffix", [".csv", "_summary.md", "_scatter.png"])
def test_a_users_file_with_a_campaign_output_name_is_never_overwritten(tmp_path, suffix):
    user = tmp_path / f"faults{suffix}"
    user.write_text("user data\n")
    with pytest.raises(ValueError, match=f"faults{suffix} exists"):
        run_campaign(campaign(2), str(tmp_path), executor="serial", progress=False)
    assert user.read_text() == "user data\n"
    assert not os.path.exists(journal_path(campaign(2), str(tmp_path)))


@pytest.mark.slow
def test_a_second_run_on_a_locked_folder_is_refused_at_once(tmp_path, capsys):
    proc, out = start_campaign(tmp_path, 600, "--executor", "serial")
    path = tmp_path / "c.toml"
    wait_for_rows(out / "faults.jsonl", 1, proc)
    start = time.perf_counter()
    assert main(["campaign", str(path), "--out", str(out), "--resume", "--executor", "serial"]) == 2
    err = capsys.readouterr().err
    assert "another run (campaign or tuning) is using this folder" in err and LOCK_NAME in err
    assert time.perf_counter() - start < 5
    with pytest.raises(ValueError, match="another run"):
        run_campaign(campaign(600), str(out), executor="serial", progress=False)
    proc.kill()
    proc.wait()
    rows = run_campaign(campaign(600), str(out), executor="serial", resume=True, progress=False)
    assert sorted(journal_indices(out / "faults.jsonl")) == list(range(600))
    assert len(rows) == 600


def test_the_lock_is_released_when_a_run_ends(tmp_path):
    run_campaign(campaign(2), str(tmp_path), executor="serial", progress=False)
    with folder_lock(str(tmp_path)):
        pass


@pytest.mark.parametrize(
    "line, said",
    [
        ({"passed": True}, ":2: damaged: row without an integer 'index'"),
        ({"index": 12}, ":2: damaged: index=12: must be in [0, 4)"),
        ({"index": -1}, ":2: damaged: index=-1: must be in [0, 4)"),
        ({"index": "1"}, ":2: damaged: row without an integer 'index'"),
        ({"index": 0}, ":2: damaged: index=0: already recorded"),
        ('not json\n', ":2: damaged: not a JSON row"),
        ('[1, 2]\n', ":2: damaged: a row without its 'row_sha256'"),
    ],
)
def test_bad_journal_rows_are_refused_with_their_line_number(tmp_path, line, said):
    c = campaign(4)
    run_campaign(c, str(tmp_path), executor="serial", progress=False)
    journal = journal_path(c, str(tmp_path))
    with open(journal) as fh:
        lines = fh.readlines()
    with open(journal, "w") as fh:  # a row with its checksum, or a line that is not a row
        fh.writelines(
            lines[:1] + [journal_line(line) if isinstance(line, dict) else line] + lines[1:]
        )
    with pytest.raises(ValueError) as info:
        run_campaign(c, str(tmp_path), executor="serial", resume=True, progress=False)
    assert str(info.value).startswith(journal) and said in str(info.value)


def test_a_journal_without_its_definition_file_is_not_resumed(tmp_path):
    c = campaign(2)
    run_campaign(c, str(tmp_path), executor="serial", progress=False)
    os.remove(definition_path(c, str(tmp_path)))
    with pytest.raises(ValueError, match="has no definition file"):
        run_campaign(c, str(tmp_path), executor="serial", resume=True, progress=False)


def test_a_failed_batch_gives_each_case_its_own_row():
    c = campaign(3)
    object.__setattr__(c, "t_skip", 100.0)  # past T: the compiled batch itself refuses to run
    cases = [case_parameters(c, i) for i in range(3)]
    rows = run_cases(c, cases)
    assert len({id(r) for r in rows}) == 3
    for row, (_, seed) in zip(rows, cases):
        assert row["status"] == "raised" and row["reason"] == "error" and not row["passed"]
        assert row["seed"] == seed and "t_skip" in row["error"]
    summary = summarize(c, [{"index": i, **r} for i, r in enumerate(rows)])
    assert (summary["raised"], summary["diverged"], summary["passed"]) == (3, 0, 0)


def test_status_and_counts_of_a_run(tmp_path):
    rows = run_campaign(campaign(6), str(tmp_path), executor="serial", progress=False)
    assert {r["status"] for r in rows} == {"completed"}
    s = summarize(campaign(6), rows)
    assert s["raised"] == 0 and s["diverged"] == 0


def test_campaign_files_hold_standard_json_only(tmp_path, capsys):
    path = write_toml(tmp_path / "c.toml", cases=4)
    out = tmp_path / "out"
    assert (
        main(["campaign", str(path), "--out", str(out), "--executor", "serial", "--no-progress"])
        == 0
    )

    def refuse(token):
        raise AssertionError(f"non-standard JSON token {token}")

    for name in ("faults.jsonl", "faults_summary.json", "faults.definition.json"):
        for line in (
            (out / name).read_text().splitlines()
            if name.endswith(".jsonl")
            else [(out / name).read_text()]
        ):
            json.loads(line, parse_constant=refuse)
    row = json.loads((out / "faults.jsonl").read_text().splitlines()[0])
    assert row["diverged_at"] is None  # NaN is written null
