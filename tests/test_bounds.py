"""nsvctl.analysis.bounds: Lemma 1, the gain → (α, λ, γ) mapping, and the check against simulations.

Expected values come from independent computations: the settling time of the
comparison system by quadrature of ∫ dV/(αV + λV^γ), trajectories by solve_ivp
with tight tolerances, the block derivatives from the kernels of nsvctl, and
which assumptions hold from the structure of the derivation (which Δ reading,
which filter), never from the checker's own output.
"""

import json
import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.integrate import quad, solve_ivp

import nsvctl
from nsvctl.blocks import kernels
from nsvctl.cli import COMMAND_MODULES, main
from nsvctl.vehicles.nsv import Vehicle, slow_drift, slow_gain
from nsvctl.studies.scenario import Scenario
from nsvctl.studies.study import run_scenario
from nsvctl.analysis import bounds, lemma1
from nsvctl.analysis.lemma1 import Lemma1Constants, settling_time, envelope

EXPONENTS = [(1, 3), (3, 5), (5, 9), (7, 9), (1, 7), (5, 7)]


def exact_time(alpha, lam, gamma, V0):
    """Time V̇ = -αV - λV^γ takes from V0 to 0, by quadrature.

    ∫_0^V0 dV / (αV + λV^γ) with V = V0 e^(-y) (dV = -V dy): ∫_0^∞ dy / (α + λ V0^(γ-1) e^((1-γ)y)),
    a smooth integrand (the closed form is not used).
    """
    c = lam * V0 ** (gamma - 1.0)
    with np.errstate(over="ignore"):  # exp → inf in the far tail: the integrand is 0 there
        value, _ = quad(
            lambda y: 1.0 / (alpha + c * np.exp((1.0 - gamma) * y)),
            0.0,
            np.inf,
            epsabs=0.0,
            epsrel=1e-12,
            limit=500,
        )
    return value


# --- Lemma 1 --------------------------------------------------------------------------------------


@settings(max_examples=150, deadline=None)
@given(
    alpha=st.floats(0.0, 100.0),
    lam=st.floats(1e-3, 100.0),
    gamma=st.floats(0.02, 0.98),
    V0=st.floats(1e-8, 1e6),
    t0=st.floats(-10.0, 10.0),
)
def test_bound_equals_the_settling_time_of_the_comparison_system(alpha, lam, gamma, V0, t0):
    assert settling_time(alpha, lam, gamma, V0, t0) - t0 == pytest.approx(
        exact_time(alpha, lam, gamma, V0), rel=1e-8
    )


@settings(max_examples=40, deadline=None)
@given(
    alpha=st.floats(0.0, 20.0),
    lam=st.floats(0.05, 20.0),
    gamma=st.floats(0.1, 0.9),
    V0=st.floats(1e-3, 1e3),
)
def test_envelope_is_the_solution_of_the_comparison_system(alpha, lam, gamma, V0):
    t_s = settling_time(alpha, lam, gamma, V0)
    t = np.linspace(0.0, 0.9 * t_s, 25)
    sol = solve_ivp(
        lambda _, V: -alpha * V - lam * np.maximum(V, 0.0) ** gamma,
        (0.0, t[-1]),
        [V0],
        method="DOP853",
        t_eval=t,
        rtol=1e-12,
        atol=1e-15 * V0,
    )
    assert sol.success
    np.testing.assert_allclose(
        envelope(t, alpha, lam, gamma, V0), sol.y[0], rtol=1e-6, atol=1e-9 * V0
    )
    at_ts, after = envelope([t_s, 1.01 * t_s], alpha, lam, gamma, V0)
    assert at_ts <= 1e-12 * V0 and after == 0.0  # zero at t_s up to rounding, exactly after


@settings(max_examples=60, deadline=None)
@given(
    alpha=st.floats(0.0, 10.0),
    lam=st.floats(0.05, 10.0),
    gamma=st.floats(0.1, 0.9),
    V0=st.floats(1e-3, 1e2),
    a=st.floats(0.0, 10.0),
    b=st.floats(0.0, 10.0),
    c=st.floats(1e-3, 10.0),
    w=st.floats(0.0, 20.0),
    gamma2=st.floats(0.05, 0.95),
)
def test_strictly_faster_systems_settle_no_later_than_the_bound(
    alpha, lam, gamma, V0, a, b, c, w, gamma2
):
    # V̇ = -(α+a)V - (λ+b)V^γ - c(1.5 + sin wt)V^γ2 - c/10 satisfies (4) strictly.
    def rhs(t, V):
        Vp = np.maximum(V, 0.0)
        return (
            -(alpha + a) * V
            - (lam + b) * Vp**gamma
            - c * (1.5 + np.sin(w * t)) * Vp**gamma2
            - c / 10
        )

    def reaches_zero(t, V):
        return V[0]

    reaches_zero.terminal, reaches_zero.direction = True, -1
    t_s = settling_time(alpha, lam, gamma, V0)
    sol = solve_ivp(
        rhs,
        (0.0, 2 * t_s + 1.0),
        [V0],
        method="DOP853",
        events=reaches_zero,
        rtol=1e-10,
        atol=1e-13 * V0,
    )
    (t_event,) = sol.t_events[0]
    assert t_event <= t_s * (1 + 1e-9)


