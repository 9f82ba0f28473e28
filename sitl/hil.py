"""The simulator's end of the HIL link: MAVLink 2 frames out, actuator commands in.

Sans-I/O: `frames(...)` returns the bytes to send for one exchange step, `receive(bytes)` parses
what arrived. pymavlink's dialect defines all encoding and decoding (uavlink.wire); unit conversion to MAVLink's
integers happens here and nowhere else on the simulator side.

Contract (docs/hil.md): every exchange step HIL_STATE_QUATERNION (ground truth) and HIL_SENSOR;
BATTERY_STATUS at 5 Hz of simulator time (as a power module reports, at 5-10 Hz: in the first
frame, then in the first frame at or after each multiple of 0.2 s); HIL_GPS when a new fix has
arrived. Back comes HIL_ACTUATOR_CONTROLS echoing the frame's time_usec with controls[0] surface 1
and [1] surface 2 of the airframe's layout (servos.layout in the data file: for "elevon" the left
and right elevon, for "conventional" aileron and elevator; -1..1 of travel, + trailing edge down;
the autopilot's SERVO1_FUNCTION and SERVO2_FUNCTION must match it), [3] throttle (0..1), [4] > 0.5
asking the thrower to hand-launch (PX4's HIL convention).
"""
from __future__ import annotations

import math
from typing import NamedTuple

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from uavlink.datagrams import pack_frame, parse_datagram
from uavlink.hil_types import SensorReadings
from uavlink.param_types import MAV_PARAM_TYPES
from uavlink.sim_params import SIM_BY_NAME, SIM_COMPONENT, SIM_PARAMS
from uavlink.wire import encoder
from uavmath.atmosphere import RHO0
from uavmath.constants import STANDARD_GRAVITY

from .simulator import Simulator, Truth

_SIM_INDEX = {p.name: i for i, p in enumerate(SIM_PARAMS)}
T_TO_GAUSS = 1e4
MG = STANDARD_GRAVITY / 1000.0
BATTERY_PERIOD_US = 200_000  # BATTERY_STATUS at 5 Hz of simulator time
_ALL_SENSOR_FIELDS = 0x1FFF
_NO_CELLS = [65535] * 9      # voltages[1:]: one voltage for the whole pack, no per-cell readings
# Every exchange's frames packed straight from their values (uavlink.wire.encoder: the bytes of
# pack_frame(mav, message), without building the message).
_STATE = encoder(mavlink.MAVLink_hil_state_quaternion_message)
_SENSOR = encoder(mavlink.MAVLink_hil_sensor_message)
_BATTERY = encoder(mavlink.MAVLink_battery_status_message)
_GPS = encoder(mavlink.MAVLink_hil_gps_message)


def _i16(x: float) -> int:
    v = round(x)
    return -32768 if v < -32768 else (32767 if v > 32767 else v)


class ActuatorCommand(NamedTuple):
    time_usec: int       # the frame this answers
    surface1: float      # -1..1 of travel: controls[0]
    surface2: float      # controls[1]
    throttle: float
    launch: bool
    armed: bool

    def apply(self, sim: "Simulator") -> None:
        """What the command means for the aircraft: a disarmed autopilot gets no thrust, and only an
        armed one can ask for the throw."""
        sim.set_controls(self.surface1, self.surface2, self.throttle if self.armed else 0.0)
        if self.launch and self.armed:
            sim.hand_launch()


class SimParamSet(NamedTuple):
    """A PARAM_SET of a SIM_ parameter from the autopilot: applied (sitl/faults.py) and answered
    with PARAM_VALUE, the value now held, in the link's next frame."""
    name: str
    value: float
    link: "SimLink"

    def apply(self, sim: "Simulator") -> None:
        self.link.answers.append((self.name, sim.set_sim_param(self.name, self.value)))


