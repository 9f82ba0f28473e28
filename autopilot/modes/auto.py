"""AUTO: fly the stored mission (autopilot.navigator.MissionRunner); at its end, LOITER there."""
from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from ..mission import MISSION
from ..navigator import MissionRunner, NavOutput, NavState
from .base import NavigatedMode
from .loiter import Loiter


class Auto(NavigatedMode):
    number = 10
    name = "AUTO"

    def refusal(self, ap) -> str | None:
        if (why := super().refusal(ap)) is not None:
            return why
        return "AUTO: no mission stored" if len(ap.plans.get(MISSION)) <= 1 else None

    def arming_problem(self, ap) -> str | None:
        return "AUTO with no mission" if len(ap.plans.get(MISSION)) <= 1 else None

    def enter(self, ap) -> None:
        """Go on with the mission where it was left (its current item afresh), or start it: a new
        mission, or one finished."""
        mission = ap.plans.get(MISSION)
        if ap.runner is None or ap.runner.items is not mission or ap.runner.finished:
            ap.runner = MissionRunner(ap.params, mission, ap.home)
        else:
            ap.runner.task = None

    def on_arm(self, ap) -> None:
        ap.enter_mode(self.number)  # armed in AUTO: the mission starts (or goes on) from here

    def navigate(self, ap, st: NavState) -> NavOutput:
        if ap.runner is None or not ap.armed:
            return super().navigate(ap, st)
        out, ev = ap.runner.update(st)
        for text in ev.messages:
            ap.say(mavlink.MAV_SEVERITY_INFO, text)
        for seq in ev.reached:
            ap.reached.append(seq)
            ap.say(mavlink.MAV_SEVERITY_INFO, f"Reached waypoint #{seq}")
        if ev.speed is not None:
            ap.airspeed_target = ev.speed
        if ev.home_changed is not None:
            ap.set_home(ev.home_changed)
            ap.runner.home = ap.home
        if ev.finished and not ev.landed:
            ap.say(mavlink.MAV_SEVERITY_INFO, "Mission complete: loitering")
            ap.enter_mode(Loiter.number)
            return ap.flight_mode.navigate(ap, st)
        return out