@pytest.mark.parametrize(
    "alpha, lam, gamma, V0",
    [(4.0, 0.857, 7 / 9, 0.0238), (1.0, 1.0, 0.5, 1.0), (40.0, 0.86, 7 / 9, 3.8e-5)],
)
def test_printed_eq5_with_one_plus_gamma_is_a_misprint(alpha, lam, gamma, V0):
    printed = math.log((alpha * V0 ** (1 - gamma) + lam) / lam) / (alpha * (1 + gamma))
    assert exact_time(alpha, lam, gamma, V0) > 1.5 * printed
    assert settling_time(alpha, lam, gamma, V0) == pytest.approx(exact_time(alpha, lam, gamma, V0))


def test_limiting_cases():
    lam, gamma, V0 = 2.0, 0.4, 3.0
    power_law = V0 ** (1 - gamma) / (lam * (1 - gamma))
    assert settling_time(0.0, lam, gamma, V0) == pytest.approx(power_law, rel=1e-14)
    assert settling_time(1e-12, lam, gamma, V0) == pytest.approx(power_law, rel=1e-9)
    assert settling_time(5.0, 0.0, gamma, V0) == math.inf
    assert settling_time(5.0, 1e-9, gamma, V0) > 1.0  # large, finite, tends to inf
    assert settling_time(5.0, lam, gamma, 0.0, t0=2.5) == 2.5
    t = np.linspace(0.0, 3.0, 7)
    np.testing.assert_allclose(envelope(t, 1.5, 0.0, gamma, V0), V0 * np.exp(-1.5 * t), rtol=1e-14)
    np.testing.assert_allclose(
        envelope(t, 0.0, lam, gamma, V0),
        np.maximum(V0**0.6 - lam * 0.6 * t, 0.0) ** (1 / 0.6),
        rtol=1e-12,
    )


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(alpha=-1.0), r"alpha=-1\.0: must be >= 0"),
        (dict(lam=-0.5), r"lam=-0\.5: must be >= 0"),
        (dict(gamma=1.0), r"gamma=1\.0: must satisfy 0 < gamma < 1"),
        (dict(gamma=0.0), r"gamma=0\.0: must satisfy 0 < gamma < 1"),
        (dict(gamma=float("nan")), r"gamma=nan: must be finite"),
        (dict(V0=-1e-3), r"V0=-0\.001: must be >= 0"),
        (dict(V0=float("inf")), r"V0=inf: must be finite"),
        (dict(t0="soon"), r"t0='soon': must be a real number"),
    ],
)
def test_bad_input_names_parameter_value_and_rule(kwargs, match):
    args = dict(alpha=1.0, lam=1.0, gamma=0.5, V0=1.0, t0=0.0) | kwargs
    with pytest.raises(ValueError, match=match):
        settling_time(**args)
    with pytest.raises(ValueError, match=match):
        envelope(1.0, **args)


def test_envelope_and_constants_reject_bad_input():
    with pytest.raises(ValueError, match=r"t: must be >= t0=1\.0"):
        envelope([0.5, 2.0], 1.0, 1.0, 0.5, 1.0, t0=1.0)
    with pytest.raises(ValueError, match=r"gamma=2: must satisfy"):
        Lemma1Constants(1.0, 1.0, 2)
    with pytest.raises(ValueError, match="must be a ObserverGains"):
        lemma1.observer_constants(nsvctl.LawGains(), 3)
    with pytest.raises(ValueError, match="must be a LoopGains"):
        lemma1.loop_constants("tuned", 3)


# --- gains → (α, λ, γ) ----------------------------------------------------------------------------


def _draw(rng, n):
    """Gains, an exponent pair and a state with magnitudes spread over decades."""
    p, q = EXPONENTS[rng.integers(len(EXPONENTS))]
    gains = [rng.uniform(0.05, 50.0, n) for _ in range(3)]
    x = rng.choice([-1.0, 1.0], n) * 10.0 ** rng.uniform(-8, 2, n)
    return p, q, gains, x