class SimLink:
    def __init__(self, system_id: int = 1) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=SIM_COMPONENT)
        self.mav.robust_parsing = True
        self.bad_frames = 0      # malformed or out-of-range datagrams, dropped
        self.received = 0
        self._crash_reported = False
        self._next_battery_us: int | None = None  # when BATTERY_STATUS is next due
        self.answers: list[tuple[str, float]] = []  # SIM_ values set, to confirm (PARAM_VALUE)

    def frames(self, truth: Truth, sensors: SensorReadings) -> bytes:
        t_us = int(round(truth.time_s * 1e6))
        m = self.mav
        vn, ve, vd = truth.vel_ned
        ax, ay, az = truth.specific_force
        airspeed = truth.airspeed
        sigma = truth.air_density / RHO0  # density ratio: indicated = true airspeed * sqrt(sigma)
        mx, my, mz = sensors.mag
        out = [_STATE(m, t_us, truth.quat, *truth.rates, int(round(truth.lat_deg * 1e7)),
                      int(round(truth.lon_deg * 1e7)), int(round(truth.alt_m * 1000)),
                      _i16(vn * 100), _i16(ve * 100), _i16(vd * 100),
                      int(min(65535, airspeed * 100 * math.sqrt(max(sigma, 0.0)))), int(min(65535, airspeed * 100)),
                      _i16(ax / MG), _i16(ay / MG), _i16(az / MG)),
               _SENSOR(m, t_us, *sensors.accel, *sensors.gyro, mx * T_TO_GAUSS, my * T_TO_GAUSS, mz * T_TO_GAUSS,
                       sensors.abs_pressure_pa / 100.0, sensors.diff_pressure_pa / 100.0, sensors.pressure_alt_m,
                       sensors.temperature_k - 273.15, _ALL_SENSOR_FIELDS)]
        due = self._next_battery_us
        if due is None or t_us >= due or t_us < due - BATTERY_PERIOD_US:  # (or time went back)
            self._next_battery_us = (t_us // BATTERY_PERIOD_US + 1) * BATTERY_PERIOD_US
            out.append(_BATTERY(
                m, 0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, 32767,
                [min(65534, int(truth.battery_voltage * 1000))] + _NO_CELLS,
                _i16(truth.battery_current * 100), int(round(truth.battery_used_ah * 1000)), -1,
                int(round(truth.battery_remaining * 100))))
        if sensors.gps_new and sensors.gps is not None:
            g = sensors.gps
            gvn, gve, gvd = g.vel_ned
            cog = math.degrees(math.atan2(gve, gvn)) % 360.0
            out.append(_GPS(
                m, int(round(g.time_s * 1e6)), g.fix_type, int(round(g.lat_deg * 1e7)), int(round(g.lon_deg * 1e7)),
                int(round(g.alt_m * 1000)), int(g.eph_m * 100), int(g.epv_m * 100),
                int(math.hypot(gvn, gve) * 100), _i16(gvn * 100), _i16(gve * 100), _i16(gvd * 100),
                int(cog * 100) % 36000, g.satellites))
        for name, value in self.answers:
            out.append(pack_frame(m, m.param_value_encode(name.encode(), value, MAV_PARAM_TYPES[SIM_BY_NAME[name].type],
                                                          len(SIM_PARAMS), _SIM_INDEX[name])))
        self.answers.clear()
        if truth.crashed and not self._crash_reported:  # once, for the autopilot to relay
            self._crash_reported = True
            out.append(pack_frame(m, m.statustext_encode(mavlink.MAV_SEVERITY_CRITICAL,
                                                         f"crash {truth.crash_reason}".encode()[:50])))
        return b"".join(out)

    def receive(self, data: bytes) -> list[ActuatorCommand | SimParamSet]:
        """Actuator commands and SIM_ parameter sets in `data` (one datagram), in its order (the
        autopilot sends a PARAM_SET before the actuator command it goes with); anything
        malformed is dropped and counted, a PARAM_SET for another component or of another name ignored."""
        msgs, bad = parse_datagram(self.mav, data)
        self.bad_frames += bad
        out: list = []
        for msg in msgs:
            kind = msg.get_type()
            if kind == "PARAM_SET":
                if (msg.target_component == SIM_COMPONENT and msg.target_system == self.mav.srcSystem
                        and msg.param_id in SIM_BY_NAME):
                    out.append(SimParamSet(msg.param_id, msg.param_value, self))
                continue
            if kind != "HIL_ACTUATOR_CONTROLS":
                continue
            c = msg.controls
            if not math.isfinite(c[0] + c[1] + c[3] + c[4]):  # float32 fields: the sum cannot overflow
                self.bad_frames += 1
                continue
            self.received += 1
            out.append(ActuatorCommand(msg.time_usec, c[0], c[1], c[3], c[4] > 0.5,
                                       bool(msg.mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)))
        return out
