"""The winged-cone Mach >= 4 aerodynamic kernels (nsvctl.vehicles.winged_cone_aero) against the
public source: ``tests/data/ghv_open_high_speed.csv`` holds values computed from
blueWALL-E/GHV_open ``GHV_model/Aerodynamic_coefficients.m`` (function
``high_speed``) by ``tests/data/make_ghv_reference.py``, which translates the
MATLAB mechanically and does not use nsvctl."""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from nsvctl.vehicles.winged_cone_aero import (
    ALPHA_RANGE_DEG,
    MACH_RANGE,
    aero_coefficients,
    check_envelope,
    in_envelope,
    surface_increments,
    surface_moment_slopes,
)

DATA = Path(__file__).with_name("data")
REFERENCE = pd.read_csv(DATA / "ghv_open_high_speed.csv", comment="#")
TOTALS = ["C_L", "C_D", "C_Y", "C_l", "C_m", "C_n"]
#: Agreement with the source: to rounding (relative 1e-12, or absolute 1e-14 for
#: coefficients that nearly cancel).
RTOL, ATOL = 1e-12, 1e-14


def coefficients(row, d_re=None, d_le=None, d_r=None):
    """Our six coefficients at a reference row (deflections overridable)."""
    out = np.empty(6)
    return aero_coefficients(
        row.mach,
        row.alpha_deg,
        row.beta,
        row.d_re if d_re is None else d_re,
        row.d_le if d_le is None else d_le,
        row.d_r if d_r is None else d_r,
        row.p_hat,
        row.q_hat,
        row.r_hat,
        out,
    )


def test_reference_points_cover_the_envelope():
    assert len(REFERENCE) >= 20
    assert REFERENCE.mach.min() == MACH_RANGE[0] and REFERENCE.mach.max() == MACH_RANGE[1]
    assert REFERENCE.alpha_deg.min() == 0.0 and REFERENCE.alpha_deg.max() == 12.0
    for surface in ("d_re", "d_le", "d_r"):
        assert REFERENCE[surface].min() <= -15 and REFERENCE[surface].max() >= 15
    assert (REFERENCE.beta != 0).sum() >= 20 and (REFERENCE.p_hat != 0).sum() >= 20


@pytest.mark.parametrize("i", range(len(REFERENCE)))
def test_coefficients_match_ghv_open(i):
    row = REFERENCE.iloc[i]
    np.testing.assert_allclose(coefficients(row), row[TOTALS].to_numpy(float), rtol=RTOL, atol=ATOL)


@pytest.mark.parametrize("i", range(len(REFERENCE)))
def test_surface_increments_are_the_source_total_minus_its_clean_part(i):
    row = REFERENCE.iloc[i]
    ours = surface_increments(row.mach, row.alpha_deg, row.d_re, row.d_le, row.d_r, np.empty(6))
    source = row[TOTALS].to_numpy(float) - row[[t + "_clean" for t in TOTALS]].to_numpy(float)
    np.testing.assert_allclose(ours, source, rtol=1e-9, atol=ATOL)
    clean = coefficients(row, 0.0, 0.0, 0.0)
    np.testing.assert_allclose(clean + ours, coefficients(row), rtol=RTOL, atol=ATOL)


def test_surface_polynomials_constant_terms_stay_in_the_clean_part():
    # Cll_RE(0) = 3.57e-4 - ... is not a control effect: zero deflections give zero increments.
    out = surface_increments(8.0, 5.0, 0.0, 0.0, 0.0, np.full(6, np.nan))
    assert np.all(out == 0.0)


@pytest.mark.parametrize("i", range(0, len(REFERENCE), 3))
def test_surface_moment_slopes_match_central_differences(i):
    row = REFERENCE.iloc[i]
    slopes = surface_moment_slopes(
        row.mach, row.alpha_deg, row.d_re, row.d_le, row.d_r, np.empty((3, 3))
    )
    h = 1e-3  # deg; truncation error of the central difference ~1e-11, rounding ~1e-13
    base = np.array([row.d_re, row.d_le, row.d_r])
    for j in range(3):
        step = np.zeros(3)
        step[j] = h
        plus, minus = coefficients(row, *(base + step)), coefficients(row, *(base - step))
        np.testing.assert_allclose(
            slopes[:, j], (plus[3:] - minus[3:]) / (2 * h), rtol=1e-6, atol=1e-10
        )


