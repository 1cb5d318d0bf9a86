"""The §5 paper scenario: the claims of the core issue, files, CLI, validation."""

import csv

import numpy as np
import pytest

import nsvctl
from nsvctl.studies.scenario import Scenario, scenario_inputs
from nsvctl.studies.study import run_scenario, load_result
from nsvctl.studies.paper import run_paper
from nsvctl.cli import main

MOMENTS = ("l_ctrl", "m_ctrl", "n_ctrl")


@pytest.fixture(scope="module")
def tuned():
    return run_scenario(Scenario(), "tuned")


@pytest.fixture(scope="module")
def tuned_half_step():
    return run_scenario(Scenario(dt=5e-4), "tuned")


def test_tuned_tracks_within_a_tenth_of_a_degree_after_5s(tuned):
    for angle in ("alpha", "beta", "mu"):
        assert tuned.metrics[f"{angle}_max_deg"] < 0.1
    late = tuned.response.time >= 5.0
    err = np.degrees(tuned.signal("alpha") - tuned.signal("alpha_d"))
    assert np.max(np.abs(err[late])) < 0.1 and np.max(np.abs(err)) > 5  # a real transient


def test_moments_never_exceed_the_saturation(tuned):
    for name in MOMENTS:
        m = tuned.signal(name)
        assert m.max() <= 1.4e6 and m.min() >= -1.5e6
    rates = np.vstack([tuned.signal(f"omega_c[{i}]") for i in range(3)])
    assert np.all(np.abs(rates) <= np.radians(20.0) + 1e-15)
    assert tuned.metrics["m_ctrl_sat_fraction"] > 0  # the saturation was really hit


def test_observer_estimation_error_under_5_percent(tuned):
    for tag in ("s", "f"):
        for i in range(3):
            assert tuned.metrics[f"D_{tag}[{i}]_rel_err"] < 0.05


def test_halving_dt_changes_the_metrics_by_less_than_10_percent(tuned, tuned_half_step):
    for key, value in tuned.metrics.items():
        if key == "finite" or key.endswith("_chatter_Nmps"):
            # the chattering index is RMS dM/dt: where the moment switches every step it
            # grows as the step shrinks (it measures the discrete switching), not a
            # quantity that converges with dt
            continue
        other = tuned_half_step.metrics[key]
        scale = max(abs(value), abs(other))
        if key.endswith("sat_fraction"):  # a fraction of a 30 s run: compare in absolute terms
            assert abs(value - other) < 0.01, key
        elif scale > 0:
            assert abs(value - other) / scale < 0.10, (key, value, other)


def test_measured_delta_reading_falls_into_a_saturated_limit_cycle():
    # docs/reading.md item 2: with Δω = ω - v_ω the auxiliary state feeds the tracking error back
    res = run_scenario(Scenario(T=12.0), "tuned", nsvctl.CascadeOptions(delta="measured"))
    assert res.metrics["m_ctrl_sat_fraction"] > 0.5
    assert res.metrics["alpha_max_deg"] > 1.0