def _holds(Vdot, V, const, scale):
    """Vdot ≤ -αV - λV^γ up to rounding (scale: magnitude of the summed terms)."""
    return Vdot <= -const.alpha * V - const.lam * V**const.gamma + 1e-12 * scale


def _auxiliary_rate(xi, G, delta_u, m, w, theta, p, q):
    """ξ̇ of (16) from the kernels, exact sign."""
    damping = kernels.auxiliary_damping(xi, kernels.row_norms(G), m, w, theta, p, q, 0.0)
    return kernels.auxiliary_derivative(damping, kernels.matvec(G, delta_u))


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 4))
def test_observer_lyapunov_derivative_obeys_the_derived_inequality(seed, n):
    # σ̇ from (12) = injection(σ) - F - D, the kernel's own (10)-(11); |D_i| < λ_i.
    rng = np.random.default_rng(seed)
    p, q, (k, lam, tau), sigma = _draw(rng, n)
    F = rng.normal(0.0, 10.0, n)
    D = lam * rng.uniform(-0.999, 0.999, n)
    sigma_dot = kernels.observer_injection(sigma, F, k, lam, tau, p, q, 0.0) - F - D
    const = lemma1.observer_constants(nsvctl.ObserverGains(k, lam, tau, p, q), n)
    V, Vdot = sigma**2 / 2, sigma * sigma_dot
    scale = np.abs(sigma) * (
        k * np.abs(sigma) + lam + tau * np.abs(sigma) ** (p / q) + 2 * np.abs(F) + np.abs(D)
    )
    for i in range(n):
        assert _holds(Vdot[i], V[i], const.channels[i], scale[i])
    assert _holds(Vdot.sum(), V.sum(), const.vector, scale.sum())


def test_observer_inequality_needs_assumption_2():
    # |D| > λ: on a small σ the disturbance pushes σ away from zero, V̇ > 0.
    gains = nsvctl.ObserverGains(K=5.0, Lambda=1.0, Gamma=0.5)
    sigma, F, D = np.array([1e-6]), np.zeros(1), np.array([-2.0])
    Vdot = sigma * (kernels.observer_injection(sigma, F, 5.0, 1.0, 0.5, 5, 9, 0.0) - F - D)
    c = lemma1.observer_constants(gains, 1).channels[0]
    assert Vdot[0] > 0 > -c.alpha * sigma[0] ** 2 / 2


@pytest.mark.parametrize("block", ["observer", "auxiliary"])
def test_printed_squared_gains_in_14_and_18_are_misprints(block):
    # Make the dropped terms vanish (D = -λ sign σ(1-ε) with F = 0; g·Δu = θ‖g‖ sign ξ):
    # then V̇ = -k σ² - τ|σ|^((p+q)/q), which is above the printed -k² σ² - ... for k > 1.
    gain, power, p, q, x = 3.0, 0.5, 5, 9, np.array([0.4])
    if block == "observer":
        rate = kernels.observer_injection(x, np.zeros(1), gain, 1.0, power, p, q, 0.0) + 0.999999
    else:
        G, theta = np.array([[2.0]]), 0.7
        rate = _auxiliary_rate(x, G, np.array([theta]), gain, power, theta, p, q)
    Vdot = float(x[0] * rate[0])
    printed = -(gain**2) * x[0] ** 2 - power * abs(x[0]) ** ((p + q) / q)
    assert Vdot > printed
    derived = -gain * x[0] ** 2 - power * abs(x[0]) ** ((p + q) / q)
    assert Vdot == pytest.approx(derived, rel=1e-5)


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 4))
def test_auxiliary_lyapunov_derivative_obeys_the_derived_inequality(seed, n):
    # ξ̇ from the kernel of (16) with ‖Δu‖₂ ≤ θ (Assumption 3, Euclidean norm).
    rng = np.random.default_rng(seed)
    p, q, (m, w, _), xi = _draw(rng, n)
    theta = rng.uniform(0.05, 10.0)
    G = rng.normal(0.0, 3.0, (n, n))
    direction = rng.normal(size=n)
    delta_u = theta * rng.uniform(0.0, 1.0) * direction / np.linalg.norm(direction)
    xi_dot = _auxiliary_rate(xi, G, delta_u, m, w, theta, p, q)
    const = lemma1.auxiliary_constants(nsvctl.AuxiliaryGains(m, w, theta, p, q), n)
    V, Vdot = xi**2 / 2, xi * xi_dot
    scale = np.abs(xi) * (
        m * np.abs(xi) + w * np.abs(xi) ** (p / q) + 2 * theta * np.linalg.norm(G, axis=1)
    )
    for i in range(n):
        assert _holds(Vdot[i], V[i], const.channels[i], scale[i])
    assert _holds(Vdot.sum(), V.sum(), const.vector, scale.sum())


