"""GUIDED: fly to the point a ground station sends (MAVLink's guided goto), then orbit it."""
from __future__ import annotations

import math

from uavmath.geodesy import geodetic_to_ned

from ..navigator import GotoTask
from .base import NavigatedMode

MAX_RANGE_M = 50_000.0  # a guided point further from home than this is taken for a mistake


class Guided(NavigatedMode):
    number = 15
    name = "GUIDED"

    def goto(self, ap, lat: float, lon: float, alt_rel: float) -> tuple[bool, str]:
        """Switch to GUIDED flying to (lat, lon) at alt_rel above home: (accepted, reason)."""
        if ap.state is None or ap.home is None:
            return False, "no position estimate"
        if not (math.isfinite(lat) and math.isfinite(lon) and math.isfinite(alt_rel)
                and -90 <= lat <= 90 and -180 <= lon <= 180):
            return False, f"guided point refused: {lat}, {lon}, {alt_rel}"
        point = geodetic_to_ned(ap.home, lat, lon, ap.home.alt_m + alt_rel)
        if math.hypot(point[0], point[1]) > MAX_RANGE_M:
            return False, f"guided point more than {MAX_RANGE_M / 1000:g} km from home"
        ap.enter_mode(self.number)
        ap.task = GotoTask(ap.params, ap.state.pos, point, ap.params["WP_LOITER_RAD"])
        return True, "guided"
