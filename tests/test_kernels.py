"""Kernels against hand-computed values of the paper's equations."""

import numpy as np
import pytest

from nsvctl.blocks import kernels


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
    return np.array(
        [
            -K[i] * sigma[i]
            - LAM[i] * sw[i]
            - TAU[i] * np.sign(sigma[i]) * abs(sigma[i]) ** (5 / 9)
            - abs(F[i]) * sw[i]
            for i in range(2)
        ]
    )


@pytest.mark.parametrize("phi", [0.0, 0.1])
def test_observer_state_and_estimate_eqs_10_11(phi):
    Gu = np.array([0.3, 0.9])
    inj = _hand_injection(SIGMA, F, phi)
    injection = kernels.observer_injection(SIGMA, F, K, LAM, TAU, 5, 9, phi)
    np.testing.assert_allclose(injection, inj, rtol=1e-14)
    zdot = kernels.observer_state_derivative(injection, Gu)
    dhat = kernels.observer_estimate(injection, F)
    np.testing.assert_allclose(zdot, inj + Gu, rtol=1e-14)
    np.testing.assert_allclose(dhat, inj - F, rtol=1e-14)


def test_sigma_dot_eq_12_and_estimate_identity_eq_15():
    # plant ẋ = F + G u + D, observer ż from (10): σ̇ = ż - ẋ must be (12), and D - D̂ = -σ̇ (15)
    D = np.array([0.11, -0.37])
    G = np.array([[1.0, 0.2], [0.0, 2.0]])
    u = np.array([0.4, -0.1])
    xdot = F + G @ u + D
    injection = kernels.observer_injection(SIGMA, F, K, LAM, TAU, 5, 9, 0.0)
    zdot = kernels.observer_state_derivative(injection, kernels.matvec(G, u))
    sigma_dot = zdot - xdot
    np.testing.assert_allclose(sigma_dot, _hand_injection(SIGMA, F, 0.0) - F - D, rtol=1e-14)
    dhat = kernels.observer_estimate(injection, F)
    np.testing.assert_allclose(D - dhat, -sigma_dot, rtol=1e-13, atol=1e-15)


def test_observer_lyapunov_decreases_when_lambda_exceeds_disturbance():
    # V_o = σᵀσ/2 must decrease along (12) whenever λ_i > |D_i| (Theorem 1)
    rng = np.random.default_rng(1)
    for _ in range(200):
        sigma = rng.normal(size=2)
        Fx = rng.normal(size=2) * 3
        D = rng.uniform(-1, 1, size=2) * LAM * 0.99
        injection = kernels.observer_injection(sigma, Fx, K, LAM, TAU, 5, 9, 0.0)
        sigma_dot = kernels.observer_estimate(injection, Fx) - D
        assert sigma @ sigma_dot < 0


def test_row_norms_and_auxiliary_eq_16():
    G = np.array([[3.0, 4.0], [0.0, -2.0]])
    np.testing.assert_allclose(kernels.row_norms(G), [5.0, 2.0])
    xi = np.array([0.5, -0.1])
    du = np.array([-1.0, 2.0])
    m, w, theta = np.array([2.0, 3.0]), np.array([1.0, 0.5]), np.array([0.7, 0.7])
    hand = (
        -m * xi
        - w * np.sign(xi) * np.abs(xi) ** (5 / 9)
        - theta * np.array([5.0, 2.0]) * np.sign(xi)
        + G @ du
    )
    damping = kernels.auxiliary_damping(xi, kernels.row_norms(G), m, w, theta, 5, 9, 0.0)
    np.testing.assert_allclose(
        kernels.auxiliary_derivative(damping, kernels.matvec(G, du)), hand, rtol=1e-14
    )
    # nothing saturates and ξ = 0: the auxiliary state stays at rest
    rest = kernels.auxiliary_damping(np.zeros(2), kernels.row_norms(G), m, w, theta, 5, 9, 0.0)
    np.testing.assert_array_equal(kernels.auxiliary_derivative(rest, np.zeros(2)), 0.0)