def test_auxiliary_inequality_needs_the_euclidean_norm_of_delta_u():
    # ‖Δu‖_∞ = θ but g_0·Δu = 2θ > θ‖g_0‖₂ = √2 θ: V̇_0 > 0 on a small ξ_0.
    G, theta, xi = np.array([[1.0, 1.0], [0.0, 1.0]]), 1.0, np.array([1e-6, 0.0])
    delta_u = np.array([1.0, 1.0])
    assert np.max(np.abs(delta_u)) <= theta < np.linalg.norm(delta_u)
    xi_dot = _auxiliary_rate(xi, G, delta_u, 5.0, 0.5, theta, 5, 9)
    assert xi[0] * xi_dot[0] > 0


def _sliding_rate(rng, F, G, n, u_measured=None, delta="saturation", filter_offset=0.0):
    """ṡ = ż - ẏ_d - ξ̇ from the kernels of (10), (11), (16), (19), (21) at a random state.

    u_measured=None: the plant input is sat(v) (the generic loop, the NSV fast loop);
    otherwise the observer is fed u_measured (the NSV slow loop feeds ω).  filter_offset:
    D̂_law - D̂_obs (a D̂ filter's lag).  Returns (s, ṡ, the predicted extra term, gains).
    """
    gains = nsvctl.LoopGains.from_values(
        K=rng.uniform(1, 50),
        Lambda=rng.uniform(0.1, 5),
        Gamma=rng.uniform(0.1, 5),
        M=rng.uniform(1, 50),
        W=rng.uniform(0.1, 5),
        theta=rng.uniform(0.1, 5),
        B=rng.uniform(0.5, 20),
        L=rng.uniform(0.1, 5),
    )
    o, a, law = gains.observer, gains.auxiliary, gains.law
    x, z, xi = (rng.normal(0.0, 0.3, n) for _ in range(3))
    yd, dyd = rng.normal(0.0, 0.3, n), rng.normal(0.0, 1.0, n)
    Fx, Gx = F(x), G(x)
    upper, lower = np.full(n, 0.5), np.full(n, -0.4)
    injection = kernels.observer_injection(
        z - x, Fx, *(o.vector(k, n) for k in ("K", "Lambda", "Gamma")), o.p, o.q, 0.0
    )
    dhat_law = kernels.observer_estimate(injection, Fx) + filter_offset
    s = kernels.sliding_variable(z, yd, xi)
    m, w, theta = (a.vector(k, n) for k in ("M", "W", "theta"))
    b, l = law.vector("B", n), law.vector("L", n)
    damping = kernels.auxiliary_damping(xi, kernels.row_norms(Gx), m, w, theta, a.p, a.q, 0.0)
    v = kernels.tsm_control(
        Gx, kernels.tsm_law_sum(Fx, dyd, dhat_law, damping, s, b, l, law.p, law.q)
    )
    u = kernels.saturate(v, upper, lower) if u_measured is None else u_measured
    delta_u = kernels.saturate(v, upper, lower) - v if delta == "saturation" else u - v
    z_dot = kernels.observer_state_derivative(injection, Gx @ u)
    xi_dot = kernels.auxiliary_derivative(damping, Gx @ delta_u)
    s_dot = z_dot - dyd - xi_dot
    predicted = -filter_offset + Gx @ (u - v - delta_u)
    return s, s_dot - (-b * s - l * kernels.odd_power(s, law.p, law.q)), predicted, gains


GENERIC_F = lambda x: np.array([x[1] - 0.5 * x[0] ** 3, -np.sin(x[0]) - 0.3 * x[1]])  # noqa: E731
GENERIC_G = lambda x: np.array([[1.0, 0.3 * np.sin(x[1])], [0.2, 1.2]])  # noqa: E731
NOMINAL = Vehicle().constants()


