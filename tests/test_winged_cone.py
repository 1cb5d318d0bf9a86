"""The winged-cone vehicle: trim over the envelope, control allocation, servos, the loops."""

import numpy as np
import pytest
from scipy.optimize import least_squares, lsq_linear

import nsvctl
from nsvctl import CascadeOptions, WingedCone
from nsvctl.vehicles.effectors import allocate, box_least_squares, plant_side, surface_moment
from nsvctl.vehicles.protocol import vehicle_model
from nsvctl.vehicles.nsv import Vehicle
from nsvctl.studies.scenario import Scenario, winged_cone_scenario
from nsvctl.engine.signals import signals
from nsvctl.vehicles.winged_cone import SURFACE_NAMES, SURFACE_RATE_NAMES
from nsvctl.vehicles.winged_cone_aero import aero_coefficients
from nsvctl.analysis.trim import GRID_TOLERANCE, trim_grid, trim_winged_cone

WC = WingedCone()
GEOMETRY = np.array([WC.S, WC.b, WC.cbar])
SCALE = np.array([1.5e6, 5e6, 2e6])  # the winged cone's moment command limits
LOWER, UPPER = WC.actuators.position_limits


def _produced(delta, alpha, vehicle=WC):
    return surface_moment(vehicle, delta, alpha)


def _allocate(command, alpha, vehicle=WC, start=np.zeros(3), weights=np.ones(3)):
    out = np.empty(3)
    allocate(
        np.asarray(command, dtype=float),
        start,
        alpha,
        vehicle.mach,
        vehicle.dynamic_pressure,
        GEOMETRY,
        weights,
        SCALE,
        LOWER,
        UPPER,
        out,
        np.zeros(90),
    )
    return out


# ------------------------------------------------------------------- trim over the envelope


def test_trim_converges_inside_the_limits_at_every_grid_point():
    grid = trim_grid()  # Mach 6-15 x 25-35 km
    assert len(grid) == 15
    for (mach, altitude), point in grid.items():
        plant = nsvctl.winged_cone_plant(point.vehicle)
        dx = plant.dynamics(0.0, point.plant_state, point.inputs)
        assert np.max(np.abs(dx)) <= GRID_TOLERANCE, (mach, altitude)
        assert point.residual <= GRID_TOLERANCE
        assert 0.0 <= np.degrees(point.state[0]) <= 12.0
        assert np.all(point.surfaces >= LOWER) and np.all(point.surfaces <= UPPER)
        assert np.allclose(point.state[1:], 0.0)
        # level flight: the lift carries the weight
        assert point.surfaces[0] == pytest.approx(point.surfaces[1], abs=1e-12)


def test_trim_with_translational_states_holds_speed_with_the_trim_thrust():
    point = trim_winged_cone(WC.replace(translational=True))
    assert point.vehicle.thrust > 0
    plant = nsvctl.winged_cone_plant(point.vehicle)
    dx = plant.dynamics(0.0, point.plant_state, point.inputs)
    assert dx.shape == (9,) and np.max(np.abs(dx)) <= GRID_TOLERANCE
    coefficients = np.empty(6)  # T = D at the trim
    aero_coefficients(
        WC.mach,
        np.degrees(point.state[0]),
        0.0,
        *np.degrees(point.surfaces),
        0.0,
        0.0,
        0.0,
        coefficients,
    )
    drag = WC.dynamic_pressure * WC.S * coefficients[1]
    # the moving-altitude plant reads ρ from the interpolated table (within 1e-7 of ambiance)
    assert point.vehicle.thrust == pytest.approx(drag, rel=1e-7)


def test_trim_refuses_a_condition_outside_the_fits():
    with pytest.raises(
        ValueError, match="mach=3.0: the winged-cone fits are valid for 4 <= Mach <= 24"
    ):
        WingedCone(mach=3.0)
    with pytest.raises(ValueError, match="no angle of attack within 0-12°"):
        trim_winged_cone(WingedCone(mach=4.0, altitude=60000.0))


# ------------------------------------------------------------------------- allocation


def test_box_least_squares_is_the_constrained_optimum():
    rng = np.random.default_rng(3)
    for _ in range(200):
        A = rng.normal(size=(3, 3))
        r, x0 = rng.normal(size=3) * 3, rng.uniform(-0.5, 0.5, 3)
        lower, upper = -rng.uniform(0.2, 1.0, 3), rng.uniform(0.2, 1.0, 3)
        out = np.empty(3)
        box_least_squares(A, r, x0, lower, upper, out, np.zeros(36))
        reference = lsq_linear(A, -r + A @ x0, bounds=(lower, upper), tol=1e-14, method="bvls").x
        assert np.all(out >= lower) and np.all(out <= upper)
        cost = lambda x: np.sum((A @ (x - x0) + r) ** 2)
        assert cost(out) <= cost(reference) + 1e-10


