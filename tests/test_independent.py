"""Equations, metrics and rules against derivations made independently of nsvctl's code.

Each expected value here is worked out in the test from first principles, not taken from
the function under test nor from another function of nsvctl that shares its code:

* the slow loop F_s, G_s of (1) from rotation matrices (the body's attitude, the velocity's
  direction and the wind and flight-path axes), differentiated numerically, with γ ≠ 0;
  the fast loop F_f, G_f of (2) from Euler's rigid-body equations J ω̇ + ω × J ω = M;
* every kernel of :mod:`nsvctl.blocks.kernels` against its equation of the paper, typed
  again here channel by channel (numpy's ``linalg.solve`` for G⁻¹);
* the closed loop: the applied moments are sat(v_M) with the nonsymmetric limits (7);
* each metric of :mod:`nsvctl.studies.metrics` on signals whose values are known
  (errors before t_skip made large, so a metric over the wrong points is seen);
* the exponent rule p < q (odd), the Parquet checksum over the column units;
* the fixed-step integrators on ODEs with known solutions, time-dependent ones included
  (the RK4 stage times), with their order of convergence.

``benchmarks/mutation_check.py`` shows which of these tests fail for small wrong changes
of the source.  The names start with the topic (``test_plant_``, ``test_kernel_``, ...)
so that it can select them.
"""

import json

import numpy as np
import numba
import pytest
import control

import nsvctl
from nsvctl.blocks import kernels
from nsvctl.blocks.params import AuxiliaryGains, LawGains, ObserverGains, SaturationLimits
from nsvctl.studies.metrics import response_metrics, OBSERVER_SIGNALS, TRACKING_SIGNALS
from nsvctl.validate import InvalidValue, check_odd_exponent
from nsvctl.vehicles.nsv import (
    Vehicle,
    fast_drift,
    fast_gain,
    plant_derivative,
    slow_drift,
    slow_gain,
)


# ------------------------------------------------------------------ the plant (1)-(2)


