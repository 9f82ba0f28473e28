"""RTL: fly to the nearest rally point, or home, at RTL_ALTITUDE and orbit it."""
from __future__ import annotations

from uavmath.vectors import Vec3

from ..fence import nearest_rally, rally_points
from ..mission import RALLY
from ..navigator import GotoTask, NavState
from .base import NavigatedMode


class Rtl(NavigatedMode):
    number = 11
    name = "RTL"

    def task(self, ap, st: NavState) -> GotoTask:
        return GotoTask(ap.params, st.pos, self.point(ap, st), ap.params["WP_LOITER_RAD"])

    def point(self, ap, st: NavState) -> Vec3:
        alt = ap.params["RTL_ALTITUDE"]
        rally = ap.plans.get(RALLY)
        pts = rally_points(rally, ap.home) if rally else []
        n, e, _ = nearest_rally(st.pos, pts) if pts else (0.0, 0.0, 0.0)
        return (n, e, -alt)
