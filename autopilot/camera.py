"""The camera as ArduPilot's AP_Camera drives one (its Servo backend, CAM1_TYPE 1): a shot now
(DO_DIGICAM_CONTROL, a single IMAGE_START_CAPTURE), a shot every CAM1_TRIGG_DIST metres
(DO_SET_CAM_TRIGG_DIST, optionally one at once), a shot every so many seconds
(IMAGE_START_CAPTURE with an interval and a count), never two closer than CAM1_INTRVAL_MIN.

Each shot is a `Shot`: where the vehicle was, its attitude, the image number. The ground-station
services send it as CAMERA_FEEDBACK to every link, the onboard log writes it as CAM.

Pure: `update(t, ...)` at the control rate (ArduPilot's AP_Camera::update at 50 Hz) with the
simulator time and the vehicle's state; nothing reads a clock.

As AP_Camera_Backend: time triggering, when set, replaces distance triggering; distance
triggering starts from where the vehicle is when it is first checked, shoots once the vehicle is
CAM1_TRIGG_DIST from the last shot (horizontally), waits while the bank exceeds CAM_MAX_ROLL or
(CAM_AUTO_ONLY) outside AUTO; a shot within CAM1_INTRVAL_MIN of the last is held and taken as
soon as it may be. With CAM1_TYPE 0 (ArduPilot's default, and ArduPilot SITL's) there is no
camera: nothing shoots.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from itertools import islice

from uavmath.geodesy import ned_to_geodetic

KEEP_SHOTS = 1000  # the newest shots kept for the readers (the services, the log) to catch up


@dataclass(frozen=True)
class Shot:
    img_idx: int      # 1 for the first shot since boot (ArduPilot's image_index after the shot)
    t: float          # simulator time, s
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    alt_rel_m: float  # above home
    roll: float       # rad
    pitch: float      # rad
    yaw: float        # rad


class Camera:
    def __init__(self) -> None:
        self.image_index = 0
        self.shots: deque[Shot] = deque(maxlen=KEEP_SHOTS)
        self._last_shot_t = 0.0           # (ArduPilot's last_picture_time_ms starts at 0)
        self._last_pos: tuple[float, float] | None = None  # where distance is measured from
        self._pending = False             # a trigger held back by CAM1_INTRVAL_MIN
        self._interval_s = 0.0            # time triggering: the interval, and shots to go
        self._remaining = 0               # (-1: for ever)

    @staticmethod
    def present(params) -> bool:
        return int(params["CAM1_TYPE"]) != 0

    # --- what commands ask ---
    def take_picture(self, t: float, st, home, params) -> bool:
        """A shot now, if the camera may shoot (CAM1_INTRVAL_MIN since the last: else held)."""
        if not self.present(params) or st is None or home is None:
            return False
        if t - self._last_shot_t < params["CAM1_INTRVAL_MIN"]:
            self._pending = True
            return False
        self._pending = False
        self.image_index += 1
        self._last_shot_t = t
        self._last_pos = (st.pos[0], st.pos[1])
        lat, lon, alt = ned_to_geodetic(home, *st.pos)
        self.shots.append(Shot(self.image_index, t, lat, lon, alt, -st.pos[2], st.roll, st.pitch, st.yaw))
        return True

    def take_multiple(self, interval_s: float, count: int, params) -> bool:
        """A shot every `interval_s`, `count` of them (-1 for ever); False with no camera or no interval."""
        if not self.present(params) or not interval_s > 0:
            return False
        self._interval_s, self._remaining = interval_s, int(count)
        return True

    def stop_capture(self) -> None:
        self._interval_s, self._remaining = 0.0, 0

    # --- the control-rate update ---
    def update(self, t: float, st, home, params, in_auto: bool) -> None:
        if not self.present(params) or st is None or home is None:
            return
        if self._pending:
            self.take_picture(t, st, home, params)
        if self._remaining != 0:  # time triggering, which replaces distance triggering
            if t - self._last_shot_t > self._interval_s - 1e-9 and self.take_picture(t, st, home, params):
                if self._remaining > 0:
                    self._remaining -= 1
            return
        dist = params["CAM1_TRIGG_DIST"]
        if dist <= 0:
            self._last_pos = None
            return
        if params["CAM_AUTO_ONLY"] and not in_auto:
            return
        max_roll = params["CAM_MAX_ROLL"]
        if max_roll > 0 and abs(math.degrees(st.roll)) > max_roll:
            return
        here = (st.pos[0], st.pos[1])
        if self._last_pos is None:
            self._last_pos = here
            return
        if math.hypot(here[0] - self._last_pos[0], here[1] - self._last_pos[1]) >= dist:
            self.take_picture(t, st, home, params)

    # --- readers ---
    def since(self, img_idx: int) -> list[Shot]:
        """The shots after image `img_idx` still kept, oldest first."""
        n = min(self.image_index - img_idx, len(self.shots))
        if n <= 0:
            return []
        return list(islice(reversed(self.shots), n))[::-1]
