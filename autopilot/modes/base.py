"""What a flight mode is, as ArduPlane's `Mode` class: its number, what it does on entry, what it
navigates at the navigation rate and how it turns that, or the sticks, into surface commands.

Modes hold no state of their own: what a mode flies lives on the vehicle (`ap.task`, and the
mission runner `ap.runner`), so one instance of each serves every vehicle. The methods take the
vehicle (`ap`, an `autopilot.vehicle.Autopilot`) as ArduPlane's modes reach `plane`.
"""
from __future__ import annotations

import math

from ..navigator import NavOutput, NavState, Task

# A mode's output, the surfaces before the elevon mixing: (elevator rad, + nose down; aileron rad,
# + roll right; throttle 0..1; launch: ask the simulator's thrower to launch). Plain tuples, not
# NamedTuples: this and the demand are made every control step.
Commands = tuple[float, float, float, bool]
# What the attitude loops are to hold: (roll rad, pitch rad, throttle 0..1, launch).
AttitudeDemand = tuple[float, float, float, bool]


class Mode:
    number: int                  # ArduPlane's custom_mode
    name: str
    needs_position = False       # the others fly on attitude alone

    @property
    def long_name(self) -> str:
        """ArduPlane's Mode::name(), as its failsafe messages say it ("FLY_BY_WIRE_A")."""
        return self.name

    def refusal(self, ap) -> str | None:
        """Why a ground station may not switch to this mode now (None: it may)."""
        if self.needs_position and (ap.state is None or ap.home is None):
            return f"{self.name} needs a position estimate"
        return None

    def arming_problem(self, ap) -> str | None:
        """Why the vehicle may not arm in this mode (None: it may)."""
        return None

    def enter(self, ap) -> None:
        """Set up what the mode flies; the vehicle has reset the controllers and cleared ap.task."""

    def on_arm(self, ap) -> None:
        """Called when the vehicle arms in this mode."""

    def navigate(self, ap, st: NavState) -> NavOutput:
        """At the navigation rate: what to fly now (the task's output, or hold this altitude),
        passing on what the task said."""
        if ap.task is not None:
            out = ap.task.update(st)
            for severity, text in ap.task.drain_said():
                ap.say(severity, text)
            return out
        return NavOutput(altitude=st.altitude)

    def demand(self, ap, st: NavState, out: NavOutput, guidance, dt: float) -> AttitudeDemand:
        """At the control rate: the attitude and throttle to hold."""
        raise NotImplementedError

    def fly(self, ap, st: NavState, out: NavOutput, guidance, dt: float) -> Commands:
        """At the control rate: the surfaces (here, the attitude loops holding the demand)."""
        roll, pitch, throttle, launch = self.demand(ap, st, out, guidance, dt)
        if throttle == 0.0 and abs(st.altitude) < 5.0 and abs(st.climb_rate) < 0.5 and st.groundspeed < 3.0:
            ap.control.hold_attitude_integrators()   # low, still, no throttle: ArduPlane's stabilize()
        elevator, aileron = ap.control.attitude(dt, st.roll, st.pitch, st.p, st.q, st.r, st.airspeed,
                                                roll, pitch)
        ap.telemetry.nav_roll, ap.telemetry.nav_pitch = roll, pitch
        return elevator, aileron, throttle, launch


class StickMode(Mode):
    """The pilot's sticks command bank and pitch (full stick: the limits) and the throttle."""

    def demand(self, ap, st: NavState, out: NavOutput, guidance, dt: float) -> AttitudeDemand:
        p = ap.params
        r, pi, thr, _ = ap.stick
        roll_cmd = r * p.si("ROLL_LIMIT_DEG")
        pitch_cmd = pi * (p.si("PTCH_LIM_MAX_DEG") if pi > 0 else -p.si("PTCH_LIM_MIN_DEG"))
        return roll_cmd, pitch_cmd, thr, False


class NavigatedMode(Mode):
    """Flies its navigation output: the path follower's course, or the task's own bank, pitch and
    throttle where it holds them, through the course, altitude and airspeed loops."""
    needs_position = True

    def enter(self, ap) -> None:
        # Entered before a position is known (a failsafe), there is no task: wings level at the
        # altitude it has.
        if ap.state is not None and ap.home is not None:
            ap.task = self.task(ap, ap.state)

    def task(self, ap, st: NavState) -> Task | None:
        """What the mode flies from where it was entered."""
        return None

    def demand(self, ap, st: NavState, out: NavOutput, guidance, dt: float) -> AttitudeDemand:
        p, c = ap.params, ap.control
        cruise = ap.airspeed_target or p["AIRSPEED_CRUISE"]
        airspeed_cmd = out.airspeed or cruise
        if out.roll is not None:
            roll_cmd = out.roll
        elif guidance is not None:
            roll_cmd = c.course_to_roll(dt, guidance.course_rad, st.course, guidance.roll_ff_rad)
        else:
            roll_cmd = 0.0
        airspeed_cmd = max(airspeed_cmd, c.airspeed_floor(roll_cmd, st.airspeed))
        if out.altitude is None:
            out.altitude = st.altitude
        if out.pitch is not None:
            pitch_cmd = out.pitch
        elif out.climb_pitch_min is not None:
            pitch_cmd = c.takeoff_pitch(st.airspeed, cruise, out.climb_pitch_min, roll_cmd - st.roll)
        else:
            pitch_cmd = c.altitude_to_pitch(dt, out.altitude, st.altitude, st.climb_rate, st.airspeed)
            if out.pitch_min is not None:
                pitch_cmd = max(pitch_cmd, out.pitch_min)
        if out.throttle is not None:
            throttle = out.throttle
        elif ap.throttle_held(st):
            throttle = 0.0  # on the ground and not launched: nothing flies it (ArduPlane sits too)
        else:
            throttle = c.airspeed_to_throttle(dt, airspeed_cmd, st.airspeed)
        tel = ap.telemetry
        tel.target_altitude, tel.target_airspeed = out.altitude, airspeed_cmd
        tel.alt_error, tel.aspd_error = out.altitude - st.altitude, airspeed_cmd - st.airspeed
        if out.target is not None:
            tel.wp_dist = math.hypot(out.target[0] - st.pos[0], out.target[1] - st.pos[1])
            tel.target_bearing = math.atan2(out.target[1] - st.pos[1], out.target[0] - st.pos[0])
        return roll_cmd, pitch_cmd, throttle, out.launch
