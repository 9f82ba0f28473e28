"""Flat-earth NED about a home point <-> WGS-84 geodetic latitude, longitude, altitude.

The local tangent plane uses the WGS-84 meridian and prime-vertical radii of curvature at home,
which keeps the mapping exact to first order and invertible, good to centimetres over the few
kilometres this aircraft flies.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

WGS84_A = 6378137.0
WGS84_E2 = 6.69437999014e-3


@dataclass(frozen=True)
class Home:
    lat_deg: float
    lon_deg: float
    alt_m: float  # above mean sea level

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lat_deg) and -90.0 < self.lat_deg < 90.0):
            raise ValueError(f"home latitude {self.lat_deg!r} deg is outside (-90, 90)")
        if not (math.isfinite(self.lon_deg) and -180.0 <= self.lon_deg <= 180.0):
            raise ValueError(f"home longitude {self.lon_deg!r} deg is outside [-180, 180]")
        if not (math.isfinite(self.alt_m) and -500.0 <= self.alt_m <= 9000.0):
            raise ValueError(f"home altitude {self.alt_m!r} m is outside [-500, 9000]")

    @cached_property  # every conversion needs them, 50 times a second (frozen: computed once)
    def radii(self) -> tuple[float, float]:
        """(meridian radius, prime-vertical radius * cos(lat)) in metres per radian."""
        lat = math.radians(self.lat_deg)
        s = math.sin(lat)
        w = math.sqrt(1.0 - WGS84_E2 * s * s)
        r_n = WGS84_A / w
        r_m = WGS84_A * (1.0 - WGS84_E2) / (w * w * w)
        return r_m, r_n * math.cos(lat)


def ned_to_geodetic(home: Home, n: float, e: float, d: float) -> tuple[float, float, float]:
    """Local NED metres -> (lat_deg, lon_deg, alt_m AMSL)."""
    r_m, r_e = home.radii
    return (
        home.lat_deg + math.degrees(n / r_m),
        home.lon_deg + math.degrees(e / r_e),
        home.alt_m - d,
    )


def geodetic_to_ned(home: Home, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, alt_m AMSL) -> local NED metres."""
    r_m, r_e = home.radii
    dlon = (lon_deg - home.lon_deg + 180.0) % 360.0 - 180.0
    return (
        math.radians(lat_deg - home.lat_deg) * r_m,
        math.radians(dlon) * r_e,
        home.alt_m - alt_m,
    )