def test_scenario_inputs_are_the_paper_signals():
    sc = Scenario()
    t = np.array([0.0, 1.0, 7.5])
    U = scenario_inputs(sc, t)
    np.testing.assert_allclose(np.degrees(U[0]), 2 * np.sin(0.5 * t) - 10 * np.cos(0.2 * t))
    np.testing.assert_allclose(np.degrees(U[3]), np.cos(0.5 * t) + 2 * np.sin(0.2 * t))
    np.testing.assert_allclose(np.degrees(U[1:3]), [[2, 2, 2], [5, 5, 5]])
    np.testing.assert_allclose(np.degrees(U[7]), 2 * (np.sin(0.2 * t) + 0.2))  # (40), deg/s
    np.testing.assert_allclose(U[9], 150000 * (np.sin(2 * t) + 0.1))  # (41), N·m


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(initial_state_deg=(2, 90, 0, 0, 0, 0)), "β0=90"),
        (dict(initial_state_deg=(2, 1, 0)), "6 values"),
        (dict(dt=0.0), "Scenario.dt=0.0: must be > 0"),
        (dict(dt=-1e-3), "Scenario.dt"),
        (dict(T=-1.0), "Scenario.T"),
        (dict(method="rk45"), "Scenario.method"),
        (dict(eps_F=-1.5), "eps_F"),
        (dict(disturbance_scale=-1.0), "disturbance_scale"),
    ],
)
def test_scenario_rejects_bad_values(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Scenario(**kwargs)


@pytest.mark.slow
def test_paper_run_writes_figures_csv_and_reloads(tmp_path):
    results = run_paper(
        str(tmp_path),
        gains=["tuned"],
        deltas=["saturation"],
        scenario=Scenario(T=6.0),
        verbose=False,
        csv=True,
        formats=("png", "svg"),
    )
    folder = tmp_path / "tuned-saturation"
    for name in (
        "timeseries.parquet",
        "timeseries.csv",
        "metrics.json",
        "figure1_attitude.png",
        "figure2_moments.png",
        "figure3_disturbance.png",
        "figure3_disturbance.svg",
    ):
        assert (folder / name).stat().st_size > 1000
    assert (tmp_path / "metrics.md").read_text().count("tuned-saturation") == 1
    with open(folder / "timeseries.csv") as fh:
        header = next(csv.reader(fh))
    for col in (
        "time_s",
        "alpha_deg",
        "alpha_d_deg",
        "p_degps",
        "m_ctrl_Nm",
        "v_M1_Nm",
        "Dhat_f0_degps2",
        "D_s2_degps",
        "d_f0_Nm",
    ):
        assert col in header
    res, back = results[0], load_result(str(folder))
    a, b = res.response, back.response
    assert isinstance(b, type(a))
    for attr in ("time", "outputs", "inputs", "states"):  # to the last bit
        assert np.array_equal(getattr(a, attr), getattr(b, attr)), attr
    for attr in ("output_labels", "input_labels", "state_labels", "title", "sysname"):
        assert getattr(a, attr) == getattr(b, attr), attr
    assert back.metrics == res.metrics and back.label == res.label
    assert back.options == res.options and back.scenario.T == res.scenario.T
    df = b.to_pandas()
    assert df.shape == (a.time.size, 1 + 54 + 12 + 6 + 27) and "Dhat_s[0]" in df.columns


def test_saved_columns_carry_si_units(tmp_path):
    import pyarrow.parquet as pq

    res = run_scenario(Scenario(T=6.0))
    res.save(str(tmp_path), figures=False)
    assert not (tmp_path / "timeseries.csv").exists()  # CSV only on request
    schema = pq.read_schema(tmp_path / "timeseries.parquet")
    unit = {f.name: f.metadata[b"unit"].decode() for f in schema}
    assert unit["alpha"] == "rad" and unit["p"] == "rad/s" and unit["Dhat_f[1]"] == "rad/s^2"
    assert unit["l_ctrl"] == "N*m" and unit["D_f[2]"] == "rad/s^2"
    assert unit["tsm_observer_s_z_s[0]"] == "rad" and unit["nsv_plant_q"] == "rad/s"


@pytest.mark.slow
def test_cli_paper_and_bad_input(tmp_path, capsys):
    out = tmp_path / "cli"
    assert (
        main(
            [
                "paper",
                "--out",
                str(out),
                "--T",
                "6",
                "--gains",
                "tuned",
                "--delta",
                "saturation",
                "--no-figures",
            ]
        )
        == 0
    )
    assert "tuned-saturation" in capsys.readouterr().out
    assert (out / "tuned-saturation" / "timeseries.parquet").exists()
    assert main(["paper", "--out", str(out), "--dt", "-1", "--T", "6"]) == 2
    assert "argument --dt: '-1': must be > 0" in capsys.readouterr().err


@pytest.mark.parametrize("engine", ["compiled", pytest.param("blocks", marks=pytest.mark.slow)])
def test_observers_can_start_off_their_surface(engine):
    from nsvctl.studies.study import simulate_cascade

    sigma0 = np.radians([0.5, -0.5, 0.5, 2.0, -2.0, 2.0])
    resp = simulate_cascade(Scenario(T=0.5), sigma0=sigma0, engine=engine)
    sig = lambda n: resp.outputs[list(resp.output_labels).index(n)]  # noqa: E731
    start = [sig(f"z_s[{i}]")[0] - sig(a)[0] for i, a in enumerate(("alpha", "beta", "mu"))]
    start += [sig(f"z_f[{i}]")[0] - sig(a)[0] for i, a in enumerate(("p", "q", "r"))]
    np.testing.assert_allclose(start, sigma0, atol=1e-15)
    # the observer forgets its start: at 0.5 s σ is where the run started on the surface has it
    base = simulate_cascade(Scenario(T=0.5), engine=engine)
    ref = lambda n: base.outputs[list(base.output_labels).index(n)]  # noqa: E731
    np.testing.assert_allclose(
        sig("z_s[0]")[-1] - sig("alpha")[-1],
        ref("z_s[0]")[-1] - ref("alpha")[-1],
        atol=1e-3 * abs(sigma0[0]),
    )
    with pytest.raises(ValueError, match="sigma0"):
        simulate_cascade(Scenario(T=0.5), sigma0=[0.1], engine=engine)