@settings(max_examples=100, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    delta=st.sampled_from(["saturation", "measured"]),
    filtered=st.booleans(),
)
def test_sliding_variable_follows_23_exactly_when_the_law_uses_the_observers_d_hat(
    seed, delta, filtered
):
    # Generic loop: applied u = sat(v), so both readings give Δu = u - v; only a filter breaks (23).
    rng = np.random.default_rng(seed)
    offset = rng.normal(0.0, 1.0, 2) if filtered else 0.0
    s, departure, _, gains = _sliding_rate(
        rng, GENERIC_F, GENERIC_G, 2, delta=delta, filter_offset=offset
    )
    np.testing.assert_allclose(departure, -offset * np.ones(2), atol=1e-9)
    if not filtered:  # then V_c = sᵀs/2 obeys (25) with the derived constants
        law = gains.law
        s_dot = departure - law.B[0] * s - law.L[0] * kernels.odd_power(s, law.p, law.q)
        const = lemma1.sliding_constants(law, 2)
        scale = float(np.abs(s) @ (law.B[0] * np.abs(s) + law.L[0] * np.abs(s) ** (5 / 9) + 1))
        assert _holds(float(s @ s_dot), float(s @ s) / 2, const.vector, scale)


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), delta=st.sampled_from(["saturation", "measured"]))
def test_nsv_slow_loop_saturation_reading_adds_G_s_times_omega_minus_sat_v(seed, delta):
    # The slow observer is fed the measured ω; the saturation reading uses sat(v_ω) - v_ω.
    rng = np.random.default_rng(seed)
    omega = rng.normal(0.0, 0.3, 3)
    s, departure, predicted, _ = _sliding_rate(
        rng, lambda O: slow_drift(O, NOMINAL), slow_gain, 3, u_measured=omega, delta=delta
    )
    np.testing.assert_allclose(departure, predicted, atol=1e-9)
    if delta == "measured":
        np.testing.assert_allclose(departure, 0.0, atol=1e-9)
    else:
        assert np.max(np.abs(departure)) > 1e-6  # ω ≠ sat(v_ω) at a random state


def test_loop_constants_of_the_tuned_slow_loop():
    c = lemma1.loop_constants(nsvctl.cascade_gains("tuned").slow, 3)
    gamma = 14 / 18  # (5 + 9)/(2·9)
    assert (c.observer.vector.alpha, c.auxiliary.vector.alpha, c.sliding.vector.alpha) == (
        40,
        300,
        4,
    )
    assert c.observer.vector.lam == pytest.approx(0.5 * 2**gamma)
    assert c.sliding.channels[2].gamma == pytest.approx(gamma)
    whole = c.whole(0.3)
    assert (whole.alpha, whole.gamma) == (4.0, pytest.approx(gamma))
    assert whole.lam == pytest.approx(0.5 * 2**gamma)


@pytest.mark.parametrize(
    "blocks, V0",
    [
        # (27)'s smallest exponent fails near zero (the γ = 0.9 block is the slow one there)
        ([Lemma1Constants(1.0, 1.0, 0.9), Lemma1Constants(2.0, 1.5, 0.2)], [0.5, 0.5]),
        # above V = 1 min λ_j alone fails: the γ = 0.2 block carries V, V^0.2 ≪ V^0.9
        ([Lemma1Constants(0.01, 1.0, 0.9), Lemma1Constants(0.01, 1.0, 0.2)], [1e-4, 100.0]),
    ],
)
def test_whole_loop_with_different_exponents(blocks, V0):
    # Blocks with equality in (4): their settling times by quadrature, trajectories by solve_ivp.
    actual = max(exact_time(b.alpha, b.lam, b.gamma, v) for b, v in zip(blocks, V0))
    alpha, lam = min(b.alpha for b in blocks), min(b.lam for b in blocks)
    printed_27 = settling_time(alpha, lam, min(b.gamma for b in blocks), sum(V0))
    uncorrected = settling_time(alpha, lam, max(b.gamma for b in blocks), sum(V0))
    assert min(printed_27, uncorrected) < actual
    whole = lemma1.whole_loop_constants(blocks, sum(V0))
    assert whole.gamma == 0.9 and whole.settling_time(sum(V0)) >= actual
    t = np.linspace(0.0, 0.99 * actual, 40)
    total = sum(
        solve_ivp(
            lambda _, V, b=b: -b.alpha * V - b.lam * np.maximum(V, 0) ** b.gamma,
            (0, t[-1]),
            [v],
            t_eval=t,
            rtol=1e-11,
            atol=1e-14,
        ).y[0]
        for b, v in zip(blocks, V0)
    )
    assert np.all(total <= whole.envelope(t, sum(V0)) * (1 + 1e-8))


# --- the check on simulations ---------------------------------------------------------------------

PAPER_T = 1.5  # s: the slowest bound of the paper run (s_s[0], ≈ 1.25 s) falls inside


