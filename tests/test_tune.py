"""Tuning: determinism across executors, resume, the start as a floor, refusals, gains files."""

import csv
import json
import os
import signal
from pathlib import Path

import numpy as np
import pytest

from nsvctl.cli import main
from nsvctl.files.gains_file import load_gains, write_gains
from nsvctl.blocks.params import CascadeGains, GAIN_SETS
from nsvctl.analysis.campaign import Campaign, evaluate_batch, load_campaign
from nsvctl import CascadeOptions
from nsvctl.analysis.lqr import BASELINES, BrysonWeights, LQRBaseline, design_lqr
from nsvctl.analysis.tune import (
    OUTPUT_FILES,
    ParameterRange,
    TuningDefinition,
    TuningResult,
    bound_hits,
    controller_of,
    load_tuning,
    start_parameters,
    trial_score,
    tune,
    _storage,
)
from nsvctl.analysis.tune import seed_table
from nsvctl.analysis.tune_report import pareto_front

#: A tuning that runs in seconds: 6 s runs, 2 training cases, small budgets.
CAMPAIGN = {
    "name": "t",
    "cases": 2,
    "seed": 5,
    "batch_size": 1,
    "t_skip": 5.0,
    "scenario": {"T": 6.0, "dt": 1e-3},
    "vary": {
        "eps_F": {"dist": "uniform", "low": -0.3, "high": 0.3},
        "eps_M": {"dist": "uniform", "low": -0.3, "high": 0.3},
        "disturbance_scale": 2.0,
    },
}
TUNE = {
    "trials": 4,
    "generation": 2,
    "startup_trials": 2,
    "heldout_cases": 2,
    "parameters": {
        "slow.observer.K": {"low": 2.0, "high": 200.0, "log": True},
        "slow.law.B": {"low": 0.5, "high": 10.0, "log": True},
        "slow.law.exponent": {"ratios": ["5/9", "7/9", "3/5"]},
    },
}


def definition(campaign=None, **tune_changes):
    return TuningDefinition.from_dict(
        {**CAMPAIGN, **(campaign or {}), "tune": {**TUNE, **tune_changes}}
    )


def params(history):
    return [({k: v for k, v in r.items() if k.startswith("param_")}, r["value"]) for r in history]


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    folder = tmp_path_factory.mktemp("serial")
    return tune(definition(), str(folder), executor="serial", progress=False)


@pytest.mark.slow
@pytest.mark.parametrize("executor", ["processes", "dask"])
def test_serial_and_parallel_executors_give_the_same_trials(serial, tmp_path, executor):
    parallel = tune(
        definition(), str(tmp_path), executor=executor, workers=2, progress=False, figures=False
    )
    assert params(parallel.history) == params(serial.history)
    assert parallel.heldout == serial.heldout
    assert len({json.dumps(p, sort_keys=True) for p, _ in params(serial.history)}) == 4


@pytest.mark.slow
def test_the_command_line_tunes_and_continues(capsys, tmp_path):
    path = tuning_file(tmp_path, trials=2)
    out = tmp_path / "out"
    assert (
        main(
            [
                "tune",
                str(path),
                "--out",
                str(out),
                "--executor",
                "serial",
                "--no-figures",
                "--no-progress",
            ]
        )
        == 0
    )
    assert "2 trials (2 run now)" in capsys.readouterr().out
    assert (
        main(
            [
                "tune",
                str(path),
                "--out",
                str(out),
                "--executor",
                "serial",
                "--no-figures",
                "--no-progress",
            ]
        )
        == 0
    )
    assert "2 trials (0 run now)" in capsys.readouterr().out
    assert isinstance(load_gains(out / "best_gains.json"), CascadeGains)


def test_the_start_is_trial_0_and_the_best_is_never_worse(serial):
    start = serial.history[0]
    assert start["start"] and start["trial"] == 0
    start_params = start_parameters(definition())
    assert {
        k[len("param_") :]: v for k, v in start.items() if k.startswith("param_")
    } == start_params
    assert start_params == {
        "slow.observer.K": 20.0,
        "slow.law.B": 2.0,
        "slow.law.exponent": "5/9",
    }  # the tuned set's
    assert serial.best["value"] <= start["value"]
    assert serial.best["value"] == min(r["value"] for r in serial.history)
    assert [r["best_value"] for r in serial.history] == list(
        np.minimum.accumulate([r["value"] for r in serial.history])
    )


def test_the_best_gains_file_reproduces_the_training_objective(serial):
    gains = load_gains(f"{serial.folder}/best_gains.json")
    assert isinstance(gains, CascadeGains)
    assert gains.slow.observer.K == (serial.best_parameters["slow.observer.K"],)
    d = definition()
    rows = evaluate_batch(d.campaign, list(range(d.campaign.cases)), gains)
    assert d.objective.value(rows) == serial.best["value"]
    # and as a campaign file's gains: the same rows
    campaign = Campaign(**{**CAMPAIGN, "gains": f"{serial.folder}/best_gains.json"})
    again = evaluate_batch(campaign, list(range(campaign.cases)))
    assert [r["alpha_rms_deg"] for r in again] == [r["alpha_rms_deg"] for r in rows]


