"""The standard atmosphere (nsvctl.vehicles.atmosphere) against the ambiance library."""

import numpy as np
import pytest
from ambiance import Atmosphere

from nsvctl.vehicles.atmosphere import (
    ALTITUDE_RANGE,
    TABLE_DH,
    TABLE_H0,
    TABLE_LOG_RHO,
    TABLE_SOUND_SPEED,
    atmosphere_at,
    standard_atmosphere,
)

TABLE = (TABLE_H0, TABLE_DH, TABLE_LOG_RHO, TABLE_SOUND_SPEED)


def test_the_projects_pinned_values_at_30_km():
    rho, a = standard_atmosphere(30e3)
    assert isinstance(rho, float) and isinstance(a, float)
    assert rho == pytest.approx(0.018410, abs=5e-7) and a == pytest.approx(301.71, abs=5e-3)
    rho_t, a_t = atmosphere_at(30e3, *TABLE)
    assert rho_t == pytest.approx(rho, rel=1e-7) and a_t == pytest.approx(a, rel=1e-7)


def test_table_interpolation_matches_ambiance():
    # 400 random altitudes over the table's whole range, plus the layer boundaries
    # (geopotential 11, 20, 32, 47, 51, 71 km), where ambiance's density jumps by ~1e-6
    boundaries = np.array([11e3, 20e3, 32e3, 47e3, 51e3, 71e3])
    r = 6_356_766.0
    geometric = r * boundaries / (r - boundaries)
    h = np.concatenate(
        [
            np.random.default_rng(7).uniform(0.0, ALTITUDE_RANGE[1], 400),
            geometric - 0.5,
            geometric + 0.5,
            [0.0, ALTITUDE_RANGE[1]],
        ]
    )
    table = np.array([atmosphere_at(x, *TABLE) for x in h])
    exact = Atmosphere(h)
    np.testing.assert_allclose(table[:, 0], exact.density, rtol=1e-7)
    np.testing.assert_allclose(table[:, 1], exact.speed_of_sound, rtol=1e-7)


def test_table_gives_nan_outside_its_range():
    assert np.isnan(atmosphere_at(-1.0, *TABLE)).all()
    assert np.isnan(atmosphere_at(ALTITUDE_RANGE[1] + 20.0, *TABLE)).all()


def test_standard_atmosphere_arrays_and_range():
    rho, a = standard_atmosphere([[0.0, 11e3], [30e3, 80e3]])
    assert rho.shape == a.shape == (2, 2) and rho[0, 0] == pytest.approx(1.225, rel=1e-6)
    for bad in (-6e3, 81.1e3, float("nan")):
        with pytest.raises(ValueError, match="standard atmosphere .*-5004 m <= h <= 81020 m"):
            standard_atmosphere(bad)