@pytest.mark.parametrize("mach, alpha_deg", [(6.0, 2.0), (8.286, 5.0), (12.0, 10.0), (15, 1.0)])
def test_allocation_reproduces_a_feasible_moment(mach, alpha_deg):
    vehicle = WC.replace(mach=mach)
    rng = np.random.default_rng(int(mach * 10))
    for _ in range(20):
        delta = rng.uniform(0.9 * LOWER, 0.9 * UPPER)
        alpha = np.radians(alpha_deg)
        command = _produced(delta, alpha, vehicle)
        start = rng.uniform(LOWER, UPPER)  # the servos are elsewhere
        got = _allocate(command, alpha, vehicle, start)
        scale = np.max(np.abs(command))
        assert np.max(np.abs(_produced(got, alpha, vehicle) - command)) <= 1e-9 * scale
        assert np.all(got >= LOWER) and np.all(got <= UPPER)


def test_allocation_degrades_to_a_least_error_allocation():
    """An infeasible command: surfaces inside their limits, some at a limit, and an error no
    larger than the start's, within 10 % (median 0.1 %) of scipy's bounded least squares of the
    same (nonlinear, non-convex) moment model from the same two starting points."""
    rng = np.random.default_rng(7)
    excess = []
    for _ in range(60):
        alpha, weights = np.radians(rng.uniform(1.0, 11.0)), rng.uniform(0.5, 2.0, 3)
        command = rng.normal(size=3) * np.array([4e6, 1e7, 5e6])
        start = rng.uniform(LOWER, UPPER)
        got = _allocate(command, alpha, start=start, weights=weights)

        def error(delta):
            return weights * (_produced(delta, alpha) - command) / SCALE

        best = min(
            np.sum(
                error(
                    least_squares(
                        error, x0, bounds=(LOWER, UPPER), xtol=1e-15, ftol=1e-15, gtol=1e-15
                    ).x
                )
                ** 2
            )
            for x0 in (start, np.zeros(3))
        )
        cost = np.sum(error(got) ** 2)
        assert np.all(got >= LOWER) and np.all(got <= UPPER)
        assert cost <= min(np.sum(error(start) ** 2), np.sum(error(np.zeros(3)) ** 2))
        if best > 1e-12:  # infeasible
            assert np.any(np.isclose(got, LOWER) | np.isclose(got, UPPER))
            excess.append(cost / best - 1.0)
    assert len(excess) > 40 and max(excess) <= 0.10 and np.median(excess) <= 1e-3


def test_allocation_reaches_a_feasible_moment_from_far_away():
    """The servos on the other side of their travel: the damped Gauss-Newton still ends on
    the exact allocation within its steps."""
    alpha = np.radians(8.0)
    command = _produced(np.radians([15.0, 12.0, -10.0]), alpha)
    got = _allocate(command, alpha, start=np.radians([-18.0, 18.0, 18.0]))
    assert np.max(np.abs(_produced(got, alpha) - command)) <= 1e-9 * np.max(np.abs(command))


# --------------------------------------------------------------- the plant and the chain


def test_surfaces_produce_in_the_plant_what_the_effectiveness_model_says():
    """Bypassing the allocation and the servos: the moment the surfaces make in the plant's
    rate dynamics is exactly the effectiveness model's, which is the moment-input plant fed
    that moment."""
    plant = nsvctl.winged_cone_plant(WC)
    rng = np.random.default_rng(1)
    for _ in range(10):
        x = np.concatenate(
            [np.radians(rng.uniform([1, -3, -10, -5, -5, -5], [11, 3, 10, 5, 5, 5]))]
        )
        delta = rng.uniform(LOWER, UPPER)
        moment = _produced(delta, x[0])
        by_surfaces = plant.dynamics(0.0, x, np.concatenate([np.zeros(9), delta]))
        by_moment = plant.dynamics(0.0, x, np.concatenate([moment, np.zeros(9)]))
        assert np.allclose(by_surfaces[3:], by_moment[3:], rtol=1e-12, atol=1e-15)


