"""RTL: fly to the nearest rally point, or home, at RTL_ALTITUDE and orbit it; with RTL_AUTOLAND,
land by the mission's DO_LAND_START sequence as ArduPlane's ModeRTL::navigate does."""
from __future__ import annotations

from uavmath.vectors import Vec3

from ..fence import nearest_rally, rally_points
from ..mission import RALLY
from ..navigator import GotoTask, NavOutput, NavState
from .base import NavigatedMode

AUTOLAND_ALT_ERROR_M = 10.0   # ModeRTL: "labs(altitude_error_cm) < 1000" before RTL_AUTOLAND 1 lands


class RtlTask(GotoTask):
    """The return, and whether RTL_AUTOLAND has looked for a landing (auto_state.checked_for_autoland)."""
    checked_for_autoland = False


class Rtl(NavigatedMode):
    number = 11
    name = "RTL"

    def task(self, ap, st: NavState) -> GotoTask:
        return RtlTask(ap.params, st.pos, self.point(ap, st), ap.params["WP_LOITER_RAD"])

    def point(self, ap, st: NavState) -> Vec3:
        alt = ap.params["RTL_ALTITUDE"]
        rally = ap.plans.get(RALLY)
        pts = rally_points(rally, ap.home) if rally else []
        n, e, _ = nearest_rally(st.pos, pts) if pts else (0.0, 0.0, 0.0)
        return (n, e, -alt)

    def navigate(self, ap, st: NavState) -> NavOutput:
        """RTL_AUTOLAND 2: at once, 1: once at the loiter point within 10 m of its altitude, go to
        the mission's landing sequence in AUTO ("Landing sequence start"); with none, "Unable to
        start landing sequence" and RTL loiters on. Looked for once per RTL, as ArduPlane does."""
        t, how = ap.task, ap.params["RTL_AUTOLAND"]
        if how and isinstance(t, RtlTask) and not t.checked_for_autoland:
            if how == 2 or (t.leg is None and abs(st.altitude + t.point[2]) < AUTOLAND_ALT_ERROR_M):
                t.checked_for_autoland = True
                if ap.start_landing_sequence()[0]:
                    return ap.flight_mode.navigate(ap, st)
        return super().navigate(ap, st)