def test_outputs_are_written_and_reload(serial):
    folder = serial.folder
    for name in OUTPUT_FILES:
        assert (Path(folder) / name).exists(), name
    with open(f"{folder}/history.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["trial"]) for r in rows] == [r["trial"] for r in serial.history]
    loaded = TuningResult.load(folder)
    assert loaded.best["trial"] == serial.best["trial"]
    assert loaded.heldout["best"]["value"] == serial.heldout["best"]["value"]
    assert serial.heldout["seed"] == 6 and serial.heldout["cases"] == 2  # seed + 1


@pytest.mark.slow
def test_a_larger_budget_continues_without_repeating_trials(serial, tmp_path):
    first = tune(
        definition(trials=2), str(tmp_path), executor="serial", progress=False, figures=False
    )
    assert first.evaluated == [0, 1]
    second = tune(
        definition(trials=4), str(tmp_path), executor="serial", progress=False, figures=False
    )
    assert second.evaluated == [2, 3]  # trials 0 and 1 were not run again
    assert second.history[:2] == first.history
    assert params(second.history) == params(serial.history)  # as if never interrupted
    third = tune(
        definition(trials=4), str(tmp_path), executor="serial", progress=False, figures=False
    )
    assert third.evaluated == [] and params(third.history) == params(serial.history)


# --- resumed = uninterrupted, whatever the moment of a kill ------------------------------------

#: Run in a subprocess: the tuning of the JSON definition ``argv[1]`` into ``argv[2]`` with
#: ``argv[3]`` ("serial" or "processes", 2 workers), SIGKILLed at the moment ``argv[4]``:
#: ``told:N`` just after the N-th trial is stored, ``evaluated:N`` when the N-th generation's
#: cases have run and nothing of it is stored, ``writing:N`` half-way through writing the
#: N-th journal line.  The code that runs is the real one; only the kill is added.
KILLER = """
import json, os, signal, sys
import optuna
from optuna.storages.journal import JournalFileBackend
from nsvctl.analysis import tune as module
definition = module.TuningDefinition.from_dict(json.loads(sys.argv[1]))
moment, count = sys.argv[4].split(":")
count = int(count)
calls = []

def kill_at(n):
    calls.append(n)
    if len(calls) == count:
        os.kill(os.getpid(), signal.SIGKILL)

if moment == "told":
    add_trial = optuna.study.Study.add_trial
    def counted(self, trial):
        add_trial(self, trial)
        if isinstance(self._storage, optuna.storages.JournalStorage):
            kill_at(trial)
    optuna.study.Study.add_trial = counted
elif moment == "evaluated":
    evaluate = module.evaluate_controller
    def counted(*args):
        rows = evaluate(*args)
        kill_at(rows)
        return rows
    module.evaluate_controller = counted
else:
    append = JournalFileBackend.append_logs
    def torn(self, logs):
        if len(calls) + 1 == count:
            line = (json.dumps(logs[0], separators=(",", ":")) + "\\n").encode()
            with open(self._file_path, "ab") as fh:
                fh.write(line[:len(line) // 2])
        kill_at(logs)
        append(self, logs)
    JournalFileBackend.append_logs = torn
module.tune(definition, sys.argv[2], executor=sys.argv[3], workers=2, progress=False,
            figures=False)
"""


def killed_run(d, folder, executor, moment):
    """Run the tuning ``d`` in a subprocess killed at ``moment`` (see :data:`KILLER`)."""
    import subprocess
    import sys
    from nsvctl.files.jsonio import to_json

    proc = subprocess.Popen(
        [sys.executable, "-c", KILLER, to_json(d.to_dict()), str(folder), executor, moment],
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        _, err = proc.communicate(timeout=600)
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # its workers, orphaned by the kill
        except ProcessLookupError:
            pass
    assert proc.returncode == -signal.SIGKILL, (moment, proc.returncode, err[-2000:])


def trial_by_trial(result):
    return [
        (
            r["trial"],
            r["generation"],
            r["start"],
            {k: v for k, v in r.items() if k.startswith("param_")},
            r["value"],
        )
        for r in result.history
    ]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """Six trials in three generations of two, never interrupted."""
    folder = tmp_path_factory.mktemp("uninterrupted")
    return tune(definition(trials=6), str(folder), executor="serial", progress=False, figures=False)


@pytest.mark.slow
@pytest.mark.parametrize(
    "executor, moment, stored",
    [
        ("serial", "told:1", 1),  # between the two results of generation 0
        ("serial", "told:4", 4),  # at the end of generation 1
        ("serial", "evaluated:2", 2),  # generation 1 evaluated, nothing of it told
        ("serial", "writing:4", 2),  # half-way through the line of trial 2
        ("processes", "told:3", 3),  # between the two results of generation 1
        ("processes", "evaluated:3", 4),  # generation 2 evaluated, nothing of it told
        ("processes", "writing:2", 0),  # half-way through the line of trial 0
    ],
)
def test_a_run_killed_at_any_moment_resumes_as_if_never_interrupted(
    uninterrupted, tmp_path, caplog, executor, moment, stored
):
    import optuna

    killed_run(definition(trials=6), tmp_path, executor, moment)
    study = optuna.load_study(study_name="t", storage=_storage(str(tmp_path)))
    assert len(study.trials) == stored
    with caplog.at_level("WARNING", logger="nsvctl"):
        resumed = tune(
            definition(trials=6),
            str(tmp_path),
            executor=executor,
            workers=2,
            progress=False,
            figures=False,
        )
    assert resumed.evaluated == list(range(stored, 6))  # nothing told is run again
    assert trial_by_trial(resumed) == trial_by_trial(uninterrupted)
    assert resumed.heldout == uninterrupted.heldout
    torn = [r.getMessage() for r in caplog.records if "cut by a crash" in r.getMessage()]
    assert len(torn) == (moment.startswith("writing"))
    assert not list(tmp_path.glob("study.journal.*"))  # no lock file left behind


@pytest.mark.slow
def test_a_stale_optuna_lock_is_removed_with_a_notice(uninterrupted, tmp_path, caplog):
    tune(definition(trials=2), str(tmp_path), executor="serial", progress=False, figures=False)
    (tmp_path / "study.journal.lock").write_text("")  # what optuna's lock leaves on a kill
    with caplog.at_level("WARNING", logger="nsvctl"):
        resumed = tune(
            definition(trials=6), str(tmp_path), executor="serial", progress=False, figures=False
        )
    notices = [r.getMessage() for r in caplog.records if "lock" in r.getMessage()]
    assert len(notices) == 1 and "study.journal.lock" in notices[0] and "killed" in notices[0]
    assert not (tmp_path / "study.journal.lock").exists()
    assert trial_by_trial(resumed) == trial_by_trial(uninterrupted)


@pytest.mark.slow
def test_a_larger_budget_after_a_partial_generation_continues_exactly(uninterrupted, tmp_path):
    tune(definition(trials=3), str(tmp_path), executor="serial", progress=False, figures=False)
    resumed = tune(
        definition(trials=6), str(tmp_path), executor="serial", progress=False, figures=False
    )
    assert resumed.evaluated == [3, 4, 5]
    assert trial_by_trial(resumed) == trial_by_trial(uninterrupted)


# --- a damaged study file is refused or repaired, never loaded as if whole --------------------


def damaged_copy(uninterrupted, tmp_path, damage):
    import shutil

    folder = tmp_path / "copy"
    shutil.copytree(uninterrupted.folder, folder)
    journal = folder / "study.journal"
    journal.write_bytes(damage(journal.read_bytes()))
    return folder


def flip_digit(data, line):
    """Change one digit of the objective value stored on journal line ``line``: still JSON."""
    lines = data.split(b"\n")
    head, value = lines[line].split(b'"value":', 1)
    digit = value[3:4]
    lines[line] = head + b'"value":' + value[:3] + (b"1" if digit != b"1" else b"2") + value[4:]
    return b"\n".join(lines)


def flip_bytes(data, start, count=64):
    return (
        data[:start] + bytes(b ^ 0x5A for b in data[start : start + count]) + data[start + count :]
    )


def corrupt_line(data, line):
    """Replace the first bytes of line ``line`` (0-based; -2: the last complete one) by bytes
    that make it not JSON, keeping its newline."""
    lines = data.split(b"\n")
    lines[line] = b"}}{{" + lines[line][4:]
    return b"\n".join(lines)


@pytest.mark.slow
@pytest.mark.parametrize(
    "damage, names",
    [
        (lambda d: flip_digit(d, 3), ["trial 2 does not match its checksum"]),
        (lambda d: flip_bytes(d, len(d) // 2), ["study.journal", "damaged"]),
        (lambda d: flip_bytes(d, 10), ["study.journal", "damaged"]),
        (
            lambda d: b"\n".join(d.split(b"\n")[:2] + d.split(b"\n")[3:]),  # trial 1 removed
            ["does not match its checksum"],
        ),
        (
            lambda d: b"\n".join(
                l
                for l in d.split(b"\n")
                if b"nsvctl_digest" not in l or l.count(b"generation\":0") == 0
            ),
            ["does not match"],
        ),
        (lambda d: d.replace(b"nsvctl_digest", b"nsvctl_digesT"), ["carry no checksums"]),
        # a complete line made not JSON: the last one (which optuna's reader skips silently)
        # and one inside; named with its line number
        (lambda d: corrupt_line(d, -2), ["study.journal:{last}: not valid JSON"]),
        (lambda d: corrupt_line(d, 3), ["study.journal:4: not valid JSON"]),
    ],
)
def test_a_damaged_study_is_refused_naming_the_file(uninterrupted, tmp_path, capsys, damage, names):
    folder = damaged_copy(uninterrupted, tmp_path, damage)
    before = (folder / "study.journal").read_bytes()
    with pytest.raises(ValueError) as exc:
        tune(definition(trials=6), str(folder), executor="serial", progress=False)
    message = str(exc.value)
    assert message.startswith(str(folder / "study.journal")) and "\n" not in message
    last = before.count(b"\n")
    for name in names:
        name = name.format(last=last)
        assert name in message, (name, message)
    assert (folder / "study.journal").read_bytes() == before  # nothing written to it


@pytest.mark.slow
@pytest.mark.parametrize(
    "cut, notice",
    [
        (lambda d: d[:-40], "cut by a crash"),  # a torn last line
        (lambda d: b"\n".join(d.split(b"\n")[:-3]) + b"\n", "the journal was cut"),  # 2 lines
    ],
)
def test_a_cut_study_is_repaired_with_a_notice_and_reruns_exactly(
    uninterrupted, tmp_path, caplog, cut, notice
):
    folder = damaged_copy(uninterrupted, tmp_path, cut)
    with caplog.at_level("WARNING", logger="nsvctl"):
        resumed = tune(
            definition(trials=6), str(folder), executor="serial", progress=False, figures=False
        )
    assert sum(notice in r.getMessage() for r in caplog.records) == 1
    assert trial_by_trial(resumed) == trial_by_trial(uninterrupted)


@pytest.mark.slow
def test_a_folder_of_another_tuning_or_of_other_files_is_refused(serial, tmp_path):
    with pytest.raises(ValueError, match="holds another tuning.*seed: 5 -> 6"):
        tune(definition({"seed": 6}), str(serial.folder), executor="serial", progress=False)
    (tmp_path / "history.csv").write_text("user data\n")
    with pytest.raises(ValueError, match="no definition.json"):
        tune(definition(), str(tmp_path), executor="serial", progress=False)
    assert (tmp_path / "history.csv").read_text() == "user data\n"


@pytest.mark.slow
def test_constraints_make_trials_infeasible_and_the_best_feasible(tmp_path):
    d = definition(trials=4, constraints={"m_ctrl_sat_fraction": 0.5})
    result = tune(d, str(tmp_path), executor="serial", progress=False, figures=False)
    for row in result.history:
        assert row["feasible"] == (row["constraint_m_ctrl_sat_fraction"] <= 0)
    assert not result.history[0]["feasible"]  # the start saturates m for 3.3 s of 6 s
    if any(r["feasible"] for r in result.history):
        assert result.best["feasible"]


def test_a_margin_makes_a_trial_just_under_the_limit_infeasible_in_training_only():
    # the start's 95th percentile of the pitch chattering on the two training cases,
    # and a limit it meets by 5 %: inside the nominal limit, outside 90 % of it
    key = "m_ctrl_chatter_Nmps"
    nominal = definition()
    rows = evaluate_batch(nominal.campaign, list(range(nominal.campaign.cases)))
    chatter = float(np.quantile([r[key] for r in rows], 0.95))
    assert chatter > 0
    limit = chatter / 0.95
    plain = definition(constraints={key: limit})
    margin = definition(constraints={key: limit}, constraint_margin=0.9)
    assert trial_score(plain, rows)["feasible"]
    training = trial_score(margin, rows)
    assert not training["feasible"]
    assert training["constraints"][key] == pytest.approx(0.95 / 0.9 - 1.0)
    heldout = trial_score(margin, rows, heldout=True)  # the nominal limit
    assert heldout["feasible"]
    assert heldout["constraints"][key] == pytest.approx(0.95 - 1.0)
    assert heldout == trial_score(plain, rows, heldout=True)


def test_no_margin_keeps_the_fingerprint_and_a_margin_changes_it():
    limits = {"constraints": {"m_ctrl_sat_fraction": 0.5}}
    assert "constraint_margin" not in definition(**limits).to_dict()["tune"]
    assert definition(constraint_margin=1.0, **limits).to_dict() == definition(**limits).to_dict()
    margin = definition(constraint_margin=0.9, **limits)
    assert margin.to_dict()["tune"]["constraint_margin"] == 0.9


@pytest.mark.slow
def test_the_held_out_check_of_a_margin_tuning_uses_the_nominal_limit(tmp_path):
    key = "m_ctrl_chatter_Nmps"
    d = definition(trials=1, constraints={key: 1e9}, constraint_margin=0.5)
    result = tune(d, str(tmp_path), executor="serial", progress=False, figures=False)
    # flown again, independently: the start on the held-out cases
    held = d.heldout_campaign
    rows = evaluate_batch(held, list(range(held.cases)))
    chatter = float(np.quantile([r[key] for r in rows], 0.95))
    assert result.heldout["start"]["constraints"][key] == pytest.approx(chatter / 1e9 - 1.0)
    train = evaluate_batch(d.campaign, list(range(d.campaign.cases)))
    trained = float(np.quantile([r[key] for r in train], 0.95))
    assert result.history[0][f"constraint_{key}"] == pytest.approx(trained / 0.5e9 - 1.0)


@pytest.mark.slow
def test_lqr_weights_tune_and_reload(tmp_path):
    d = definition(
        {"controller": "lqr_aw"},
        trials=2,
        heldout_cases=1,
        parameters={
            "integral_time": {"low": 0.01, "high": 100.0, "log": True},
            "rate_deg.q": {"low": 2.0, "high": 200.0, "log": True},
            "tracking_time.m": {"low": 0.003, "high": 1.0, "log": True},
        },
    )
    assert start_parameters(d) == {
        "integral_time": 0.1,
        "rate_deg.q": 20.0,
        "tracking_time.m": 0.03,
    }
    result = tune(d, str(tmp_path), executor="serial", progress=False, figures=False)
    assert result.best["value"] <= result.history[0]["value"]
    loaded = load_gains(f"{tmp_path}/best_gains.json")
    assert isinstance(loaded, LQRBaseline)
    best = result.best_parameters
    if result.best["trial"] != 0:  # per-axis values where an axis was tuned
        assert loaded.tracking_time == (0.03, best["tracking_time.m"], 0.03)
        assert loaded.weights.rate_deg == (20.0, best["rate_deg.q"], 20.0)
    assert loaded.weights.integral_time == best["integral_time"]
    assert loaded.weights.attitude_deg == BASELINES["lqr_aw"].weights.attitude_deg
    assert loaded == controller_of(d, best, loaded.name)


def test_lqr_sizes_per_axis_replace_one_axis_and_keep_the_scalar_form():
    d = definition(
        {"controller": "lqr_aw"},
        parameters={
            "rate_deg.q": {"low": 2.0, "high": 200.0, "log": True},
            "tracking_time": {"low": 0.003, "high": 1.0, "log": True},
        },
    )
    baseline = controller_of(d, {"rate_deg.q": 5.0, "tracking_time": 0.1})
    assert baseline.weights.rate_deg == (20.0, 5.0, 20.0)
    assert baseline.weights.attitude_deg == 0.1 and baseline.tracking_time == 0.1
    assert controller_of(d, {"rate_deg.q": 20.0, "tracking_time": 0.03}) == BASELINES[
        "lqr_aw"
    ].__class__("tuned", BASELINES["lqr_aw"].weights, 0.03)
    with pytest.raises(
        ValueError,
        match=r"tune.parameters.rate_deg: tunes every axis, and "
        r"\['rate_deg.q'\] tune some again",
    ):
        definition(
            {"controller": "lqr"},
            parameters={
                "rate_deg": {"low": 2.0, "high": 200.0},
                "rate_deg.q": {"low": 2.0, "high": 200.0},
            },
        )
    with pytest.raises(
        ValueError,
        match=r"tune.parameters.tracking_time.m: unknown for "
        r"controller 'lqr'",
    ):
        definition(
            {"controller": "lqr"}, parameters={"tracking_time.m": {"low": 0.01, "high": 1.0}}
        )


# --- best values at a range bound, tuning seeds ------------------------------------------------


def test_a_value_within_10_percent_of_a_bound_on_the_range_scale_is_at_it():
    log = ParameterRange(1.0, 1000.0, log=True).check("slow.law.B")  # 3 decades
    assert log.at_bound(1.0) == "low" and log.at_bound(1000.0) == "high"
    assert log.at_bound(1.9) == "low" and log.at_bound(2.1) is None  # 10**0.3 = 1.995
    assert log.at_bound(510.0) == "high" and log.at_bound(490.0) is None  # 1000 / 1.995
    linear = ParameterRange(1.0, 101.0).check("slow.law.B")
    assert linear.at_bound(10.9) == "low" and linear.at_bound(11.1) is None
    assert linear.at_bound(91.5) == "high" and linear.at_bound(50.0) is None
    # the docs' tuned LQR-AW rate_deg, 150.4 in [2, 200]: 6 % of the range from its top
    assert ParameterRange(2.0, 200.0, log=True).check("rate_deg").at_bound(150.4) == "high"
    assert ParameterRange(ratios=["5/9", "7/9"]).check("slow.law.exponent").at_bound("5/9") is None
    hits = bound_hits(
        {"slow.law.B": log, "slow.law.L": linear}, {"slow.law.B": 990.0, "slow.law.L": 50.0}
    )
    assert hits == [
        {
            "parameter": "slow.law.B",
            "value": 990.0,
            "bound": "high",
            "low": 1.0,
            "high": 1000.0,
            "log": True,
        }
    ]


@pytest.mark.slow
def test_a_best_at_a_bound_is_reported_in_the_summary_files_and_the_report(capsys, tmp_path):
    path = tuning_file(
        tmp_path,
        trials=1,
        heldout_cases=1,  # the start is the best,
        parameters={
            "slow.law.B": {"low": 2.0, "high": 20.0, "log": True},
            "slow.observer.K": {"low": 2.0, "high": 200.0, "log": True},
        },
    )
    out = tmp_path / "out"  # at B's lower bound
    assert (
        main(
            [
                "tune",
                str(path),
                "--out",
                str(out),
                "--executor",
                "serial",
                "--no-figures",
                "--no-progress",
            ]
        )
        == 0
    )
    printed = capsys.readouterr().out
    assert "note: best slow.law.B = 2 sits at the low bound of its range [2, 20]" in printed
    assert "slow.observer.K" not in printed.split("note:")[1]
    summary = json.loads((out / "summary.json").read_text())
    assert [h["parameter"] for h in summary["at_bounds"]] == ["slow.law.B"]
    table = (out / "heldout.md").read_text()
    assert "| `slow.law.B` | [2, 20] log | 2 | 2 | low |" in table
    assert "| `slow.observer.K` | [2, 200] log | 20 | 20 |  |" in table


@pytest.mark.slow
def test_widen_ranges_widens_a_range_the_best_sits_at_and_continues(tmp_path, caplog):
    import optuna

    d = definition(
        trials=1,
        heldout_cases=1,
        widen_ranges=1,
        widen_trials=2,
        parameters={
            "slow.law.B": {"low": 2.0, "high": 20.0, "log": True},
            "slow.observer.K": {"low": 2.0, "high": 200.0, "log": True},
        },
    )
    with caplog.at_level("WARNING", logger="nsvctl"):
        result = tune(d, str(tmp_path), executor="serial", progress=False, figures=False)
    assert result.widened == [
        {
            "after_trial": 0,
            "parameter": "slow.law.B",
            "bound": "low",
            "value": 2.0,
            "range": [0.2, 20.0],
        }
    ]  # the start: B at 2
    assert [r["trial"] for r in result.history] == [0, 1, 2]
    assert any(
        "slow.law.B: best 2 at its low bound after trial 0: range widened to [0.2, 20]"
        in r.getMessage()
        for r in caplog.records
    )
    study = optuna.load_study(study_name="t", storage=_storage(str(tmp_path)))
    assert [t.distributions["slow.law.B"].low for t in study.trials] == [2.0, 0.2, 0.2]
    assert [t.distributions["slow.observer.K"].low for t in study.trials] == [2.0, 2.0, 2.0]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["ranges"]["slow.law.B"] == {"low": 0.2, "high": 20.0, "log": True}
    assert summary["widened"] == result.widened
    again = tune(d, str(tmp_path), executor="serial", progress=False, figures=False)
    assert again.evaluated == [] and again.widened == result.widened  # resumes exactly
    assert ParameterRange(2.0, 20.0).check("x").widened("high") == ParameterRange(2.0, 38.0)
    assert ParameterRange(2.0, 20.0).check("x").widened("low") == ParameterRange(0.2, 20.0)
    assert ParameterRange(30.0, 40.0).check("x").widened("low") == ParameterRange(20.0, 40.0)


def test_intervals_cover_the_true_mean_and_quantile():
    from scipy import stats
    from nsvctl.analysis.campaign import mean_interval, quantile_interval

    rng = np.random.default_rng(1)
    true_q = stats.norm.ppf(0.95)
    samples = rng.normal(size=(1000, 256))  # 256 held-out cases, as in the docs
    mean_hits = [lo <= 0 <= hi for lo, hi in map(mean_interval, samples)]
    q_hits = [lo <= true_q <= hi for lo, hi in (quantile_interval(x, 0.95) for x in samples)]
    assert 0.935 <= np.mean(mean_hits) <= 0.965
    assert 0.94 <= np.mean(q_hits) <= 0.99  # order statistics: conservative
    assert np.isnan(quantile_interval(samples[0][:64], 0.95)[1])  # too few cases for the top
    assert all(map(np.isnan, mean_interval([1.0])))


@pytest.mark.slow
def test_the_sampler_seed_defaults_to_the_seed_and_leaves_the_fingerprint(serial, tmp_path):
    assert "sampler_seed" not in definition().to_dict()["tune"]  # folders of today continue
    assert "seeds" not in definition().to_dict()["tune"]
    same = tune(
        definition(sampler_seed=5), str(tmp_path), executor="serial", progress=False, figures=False
    )
    assert params(same.history) == params(serial.history)


@pytest.mark.slow
def test_tuning_seeds_run_one_tuning_each_and_report_their_spread(capsys, tmp_path):
    path = tuning_file(tmp_path, trials=3, seeds=[0, 1])
    out = tmp_path / "out"
    assert (
        main(
            [
                "tune",
                str(path),
                "--out",
                str(out),
                "--executor",
                "serial",
                "--no-figures",
                "--no-progress",
            ]
        )
        == 0
    )
    printed = capsys.readouterr().out
    results = [TuningResult.load(out / f"seed-{seed}") for seed in (0, 1)]
    first = [{k: v for k, v in r.history[1].items() if k.startswith("param_")} for r in results]
    assert first[0] != first[1]  # the seed moves the search
    assert results[0].history[0]["value"] == results[1].history[0]["value"]  # same cases
    assert results[0].heldout["seed"] == results[1].heldout["seed"] == 6
    summary = json.loads((out / "seeds.json").read_text())
    values = [r.heldout["best"]["value"] for r in results]
    assert summary["seeds"] == [0, 1] and summary["heldout"] == values
    assert summary["mean"] == pytest.approx(np.mean(values))
    assert summary["std"] == pytest.approx(np.std(values, ddof=1))
    assert summary["ci"][0] < summary["mean"] < summary["ci"][1]
    assert len(summary["case_ci"]) == 2 and len(results[0].heldout["best"]["case_values"]) == 2
    table = (out / "seeds.md").read_text()
    assert table.splitlines()[-1].startswith("| tsm | 2 | 0: ") and table in printed
    assert (
        main(
            [
                "tune",
                str(path),
                "--out",
                str(out),
                "--executor",
                "serial",
                "--no-figures",
                "--no-progress",
            ]
        )
        == 0
    )  # continued: nothing re-run
    assert capsys.readouterr().out.count("(0 run now)") == 2


@pytest.mark.slow
def test_seeds_on_the_command_line_replace_the_files_and_are_checked_alike(capsys, tmp_path):
    path = tuning_file(tmp_path, trials=2)
    out = tmp_path / "out"
    common = ["--executor", "serial", "--no-figures", "--no-progress"]
    assert main(["tune", str(path), "--out", str(out), "--seeds", "1", "1", *common]) == 2
    assert "tune.seeds=[1, 1]: must list distinct" in capsys.readouterr().err
    assert not out.exists()  # refused before anything ran
    assert main(["tune", str(path), "--out", str(out), "--seeds", "3", "4", *common]) == 0
    assert json.loads((out / "seeds.json").read_text())["seeds"] == [3, 4]
    assert (out / "seed-3").is_dir() and (out / "seed-4").is_dir()


def test_the_seed_table_leaves_out_an_interval_end_that_does_not_exist():
    """A 95th percentile over fewer than 72 cases has no upper end: the table says ≥ lower."""
    summary = {
        "controller": "tsm",
        "level": 0.95,
        "seeds": [0, 1],
        "heldout": [1.35, 1.34],
        "case_ci": [(0.99, float("nan")), (0.98, 1.5)],
        "feasible": [True, False],
        "mean": 1.345,
        "std": 0.007,
        "ci": (1.28, 1.41),
    }
    row = seed_table([summary]).splitlines()[-1]
    assert "0: 1.35 (≥ 0.99); 1: 1.34 (0.98–1.5)*" in row and "| 1.28–1.41 |" in row


def test_controller_of_replaces_only_the_tuned_gains():
    d = definition()
    gains = controller_of(d, {"slow.observer.K": 50.0, "slow.law.exponent": "7/9"})
    tuned = GAIN_SETS["tuned"]
    assert gains.slow.observer.K == (50.0,) and (gains.slow.law.p, gains.slow.law.q) == (7, 9)
    assert gains.slow.law.B == tuned.slow.law.B and gains.fast == tuned.fast
    assert (gains.slow.observer.p, gains.slow.observer.q) == (5, 9)


def test_pareto_front():
    points = [(1, 5), (2, 2), (3, 3), (5, 1), (2, 2.5), (np.nan, 0)]
    assert pareto_front(points) == [0, 1, 3]


# --- refused at load time -------------------------------------------------------------------


def _toml(value):
    if isinstance(value, dict):
        return "{ " + ", ".join(f'"{k}" = {_toml(v)}' for k, v in value.items()) + " }"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return json.dumps(value) if isinstance(value, str) else repr(value)


def tuning_file(tmp_path, campaign=None, drop=(), **tune_changes):
    """A tuning file (TOML) of the small definition with changes."""
    top = {**CAMPAIGN, **(campaign or {})}
    spec = {**TUNE, **tune_changes}
    for key in drop:
        spec.pop(key, None)
    lines = [f"{k} = {_toml(v)}" for k, v in top.items() if not isinstance(v, dict)]
    for section in ("scenario", "vary", "options"):
        if section in top:
            lines.append(f"[{section}]")
            lines += [f'"{k}" = {_toml(v)}' for k, v in top[section].items()]
    lines.append("[tune]")
    lines += [f"{k} = {_toml(v)}" for k, v in spec.items()]
    path = tmp_path / "tune.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


BAD = [
    (dict(bogus=1), ["tune: unknown keys ['bogus']"]),
    (dict(trials=0), ["tune.trials=0", "integer >= 1"]),
    (dict(trials=2.5), ["tune.trials=2.5", "must be an integer"]),
    (dict(generation=0), ["tune.generation=0"]),
    (dict(heldout_seed=5), ["tune.heldout_seed=5", "must differ from seed"]),
    (dict(parameters={}), ["tune.parameters", "at least one"]),
    (
        dict(parameters={"slow.observer.Q": {"low": 1.0, "high": 2.0}}),
        ["tune.parameters.slow.observer.Q", "unknown", "slow.observer.K"],
    ),
    (
        dict(parameters={"slow.observer.K": {"low": 0.0, "high": 200.0, "log": True}}),
        ["tune.parameters.slow.observer.K", "low=0.0", "0 < low < high (log scale)"],
    ),
    (
        dict(parameters={"slow.observer.K": {"low": 300.0, "high": 200.0}}),
        ["tune.parameters.slow.observer.K", "low=300.0", "0 < low < high"],
    ),
    (
        dict(parameters={"slow.observer.K": {"low": "a", "high": 200.0}}),
        ["tune.parameters.slow.observer.K.low='a'", "must be a real number"],
    ),
    (
        dict(parameters={"slow.observer.K": {"low": 1.0, "high": 200.0, "log": "yes"}}),
        ["tune.parameters.slow.observer.K.log='yes'", "true or false"],
    ),
    (
        dict(parameters={"slow.observer.K": {"low": 1.0, "high": 200.0, "step": 1}}),
        ["tune.parameters.slow.observer.K: unknown keys ['step']"],
    ),
    (
        dict(parameters={"slow.observer.K": {"low": 30.0, "high": 200.0}}),
        ["tune.parameters.slow.observer.K", "starting value 20.0", "outside the range"],
    ),
    (
        dict(parameters={"slow.law.exponent": {"ratios": ["5/9", "4/9"]}}),
        ["tune.parameters.slow.law.exponent.ratios='4/9'", "odd"],
    ),
    (
        dict(parameters={"slow.law.exponent": {"ratios": ["5/9", "9/5"]}}),
        ["tune.parameters.slow.law.exponent.ratios='9/5'", "p < q"],
    ),
    (
        dict(parameters={"slow.law.exponent": {"ratios": ["5/9", "half"]}}),
        ["tune.parameters.slow.law.exponent.ratios='half'", "p/q"],
    ),
    (
        dict(parameters={"slow.law.exponent": {"low": 0.3, "high": 0.9}}),
        ["tune.parameters.slow.law.exponent", "ratios"],
    ),
    (
        dict(parameters={"slow.law.exponent": {"ratios": ["7/9"]}}),
        ["slow.law.exponent", "starting value '5/9'", "outside the range"],
    ),
    (dict(objective={"metrics": ["alpha_rms"]}), ["tune.objective.metrics='alpha_rms'"]),
    (dict(objective={"statistic": "median"}), ["tune.objective.statistic='median'"]),
    (dict(objective={"quantile": 1.5}), ["tune.objective.quantile=1.5", "(0, 1)"]),
    (dict(objective={"weights": 1}), ["tune.objective: unknown keys ['weights']"]),
    (
        dict(constraints={"m_ctrl_sat_fraction": -0.1}),
        ["tune.constraints.m_ctrl_sat_fraction=-0.1", "must be > 0"],
    ),
    (dict(constraints={"chatter": 1.0}), ["tune.constraints='chatter'", "must be one of"]),
    (dict(constraint_margin=0), ["tune.constraint_margin=0", "must be > 0"]),
    (dict(constraint_margin=1.1), ["tune.constraint_margin=1.1", "must be in (0, 1]"]),
    (dict(constraint_margin="90%"), ["tune.constraint_margin='90%'"]),
    (dict(constraint_margin=0.9), ["tune.constraint_margin=0.9", "needs tune.constraints"]),
    (dict(widen_ranges=-1), ["tune.widen_ranges=-1", "integer >= 0"]),
    (dict(widen_ranges=1, widen_trials=0), ["tune.widen_trials=0", "integer >= 1"]),
    (dict(seeds=[]), ["tune.seeds=[]", "at least one"]),
    (dict(seeds=[1, 1]), ["tune.seeds=[1, 1]", "distinct"]),
    (dict(seeds=[0, -1]), ["tune.seeds=-1", "integer >= 0"]),
    (dict(seeds=[0, 1], sampler_seed=2), ["tune.seeds", "not both"]),
    (dict(sampler_seed=1.5), ["tune.sampler_seed=1.5", "must be an integer"]),
    (
        dict(parameters={"tracking_time": {"low": 0.01, "high": 1.0}}),
        ["tune.parameters.tracking_time", "unknown for controller 'tsm'"],
    ),
]


@pytest.mark.parametrize("changes, names", BAD)
def test_bad_tuning_files_are_refused_at_load(capsys, tmp_path, changes, names):
    path = tuning_file(tmp_path, **changes)
    with pytest.raises(ValueError) as exc:
        load_tuning(path)
    message = str(exc.value)
    assert message.startswith(str(path)) and "\n" not in message
    for name in names:
        assert name in message, (name, message)
    code = main(["tune", str(path), "--out", str(tmp_path / "out"), "--executor", "serial"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and names[0] in err
    assert not (tmp_path / "out").exists()  # refused before any file


@pytest.mark.parametrize(
    "campaign, drop, names",
    [
        ({"vary": {"gains": {"values": ["tuned", "paper"]}}}, (), ["vary.gains", "cannot vary"]),
        (
            {"controller": "lqr"},
            (),
            ["tune.parameters.slow.observer.K", "unknown for controller 'lqr'"],
        ),
        ({"seed": -1}, (), ["Campaign.seed=-1"]),
        ({"t_skip": 7.0}, (), ["t_skip=7.0", "must be < scenario.T"]),
        ({"cases": 0}, (), ["Campaign.cases=0"]),
        ({}, ("trials",), ["tune: missing required keys ['trials']"]),
        ({"gains": "missing.json"}, (), ["gains file", "missing.json", "no such file"]),
    ],
)
def test_campaign_rules_apply_to_a_tuning_file(tmp_path, campaign, drop, names):
    path = tuning_file(tmp_path, campaign, drop)
    with pytest.raises(ValueError) as exc:
        load_tuning(path)
    for name in names:
        assert name in str(exc.value), (name, str(exc.value))


def test_a_file_without_a_tune_table_is_refused(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('name = "c"\ncases = 2\nseed = 1\n')
    with pytest.raises(ValueError, match=r"c.toml: tuning file: missing the \[tune\] table"):
        load_tuning(path)


# --- gains files ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "content, names",
    [
        ("{", ["not valid JSON"]),
        ('{"format": "other"}', ["format='other'", "nsvctl-gains"]),
        ('{"format": "nsvctl-gains", "version": 1, "controller": "pid"}', ["controller='pid'"]),
        (
            '{"format": "nsvctl-gains", "version": 1, "controller": "tsm", "gains": {"slow": {}}}',
            ["gains.slow", "must be a table"],
        ),
        (
            '{"format": "nsvctl-gains", "version": 1, "controller": "lqr", "weights": '
            '{"attitude_deg": -1, "rate_deg": 20, "integral_time": 1}, "tracking_time": null}',
            ["BrysonWeights.attitude_deg=-1", "must be > 0"],
        ),
        (
            '{"format": "nsvctl-gains", "version": 1, "controller": "lqr", "weights": '
            '{"attitude_deg": 1, "rate_deg": 20, "integral_time": 1}, "tracking_time": 0.1}',
            ["tracking_time=0.1", "null for controller 'lqr'"],
        ),
    ],
)
def test_bad_gains_files_are_refused(tmp_path, content, names):
    path = tmp_path / "g.json"
    path.write_text(content)
    with pytest.raises(ValueError) as exc:
        load_gains(path)
    assert str(exc.value).startswith(str(path))
    for name in names:
        assert name in str(exc.value), (name, str(exc.value))


def test_a_tsm_gains_file_is_refused_as_a_negative_gain(tmp_path):
    path = tmp_path / "g.json"
    write_gains(path, GAIN_SETS["tuned"], "x")
    data = json.loads(path.read_text())
    data["gains"]["slow"]["law"]["B"] = [-1.0]
    del data["sha256"]  # edited by hand: a version-1 file, without a checksum
    path.write_text(json.dumps({**data, "version": 1}))
    with pytest.raises(ValueError, match=r"gains.slow.LawGains.B=-1.0: must be > 0"):
        load_gains(path)


def test_per_axis_lqr_gains_files_round_trip_and_todays_files_still_load(tmp_path):
    per_axis = LQRBaseline(
        "axes", BrysonWeights(0.1, (20.0, 5.0, 30.0), (1.0, 2.0, 3.0)), (0.01, 0.02, 0.03)
    )
    write_gains(tmp_path / "axes.json", per_axis, "axes")
    assert load_gains(tmp_path / "axes.json") == per_axis
    (tmp_path / "old.json").write_text(  # a file as nsvctl tune wrote it before per-axis sizes
        '{"format": "nsvctl-gains", "version": 1, "controller": "lqr_aw", "name": "old", '
        '"weights": {"attitude_deg": 0.0452, "rate_deg": 150.4, "integral_time": 0.0715}, '
        '"tracking_time": 0.011}'
    )
    assert load_gains(tmp_path / "old.json") == LQRBaseline(
        "old", BrysonWeights(0.0452, 150.4, 0.0715), 0.011
    )
    (tmp_path / "two.json").write_text(
        '{"format": "nsvctl-gains", "version": 1, "controller": "lqr", "name": "two", '
        '"weights": {"attitude_deg": [0.1, 0.2], "rate_deg": 20, "integral_time": 1}, '
        '"tracking_time": null}'
    )
    with pytest.raises(
        ValueError,
        match=r"two.json: BrysonWeights.attitude_deg=\[0.1, 0.2\]: "
        r"must be one number or three",
    ):
        load_gains(tmp_path / "two.json")


def test_per_axis_sizes_equal_to_the_scalar_give_the_same_design():
    scalar = BrysonWeights(0.1, 20.0, 1.0)
    axes = BrysonWeights((0.1,) * 3, (20.0,) * 3, (1.0,) * 3)
    assert np.array_equal(design_lqr(scalar).K, design_lqr(axes).K)
    slower_q = BrysonWeights(0.1, (20.0, 5.0, 20.0), 1.0)
    Q, _ = slower_q.matrices(CascadeOptions().moment_limits)
    assert Q[4, 4] == 1.0 / np.radians(5.0) ** 2 and Q[3, 3] == 1.0 / np.radians(20.0) ** 2
    assert not np.array_equal(design_lqr(slower_q).K, design_lqr(scalar).K)


def test_gains_files_round_trip(tmp_path):
    write_gains(tmp_path / "t.json", GAIN_SETS["paper"], "p")
    again = load_gains(tmp_path / "t.json")
    assert again.slow == GAIN_SETS["paper"].slow and again.fast == GAIN_SETS["paper"].fast
    write_gains(tmp_path / "l.json", BASELINES["lqr"], "l")
    assert load_gains(tmp_path / "l.json").weights == BASELINES["lqr"].weights


@pytest.mark.slow
def test_paper_and_compare_and_campaigns_take_a_gains_file(capsys, tmp_path):
    write_gains(tmp_path / "mine.json", GAIN_SETS["tuned"], "mine")
    write_gains(tmp_path / "lqr.json", BASELINES["lqr_aw"], "lqr_mine")
    assert (
        main(
            [
                "paper",
                "--out",
                str(tmp_path / "p"),
                "--T",
                "6",
                "--gains",
                str(tmp_path / "mine.json"),
                "--delta",
                "saturation",
                "--no-figures",
                "--no-progress",
            ]
        )
        == 0
    )
    assert (tmp_path / "p" / "mine-saturation" / "metrics.json").exists()
    code = main(["paper", "--out", str(tmp_path / "q"), "--gains", str(tmp_path / "lqr.json")])
    err = capsys.readouterr().err
    assert code == 2 and "holds lqr_aw gains" in err and err.count("\n") == 1
    assert (
        main(
            [
                "compare",
                "--out",
                str(tmp_path / "c"),
                "--T",
                "0.3",
                "--t-skip",
                "0.1",
                "--scenarios",
                "paper",
                "--controllers",
                "tsm",
                "--gains",
                str(tmp_path / "mine.json"),
                str(tmp_path / "lqr.json"),
                "--no-figures",
                "--no-progress",
            ]
        )
        == 0
    )
    rows = json.loads((tmp_path / "c" / "comparison.json").read_text())
    assert [r["controller"] for r in rows] == ["tsm", "tsm_mine", "lqr_mine"]
    assert rows[0]["alpha_rms_deg"] == rows[1]["alpha_rms_deg"]  # the same gains
    campaign = tmp_path / "c.toml"
    campaign.write_text(
        f'name = "c"\ncases = 1\nseed = 1\ncontroller = "tsm"\ngains = "{tmp_path / "lqr.json"}"\n'
    )
    with pytest.raises(ValueError, match="holds lqr_aw gains, the controller here is 'tsm'"):
        load_campaign(campaign)


def test_resampled_training_cases_differ_per_seed_and_keep_the_held_out_cases():
    from nsvctl.analysis.campaign import case_parameters
    from nsvctl.analysis.tune import training_case_seed

    plain = definition(seeds=[0, 1, 2])
    assert "resample_cases" not in plain.to_dict()["tune"]  # fingerprints unchanged
    assert {plain.for_seed(s).campaign.seed for s in (0, 1, 2)} == {5}
    resampled = definition(seeds=[0, 1, 2], resample_cases=True)
    assert resampled.to_dict()["tune"]["resample_cases"] is True
    runs = [resampled.for_seed(s) for s in (0, 1, 2)]
    seeds = [r.campaign.seed for r in runs]
    assert len(set(seeds) | {5, 6}) == 5  # new, and not held-out
    assert seeds == [training_case_seed(5, s, 6) for s in (0, 1, 2)]
    draws = [case_parameters(r.campaign, 0)[0]["eps_F"] for r in runs]
    assert len(set(draws)) == 3 and all(-0.3 <= v <= 0.3 for v in draws)
    held_out = {r.heldout_campaign.seed for r in runs} | {plain.heldout_campaign.seed}
    assert held_out == {6}
    assert [r.sampler_seed for r in runs] == [0, 1, 2] and not any(r.resample_cases for r in runs)
    with pytest.raises(ValueError, match=r"tune.resample_cases=true: needs tune.seeds"):
        definition(resample_cases=True)
    with pytest.raises(ValueError, match=r"tune.resample_cases"):
        definition(seeds=[0, 1], resample_cases="yes")


def test_seed_folders_are_the_seeds_tunings_in_seed_order(tmp_path):
    from nsvctl.analysis.tune import seed_folders

    for seed in (10, 2):
        (tmp_path / f"seed-{seed}").mkdir()
        (tmp_path / f"seed-{seed}" / "summary.json").write_text("{}")
    (tmp_path / "seed-notes").mkdir()  # not a seed's tuning: not read
    assert seed_folders(tmp_path) == [
        (2, str(tmp_path / "seed-2")),
        (10, str(tmp_path / "seed-10")),
    ]
    (tmp_path / "seed-3").mkdir()  # a tuning still running
    with pytest.raises(ValueError, match=r"seed-3'?: no summary.json"):
        seed_folders(tmp_path)
    alone = tmp_path / "seed-3"
    with pytest.raises(ValueError, match="no summary.json"):
        seed_folders(alone)
    (alone / "summary.json").write_text("{}")
    assert seed_folders(alone) == [(None, str(alone))]


def _row(trial, value, feasible=True, violation=0.0):
    return {"trial": trial, "value": value, "feasible": feasible, "violation": violation}


def test_best_so_far_falls_with_the_tuners_best_and_measures_the_last_quarter():
    from nsvctl.analysis.tune import best_so_far

    # infeasible start, a feasible trial at 2 (worse objective, but it meets the limits),
    # then improvements at 3 and 6 of 8 trials: over the last quarter (after trial 5) 2.0 -> 1.5
    history = [
        _row(0, 1.0, False, 3.0),
        _row(1, 0.5, False, 4.0),
        _row(2, 4.0),
        _row(3, 2.0),
        _row(4, 3.0),
        _row(5, 2.5),
        _row(6, 1.5),
        _row(7, 1.8),
    ]
    out = best_so_far(history)
    assert out["values"] == [1.0, 1.0, 4.0, 2.0, 2.0, 2.0, 1.5, 1.5]
    assert out["feasible"] == [False, False, True, True, True, True, True, True]
    assert out["last_improvement"] == 6
    assert out["tail_fall"] == pytest.approx(0.25)
    flat = best_so_far([_row(0, 1.0), *[_row(n, 2.0) for n in range(1, 8)]])
    assert flat["tail_fall"] == 0.0 and flat["last_improvement"] == 0
    # a best that becomes feasible in the last quarter: no ratio of unlike bests
    late = best_so_far([_row(n, 1.0, False, 1.0) for n in range(7)] + [_row(7, 5.0)])
    assert np.isnan(late["tail_fall"])
    # three trials: the last quarter holds only the last one; a best of 0: no relative fall
    assert np.isnan(best_so_far([_row(0, 2.0), _row(1, 1.0), _row(2, 0.5)])["tail_fall"])
    assert np.isnan(best_so_far([_row(n, 0.0) for n in range(8)])["tail_fall"])
    for bad in (0.0, 1.0, float("nan")):
        with pytest.raises(ValueError, match="tail="):
            best_so_far(history, tail=bad)
