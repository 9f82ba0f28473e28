"""The autopilot's end of the HIL link: decode the simulator's frames, encode actuator commands.

Each datagram's HIL_STATE_QUATERNION (ground truth), HIL_SENSOR and HIL_GPS are decoded into the
HIL contract's SI types (uavlink.hil_types); the link's estimator (autopilot.estimation) turns the
truth and the latest readings into the state the autopilot flies on: by default the truth itself,
as ArduPilot SITL's AHRS_EKF_TYPE 10 and PX4's HIL-state mode do. Conversions from MAVLink's
integers to SI happen here, once.

The SIM_ parameters (uavlink/sim_params.py) are the simulator's: a value that differs from what the
simulator was told goes to it as PARAM_SET (its component, SIM_COMPONENT) in the answer's datagram,
before HIL_ACTUATOR_CONTROLS, so it acts from the next step; a new simulator (the first, or one after
the link was lost) is told every value that is not its default. The simulator's PARAM_VALUE
confirms ("SIM: NAME=VALUE", a STATUSTEXT and so the onboard log's MSG); unconfirmed, it is sent
again after SIM_RESEND_S.
"""
from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from uavlink.datagrams import pack_frame, parse_datagram
from uavlink.hil_types import GpsFix, HilState, SensorReadings
from uavlink.param_types import MAV_PARAM_TYPES, float32
from uavlink.sim_params import SIM_COMPONENT, SIM_PARAMS
from uavlink.wire import encoder

from .estimation import Estimator, estimator_for
from .estimation.airspeed_health import AirspeedHealth
from .estimation.dcm import DcmAhrs
from .vehicle import Actuators, Autopilot, Battery

AUTOPILOT_COMPONENT = mavlink.MAV_COMP_ID_AUTOPILOT1
GAUSS_TO_T = 1e-4
HPA_TO_PA = 100.0
ZERO_C_K = 273.15
EXCHANGE_US = 20_000  # a new simulator timeline starts this long after the old one's last frame
_UNUSED_CONTROLS = (0.0,) * 11  # controls[5:16]
_DISARMED_MODE = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
_ARMED_MODE = _DISARMED_MODE | mavlink.MAV_MODE_FLAG_SAFETY_ARMED
_LOCKSTEP = mavlink.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
SIM_RESEND_S = 0.5    # a SIM_ PARAM_SET not confirmed this long (autopilot time) is sent again
GPS_TIMEOUT_S = 4.0   # no HIL_GPS this long: no GPS (AP_GPS's GPS_TIMEOUT_MS)
_SIM_DEFAULTS = {p.name: float(p.default) for p in SIM_PARAMS}
_SIM_TYPE = {p.name: MAV_PARAM_TYPES[p.type] for p in SIM_PARAMS}
# The answer packed straight from its values (uavlink.wire.encoder: pack_frame's bytes, no message built)
_ACTUATORS = encoder(mavlink.MAVLink_hil_actuator_controls_message)


def _valid_position(lat_e7: int, lon_e7: int) -> bool:
    return -90e7 <= lat_e7 <= 90e7 and -180e7 <= lon_e7 <= 180e7


