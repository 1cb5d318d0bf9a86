"""LQR baselines (nsvctl.analysis.lqr) and the TSM-vs-LQR comparison (nsvctl.analysis.compare)."""

import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest
import control
from scipy.linalg import solve_continuous_are

import nsvctl
from nsvctl.studies.scenario import Scenario
from nsvctl.engine.simulate import SimulationDiverged
from nsvctl.files.gains_file import write_gains

from nsvctl.analysis import compare as cmp
from nsvctl.analysis.lqr import (
    BASELINES,
    BrysonWeights,
    LQRBaseline,
    baseline_loop,
    design_baseline,
    design_lqr,
    lqr_controller,
    lqr_loop,
    lqr_reference,
    simulate_lqr,
)

OPTIONS = nsvctl.CascadeOptions()
UPPER, LOWER = OPTIONS.moment_limits.arrays(3)
ANGLES = ["alpha", "beta", "mu"]


@pytest.fixture(scope="module")
def design():
    return design_lqr(BASELINES["lqr"].weights)


def _signal(response, name):
    labels = list(response.output_labels)
    if name in labels:
        return response.outputs[labels.index(name)]
    return response.inputs[list(response.input_labels).index(name)]


def _error_deg(response):
    return np.degrees(
        np.vstack([_signal(response, a) - _signal(response, f"{a}_d") for a in ANGLES])
    )


@pytest.mark.parametrize("field", ["attitude_deg", "rate_deg", "integral_time"])
@pytest.mark.parametrize("value", [0.0, -1.0, float("nan")])
def test_bryson_weights_reject_bad_values(field, value):
    with pytest.raises(ValueError, match=f"BrysonWeights.{field}"):
        BrysonWeights(**{field: value})


def test_bad_baseline_arguments_are_named():
    with pytest.raises(ValueError, match="tracking_time"):
        LQRBaseline("x", BrysonWeights(), tracking_time=0.0)
    with pytest.raises(ValueError, match="LQRBaseline.name"):
        LQRBaseline("lqr 0.1", BrysonWeights())
    with pytest.raises(ValueError, match="LQRBaseline.weights"):
        LQRBaseline("x", (0.1, 20.0, 1.0))
    with pytest.raises(ValueError, match="baseline"):
        simulate_lqr(Scenario(T=0.01), "pid")
    with pytest.raises(ValueError, match="controller"):
        cmp.simulate_controller("pid", Scenario(T=0.01))
    with pytest.raises(ValueError, match="band_deg"):
        cmp.run_metrics(None, OPTIONS.moment_limits, band_deg=0.0)


def test_a_baseline_designs_with_its_weights_and_the_old_methods_warn():
    baseline = BASELINES["lqr_aw"]
    designed = design_baseline("lqr_aw")
    np.testing.assert_array_equal(designed.K, design_lqr(baseline.weights).K)
    with pytest.warns(DeprecationWarning, match="design_baseline"):
        np.testing.assert_array_equal(baseline.design().K, designed.K)
    with pytest.warns(DeprecationWarning, match="baseline_loop"):
        old = baseline.loop(design=designed)
    new = baseline_loop(baseline, design=designed)
    assert (old.name, old.input_labels, old.state_labels) == (
        new.name,
        new.input_labels,
        new.state_labels,
    )