def test_the_moment_option_is_the_paper_chain_and_surfaces_need_a_winged_cone():
    blocks, delta = plant_side(WC, CascadeOptions())
    assert [b.name for b in blocks] == ["nsv_plant", "moment_saturation"]
    assert delta == "saturation"
    blocks, delta = plant_side(WC, vehicle_model("winged-cone").options)
    assert [b.name for b in blocks] == [
        "nsv_plant",
        "moment_saturation",
        "allocation",
        "surface_actuators",
        "effectiveness",
    ]
    assert delta == "measured"
    with pytest.raises(ValueError, match="actuation='surfaces': needs a WingedCone"):
        plant_side(Vehicle(), vehicle_model("winged-cone").options)


def test_design_model_matches_the_fits_at_its_angle_of_attack():
    model = WC.design_model()
    alpha = WC.level_alpha()
    assert model.CLa * alpha == pytest.approx(WC.lift_coefficient(alpha), rel=1e-12)
    assert model.CYb == pytest.approx(-0.466, abs=2e-3)
    assert model.Cmq == pytest.approx(-0.264, abs=3e-3)
    weight = WC.mass * model.gravity
    assert WC.dynamic_pressure * WC.S * WC.lift_coefficient(alpha) == pytest.approx(weight)


# ------------------------------------------------------------------------ the scenarios


def test_a_winged_cone_scenario_keeps_alpha_inside_the_fits():
    scenario = winged_cone_scenario()
    alpha_d, _ = scenario.command.evaluate(scenario.timepts)
    assert 0.0 <= alpha_d[0].min() and alpha_d[0].max() <= 12.0
    assert alpha_d[0][0] == pytest.approx(scenario.initial_state_deg[0])
    with pytest.raises(ValueError, match=r"α_d spans \[-12"):
        Scenario(vehicle_model="winged-cone", command=Scenario().command)
    with pytest.raises(ValueError, match="mach=9.0: only for vehicle_model='winged-cone'"):
        Scenario(mach=9.0)


@pytest.mark.parametrize("controller", ["tsm", "lqr_aw"])
def test_surfaces_never_exceed_their_limits(controller):
    from nsvctl.analysis.compare import simulate_controller

    scenario = winged_cone_scenario(T=8.0)
    response = simulate_controller(controller, scenario, vehicle_model("winged-cone").options)
    act = scenario.vehicle.actuators
    lower, upper = act.position_limits
    positions = signals(response, *SURFACE_NAMES)
    rates = signals(response, *SURFACE_RATE_NAMES)
    assert np.all(positions >= lower[:, None]) and np.all(positions <= upper[:, None])
    assert np.all(np.abs(rates) <= act.rate_limits[:, None])
    assert np.all(np.isfinite(signals(response, "alpha")))


# ------------------------------------------------------------- command line and campaigns


@pytest.mark.slow
def test_compare_and_paper_fly_the_winged_cone_from_the_command_line(tmp_path, capsys):
    from nsvctl.cli import main

    out = tmp_path / "cmp"
    assert (
        main(
            [
                "compare",
                "--vehicle",
                "winged-cone",
                "--T",
                "6",
                "--t-skip",
                "2",
                "--scenarios",
                "nominal",
                "--out",
                str(out),
                "--no-figures",
            ]
        )
        == 0
    )
    table = (out / "comparison.md").read_text()
    assert "surface max / RMS (°)" in table and "outside fits (%)" in table
    assert table.count("| nominal |") == 3
    paper = tmp_path / "paper"
    assert (
        main(
            [
                "paper",
                "--vehicle",
                "winged-cone",
                "--T",
                "3",
                "--t-skip",
                "1",
                "--gains",
                "tuned",
                "--delta",
                "saturation",
                "--out",
                str(paper),
            ]
        )
        == 0
    )
    assert (paper / "tuned-saturation" / "figure4_surfaces.png").exists()
    capsys.readouterr()


def test_a_campaign_over_the_envelope_flies_one_design(tmp_path):
    from nsvctl.analysis.campaign import Campaign, configure_case, run_cases, case_parameters

    campaign = Campaign(
        cases=3,
        seed=1,
        vehicle="winged-cone",
        scenario={"T": 6.0},
        vary={
            "mach": {"dist": "uniform", "low": 7.0, "high": 10.0},
            "eps_S": {"dist": "uniform", "low": -0.2, "high": 0.2},
        },
        criteria={"max_error_deg": 10.0, "moments_within_limits": False},
        t_skip=2.0,
    )
    cases = [case_parameters(campaign, i) for i in range(3)]
    scenarios = [configure_case(campaign, p)[0] for p, _ in cases]
    assert len({s.vehicle.design_model() for s in scenarios}) == 1  # one design
    assert len({s.vehicle.mach for s in scenarios}) == 3
    rows = run_cases(campaign, cases)
    assert all(row["status"] == "completed" and row["finite"] for row in rows)


