"""Trim and linearization of the NSV plant (nsvctl.analysis.trim, nsvctl.analysis.linear)."""

import numpy as np
import pytest

import nsvctl
from nsvctl.vehicles.nsv import plant_derivative

from nsvctl.analysis.trim import trim, TrimPoint
from nsvctl.analysis.linear import linearize_trim, linear_models, controllability, VEHICLE_CASES

VEHICLES = [
    nsvctl.Vehicle(),
    nsvctl.Vehicle(eps_F=-0.1, eps_M=-0.1),
    nsvctl.Vehicle(eps_F=0.1, eps_M=0.1),
]


def _xdot(point):
    return plant_derivative(
        point.state, point.moments, np.zeros(3), np.zeros(3), point.vehicle.constants()
    )


@pytest.mark.parametrize("vehicle", VEHICLES)
@pytest.mark.parametrize(
    "attitude_deg", [(0.0, 2.0, 5.0), (-12.0, 2.0, 5.0), (12.0, -8.0, 30.0), (5.0, 60.0, -45.0)]
)
def test_trim_is_an_equilibrium_at_the_requested_attitude(vehicle, attitude_deg):
    alpha, beta, mu = np.radians(attitude_deg)
    point = trim(vehicle, alpha, beta, mu)
    assert np.max(np.abs(_xdot(point))) < 1e-9
    assert point.residual < 1e-9
    np.testing.assert_allclose(point.state[:3], [alpha, beta, mu], atol=1e-12)
    # The trim is unique: ω = -G_s⁻¹ F_s and M = -J F_f(ω) (docs/model.md).
    c = vehicle.constants()
    omega = -np.linalg.solve(
        nsvctl.slow_gain(point.state[:3]), nsvctl.slow_drift(point.state[:3], c)
    )
    np.testing.assert_allclose(point.state[3:], omega, rtol=1e-8, atol=1e-13)
    np.testing.assert_allclose(
        point.moments, -vehicle.inertia * nsvctl.fast_drift(omega, c), rtol=1e-7, atol=1e-6
    )


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_level_trim_balances_lift_and_weight(vehicle):
    point = trim(vehicle)
    c = vehicle.constants()
    assert point.residual < 1e-9
    np.testing.assert_allclose(c.qS * c.CLa * point.state[0], c.m * c.g, rtol=1e-10)
    np.testing.assert_allclose(point.state[1:], 0.0, atol=1e-12)
    np.testing.assert_allclose(point.moments, 0.0, atol=1e-6)


def test_level_trim_with_bank_keeps_q_zero():
    point = trim(alpha=None, beta=np.radians(3.0), mu=np.radians(20.0))
    assert point.residual < 1e-9
    assert point.state[4] == 0.0
    assert 0.0 < np.degrees(point.state[0]) < 5.0


@pytest.mark.parametrize("beta", [np.pi / 2, -np.pi / 2, 2.0])
def test_unreachable_attitude_is_named(beta):
    with pytest.raises(ValueError, match="unreachable attitude"):
        trim(alpha=0.0, beta=beta)


def test_rate_beyond_limit_is_named():
    # α = 10° at β = μ = 0 needs q = (L - m g)/(m V) ≈ 0.77 °/s: beyond a 0.1 °/s limit.
    options = nsvctl.CascadeOptions(rate_limit_deg=0.1)
    alpha = np.radians(10.0)
    with pytest.raises(ValueError, match="constraint 'rate limit'") as info:
        trim(alpha=alpha, options=options)
    c = nsvctl.Vehicle().constants()
    q = np.degrees((c.qS * c.CLa * alpha - c.m * c.g) / (c.m * c.V))
    assert f"q = {q:.4g} deg/s" in str(info.value)
    trim(alpha=np.radians(10.0))  # within the default ±20 °/s


def test_moment_beyond_saturation_is_named():
    # The §5 mean attitude needs m_ctrl ≈ -2.3e3 N·m (pitch damping of q ≈ -0.22 °/s).
    options = nsvctl.CascadeOptions(moment_upper=1e3, moment_lower=-1e3)
    with pytest.raises(ValueError, match="constraint 'moment saturation'") as info:
        trim(alpha=0.0, beta=np.radians(2.0), mu=np.radians(5.0), options=options)
    assert "m_ctrl" in str(info.value)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(alpha=float("nan")), "alpha"),
        (dict(beta=float("inf")), "beta"),
        (dict(mu="x"), "mu"),
        (dict(vehicle="nsv"), "vehicle"),
        (dict(options=1), "options"),
    ],
)
def test_bad_trim_arguments_are_named(kwargs, name):
    with pytest.raises(ValueError, match=name):
        trim(**kwargs)


