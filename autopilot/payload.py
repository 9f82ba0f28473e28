"""The payload commands, one dispatcher for both ways they arrive: a mission's DO items
(AP_Mission's start_command_do_servorelayevents, start_command_camera,
start_command_do_gimbal_manager_pitchyaw; ArduPlane's start_command for the ROI and mount items)
and COMMAND_LONG / COMMAND_INT (GCS_MAVLINK's handle_servorelay_message, handle_command_camera,
handle_command_do_set_roi, handle_command_mount). Both carry the same parameters in the same
places, as COMMAND_INT does: `x`, `y` the integers of param5, param6 (1e7 degrees for a
location, else the value itself: DO_DIGICAM_CONTROL's shooting command, the gimbal manager's
flags), `z` param7, `frame` the location's. The answer is the MAV_RESULT ArduPilot acks with; a
mission ignores it, as AP_Mission goes on past a DO item that could not start.

Pure: the time, the state, home and the parameters are arguments.
"""
from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .camera import Camera
from .mount import MOUNT_COMMANDS, Mount
from .servo_relay import ServoRelay

C = mavlink
SERVO_RELAY_COMMANDS = frozenset({C.MAV_CMD_DO_SET_SERVO, C.MAV_CMD_DO_REPEAT_SERVO, C.MAV_CMD_DO_SET_RELAY,
                                  C.MAV_CMD_DO_REPEAT_RELAY})
CAMERA_COMMANDS = frozenset({C.MAV_CMD_DO_DIGICAM_CONFIGURE, C.MAV_CMD_DO_DIGICAM_CONTROL,
                             C.MAV_CMD_DO_SET_CAM_TRIGG_DIST, C.MAV_CMD_IMAGE_START_CAPTURE,
                             C.MAV_CMD_IMAGE_STOP_CAPTURE})
PAYLOAD_COMMANDS = SERVO_RELAY_COMMANDS | CAMERA_COMMANDS | MOUNT_COMMANDS
# what ArduPilot says at WARNING (the others' words are INFO)
_WARNING_COMMANDS = MOUNT_COMMANDS


def _int(v: float) -> int:
    """A float parameter as the integer field AP_Mission stores it in (NaN, infinity: 0)."""
    return int(v) if math.isfinite(v) and abs(v) < 2 ** 31 else 0


class Payload:
    def __init__(self) -> None:
        self.servos = ServoRelay()
        self.camera = Camera()
        self.mount = Mount()

    def update(self, t: float, st, home, params, in_auto: bool, rc_valid: bool = False) -> None:
        """At the control rate: the repeat events, the camera's triggering, the gimbal."""
        if self.servos.repeating:
            self.servos.update(t)
        self.camera.update(t, st, home, params, in_auto)
        self.mount.update(t, st, home, params, rc_valid)

    def command(self, cmd: int, p: list[float], x: int, t: float, st, home, params, y: int = 0, z: float = 0.0,
                frame: int = C.MAV_FRAME_GLOBAL_RELATIVE_ALT, mission: bool = False,
                source: tuple[int, int] = (0, 0)) -> tuple[int, str | None, int]:
        """(MAV_RESULT, a STATUSTEXT ArduPilot says or None, its severity). `mission`: a mission's
        item (ArduPlane runs DO_MOUNT_CONTROL and DO_GIMBAL_MANAGER_PITCHYAW items a little
        differently); `source`: the sender's (sysid, compid)."""
        severity = C.MAV_SEVERITY_WARNING if cmd in _WARNING_COMMANDS else C.MAV_SEVERITY_INFO
        result, text = self._command(cmd, p, x, t, st, home, params, y, z, frame, mission, source)
        return result, text, severity

    def _command(self, cmd, p, x, t, st, home, params, y, z, frame, mission, source) -> tuple[int, str | None]:
        ok = C.MAV_RESULT_ACCEPTED
        if cmd in MOUNT_COMMANDS:
            return self.mount.command(cmd, p, x, y, z, frame, home, params, mission, source)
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
