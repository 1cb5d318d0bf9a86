"""C_mα and C_nβ about the c.g. over the envelope: the fits' own slopes at the reference
point, the c.g. transfer of an independent derivation, and the sign of each static margin."""

import math

import numpy as np
import pytest

from nsvctl.analysis.envelope import static_stability
from nsvctl.vehicles.winged_cone_aero import aero_coefficients


def coefficients(mach, alpha, beta, surfaces_deg):
    out = np.empty(6)
    return aero_coefficients(mach, np.degrees(alpha), beta, *surfaces_deg, 0.0, 0.0, 0.0, out)


@pytest.mark.parametrize("mach, altitude", [(7.0, 33.0), (8.29, 30.0), (15.0, 25.0)])
def test_the_derivatives_are_the_fits_slopes_plus_the_cg_transfer(mach, altitude):
    """Moments about a c.g. x aft: C_m,cg = C_m + (x / c̄) C_N with the normal-force
    coefficient C_N = C_L cos α + C_D sin α (β = 0), and C_n,cg = C_n + (x / b) C_Y,b with
    C_Y,b = C_Y cos β - C_D sin β: differentiated here from the fits alone, at each trim."""
    from nsvctl import WingedCone

    v = WingedCone()
    h = np.radians(0.05)
    for row in static_stability((0.0, 2.0), (mach,), (altitude,)):
        x, a, s = row["cg_aft"], np.radians(row["alpha_deg"]), row["surfaces_deg"]

        def cm(alpha):
            c = coefficients(mach, alpha, 0.0, s)
            return c[4] + x / v.cbar * (c[0] * np.cos(alpha) + c[1] * np.sin(alpha))

        def cn(beta):
            c = coefficients(mach, a, beta, s)
            return c[5] + x / v.b * (c[2] * np.cos(beta) - c[1] * np.sin(beta))

        assert row["Cm_alpha"] == pytest.approx((cm(a + h) - cm(a - h)) / (2 * h), rel=1e-4)
        assert row["Cn_beta"] == pytest.approx((cn(h) - cn(-h)) / (2 * h), rel=1e-4)
        assert row["pitch_stable"] == (row["Cm_alpha"] < 0)
        assert row["directionally_stable"] == (row["Cn_beta"] > 0)


def test_moving_the_cg_aft_takes_static_stability_away_in_both_axes():
    """The lift and the side force act ahead of an aft c.g.: C_mα rises and C_nβ falls at
    every point; the reference point is stable in pitch at Mach 8.29, 30 km."""
    rows = static_stability((0.0, 2.0), (7.0, 8.29, 12.0), (28.0, 33.0))
    ref, aft = rows[:6], rows[6:]
    assert all(
        b["Cm_alpha"] > a["Cm_alpha"] and b["Cn_beta"] < a["Cn_beta"] for a, b in zip(ref, aft)
    )
    assert ref[2]["pitch_stable"] and not aft[2]["pitch_stable"]  # Mach 8.29, 28 km


def test_a_point_without_trim_is_reported_not_raised():
    (row,) = static_stability((4.4668,), (6.0,), (33.0,))
    assert row["trim_error"].startswith("trim at Mach 6, 33 km: needs delta_RE")
    assert math.isnan(row["Cm_alpha"]) and row["pitch_stable"] is None
    with pytest.raises(ValueError, match=r"step_deg=0: must be > 0"):
        static_stability(step_deg=0)