def test_with_translational_states_the_flight_condition_drifts():
    """An unpowered glide: V falls at the drag deceleration, Mach and q̄ with it, the
    altitude follows the flight-path angle; the controller still flies the manoeuvre."""
    from nsvctl.studies.study import simulate_cascade

    scenario = winged_cone_scenario(T=4.0, translational=True)
    response = simulate_cascade(scenario, "tuned", vehicle_model("winged-cone").options)
    V, h, gamma, mach, qbar = signals(response, "V", "h", "gamma", "mach", "qbar")
    vehicle = scenario.vehicle
    assert V[0] == pytest.approx(vehicle.airspeed) and h[0] == pytest.approx(vehicle.altitude)
    assert np.all(np.diff(V) < 0) and np.all(np.diff(mach) < 0)
    coefficients = np.empty(6)
    aero_coefficients(
        vehicle.mach, 2.0, np.radians(1.0), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, coefficients
    )
    deceleration = vehicle.dynamic_pressure * vehicle.S * coefficients[1] / vehicle.mass
    assert -(V[1] - V[0]) / (response.time[1] - response.time[0]) == pytest.approx(
        (1 + scenario.eps_F) * deceleration, rel=0.05
    )
    assert np.allclose(
        np.diff(h) / np.diff(response.time), (V * np.sin(gamma))[:-1], rtol=1e-6, atol=1e-6
    )
    assert qbar[-1] < qbar[0]
    assert (
        np.degrees(
            np.max(
                np.abs(signals(response, "alpha")[0] - signals(response, "alpha_d")[0])[
                    response.time >= 2.0
                ]
            )
        )
        < 1.0
    )


# ------------------------------------------------- the moment transfer to the centre of gravity


def _wind_to_body_force(alpha, beta, L, D, Y):
    """The aerodynamic force in body axes (x forward, z down), built from the wind axes:
    x_w along the velocity, z_w the unit vector of the plane of symmetry perpendicular to
    it (lift along -z_w), y_w = z_w × x_w completing the right-handed frame."""
    x_w = np.array([np.cos(alpha) * np.cos(beta), np.sin(beta), np.sin(alpha) * np.cos(beta)])
    z_w = np.array([-x_w[2], 0.0, x_w[0]])
    z_w /= np.linalg.norm(z_w)
    y_w = np.cross(z_w, x_w)
    return -D * x_w + Y * y_w - L * z_w


@pytest.mark.parametrize(
    "alpha_deg, beta_deg, p, q, r",
    [(2.0, 0.0, 0.0, 0.0, 0.0), (6.0, 3.0, 0.1, -0.05, 0.02), (10.0, -4.0, -0.2, 0.1, -0.1)],
)
def test_the_cg_transfer_is_r_cross_f_of_the_plants_own_forces(alpha_deg, beta_deg, p, q, r):
    """ṗ, q̇, ṙ with the c.g. x aft of the moment reference point minus those without it, times
    the inertias, equal (x, 0, 0) × F_body: F the fits' lift, drag and side force (in wind
    axes), turned into body axes by an independent construction of the wind frame."""
    surfaces = np.radians([3.0, -2.0, 1.5])
    vehicle = WingedCone(eps_F=0.1, eps_M=-0.1)
    x = 4.4668
    state = np.array([np.radians(alpha_deg), np.radians(beta_deg), 0.1, p, q, r])
    u = np.concatenate([np.zeros(9), surfaces])
    without = nsvctl.winged_cone_plant(vehicle).dynamics(0.0, state, u)
    with_cg = nsvctl.winged_cone_plant(vehicle.replace(cg_aft=x)).dynamics(0.0, state, u)
    coefficients = np.empty(6)
    aero_coefficients(
        vehicle.mach, alpha_deg, state[1], *np.degrees(surfaces), 0.0, 0.0, 0.0, coefficients
    )  # forces do not depend on the rates
    L, D, Y = 1.1 * vehicle.dynamic_pressure * vehicle.S * coefficients[:3]
    expected = np.cross([x, 0.0, 0.0], _wind_to_body_force(state[0], state[1], L, D, Y))
    inertia = np.array([vehicle.Ixx, vehicle.Iyy, vehicle.Izz])
    assert np.allclose((with_cg - without)[3:6] * inertia, expected, rtol=1e-9, atol=1e-6)
    assert np.array_equal(with_cg[:3], without[:3])  # the forces do not change