def test_gains_files_read_lqr_baselines_without_the_analysis(tmp_path):
    write_gains(tmp_path / "aw.json", BASELINES["lqr_aw"], "aw")
    code = (
        "import sys; from nsvctl.files.gains_file import load_gains; "
        f"b = load_gains({str(tmp_path / 'aw.json')!r}); "
        "print(type(b).__module__, b.controller, "
        "any(m.startswith('nsvctl.analysis') for m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["nsvctl.blocks.lqr_weights", "lqr_aw", "False"]


def test_bryson_rule_and_stabilizing_gain(design):
    w = design.weights
    Q, R = np.diag(design.Q), np.diag(design.R)
    np.testing.assert_allclose(Q[:3], 1 / np.radians(w.attitude_deg) ** 2)
    np.testing.assert_allclose(Q[3:6], 1 / np.radians(w.rate_deg) ** 2)
    np.testing.assert_allclose(Q[6:], 1 / (np.radians(w.attitude_deg) * w.integral_time) ** 2)
    np.testing.assert_allclose(R, 1 / 1.4e6**2)
    # The SI gain closes the augmented linear loop [ẋ; ė] = [[A, 0], [C, 0]] [x; e] + [B; 0] u.
    A, B = design.model.system.A, design.model.system.B[:, :3]
    A_aug = np.block([[A, np.zeros((6, 3))], [np.eye(3, 6), np.zeros((3, 3))]])
    B_aug = np.vstack([B, np.zeros((3, 3))])
    closed = np.linalg.eigvals(A_aug - B_aug @ design.K)
    assert closed.real.max() < 0.0
    np.testing.assert_allclose(
        np.sort_complex(closed), np.sort_complex(design.closed_loop_eigenvalues), rtol=1e-6
    )
    # LQR optimality in SI: K = R⁻¹ B' P with P the stabilizing CARE solution.
    # (solved here in Bryson units, the only ones in which scipy's CARE converges)
    S = np.r_[
        [np.radians(w.attitude_deg)] * 3,
        [np.radians(w.rate_deg)] * 3,
        [np.radians(w.attitude_deg) * w.integral_time] * 3,
    ]
    Sa, Mu = np.diag(S), np.diag([1.4e6] * 3)
    P_s = solve_continuous_are(
        np.linalg.solve(Sa, A_aug @ Sa), np.linalg.solve(Sa, B_aug @ Mu), np.eye(9), np.eye(3)
    )
    P = np.linalg.solve(Sa, np.linalg.solve(Sa, P_s).T)
    np.testing.assert_allclose(
        design.K,
        np.linalg.solve(design.R, B_aug.T @ P),
        rtol=1e-6,
        atol=1e-9 * np.abs(design.K).max(),
    )


def test_reference_is_the_linear_steady_tracking(design):
    point, A, B = design.model.point, design.model.system.A, design.model.system.B[:, :3]
    x_d, u_d = lqr_reference(design, point.state[:3], np.zeros(3))
    np.testing.assert_allclose(x_d, point.state, atol=1e-15)
    np.testing.assert_allclose(u_d, point.moments, atol=1e-9)
    cmd, rate = np.radians([-8.0, 3.0, 1.0]), np.radians([2.0, -0.5, 0.3])
    x_d, u_d = lqr_reference(design, cmd, rate)
    dx = x_d - point.state
    np.testing.assert_allclose(x_d[:3], cmd)
    np.testing.assert_allclose(A[:3] @ dx, rate, atol=1e-12)  # linear Ω̇ equals Ω̇_d
    np.testing.assert_allclose(A[3:] @ dx + B[3:] @ (u_d - point.moments), 0.0, atol=1e-12)


def test_controller_equals_python_control_servo(design):
    """Without anti-windup the controller is create_statefbk_iosystem's trajgen servo."""
    lin = control.ss(
        design.model.system.A,
        design.model.system.B[:, :3],
        np.eye(6),
        0,
        states=list(nsvctl.STATE_NAMES),
        outputs=list(nsvctl.STATE_NAMES),
        inputs=list(nsvctl.MOMENT_NAMES),
    )
    ref, _ = control.create_statefbk_iosystem(lin, design.K, integral_action=np.eye(3, 6))
    ours = lqr_controller(design)
    rng = np.random.default_rng(3)
    for _ in range(5):
        cmd, rate = np.radians(rng.uniform(-10, 10, 3)), np.radians(rng.uniform(-3, 3, 3))
        x = (
            design.model.point.state
            + np.r_[np.radians(rng.uniform(-5, 5, 3)), np.radians(rng.uniform(-10, 10, 3))]
        )
        e = rng.uniform(-0.05, 0.05, 3)
        x_d, u_d = lqr_reference(design, cmd, rate)
        u_ref = np.r_[x_d, u_d, x]
        u_ours = np.r_[cmd, rate, x]
        np.testing.assert_allclose(
            ours.output(0, e, u_ours)[:3], ref.output(0, e, u_ref), rtol=1e-9, atol=1e-6
        )
        np.testing.assert_allclose(
            ours.dynamics(0, e, u_ours), ref.dynamics(0, e, u_ref), rtol=1e-9, atol=1e-15
        )


def test_anti_windup_pulls_the_command_back_to_the_limit(design):
    aw = lqr_controller(design, tracking_time=0.5)
    plain = lqr_controller(design)
    cmd = design.model.point.state[:3] + np.radians([-20.0, 0.0, 0.0])  # large α error
    u = np.r_[cmd, np.zeros(3), design.model.point.state]
    e = np.zeros(3)
    v = aw.output(0, e, u)[:3]
    assert v[1] < LOWER[1]  # α 20° above the command: nose-down pitch command saturated
    # dv/dt through the integrators: -K_i ė.  Back-calculation adds (sat(v) - v)/T_t.
    K_i = design.K[:, 6:]
    dv_aw, dv_plain = -K_i @ aw.dynamics(0, e, u), -K_i @ plain.dynamics(0, e, u)
    deficit = np.clip(v, LOWER, UPPER) - v
    np.testing.assert_allclose(dv_aw - dv_plain, deficit / 0.5, rtol=1e-8, atol=1e-3)


def test_loop_has_the_cascade_inputs(design):
    loop = lqr_loop(design)
    cascade = nsvctl.nsv_cascade()
    assert list(loop.input_labels) == list(cascade.input_labels)
    for name in ANGLES + ["l_ctrl", "m_ctrl", "n_ctrl"] + [f"v_M[{i}]" for i in range(3)]:
        assert name in loop.output_labels


@pytest.fixture(scope="module")
def nominal_runs():
    scenario = cmp.comparison_scenarios(T=8.0)["nominal"]
    return {c: cmp.simulate_controller(c, scenario) for c in cmp.CONTROLLERS}


@pytest.mark.parametrize("controller", cmp.CONTROLLERS)
def test_nominal_disturbance_free_loops_are_stable(nominal_runs, controller):
    r = nominal_runs[controller]
    assert np.all(np.isfinite(r.outputs))
    err = np.abs(_error_deg(r))
    early, late = err[:, r.time <= 1.0].max(axis=1), err[:, r.time >= 6.0].max(axis=1)
    assert early[0] > 5.0  # α starts 12° off the command α_d(0) = -10°
    assert np.all(late < 0.2)
    assert late.max() < 0.02 * early.max()


@pytest.mark.parametrize("baseline", list(BASELINES))
def test_lqr_moments_never_exceed_the_saturation(baseline):
    scenario = cmp.comparison_scenarios(T=3.0)["large_error"]
    r = simulate_lqr(scenario, baseline)
    M = np.vstack([_signal(r, m) for m in nsvctl.MOMENT_NAMES])
    v = np.vstack([_signal(r, f"v_M[{i}]") for i in range(3)])
    assert np.all(M <= UPPER[:, None]) and np.all(M >= LOWER[:, None])
    assert np.any(v > UPPER[:, None]) and np.any(v < LOWER[:, None])  # the limits were active
    np.testing.assert_array_equal(M, np.clip(v, LOWER[:, None], UPPER[:, None]))


def _synthetic_response(T=10.0, dt=1e-3):
    t = np.arange(int(round(T / dt)) + 1) * dt
    err = np.vstack(
        [
            np.radians(1.0) * np.exp(-t),
            np.radians(0.05) * np.sin(t),
            np.radians(np.select([t < 4.0, t < 4.5], [0.5, -0.3], 0.0)),
        ]
    )
    cmd = np.radians(np.vstack([np.full_like(t, -3.0), np.full_like(t, 2.0), np.full_like(t, 5.0)]))
    M = np.vstack([1e5 * np.sin(2 * t), np.full_like(t, 2e5), np.zeros_like(t)])
    v = M.copy()
    v[1, t < 2.5] = 2e6  # pitch command above the 1.4e6 limit for 2.5 s
    outputs = np.vstack([cmd + err, M, v])
    labels = ANGLES + list(nsvctl.MOMENT_NAMES) + [f"v_M[{i}]" for i in range(3)]
    return control.TimeResponseData(
        t, outputs, None, cmd, output_labels=labels, input_labels=["alpha_d", "beta_d", "mu_d"]
    )


def test_run_metrics_on_a_known_response():
    m = cmp.run_metrics(_synthetic_response(), OPTIONS.moment_limits, t_skip=5.0, band_deg=0.2)
    assert m["alpha_settle_s"] == pytest.approx(np.log(1.0 / 0.2), abs=2e-3)  # e^-t = 0.2
    assert m["beta_settle_s"] == 0.0  # always in band
    assert m["mu_settle_s"] == pytest.approx(4.5, abs=2e-3)
    assert m["alpha_max_all_deg"] == pytest.approx(1.0)
    assert m["alpha_overshoot_deg"] == 0.0  # decays without crossing
    assert m["mu_overshoot_deg"] == pytest.approx(0.3)  # -0.3° after +0.5°
    assert m["beta_overshoot_deg"] == pytest.approx(0.05, rel=1e-6)  # starts on the command
    assert m["alpha_max_deg"] == pytest.approx(np.exp(-5.0), rel=1e-9)
    assert m["beta_rms_all_deg"] == pytest.approx(0.05 * np.sqrt(0.5 - np.sin(20) / 40), rel=1e-3)
    assert m["l_ctrl_rms_Nm"] == pytest.approx(1e5 * np.sqrt(0.5 - np.sin(40) / 80), rel=1e-3)
    assert m["l_ctrl_chatter_Nmps"] == pytest.approx(2e5 / np.sqrt(2), rel=1e-2)
    assert m["m_ctrl_chatter_Nmps"] == 0.0 and m["m_ctrl_rms_Nm"] == pytest.approx(2e5)
    assert m["m_ctrl_sat_time_s"] == pytest.approx(2.5, abs=2e-3)
    assert m["l_ctrl_sat_time_s"] == 0.0
    bad = _synthetic_response(T=3.0)
    bad.outputs[0, -1] = np.radians(5.0)  # leaves the band at the last sample
    assert cmp.run_metrics(bad, OPTIONS.moment_limits, t_skip=1.0)["alpha_settle_s"] == np.inf


@pytest.mark.slow
def test_comparison_end_to_end(tmp_path, monkeypatch):
    scenarios = cmp.comparison_scenarios(T=0.3)
    result = cmp.compare(scenarios, t_skip=0.1)
    assert len(result.rows) == len(scenarios) * len(cmp.CONTROLLERS)
    assert all(r["finite"] for r in result.rows)
    md = cmp.format_table(result)
    assert md.count("\n") == 1 + len(result.rows) and "after 0.1 s" in md
    text = cmp.format_table(result, markdown=False)
    assert "large_error" in text and "lqr_aw" in text
    paths = cmp.save_comparison(result, str(tmp_path))
    assert len(paths) == 3 + len(scenarios)
    csv_text = (tmp_path / "comparison.csv").read_text()
    assert csv_text.count("\n") == 1 + len(result.rows) and "alpha_settle_s" in csv_text
    rows = json.loads((tmp_path / "comparison.json").read_text())
    assert [r["controller"] for r in rows] == [r["controller"] for r in result.rows]
    assert rows[0]["t_diverged"] is None  # NaN is null in JSON
    assert md in (tmp_path / "comparison.md").read_text()
    assert (tmp_path / "compare_large_error.png").stat().st_size > 10_000
    with pytest.raises(ValueError, match="scenario"):
        cmp.overlay_figure(result, "mars")

    def diverge(controller, scenario, options=None, *, engine=None, **recording):
        raise SimulationDiverged(0.125, np.zeros(3))

    monkeypatch.setattr(cmp, "simulate_controller", diverge)
    diverged = cmp.compare({"paper": scenarios["paper"]}, ["lqr"], t_skip=0.1)
    assert diverged.rows[0]["finite"] is False and diverged.rows[0]["t_diverged"] == 0.125
    assert "diverged at t = 0.125 s" in cmp.format_table(diverged)


@pytest.mark.slow
def test_compare_cli(tmp_path, capsys):
    from nsvctl.cli import main

    code = main(
        [
            "compare",
            "--T",
            "0.2",
            "--t-skip",
            "0.1",
            "--scenarios",
            "nominal",
            "--controllers",
            "tsm",
            "lqr_aw",
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 0
    assert "lqr_aw" in capsys.readouterr().out
    for name in ("comparison.csv", "comparison.json", "comparison.md", "compare_nominal.png"):
        assert (tmp_path / name).exists()


@pytest.mark.slow
def test_example_script_runs(tmp_path):
    script = pathlib.Path(__file__).resolve().parents[1] / "examples" / "compare_tsm_lqr.py"
    out = subprocess.run(
        [
            sys.executable,
            str(script),
            "--T",
            "0.3",
            "--t-skip",
            "0.1",
            "--no-figures",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert "lqr_aw: BrysonWeights(" in out and "fastest closed-loop pole" in out
    assert "large_error" in out
    assert (tmp_path / "comparison.md").exists()


@pytest.mark.slow
def test_overlay_figure_names_controllers_and_states_its_symlog_threshold():
    from matplotlib.colors import to_hex
    from nsvctl.studies.figures import ERROR_LINTHRESH
    from nsvctl.files.gains_file import CONTROLLER_NAMES
    from nsvctl.studies.plotting import COLORS

    result = cmp.compare({"nominal": cmp.comparison_scenarios(T=0.3)["nominal"]}, t_skip=0.1)
    fig = cmp.overlay_figure(result, "nominal")
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == [
        "TSM",
        "LQR",
        "LQR + anti-windup",
        "command",
    ]
    assert CONTROLLER_NAMES == {"tsm": "TSM", "lqr": "LQR", "lqr_aw": "LQR + anti-windup"}
    # one colour per controller, the first of the palette, in the order of CONTROLLERS
    colours = [to_hex(h.get_color()) for h in legend.legend_handles[:3]]
    assert colours == [to_hex(c) for c in COLORS[:3]] and len(set(colours)) == 3
    axes = np.array(fig.axes).reshape(3, 3)
    for ax in axes[:, 1]:
        assert ax.get_yscale() == "symlog"
        assert ax.yaxis.get_transform().linthresh == ERROR_LINTHRESH
        assert [t.get_text() for t in ax.texts if "symlog" in t.get_text()] == [
            f"symlog: linear within ±{ERROR_LINTHRESH:g}"
        ]
