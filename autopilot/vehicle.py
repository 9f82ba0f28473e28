"""The autopilot core: arming, mode changes, failsafes and the schedule, as pure logic.

`Autopilot.step(state, t)` takes the vehicle state and the simulator time and returns the
actuator commands; commands from ground stations are methods returning (accepted, reason).
Everything a ground station sees (mode, armed, mission progress, events for STATUSTEXT) is
readable state. No sockets, no clock: the MAVLink services and the HIL link drive it. What each
mode does (on entry, at the navigation rate, at the control rate) is its class in
`autopilot.modes`; the vehicle runs the current one and mixes its elevator and aileron onto
output channels 1 and 2 as SERVO1_FUNCTION and SERVO2_FUNCTION say (control/mixer.py).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from uavmath.geodesy import Home, geodetic_to_ned, ned_to_geodetic
from uavmath.terrain import TerrainError, TerrainModel as Terrain
from uavmath.surfaces import mix_normalised

from . import modes as M
from .control.from_params import gains_from, limits_from, retune
from .control.mixer import output_layout
from .control.stability import StabilityController
from .fence import Fence, fence_message
from .guidance.follower import PathFollower, cross_track_error
from .mission import FENCE, MISSION, RALLY, MissionItem, PlanStore
from .modes.base import Mode
from .navigator import LandTask, MissionRunner, NavOutput, NavState, at_rest, on_ground
from .params import (ARMING_CHECK_ALL, ARMING_CHECK_BATTERY, ARMING_CHECK_INS, ARMING_CHECK_PARAMETERS,
                     ARMING_CHECK_RC, Params)
from .payload import Payload
from .rc_input import RcInput
from . import terrain_prefetch

# What the vehicle says when a failsafe acts, ArduPlane's words (AP_BattMonitor, Plane's events.cpp,
# AC_Fence): tools that follow a flight from its STATUSTEXTs key on these.
FAILSAFE_PREFIXES = {"Battery 1 is low": "battery low", "Battery 1 is critical": "battery critical",
                     "GCS Failsafe On": "gcs lost", "RC Short Failsafe On": "rc short",
                     "RC Short Failsafe:": "rc short", "RC Long Failsafe On": "rc long"}
FENCE_BREACH_SUFFIXES = (" fence breached", " fences breached")
# Said when a landing has ended and the vehicle disarms itself (Plane::disarm_if_autoland_complete).
LANDED_TEXT = "Auto disarmed"
# ArduPlane's new_airspeed_cm = -1: DO_CHANGE_SPEED's "back to AIRSPEED_CRUISE"
SPEED_CRUISE = -2.0
# Said once for each stored mission with items in the terrain frame when there is no terrain data
# (no --terrain, or TERRAIN_ENABLE 0): they are flown as heights above level ground at home's altitude.
TERRAIN_TEXT = "Terrain: none loaded, level ground at home alt"


def failsafe_kind(text: str) -> str | None:
    """Which failsafe a STATUSTEXT reports ("battery low", "gcs lost", "fence breach"), or None."""
    for prefix, kind in FAILSAFE_PREFIXES.items():
        if text.startswith(prefix):
            return kind
    return "fence breach" if text.endswith(FENCE_BREACH_SUFFIXES) else None


# Navigation (the mission, the task, path following) and the failsafe checks run at 10 Hz, the
# stabilising loops every step (50 Hz): ArduPlane's schedule (navigate and the failsafe checks at
# 10 Hz, stabilize in its 50 Hz fast loop). A command that changes what is flown re-plans at once.
NAV_PERIOD_S = 0.1


@dataclass(frozen=True)
class Battery:
    voltage: float = 0.0
    current: float = 0.0
    consumed_mah: float = 0.0
    remaining: float = 1.0  # 0..1


class Actuators(NamedTuple):
    servo1: float    # output channel 1, -1..1 of travel (+ trailing edge down): SERVO1_FUNCTION's
    servo2: float    # output channel 2: SERVO2_FUNCTION's
    throttle: float  # 0..1
    launch: bool     # ask the simulator's thrower to launch

    def pwm(self, params, payload=None) -> tuple[int, ...]:
        """Output channels 1-16 in microseconds, as SERVO_OUTPUT_RAW and the log's RCOU report
        them, from this one place: 1 and 2 the SERVOn_FUNCTION surfaces (0, no pulse, when
        Disabled), 3 unused, 4 the throttle (the channels of HIL_ACTUATOR_CONTROLS); what a
        DO_SET_SERVO or DO_REPEAT_SERVO set (`payload`: the vehicle's servo_relay.ServoRelay)
        on a channel nothing else drives; 0 on the channels never set."""
        def surface(v: float, function: float) -> int:
            return int(1500 + 500 * max(-1.0, min(1.0, v))) if function else 0
        own = (surface(self.servo1, params["SERVO1_FUNCTION"]), surface(self.servo2, params["SERVO2_FUNCTION"]),
               0, int(1000 + 1000 * self.throttle)) + (0,) * 12
        if payload is None or not payload.pwm:
            return own
        return tuple(payload.output(ch, v) for ch, v in enumerate(own, start=1))


@dataclass
class Telemetry:
    """What NAV_CONTROLLER_OUTPUT and friends report."""
    nav_roll: float = 0.0
    nav_pitch: float = 0.0
    nav_bearing: float = 0.0
    target_bearing: float = 0.0
    wp_dist: float = 0.0
    alt_error: float = 0.0
    aspd_error: float = 0.0
    xtrack_error: float = 0.0
    target_altitude: float = 0.0
    target_airspeed: float = 0.0


class Autopilot:
    def __init__(self, params: Params | None = None, plans: PlanStore | None = None,
                 terrain: Terrain | None = None) -> None:
        self.params = params or Params()
        self.plans = plans or PlanStore()
        self.terrain = terrain                    # the terrain data (uavmath.terrain); None: none
        self.terrain_prefetch = terrain_prefetch.TerrainPrefetch()  # the mission's and rally points'
        self.home: Home | None = None
        self.mode = M.MANUAL
        self.armed = False
        self.state: NavState | None = None
        self.dcm = None   # the second estimator (estimation.DcmAhrs, AHRS2's), when the HIL link runs one
        self.ekf = None   # the EKF (estimation.EkfEstimator) when it gives the state (hil.py sets it); None: the truth
        self.state_time: float | None = None   # sim time of the last state
        self.battery = Battery()
        self.battery_time: float | None = None
        self.events: list[tuple[int, str]] = []  # (MAV_SEVERITY, text) for STATUSTEXT
        self.reached: list[int] = []             # MISSION_ITEM_REACHED to send
        self.telemetry = Telemetry()
        self.runner: MissionRunner | None = None  # AUTO's mission, kept across mode changes
        self.task = None                          # what the other navigated modes fly
        self.stick = (0.0, 0.0, 0.0, 0.0)        # roll, pitch, throttle (0..1), yaw; -1..1
        self.stick_time: float | None = None
        self.airspeed_target: float | None = None  # DO_CHANGE_SPEED override
        self.failsafe: set[str] = set()
        self.rc = RcInput()                       # RC_CHANNELS_OVERRIDE / MANUAL_CONTROL (rc_input.py)
        self.rc_failsafe: str | None = None       # ArduPlane's failsafe.state for RC: "short", "long"
        self._rc_fs_modes: tuple[int, int] | None = None  # (mode before, mode the short failsafe chose)
        self._rc_fs_t = 0.0                       # failsafe.short_timer_ms
        self.landed_time: float | None = None
        self.touchdown = None                     # the land point of the landing that touched down
        self.throttle_suppressed = True           # until airborne (ArduPlane's throttle_suppressed)
        self._params_version = -1
        self._last_t: float | None = None
        self._nav: tuple[NavOutput, object] | None = None  # the last navigation: (output, guidance)
        self._nav_due = -math.inf                          # sim time of the next navigation
        self._mission_version = -1                         # the stored mission last looked at
        self._fence_override: tuple[bool, float] | None = None  # DO_FENCE_ENABLE: (on, FENCE_ENABLE then)
        self.on_text = None  # called with (severity, text) for each event: the onboard log's MSG
        self.payload = Payload()  # output channels 3, 5-16, relays, the camera, the gimbal (payload.py)
        self._configure()

    # --- configuration ---------------------------------------------------------------------
    def _configure(self) -> None:
        p = self.params
        if not hasattr(self, "control"):
            self.control = StabilityController(gains_from(p), limits_from(p))
        else:
            retune(self.control, p)
        self.follower = PathFollower(p.si("NAV_CHI_INF_DEG"), p["NAV_K_PATH"], p["NAV_K_ORBIT"])
        # rad, the surfaces' travel, and what channels 1 and 2 drive: read every step, so looked
        # up once per parameter change
        self.surface_travel = p.si("SERVO_TRAVEL")
        self.output_layout = output_layout(p["SERVO1_FUNCTION"], p["SERVO2_FUNCTION"])
        self._params_version = p.version

    def say(self, severity: int, text: str) -> None:
        self.events.append((severity, text[:50]))
        if self.on_text is not None:
            self.on_text(severity, text[:50])

    # --- inputs -----------------------------------------------------------------------------
    def set_state(self, state: NavState) -> None:
        self.state = state
        self.state_time = state.t

    def set_state_geodetic(self, t: float, lat: float, lon: float, alt_amsl: float, vel, euler, rates,
                           airspeed: float) -> None:
        """State from a position fix: the first one sets home, as ArduPilot does at boot."""
        if self.home is None:
            self.home = Home(lat, lon, alt_amsl)  # (ArduPlane says nothing: HOME_POSITION tells)
        pos = geodetic_to_ned(self.home, lat, lon, alt_amsl)
        self.set_state(NavState(t, pos, tuple(vel), *euler, *rates, airspeed))

    def set_battery(self, t: float, battery: Battery) -> None:
        self.battery = battery
        self.battery_time = t

    def set_stick(self, t: float, roll: float, pitch: float, throttle: float, yaw: float = 0.0) -> None:
        self.stick = (max(-1, min(1, roll)), max(-1, min(1, pitch)), max(0, min(1, throttle)), yaw)
        self.stick_time = t

    # --- commands ---------------------------------------------------------------------------
    def arming_problems(self) -> list[str]:
        """Why the vehicle may not arm, each in AP_Arming's words (said as "Arm: <reason>"): the
        checks ARMING_CHECK enables (bit 1 all; ARMING_CHECK_BITS), and those ArduPlane always makes."""
        p, probs = self.params, []
        mask = int(p["ARMING_CHECK"])
        def enabled(bit: int) -> bool:  # AP_Arming::check_enabled
            return bool(mask & ARMING_CHECK_ALL or mask & bit)
        if enabled(ARMING_CHECK_INS):  # AP_Arming_Plane::ins_checks: "AHRS: ..."
            if self.state is None:
                probs.append("AHRS: not healthy")
            if self.home is None:
                probs.append("AHRS: waiting for home")
        if enabled(ARMING_CHECK_RC):  # AP_Arming::rc_calibration_checks, channels with input
            for n in range(1, 17):
                if not self.rc.has_override(n - 1, self._last_t or 0.0, p):
                    continue
                if p[f"RC{n}_MIN"] > p[f"RC{n}_TRIM"]:
                    probs.append(f"RC{n}_MIN is greater than RC{n}_TRIM")
                if p[f"RC{n}_MAX"] < p[f"RC{n}_TRIM"]:
                    probs.append(f"RC{n}_MAX is less than RC{n}_TRIM")
        if enabled(ARMING_CHECK_BATTERY):  # AP_Arming::battery_checks
            if self.battery_time is None:
                probs.append("Battery 1 unhealthy")
            elif self.battery.voltage < p["BATT_ARM_VOLT"]:
                probs.append("Battery 1 below minimum arming voltage")
        if enabled(ARMING_CHECK_PARAMETERS) and terrain_prefetch.needs_terrain(self.plans.get(MISSION)):
            if p["TERRAIN_ENABLE"] != 1:   # AP_Arming::terrain_checks
                probs.append(terrain_prefetch.DISABLED)
            elif self.terrain is not None and not self.terrain_ready():
                probs.append(terrain_prefetch.WAITING)
        if (why := self.flight_mode.arming_problem(self)) is not None:
            probs.append(why)  # (ArduPlane's mode checks have no bit: always made)
        return probs

    def arm(self, force: bool = False) -> tuple[bool, str]:
        if self.armed:
            return True, "already armed"
        probs = [] if force or self.params["ARMING_CHECK"] == 0 else self.arming_problems()
        if probs:
            for why in probs:  # one STATUSTEXT a failed check, as AP_Arming's check_failed
                self.say(mavlink.MAV_SEVERITY_CRITICAL, f"Arm: {why}")
            return False, "Arm: " + "; ".join(probs)
        self.armed = True
        self.landed_time = None
        self.touchdown = None
        self.throttle_suppressed = True
        self.failsafe.clear()
        self.airspeed_target = None  # ArduPlane clears a DO_CHANGE_SPEED on arming and disarming
        self._replan()
        self.say(mavlink.MAV_SEVERITY_INFO, "Throttle armed")
        self.flight_mode.on_arm(self)
        return True, "armed"

    def disarm(self, force: bool = False) -> tuple[bool, str]:
        if not self.armed:
            return True, "already disarmed"
        if not force and self.state is not None and not at_rest(self.state):
            return False, "Disarm refused: flying (use force)"  # (ArduPlane refuses silently)
        self.armed = False
        self.airspeed_target = None
        self._replan()
        self.say(mavlink.MAV_SEVERITY_INFO, "Throttle disarmed")
        return True, "disarmed"

    @property
    def flight_mode(self) -> Mode:
        """The current mode's class instance (`mode` is its number)."""
        return M.MODES[self.mode]

    def set_mode(self, mode: int) -> tuple[bool, str]:
        """A ground station's mode change: refused when the mode cannot fly now."""
        new = M.MODES.get(mode)
        if new is None:
            self.say(mavlink.MAV_SEVERITY_WARNING, f"No such mode {mode}")  # AP_Vehicle's words
            return False, f"unknown mode {mode}"
        if (why := new.refusal(self)) is not None:
            self.say(mavlink.MAV_SEVERITY_WARNING, "Flight mode change failed")
            return False, why
        self.enter_mode(mode)
        return True, new.name

    def enter_mode(self, mode: int) -> None:
        """Switch to `mode` with no questions asked: the vehicle's own changes (a failsafe, the
        end of a mission) and set_mode once it has agreed. Re-entering starts the mode afresh.
        ArduPlane says nothing on a mode change: the HEARTBEAT shows it."""
        new = M.MODES[mode]
        self.mode = mode
        self.control.reset()
        self._replan()
        self.task = None
        self.airspeed_target = None  # a DO_CHANGE_SPEED lasts until the next mode change, as ArduPlane's
        new.enter(self)

    def guided_goto(self, lat: float, lon: float, alt_rel: float) -> tuple[bool, str]:
        return M.MODES[M.GUIDED].goto(self, lat, lon, alt_rel)

    def change_speed(self, airspeed: float, speed_type: float = 0.0) -> tuple[bool, str]:
        """DO_CHANGE_SPEED as ArduPlane takes it: an airspeed within AIRSPEED_MIN..AIRSPEED_MAX
        is flown until the next mode change or disarm ("Set airspeed 16 m/s"); -2 goes back to
        AIRSPEED_CRUISE; anything else is ignored, not clamped, and nothing is said."""
        p = self.params
        if speed_type != 0:
            # Groundspeed (1) sets ArduPlane's minimum groundspeed, climb and descent (2, 3) are
            # ignored: this vehicle has no minimum-groundspeed control.
            return False, f"speed type {speed_type:g} is not an airspeed"
        if airspeed == SPEED_CRUISE:
            self.airspeed_target = None
            return True, "airspeed: cruise"
        if not (math.isfinite(airspeed) and p["AIRSPEED_MIN"] <= airspeed <= p["AIRSPEED_MAX"]):
            return False, f"speed {airspeed:g} m/s outside AIRSPEED_MIN..AIRSPEED_MAX: ignored"
        self.airspeed_target = airspeed
        self.say(mavlink.MAV_SEVERITY_INFO, f"Set airspeed {int(airspeed)} m/s")
        return True, f"airspeed {airspeed:g}"

    def payload_command(self, cmd: int, p: list[float], x: int, **where) -> int:
        """A servo, relay, camera or mount command (payload.py), from the mission or a ground
        station (`where`: y, z, frame, mission, source as payload.Payload.command takes them):
        ArduPilot's MAV_RESULT; what ArduPilot says on a refusal is said."""
        t = self.state_time if self.state_time is not None else (self._last_t or 0.0)
        result, text, severity = self.payload.command(cmd, p, x, t, self.state, self.home, self.params, **where)
        if text:
            self.say(severity, text)
        return result

    def output_pwm(self, actuators: Actuators | None) -> tuple[int, ...]:
        """Output channels 1-16 as reported (SERVO_OUTPUT_RAW, RCOU)."""
        act = actuators if actuators is not None else Actuators(0.0, 0.0, 0.0, False)
        return act.pwm(self.params, self.payload.servos)

    def set_home(self, home: Home) -> None:
        old = self.home
        self.home = home
        if self.state is not None and old is not None:
            lat, lon, alt = ned_to_geodetic(old, *self.state.pos)
            self.state = NavState(self.state.t, geodetic_to_ned(home, lat, lon, alt), *[
                getattr(self.state, f) for f in ("vel", "roll", "pitch", "yaw", "p", "q", "r", "airspeed")])
        self._replan()  # (ArduPlane says nothing: HOME_POSITION tells)

    def _stored_mission_runner(self) -> MissionRunner | None:
        """self.runner, made afresh for the stored mission when it flies another (None, and no
        runner, without a home)."""
        items = self.plans.get(MISSION)
        if self.runner is None or self.runner.items is not items:
            self.runner = MissionRunner(self.params, items, self.home, terrain=self.terrain_at) if self.home else None
        return self.runner

    def set_current(self, seq: int) -> tuple[bool, str]:
        items = self.plans.get(MISSION)
        if not 0 <= seq < len(items):
            return False, f"seq {seq} is not in the mission (0..{len(items) - 1})"
        if self._stored_mission_runner() is not None:
            self.runner.set_current(seq)
        self._replan()
        return True, f"current {seq}"

    def start_landing_sequence(self) -> tuple[bool, str]:
        """MAV_CMD_DO_LAND_START as ArduPlane takes it: with a position, AUTO from the mission's
        nearest DO_LAND_START ("Landing sequence start"); with none, "Unable to start landing
        sequence" and FAILED."""
        if self.state is None or self._stored_mission_runner() is None:
            self.say(mavlink.MAV_SEVERITY_WARNING, "Unable to start landing sequence")
            return False, "no position"
        if not self.runner.jump_to_land_start(self.state):
            self.say(mavlink.MAV_SEVERITY_WARNING, "Unable to start landing sequence")
            return False, "no DO_LAND_START"
        self.say(mavlink.MAV_SEVERITY_INFO, "Landing sequence start")
        self.enter_mode(M.AUTO)
        return True, "landing sequence"

    def go_around(self, climb_to_m: float = 0.0) -> tuple[bool, str]:
        """MAV_CMD_DO_GO_AROUND: abort the landing AUTO is flying (MissionRunner.go_around);
        refused in any other mode or stage, as ArduPlane refuses it (silently, FAILED)."""
        if self.mode != M.AUTO or self.runner is None or self.state is None:
            return False, "not in AUTO"
        return self.runner.go_around(self.state, climb_to_m)

    @property
    def mission_current(self) -> int:
        return self.runner.current if self.runner is not None else 0

    # --- the step ---------------------------------------------------------------------------
    def step(self, t: float) -> Actuators:
        """Control step at simulator time t with the latest state."""
        if self.params.version != self._params_version:
            self._configure()
        if self.plans.version(MISSION) != self._mission_version:
            self._note_new_mission()
        dt = 0.02 if self._last_t is None else min(max(t - self._last_t, 1e-3), 0.2)
        self._last_t = t
        self._read_radio(t)
        st = self.state
        if st is None:
            return Actuators(0.0, 0.0, 0.0, False)
        if t >= self._nav_due or self._nav is None:
            self._nav_due = t + NAV_PERIOD_S - 1e-9  # (a float sum of 0.02 s steps lands a hair short)
            self._failsafes(t)
            self._fetch_terrain()
            out = self.flight_mode.navigate(self, st)
            self._nav = (out, self._guide(st, out))
        out, guidance = self._nav
        rc_valid = self.rc.has_had_override and not self.rc.failsafe_condition(t, self.params)
        self.payload.update(t, st, self.home, self.params, self.mode == M.AUTO, rc_valid)
        act = self._fly(st, out, guidance, dt)
        self._landing_bookkeeping(st, out, t)
        return act

    def _note_new_mission(self) -> None:
        self._mission_version = self.plans.version(MISSION)
        if not self.terrain_enabled and any(it.frame == mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT
                                            for it in self.plans.get(MISSION)):
            self.say(mavlink.MAV_SEVERITY_INFO, TERRAIN_TEXT)

    # --- terrain ----------------------------------------------------------------------------
    @property
    def terrain_enabled(self) -> bool:
        """Whether there is terrain data to use (AP_Terrain's enable and a model)."""
        return self.terrain is not None and self.params["TERRAIN_ENABLE"] == 1

    def terrain_at(self, lat_deg: float, lon_deg: float) -> float | None:
        """The terrain's height (m AMSL) at (lat, lon); None without data there (no tile, disabled)."""
        if not self.terrain_enabled:
            return None
        if hasattr(self.terrain, "set_spacing"):   # asked of the ground station at TERRAIN_SPACING
            self.terrain.set_spacing(int(self.params["TERRAIN_SPACING"]))
        try:
            return self.terrain.height_amsl(lat_deg, lon_deg)
        except TerrainError:
            return None

    def _pending_terrain(self) -> int:
        stats = getattr(self.terrain, "statistics", None)   # (tiles on disk: nothing is ever pending)
        return stats()[0] if stats is not None else 0

    def _prefetch_key(self) -> tuple:
        return (self.plans.version(MISSION), self.plans.version(RALLY), self.params["TERRAIN_SPACING"])

    def _fetch_terrain(self) -> None:
        """AP_Terrain::update's look-ahead over the mission and the rally points (10 Hz there)."""
        if self.terrain_enabled and self.home is not None:
            spacing = self.params["TERRAIN_SPACING"]
            self.terrain_prefetch.update(self._prefetch_key(), self.plans.get(MISSION), self.plans.get(RALLY),
                                         spacing, self.terrain_at, self._pending_terrain())
            flush = getattr(self.terrain, "flush", None)   # (AP_Terrain::schedule_disk_io)
            if flush is not None:
                flush()

    def terrain_ready(self) -> bool:
        """AP_Terrain::pre_arm_checks: nothing pending, the terrain here and at home known, the
        mission's and the rally points' looked up."""
        if self.home is None or self.state is None or self._pending_terrain():
            return False
        lat, lon, _ = ned_to_geodetic(self.home, *self.state.pos)
        return (self.terrain_prefetch.done_for(self._prefetch_key()) and self.terrain_at(lat, lon) is not None
                and self.terrain_at(self.home.lat_deg, self.home.lon_deg) is not None)

    def _replan(self) -> None:
        """What is flown changed (mode, task, mission item, home): navigate at the next step."""
        self._nav_due = -math.inf

    def _guide(self, st: NavState, out: NavOutput):
        """The path follower's command for the task's path (None without a path)."""
        if out.roll is not None or out.path is None:
            return None
        cmd = self.follower.update(out.path, st.pos, st.course, st.groundspeed, st.wind, st.airspeed)
        self.telemetry.nav_bearing = cmd.course_rad
        self.telemetry.xtrack_error = cross_track_error(out.path, st.pos)
        if out.altitude is None:
            out.altitude = cmd.altitude_m
        return cmd

    def throttle_held(self, st: NavState) -> bool:
        """ArduPlane's throttle suppression in the modes that fly the throttle themselves: from
        arming until the aircraft is 10 m up or moving at 5 m/s over the ground (servos.cpp
        suppress_throttle). On the ground with a waypoint to fly it sits there, armed; a takeoff
        sets its own throttle (it asks for the hand launch first)."""
        if self.throttle_suppressed and (abs(st.altitude) >= 10.0 or st.groundspeed >= 5.0):
            self.throttle_suppressed = False
        return self.throttle_suppressed

    def _fly(self, st: NavState, out: NavOutput, guidance, dt: float) -> Actuators:
        if not self.armed or self.landed_time is not None:  # landed: motor off until disarmed
            return Actuators(0.0, 0.0, 0.0, False)
        elevator, aileron, throttle, launch = self.flight_mode.fly(self, st, out, guidance, dt)
        s1, s2 = mix_normalised(self.output_layout, elevator, aileron, self.surface_travel)
        return Actuators(s1, s2, throttle, launch)

    def _landing_bookkeeping(self, st: NavState, out: NavOutput, t: float) -> None:
        """After a landing's touchdown the motor stays off; LAND_DISARMDELAY later the vehicle
        disarms itself with ArduPlane's words, then says how far from the land point it stopped."""
        if not self.armed:
            return
        if out.landed and self.landed_time is None:
            self.landed_time = t
            self.touchdown = out.target
        if self.landed_time is not None and t - self.landed_time >= self.params["LAND_DISARMDELAY"]:
            self.say(mavlink.MAV_SEVERITY_INFO, LANDED_TEXT)
            self.disarm(force=True)
            if self.touchdown is not None:
                d = math.hypot(st.pos[0] - self.touchdown[0], st.pos[1] - self.touchdown[1])
                self.say(mavlink.MAV_SEVERITY_INFO, f"Distance from LAND point={d:.2f}m")

    # --- failsafes --------------------------------------------------------------------------
    def _failsafes(self, t: float) -> None:
        self._read_mode_switch(t)
        self._rc_failsafes(t)  # (ArduPlane's RC failsafe acts armed or not, flying or not)
        if not self.armed or self.state is None or on_ground(self.state):
            return
        self._fence_failsafe()
        self._battery_failsafe()

    def _fence_failsafe(self) -> None:
        fence = self.fence()
        if fence is None:
            return
        breached = fence.breached_types(self.state.pos)
        if not breached:
            self.failsafe.discard("fence")
        elif "fence" not in self.failsafe:
            self.failsafe.add("fence")
            self.say(mavlink.MAV_SEVERITY_NOTICE, fence_message(breached, "breached"))
            self._failsafe_action(int(self.params["FENCE_ACTION"]))

    def _battery_failsafe(self) -> None:
        """AP_BattMonitor's words ("Battery 1 is low 14.35V used 1750 mAh"), then the action."""
        if self.battery_time is None:
            return
        p, b = self.params, self.battery
        left_mah = p["BATT_CAPACITY"] - b.consumed_mah
        for key, level, volt, mah, action in (
                ("batt_crit", "critical", p["BATT_CRT_VOLT"], p["BATT_CRT_MAH"], p["BATT_FS_CRT_ACT"]),
                ("batt_low", "low", p["BATT_LOW_VOLT"], p["BATT_LOW_MAH"], p["BATT_FS_LOW_ACT"])):
            if key in self.failsafe:
                return  # (critical first: once critical, low has nothing to add)
            if b.voltage < volt or left_mah < mah:
                self.failsafe.add(key)
                self.say(mavlink.MAV_SEVERITY_WARNING,
                         f"Battery 1 is {level} {b.voltage:.2f}V used {b.consumed_mah:.0f} mAh")
                self._failsafe_action(int(action))
                return

    def fence(self):
        """The stored geofence in local coordinates, when enabled."""
        return self._stored_fence() if self.fence_enabled else None

    @property
    def fence_enabled(self) -> bool:
        """FENCE_ENABLE, unless a DO_FENCE_ENABLE has said otherwise since it was last set."""
        if self._fence_override is not None and self._fence_override[1] == self.params["FENCE_ENABLE"]:
            return self._fence_override[0]
        return bool(self.params["FENCE_ENABLE"])

    def _stored_fence(self):
        """The stored fence plan with FENCE_ALT_MAX, in local coordinates (rebuilt when either
        changes); None without a fence plan or a home."""
        items = self.plans.get(FENCE)
        if self.home is None:
            return None
        key = (items, self.home, self.params["FENCE_ALT_MAX"])
        if getattr(self, "_fence_key", None) != key:
            self._fence_key = key
            self._fence = Fence.from_items(items, self.home, alt_max_m=self.params["FENCE_ALT_MAX"]) if items else None
        return self._fence

    def enable_fence(self, action: int) -> None:
        """DO_FENCE_ENABLE as AP_Mission runs it: 0 disables the fences, 1 enables them, 2
        disables the floor, saying which ("Max Alt and Polygon fences disabled"). FENCE_ENABLE's
        value is left as it is: setting the parameter again takes over."""
        if action == 2:
            self.say(mavlink.MAV_SEVERITY_NOTICE, fence_message(["Min Alt"], "disabled"))
            return
        if action not in (0, 1):
            return
        self._fence_override = (bool(action), self.params["FENCE_ENABLE"])
        fence = self._stored_fence()
        if fence is not None:
            self.say(mavlink.MAV_SEVERITY_NOTICE, fence_message(fence.configured_types(),
                                                                "enabled" if action else "disabled"))

    def gcs_lost(self) -> None:
        """Called by the ground-station service when FS_GCS_ENABL is set and heartbeats stopped."""
        if self.armed and "gcs" not in self.failsafe and self.state is not None and not on_ground(self.state):
            self.failsafe.add("gcs")
            self._failsafe_action(int(self.params["FS_LONG_ACTN"]))
            # Plane's failsafe_long_on_event names the mode it is in afterwards, switched or not.
            self.say(mavlink.MAV_SEVERITY_WARNING, f"GCS Failsafe On: switched to {self.flight_mode.long_name}")

    def gcs_regained(self) -> None:
        if "gcs" in self.failsafe:
            self.failsafe.discard("gcs")
            self.say(mavlink.MAV_SEVERITY_WARNING, "GCS Failsafe Cleared")

    # --- RC input (rc_input.py): the sticks, the mode switch, the RC failsafe ---------------------
    def _read_radio(self, t: float) -> None:
        """Plane::read_radio at the control rate (50 Hz), once RC override input has been seen:
        the throttle failsafe's counter and the sticks the modes fly (trim, zero throttle, in
        failsafe)."""
        rc, p = self.rc, self.params
        if not rc.has_had_override:
            return
        if (text := rc.update_failsafe(t, p)) is not None:
            self.say(mavlink.MAV_SEVERITY_WARNING, text)
        s = rc.sticks(t, p)
        self.stick = (s.roll, s.pitch, s.throttle, s.yaw) if s is not None else (0.0, 0.0, 0.0, 0.0)
        self.stick_time = t

    def _read_mode_switch(self, t: float) -> None:
        """RC_Channel::read_mode_switch: a new switch position changes the mode as a ground
        station's request would (ArduPlane's set_mode_by_number with ModeReason::RC_COMMAND)."""
        mode = self.rc.mode_switch(t, self.params)
        if mode is not None and mode != self.mode:
            self.set_mode(mode)

    def _in_landing(self) -> bool:
        """Plane::failsafe_in_landing_sequence: flying a landing (or landed)."""
        runner = self.runner
        return self.landed_time is not None or (self.mode == M.AUTO and runner is not None
                                                and isinstance(runner.task, LandTask))

    def _failsafe_mode(self, mode: int) -> None:
        """Plane::set_mode from a failsafe: refused (no position) it leaves the mode as it is."""
        if self.mode != mode and M.MODES[mode].refusal(self) is None:
            self.enter_mode(mode)

    def _rc_failsafes(self, t: float) -> None:
        """Plane::check_short_failsafe and check_long_failsafe, ArduPlane's words (events.cpp)."""
        rc, p = self.rc, self.params
        short_action = int(p["FS_SHORT_ACTN"])
        if self.rc_failsafe is None and "gcs" not in self.failsafe and rc.failsafe and short_action != 3 \
                and not self._in_landing():
            self._rc_short_on(t, short_action)
        if self.rc_failsafe == "short" and (not rc.failsafe or short_action == 3):
            self.rc_failsafe = None
            self.say(mavlink.MAV_SEVERITY_WARNING, "RC Short Failsafe Cleared")
            if self._rc_fs_modes is not None and self.mode == self._rc_fs_modes[1]:
                self.enter_mode(self._rc_fs_modes[0])
                self.say(mavlink.MAV_SEVERITY_INFO, f"Flight mode {self.flight_mode.long_name} restored")
            self._rc_fs_modes = None
        if self.rc_failsafe != "long" and "gcs" not in self.failsafe and not self._in_landing():
            since = self._rc_fs_t if self.rc_failsafe == "short" else rc.last_valid_t
            if rc.failsafe and since is not None and t - since > p["FS_LONG_TIMEOUT"]:
                self._rc_long_on()
        elif self.rc_failsafe == "long" and not rc.failsafe:
            self.rc_failsafe = None
            self.say(mavlink.MAV_SEVERITY_WARNING, "RC Long Failsafe Cleared")

    def _rc_short_on(self, t: float, action: int) -> None:
        """Plane::rc_failsafe_short_on_event: CIRCLE (FBWA with FS_SHORT_ACTN 2) from the pilot's
        modes, and from AUTO, GUIDED, LOITER unless FS_SHORT_ACTN is 0; the others carry on."""
        self.rc_failsafe, self._rc_fs_t = "short", t
        before = self.mode
        target = M.FBWA if action == 2 else M.CIRCLE
        if before in (M.MANUAL, M.STABILIZE, M.FBWA) or (
                before in (M.AUTO, M.GUIDED, M.LOITER) and action != 0):
            self._failsafe_mode(target)
        if self.mode != before:
            self._rc_fs_modes = (before, self.mode)
            self.say(mavlink.MAV_SEVERITY_WARNING, f"RC Short Failsafe: switched to {self.flight_mode.long_name}")
        else:
            self.say(mavlink.MAV_SEVERITY_WARNING, "RC Short Failsafe On")

    def _rc_long_on(self) -> None:
        """Plane::failsafe_long_on_event for RC: overrides cleared; from the pilot's modes, CIRCLE,
        LOITER and TAKEOFF, RTL (FS_LONG_ACTN 2: land); from AUTO and GUIDED, FS_LONG_ACTN."""
        self.rc.clear_overrides()
        self.rc_failsafe = "long"
        action = int(self.params["FS_LONG_ACTN"])
        if self.mode in (M.MANUAL, M.STABILIZE, M.FBWA, M.CIRCLE, M.LOITER, M.TAKEOFF):
            self._failsafe_action(2 if action == 2 and self.home is not None else 1)
        elif self.mode in (M.AUTO, M.GUIDED):
            self._failsafe_action(action)
        self.say(mavlink.MAV_SEVERITY_WARNING, f"RC Long Failsafe On: switched to {self.flight_mode.long_name}")

    def _failsafe_action(self, action: int) -> None:
        """0 carry on, 1 RTL, 2 land (the parameters' values). ArduPlane says nothing of its own
        here: the failsafe's words come first, the mode change shows in the HEARTBEAT."""
        if action == 1:
            if self.mode != M.RTL:
                self.enter_mode(M.RTL)
        elif action != 0:
            self._land_now()

    def _land_now(self) -> None:
        """Land: through the mission's DO_LAND_START if there is one, else at home from here."""
        items = self.plans.get(MISSION)
        if self.runner is not None and self.runner.items is items and self.runner.jump_to_land_start(self.state):
            self.say(mavlink.MAV_SEVERITY_INFO, "Landing sequence start")  # AP_Mission's words
            self.enter_mode(M.AUTO)
            return
        h = self.home
        landing = (MissionItem(0, mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_FRAME_GLOBAL, lat_deg=h.lat_deg,
                               lon_deg=h.lon_deg, alt_m=h.alt_m),
                   MissionItem(1, mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                               lat_deg=h.lat_deg, lon_deg=h.lon_deg, alt_m=0.0))
        self.runner = MissionRunner(self.params, landing, h, announce=False, terrain=self.terrain_at)
        self.mode = M.AUTO  # (not enter_mode: AUTO's entry would fly the stored mission instead)
        self.task = None
        self.airspeed_target = None  # a mode change, as enter_mode's
        self.control.reset()
        self._replan()
