"""Campaigns: reproducibility across executors, fault tolerance, resume, summary."""

import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from nsvctl.analysis.campaign import (
    Campaign,
    Distribution,
    load_campaign,
    case_parameters,
    evaluate_case,
    wilson_interval,
    configure_case,
)
from nsvctl.analysis.executors import run_campaign
from nsvctl.files.jsonio import json_ready
from nsvctl.studies.scenario import cascade_metrics
from nsvctl.studies.study import simulate_cascade
from nsvctl.analysis.journal import read_journal, journal_path
from nsvctl.analysis.campaign_report import (
    summarize,
    format_summary,
    campaign_figures,
    scatter_figure,
    KEY_METRICS,
)

SMALL = dict(
    name="small",
    cases=8,
    seed=11,
    batch_size=2,
    scenario={"T": 6.0, "dt": 2e-3},
    vary={
        "eps_F": {"dist": "uniform", "low": -0.3, "high": 0.3},
        "eps_M": {"dist": "uniform", "low": -0.3, "high": 0.3},
        "disturbance_phase": {"dist": "uniform", "low": 0.0, "high": 6.28},
        "moment_limit_scale": {"dist": "choice", "values": [0.05, 1.0]},
    },
)


def small(**changes):
    return Campaign(**{**SMALL, **changes})


def strip(rows):
    return [{k: v for k, v in r.items()} for r in rows]


@pytest.fixture(scope="module")
def serial_rows(tmp_path_factory):
    return run_campaign(
        small(), str(tmp_path_factory.mktemp("serial")), executor="serial", progress=False
    )


def test_every_case_once_with_its_parameters(serial_rows):
    assert [r["index"] for r in serial_rows] == list(range(8))
    for r in serial_rows:
        params, seed = case_parameters(small(), r["index"])
        assert r["seed"] == seed
        assert r["param_eps_F"] == params["eps_F"]
        assert -0.3 <= r["param_eps_F"] <= 0.3


def test_a_case_reproduces_alone_from_its_index(serial_rows):
    again = evaluate_case(small(), 5)
    assert json.dumps(again, sort_keys=True) == json.dumps(serial_rows[5], sort_keys=True)


def test_seeds_are_the_spawned_children_of_the_master_seed():
    children = np.random.SeedSequence(11).spawn(8)
    rng = np.random.default_rng(children[3])
    drawn = {name: None for name in sorted(SMALL["vary"])}
    params, _ = case_parameters(small(), 3)
    # first sorted name is disturbance_phase: uniform(0, 6.28)
    assert params["disturbance_phase"] == rng.uniform(0.0, 6.28)
    assert set(params) == set(drawn)


def test_weak_saturation_cases_are_recorded_not_lost(serial_rows):
    weak = [r for r in serial_rows if r["param_moment_limit_scale"] == 0.05]
    assert weak, "the sample should contain a 5 %-authority case"
    assert all(not r["passed"] and r["reason"] and not r["error"] for r in weak)
    assert all(r["error"] == "" for r in serial_rows)


@pytest.mark.slow
def test_processes_and_dask_give_identical_results(serial_rows, tmp_path):
    procs = run_campaign(
        small(), str(tmp_path / "p"), executor="processes", workers=2, progress=False
    )
    dask = run_campaign(small(), str(tmp_path / "d"), executor="dask", workers=2, progress=False)
    ref = json.dumps(serial_rows, sort_keys=True)
    assert json.dumps(procs, sort_keys=True) == ref
    assert json.dumps(dask, sort_keys=True) == ref


