"""The paper's cascaded stability controllers (Wang et al. 2021, Sec. 4.1, Appendix B).

    longitudinal:  altitude --PID--> pitch --PID--> pitch rate --PID--> elevator
    lateral:       course   --PID--> roll  --PID--> roll rate  --PID--> aileron
    throttle:      airspeed --PID--> throttle (about the trim throttle)

Seven loops, one PID class. Elevator follows the paper's sign (positive = trailing edge down,
nose down), so the pitch-rate loop's "nose up" output is negated. Aileron is positive for a right
roll. The vehicle mixes the two onto its output channels (uavmath.surfaces, control/mixer.py).
Every gain and limit comes in through `LoopGains` and `Limits`, built from the parameter table.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from uavmath.constants import STANDARD_GRAVITY as G

from .pid import PID


@dataclass(frozen=True)
class Gains:
    kp: float
    ki: float
    kd: float


@dataclass(frozen=True)
class LoopGains:
    pitch_rate: Gains
    pitch: Gains
    altitude: Gains
    roll_rate: Gains
    roll: Gains
    course: Gains
    airspeed: Gains


@dataclass(frozen=True)
class Limits:
    surface: float           # rad, surface travel available to each of elevator and aileron
    roll: float              # rad, bank limit
    pitch_max: float         # rad
    pitch_min: float         # rad (negative)
    roll_rate: float         # rad/s, roll-rate command limit
    pitch_rate: float        # rad/s, pitch-rate command limit
    climb_rate: float        # m/s, max climb rate: limits the pitch command
    sink_rate: float         # m/s, max sink rate
    altitude_zone: float     # m, altitude error beyond which the altitude loop saturates (zone scheme)
    throttle_min: float
    throttle_max: float
    throttle_trim: float
    airspeed_min: float      # m/s: below it the pitch command is relieved to protect from stall
    stall_prevention: bool = True  # STALL_PREVENTION: bank limit and minimum airspeed by load factor


@dataclass(frozen=True)
class Surfaces:
    elevator: float  # rad, + nose down
    aileron: float   # rad, + roll right
    throttle: float  # 0..1


# TECS's underspeed: the pitch that holds AIRSPEED_MIN at full throttle. A pitch change dtheta
# changes the flight path alike, so dV/dt ~ -g dtheta; PI on the speed error then closes
# s^2 + g kp s + g ki = 0, chosen for wn 0.5 rad/s and damping 0.9 (slower than the pitch loop).
UNDERSPEED_KP = 0.09    # rad per m/s
UNDERSPEED_KI = 0.025   # rad/s per m/s
UNDERSPEED_THROTTLE = 0.95   # of THR_MAX: "at full throttle", as TECS's underspeed test ...
UNDERSPEED_SPEED = 0.9       # of AIRSPEED_MIN: ... and "below the minimum" (AP_TECS::_detect_underspeed)


class StabilityController:
    def __init__(self, gains: LoopGains, limits: Limits) -> None:
        self.limits = limits
        self.underspeed = False     # flying pitch for airspeed (altitude_to_pitch)
        self._speed_pitch = 0.0     # its integrator, rad
        self._throttle = 0.0        # the last throttle command
        L = limits
        self.pitch_rate = PID(0, 0, 0, -L.surface, L.surface)
        self.pitch = PID(0, 0, 0, -L.pitch_rate, L.pitch_rate)
        self.altitude = PID(0, 0, 0, L.pitch_min, L.pitch_max)
        self.roll_rate = PID(0, 0, 0, -L.surface, L.surface)
        self.roll = PID(0, 0, 0, -L.roll_rate, L.roll_rate)
        self.course = PID(0, 0, 0, -L.roll, L.roll, wrap_error=True)
        self.airspeed = PID(0, 0, 0, L.throttle_min - L.throttle_trim, L.throttle_max - L.throttle_trim)
        self.set_gains(gains)

    def set_gains(self, gains: LoopGains) -> None:
        self.gains = gains
        for name in ("pitch_rate", "pitch", "altitude", "roll_rate", "roll", "course", "airspeed"):
            g = getattr(gains, name)
            getattr(self, name).set_gains(g.kp, g.ki, g.kd)

    def loops(self) -> dict[str, PID]:
        return {n: getattr(self, n) for n in ("pitch_rate", "pitch", "altitude", "roll_rate", "roll",
                                               "course", "airspeed")}

    def reset(self) -> None:
        for pid in self.loops().values():
            pid.reset()
        self.underspeed = False

    def start_at_trim(self, pitch: float, roll: float, elevator: float, aileron: float, throttle: float) -> None:
        """Integrators set so that, with every error zero, the loops hold this steady wings-level
        trim (the outputs the integrators would otherwise wind up to over many seconds)."""
        self.reset()
        self.altitude.set_integrator(pitch)        # pitch command at zero altitude error
        self.pitch_rate.set_integrator(-elevator)  # the rate loop's output is nose-up
        self.course.set_integrator(roll)
        self.roll_rate.set_integrator(aileron)
        self.airspeed.set_integrator(throttle - self.limits.throttle_trim)

    # --- inner loops: attitude to surfaces --------------------------------------------------
    def attitude(self, dt: float, roll: float, pitch: float, p: float, q: float, r: float,
                 airspeed: float, roll_cmd: float, pitch_cmd: float) -> tuple[float, float]:
        """(elevator, aileron) holding a roll and pitch command."""
        L = self.limits
        lim = min(L.roll, self.bank_limit(airspeed))
        roll_cmd = max(-lim, min(lim, roll_cmd))
        pitch_cmd = max(L.pitch_min, min(L.pitch_max, pitch_cmd))
        # Roll: the gyro rate is the roll loop's derivative, the rate loop differentiates p.
        p_cmd = self.roll.update(roll_cmd, roll, dt, measurement_rate=p)
        aileron = self.roll_rate.update(p_cmd, p, dt)
        # Pitch: in a banked turn the body pitches at (g/V) tan(phi) sin(phi) just to turn.
        v = max(airspeed, 1.0)
        q_turn = G / v * math.tan(max(-1.2, min(1.2, roll))) * math.sin(roll)
        q_cmd = self.pitch.update(pitch_cmd, pitch, dt, ff=q_turn, measurement_rate=q)
        nose_up = self.pitch_rate.update(q_cmd, q, dt)
        return -nose_up, aileron

    def hold_attitude_integrators(self) -> None:
        """Zero the attitude loops' integrators: on the ground before the throw nothing they do
        moves the wing, and what they would wind up to there kicks the first second of flight
        (ArduPlane's stabilize() zeroes its roll, pitch and yaw integrators alike)."""
        self.roll.set_integrator(0.0)
        self.roll_rate.set_integrator(0.0)
        self.pitch.set_integrator(0.0)
        self.pitch_rate.set_integrator(0.0)

    def bank_limit(self, airspeed: float) -> float:
        """Stall protection: a bank of phi needs a load factor 1/cos(phi), which raises the stall
        speed by its square root; keep (V / airspeed_min)^2 >= 1/cos(phi), with 10 deg always allowed."""
        if not self.limits.stall_prevention:
            return self.limits.roll
        n = (max(airspeed, 0.0) / self.limits.airspeed_min) ** 2
        return max(math.radians(10.0), math.acos(min(1.0, 1.0 / n)) if n > 1.0 else 0.0)

    def airspeed_floor(self, roll_cmd: float, airspeed: float) -> float:
        """The least airspeed to command in a bank of roll_cmd: AIRSPEED_MIN times the square root
        of its load factor, as ArduPlane's TECS raises its minimum when STALL_PREVENTION is set (the
        stall speed rises so in a turn; a slow DO_CHANGE_SPEED would otherwise stall the turns)."""
        L = self.limits
        if not L.stall_prevention:
            return L.airspeed_min
        phi = min(abs(roll_cmd), L.roll, self.bank_limit(airspeed))
        return L.airspeed_min / math.sqrt(math.cos(phi))

    # --- outer loops ----------------------------------------------------------------------
    def course_to_roll(self, dt: float, course_cmd: float, course: float, roll_ff: float = 0.0) -> float:
        return self.course.update(course_cmd, course, dt, ff=roll_ff)

    def altitude_to_pitch(self, dt: float, altitude_cmd: float, altitude: float, climb_rate: float,
                          airspeed: float) -> float:
        """Pitch command from altitude, with the zone scheme and climb-rate and stall limits."""
        L = self.limits
        # Zone scheme: far from the target the loop sees a clamped error, so it commands the
        # pitch limit without winding its integrator up; the climb rate caps that pitch.
        err = max(-L.altitude_zone, min(L.altitude_zone, altitude_cmd - altitude))
        pitch = self.altitude.update(altitude + err, altitude, dt, measurement_rate=climb_rate)
        v = max(airspeed, 1.0)
        pitch = min(pitch, math.asin(min(1.0, L.climb_rate / v)) + 0.05)
        pitch = max(pitch, -math.asin(min(1.0, L.sink_rate / v)))
        if airspeed < L.airspeed_min:  # underspeed: trade height for speed
            pitch = min(pitch, L.pitch_max * max(0.0, 1.0 - (L.airspeed_min - airspeed) / 3.0))
        return self._underspeed_pitch(dt, pitch, airspeed)

    def _underspeed_pitch(self, dt: float, pitch: float, airspeed: float) -> float:
        """ArduPlane's TECS underspeed: at full throttle and below 0.9 AIRSPEED_MIN (a stopped or
        weak motor, a climb too steep for it) height can no longer be had without losing speed, so the
        pitch is flown for airspeed alone and the aircraft glides at AIRSPEED_MIN instead of
        stalling. It ends once the height loop asks for less pitch than the speed allows and the
        speed is a metre per second above the minimum."""
        L = self.limits
        err = airspeed - L.airspeed_min
        if not self.underspeed:
            if airspeed >= UNDERSPEED_SPEED * L.airspeed_min or self._throttle < UNDERSPEED_THROTTLE * L.throttle_max:
                return pitch
            self.underspeed = True
            self._speed_pitch = pitch
        self._speed_pitch = max(L.pitch_min, min(L.pitch_max, self._speed_pitch + UNDERSPEED_KI * err * dt))
        speed_pitch = max(L.pitch_min, min(L.pitch_max, self._speed_pitch + UNDERSPEED_KP * err))
        if pitch <= speed_pitch and err > 1.0:
            self.underspeed = False
        return min(pitch, speed_pitch)

    def takeoff_pitch(self, airspeed: float, cruise: float, pitch_min: float, roll_error: float) -> float:
        """Pitch command of the takeoff climb. ArduPlane's TECS flies pitch for airspeed alone in
        its takeoff stage (speed weighting 2), never below the takeoff's minimum pitch; here the
        command rises with airspeed from that minimum at AIRSPEED_MIN to the pitch limit
        (PTCH_LIM_MAX_DEG) at the cruise speed, so a slow throw or a gust that takes speed away lowers the nose
        instead of stalling the wing. Then ArduPlane's stall prevention for hand launches: the
        demand shrinks by cos^2 of the roll error, roll first when a crosswind throw rolls it."""
        L = self.limits
        top = max(pitch_min, L.pitch_max)
        frac = max(0.0, min(1.0, (airspeed - L.airspeed_min) / max(cruise - L.airspeed_min, 1.0)))
        pitch = pitch_min + (top - pitch_min) * frac
        return pitch * math.cos(min(abs(roll_error), math.pi / 2)) ** 2

    def airspeed_to_throttle(self, dt: float, airspeed_cmd: float, airspeed: float,
                             accel: float | None = None) -> float:
        L = self.limits
        delta = self.airspeed.update(airspeed_cmd, airspeed, dt, measurement_rate=accel)
        self._throttle = max(L.throttle_min, min(L.throttle_max, L.throttle_trim + delta))
        return self._throttle


PAPER_GAINS = LoopGains(  # Appendix B, read as SI: rad, rad/s, m, m/s in; rad or throttle fraction out
    pitch_rate=Gains(0.3889, 7.5461, 0.0661),
    pitch=Gains(8.2978, 0.2536, 0.1088),
    altitude=Gains(0.6879, 0.2373, 0.1282),
    roll_rate=Gains(0.2631, 5.5033, 0.047),
    roll=Gains(22.2973, 0.0329, 0.7683),
    course=Gains(1.02, 0.0011, 0.0),
    airspeed=Gains(1.4665, 0.0, 0.2171),
)