class HilLink:
    def __init__(self, autopilot: Autopilot, system_id: int = 1, estimator: Estimator | None = None) -> None:
        self.ap = autopilot
        # AHRS_EKF_TYPE chooses the estimator unless one is given (estimation.estimator_for).
        self._chosen = estimator is None
        self.estimator = estimator
        self._ekf_type = None
        self._choose_estimator()
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=AUTOPILOT_COMPONENT)
        self.mav.robust_parsing = True
        self.bad_frames = 0
        self.last_time_usec: int | None = None   # of the newest HIL_STATE_QUATERNION
        self.gps_fixes = 0
        self.last_gps: GpsFix | None = None
        self.last_sensor: SensorReadings | None = None
        self.last_state: HilState | None = None   # the newest frame's ground truth (the onboard log's SIM)
        self.repeated = False    # the last datagram was the simulator resending the frame answered last
        self.repeats = 0
        self.last_answer = b""   # that answer, to send again
        self._dcm_due = None     # (readings, armed) of a deferred DCM update
        # The autopilot's clock is the simulator's plus an offset, so it runs on when a restarted
        # simulator starts again from zero (see new_timeline).
        self._offset_us = 0
        self._timeline_open = False
        self.restarted = False   # the last state began a new simulator timeline
        self.restarts = 0
        self._gps_rx_t = 0.0     # autopilot time of the last HIL_GPS
        # SIM_ parameters: what the simulator has been told (a new one: its defaults), the
        # parameter table's version then, and the sets awaiting its PARAM_VALUE: name -> (value, sent at)
        self._sim_told = dict(_SIM_DEFAULTS)
        self._sim_version: int | None = None
        self.sim_pending: dict[str, tuple[float, float | None]] = {}

    def receive(self, data: bytes, defer_dcm: bool = False) -> bool:
        """Apply the frames in `data` (one datagram); True when a new state arrived (step).

        `defer_dcm`: leave this sample's DCM update (AHRS2's estimator, which the flight does not
        read) to `update_dcm()`, so that a process can send its answer first and update DCM
        while the simulator steps; the next receive does it first if nobody has."""
        self.update_dcm()
        self.repeated = self.restarted = False
        msgs, bad = parse_datagram(self.mav, data)
        self.bad_frames += bad
        state = sensor_msg = None
        fix_arrived = False
        for msg in msgs:
            kind = msg.get_type()
            if kind == "HIL_STATE_QUATERNION":
                state = self._state(msg) or state
            elif kind == "BATTERY_STATUS":
                v = msg.voltages[0]
                if v != 65535:
                    self.ap.set_battery(self._t(), Battery(v / 1000.0, msg.current_battery / 100.0,
                                                           float(msg.current_consumed),
                                                           max(0, msg.battery_remaining) / 100.0))
            elif kind == "HIL_GPS":
                fix_arrived = self._gps(msg) or fix_arrived
            elif kind == "STATUSTEXT":  # the simulated world's events (a crash), relayed to the GCS
                self.ap.say(msg.severity, "SIM: " + msg.text)
            elif kind == "HIL_SENSOR":
                sensor_msg = msg
            elif kind == "PARAM_VALUE":
                self._sim_param_value(msg)
        # Decoded after the loop: the readings carry the fix of their own datagram, which the
        # simulator sends after HIL_SENSOR, and the estimate uses the readings of its own frame.
        if sensor_msg is not None:
            self._sensors(sensor_msg, fix_arrived)
        if state is None:
            return False
        self.last_state = state
        if self.last_gps is not None and not fix_arrived and self._t() - self._gps_rx_t > GPS_TIMEOUT_S:
            self.last_gps = None  # the receiver went silent (SIM_GPS_DISABLE): no GPS
        if self._chosen and not self.ap.armed and self.ap.params["AHRS_EKF_TYPE"] != self._ekf_type:
            self._choose_estimator()
        ekf = self.ap.ekf
        if ekf is not None:
            ekf.use_pitot = self.ap.params["ARSPD_USE"] > 0
        est = self.estimator.estimate(state, self.last_sensor)
        if ekf is not None:
            for severity, text in ekf.said:
                self.ap.say(severity, text)
            ekf.said.clear()
            if ekf.tas_innovation is not None:
                self.airspeed_health.update(state.time_s, *ekf.tas_innovation, self.ap.params, self.ap.say)
        if self.last_sensor is not None:
            self._dcm_due = (self.last_sensor, self.ap.armed)   # (armed as it is now, before the step)
            if not defer_dcm:
                self.update_dcm()
        if est is not None:   # (an EKF has none until it has aligned)
            self.ap.set_state_geodetic(state.time_s, *est)
        return True

    def update_dcm(self) -> None:
        """The DCM update a receive(defer_dcm=True) left, if any."""
        if self._dcm_due is not None:
            sensors, armed = self._dcm_due
            self._dcm_due = None
            self.dcm.update(sensors, self.ap.params, armed)

    def _choose_estimator(self) -> None:
        """The estimator AHRS_EKF_TYPE names; a change takes effect while disarmed (ArduPilot
        needs a reboot), and the new one starts from nothing."""
        if self._chosen:
            self._ekf_type = self.ap.params["AHRS_EKF_TYPE"]
            self.estimator = estimator_for(self.ap.params)
        self.airspeed_health = AirspeedHealth()
        self.ap.ekf = self.estimator if hasattr(self.estimator, "status") else None  # EKF_STATUS_REPORT's
        # ArduPlane's second estimator beside the EKF or the truth: DCM, sent as AHRS2
        self.ap.dcm = self.dcm = DcmAhrs(tuple(self.ap.params[f"COMPASS_OFS_{a}"] * 1e-7 for a in "XYZ"))

    def _t(self) -> float:
        """The autopilot's time (s) of the newest state."""
        return ((self.last_time_usec or 0) + self._offset_us) / 1e6

    def new_timeline(self) -> None:
        """The simulator link was lost: the next simulator may be a new one whose time starts
        again. Its first frame then continues the autopilot's clock one exchange later, so the
        flight logic, timers and telemetry never see time run backwards."""
        self._timeline_open = True
        self._sim_told = dict(_SIM_DEFAULTS)  # ... that knows none of the SIM_ values set
        self._sim_version = None

    def _state(self, m) -> HilState | None:
        """The frame's ground truth, or None for a bad, stale or repeated frame."""
        q = m.attitude_quaternion
        q0, q1, q2, q3 = q
        # One sum catches any NaN or inf (the fields are float32: the sum cannot overflow).
        finite = math.isfinite(q0 + q1 + q2 + q3 + m.rollspeed + m.pitchspeed + m.yawspeed)
        norm = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3) if finite else 0.0
        if abs(norm - 1.0) > 0.01 or not _valid_position(m.lat, m.lon):
            self.bad_frames += 1
            return None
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
            return None
        self.last_time_usec = m.time_usec
        return HilState(self._t(), m.lat / 1e7, m.lon / 1e7, m.alt / 1000.0,
                        (m.vx / 100.0, m.vy / 100.0, m.vz / 100.0), tuple(q),
                        (m.rollspeed, m.pitchspeed, m.yawspeed), m.true_airspeed / 100.0)

    def _sensors(self, m, fix_arrived: bool) -> None:
        """HIL_SENSOR in SI as last_sensor, with the latest fix; a non-finite one is dropped, and so
        is one older than the last (a stale frame's)."""
        # One sum catches any NaN or inf (the fields are float32: the sum cannot overflow).
        if not math.isfinite(m.xacc + m.yacc + m.zacc + m.xgyro + m.ygyro + m.zgyro + m.xmag + m.ymag + m.zmag
                             + m.abs_pressure + m.diff_pressure + m.pressure_alt + m.temperature):
            self.bad_frames += 1
            return
        t = (m.time_usec + self._offset_us) / 1e6
        if self.last_sensor is not None and t < self.last_sensor.time_s:
            return
        self.last_sensor = SensorReadings(
            t, (m.xacc, m.yacc, m.zacc), (m.xgyro, m.ygyro, m.zgyro),
            (m.xmag * GAUSS_TO_T, m.ymag * GAUSS_TO_T, m.zmag * GAUSS_TO_T), m.abs_pressure * HPA_TO_PA,
            m.diff_pressure * HPA_TO_PA, m.temperature + ZERO_C_K, m.pressure_alt, self.last_gps, fix_arrived)

    def _gps(self, m) -> bool:
        """HIL_GPS in SI as last_gps; True for a fix, False (and counted bad) for a position off the earth."""
        if not _valid_position(m.lat, m.lon):
            self.bad_frames += 1
            return False
        self.gps_fixes += 1
        self._gps_rx_t = self._t()
        self.last_gps = GpsFix((m.time_usec + self._offset_us) / 1e6, m.lat / 1e7, m.lon / 1e7, m.alt / 1000.0,
                               (m.vn / 100.0, m.ve / 100.0, m.vd / 100.0), m.eph / 100.0, m.epv / 100.0,
                               m.fix_type, m.satellites_visible)
        return True

    def actuator_frame(self, act: Actuators) -> bytes:
        sets = self._sim_param_sets()   # (first: they go before the command, in sequence)
        answer = _ACTUATORS(self.mav, self.last_time_usec or 0,
                            (act.servo1, act.servo2, 0.0, act.throttle, 1.0 if act.launch else 0.0) + _UNUSED_CONTROLS,
                            _ARMED_MODE if self.ap.armed else _DISARMED_MODE, _LOCKSTEP)
        self.last_answer = sets + answer if sets else answer
        return self.last_answer

    def _sim_param_sets(self) -> bytes:
        """PARAM_SET frames for the SIM_ values the simulator has not been told or not confirmed."""
        params = self.ap.params
        if params.version != self._sim_version:  # only when a parameter changed (or a new simulator)
            self._sim_version = params.version
            for name, told in self._sim_told.items():
                v = params[name]
                if v != told:
                    self._sim_told[name] = v
                    self.sim_pending[name] = (v, None)
        if not self.sim_pending:
            return b""
        t, out = self._t(), []
        for name, (v, sent) in self.sim_pending.items():
            if sent is None or t - sent >= SIM_RESEND_S:
                self.sim_pending[name] = (v, t)
                out.append(pack_frame(self.mav, self.mav.param_set_encode(
                    self.mav.srcSystem, SIM_COMPONENT, name.encode(), v, _SIM_TYPE[name])))
        return b"".join(out)

    def _sim_param_value(self, m) -> None:
        """The simulator's PARAM_VALUE: the value it now holds, confirming a set."""
        pending = self.sim_pending.get(m.param_id)
        if pending is None:
            return
        del self.sim_pending[m.param_id]
        if float32(pending[0]) == float32(m.param_value):
            self.ap.say(mavlink.MAV_SEVERITY_INFO, f"SIM: {m.param_id}={m.param_value:g}")
        else:
            self.ap.say(mavlink.MAV_SEVERITY_WARNING, f"SIM: {m.param_id} refused, {m.param_value:g} kept")