@pytest.mark.slow
def test_dask_campaign_survives_a_killed_worker(tmp_path):
    from distributed import Client, LocalCluster

    campaign = small(cases=40, batch_size=2, name="killed", scenario={"T": 30.0, "dt": 1e-3})
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        with Client(cluster) as client:
            pids = list(client.run(os.getpid).values())
        journal = journal_path(campaign, str(tmp_path))
        killed = []

        def kill_when_started():
            deadline = time.time() + 120
            while time.time() < deadline:
                if os.path.exists(journal) and len(read_journal(journal)) >= 2:
                    os.kill(pids[0], signal.SIGKILL)
                    killed.append(len(read_journal(journal)))
                    return
                time.sleep(0.01)

        killer = threading.Thread(target=kill_when_started)
        killer.start()
        rows = run_campaign(
            campaign, str(tmp_path), scheduler=cluster.scheduler_address, progress=False
        )
        killer.join()
        assert killed and killed[0] < campaign.cases, "the worker died mid-campaign"
        with Client(cluster) as client:
            assert pids[0] not in client.run(os.getpid).values()  # it really died
    assert [r["index"] for r in rows] == list(range(40))
    with open(journal) as fh:
        indices = [json.loads(line)["index"] for line in fh]
    assert sorted(indices) == list(range(40))  # each case exactly once on disk