@pytest.fixture(scope="module", params=["measured", "saturation"])
def paper_run(request):
    options = nsvctl.CascadeOptions(phi=0.0, tau_d=0.0, delta=request.param)
    scenario = Scenario(T=PAPER_T)
    response = bounds.simulate_observer_transient(scenario, "tuned", options)
    loops = bounds.cascade_signals(response, "tuned", options, scenario.vehicle)
    return request.param, response, loops, bounds.check_bounds(*loops)


def _rows(report, **match):
    return [r for r in report.rows if all(r[k] == v for k, v in match.items())]


def test_paper_channels_whose_assumptions_held_converge_within_their_bound(paper_run):
    delta, response, loops, report = paper_run
    dt = report.dt
    held = [r for r in report.rows if r["held"]]
    assert len(held) >= 12
    for r in held:
        assert r["lag"] <= dt, r
        assert r["verdict"].startswith("ok"), r
        if r["t_bound"] <= PAPER_T:
            assert r["t_settle"] <= r["t_bound_band"] + dt, r
    assert report.violations == []
    # and the observers started off the surface: V(t0) > band, settled within the run
    for r in _rows(report, block="observer"):
        assert r["V0"] > r["V_band"] and r["t_settle"] < r["t_bound"]


def test_paper_assumptions_are_those_the_derivation_predicts(paper_run):
    delta, response, loops, report = paper_run
    assert all(r["held"] for r in _rows(report, block="observer"))  # λ_i > |D_i| by design
    assert all(r["held"] for r in _rows(report, loop="fast", block="sliding"))
    slow_sliding = _rows(report, loop="slow", block="sliding")
    assert all(r["held"] == (delta == "measured") for r in slow_sliding)
    failed = [r for r in report.rows if not r["held"]]
    assert all(r["verdict"] == "assumption failed" for r in failed)
    text = report.to_text()
    assert text.count("assumption failed") == len(failed)
    whole = {r["loop"]: r for r in _rows(report, block="whole (26)")}
    for loop in ("slow", "fast"):
        blocks_held = all(
            r["held"] for r in _rows(report, loop=loop, channel="all") if r["block"] != "whole (26)"
        )
        assert whole[loop]["held"] == blocks_held


def test_s_extra_is_the_measured_departure_from_23(paper_run):
    delta, response, loops, report = paper_run
    for sig in loops:
        law = sig.gains.law
        s, dt = sig.s, sig.time[1] - sig.time[0]
        measured = (
            np.diff(s, axis=1) / dt
            + law.B[0] * s[:, :-1]
            + law.L[0] * kernels.odd_power(s[:, :-1], law.p, law.q)
        )
        # the rest is the sampling of y_d: |Δy_d/dt - ẏ_d| ≤ dt max|ÿ_d|/2 ≪ 1e-4
        np.testing.assert_allclose(measured, sig.s_extra[:, :-1], atol=1e-4)
    slow_extra = np.max(np.abs(loops[0].s_extra))
    assert (slow_extra == 0.0) if delta == "measured" else (slow_extra > 0.05)


def test_observer_rows_are_flagged_where_lambda_is_below_the_true_disturbance(paper_run):
    delta, response, loops, report = paper_run
    slow = loops[0]
    lam = 0.5 * np.max(np.abs(slow.D), axis=1)  # below max|D_i|: Assumption 2 fails somewhere
    weak = dataclasses.replace(
        slow.gains,
        observer=nsvctl.ObserverGains(
            K=slow.gains.observer.K, Lambda=tuple(lam), Gamma=slow.gains.observer.Gamma
        ),
    )
    weak_slow = dataclasses.replace(slow, gains=weak)
    from_zero = bounds.check_bounds(weak_slow, t0=0.0)
    auto = bounds.check_bounds(weak_slow)
    for i in range(3):
        (row,) = _rows(from_zero, block="observer", channel=str(i))
        assert not row["held"] and row["verdict"] == "assumption failed"
        last_bad = np.flatnonzero(np.abs(slow.D[i]) >= lam[i])[-1]
        (row,) = _rows(auto, block="observer", channel=str(i))
        if last_bad == slow.time.size - 1:
            assert not row["held"]
        else:
            assert row["held"] and row["t0"] == pytest.approx(slow.time[last_bad + 1])


def test_a_bound_that_claims_too_much_is_reported_as_violated(paper_run):
    delta, response, loops, report = paper_run
    fast = loops[1]
    boasting = dataclasses.replace(
        fast.gains, law=nsvctl.LawGains(B=20 * fast.gains.law.B[0], L=fast.gains.law.L[0])
    )
    claimed = bounds.check_bounds(dataclasses.replace(fast, gains=boasting))
    assert {r["channel"] for r in claimed.violations if r["block"] == "sliding"} == {
        "0",
        "1",
        "2",
        "all",
    }


