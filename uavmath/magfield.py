"""The earth's magnetic field at a place: IGRF-13's centred dipole at 2020.

The simulated magnetometer measures it (sitl/sensors.py) and the EKF fuses the compass against it
(autopilot/estimation/ekf): within a few degrees of the real field's inclination and declination
at mid latitudes. ArduPilot looks them up in a table of the World Magnetic Model (AP_Declination).
"""
from __future__ import annotations

import math

# Centred dipole of IGRF-13 at 2020: geomagnetic north pole (deg) and field at the equator (T).
POLE_LAT_DEG, POLE_LON_DEG, B0_T = 80.65, -72.68, 29.40e-6


def _ecef_unit(lat_deg: float, lon_deg: float) -> tuple[float, float, float]:
    la, lo = math.radians(lat_deg), math.radians(lon_deg)
    return math.cos(la) * math.cos(lo), math.cos(la) * math.sin(lo), math.sin(la)


def dipole_field_ned(lat_deg: float, lon_deg: float) -> tuple[float, float, float]:
    """The dipole's field (tesla) in the local north, east, down axes at (lat, lon) on the surface."""
    m = _ecef_unit(POLE_LAT_DEG, POLE_LON_DEG)
    r = _ecef_unit(lat_deg, lon_deg)
    dot = sum(a * b for a, b in zip(m, r))
    b = [-B0_T * (3.0 * dot * ri - mi) for ri, mi in zip(r, m)]  # B = B0 (3 (m.r) r - m), sign: north pole
    la, lo = math.radians(lat_deg), math.radians(lon_deg)
    n = (-math.sin(la) * math.cos(lo), -math.sin(la) * math.sin(lo), math.cos(la))
    e = (-math.sin(lo), math.cos(lo), 0.0)
    d = (-math.cos(la) * math.cos(lo), -math.cos(la) * math.sin(lo), -math.sin(la))
    return tuple(sum(bi * ui for bi, ui in zip(b, u)) for u in (n, e, d))
