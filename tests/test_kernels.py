"""Kernels against hand-computed values of the paper's equations."""

import numpy as np
import pytest

from nsvctl import kernels


def test_odd_power_is_the_real_odd_root():
    x = np.array([-8.0, -1.0, 0.0, 1.0, 8.0])
    np.testing.assert_allclose(kernels.odd_power(x, 1, 3), [-2.0, -1.0, 0.0, 1.0, 2.0])
    # 5/9 power keeps the sign: (-2)^(5/9) = -(2^(5/9))
    np.testing.assert_allclose(kernels.odd_power(np.array([-2.0]), 5, 9), [-(2.0 ** (5 / 9))])


def test_switch_sign_and_boundary_layer():
    x = np.array([-0.5, -0.001, 0.0, 0.002, 3.0])
    np.testing.assert_array_equal(kernels.switch(x, 0.0), [-1, -1, 0, 1, 1])
    np.testing.assert_allclose(kernels.switch(x, 0.01), [-1.0, -0.1, 0.0, 0.2, 1.0])


def test_saturate_nonsymmetric():
    v = np.array([2.0e6, -2.0e6, 3.0])
    up, lo = np.array([1.4e6, 1.4e6, 1.4e6]), np.array([-1.5e6, -1.5e6, -1.5e6])
    np.testing.assert_array_equal(kernels.saturate(v, up, lo), [1.4e6, -1.5e6, 3.0])


# one channel set of values, used by the observer tests
SIGMA = np.array([0.2, -0.05])
F = np.array([1.5, -0.7])
K, LAM, TAU = np.array([3.0, 4.0]), np.array([0.5, 0.25]), np.array([2.0, 1.0])


def _hand_injection(sigma, F, phi):
    sw = np.sign(sigma) if phi == 0 else np.clip(sigma / phi, -1, 1)
    return np.array([-K[i] * sigma[i] - LAM[i] * sw[i]
                     - TAU[i] * np.sign(sigma[i]) * abs(sigma[i]) ** (5 / 9)
                     - abs(F[i]) * sw[i] for i in range(2)])


@pytest.mark.parametrize("phi", [0.0, 0.1])
def test_observer_state_and_estimate_eqs_10_11(phi):
    Gu = np.array([0.3, 0.9])
    inj = _hand_injection(SIGMA, F, phi)
    zdot = kernels.observer_state_derivative(SIGMA, F, Gu, K, LAM, TAU, 5, 9, phi)
    dhat = kernels.observer_estimate(SIGMA, F, K, LAM, TAU, 5, 9, phi)
    np.testing.assert_allclose(zdot, inj + Gu, rtol=1e-14)
    np.testing.assert_allclose(dhat, inj - F, rtol=1e-14)


def test_sigma_dot_eq_12_and_estimate_identity_eq_15():
    # plant ẋ = F + G u + D, observer ż from (10): σ̇ = ż - ẋ must be (12), and D - D̂ = -σ̇ (15)
    D = np.array([0.11, -0.37])
    G = np.array([[1.0, 0.2], [0.0, 2.0]])
    u = np.array([0.4, -0.1])
    xdot = F + G @ u + D
    zdot = kernels.observer_state_derivative(SIGMA, F, G @ u, K, LAM, TAU, 5, 9, 0.0)
    sigma_dot = zdot - xdot
    np.testing.assert_allclose(sigma_dot, _hand_injection(SIGMA, F, 0.0) - F - D, rtol=1e-14)
    dhat = kernels.observer_estimate(SIGMA, F, K, LAM, TAU, 5, 9, 0.0)
    np.testing.assert_allclose(D - dhat, -sigma_dot, rtol=1e-13, atol=1e-15)


def test_observer_lyapunov_decreases_when_lambda_exceeds_disturbance():
    # V_o = σᵀσ/2 must decrease along (12) whenever λ_i > |D_i| (Theorem 1)
    rng = np.random.default_rng(1)
    for _ in range(200):
        sigma = rng.normal(size=2)
        Fx = rng.normal(size=2) * 3
        D = rng.uniform(-1, 1, size=2) * LAM * 0.99
        sigma_dot = kernels.observer_estimate(sigma, Fx, K, LAM, TAU, 5, 9, 0.0) - D
        assert sigma @ sigma_dot < 0


def test_row_norms_and_auxiliary_eq_16():
    G = np.array([[3.0, 4.0], [0.0, -2.0]])
    np.testing.assert_allclose(kernels.row_norms(G), [5.0, 2.0])
    xi = np.array([0.5, -0.1])
    du = np.array([-1.0, 2.0])
    m, w, theta = np.array([2.0, 3.0]), np.array([1.0, 0.5]), np.array([0.7, 0.7])
    hand = (-m * xi - w * np.sign(xi) * np.abs(xi) ** (5 / 9)
            - theta * np.array([5.0, 2.0]) * np.sign(xi) + G @ du)
    np.testing.assert_allclose(kernels.auxiliary_derivative(xi, G, du, m, w, theta, 5, 9, 0.0),
                               hand, rtol=1e-14)
    # nothing saturates and ξ = 0: the auxiliary state stays at rest
    np.testing.assert_array_equal(
        kernels.auxiliary_derivative(np.zeros(2), G, np.zeros(2), m, w, theta, 5, 9, 0.0), 0.0)


def test_tsm_law_eq_21_gives_the_closed_sliding_dynamics_eq_23():
    # With u = v (no saturation, ξ = 0) and D̂ = D, ṡ = ẋ + σ̇ - ẏ_d = -B s - L s^(p2/q2) (23).
    G = np.array([[2.0, 0.5], [-0.3, 1.0]])
    Fx, D, dyd = np.array([0.4, -1.2]), np.array([0.2, 0.1]), np.array([0.05, -0.3])
    s = np.array([0.3, -0.02])
    xi = np.zeros(2)
    m = w = theta = np.ones(2)
    b, l = np.array([2.0, 3.0]), np.array([0.5, 0.4])
    v = kernels.tsm_control(Fx, G, dyd, D, xi, s, m, w, theta, 5, 9, b, l, 7, 9, 0.0)
    s_dot = Fx + G @ v + D - dyd  # σ̇ = 0 once the estimate is exact (15)
    np.testing.assert_allclose(s_dot, -b * s - l * np.sign(s) * np.abs(s) ** (7 / 9), rtol=1e-12)
    np.testing.assert_allclose(kernels.sliding_variable(np.array([1.0, 2.0]), np.array([0.5, 0.5]),
                                                        np.array([0.1, -0.1])), [0.4, 1.6])


def test_first_order_filter_and_sinusoids():
    np.testing.assert_allclose(kernels.first_order_filter_derivative(
        np.array([1.0]), np.array([0.2]), 0.02), [40.0])
    off = np.array([0.5, 0.0])
    amp = np.array([[2.0, -10.0], [1.0, 0.0]])
    freq = np.array([[0.5, 0.2], [3.0, 0.0]])
    ph = np.array([[0.0, np.pi / 2], [0.1, 0.0]])
    t = 1.7
    value, rate = kernels.sinusoid_sum(t, off, amp, freq, ph)
    np.testing.assert_allclose(value, [0.5 + 2 * np.sin(0.85) - 10 * np.cos(0.34),
                                       np.sin(5.1 + 0.1)], rtol=1e-14)
    h = 1e-6
    fd = (kernels.sinusoid_sum(t + h, off, amp, freq, ph)[0]
          - kernels.sinusoid_sum(t - h, off, amp, freq, ph)[0]) / (2 * h)
    np.testing.assert_allclose(rate, fd, rtol=1e-8)