def _skew(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _rotation(axis, angle):
    """exp([axis ×] angle) (Rodrigues) for a unit axis."""
    k = _skew(axis)
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * k @ k


def _frame_rotation(i, angle):
    """The frame rotation about axis i (x, y, z = 0, 1, 2) by ``angle`` (a vector's
    coordinates in the rotated frame = this times its coordinates in the old one)."""
    c, s = np.cos(angle), np.sin(angle)
    j, k = (i + 1) % 3, (i + 2) % 3
    R = np.eye(3)
    R[j, j], R[j, k], R[k, j], R[k, k] = c, s, -s, c
    return R


def _attitude(alpha, beta, mu, gamma, chi=0.3):
    """Body attitude C_bi (north-east-down → body) and velocity direction (north-east-down)
    of a vehicle with these aerodynamic angles, flight-path angle γ and heading χ:
    inertial → flight-path axes (χ about z, γ about y), → wind axes (μ about x),
    → body axes (β about z, then -α about y, inverted)."""
    v = np.array([np.cos(gamma) * np.cos(chi), np.cos(gamma) * np.sin(chi), -np.sin(gamma)])
    C_ki = _frame_rotation(1, gamma) @ _frame_rotation(2, chi)
    C_wb = _frame_rotation(2, beta) @ _frame_rotation(1, -alpha)
    return C_wb.T @ _frame_rotation(0, mu) @ C_ki, v


def _aero_angles(C_bi, v):
    """α, β, μ read back from the geometry alone: the velocity in body axes gives α, β;
    μ is the angle about the velocity from the flight-path axes (y_k horizontal) to the
    wind axes (z_w in the body's x-z plane)."""
    v = v / np.linalg.norm(v)
    vb = C_bi @ v
    alpha, beta = np.arctan2(vb[2], vb[0]), np.arcsin(vb[1])
    z_w = np.array([-np.sin(alpha), 0.0, np.cos(alpha)])
    y_w = C_bi.T @ np.cross(z_w, vb)
    y_k = np.cross([0.0, 0.0, 1.0], v)
    y_k /= np.linalg.norm(y_k)
    z_k = np.cross(v, y_k)
    return np.array([alpha, beta, np.arctan2(y_w @ z_k, y_w @ y_k)])


def _angle_rates(vehicle, Omega, omega, h=1e-5):
    """[α̇, β̇, μ̇] by central differences of the geometry: the body turns at ω (body axes),
    C_bi(t) = exp(-[ω ×] t) C_bi; the velocity's direction turns under the force normal to
    it, lift L = q̄S C_Lα α along -z_w, side force Y = q̄S C_Yβ β along the body's y and
    gravity g down, at constant speed V."""
    c = vehicle.constants()
    alpha, beta, mu = Omega
    C, v = _attitude(alpha, beta, mu, vehicle.flight_path_angle)
    L, Y = c.qS * c.CLa * alpha, c.qS * c.CYb * beta
    force_b = -L * np.array([-np.sin(alpha), 0.0, np.cos(alpha)]) + Y * np.array([0.0, 1.0, 0.0])
    a = C.T @ force_b / c.m + np.array([0.0, 0.0, c.g])
    a_normal = a - (a @ v) * v
    rate = np.linalg.norm(omega)

    def at(t):
        turn = np.eye(3) if rate == 0 else _rotation(omega / rate, -rate * t)
        return _aero_angles(turn @ C, v + t * a_normal / c.V)

    return (at(h) - at(-h)) / (2 * h)


STATES = [
    (0.2, -0.15, 0.4, 0.25),
    (np.radians(2.0), np.radians(1.0), 0.0, 0.0),
    (-0.3, 0.5, -1.1, -0.4),
    (0.05, 0.02, 2.5, 0.6),
]  # (α, β, μ, γ)


@pytest.mark.parametrize("alpha, beta, mu, gamma", STATES)
def test_plant_G_s_entry_by_entry_from_a_rotating_body(alpha, beta, mu, gamma):
    vehicle = Vehicle(flight_path_angle=gamma, density=1e-12)  # no force: only ω turns Ω
    Omega = np.array([alpha, beta, mu])
    G = slow_gain(Omega)
    for j in range(3):
        column = _angle_rates(vehicle, Omega, np.eye(3)[j]) - _angle_rates(
            vehicle, Omega, np.zeros(3)
        )
        for i in range(3):
            assert G[i, j] == pytest.approx(column[i], abs=1e-7), (i, j)


@pytest.mark.parametrize("alpha, beta, mu, gamma", STATES)
def test_plant_F_s_entry_by_entry_from_the_forces_on_the_velocity(alpha, beta, mu, gamma):
    vehicle = Vehicle(flight_path_angle=gamma)
    Omega = np.array([alpha, beta, mu])
    expected = _angle_rates(vehicle, Omega, np.zeros(3))
    F = slow_drift(Omega, vehicle.constants())
    assert np.max(np.abs(expected)) > 1e-4  # the forces turn it
    for i in range(3):
        assert F[i] == pytest.approx(expected[i], rel=1e-6, abs=1e-10), i


def test_plant_slow_rows_of_the_derivative_from_the_geometry():
    vehicle = Vehicle(flight_path_angle=0.2, eps_F=0.1)
    x = np.array([0.1, -0.2, 0.7, 0.3, -0.4, 0.25])
    d_s = np.array([0.01, -0.02, 0.03])
    dx = plant_derivative(x, np.zeros(3), d_s, np.zeros(3), vehicle.constants())
    np.testing.assert_allclose(
        dx[0:3], _angle_rates(vehicle, x[0:3], x[3:6]) + d_s, rtol=1e-6, atol=1e-9
    )


def _euler_rigid_body(vehicle, omega, moment):
    """ω̇ = J⁻¹ (M - ω × J ω), M the rate-damping moments of ``docs/model.md`` plus ``moment``."""
    J = np.diag(vehicle.inertia)
    q_S, V, b, cbar = (
        vehicle.dynamic_pressure * vehicle.S,
        vehicle.airspeed,
        vehicle.b,
        vehicle.cbar,
    )
    p_hat, q_hat, r_hat = omega[0] * b / (2 * V), omega[1] * cbar / (2 * V), omega[2] * b / (2 * V)
    aero = np.array(
        [
            q_S * b * (vehicle.Clp * p_hat + vehicle.Clr * r_hat),
            q_S * cbar * vehicle.Cmq * q_hat,
            q_S * b * (vehicle.Cnp * p_hat + vehicle.Cnr * r_hat),
        ]
    )
    return np.linalg.solve(J, aero + moment - np.cross(omega, J @ omega))


# three different inertias, so that the gyroscopic term of every axis counts
ASYMMETRIC = dict(Ixx=6.0e5, Iyy=4.5e6, Izz=7.0e6)


@pytest.mark.parametrize("omega", [(0.3, -0.2, 0.5), (-1.0, 0.4, 0.1), (0.0, 0.0, 0.0)])
def test_plant_F_f_entry_by_entry_from_eulers_equations(omega):
    vehicle = Vehicle(**ASYMMETRIC)
    omega = np.array(omega)
    expected = _euler_rigid_body(vehicle, omega, np.zeros(3))
    F = fast_drift(omega, vehicle.constants())
    for i in range(3):
        assert F[i] == pytest.approx(expected[i], rel=1e-12, abs=1e-15), i


def test_plant_G_f_entry_by_entry_and_the_fast_rows_of_the_derivative():
    vehicle = Vehicle(**ASYMMETRIC)
    c = vehicle.constants()
    G = fast_gain(c)
    for i in range(3):
        for j in range(3):
            assert G[i, j] == (1.0 / vehicle.inertia[i] if i == j else 0.0), (i, j)
    x = np.array([0.1, -0.2, 0.7, 0.3, -0.4, 0.25])
    moments, d_f = np.array([1.0e6, -1.2e6, 4.0e5]), np.array([2.0e4, -1.0e4, 3.0e4])
    dx = plant_derivative(x, moments, np.zeros(3), d_f, c)
    np.testing.assert_allclose(
        dx[3:6], _euler_rigid_body(vehicle, x[3:6], moments + d_f), rtol=1e-12
    )


# ------------------------------------------------------------------ the kernels


def _sign(x):
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


def _paper_sign(x, phi):
    """sign(x), or the boundary layer sat(x/φ) of the kernels' docstring."""
    return _sign(x) if phi == 0 else max(-1.0, min(1.0, x / phi))


def _real_power(x, p, q):
    """x^(p/q) for odd p, q: the real root, sign(x) |x|^(p/q)."""
    return _sign(x) * abs(x) ** (p / q)


def test_kernel_odd_power_values_worked_by_hand():
    for x, p, q, expected in [
        (-27.0, 1, 3, -3.0),
        (32.0, 3, 5, 8.0),
        (-32.0, 3, 5, -8.0),
        (512.0, 5, 9, 32.0),
        (-512.0, 5, 9, -32.0),
        (0.0, 5, 9, 0.0),
        (-1.0, 7, 9, -1.0),
    ]:
        assert kernels.odd_power(x, p, q) == pytest.approx(expected, rel=1e-14), (x, p, q)


def test_kernel_switch_is_sign_or_its_boundary_layer():
    for x, phi, expected in [
        (-0.5, 0.0, -1.0),
        (0.0, 0.0, 0.0),
        (1e-300, 0.0, 1.0),
        (0.003, 0.01, 0.3),
        (-0.004, 0.01, -0.4),
        (0.02, 0.01, 1.0),
        (-5.0, 0.01, -1.0),
        (0.0, 0.01, 0.0),
    ]:
        assert kernels.switch(x, phi) == pytest.approx(expected, rel=1e-14), (x, phi)


def test_kernel_saturate_is_the_nonsymmetric_saturation_3_7():
    upper, lower = 1.4e6, -1.5e6
    for v, expected in [
        (2.0e6, 1.4e6),
        (1.45e6, 1.4e6),
        (1.4e6, 1.4e6),
        (3.0, 3.0),
        (-1.45e6, -1.45e6),
        (-1.5e6, -1.5e6),
        (-1.6e6, -1.5e6),
        (-9e9, -1.5e6),
    ]:
        assert kernels.saturate(v, upper, lower) == expected, v
    v = np.array([1.45e6, -1.45e6, -2.0e6])
    np.testing.assert_array_equal(
        kernels.saturate(v, np.array([1.4e6, 1.5e6, 1.0e6]), np.array([-1.5e6, -1.4e6, -1.2e6])),
        [1.4e6, -1.4e6, -1.2e6],
    )


# one set of observer numbers: σ, F, gains per channel, exponent p0/q0 = 5/9
SIGMA, FX = np.array([0.2, -0.05, 0.0, 3e-3]), np.array([1.5, -0.7, 0.4, -2.0])
K, LAM, TAU = (
    np.array([3.0, 4.0, 1.0, 2.5]),
    np.array([0.5, 0.25, 0.3, 0.6]),
    np.array([2.0, 1.0, 0.7, 1.3]),
)


def _paper_injection(i, sigma, F, phi):
    """-K σ - Λ sign(σ) - Γ σ^(p0/q0) - |F| sign(σ), channel i, of (10)-(11)."""
    s = _paper_sign(sigma, phi)
    return -K[i] * sigma - LAM[i] * s - TAU[i] * _real_power(sigma, 5, 9) - abs(F) * s


@pytest.mark.parametrize("phi", [0.0, 0.01])
def test_kernel_observer_9_to_11_channel_by_channel(phi):
    x, Gu = np.array([1.0, -2.0, 0.5, 0.1]), np.array([0.3, 0.9, -0.2, 0.05])
    z = x + SIGMA  # (9): σ = z - x
    for i in range(4):
        injection = kernels.observer_injection(z[i] - x[i], FX[i], K[i], LAM[i], TAU[i], 5, 9, phi)
        assert injection == pytest.approx(
            _paper_injection(i, SIGMA[i], FX[i], phi), rel=1e-14, abs=1e-15
        ), i
        z_dot = kernels.observer_state_derivative(injection, Gu[i])
        D_hat = kernels.observer_estimate(injection, FX[i])
        assert z_dot == pytest.approx(
            _paper_injection(i, SIGMA[i], FX[i], phi) + Gu[i], rel=1e-14, abs=1e-15
        ), i  # (10)
        assert D_hat == pytest.approx(
            _paper_injection(i, SIGMA[i], FX[i], phi) - FX[i], rel=1e-14, abs=1e-15
        ), i  # (11)


def test_kernel_observer_estimate_error_is_minus_sigma_dot_15():
    # ẋ = F + G u + D (6); ż of (10); (15): D - D̂ = -σ̇ with σ̇ = ż - ẋ, exact for any D
    G = np.array(
        [[1.0, 0.2, 0.0, 0.1], [0.0, 2.0, 0.3, 0.0], [0.5, 0.0, 1.0, 0.0], [0.0, 0.0, 0.4, 3.0]]
    )
    u, D = np.array([0.4, -0.1, 0.2, 0.3]), np.array([0.11, -0.37, 0.05, 0.9])
    x_dot = FX + G @ u + D
    Gu = G @ u
    for i in range(4):
        injection = kernels.observer_injection(SIGMA[i], FX[i], K[i], LAM[i], TAU[i], 5, 9, 0.0)
        sigma_dot = kernels.observer_state_derivative(injection, Gu[i]) - x_dot[i]
        D_hat = kernels.observer_estimate(injection, FX[i])
        assert D[i] - D_hat == pytest.approx(-sigma_dot, rel=1e-12, abs=1e-14), i


def test_kernel_auxiliary_system_16_with_the_row_norms_of_G():
    G = np.array([[3.0, 4.0, 0.0], [0.0, -2.0, 0.0], [1.0, 2.0, 2.0]])
    g = [5.0, 2.0, 3.0]  # ‖g_i‖ worked by hand
    np.testing.assert_allclose(kernels.row_norms(G), g, rtol=1e-15)
    xi, du = np.array([0.5, -0.1, 0.0]), np.array([-1.0, 2.0, 0.5])
    M, W, theta = np.array([2.0, 3.0, 1.0]), np.array([1.0, 0.5, 0.2]), np.array([0.7, 0.6, 0.9])
    G_du = G @ du
    for i in range(3):
        for phi in (0.0, 0.2):
            damping = kernels.auxiliary_damping(xi[i], g[i], M[i], W[i], theta[i], 5, 9, phi)
            expected = (
                M[i] * xi[i]
                + W[i] * _real_power(xi[i], 5, 9)
                + theta[i] * g[i] * _paper_sign(xi[i], phi)
            )
            assert damping == pytest.approx(expected, rel=1e-14, abs=1e-15), (i, phi)
            assert kernels.auxiliary_derivative(damping, G_du[i]) == pytest.approx(
                -expected + G_du[i], rel=1e-14, abs=1e-15
            ), (i, phi)  # (16)


def test_kernel_sliding_variable_19():
    for z, yd, xi in [(1.0, 0.5, 0.1), (2.0, 0.5, -0.1), (-0.3, 0.2, 0.4)]:
        assert kernels.sliding_variable(z, yd, xi) == pytest.approx(z - yd - xi, rel=1e-15)


# the law's numbers: F, ẏ_d, D̂, ξ, s, gains, p2/q2 = 7/9
LAW = dict(
    F=np.array([0.4, -1.2, 0.3]),
    dyd=np.array([0.05, -0.3, 0.1]),
    dhat=np.array([0.2, 0.1, -0.25]),
    xi=np.array([0.02, -0.01, 0.0]),
    s=np.array([0.3, -0.02, 0.0]),
    B=np.array([2.0, 3.0, 1.5]),
    L=np.array([0.5, 0.4, 0.8]),
    M=np.array([1.0, 2.0, 0.5]),
    W=np.array([0.3, 0.2, 0.1]),
    theta=np.array([0.7, 0.6, 0.9]),
)
G_LAW = np.array([[0.1, 2.0, 0.5], [-0.3, 1.0, 0.2], [1.5, 0.0, -0.7]])  # needs pivoting


def _paper_law_sum(g):
    """F - ẏ_d + D̂ + M ξ + W ξ^(p1/q1) + θ g sign(ξ) + B s + L s^(p2/q2) of (21)."""
    a = LAW
    return np.array(
        [
            a["F"][i]
            - a["dyd"][i]
            + a["dhat"][i]
            + a["M"][i] * a["xi"][i]
            + a["W"][i] * _real_power(a["xi"][i], 5, 9)
            + a["theta"][i] * g[i] * _sign(a["xi"][i])
            + a["B"][i] * a["s"][i]
            + a["L"][i] * _real_power(a["s"][i], 7, 9)
            for i in range(3)
        ]
    )


def _kernel_damping(g):
    a = LAW
    return np.array(
        [
            kernels.auxiliary_damping(
                a["xi"][i], g[i], a["M"][i], a["W"][i], a["theta"][i], 5, 9, 0.0
            )
            for i in range(3)
        ]
    )


def test_kernel_tsm_law_21_against_numpys_solve():
    a, g = LAW, np.linalg.norm(G_LAW, axis=1)
    damping = _kernel_damping(g)
    law_sum = np.array(
        [
            kernels.tsm_law_sum(
                a["F"][i],
                a["dyd"][i],
                a["dhat"][i],
                damping[i],
                a["s"][i],
                a["B"][i],
                a["L"][i],
                7,
                9,
            )
            for i in range(3)
        ]
    )
    np.testing.assert_allclose(law_sum, _paper_law_sum(g), rtol=1e-14)
    equivalent = np.array(
        [
            kernels.equivalent_law_sum(
                a["F"][i], a["dyd"][i], a["dhat"][i], damping[i], a["s"][i], a["B"][i]
            )
            for i in range(3)
        ]
    )
    np.testing.assert_allclose(
        equivalent + a["L"] * [_real_power(s, 7, 9) for s in a["s"]], _paper_law_sum(g), rtol=1e-14
    )
    v = kernels.tsm_control(G_LAW, law_sum)
    np.testing.assert_allclose(v, -np.linalg.solve(G_LAW, _paper_law_sum(g)), rtol=1e-13)


def test_kernel_tsm_law_gives_the_sliding_dynamics_23():
    # u = v, D̂ = D, σ̇ = 0, ξ = 0: ṡ = F + G v + D - ẏ_d = -B s - L s^(p2/q2) (23)
    a = {**LAW, "xi": np.zeros(3)}
    g = np.linalg.norm(G_LAW, axis=1)
    law_sum = np.array(
        [
            kernels.tsm_law_sum(
                a["F"][i], a["dyd"][i], a["dhat"][i], 0.0, a["s"][i], a["B"][i], a["L"][i], 7, 9
            )
            for i in range(3)
        ]
    )
    assert np.all(g > 0)
    s_dot = a["F"] + G_LAW @ kernels.tsm_control(G_LAW, law_sum) + a["dhat"] - a["dyd"]
    np.testing.assert_allclose(
        s_dot,
        [-a["B"][i] * a["s"][i] - a["L"][i] * _real_power(a["s"][i], 7, 9) for i in range(3)],
        rtol=1e-12,
        atol=1e-15,
    )


@pytest.mark.parametrize("phi", [0.0, 0.05])
def test_kernel_super_twisting_law_and_its_integral(phi):
    a, w = LAW, np.array([-0.4, 0.25, 0.1])
    k1, k2 = np.array([1.5, 0.7, 1.1]), np.array([1.1, 2.0, 0.4])
    damping = np.array([0.3, -0.2, 0.05])
    for i in range(3):
        expected = (
            a["F"][i]
            - a["dyd"][i]
            + a["dhat"][i]
            + damping[i]
            + a["B"][i] * a["s"][i]
            + k1[i] * abs(a["s"][i]) ** 0.5 * _paper_sign(a["s"][i], phi)
            - w[i]
        )
        assert kernels.super_twisting_law_sum(
            a["F"][i], a["dyd"][i], a["dhat"][i], damping[i], a["s"][i], w[i], a["B"][i], k1[i], phi
        ) == pytest.approx(expected, rel=1e-14), i
        assert kernels.super_twisting_integral_derivative(a["s"][i], k2[i], phi) == pytest.approx(
            -k2[i] * _paper_sign(a["s"][i], phi), rel=1e-15, abs=0.0
        ), i


def test_kernel_first_order_filter_and_plant_equations():
    assert kernels.first_order_filter_derivative(1.0, 0.2, 0.02) == pytest.approx(40.0)
    assert kernels.first_order_filter_derivative(-0.5, 0.5, 0.25) == pytest.approx(-4.0)
    assert kernels.affine_derivative(1.5, -0.25, 0.125) == 1.375  # (6)
    assert kernels.model_residual(1.375, 1.5, -0.25) == 0.125  # D = ẋ - F - Gu


def test_kernel_sinusoids_and_their_rates():
    offset = np.array([1.0, -2.0])
    A = np.array([[2.0, -10.0], [0.0, 3.0]])
    w, phase = np.array([[0.5, 0.2], [9.0, 1.5]]), np.array([[0.0, np.pi / 2], [1.0, 0.3]])
    for t in (0.0, 0.7, 12.3):
        value = [
            offset[i] + sum(A[i, j] * np.sin(w[i, j] * t + phase[i, j]) for j in range(2))
            for i in range(2)
        ]
        rate = [
            sum(A[i, j] * w[i, j] * np.cos(w[i, j] * t + phase[i, j]) for j in range(2))
            for i in range(2)
        ]
        np.testing.assert_allclose(
            kernels.sinusoid_value(t, offset, A, w, phase), value, rtol=1e-14
        )
        np.testing.assert_allclose(
            kernels.sinusoid_rate(t, offset, A, w, phase), rate, rtol=1e-13, atol=1e-14
        )
    # the paper's α command 2 sin 0.5t - 10 cos 0.2t (deg) at t = π: 2 - 10 cos(0.2π)
    alpha_d = kernels.sinusoid_value(
        np.pi,
        np.zeros(1),
        np.array([[2.0, -10.0]]),
        np.array([[0.5, 0.2]]),
        np.array([[0.0, np.pi / 2]]),
    )
    assert alpha_d[0] == pytest.approx(2.0 - 10.0 * np.cos(0.2 * np.pi), rel=1e-14)


def test_kernel_matvec_row_norms_and_linear_solve_against_numpy():
    rng = np.random.default_rng(7)
    for n in (1, 3, 6):
        A = rng.normal(size=(n, n))
        A[0, 0] = 1e-12 if n > 1 else A[0, 0]  # a pivot must be exchanged
        b = rng.normal(size=n)
        np.testing.assert_allclose(kernels.matvec(A, b), A @ b, rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(kernels.row_norms(A), np.linalg.norm(A, axis=1), rtol=1e-14)
        x = kernels.linear_solve(A, b)
        np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(A @ x, b, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(
            kernels.tsm_control(A, b), -np.linalg.solve(A, b), rtol=1e-9, atol=1e-12
        )


# ------------------------------------------------------------------ the closed loop


def test_closed_loop_applies_the_nonsymmetric_saturation_of_v_M():
    """In the §5 cascade, the moments flown are M_c = sat(v_M) of (7), +1.4e6 / -1.5e6 N·m,
    at every grid point (v_M: the law's command, recorded)."""
    from nsvctl.engine.signals import signals
    from nsvctl.studies.scenario import Scenario
    from nsvctl.studies.study import simulate_cascade

    response = simulate_cascade(Scenario(T=1.5))
    M = signals(response, "l_ctrl", "m_ctrl", "n_ctrl")
    v = signals(response, "v_M[0]", "v_M[1]", "v_M[2]")
    assert np.any(v > 1.4e6) and np.any(v < -1.5e6)  # both limits are reached
    assert np.any((v > 1.4e6) & (v < 1.5e6)) or np.any(v < -1.5e6)
    np.testing.assert_array_equal(M, np.where(v > 1.4e6, 1.4e6, np.where(v < -1.5e6, -1.5e6, v)))


# ------------------------------------------------------------------ the metrics

DT, T_SKIP = 0.125, 5.0  # binary fractions: t >= t_skip is exact
TIME = np.arange(81) * DT  # 0 .. 10 s
LATE = TIME >= T_SKIP  # 41 points
LIMITS = SaturationLimits(1.4e6, -1.5e6)


def _known_signals():
    """Signals whose metrics are known; before t_skip the errors are large."""
    n, late, k = TIME.size, LATE, np.arange(TIME.size)
    s = {}
    c_alpha, c_beta, slope_mu = 0.01, 0.02, 0.003
    s["alpha_d"], s["beta_d"], s["mu_d"] = np.sin(TIME), np.full(n, 0.03), np.cos(TIME)
    s["alpha"] = s["alpha_d"] + np.where(late, c_alpha * (-1.0) ** k, 100.0)
    s["beta"] = s["beta_d"] + np.where(late, -c_beta, -50.0)
    s["mu"] = s["mu_d"] + np.where(late, slope_mu * (TIME - T_SKIP), 80.0)
    # l: jumps before t_skip (peaks +1.2e6, -0.9e6), a ramp of 1e4 N·m/s from the step
    # that ends at t_skip; m constant; n a ramp of -2e3 N·m/s throughout
    s["l_ctrl"] = np.where(k >= 39, 1e4 * TIME, np.where(k % 2 == 0, 1.2e6, -0.9e6))
    s["m_ctrl"] = np.full(n, 2.0e5)
    s["n_ctrl"] = -2e3 * TIME
    # v_M[0]: 3 points above +1.4e6 (under a symmetric 1.5e6), 2 at -1.45e6 (inside the
    # nonsymmetric limits, outside a symmetric 1.4e6), 4 below -1.5e6
    v0 = np.zeros(n)
    v0[[3, 50, 70]], v0[[10, 60]], v0[[20, 21, 55, 80]] = 1.45e6, -1.45e6, -1.6e6
    s["v_M[0]"], s["v_M[1]"], s["v_M[2]"] = v0, np.full(n, 1.0e5), np.full(n, -1.0e5)
    # observers: D after t_skip 0.5 + 0.05 (t - 5), peak 0.75 at t = 10 (D = 100 before);
    # D - D̂ alternates ±e_i after t_skip (50 before)
    for i, name in enumerate(OBSERVER_SIGNALS[:6]):
        e = 1e-3 * (i + 1)
        D = np.where(late, 0.5 + 0.05 * (TIME - T_SKIP), 100.0)
        s[name] = D
        s[OBSERVER_SIGNALS[6 + i]] = D - np.where(late, e * (-1.0) ** k, 50.0)
    return s


def _response(sig):
    names = TRACKING_SIGNALS + OBSERVER_SIGNALS
    return control.TimeResponseData(
        TIME, np.array([sig[n] for n in names]), output_labels=list(names), issiso=False
    )


def test_metric_tracking_errors_over_t_skip_only():
    m = response_metrics(_response(_known_signals()), LIMITS, t_skip=T_SKIP)
    assert m["alpha_rms_deg"] == pytest.approx(np.degrees(0.01), rel=1e-12)
    assert m["alpha_max_deg"] == pytest.approx(np.degrees(0.01), rel=1e-12)
    assert m["beta_rms_deg"] == pytest.approx(np.degrees(0.02), rel=1e-12)
    assert m["beta_max_deg"] == pytest.approx(np.degrees(0.02), rel=1e-12)
    # μ error 0.003 (t - 5) on t - 5 = 0.125 j, j = 0..40: mean j² = 40·81/6 = 540
    assert m["mu_rms_deg"] == pytest.approx(np.degrees(0.003 * 0.125 * np.sqrt(540.0)), rel=1e-12)
    assert m["mu_max_deg"] == pytest.approx(np.degrees(0.003 * 5.0), rel=1e-12)
    assert m["finite"] is True


def test_metric_moments_peaks_saturation_effort_and_chatter():
    sig = _known_signals()
    m = response_metrics(_response(sig), LIMITS, t_skip=T_SKIP)
    assert m["l_ctrl_peak_pos_Nm"] == 1.2e6 and m["l_ctrl_peak_neg_Nm"] == -0.9e6
    assert m["n_ctrl_peak_pos_Nm"] == 0.0 and m["n_ctrl_peak_neg_Nm"] == -2e4
    assert m["l_ctrl_sat_fraction"] == pytest.approx(7 / 81, rel=1e-15)
    assert m["m_ctrl_sat_fraction"] == 0.0 and m["n_ctrl_sat_fraction"] == 0.0
    assert m["m_ctrl_rms_Nm"] == pytest.approx(2.0e5, rel=1e-14)  # whole run
    # n = -2e3 t over 0..10 s: mean t² = 0.125² · (80·81·161/6)/81
    assert m["n_ctrl_rms_Nm"] == pytest.approx(2e3 * 0.125 * np.sqrt(80 * 161 / 6), rel=1e-12)
    assert m["l_ctrl_chatter_Nmps"] == pytest.approx(1e4, rel=1e-9)  # steps ending late
    assert m["m_ctrl_chatter_Nmps"] == 0.0
    assert m["n_ctrl_chatter_Nmps"] == pytest.approx(2e3, rel=1e-9)


def test_metric_observer_errors_over_t_skip_only():
    m = response_metrics(_response(_known_signals()), LIMITS, t_skip=T_SKIP)
    for i, name in enumerate(OBSERVER_SIGNALS[:6]):
        e = 1e-3 * (i + 1)
        assert m[f"{name}_rms_err"] == pytest.approx(e, rel=1e-12), name
        assert m[f"{name}_rel_err"] == pytest.approx(e / 0.75, rel=1e-12), name


def test_metric_a_non_finite_signal_marks_the_run():
    sig = _known_signals()
    sig["beta"] = sig["beta"].copy()
    sig["beta"][60] = np.nan
    m = response_metrics(_response(sig), LIMITS, t_skip=T_SKIP)
    assert m["finite"] is False and np.isnan(m["alpha_rms_deg"])


def _surface_response():
    """Surface positions and rates whose metrics are known (rad, rad/s): the elevons at
    ±0.1 / -0.2 rad, three points at a 20° limit, two rates at the 572.96 °/s limit and
    large rates (under the limit) before t_skip."""
    from nsvctl.vehicles.winged_cone import SURFACE_NAMES, SURFACE_RATE_NAMES

    n, k = TIME.size, np.arange(TIME.size)
    limit, rate_limit = np.radians(20.0), np.radians(572.96)
    pos = np.zeros((3, n))
    pos[0], pos[1] = 0.1, -0.2
    pos[1, [5, 60]], pos[2, 70] = -limit, limit
    rates = np.where(LATE, 0.0, 9.0) * np.ones((3, n))
    rates[1] = np.where(LATE, 0.5 * (-1.0) ** k, 9.0)
    rates[2] = np.where(LATE, 0.2 * (-1.0) ** k, -9.0)
    rates[0, [2, 3]] = rate_limit
    response = control.TimeResponseData(
        TIME,
        np.vstack([pos, rates]),
        output_labels=list(SURFACE_NAMES + SURFACE_RATE_NAMES),
        issiso=False,
    )
    return response, pos


def test_metric_surface_usage_on_known_positions_and_rates():
    from nsvctl.studies.metrics import surface_metrics
    from nsvctl.vehicles.winged_cone import SurfaceActuators

    response, pos = _surface_response()
    m = surface_metrics(response, SurfaceActuators(), t_skip=T_SKIP)
    assert m["surface_max_deg"] == pytest.approx(20.0, rel=1e-14)
    n = TIME.size
    mean_square = (n * 0.1**2 + (n - 2) * 0.2**2 + 3 * np.radians(20.0) ** 2) / (3 * n)
    assert m["surface_rms_deg"] == pytest.approx(np.degrees(np.sqrt(mean_square)), rel=1e-12)
    assert m["position_limit_fraction"] == pytest.approx(3 / n, rel=1e-15)
    assert m["rate_limit_fraction"] == pytest.approx(2 / n, rel=1e-15)
    assert m["surface_rate_rms_degps"] == pytest.approx(
        np.degrees(np.sqrt((0.5**2 + 0.2**2) / 3)), rel=1e-12
    )  # over t >= t_skip


def test_metric_envelope_fraction_counts_the_points_outside_the_fits():
    from nsvctl.studies.metrics import envelope_fraction

    n = TIME.size
    alpha, mach = np.full(n, np.radians(5.0)), np.full(n, 8.0)
    alpha[[1, 2]], alpha[3] = np.radians(-1.0), np.radians(13.0)
    mach[4], mach[1] = 3.5, 30.0  # point 1 outside twice
    alpha[6], mach[7], mach[8] = 0.0, 24.0, 4.0  # on the bounds: inside
    response = control.TimeResponseData(
        TIME, np.vstack([alpha, mach]), output_labels=["alpha", "mach"], issiso=False
    )
    assert envelope_fraction(response) == pytest.approx(4 / n, rel=1e-15)


# ------------------------------------------------------------------ the exponent rule


def test_exponent_rule_accepts_odd_p_below_q_only():
    assert check_odd_exponent("X", 5, 9) == (5, 9)
    assert check_odd_exponent("X", 1, 3) == (1, 3)
    for p, q, rule in [
        (9, 9, "p < q"),
        (7, 7, "p < q"),
        (1, 1, "p < q"),
        (9, 5, "p < q"),
        (4, 9, "odd"),
        (5, 8, "odd"),
        (0, 9, ">= 1"),
        (-1, 9, ">= 1"),
    ]:
        with pytest.raises(InvalidValue, match=rule):
            check_odd_exponent("X", p, q)


@pytest.mark.parametrize("gains", [ObserverGains, AuxiliaryGains, LawGains])
def test_exponent_rule_in_every_gain_with_an_exponent(gains):
    with pytest.raises(InvalidValue, match=rf"{gains.__name__}\.p=7: must satisfy p < q"):
        gains(p=7, q=7)
    assert (gains(p=3, q=7).p, gains(p=3, q=7).q) == (3, 7)


# ------------------------------------------------------------------ the Parquet checksum


def _rewrite_field_metadata(path, name, **changes):
    """Rewrite a Parquet file with the field metadata of column ``name`` changed, every
    value and the schema metadata (its integrity record included) kept."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    fields = []
    for f in table.schema:
        meta = dict(f.metadata or {})
        if f.name == name:
            meta.update({k.encode(): v.encode() for k, v in changes.items()})
        fields.append(f.with_metadata(meta))
    table = pa.Table.from_arrays(
        table.columns, schema=pa.schema(fields, metadata=table.schema.metadata)
    )
    pq.write_table(table, path, write_page_checksum=True)


def _stored(tmp_path):
    from nsvctl.files.columnar import write_response

    t = np.linspace(0.0, 1.0, 11)
    resp = control.TimeResponseData(
        t, np.vstack([np.sin(t), np.cos(t)]), output_labels=["alpha", "l_ctrl"], issiso=False
    )
    path = str(tmp_path / "run.parquet")
    write_response(path, resp, units={"alpha": "rad", "l_ctrl": "N·m"}, metadata={"a": 1})
    return path


def test_parquet_a_file_rewritten_unchanged_reads_back(tmp_path):
    from nsvctl.files.columnar import read_response

    path = _stored(tmp_path)
    _rewrite_field_metadata(path, "alpha")
    stored = read_response(path)
    assert stored.units == {"alpha": "rad", "l_ctrl": "N·m"}


@pytest.mark.parametrize("changes", [{"unit": "deg"}, {"unit": ""}, {"group": "extra"}])
def test_parquet_a_changed_unit_or_group_is_refused_on_load(tmp_path, changes):
    from nsvctl.files.columnar import read_response
    from nsvctl.files.integrity import DamagedFile

    path = _stored(tmp_path)
    _rewrite_field_metadata(path, "alpha", **changes)
    with pytest.raises(DamagedFile, match="differs from the SHA-256"):
        read_response(path)


def test_parquet_a_changed_schema_metadata_is_refused_on_load(tmp_path):
    import pyarrow.parquet as pq
    from nsvctl.files.columnar import read_response
    from nsvctl.files.integrity import DamagedFile

    path = _stored(tmp_path)
    table = pq.read_table(path)
    meta = dict(table.schema.metadata)
    meta[b"metadata"] = json.dumps({"a": 2}).encode()
    pq.write_table(table.replace_schema_metadata(meta), path, write_page_checksum=True)
    with pytest.raises(DamagedFile):
        read_response(path)


# ------------------------------------------------------------------ the integrators


@numba.njit
def _quartic(t, x, u, p, dx):
    dx[0] = 4.0 * t**3  # x = t⁴


@numba.njit
def _ramp(t, x, u, p, dx):
    dx[0] = 2.0 * t  # x = t²


@numba.njit
def _exp_sin(t, x, u, p, dx):
    dx[0] = x[0] * np.cos(t)  # x = exp(sin t)


def _system(update, name):
    return nsvctl.compiled_system(
        update, None, inputs=[], outputs=["x"], states=["x"], name=name, feedthrough=False
    )


ENGINES = ["fused", "linked", "blocks"]


@pytest.mark.parametrize("engine", ENGINES)
def test_integrator_rk4_is_simpsons_rule_on_a_time_dependent_ode(engine):
    # ẋ = 4t³: an RK4 step is Simpson's rule, exact for a cubic, if its stages sit at
    # t, t + dt/2, t + dt/2, t + dt
    for n in (7, 40):
        t = np.linspace(0.0, 2.0, n + 1)
        x = nsvctl.simulate(
            _system(_quartic, "quartic"), t, 0.0, 0.0, method="rk4", engine=engine
        ).states[0]
        np.testing.assert_allclose(x, t**4, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("engine", ENGINES)
def test_integrator_euler_on_a_ramp_is_the_left_riemann_sum(engine):
    # ẋ = 2t: x_N = Σ 2 t_k dt = T² - T dt exactly
    n, T = 16, 2.0
    t = np.linspace(0.0, T, n + 1)
    x = nsvctl.simulate(_system(_ramp, "ramp"), t, 0.0, 0.0, method="euler", engine=engine).states[
        0
    ]
    np.testing.assert_allclose(x, t**2 - t * (T / n), rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("method, order", [("rk4", 4), ("euler", 1)])
def test_integrator_order_of_convergence_on_a_time_dependent_ode(engine, method, order):
    T = 3.0
    errors = []
    for n in (40, 80, 160):
        x = nsvctl.simulate(
            _system(_exp_sin, "exp_sin"),
            np.linspace(0.0, T, n + 1),
            0.0,
            1.0,
            method=method,
            engine=engine,
        ).states[0, -1]
        errors.append(abs(x - np.exp(np.sin(T))))
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    np.testing.assert_allclose(rates, order, atol=0.1 * order)


@pytest.mark.parametrize("solver, order", [(nsvctl.FixedStepRK4, 4), (nsvctl.FixedStepEuler, 1)])
def test_integrator_ode_solver_classes_order_and_stage_times(solver, order):
    sys = control.nlsys(lambda t, x, u, p: [x[0] * np.cos(t)], None, inputs=0, states=1, outputs=1)
    T, errors = 3.0, []
    for n in (40, 80, 160):
        resp = control.input_output_response(
            sys,
            [0.0, T],
            0.0,
            [1.0],
            solve_ivp_method=solver,
            solve_ivp_kwargs={"first_step": T / n},
        )
        errors.append(abs(resp.states[0, -1] - np.exp(np.sin(T))))
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    np.testing.assert_allclose(rates, order, atol=0.1 * order)
    if solver is nsvctl.FixedStepRK4:
        quartic = control.nlsys(
            lambda t, x, u, p: [4.0 * t**3], None, inputs=0, states=1, outputs=1
        )
        resp = control.input_output_response(
            quartic,
            [0.0, 2.0],
            0.0,
            [0.0],
            solve_ivp_method=solver,
            solve_ivp_kwargs={"first_step": 0.25},
        )
        assert resp.states[0, -1] == pytest.approx(16.0, rel=1e-13)
