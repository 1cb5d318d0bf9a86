"""Kernels: the paper's equations as plain functions over arrays.

Every block of nsvctl (the `NonlinearIOSystem` wrappers in :mod:`nsvctl.blocks`)
and every fast simulation path calls these functions; no equation is typed
anywhere else.  Each kernel cites the equation it implements (numbers are those
of Chen, Ren, Wu and Jiang).

The kernels are compiled with numba (``njit``, cached on disk), so that the
fast engine can call them from compiled loops and the block path pays less per
call.  They take float arrays and floats only.  Set ``NUMBA_DISABLE_JIT=1`` to
run them as plain Python (e.g. for debugging).
"""

import numpy as np
from numba import njit

__all__ = [
    "odd_power", "switch", "saturate", "observer_injection",
    "observer_state_derivative", "observer_estimate", "row_norms",
    "auxiliary_damping", "auxiliary_derivative", "sliding_variable",
    "tsm_control", "first_order_filter_derivative", "sinusoid_sum",
    "affine_derivative", "model_residual",
]


@njit(cache=True)
def affine_derivative(F, G, u, D):
    """The plant of §3, eq. (6): ẋ = F(x) + G(x) u + D(x, t)."""
    return F + G @ u + D


@njit(cache=True)
def model_residual(dx, F, G, u):
    """The compound disturbance of (6) along a trajectory: D = ẋ - F(x) - G(x) u.

    What the TSMDO (9)-(11) estimates (its D̂ → D); with ``dx`` from the true
    plant and F, G of the controller's model.
    """
    return dx - F - G @ u


@njit(cache=True)
def odd_power(x, p, q):
    """Real odd root x^(p/q) = sign(x)|x|^(p/q) for odd p, q (paper note 1).

    Parameters
    ----------
    x : ndarray
        Argument (any sign).
    p, q : int
        Odd positive integers, p < q.
    """
    return np.sign(x) * np.abs(x) ** (p / q)


@njit(cache=True)
def switch(x, phi):
    """The switching function that stands for sign() in (10), (11), (16), (21).

    ``phi == 0`` gives the exact ``sign(x)``; ``phi > 0`` the boundary layer
    ``sat(x / phi)``, which equals sign(x) for ``|x| >= phi``.
    """
    if phi == 0.0:
        return np.sign(x)
    return np.minimum(np.maximum(x / phi, -1.0), 1.0)


@njit(cache=True)
def saturate(v, upper, lower):
    """Nonsymmetric saturation, eqs. (3) and (7): clip each v_i to [lower_i, upper_i]."""
    return np.minimum(np.maximum(v, lower), upper)


@njit(cache=True)
def observer_injection(sigma, F, k, lam, tau, p, q, phi):
    """Common part of (10) and (11): -K σ - Λ sign(σ) - Γ σ^(p0/q0) - |F(x)| sign(σ)."""
    s = switch(sigma, phi)
    return -k * sigma - lam * s - tau * odd_power(sigma, p, q) - np.abs(F) * s


@njit(cache=True)
def observer_state_derivative(sigma, F, Gu, k, lam, tau, p, q, phi):
    """TSMDO state equation (10): ż = injection(σ) + G(x) u, with σ = z - x (9)."""
    return observer_injection(sigma, F, k, lam, tau, p, q, phi) + Gu


@njit(cache=True)
def observer_estimate(sigma, F, k, lam, tau, p, q, phi):
    """TSMDO disturbance estimate (11): D̂ = injection(σ) - F(x)."""
    return observer_injection(sigma, F, k, lam, tau, p, q, phi) - F


@njit(cache=True)
def row_norms(G):
    """Diagonal of g in (16): the Euclidean norm ‖g_i(x)‖ of each row of G(x)."""
    return np.sqrt(np.sum(G * G, axis=1))


@njit(cache=True)
def auxiliary_damping(xi, gnorm, m, w, theta, p, q, phi):
    """Term shared by (16) and (21): M ξ + W ξ^(p1/q1) + θ g sign(ξ)."""
    return m * xi + w * odd_power(xi, p, q) + theta * gnorm * switch(xi, phi)


@njit(cache=True)
def auxiliary_derivative(xi, G, delta_u, m, w, theta, p, q, phi):
    """Auxiliary system (16): ξ̇ = -M ξ - W ξ^(p1/q1) - θ g sign(ξ) + G(x) Δu."""
    return -auxiliary_damping(xi, row_norms(G), m, w, theta, p, q, phi) + G @ delta_u


@njit(cache=True)
def sliding_variable(z, yd, xi):
    """Sliding variable (19): s = z - y_d - ξ."""
    return z - yd - xi


@njit(cache=True)
def tsm_control(F, G, dyd, dhat, xi, s, m, w, theta, p1, q1, b, l, p2, q2, phi):
    """TSM law (21).

    v = -G⁻¹(x) (F(x) - ẏ_d + D̂ + M ξ + W ξ^(p1/q1) + θ g sign(ξ) + B s + L s^(p2/q2)).
    """
    rhs = (F - dyd + dhat
           + auxiliary_damping(xi, row_norms(G), m, w, theta, p1, q1, phi)
           + b * s + l * odd_power(s, p2, q2))
    return -np.linalg.solve(G, rhs)


@njit(cache=True)
def first_order_filter_derivative(u, y, tau):
    """First-order lag ẏ = (u - y)/τ: the D̂ low-pass filter of Remark 2 and the
    command filter for ω_d (paper note 3)."""
    return (u - y) / tau


@njit(cache=True)
def sinusoid_sum(t, offset, amplitude, frequency, phase):
    """Value and time derivative of y_i(t) = offset_i + Σ_j A_ij sin(w_ij t + φ_ij).

    ``amplitude``, ``frequency`` and ``phase`` are (n, m) arrays (m terms per
    channel); used for the commands and the disturbances (40)-(41) of §5.
    """
    arg = frequency * t + phase
    value = offset + np.sum(amplitude * np.sin(arg), axis=1)
    rate = np.sum(amplitude * frequency * np.cos(arg), axis=1)
    return value, rate
