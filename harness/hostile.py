"""Hostile MAVLink traffic for robustness tests, from a seeded random.Random: every byte a frame has
is packed by pymavlink (bad frames are pymavlink frames truncated or with their CRC broken).

Categories (`CATEGORIES`): random bytes, truncated frames, bad CRCs, MAVLink 1 and MAVLink 2 frames of
every message of the ardupilotmega dialect with random, extreme, NaN and infinite field values of
the right type and array length. Some fields are steered towards what the vehicle acts on (our
system id, real parameter names, the commands it handles) so the handlers run, not only parsers.
"""
from __future__ import annotations

import math
import random
import struct

from pymavlink.dialects.v20 import ardupilotmega as mavlink

INT_RANGES = {
    "int8_t": (-2**7, 2**7 - 1), "uint8_t": (0, 2**8 - 1), "int16_t": (-2**15, 2**15 - 1),
    "uint16_t": (0, 2**16 - 1), "int32_t": (-2**31, 2**31 - 1), "uint32_t": (0, 2**32 - 1),
    "int64_t": (-2**63, 2**63 - 1), "uint64_t": (0, 2**64 - 1), "uint8_t_mavlink_version": (0, 255),
}
FLOAT_EXTREMES = (0.0, -0.0, 1.0, -1.0, math.nan, math.inf, -math.inf, 3.4028234e38, -3.4028234e38,
                  1.4e-45, 1e7, -1e7, 90.0, -180.0)
DOUBLE_EXTREMES = FLOAT_EXTREMES + (1.7976931348623157e308, 5e-324)
# what the vehicle acts on: commands it handles (and a few it does not)
COMMANDS = (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_CMD_MISSION_START,
            mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_DO_REPOSITION,
            mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_CMD_DO_SET_HOME, mavlink.MAV_CMD_DO_SET_MISSION_CURRENT,
            mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 0, 65535)
CATEGORIES = ("random_bytes", "truncated", "bad_crc", "mavlink1", "mavlink2")


def _param_names():
    from autopilot.params import TABLE
    return [p.name.encode() for p in TABLE]


class Hostile:
    def __init__(self, rng: random.Random, system_id: int = 1) -> None:
        self.rng = rng
        self.system_id = system_id
        self.classes = [mavlink.mavlink_map[k] for k in sorted(mavlink.mavlink_map)]
        self.param_names = _param_names()
        self.mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)

    # --- field values -------------------------------------------------------------------------
    def _scalar(self, ftype: str, name: str):
        r = self.rng
        if ftype in ("float", "double"):
            if r.random() < 0.5:
                return r.choice(DOUBLE_EXTREMES if ftype == "double" else FLOAT_EXTREMES)
            return r.uniform(-1e4, 1e4) if r.random() < 0.7 else r.uniform(-3e38, 3e38)
        lo, hi = INT_RANGES[ftype]
        if name in ("target_system",) and r.random() < 0.6:
            return r.choice((0, self.system_id))
        if name == "command" and r.random() < 0.5:
            return r.choice(COMMANDS)
        if r.random() < 0.4:
            return r.choice((lo, hi, 0, 1, min(hi, 2), max(lo, -1)))
        return r.randint(lo, hi)

    def _value(self, ftype: str, length: int, name: str):
        r = self.rng
        if ftype == "char":
            if name == "param_id" and r.random() < 0.3:
                return r.choice(self.param_names)
            n = max(1, length)
            return bytes(r.randrange(256) for _ in range(r.randint(0 if length else 1, n)))
        if length:
            return [self._scalar(ftype, name) for _ in range(length)]
        return self._scalar(ftype, name)

    def message(self, cls):
        """An instance of the pymavlink message class with hostile field values."""
        lengths = [cls.array_lengths[cls.orders[i]] for i in range(len(cls.fieldnames))]
        args = [self._value(t, n, name) for name, t, n in zip(cls.fieldnames, cls.fieldtypes, lengths)]
        return cls(*args)

    # --- frames -------------------------------------------------------------------------------
    def frame(self, cls=None, mavlink1: bool = False) -> bytes | None:
        """A packed frame of a random (or the given) message; None when MAVLink 1 cannot carry it."""
        cls = cls or self.rng.choice(self.classes)
        if mavlink1 and cls.id > 255:
            return None
        try:
            data = self.message(cls).pack(self.mav, force_mavlink1=mavlink1)
        except (struct.error, OverflowError, ValueError, TypeError):
            return None  # a value pymavlink cannot pack (counted by the caller as not sent)
        self.mav.seq = (self.mav.seq + 1) % 256
        return data

    def random_bytes(self) -> bytes:
        r = self.rng
        data = bytes(r.randrange(256) for _ in range(r.randint(1, 300)))
        if r.random() < 0.3:  # start like a frame, so the parser goes past the magic byte
            data = bytes([r.choice((0xFD, 0xFE))]) + data
        return data

    def truncated(self) -> bytes:
        f = None
        while f is None:
            f = self.frame()
        return f[:self.rng.randint(1, len(f) - 1)]

    def bad_crc(self) -> bytes:
        f = None
        while f is None:
            f = self.frame()
        b = bytearray(f)
        i = len(b) - 2 - self.rng.randint(0, 1)  # one of the two CRC bytes (unsigned frames)
        b[i] ^= self.rng.randint(1, 255)
        return bytes(b)

    def sample(self, category: str) -> bytes | None:
        if category == "random_bytes":
            return self.random_bytes()
        if category == "truncated":
            return self.truncated()
        if category == "bad_crc":
            return self.bad_crc()
        return self.frame(mavlink1=category == "mavlink1")

    def every_message(self, variants: int, mavlink1: bool):
        """`variants` frames of each message of the dialect (MAVLink 1: those with ids < 256)."""
        for cls in self.classes:
            for _ in range(variants):
                f = self.frame(cls, mavlink1)
                if f is not None:
                    yield f
