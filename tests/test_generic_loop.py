"""The generic MIMO loop of §3 on a second, unrelated nonlinear system."""

import numpy as np
import pytest

import nsvctl

# ẋ = F(x) + G(x) u + D: a fully actuated 2-state system with quadratic/cubic couplings
F = lambda x: np.array([-x[0] + 0.5 * x[1] ** 2, -np.sin(x[0]) - 0.2 * x[1] ** 3])  # noqa: E731
G = lambda x: np.array([[1.0 + 0.3 * np.cos(x[1]), 0.1], [0.0, 1.5]])  # noqa: E731
DELTA_F = lambda x: np.array([0.2 * np.sin(x[1]), 0.1 * x[0]])  # noqa: E731  model error ΔF
PLANT_F = lambda x: F(x) + DELTA_F(x)  # noqa: E731
GAINS = nsvctl.LoopGains.from_values(
    K=20, Lambda=1.0, Gamma=0.5, M=10, W=0.5, theta=0.5, B=3, L=0.5
)
LIMITS = nsvctl.SaturationLimits((4.0, 2.5), (-5.0, -2.5))
DT, T = 1e-3, 12.0


def run(phi, tau_d, sigma0=0.0):
    loop = nsvctl.tsm_loop(2, F, G, GAINS, LIMITS, plant_F=PLANT_F, phi=phi, tau_d=tau_d)
    t = nsvctl.time_grid(T, DT)
    yd = np.vstack([np.sin(0.5 * t), 0.5 * np.cos(t)])
    dyd = np.vstack([0.5 * np.cos(0.5 * t), -0.5 * np.sin(t)])
    d = np.vstack([0.3 * np.sin(t) + 0.1, 0.2 * np.cos(2 * t)])
    x0 = {"x[0]": 1.0, "x[1]": -1.0, "z[0]": 1.0 + sigma0, "z[1]": -1.0 - sigma0}
    resp = nsvctl.simulate(
        loop, t, np.vstack([yd, dyd, d]), nsvctl.initial_state(loop, x0), method="euler"
    )
    sig = lambda base: np.vstack(
        [
            resp.outputs[list(resp.output_labels).index(f"{base}[{i}]")]  # noqa
            for i in range(2)
        ]
    )
    x = sig("x")
    D = np.array([DELTA_F(x[:, k]) for k in range(t.size)]).T + d
    return t, resp, sig, x, yd, D


@pytest.fixture(scope="module")
def smooth_run():
    return run(phi=0.01, tau_d=0.02)


def test_estimate_converges_to_the_true_disturbance(smooth_run):
    t, resp, sig, x, yd, D = smooth_run
    late = t >= 4.0
    rms = np.sqrt(np.mean((D - sig("Dhat"))[:, late] ** 2, axis=1))
    assert np.all(rms < 0.05 * np.max(np.abs(D[:, late]), axis=1))


def test_output_tracks_the_reference(smooth_run):
    t, resp, sig, x, yd, D = smooth_run
    late = t >= 4.0
    assert np.max(np.abs(x - yd)[:, late]) < 0.02
    assert np.max(np.abs(x - yd)[:, 0]) > 0.5  # it had something to do


def test_saturation_is_active_and_never_exceeded(smooth_run):
    t, resp, sig, x, yd, D = smooth_run
    u, v = sig("u"), sig("v")
    up, lo = LIMITS.arrays(2)
    assert np.all(u <= up[:, None]) and np.all(u >= lo[:, None])
    assert np.any(v[1] > up[1]) or np.any(v[1] < lo[1])  # the start saturates channel 2


@pytest.mark.slow
def test_exact_sign_observer_reaches_the_surface_within_the_lemma_1_time():
    # Start the TSMDO off the surface, σ(0) = ±0.5.  Per channel V = σ²/2 obeys
    # V̇ ≤ -2k V - τ 2^γ V^γ, γ = (p0 + q0)/(2 q0) (Theorem 1, re-derived), so Lemma 1 gives
    # t_s = ln((a V0^(1-γ) + b)/b) / (a (1-γ)), a = 2k, b = τ 2^γ.  Euler with exact sign()
    # then chatters in the band |σ_i| ≤ (λ_i + 2|F_i| + |D_i|) dt (one step across the surface).
    sigma0 = 0.5
    t, resp, sig, x, yd, D = run(phi=0.0, tau_d=0.02, sigma0=sigma0)
    sigma = sig("z") - x
    k, tau, lam = GAINS.observer.K[0], GAINS.observer.Gamma[0], GAINS.observer.Lambda[0]
    gamma = (GAINS.observer.p + GAINS.observer.q) / (2 * GAINS.observer.q)
    a, b, V0 = 2 * k, tau * 2**gamma, sigma0**2 / 2
    t_s = np.log((a * V0 ** (1 - gamma) + b) / b) / (a * (1 - gamma))
    Fx = np.abs(np.array([F(x[:, kk]) for kk in range(t.size)]).T)
    band = (lam + 2 * Fx + np.abs(D)) * DT * 1.05
    inside = np.all(np.abs(sigma) <= band, axis=0)
    assert not inside[0]
    assert inside[t >= t_s].all()