def test_symmetric_elevons_give_no_lateral_coefficients():
    # β = 0, zero rates, rudder 0, δ_RE = δ_LE: C_Y, C_l, C_n vanish but for the
    # fits' constant artefacts (CY_RUD, Cll_RUD, Cn_RUD at 0 deg: below 1e-17).
    out = np.empty(6)
    for mach in (4.0, 8.286, 15.0, 24.0):
        for alpha in (0.0, 5.0, 12.0):
            for d in (-20.0, 0.0, 7.5, 20.0):
                aero_coefficients(mach, alpha, 0.0, d, d, 0.0, 0.0, 0.0, 0.0, out)
                assert np.all(np.abs(out[2:4]) < 1e-16) and abs(out[5]) < 1e-16
    # a differential deflection does roll the vehicle (the check above can fail)
    aero_coefficients(8.0, 5.0, 0.0, 10.0, -10.0, 0.0, 0.0, 0.0, 0.0, out)
    assert abs(out[3]) > 1e-3


def test_check_values_at_the_operating_point():
    # Mach 8.286 (V = 2500 m/s at 30 km), β = 0, δ = 0, rates 0: the source's values
    rows = REFERENCE[(REFERENCE.mach == 8.286) & (REFERENCE.d_re == 0) & (REFERENCE.beta == 0)]
    assert sorted(rows.alpha_deg) == [2.0, 5.0, 10.0]
    assert np.all(np.diff(rows.sort_values("alpha_deg").C_L) > 0)
    for row in rows.itertuples():
        np.testing.assert_allclose(
            coefficients(row), [getattr(row, t) for t in TOTALS], rtol=RTOL, atol=ATOL
        )


@pytest.mark.parametrize(
    "mach, alpha, inside",
    [
        (4.0, 0.0, True),
        (24.0, 12.0, True),
        (8.286, 5.0, True),
        (3.999, 5.0, False),
        (24.001, 5.0, False),
        (8.0, -0.001, False),
        (8.0, 12.001, False),
        (math.nan, 5.0, False),
        (8.0, math.nan, False),
    ],
)
def test_envelope(mach, alpha, inside):
    assert in_envelope(mach, alpha) is inside
    if inside:
        check_envelope(mach, alpha)
    else:
        with pytest.raises(ValueError):
            check_envelope(mach, alpha)


def test_check_envelope_messages_name_the_value_and_the_rule():
    with pytest.raises(
        ValueError,
        match=r"^Mach=3.2: the winged-cone fits are valid for "
        r"4 <= Mach <= 24$",
    ):
        check_envelope(3.2, 5.0)
    with pytest.raises(ValueError, match=r"^trim: alpha=13 deg: .* 0 <= alpha <= 12 deg$"):
        check_envelope(8.0, 13.0, where="trim")
    assert ALPHA_RANGE_DEG == (0.0, 12.0) and MACH_RANGE == (4.0, 24.0)


def _reference_script():
    spec = importlib.util.spec_from_file_location(
        "make_ghv_reference", DATA / "make_ghv_reference.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_reference_script_translates_matlab():
    # continuations, comments, element-wise operators, ^ before unary minus, "=- (" as the source writes
    text = """function C = low_speed(LE, RE, RUD, M, ALPHA, BETA, p, q, r, v, b, c)
    C = 1;
end
function C = high_speed(LE, RE, RUD, M, ALPHA, BETA, p, q, r, v, b, c) % M > 4
    C = zeros(6, 1);
    X = -2.0E-01 ... comment after the continuation
        -3.0e-001 * ALPHA .^ 2 ... 
        +(ALPHA .* M) * RE; % a comment
    Y =- (X + 1);
    C = [-X, Y, -M ^ 2, p .* b / (2 * v), q, r];
end
"""
    script = _reference_script()
    env = script.evaluate(
        script.high_speed_statements(text), 2.0, 3.0, 0.0, 4.0, 0.0, 0.0, 1.0, 5.0, 6.0, 10.0
    )
    x = -0.2 - 0.3 * 9.0 + 6.0 * 4.0
    assert env["X"] == x and env["Y"] == -(x + 1)
    assert env["C_D"] == x and env["C_L"] == 4.0 and env["C_Y"] == -(x + 1)
    assert env["C_l"] == 18.29 / 20.0
