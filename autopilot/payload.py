"""The payload commands, one dispatcher for both ways they arrive: a mission's DO items
(AP_Mission's start_command_do_servorelayevents and start_command_camera) and COMMAND_LONG /
COMMAND_INT (GCS_MAVLINK's handle_servorelay_message and handle_command_camera). Both carry the
same parameters in the same places; `x` is the integer param5 (DO_DIGICAM_CONTROL's shooting
command). The answer is the MAV_RESULT ArduPilot acks with; a mission ignores it, as AP_Mission
goes on past a DO item that could not start.

Pure: the time, the state, home and the parameters are arguments.
"""
from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .camera import Camera
from .servo_relay import ServoRelay

C = mavlink
SERVO_RELAY_COMMANDS = frozenset({C.MAV_CMD_DO_SET_SERVO, C.MAV_CMD_DO_REPEAT_SERVO, C.MAV_CMD_DO_SET_RELAY,
                                  C.MAV_CMD_DO_REPEAT_RELAY})
CAMERA_COMMANDS = frozenset({C.MAV_CMD_DO_DIGICAM_CONFIGURE, C.MAV_CMD_DO_DIGICAM_CONTROL,
                             C.MAV_CMD_DO_SET_CAM_TRIGG_DIST, C.MAV_CMD_IMAGE_START_CAPTURE,
                             C.MAV_CMD_IMAGE_STOP_CAPTURE})
PAYLOAD_COMMANDS = SERVO_RELAY_COMMANDS | CAMERA_COMMANDS


def _int(v: float) -> int:
    """A float parameter as the integer field AP_Mission stores it in (NaN, infinity: 0)."""
    return int(v) if math.isfinite(v) and abs(v) < 2 ** 31 else 0


class Payload:
    def __init__(self) -> None:
        self.servos = ServoRelay()
        self.camera = Camera()

    def update(self, t: float, st, home, params, in_auto: bool) -> None:
        """At the control rate: the repeat events and the camera's triggering."""
        if self.servos.repeating:
            self.servos.update(t)
        self.camera.update(t, st, home, params, in_auto)

    def command(self, cmd: int, p: list[float], x: int, t: float, st, home, params) -> tuple[int, str | None]:
        """(MAV_RESULT, a STATUSTEXT ArduPilot says or None)."""
        ok = C.MAV_RESULT_ACCEPTED
        if cmd in SERVO_RELAY_COMMANDS:
            s = self.servos
            if cmd == C.MAV_CMD_DO_SET_SERVO:
                done, text = s.set_servo(params, _int(p[0]), _int(p[1]))
            elif cmd == C.MAV_CMD_DO_REPEAT_SERVO:
                done, text = s.repeat_servo(params, _int(p[0]), _int(p[1]), _int(p[2]), _finite(p[3]), t)
            elif cmd == C.MAV_CMD_DO_SET_RELAY:
                done, text = s.set_relay(params, _int(p[0]), _int(p[1]))
            else:
                done, text = s.repeat_relay(params, _int(p[0]), _int(p[1]), _finite(p[2]), t)
            return (ok if done else C.MAV_RESULT_FAILED), text
        cam = self.camera
        if cmd == C.MAV_CMD_DO_DIGICAM_CONFIGURE:
            return ok, None  # (the Servo camera has no settings to configure)
        if cmd == C.MAV_CMD_DO_DIGICAM_CONTROL:
            if x == 1:  # shooting command 1: take a picture (AP_Camera_Backend::control)
                cam.take_picture(t, st, home, params)
            return ok, None
        if cmd == C.MAV_CMD_DO_SET_CAM_TRIGG_DIST:
            if cam.present(params):
                params.set("CAM1_TRIGG_DIST", min(max(_finite(p[0]), 0.0), 1000.0))
                if p[2] == 1:  # trigger once at once
                    cam.take_picture(t, st, home, params)
            return ok, None
        if cmd == C.MAV_CMD_IMAGE_START_CAPTURE:
            instance, interval, count = _int(p[0]), _finite(p[1]), _int(p[2])
            if instance not in (0, 1):
                return C.MAV_RESULT_FAILED, None
            if count == 1 or (count == 0 and interval == 0):
                done = cam.take_picture(t, st, home, params)
            elif interval == 0:
                return C.MAV_RESULT_DENIED, None  # several pictures need an interval
            else:
                done = cam.take_multiple(interval, count if count > 0 else -1, params)
            return (ok if done else C.MAV_RESULT_FAILED), None
        if cmd == C.MAV_CMD_IMAGE_STOP_CAPTURE:
            cam.stop_capture()
            return ok, None
        return C.MAV_RESULT_UNSUPPORTED, None


def _finite(v: float) -> float:
    return v if math.isfinite(v) else 0.0
