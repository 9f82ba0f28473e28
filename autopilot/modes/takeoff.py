"""TAKEOFF: as ArduPlane's mode_takeoff, the hand launch and the climb, wings level, to
TKOFF_ALT on the course it has, then a loiter TKOFF_DIST ahead (autopilot.navigator
TakeoffModeTask); entered in flight, it loiters there or climbs to TKOFF_ALT first."""
from __future__ import annotations

from ..navigator import NavState, TakeoffModeTask
from .base import NavigatedMode


class Takeoff(NavigatedMode):
    number = 13
    name = "TAKEOFF"

    def task(self, ap, st: NavState) -> TakeoffModeTask:
        return TakeoffModeTask(ap.params, ap.params["TKOFF_ALT"], st)