def test_fixed_t0_starts_every_row_there_and_checks_assumptions_after_it(paper_run):
    delta, response, loops, report = paper_run
    fixed = bounds.check_bounds(*loops, t0=0.5)
    assert [r["t0"] for r in fixed.rows] == [pytest.approx(0.5)] * len(fixed.rows)
    aux = loops[1]
    theta = aux.gains.auxiliary.theta[0]
    late = aux.time >= 0.5 - 1e-12
    gdu = np.abs(np.einsum("kij,jk->ik", aux.G, aux.deficit))[:, late]
    ok = gdu <= theta * np.linalg.norm(aux.G, axis=2).T[:, late]
    for i in range(3):
        (row,) = _rows(fixed, loop="fast", block="auxiliary", channel=str(i))
        assert row["held"] == bool(ok[i].all())
    with pytest.raises(ValueError, match=r"t0=99: must lie in the run"):
        bounds.check_bounds(*loops, t0=99)


def test_report_table_and_plot(paper_run, tmp_path):
    delta, response, loops, report = paper_run
    md = report.to_markdown()
    assert md.count("\n") == len(report.rows) + 1
    assert "max\\|D_i\\|/λ_i" in md  # pipes in cells are escaped
    path = tmp_path / "bounds.png"
    report.plot(str(path))
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plot_names_channels_and_units_and_shows_failed_rows(paper_run):
    _, _, _, report = paper_run
    fig = report.plot()
    axes = [a for a in fig.axes if a.get_visible()]
    assert {a.get_xlim() for a in axes} == {axes[0].get_xlim()}  # one time axis
    floor = axes[0].get_ylim()[0]
    for ax in axes:
        loop = ax.get_title().split()[0]
        assert ax.get_ylabel() == {"slow": "$V$ (rad²)", "fast": "$V$ ((rad/s)²)"}[loop]
        names = [
            t.get_text().split(" (")[0]
            for t in ax.get_legend().get_texts()
            if "V = 0" not in t.get_text()
        ]
        expected = (
            ["all"]
            if "whole" in ax.get_title()
            else (["α", "β", "μ"] if loop == "slow" else ["p", "q", "r"])
        )
        assert names == expected
        for line in ax.lines:  # V = 0 is not drawn at the floor
            y = np.asarray(line.get_ydata(), dtype=float)
            if line.get_marker() in ("None", "") and y.size > 2:  # not the reference lines
                assert not np.any(y[np.isfinite(y)] <= 0) and not np.any(y == floor)
    failed = [
        r
        for r in report.rows
        if not r["verdict"].startswith("ok")
        and (r["channel"] != "all" or r["block"].startswith("whole"))
    ]
    assert failed  # the §5 run has rows whose assumptions fail
    lines = [ln for ax in axes for ln in ax.lines if not ln.get_label().startswith("_")]
    bad = [ln for ln in lines if "(" in ln.get_label()]
    good = [ln for ln in lines if "(" not in ln.get_label() and ln.get_marker() in ("None", "")]
    assert len(bad) == len(failed) and good
    assert min(ln.get_linewidth() for ln in bad) > max(ln.get_linewidth() for ln in good)
    assert all(ln.get_alpha() in (None, 1.0) for ln in bad)
    zeros = [s for s in report.series if np.any(s["V"] <= 0)]
    marks = [ln for ax in axes for ln in ax.lines if ln.get_marker() == "v"]
    assert zeros and len(marks) >= 1 and all(ln.get_ydata()[0] == floor for ln in marks)


# --- the generic loop -----------------------------------------------------------------------------

GENERIC_PLANT_F = lambda x: GENERIC_F(x) + np.array([0.1 * x[1], 0.2 * np.cos(x[0])])  # noqa: E731
GENERIC_GAINS = nsvctl.LoopGains.from_values(
    K=10, Lambda=1.0, Gamma=1.0, M=5, W=1.0, theta=0.5, B=2, L=1.0
)


