"""RC input as ArduPilot reads it, from RC_CHANNELS_OVERRIDE and MANUAL_CONTROL alone: this
vehicle has no receiver, as an ArduPilot SITL user with no simulated RC who flies with MAVProxy's
`rc 3 1500`. Pure: time and parameters are arguments.

What it follows (libraries/RC_Channel, GCS_Common.cpp, ArduPlane/radio.cpp):

- An override per channel (16, ArduPilot's NUM_RC_CHANNELS). In RC_CHANNELS_OVERRIDE, chan1-8
  UINT16_MAX means "leave as is" and 0 "release"; chan9-18 0 and UINT16_MAX mean "leave as is",
  UINT16_MAX-1 "release" (the MAVLink spec, GCS_MAVLINK::handle_rc_channels_override). An
  override lapses RC_OVERRIDE_TIME after it was sent (-1: never; 0: overrides are ignored).
- A channel's PWM (radio_in) takes an override each time new override input arrives, if the
  override is still in force. With no receiver underneath a released or lapsed override leaves
  the last PWM where it was (RC_Channel::update has nothing else to read): what lapses is the
  input, and Plane notices that as no valid RC for 1 s, its RC failsafe.
- Sticks as RC_Channel reads them: roll, pitch and yaw -1..1 about RCn_TRIM beyond RCn_DZ
  (norm_input_dz), throttle 0..1 from RCn_MIN + RCn_DZ to RCn_MAX (pwm_to_range_dz);
  RCn_REVERSED flips either. RCMAP_* says which channel is which. Pitch: a high PWM is nose up
  (ArduPlane's FBWA: a positive pitch input asks for LIM_PITCH_MAX).
- MANUAL_CONTROL becomes overrides of the RCMAP channels (GCS_MAVLINK_Plane's
  handle_manual_control_axes): x is pitch with forward positive (so reversed), y roll, z
  throttle 0..1000, r yaw; INT16_MAX releases the axis.
- Plane's throttle failsafe (control_failsafe): the throttle channel at or below THR_FS_VALUE
  (above it, reversed), or no valid RC input for 1 s, counted at 50 Hz: on after 10 reads
  ("Throttle failsafe on"), off after 3 good ones ("Throttle failsafe off"). Only once RC input
  has been seen (has_had_rc_override): this vehicle has no receiver protocol, so before that
  there is nothing whose loss could be noticed (ArduPilot SITL always has its simulated RC).
- The flight-mode switch (RC_Channel::read_mode_switch): the FLTMODE_CH channel's PWM in six
  bands, a position that holds for 200 ms (debounce_completed) and differs from the last one
  taken picks FLTMODEn; below 900 or from 2200 it is no position. Read only while the input is
  valid (RC_Channels_Plane::has_valid_input: no failsafe, counter at 0).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

NUM_CHANNELS = 16
UINT16_MAX = 65535
INT16_MAX = 32767
VALID_RC_TIMEOUT_S = 1.0     # Plane::rc_failsafe_active: no valid RC frame for a second
FAILSAFE_ON_COUNT = 10       # control_failsafe's counter, at read_radio's 50 Hz
FAILSAFE_RECOVER_COUNT = 3
SWITCH_DEBOUNCE_S = 0.2      # RC_Channel's SWITCH_DEBOUNCE_TIME_MS
# RC_Channel::read_mode_switch's bands: upper PWM bound (exclusive) of positions 1..5; 6 above
MODE_BANDS = (1231, 1361, 1491, 1621, 1750)


def switch_position(pwm: int) -> int | None:
    """FLTMODE position 1..6 of a PWM, None outside 900..2200 (ArduPilot's error condition)."""
    if pwm <= 900 or pwm >= 2200:
        return None
    for i, upper in enumerate(MODE_BANDS):
        if pwm < upper:
            return i + 1
    return 6


def norm_input_dz(pwm: int, lo: float, hi: float, trim: float, dz: float, reversed_: bool) -> float:
    """RC_Channel::norm_input_dz: -1..1 about trim, 0 within the dead zone."""
    dz_min, dz_max = trim - dz, trim + dz
    if pwm < dz_min and dz_min > lo:
        v = (pwm - dz_min) / (dz_min - lo)
    elif pwm > dz_max and hi > dz_max:
        v = (pwm - dz_max) / (hi - dz_max)
    else:
        v = 0.0
    return max(-1.0, min(1.0, -v if reversed_ else v))


def range_input_dz(pwm: int, lo: float, hi: float, dz: float, reversed_: bool) -> float:
    """RC_Channel::pwm_to_range_dz as a fraction: 0 up to MIN + DZ, 1 at MAX."""
    r = max(lo, min(hi, pwm))
    if reversed_:
        r = hi - (r - lo)
    low = lo + dz
    return max(0.0, min(1.0, (r - low) / (hi - low))) if r > low and hi > low else 0.0


@dataclass(frozen=True)
class Sticks:
    roll: float      # -1..1, right positive
    pitch: float     # -1..1, nose up positive
    throttle: float  # 0..1
    yaw: float       # -1..1, right positive


class RcInput:
    """The override channels, the throttle failsafe's counter and the mode switch's debounce."""

    def __init__(self) -> None:
        self.radio_in = [0] * NUM_CHANNELS           # PWM each channel reads (0: never had input)
        self._override = [0] * NUM_CHANNELS          # 0: no override
        self._override_t = [-math.inf] * NUM_CHANNELS
        self.has_had_override = False
        self.last_input_t: float | None = None       # the last new valid input, throttle OK or not
        self.last_valid_t: float | None = None       # failsafe.last_valid_rc_ms
        self.failsafe = False                        # failsafe.rc_failsafe
        self._counter = 0                            # failsafe.throttle_counter
        self._switch: int | None = None              # the position last taken
        self._debounce: int | None = None
        self._edge_t = 0.0

    # --- input ------------------------------------------------------------------------------
    def override(self, t: float, chans, params) -> None:
        """RC_CHANNELS_OVERRIDE's chan1_raw..chan18_raw (channels 17 and 18 are not read)."""
        for i, v in enumerate(list(chans)[:NUM_CHANNELS]):
            v = int(v)
            if i < 8:
                if v != UINT16_MAX:
                    self._set(i, v, t)
            elif v not in (0, UINT16_MAX):
                self._set(i, 0 if v == UINT16_MAX - 1 else v, t)
        self._read(t, params)

    def manual_control(self, t: float, x: int, y: int, z: int, r: int, params) -> None:
        """MANUAL_CONTROL as ArduPlane takes it: overrides of the RCMAP channels."""
        for axis, value, offset, scale, rev in (("ROLL", y, 1000, 2000, False), ("PITCH", x, 1000, 2000, True),
                                                ("THROTTLE", z, 0, 1000, False), ("YAW", r, 1000, 2000, False)):
            ch = int(params["RCMAP_" + axis]) - 1
            pwm = 0
            if value != INT16_MAX:
                lo, hi = params[f"RC{ch + 1}_MIN"], params[f"RC{ch + 1}_MAX"]
                pwm = int(lo + (hi - lo) * ((-value if rev else value) + offset) / scale)
            self._set(ch, max(0, min(UINT16_MAX - 2, pwm)), t)
        self._read(t, params)

    def clear_overrides(self) -> None:
        """RC_Channels::clear_overrides (the long failsafe: control reverts to the receiver)."""
        self._override = [0] * NUM_CHANNELS

    def _set(self, i: int, v: int, t: float) -> None:
        self._override[i] = v
        self._override_t[i] = t
        self.has_had_override = True

    def has_override(self, i: int, t: float, params) -> bool:
        timeout = params["RC_OVERRIDE_TIME"]
        if self._override[i] == 0 or timeout == 0:
            return False
        return timeout < 0 or t - self._override_t[i] < timeout

    def _read(self, t: float, params) -> None:
        """RC_Channels::read_input with new overrides, then Plane::read_radio's bookkeeping."""
        success = False
        for i in range(NUM_CHANNELS):
            if self.has_override(i, t, params):
                self.radio_in[i] = self._override[i]
                success = True
        if success:
            self.last_input_t = t
            if self.throttle_ok(params):
                self.last_valid_t = t

    # --- what is read -----------------------------------------------------------------------
    def pwm(self, channel: int) -> int:
        """Channel 1..16's PWM."""
        return self.radio_in[channel - 1]

    def throttle_ok(self, params) -> bool:
        """Plane::rc_throttle_value_ok."""
        if not params["THR_FAILSAFE"]:
            return True
        ch = int(params["RCMAP_THROTTLE"])
        pwm, fs = self.pwm(ch), params["THR_FS_VALUE"]
        return pwm < fs if params[f"RC{ch}_REVERSED"] else pwm > fs

    def failsafe_condition(self, t: float, params) -> bool:
        """Plane::rc_failsafe_active."""
        if not self.throttle_ok(params):
            return True
        return self.last_valid_t is None or t - self.last_valid_t > VALID_RC_TIMEOUT_S

    def sticks(self, t: float, params) -> Sticks | None:
        """The four inputs through RCMAP; None with no valid input (then ArduPlane's
        control_failsafe holds the sticks at trim and the throttle at zero)."""
        if not self.has_had_override or self.failsafe_condition(t, params):
            return None

        def channel(axis: str) -> tuple:
            n = int(params["RCMAP_" + axis])
            return (self.pwm(n), params[f"RC{n}_MIN"], params[f"RC{n}_MAX"], params[f"RC{n}_TRIM"],
                    params[f"RC{n}_DZ"], bool(params[f"RC{n}_REVERSED"]))

        roll, pitch, yaw = (norm_input_dz(*channel(a)) for a in ("ROLL", "PITCH", "YAW"))
        pwm, lo, hi, _, dz, rev = channel("THROTTLE")
        return Sticks(roll, pitch, range_input_dz(pwm, lo, hi, dz, rev), yaw)

    # --- at the loop rate -------------------------------------------------------------------
    def update_failsafe(self, t: float, params) -> str | None:
        """Plane::control_failsafe, once per 50 Hz read: its text when the failsafe turns on or
        off ("Throttle failsafe on"), else None."""
        if (not params["THR_FAILSAFE"] and not self.failsafe) or not self.has_had_override:
            return None
        if self.failsafe_condition(t, params):
            self._counter = min(self._counter + 1, FAILSAFE_ON_COUNT)
            if self._counter == FAILSAFE_ON_COUNT and not self.failsafe:
                self.failsafe = True
                return "Throttle failsafe on"
        elif self._counter > 0:
            self._counter = min(self._counter - 1, FAILSAFE_RECOVER_COUNT)
            if self._counter == 1:
                return "Throttle failsafe off"
            if self._counter == 0:
                self.failsafe = False
        return None

    @property
    def valid(self) -> bool:
        """RC_Channels_Plane::has_valid_input."""
        return self.has_had_override and not self.failsafe and self._counter == 0

    def mode_switch(self, t: float, params) -> int | None:
        """The FLTMODEn mode to switch to now, or None (no valid input, no position, no change)."""
        if not self.valid:
            return None
        pos = switch_position(self.pwm(int(params["FLTMODE_CH"])))
        if pos is None:
            return None
        if pos == self._switch:
            self._debounce = pos
            return None
        if self._debounce != pos:
            self._debounce, self._edge_t = pos, t
            return None
        if t - self._edge_t < SWITCH_DEBOUNCE_S:
            return None
        self._switch = pos
        return int(params[f"FLTMODE{pos}"])