@pytest.mark.slow
def test_interrupted_campaign_resumes_without_loss_or_duplicates(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(
        'name = "interrupted"\ncases = 16\nseed = 3\nbatch_size = 1\n'
        '[scenario]\nT = 30.0\ndt = 1e-3\n'
        '[vary]\neps_F = { dist = "uniform", low = -0.3, high = 0.3 }\n'
    )
    out = tmp_path / "out"
    cmd = [
        sys.executable,
        "-m",
        "nsvctl",
        "campaign",
        str(path),
        "--out",
        str(out),
        "--executor",
        "serial",
        "--no-progress",
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    journal = out / "interrupted.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline and not (journal.exists() and len(read_journal(journal)) >= 3):
        time.sleep(0.01)
    proc.kill()
    proc.wait()
    before = read_journal(journal)
    assert 3 <= len(before) < 16
    with pytest.raises(ValueError, match="--resume"):
        run_campaign(load_campaign(str(path)), str(out), executor="serial", progress=False)
    rows = run_campaign(
        load_campaign(str(path)), str(out), executor="serial", resume=True, progress=False
    )
    assert [r["index"] for r in rows] == list(range(16))
    with open(journal) as fh:
        indices = [json.loads(line)["index"] for line in fh if line.endswith("\n")]
    assert sorted(indices) == list(range(16))
    for i, row in before.items():
        assert rows[i] == row  # what was done before is kept as it was


@pytest.mark.slow
def test_summary_and_figures(serial_rows, tmp_path):
    s = summarize(small(), serial_rows)
    assert s["cases"] == 8 and s["passed"] == sum(r["passed"] for r in serial_rows)
    assert s["worst"][0]["worst_error_deg"] >= s["worst"][-1]["worst_error_deg"]
    text = format_summary(s)
    assert "95 % CI" in text and "nsvctl replay" in text
    paths = campaign_figures(serial_rows, str(tmp_path), "small")
    assert all(os.path.getsize(p) > 5000 for p in paths) and len(paths) == 2


def test_the_scatter_names_its_axes_by_what_they_are(serial_rows):
    """Labels say what a parameter and a metric are (with the parameter's name), not ids."""
    fig = scatter_figure(serial_rows, "small")
    axes = np.asarray(fig.axes).reshape(len(KEY_METRICS), -1)
    assert [a.get_ylabel() for a in axes[:, 0]] == [label for _, label in KEY_METRICS]
    xlabels = [a.get_xlabel() for a in axes[-1]]
    assert any("ε_F" in x and x.endswith("(eps_F)") for x in xlabels), xlabels


def test_wilson_interval_reference_values():
    lo, hi = wilson_interval(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-4) and hi == pytest.approx(0.9433, abs=1e-4)
    assert wilson_interval(0, 20)[0] == 0.0


def test_configured_case_applies_the_parameters():
    scenario, options, gains, controller = configure_case(
        small(), {"eps_F": 0.2, "disturbance_phase": 1.0, "moment_limit_scale": 0.5, "eps_M": 0.0}
    )
    assert scenario.eps_F == 0.2
    assert scenario.slow_disturbance.phase[0][0] == pytest.approx(1.0)
    assert options.moment_upper[0] == pytest.approx(0.7e6)
    assert (gains, controller) == ("tuned", "tsm")


@pytest.mark.parametrize(
    "changes, match",
    [
        (dict(cases=0), "Campaign.cases=0"),
        (dict(vary={"mass": 1.0}), "vary.mass: unknown parameter"),
        (dict(vary={"eps_F": {"dist": "triangle"}}), "vary.eps_F.dist='triangle'"),
        (dict(vary={"eps_F": {"dist": "uniform", "low": 1.0, "high": 0.0}}), "low <= high"),
        (dict(scenario={"dtt": 1.0}), r"scenario: unknown keys \['dtt'\]"),
        (dict(scenario={"dt": -1.0}), r"scenario.dt=-1.0: must be > 0"),
        (dict(gains="best"), "Campaign.gains='best'"),
        (dict(controller="pid"), "Campaign.controller='pid'"),
    ],
)
def test_bad_campaign_definitions(changes, match):
    with pytest.raises(ValueError, match=match):
        small(**changes)


def test_example_campaign_file_loads():
    here = os.path.dirname(__file__)
    c = load_campaign(os.path.join(here, "..", "examples", "campaign_paper_eps30.toml"))
    assert c.cases == 1000 and set(c.vary) == {"eps_F", "eps_M"}
    assert isinstance(c.vary["eps_F"], Distribution)


def test_what_a_flight_would_vary_reaches_the_scenarios_sources():
    """Command size, frequency, phase and offsets, each disturbance's phase and size on its
    own, the initial rates and the winged cone's c.g.: each parameter changes the scenario it
    says and nothing else, and the sources keep their shape (one compiled loop for all)."""
    from nsvctl.studies.scenario import (
        PAPER_COMMAND,
        PAPER_SLOW_DISTURBANCE,
        PAPER_FAST_DISTURBANCE,
    )

    base = small()
    scenario = configure_case(
        base,
        {
            "command_amplitude_scale": 0.5,
            "command_frequency_scale": 2.0,
            "command_phase": 0.3,
            "beta_d_deg": -1.0,
            "mu_d_deg": 8.0,
            "alpha_d_offset_deg": 1.5,
        },
    )[0]
    c = scenario.command
    assert np.allclose(c.amplitude, 0.5 * np.array(PAPER_COMMAND.amplitude))
    assert np.allclose(c.frequency, 2.0 * np.array(PAPER_COMMAND.frequency))
    assert np.allclose(c.phase, np.array(PAPER_COMMAND.phase) + 0.3)
    assert c.offset == (1.5, -1.0, 8.0)
    assert scenario.slow_disturbance == PAPER_SLOW_DISTURBANCE
    scenario = configure_case(
        base,
        {
            "slow_disturbance_phase": 1.0,
            "fast_disturbance_scale": 3.0,
            "fast_disturbance_phase": -0.5,
            "slow_disturbance_scale": 0.0,
            "p0_degps": 2.0,
            "q0_degps": -1.0,
            "r0_degps": 0.5,
        },
    )[0]
    assert np.allclose(
        scenario.slow_disturbance.phase, np.array(PAPER_SLOW_DISTURBANCE.phase) + 1.0
    )
    assert np.allclose(scenario.slow_disturbance.amplitude, 0.0)
    assert np.allclose(
        scenario.fast_disturbance.amplitude, 3.0 * np.array(PAPER_FAST_DISTURBANCE.amplitude)
    )
    assert np.allclose(
        scenario.fast_disturbance.offset, 3.0 * np.array(PAPER_FAST_DISTURBANCE.offset)
    )
    assert np.allclose(
        scenario.fast_disturbance.phase, np.array(PAPER_FAST_DISTURBANCE.phase) - 0.5
    )
    assert scenario.initial_state_deg[3:] == (2.0, -1.0, 0.5)
    assert scenario.command == PAPER_COMMAND
    wc = Campaign(
        cases=1,
        seed=1,
        vehicle="winged-cone",
        scenario={"T": 6.0},
        t_skip=2.0,
        vary={"cg_aft": {"dist": "uniform", "low": 0.0, "high": 4.4668}},
    )
    assert configure_case(wc, {"cg_aft": 3.0})[0].vehicle.cg_aft == 3.0


def test_a_varied_command_that_leaves_the_fits_is_refused_at_load():
    with pytest.raises(
        ValueError,
        match=r"vary.command_amplitude_scale = uniform\(low=0.5, "
        r"high=2.0\): the value 2.0 in its support cannot be run: .*α_d spans",
    ):
        Campaign(
            cases=1,
            seed=1,
            vehicle="winged-cone",
            t_skip=2.0,
            scenario={"T": 6.0},
            vary={"command_amplitude_scale": {"dist": "uniform", "low": 0.5, "high": 2.0}},
        )
    with pytest.raises(
        ValueError,
        match=r"vary.cg_aft = fixed\(value=1.0\): the value 1.0 in its "
        r"support cannot be run: scenario.cg_aft=1.0: only for "
        r"vehicle_model='winged-cone'",
    ):
        small(vary={"cg_aft": 1.0})


@pytest.mark.slow
def test_campaign_shows_no_bar_in_a_redirected_log(tmp_path, capsys):
    """As every command: the bar only when stderr is a terminal (here it is captured)."""
    from nsvctl.cli import main

    path = tmp_path / "c.toml"
    path.write_text(
        'name = "quiet"\ncases = 2\nseed = 1\nt_skip = 0.5\n'
        '[scenario]\nT = 1.0\ndt = 2e-3\n'
        '[vary]\neps_F = { dist = "uniform", low = -0.1, high = 0.1 }\n'
    )
    assert (
        main(["campaign", str(path), "--out", str(tmp_path / "out"), "--executor", "serial"]) == 0
    )
    err = capsys.readouterr().err
    assert "campaign quiet" not in err and "case/s" not in err, err


def test_the_histograms_count_whole_cases_and_draw_the_pass_threshold(serial_rows):
    from nsvctl.analysis.campaign_report import histogram_figure

    worst = max(r["alpha_max_deg"] for r in serial_rows if r.get("finite"))
    fig = histogram_figure(serial_rows, "small", max_error_deg=worst)
    for ax in fig.axes:
        ticks = ax.get_yticks()
        assert np.allclose(ticks, np.round(ticks)), ticks  # no 0.5 case
    (line,) = [ln for ln in fig.axes[0].lines if ln.get_label() == "pass threshold"]
    assert list(line.get_xdata()) == [worst, worst]
    assert not [ln for ln in fig.axes[3].lines if ln.get_label() == "pass threshold"]


def test_the_campaign_table_is_each_case_run_alone_and_measured_after(serial_rows):
    """Every row of the table (metrics accumulated in the compiled batch, the verdict of
    the criteria) equals its case flown alone by ``simulate_cascade``, the metrics computed
    after the run from the recorded response, and the criteria applied to those."""
    campaign = small()
    for row in serial_rows:
        scenario, options, gains, _ = configure_case(
            campaign, case_parameters(campaign, row["index"])[0]
        )
        response = simulate_cascade(scenario, gains, options, engine="fused")
        alone = cascade_metrics(response, scenario, options, campaign.t_skip)
        passed, reason = campaign.criteria.check(alone, options)
        expected = {**json_ready(alone), "passed": passed, "reason": reason}
        assert {k: row[k] for k in expected} == expected, f"case {row['index']}"