@pytest.fixture(scope="module", params=[0.0, 0.02])
def generic_run(request):
    limits = nsvctl.SaturationLimits((2.0, 1.5), (-2.0, -1.5))
    loop = nsvctl.tsm_loop(
        2,
        GENERIC_F,
        GENERIC_G,
        GENERIC_GAINS,
        limits,
        plant_F=GENERIC_PLANT_F,
        phi=0.0,
        tau_d=request.param,
    )
    t = nsvctl.time_grid(2.0, 1e-3)
    inputs = np.vstack(
        [
            0.5 * np.sin(t),
            0.3 * np.cos(0.5 * t),
            0.5 * np.cos(t),
            -0.15 * np.sin(0.5 * t),
            0.3 * np.sin(2 * t),
            0.2 + 0.1 * np.cos(t),
        ]
    )
    x0 = nsvctl.initial_state(loop, {"x[0]": 1.0, "x[1]": -0.5, "z[0]": 1.3, "z[1]": -0.8})
    response = nsvctl.simulate(loop, t, inputs, x0, method="euler")
    sig = bounds.tsm_loop_signals(
        response, GENERIC_GAINS, GENERIC_F, GENERIC_G, 2, plant_F=GENERIC_PLANT_F
    )
    return request.param, response, sig, bounds.check_bounds(sig)


def test_generic_loop_observer_and_sliding_bounds(generic_run):
    tau_d, response, sig, report = generic_run
    for r in _rows(report, block="observer"):
        assert r["held"] and r["verdict"] == "ok" and r["t_settle"] <= r["t_bound_band"] + 1e-3
    sliding = _rows(report, block="sliding")
    if tau_d == 0.0:
        assert all(r["held"] and r["verdict"] == "ok" for r in sliding)
    else:  # the filter term D̂_raw - D̂ switches with ±(λ + |F|): (23) fails, flagged
        assert all(not r["held"] and r["verdict"] == "assumption failed" for r in sliding)
    assert report.violations == []


def test_generic_loop_signals_follow_the_loop_definition(generic_run):
    tau_d, response, sig, report = generic_run
    out = {name: response.outputs[i] for i, name in enumerate(response.output_labels)}
    x = np.vstack([out["x[0]"], out["x[1]"]])
    d = response.inputs[4:6]
    D = np.array([GENERIC_PLANT_F(xk) - GENERIC_F(xk) for xk in x.T]).T + d  # G is exact
    np.testing.assert_allclose(sig.D, D, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(sig.sigma, np.vstack([out["z[0]"], out["z[1]"]]) - x)
    np.testing.assert_allclose(
        sig.deficit, np.vstack([out["u[0]"] - out["v[0]"], out["u[1]"] - out["v[1]"]])
    )


def test_loop_signals_validate_shapes(generic_run):
    tau_d, response, sig, report = generic_run
    with pytest.raises(ValueError, match=r"LoopSignals.D: shape \(1, 2001\), must be \(2, 2001\)"):
        dataclasses.replace(sig, D=sig.D[:1])
    with pytest.raises(ValueError, match="one or more LoopSignals"):
        bounds.check_bounds()


# --- command line ---------------------------------------------------------------------------------


@pytest.mark.slow
def test_cli_bounds_runs_and_reports(capsys, tmp_path):
    assert "nsvctl.analysis.bounds_cli" in COMMAND_MODULES
    assert (
        main(
            [
                "bounds",
                "--T",
                "0.2",
                "--delta",
                "measured",
                "--markdown",
                "--out",
                str(tmp_path),
                "--format",
                "png",
                "svg",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "| slow | observer | 0 |" in out and "| fast | whole (26) | all |" in out
    rows = json.loads((tmp_path / "bounds.json").read_text())
    csv_lines = (tmp_path / "bounds.csv").read_text().splitlines()
    assert len(rows) == len(csv_lines) - 1 > 10
    assert {"loop", "block", "channel", "t_bound", "verdict"} <= set(rows[0])
    assert "| fast | whole (26) | all |" in (tmp_path / "bounds.md").read_text()
    for ext in ("png", "svg"):
        assert (tmp_path / f"bounds.{ext}").stat().st_size > 10_000


def test_cli_bounds_bad_input_is_one_clear_line(capsys, tmp_path):
    assert main(["bounds", "--T", "0.2", "--dt", "-1", "--out", str(tmp_path)]) == 2
    assert "argument --dt: '-1': must be > 0" in capsys.readouterr().err


@pytest.mark.slow
def test_check_cascade_takes_a_run_scenario_result():
    # run_scenario starts the observers on their surface: σ(0) = 0, so the observer bound is t0.
    options = nsvctl.CascadeOptions(phi=0.0, tau_d=0.0, delta="measured")
    result = run_scenario(Scenario(T=0.3), "tuned", options, engine="blocks", t_skip=0.0)
    report = bounds.check_cascade(result)
    for r in _rows(report, block="observer"):
        assert r["V0"] == 0.0 and r["t_bound"] == r["t0"] and r["verdict"].startswith("ok")
    assert [r["verdict"] for r in report.rows] == [
        r["verdict"]
        for r in bounds.check_cascade(
            result.response, "tuned", options, result.scenario.vehicle
        ).rows
    ]
