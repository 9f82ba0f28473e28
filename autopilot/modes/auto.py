"""AUTO: fly the stored mission (autopilot.navigator.MissionRunner). At its end, as ArduPlane:
RTL, saying "Mission complete, changing mode to RTL"; a NAV_RETURN_TO_LAUNCH item hands over to
RTL mode; a mission ending in a landing never completes (it lands and disarms). With no mission,
AUTO is taken and turns to RTL at once, as ArduPlane's."""
from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from ..mission import MISSION
from ..navigator import MISSION_COMPLETE_TEXT, MissionEvents, MissionRunner, NavOutput, NavState
from .base import NavigatedMode
from .rtl import Rtl

NO_MISSION_TEXT = "Aircraft in auto without a running mission"  # ModeAuto::update's words


class Auto(NavigatedMode):
    number = 10
    name = "AUTO"

    def enter(self, ap) -> None:
        """Go on with the mission where it was left (its current item afresh), or start it: a new
        mission, or one finished."""
        mission = ap.plans.get(MISSION)
        if ap.runner is None or ap.runner.items is not mission or ap.runner.finished:
            ap.runner = MissionRunner(ap.params, mission, ap.home, terrain=ap.terrain_at)
        else:
            ap.runner.resume()

    def on_arm(self, ap) -> None:
        ap.enter_mode(self.number)  # armed in AUTO: the mission starts (or goes on) from here

    def navigate(self, ap, st: NavState) -> NavOutput:
        if len(ap.runner.items) <= 1:
            # ArduPlane enters AUTO with no mission (AP_Mission starts and completes at once) and
            # its first update turns to RTL (ModeAuto::update), armed or not.
            ap.enter_mode(Rtl.number)
            ap.say(mavlink.MAV_SEVERITY_INFO, NO_MISSION_TEXT)
            return ap.flight_mode.navigate(ap, st)
        if not ap.armed:
            return super().navigate(ap, st)
        out, ev = ap.runner.update(st)
        self._apply(ap, ev)
        if ev.rtl or ev.finished:
            ap.enter_mode(Rtl.number)
            if ev.finished:
                ap.say(mavlink.MAV_SEVERITY_INFO, MISSION_COMPLETE_TEXT)
            return ap.flight_mode.navigate(ap, st)
        return out

    def _apply(self, ap, ev: MissionEvents) -> None:
        """What the mission's items asked of the vehicle, and what they said, in order."""
        for kind, *args in ev.actions:
            if kind == "say":
                ap.say(*args)
            elif kind == "speed":
                speed_type, speed, _throttle = args
                ap.change_speed(speed, speed_type)
            elif kind == "home":
                ap.set_home(args[0])
                ap.runner.home = ap.home
            elif kind == "fence":
                ap.enable_fence(args[0])
            elif kind == "payload":
                it = args[0]
                # AP_Mission goes on whatever the answer (a refusal says why, where ArduPilot does)
                ap.payload_command(it.command, [it.param1, it.param2, it.param3, it.param4],
                                   _e7(it.lat_deg), y=_e7(it.lon_deg), z=it.alt_m,
                                   frame=it.frame, mission=True)
        ap.reached.extend(ev.reached)


def _e7(deg: float) -> int:
    """An item's x or y as COMMAND_INT's integer (an unused NaN: 0)."""
    return round(deg * 1e7) if math.isfinite(deg) else 0
