"""The autopilot's end of the HIL link: decode the simulator's frames, encode actuator commands.

The state estimate is the simulator's HIL_STATE_QUATERNION (as PX4's HIL-state mode and ArduPilot
SITL's default AHRS use ground truth); HIL_SENSOR and HIL_GPS are decoded and counted for the
telemetry but not fused. Conversions from MAVLink's integers to SI happen here, once.
"""
from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from uavlink.datagrams import pack_frame, reset_parser
from uavmath.rotations import quat_to_euler

from .vehicle import Actuators, Autopilot, Battery

AUTOPILOT_COMPONENT = mavlink.MAV_COMP_ID_AUTOPILOT1
EXCHANGE_US = 20_000  # a new simulator timeline starts this long after the old one's last frame
_UNUSED_CONTROLS = (0.0,) * 11  # controls[5:16]
_DISARMED_MODE = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
_ARMED_MODE = _DISARMED_MODE | mavlink.MAV_MODE_FLAG_SAFETY_ARMED


class HilLink:
    def __init__(self, autopilot: Autopilot, system_id: int = 1) -> None:
        self.ap = autopilot
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=AUTOPILOT_COMPONENT)
        self.mav.robust_parsing = True
        self.bad_frames = 0
        self.last_time_usec: int | None = None   # of the newest HIL_STATE_QUATERNION
        self.gps_fixes = 0
        self.last_sensor = None
        self.repeated = False    # the last datagram was the simulator resending the frame answered last
        self.repeats = 0
        self.last_answer = b""   # that answer, to send again
        self._actuator_msg = mavlink.MAVLink_hil_actuator_controls_message(
            0, [0.0] * 16, _DISARMED_MODE, mavlink.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP)
        # The autopilot's clock is the simulator's plus an offset, so it runs on when a restarted
        # simulator starts again from zero (see new_timeline).
        self._offset_us = 0
        self._timeline_open = False
        self.restarted = False   # the last state began a new simulator timeline
        self.restarts = 0

    def receive(self, data: bytes) -> bool:
        """Apply the frames in `data` (one datagram); True when a new state arrived (step)."""
        reset_parser(self.mav)
        self.repeated = self.restarted = False
        try:
            msgs = self.mav.parse_buffer(data) or []
        except Exception:
            self.bad_frames += 1
            return False
        new_state = False
        for msg in msgs:
            kind = msg.get_type()
            if kind == "HIL_STATE_QUATERNION":
                new_state = self._state(msg) or new_state
            elif kind == "BATTERY_STATUS":
                v = msg.voltages[0]
                if v != 65535:
                    self.ap.set_battery(self._t(), Battery(v / 1000.0, msg.current_battery / 100.0,
                                                           float(msg.current_consumed),
                                                           max(0, msg.battery_remaining) / 100.0))
            elif kind == "HIL_GPS":
                self.gps_fixes += 1
            elif kind == "STATUSTEXT":  # the simulated world's events (a crash), relayed to the GCS
                self.ap.say(msg.severity, "SIM: " + msg.text)
            elif kind == "HIL_SENSOR":
                self.last_sensor = msg
            elif kind == "BAD_DATA":
                self.bad_frames += 1
        return new_state

    def _t(self) -> float:
        """The autopilot's time (s) of the newest state."""
        return ((self.last_time_usec or 0) + self._offset_us) / 1e6

    def new_timeline(self) -> None:
        """The simulator link was lost: the next simulator may be a new one whose time starts
        again. Its first frame then continues the autopilot's clock one exchange later, so the
        flight logic, timers and telemetry never see time run backwards."""
        self._timeline_open = True

    def _state(self, m) -> bool:
        q = m.attitude_quaternion
        q0, q1, q2, q3 = q
        # One sum catches any NaN or inf (the fields are float32: the sum cannot overflow).
        finite = math.isfinite(q0 + q1 + q2 + q3 + m.rollspeed + m.pitchspeed + m.yawspeed)
        norm = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3) if finite else 0.0
        if abs(norm - 1.0) > 0.01 or not (-90e7 <= m.lat <= 90e7 and -180e7 <= m.lon <= 180e7):
            self.bad_frames += 1
            return False
        if self._timeline_open and self.last_time_usec is not None and m.time_usec < self.last_time_usec:
            self._offset_us += self.last_time_usec + EXCHANGE_US - m.time_usec
            self.last_time_usec = None
            self.restarted = True
            self.restarts += 1
        self._timeline_open = False
        if self.last_time_usec is not None and m.time_usec <= self.last_time_usec:
            if m.time_usec == self.last_time_usec:
                # The simulator's resend of a frame whose answer it has not had: answer again,
                # and do not step again (a second control step at the same time is a dt=0 step).
                self.repeated = True
                self.repeats += 1
            else:
                self.bad_frames += 1  # time runs forward on the HIL link: a stale or replayed frame
            return False
        self.last_time_usec = m.time_usec
        t = self._t()
        self.ap.set_state_geodetic(t, m.lat / 1e7, m.lon / 1e7, m.alt / 1000.0,
                                   (m.vx / 100.0, m.vy / 100.0, m.vz / 100.0),
                                   quat_to_euler(*q), (m.rollspeed, m.pitchspeed, m.yawspeed),
                                   m.true_airspeed / 100.0)
        return True

    def actuator_frame(self, act: Actuators) -> bytes:
        msg = self._actuator_msg  # refilled every exchange (building a pymavlink message costs)
        msg.time_usec = self.last_time_usec or 0
        msg.controls = (act.left, act.right, 0.0, act.throttle, 1.0 if act.launch else 0.0) + _UNUSED_CONTROLS
        msg.mode = _ARMED_MODE if self.ap.armed else _DISARMED_MODE
        self.last_answer = pack_frame(self.mav, msg)
        return self.last_answer