def test_lift_ahead_of_the_cg_pitches_nose_up_and_side_force_yaws_towards_it():
    """The signs in words: the c.g. aft of the reference point, positive lift pitches the
    nose up (q̇ > 0) and a side force to the right (β < 0, C_Yβ < 0) yaws the nose right."""
    vehicle = WingedCone(cg_aft=4.4668)
    state = np.array([np.radians(5.0), np.radians(-2.0), 0.0, 0.0, 0.0, 0.0])
    u = np.zeros(12)
    dx = nsvctl.winged_cone_plant(vehicle).dynamics(0.0, state, u)
    dx0 = nsvctl.winged_cone_plant(vehicle.replace(cg_aft=0.0)).dynamics(0.0, state, u)
    assert dx[4] > dx0[4] and dx[5] > dx0[5]


def test_the_cg_option_is_checked_and_zero_is_the_reference_point():
    with pytest.raises(ValueError, match=r"WingedCone.cg_aft=nan: must be finite"):
        WingedCone(cg_aft=float("nan"))
    with pytest.raises(ValueError, match="cg_aft"):
        Scenario(cg_aft=4.4668)  # the paper's model has no c.g.
    assert WingedCone().cg_aft == 0.0
    assert winged_cone_scenario(cg_aft=4.4668).vehicle.cg_aft == 4.4668


@pytest.mark.slow
def test_compare_runs_on_the_statically_unstable_airframe_from_the_command_line(tmp_path, capsys):
    from nsvctl.cli import main

    out = tmp_path / "cmp"
    # every controller loses this airframe within 4 s: the table is written, exit code 1
    assert (
        main(
            [
                "compare",
                "--vehicle",
                "winged-cone",
                "--cg-aft",
                "4.4668",
                "--T",
                "4",
                "--t-skip",
                "2",
                "--scenarios",
                "nominal",
                "--out",
                str(out),
                "--no-figures",
            ]
        )
        == 1
    )
    table = (out / "comparison.md").read_text()
    assert table.count("| nominal |") == 3
    assert "no run finished (all 3 diverged): exit code 1" in capsys.readouterr().err
    assert (
        main(
            ["compare", "--vehicle", "winged-cone", "--cg-aft", "nan", "--out", str(tmp_path / "x")]
        )
        == 2
    )
    assert "--cg-aft: 'nan': must be finite" in capsys.readouterr().err
    assert main(["compare", "--cg-aft", "2", "--out", str(tmp_path / "y")]) == 2
    err = capsys.readouterr().err
    assert (
        err.startswith(
            "nsvctl compare: error: Scenario.cg_aft=2.0: only for vehicle_model='winged-cone'"
        )
        and err.count("\n") == 1
    )
    assert not (tmp_path / "y").exists()


def test_the_unstable_airframe_trims_and_its_pitch_diverges_open_loop():
    """With the public simulations' c.g. (4.4668 m aft): the trim of the reference-point
    airframe leaves about +2.8 MN·m nose-up (the lift ahead of the c.g.); re-trimmed, the
    elevons move trailing edge down; the linearization has a divergent pitch mode (an
    eigenvector in α and q), and the LQR designed there stabilises it."""
    from nsvctl.analysis.lqr import BASELINES, winged_cone_model, design_lqr
    from nsvctl.vehicles.winged_cone import SOURCE_CG_AFT

    stable = trim_winged_cone(WC)
    unstable = WC.replace(cg_aft=SOURCE_CG_AFT)
    dx = nsvctl.winged_cone_plant(unstable).dynamics(0.0, stable.plant_state, stable.inputs)
    lift = WC.mass * nsvctl.vehicles.nsv.gravity_at(WC.altitude)  # level flight: L ≈ m g
    assert dx[4] * WC.Iyy == pytest.approx(SOURCE_CG_AFT * lift, rel=0.02)
    assert 2.7e6 < dx[4] * WC.Iyy < 2.9e6
    point = trim_winged_cone(unstable)
    assert point.residual <= GRID_TOLERANCE
    assert np.degrees(stable.surfaces[0] - point.surfaces[0]) > 2.0  # trailing edge down
    model = winged_cone_model(unstable, vehicle_model("winged-cone").options)
    values, vectors = np.linalg.eig(model.system.A)
    k = int(np.argmax(values.real))
    pitch = np.abs(vectors[[0, 4], k])
    assert values[k].real > 1.0 and abs(values[k].imag) < 1e-9
    assert np.linalg.norm(pitch) > 0.9 * np.linalg.norm(vectors[:, k])
    design = design_lqr(
        BASELINES["lqr"].weights, model=model, options=vehicle_model("winged-cone").options
    )
    assert np.all(design.closed_loop_eigenvalues.real < 0)
