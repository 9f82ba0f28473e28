"""The earth's magnetic field the compass is fused against, from the vehicle's position.

ArduPilot looks declination and inclination up in a table of the World Magnetic Model
(AP_Declination). Here the model is IGRF-13's centred dipole at 2020 (geomagnetic north pole
80.65 N 72.68 W, equatorial field 29.40 uT): within a few degrees of the real field at mid
latitudes, and the field the simulated magnetometer measures.
"""
from __future__ import annotations

import math

POLE_LAT_DEG, POLE_LON_DEG, B0_T = 80.65, -72.68, 29.40e-6


def dipole_field_ned(lat_deg: float, lon_deg: float) -> tuple[float, float, float]:
    """The dipole's field (tesla) in the local north, east, down axes at (lat, lon) on the surface."""
    def ecef_unit(lat: float, lon: float) -> tuple[float, float, float]:
        la, lo = math.radians(lat), math.radians(lon)
        return math.cos(la) * math.cos(lo), math.cos(la) * math.sin(lo), math.sin(la)
    m = ecef_unit(POLE_LAT_DEG, POLE_LON_DEG)
    r = ecef_unit(lat_deg, lon_deg)
    dot = sum(a * b for a, b in zip(m, r))
    b = [-B0_T * (3.0 * dot * ri - mi) for ri, mi in zip(r, m)]   # B = B0 (3 (m.r) r - m), sign: north pole
    la, lo = math.radians(lat_deg), math.radians(lon_deg)
    axes = ((-math.sin(la) * math.cos(lo), -math.sin(la) * math.sin(lo), math.cos(la)),
            (-math.sin(lo), math.cos(lo), 0.0),
            (-math.cos(la) * math.cos(lo), -math.cos(la) * math.sin(lo), -math.sin(la)))
    return tuple(sum(bi * ui for bi, ui in zip(b, u)) for u in axes)