def test_tsm_law_eq_21_gives_the_closed_sliding_dynamics_eq_23():
    # With u = v (no saturation, ξ = 0) and D̂ = D, ṡ = ẋ + σ̇ - ẏ_d = -B s - L s^(p2/q2) (23).
    G = np.array([[2.0, 0.5], [-0.3, 1.0]])
    Fx, D, dyd = np.array([0.4, -1.2]), np.array([0.2, 0.1]), np.array([0.05, -0.3])
    s = np.array([0.3, -0.02])
    xi = np.zeros(2)
    m = w = theta = np.ones(2)
    b, l = np.array([2.0, 3.0]), np.array([0.5, 0.4])
    damping = kernels.auxiliary_damping(xi, kernels.row_norms(G), m, w, theta, 5, 9, 0.0)
    v = kernels.tsm_control(G, kernels.tsm_law_sum(Fx, dyd, D, damping, s, b, l, 7, 9))
    s_dot = Fx + G @ v + D - dyd  # σ̇ = 0 once the estimate is exact (15)
    np.testing.assert_allclose(s_dot, -b * s - l * np.sign(s) * np.abs(s) ** (7 / 9), rtol=1e-12)
    np.testing.assert_allclose(
        kernels.sliding_variable(np.array([1.0, 2.0]), np.array([0.5, 0.5]), np.array([0.1, -0.1])),
        [0.4, 1.6],
    )


@pytest.mark.parametrize("phi", [0.0, 0.05])
def test_super_twisting_law_gives_the_super_twisting_sliding_dynamics(phi):
    # With u = v (no saturation, ξ = 0) and D̂ = D: ṡ = -B s - k₁ |s|^(1/2) sign(s) + w, and
    # ẇ = -k₂ sign(s) (Levant's algorithm with the linear term of (21)); sign() is sat(s/φ).
    G = np.array([[2.0, 0.5], [-0.3, 1.0]])
    Fx, D, dyd = np.array([0.4, -1.2]), np.array([0.2, 0.1]), np.array([0.05, -0.3])
    s, w = np.array([0.3, -0.02]), np.array([-0.4, 0.25])
    b, k1, k2 = np.array([2.0, 3.0]), np.array([1.5, 0.7]), np.array([1.1, 2.0])
    sign = np.sign(s) if phi == 0 else np.clip(s / phi, -1, 1)
    v = kernels.tsm_control(
        G, kernels.super_twisting_law_sum(Fx, dyd, D, np.zeros(2), s, w, b, k1, phi)
    )
    s_dot = Fx + G @ v + D - dyd
    np.testing.assert_allclose(s_dot, -b * s - k1 * np.sqrt(np.abs(s)) * sign + w, rtol=1e-12)
    np.testing.assert_allclose(
        kernels.super_twisting_integral_derivative(s, k2, phi), -k2 * sign, rtol=1e-15
    )


def test_first_order_filter_and_sinusoids():
    np.testing.assert_allclose(
        kernels.first_order_filter_derivative(np.array([1.0]), np.array([0.2]), 0.02), [40.0]
    )
    off = np.array([0.5, 0.0])
    amp = np.array([[2.0, -10.0], [1.0, 0.0]])
    freq = np.array([[0.5, 0.2], [3.0, 0.0]])
    ph = np.array([[0.0, np.pi / 2], [0.1, 0.0]])
    t = 1.7
    value = kernels.sinusoid_value(t, off, amp, freq, ph)
    rate = kernels.sinusoid_rate(t, off, amp, freq, ph)
    np.testing.assert_allclose(
        value, [0.5 + 2 * np.sin(0.85) - 10 * np.cos(0.34), np.sin(5.1 + 0.1)], rtol=1e-14
    )
    h = 1e-6
    fd = (
        kernels.sinusoid_value(t + h, off, amp, freq, ph)
        - kernels.sinusoid_value(t - h, off, amp, freq, ph)
    ) / (2 * h)
    np.testing.assert_allclose(rate, fd, rtol=1e-8)
    out = np.full(2, np.nan)
    assert kernels.sinusoid_value(t, off, amp, freq, ph, out) is out
    np.testing.assert_array_equal(out, value)
    # a term of amplitude 0 adds nothing, whatever its frequency
    np.testing.assert_array_equal(
        kernels.sinusoid_value(t, off, amp * [[1, 0], [1, 1]], freq + [[0, 7], [0, 0]], ph),
        kernels.sinusoid_value(t, off, amp * [[1, 0], [1, 1]], freq, ph),
    )


