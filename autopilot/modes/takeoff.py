"""TAKEOFF: the hand launch and the climb, wings level, to TKOFF_ALT on the heading it has."""
from __future__ import annotations

from ..navigator import NavState, TakeoffTask
from .base import NavigatedMode


class Takeoff(NavigatedMode):
    number = 13
    name = "TAKEOFF"

    def task(self, ap, st: NavState) -> TakeoffTask:
        return TakeoffTask(ap.params, ap.params["TKOFF_ALT"], st.yaw)
