"""The standard atmosphere: density and speed of sound against altitude.

The values come from the ``ambiance`` library (the ICAO Standard Atmosphere
1993, whose layers below 80 km geopotential height are those of the US
Standard Atmosphere 1976): a maintained implementation of the standard
atmosphere instead of a hand-copied table.  :func:`standard_atmosphere` calls
it directly; inside compiled simulations, where the altitude changes at every
step, :func:`atmosphere_at` interpolates the module-level table
(:data:`TABLE_H0`, :data:`TABLE_DH`, :data:`TABLE_LOG_RHO`,
:data:`TABLE_SOUND_SPEED`) built once from ambiance.

The table is uniform in geopotential height H = r h/(r + h) (r = 6 356 766 m,
ambiance's value), so that the layer boundaries (11, 20, 32, 47, 51, 71 km
geopotential) fall on nodes and the interpolation never straddles a kink.
Between nodes, ln ρ and a are smooth in H: with a 10 m spacing the log-linear
density and linear sound-speed interpolation stay within about 5e-8 relative
of ambiance (``tests/test_atmosphere.py`` checks 1e-7 over 0-81 km).
"""

import numpy as np
from ambiance import Atmosphere
from numba import njit

from ..engine.compiled import COMPILE

__all__ = [
    "standard_atmosphere",
    "atmosphere_at",
    "ALTITUDE_RANGE",
    "TABLE_H0",
    "TABLE_DH",
    "TABLE_LOG_RHO",
    "TABLE_SOUND_SPEED",
    "EARTH_RADIUS",
]

ALTITUDE_RANGE = (-5004.0, 81020.0)
"""Geometric altitudes (m) ambiance accepts."""
EARTH_RADIUS = 6_356_766.0
"""Earth radius (m) of the geometric-to-geopotential conversion, as ambiance uses."""
TABLE_H0, TABLE_DH = 0.0, 10.0
"""First node (geopotential height, m) and node spacing (m) of the table, which covers 0 to
80.01 km geopotential (0 to 81.03 km geometric)."""


def _interval_ends(H0, dH, n):
    """ln ρ and a at both ends of each of the table's ``n`` intervals, shape (n, 2).

    Each end is evaluated just inside its interval (1e-9 m), so both come from
    the layer the interval lies in: ambiance's tabulated base pressures make
    ρ jump by up to 4e-6 (relative) at the layer boundaries, and a value
    shared by two intervals would carry that jump into one of them.
    """
    H = H0 + dH * np.arange(n + 1)
    ends = np.stack([H[:-1] + 1e-9, H[1:] - 1e-9], axis=1).ravel()
    atm = Atmosphere(EARTH_RADIUS * ends / (EARTH_RADIUS - ends), check_bounds=False)
    return np.log(atm.density).reshape(n, 2), np.asarray(atm.speed_of_sound).reshape(n, 2)


TABLE_LOG_RHO, TABLE_SOUND_SPEED = _interval_ends(TABLE_H0, TABLE_DH, 8001)
"""ln ρ (ρ in kg/m³) and speed of sound (m/s) at the two ends of each interval of the table,
shape (8001, 2)."""


def standard_atmosphere(h):
    """Density and speed of sound of the standard atmosphere, from ambiance.

    Parameters
    ----------
    h : float or array_like
        Geometric altitude, m, within :data:`ALTITUDE_RANGE`.

    Returns
    -------
    rho : float or ndarray
        Density, kg/m³ (a float for a scalar ``h``).
    a : float or ndarray
        Speed of sound, m/s.

    Raises
    ------
    ValueError
        If an altitude is outside :data:`ALTITUDE_RANGE` or not finite.
    """
    h_arr = np.asarray(h, dtype=float)
    bad = ~((h_arr >= ALTITUDE_RANGE[0]) & (h_arr <= ALTITUDE_RANGE[1]))
    if bad.any():
        raise ValueError(
            f"altitude {h_arr[bad].flat[0]!r} m: the standard atmosphere (ambiance) "
            f"covers {ALTITUDE_RANGE[0]:g} m <= h <= {ALTITUDE_RANGE[1]:g} m"
        )
    atm = Atmosphere(h_arr.ravel())
    rho, a = atm.density.reshape(h_arr.shape), atm.speed_of_sound.reshape(h_arr.shape)
    if h_arr.ndim == 0:
        return float(rho), float(a)
    return rho, a


@njit(**COMPILE, inline="always")
def atmosphere_at(h, table_h0, table_dh, log_rho, sound_speed):
    """Density and speed of sound at geometric altitude ``h`` from a table.

    Log-linear interpolation of density and linear interpolation of the speed
    of sound in geopotential height, on a table such as this module's
    (:data:`TABLE_H0`, :data:`TABLE_DH`, :data:`TABLE_LOG_RHO`,
    :data:`TABLE_SOUND_SPEED`), passed in so that a compiled caller can close
    over them.

    Parameters
    ----------
    h : float
        Geometric altitude, m.
    table_h0, table_dh : float
        Geopotential height of the first node and node spacing, m.
    log_rho, sound_speed : ndarray, shape (n, 2)
        ln ρ (ρ in kg/m³) and speed of sound (m/s) at the two ends of each of
        the n intervals.

    Returns
    -------
    rho, a : float
        Density (kg/m³) and speed of sound (m/s); NaN outside the table.
    """
    x = (EARTH_RADIUS * h / (EARTH_RADIUS + h) - table_h0) / table_dh
    n = log_rho.shape[0]
    if not 0.0 <= x <= n:
        return np.nan, np.nan
    i = min(int(x), n - 1)
    f = x - i
    rho = np.exp(log_rho[i, 0] + f * (log_rho[i, 1] - log_rho[i, 0]))
    return rho, sound_speed[i, 0] + f * (sound_speed[i, 1] - sound_speed[i, 0])