def _central_jacobians(point, h_state=1e-6, h_moment=1.0):
    """A and B by central differences of the plant kernel, written out here."""
    c = point.vehicle.constants()
    x0, u0 = point.state, point.inputs

    def f(x, u):
        return plant_derivative(x, u[:3], u[3:6], u[6:], c)

    A = np.column_stack(
        [(f(x0 + h_state * e, u0) - f(x0 - h_state * e, u0)) / (2 * h_state) for e in np.eye(6)]
    )
    steps = np.r_[[h_moment] * 3, [h_state] * 3, [h_moment] * 3]
    B = np.column_stack(
        [(f(x0, u0 + s * e) - f(x0, u0 - s * e)) / (2 * s) for s, e in zip(steps, np.eye(9))]
    )
    return A, B


@pytest.mark.parametrize("vehicle", VEHICLES)
@pytest.mark.parametrize("attitude_deg", [(0.0, 2.0, 5.0), (10.0, -5.0, 40.0)])
def test_linearization_matches_central_differences(vehicle, attitude_deg):
    point = trim(vehicle, *np.radians(attitude_deg))
    sys = linearize_trim(point)
    A, B = _central_jacobians(point)
    np.testing.assert_allclose(sys.A, A, rtol=1e-7, atol=1e-10)
    np.testing.assert_allclose(sys.B, B, rtol=1e-7, atol=1e-16)
    np.testing.assert_array_equal(sys.C, np.eye(6))
    np.testing.assert_array_equal(sys.D, np.zeros((6, 9)))
    # Exact entries of eq. (2): B_ω = J⁻¹ on M_c and d_f, identity on d_s.
    J_inv = np.diag(1.0 / vehicle.inertia)
    np.testing.assert_allclose(sys.B[3:, :3], J_inv, rtol=1e-9, atol=1e-18)
    np.testing.assert_allclose(sys.B[3:, 6:], J_inv, rtol=1e-9, atol=1e-18)
    np.testing.assert_allclose(sys.B[:3, 3:6], np.eye(3), rtol=1e-9, atol=1e-12)
    c = vehicle.constants()  # ∂ṗ/∂p = q̄ S b² C_lp / (2 V I_xx)
    np.testing.assert_allclose(sys.A[3, 3], c.qS * c.b**2 * c.Clp / (2 * c.V * c.Ixx), rtol=1e-8)


def test_linear_model_has_labels_and_is_controllable():
    models = linear_models()
    assert set(models) == set(VEHICLE_CASES)
    for label, model in models.items():
        sys = model.system
        assert list(sys.state_labels) == ["alpha", "beta", "mu", "p", "q", "r"]
        assert list(sys.input_labels)[:3] == ["l_ctrl", "m_ctrl", "n_ctrl"]
        assert list(sys.input_labels)[3:] == [f"d_s[{i}]" for i in range(3)] + [
            f"d_f[{i}]" for i in range(3)
        ]
        np.testing.assert_allclose(
            np.sort_complex(model.eigenvalues), np.sort_complex(np.linalg.eigvals(sys.A))
        )
        info = model.controllability
        assert info["rank"] == 6
        assert 1.0 <= info["condition"] < 1e3
        assert info["pbh_margin"] > 0.01


def test_controllability_detects_a_lost_input():
    sys = linearize_trim(trim())
    sys.B[3, 0] = sys.B[5, 2] = 0.0  # no roll and no yaw moment: the lateral modes are lost
    info = controllability(sys)
    assert info["rank"] < 6
    assert info["pbh_margin"] < 1e-10


def test_trim_point_inputs_and_summary():
    point = trim(alpha=0.0, beta=np.radians(2.0), mu=np.radians(5.0))
    assert isinstance(point, TrimPoint)
    np.testing.assert_array_equal(point.inputs[3:], 0.0)
    s = point.summary()
    assert s["beta_deg"] == pytest.approx(2.0) and s["mu_deg"] == pytest.approx(5.0)
    assert s["m_ctrl_Nm"] == pytest.approx(point.moments[1])