def test_channelwise_kernels_give_the_same_bits_on_floats_and_arrays():
    # the engine calls them channel by channel on floats, the blocks on arrays
    rng = np.random.default_rng(3)
    a, b, c, d, e = rng.normal(size=(5, 4))
    k, lam, tau = rng.uniform(0.1, 3, size=(3, 4))
    calls = {
        "odd_power": (kernels.odd_power, lambda i: (a[i], 5, 9), (a, 5, 9)),
        "switch": (kernels.switch, lambda i: (a[i], 0.3), (a, 0.3)),
        "observer_injection": (
            kernels.observer_injection,
            lambda i: (a[i], b[i], k[i], lam[i], tau[i], 5, 9, 0.01),
            (a, b, k, lam, tau, 5, 9, 0.01),
        ),
        "auxiliary_damping": (
            kernels.auxiliary_damping,
            lambda i: (a[i], abs(b[i]), k[i], lam[i], tau[i], 5, 9, 0.0),
            (a, np.abs(b), k, lam, tau, 5, 9, 0.0),
        ),
        "tsm_law_sum": (
            kernels.tsm_law_sum,
            lambda i: (a[i], b[i], c[i], d[i], e[i], k[i], lam[i], 7, 9),
            (a, b, c, d, e, k, lam, 7, 9),
        ),
        "super_twisting_law_sum": (
            kernels.super_twisting_law_sum,
            lambda i: (a[i], b[i], c[i], d[i], e[i], tau[i], k[i], lam[i], 0.01),
            (a, b, c, d, e, tau, k, lam, 0.01),
        ),
        "super_twisting_integral_derivative": (
            kernels.super_twisting_integral_derivative,
            lambda i: (e[i], k[i], 0.0),
            (e, k, 0.0),
        ),
        "saturate": (
            kernels.saturate,
            lambda i: (a[i], 0.5, -0.2),
            (a, np.full(4, 0.5), np.full(4, -0.2)),
        ),
    }
    for name, (kernel, one, every) in calls.items():
        np.testing.assert_array_equal(
            [kernel(*one(i)) for i in range(4)], kernel(*every), err_msg=name
        )


def test_matvec_and_linear_solve_match_numpy():
    rng = np.random.default_rng(7)
    for n in (1, 2, 3, 5):
        for _ in range(20):
            A, b = rng.normal(size=(n, n)), rng.normal(size=n)
            np.testing.assert_allclose(kernels.matvec(A, b), A @ b, rtol=1e-13, atol=1e-15)
            x = kernels.linear_solve(A, b)
            np.testing.assert_allclose(A @ x, b, rtol=1e-9, atol=1e-9)
            np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=1e-8, atol=1e-10)
    # a zero leading entry needs the row exchange; out and work are written, A is kept
    A = np.array([[0.0, 2.0, 1.0], [1.0, 1.0, 0.0], [3.0, 0.0, 1.0]])
    b, A0 = np.array([1.0, 2.0, 3.0]), A.copy()
    out, work = np.empty(3), np.empty((3, 3))
    assert kernels.linear_solve(A, b, out, work) is out
    np.testing.assert_allclose(A @ out, b, rtol=1e-14)
    np.testing.assert_array_equal(A, A0)
    # (21) with G of tiny entries, as G_f = J⁻¹
    G = np.diag([1 / 637234.0, 1 / 6101181.0, 1 / 6101181.0])
    np.testing.assert_allclose(kernels.tsm_control(G, b), -np.diag(1 / np.diag(G)) @ b, rtol=1e-14)


def test_linear_solve_refuses_a_singular_or_non_finite_system():
    with pytest.raises(np.linalg.LinAlgError, match="singular"):
        kernels.linear_solve(np.array([[1.0, 2.0], [2.0, 4.0]]), np.ones(2))
    with pytest.raises(np.linalg.LinAlgError, match="matrix has a non-finite"):
        kernels.linear_solve(np.array([[1.0, np.inf], [2.0, 4.0]]), np.ones(2))
    with pytest.raises(np.linalg.LinAlgError, match="right-hand side has a non-finite"):
        kernels.tsm_control(np.eye(2), np.array([1.0, np.nan]))
    with pytest.raises(ValueError, match="square"):
        kernels.linear_solve(np.ones((2, 3)), np.ones(2))
    with pytest.raises(ValueError, match="size n"):
        kernels.linear_solve(np.eye(2), np.ones(3))
