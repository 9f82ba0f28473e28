"""Output channels and relays a mission or a ground station sets, as ArduPilot's
AP_ServoRelayEvents does: DO_SET_SERVO, DO_REPEAT_SERVO, DO_SET_RELAY, DO_REPEAT_RELAY.

Pure: time (simulator seconds) is an argument, nothing is read from a clock. `update(t)` runs the
repeat event (ArduPilot's update_events, called every control step here as at 50 Hz there).

What ArduPilot does, and this module with it:
- DO_SET_SERVO / DO_REPEAT_SERVO are refused on a channel something else drives (its
  SERVOn_FUNCTION is not Disabled, RCPassThru, RCINn, sprayer or gripper), saying
  "ServoRelayEvent: Channel N is already in use"; a channel out of 1..16 is refused silently.
  Here channels 1 and 2 carry SERVO1_FUNCTION and SERVO2_FUNCTION (the surfaces; Disabled frees
  them), channel 4 is the throttle (ArduPlane's function 70: always in use), channels 3 and 5-16
  drive nothing (Disabled: free).
- A new DO_SET_SERVO on the channel a repeat is toggling cancels the repeat.
- DO_REPEAT_SERVO: `count` cycles of `period` seconds, each half at the PWM then half at
  SERVOn_TRIM, starting at once with the PWM; a negative count repeats for ever.
- Relays 0-5 (MAVLink's relay instance) act only when RELAYn_FUNCTION is 1 (Relay); a refused
  relay command says nothing. DO_SET_RELAY state 1 on, 0 off, anything else toggles;
  DO_REPEAT_RELAY toggles the relay `count` times two, every half `period`.

Where this differs: ArduPilot also needs RELAYn_PIN set (a GPIO); there are no pins here, so the
function alone says the relay is there. A channel never set reports no pulse (0).
"""
from __future__ import annotations

from .params import BY_NAME

NUM_CHANNELS = 16
NUM_RELAYS = 6
THROTTLE_FUNCTION = 70           # SRV_Channel::k_throttle
RELAY_FUNCTION = 1               # AP_Relay_Params::FUNCTION::RELAY
# SRV_Channel functions do_set_servo may override: k_none, k_manual (RCPassThru), the sprayer's
# pump and spinner, the gripper, and the RC pass-throughs RCIN1..RCIN16.
FREE_FUNCTIONS = frozenset({0, 1, 22, 23, 28, *range(51, 67)})


def in_use_text(channel: int) -> str:
    return f"ServoRelayEvent: Channel {channel} is already in use"


def channel_function(params, channel: int) -> int:
    """The SRV_Channel function driving output `channel` on this vehicle."""
    if channel in (1, 2):
        return int(params[f"SERVO{channel}_FUNCTION"])
    if channel == 4:
        return THROTTLE_FUNCTION
    return 0  # 3 and 5-16: nothing drives them


class ServoRelay:
    def __init__(self) -> None:
        self.pwm: dict[int, int] = {}            # channel -> PWM set by a command (µs)
        self.relays = [False] * NUM_RELAYS       # relay instance -> on
        # the repeat event: ("servo" | "relay", channel, PWM), its remaining half cycles (an odd
        # count: the trim half next; negative: for ever), the half period (s), the last toggle
        self._kind: str | None = None
        self._channel = 0
        self._value = 0
        self._repeat = 0
        self._half = 0.0
        self._last = 0.0
        self._params = None

    # --- servos ---
    def _servo_refusal(self, params, channel: int) -> tuple[bool, str | None] | None:
        if not 1 <= channel <= NUM_CHANNELS:
            return False, None
        if channel_function(params, channel) not in FREE_FUNCTIONS:
            return False, in_use_text(channel)
        return None

    def set_servo(self, params, channel: int, pwm: int) -> tuple[bool, str | None]:
        """DO_SET_SERVO: (done, what ArduPilot says, None for nothing)."""
        refused = self._servo_refusal(params, channel)
        if refused is not None:
            return refused
        if self._kind == "servo" and self._channel == channel:
            self._repeat = 0  # a repeat on this channel is cancelled
        self.pwm[channel] = _pwm(pwm)
        return True, None

    def repeat_servo(self, params, channel: int, pwm: int, count: int, period_s: float,
                     t: float) -> tuple[bool, str | None]:
        """DO_REPEAT_SERVO: toggle between `pwm` and SERVOn_TRIM, `count` cycles of `period_s`."""
        refused = self._servo_refusal(params, channel)
        if refused is not None:
            return refused
        self._start("servo", channel, _pwm(pwm), count, period_s, params)
        self.update(t)
        return True, None

    # --- relays ---
    def relay_enabled(self, params, relay: int) -> bool:
        return 0 <= relay < NUM_RELAYS and int(params[f"RELAY{relay + 1}_FUNCTION"]) == RELAY_FUNCTION

    def set_relay(self, params, relay: int, state: int) -> tuple[bool, str | None]:
        """DO_SET_RELAY: 1 on, 0 off, anything else toggles."""
        if not self.relay_enabled(params, relay):
            return False, None
        if self._kind == "relay" and self._channel == relay:
            self._repeat = 0
        self.relays[relay] = True if state == 1 else False if state == 0 else not self.relays[relay]
        return True, None

    def repeat_relay(self, params, relay: int, count: int, period_s: float, t: float) -> tuple[bool, str | None]:
        """DO_REPEAT_RELAY: toggle the relay every half `period_s`, `count` cycles."""
        if not self.relay_enabled(params, relay):
            return False, None
        self._start("relay", relay, 0, count, period_s, params)
        self.update(t)
        return True, None

    # --- the repeat event ---
    def _start(self, kind: str, channel: int, value: int, count: int, period_s: float, params) -> None:
        self._kind, self._channel, self._value = kind, channel, value
        self._repeat = 2 * int(count)
        self._half = max(0.0, period_s) / 2.0
        self._last = -float("inf")  # (ArduPilot's start_time_ms 0: the first toggle is now)
        self._params = params

    @property
    def repeating(self) -> bool:
        return self._repeat != 0

    def update(self, t: float) -> None:
        """At the control rate: the repeat's next half cycle when it is due."""
        if self._repeat == 0 or t - self._last < self._half - 1e-9:  # (sample times)
            return
        self._last = t
        if self._kind == "servo":
            if self._repeat & 1:
                self.pwm[self._channel] = trim(self._params, self._channel)
            else:
                self.pwm[self._channel] = self._value
        else:
            self.relays[self._channel] = not self.relays[self._channel]
        if self._repeat > 0:
            self._repeat -= 1
        else:
            self._repeat ^= 1  # for ever: flip between the two halves

    # --- reporting ---
    def output(self, channel: int, computed: int) -> int:
        """Output `channel`'s PWM: what a command set, else what the vehicle computed."""
        return self.pwm.get(channel, computed)

    def relay_masks(self, params) -> tuple[int, int]:
        """RELAY_STATUS's (on, present) bit masks."""
        on = present = 0
        for i in range(NUM_RELAYS):
            if self.relay_enabled(params, i):
                present |= 1 << i
                if self.relays[i]:
                    on |= 1 << i
        return on, present


def trim(params, channel: int) -> int:
    """SERVOn_TRIM; the surfaces' channels have none here (their centre is 1500 µs)."""
    name = f"SERVO{channel}_TRIM"
    return int(params[name]) if name in BY_NAME else 1500


def _pwm(value) -> int:
    return max(0, min(65535, int(value)))
