"""The NSV plant of docs/model.md: formulas, check values, uncertainty."""

import numpy as np
import pytest

import nsvctl
from nsvctl.vehicles.nsv import slow_drift, slow_gain, fast_drift, fast_gain, plant_derivative


def test_atmosphere_and_gravity_check_values():
    v = nsvctl.Vehicle()
    assert v.dynamic_pressure == pytest.approx(57532, rel=1e-4)
    assert v.gravity == pytest.approx(9.7147, rel=1e-4)


def test_lift_trim_close_to_the_paper_alpha0():
    # F_s1 = 0 at β = μ = 0 when L = m g: α = m g / (q̄ S C_Lα).  With the pinned linear fit
    # this is 616 886 N / (1.9257e7 N · 0.8179) = 2.24°; the winged-cone sources quote "≈ 2.6°", which
    # the linear fit does not give (docs/decisions.md).  Either way it is near α0 = 2°.
    c = nsvctl.Vehicle().constants()
    alpha = c.m * c.g / (c.qS * c.CLa)
    assert np.degrees(alpha) == pytest.approx(
        63500 * 9.7147 / (57532 * 334.73 * 0.8179) * 180 / np.pi, rel=1e-3
    )
    assert 2.0 < np.degrees(alpha) < 2.7
    assert slow_drift(np.array([alpha, 0.0, 0.0]), c)[0] == pytest.approx(0.0, abs=1e-15)


def test_slow_loop_hand_values():
    c = nsvctl.Vehicle().constants()
    a, b, mu = np.radians([3.0, 2.0, 5.0])
    L, Y = c.qS * c.CLa * a, c.qS * c.CYb * b
    expected = [
        (-L + c.m * c.g * np.cos(mu)) / (c.m * c.V * np.cos(b)),
        (Y * np.cos(b) + c.m * c.g * np.sin(mu)) / (c.m * c.V),
        L * np.tan(b) / (c.m * c.V) - c.g / c.V * np.cos(mu) * np.tan(b),
    ]
    np.testing.assert_allclose(slow_drift(np.array([a, b, mu]), c), expected, rtol=1e-12)
    G = slow_gain(np.array([a, b, mu]))
    assert np.linalg.det(G) == pytest.approx(-1 / np.cos(b), rel=1e-12)


def test_moment_authority():
    c = nsvctl.Vehicle().constants()
    acc = fast_gain(c) @ np.full(3, 1.4e6)
    np.testing.assert_allclose(acc, [2.2, 0.23, 0.23], rtol=0.02)


def test_fast_loop_hand_values():
    c = nsvctl.Vehicle().constants()
    p, q, r = 0.1, -0.05, 0.2
    ph, qh, rh = p * c.b / (2 * c.V), q * c.cbar / (2 * c.V), r * c.b / (2 * c.V)
    la = c.qS * c.b * (c.Clp * ph + c.Clr * rh)
    ma = c.qS * c.cbar * c.Cmq * qh
    na = c.qS * c.b * (c.Cnp * ph + c.Cnr * rh)
    expected = [
        ((c.Iyy - c.Izz) * q * r + la) / c.Ixx,
        ((c.Izz - c.Ixx) * p * r + ma) / c.Iyy,
        ((c.Ixx - c.Iyy) * p * q + na) / c.Izz,
    ]
    np.testing.assert_allclose(fast_drift(np.array([p, q, r]), c), expected, rtol=1e-12)


def test_uncertainty_scales_the_coefficients():
    nominal = nsvctl.Vehicle().constants()
    true = nsvctl.Vehicle(eps_F=0.1, eps_M=-0.2).constants()
    assert true.CLa == pytest.approx(1.1 * nominal.CLa)
    assert true.CYb == pytest.approx(1.1 * nominal.CYb)
    assert true.Cnr == pytest.approx(0.8 * nominal.Cnr)
    x = np.radians([4.0, 1.0, 2.0])
    dF = slow_drift(x, true) - slow_drift(x, nominal)
    # ΔF_s1 = -0.1 L / (m V cos β)
    L = nominal.qS * nominal.CLa * x[0]
    assert dF[0] == pytest.approx(-0.1 * L / (nominal.m * nominal.V * np.cos(x[1])), rel=1e-9)


def test_plant_block_matches_kernels_and_disturbance_units():
    veh = nsvctl.Vehicle(eps_F=0.1, eps_M=0.1)
    plant = nsvctl.nsv_plant(veh)
    assert list(plant.input_labels) == [
        "l_ctrl",
        "m_ctrl",
        "n_ctrl",
        "d_s[0]",
        "d_s[1]",
        "d_s[2]",
        "d_f[0]",
        "d_f[1]",
        "d_f[2]",
    ]
    x = np.radians([2.0, 1.0, 0.5, 3.0, -2.0, 1.0])
    M = np.array([1e5, -2e5, 3e5])
    d_s, d_f = np.array([0.01, 0.02, -0.01]), np.array([1.5e5, 2e5, 2e5])
    dx = plant.dynamics(0.0, x, np.concatenate([M, d_s, d_f]))
    c = veh.constants()
    np.testing.assert_allclose(dx[:3], slow_drift(x[:3], c) + slow_gain(x[:3]) @ x[3:] + d_s)
    # d_f is a moment: it enters ω̇ as J⁻¹ d_f
    np.testing.assert_allclose(
        dx[3:], fast_drift(x[3:], c) + (M + d_f) / np.array([c.Ixx, c.Iyy, c.Izz]), rtol=1e-12
    )
    np.testing.assert_allclose(dx, plant_derivative(x, M, d_s, d_f, c))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(eps_F=-1.0), "eps_F"),
        (dict(mass=0.0), "mass"),
        (dict(Ixx=-1.0), "Ixx"),
        (dict(eps_M=float("nan")), "eps_M"),
        (dict(flight_path_angle=2.0), "flight_path_angle"),
    ],
)
def test_vehicle_rejects_bad_values(kwargs, match):
    with pytest.raises(ValueError, match=match):
        nsvctl.Vehicle(**kwargs)


def test_constants_from_vector_reads_every_field_in_order():
    from nsvctl.vehicles.nsv import AeroConstants, constants_from_vector

    values = np.arange(len(AeroConstants._fields), dtype=float) + 0.5
    assert constants_from_vector(values) == AeroConstants(*values)
