"""The paper's cascaded stability controllers (Wang et al. 2021, Sec. 4.1, Appendix B).

    longitudinal:  altitude --PID--> pitch --PID--> pitch rate --PID--> elevator
    lateral:       course   --PID--> roll  --PID--> roll rate  --PID--> aileron
    throttle:      airspeed --PID--> throttle (about the trim throttle)

Seven loops, one PID arithmetic (pid.py). Elevator follows the paper's sign (positive = trailing edge down,
nose down), so the pitch-rate loop's "nose up" output is negated. Aileron is positive for a right
roll. The vehicle mixes the two onto its output channels (uavmath.surfaces, control/mixer.py).
Every gain and limit comes in through `LoopGains` and `Limits`, built from the parameter table.

The loops run in compiled kernels (numba: kernels.py) over the controller's arrays: the
seven PIDs' rows, the limits as floats, and the controller's own memory (TECS's underspeed and
the last throttle). `StabilityController` checks the inputs, hands the arrays in, and names what
it holds; `step` is one 50 Hz step of all seven loops in one call (the Monte Carlo's step tests).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uavmath.constants import STANDARD_GRAVITY as G

from .kernels import kernels
from .pid import PID, WIDTH, pid_update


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


# The limits as the kernels read them: Limits' fields in this order.
(SURFACE, ROLL, PITCH_MAX, PITCH_MIN, ROLL_RATE, PITCH_RATE, CLIMB_RATE, SINK_RATE, ALTITUDE_ZONE, THROTTLE_MIN,
 THROTTLE_MAX, THROTTLE_TRIM, AIRSPEED_MIN, STALL_PREVENTION) = range(14)
# The PIDs' rows, and the controller's memory: flying pitch for airspeed, its integrator (rad),
# the last throttle command.
LOOPS = ("pitch_rate", "pitch", "altitude", "roll_rate", "roll", "course", "airspeed")
R_PITCH_RATE, R_PITCH, R_ALTITUDE, R_ROLL_RATE, R_ROLL, R_COURSE, R_AIRSPEED = range(7)
UNDERSPEED, SPEED_PITCH, THROTTLE = range(3)
BANK_FLOOR = math.radians(10.0)   # the bank always allowed by the stall protection


def _packed(L: Limits) -> np.ndarray:
    return np.array([float(getattr(L, name)) for name in Limits.__dataclass_fields__])


def _min(a: float, b: float) -> float:
    return b if b < a else a   # Python's min(a, b), signed zeros included


def _max(a: float, b: float) -> float:
    return b if b > a else a   # Python's max(a, b)


def bank_limit_for(airspeed: float, airspeed_min: float, roll_limit: float, stall_prevention: bool) -> float:
    """Stall protection: a bank of phi needs a load factor 1/cos(phi), which raises the stall
    speed by its square root; keep (V / airspeed_min)^2 >= 1/cos(phi), with 10 deg always allowed."""
    if not stall_prevention:
        return roll_limit
    n = (_max(airspeed, 0.0) / airspeed_min) ** 2
    return _max(BANK_FLOOR, math.acos(_min(1.0, 1.0 / n)) if n > 1.0 else 0.0)


def attitude_loops(P, L, dt, roll, pitch, p, q, r, airspeed, roll_cmd, pitch_cmd):
    """(elevator, aileron) holding a roll and pitch command."""
    lim = _min(L[ROLL], bank_limit_for(airspeed, L[AIRSPEED_MIN], L[ROLL], L[STALL_PREVENTION] != 0.0))
    roll_cmd = _max(-lim, _min(lim, roll_cmd))
    pitch_cmd = _max(L[PITCH_MIN], _min(L[PITCH_MAX], pitch_cmd))
    # Roll: the gyro rate is the roll loop's derivative, the rate loop differentiates p.
    p_cmd = pid_update(P[R_ROLL], roll_cmd, roll, dt, 0.0, p, True)
    aileron = pid_update(P[R_ROLL_RATE], p_cmd, p, dt, 0.0, 0.0, False)
    # Pitch: in a banked turn the body pitches at (g/V) tan(phi) sin(phi) just to turn.
    v = _max(airspeed, 1.0)
    q_turn = G / v * math.tan(_max(-1.2, _min(1.2, roll))) * math.sin(roll)
    q_cmd = pid_update(P[R_PITCH], pitch_cmd, pitch, dt, q_turn, q, True)
    nose_up = pid_update(P[R_PITCH_RATE], q_cmd, q, dt, 0.0, 0.0, False)
    return -nose_up, aileron


def altitude_loop(P, L, S, dt, altitude_cmd, altitude, climb_rate, airspeed):
    """Pitch command from altitude, with the zone scheme and climb-rate and stall limits."""
    # Zone scheme: far from the target the loop sees a clamped error, so it commands the
    # pitch limit without winding its integrator up; the climb rate caps that pitch.
    zone = L[ALTITUDE_ZONE]
    err = _max(-zone, _min(zone, altitude_cmd - altitude))
    pitch = pid_update(P[R_ALTITUDE], altitude + err, altitude, dt, 0.0, climb_rate, True)
    v = _max(airspeed, 1.0)
    pitch = _min(pitch, math.asin(_min(1.0, L[CLIMB_RATE] / v)) + 0.05)
    pitch = _max(pitch, -math.asin(_min(1.0, L[SINK_RATE] / v)))
    if airspeed < L[AIRSPEED_MIN]:  # underspeed: trade height for speed
        pitch = _min(pitch, L[PITCH_MAX] * _max(0.0, 1.0 - (L[AIRSPEED_MIN] - airspeed) / 3.0))
    return underspeed_pitch(L, S, dt, pitch, airspeed)


def underspeed_pitch(L, S, dt, pitch, airspeed):
    """ArduPlane's TECS underspeed: at full throttle and below 0.9 AIRSPEED_MIN (a stopped or
    weak motor, a climb too steep for it) height can no longer be had without losing speed, so the
    pitch is flown for airspeed alone and the aircraft glides at AIRSPEED_MIN instead of
    stalling. It ends once the height loop asks for less pitch than the speed allows and the
    speed is a metre per second above the minimum."""
    err = airspeed - L[AIRSPEED_MIN]
    if S[UNDERSPEED] == 0.0:
        if airspeed >= UNDERSPEED_SPEED * L[AIRSPEED_MIN] or S[THROTTLE] < UNDERSPEED_THROTTLE * L[THROTTLE_MAX]:
            return pitch
        S[UNDERSPEED] = 1.0
        S[SPEED_PITCH] = pitch
    S[SPEED_PITCH] = _max(L[PITCH_MIN], _min(L[PITCH_MAX], S[SPEED_PITCH] + UNDERSPEED_KI * err * dt))
    speed_pitch = _max(L[PITCH_MIN], _min(L[PITCH_MAX], S[SPEED_PITCH] + UNDERSPEED_KP * err))
    if pitch <= speed_pitch and err > 1.0:
        S[UNDERSPEED] = 0.0
    return _min(pitch, speed_pitch)


def airspeed_loop(P, L, S, dt, airspeed_cmd, airspeed, accel, has_accel):
    delta = pid_update(P[R_AIRSPEED], airspeed_cmd, airspeed, dt, 0.0, accel, has_accel)
    S[THROTTLE] = _max(L[THROTTLE_MIN], _min(L[THROTTLE_MAX], L[THROTTLE_TRIM] + delta))
    return S[THROTTLE]


def course_loop(P, dt, course_cmd, course, roll_ff):
    return pid_update(P[R_COURSE], course_cmd, course, dt, roll_ff, 0.0, False)


def all_loops(P, L, S, dt, airspeed_cmd, course_cmd, altitude_cmd, airspeed, course, altitude, climb_rate,
              roll, pitch, p, q, r):
    """One step of the three outer loops and the attitude loops: (elevator, aileron, throttle)."""
    roll_cmd = course_loop(P, dt, course_cmd, course, 0.0)
    pitch_cmd = altitude_loop(P, L, S, dt, altitude_cmd, altitude, climb_rate, airspeed)
    throttle = airspeed_loop(P, L, S, dt, airspeed_cmd, airspeed, 0.0, False)
    elevator, aileron = attitude_loops(P, L, dt, roll, pitch, p, q, r, airspeed, roll_cmd, pitch_cmd)
    return elevator, aileron, throttle


def _check(where: str, names: str, values) -> None:
    """Every input finite before any state changes (one sum; the culprit named if not), dt > 0."""
    if math.isfinite(sum(values)) and values[0] > 0.0:
        return
    for name, v in zip(names.split(), values):
        if not math.isfinite(v):
            raise ValueError(f"{where}: {name} must be finite, got {v!r}")
    if not values[0] > 0.0:
        raise ValueError(f"{where}: dt must be > 0, got {values[0]!r}")


class StabilityController:
    def __init__(self, gains: LoopGains, limits: Limits) -> None:
        self._pids = np.zeros((len(LOOPS), WIDTH))
        self._mem = np.zeros(3)
        self.limits = limits
        L = limits
        rows = self._pids
        self.pitch_rate = PID(0, 0, 0, -L.surface, L.surface, row=rows[R_PITCH_RATE])
        self.pitch = PID(0, 0, 0, -L.pitch_rate, L.pitch_rate, row=rows[R_PITCH])
        self.altitude = PID(0, 0, 0, L.pitch_min, L.pitch_max, row=rows[R_ALTITUDE])
        self.roll_rate = PID(0, 0, 0, -L.surface, L.surface, row=rows[R_ROLL_RATE])
        self.roll = PID(0, 0, 0, -L.roll_rate, L.roll_rate, row=rows[R_ROLL])
        self.course = PID(0, 0, 0, -L.roll, L.roll, wrap_error=True, row=rows[R_COURSE])
        self.airspeed = PID(0, 0, 0, L.throttle_min - L.throttle_trim, L.throttle_max - L.throttle_trim,
                            row=rows[R_AIRSPEED])
        self.set_gains(gains)

    @property
    def limits(self) -> Limits:
        return self._limits

    @limits.setter
    def limits(self, limits: Limits) -> None:
        self._limits, self._lim = limits, _packed(limits)

    @property
    def underspeed(self) -> bool:
        """Flying pitch for airspeed (TECS's underspeed: altitude_to_pitch)."""
        return bool(self._mem[UNDERSPEED])

    def __deepcopy__(self, memo):
        # The PIDs are views of the controller's array: copied as one, rows kept its views.
        new = object.__new__(StabilityController)
        memo[id(self)] = new
        new.__dict__.update(self.__dict__)
        new._pids, new._mem, new._lim = self._pids.copy(), self._mem.copy(), self._lim.copy()
        for i, name in enumerate(LOOPS):
            pid = object.__new__(PID)
            pid.row = new._pids[i]
            setattr(new, name, pid)
        return new

    def set_gains(self, gains: LoopGains) -> None:
        self.gains = gains
        for name in LOOPS:
            g = getattr(gains, name)
            getattr(self, name).set_gains(g.kp, g.ki, g.kd)

    def loops(self) -> dict[str, PID]:
        return {n: getattr(self, n) for n in LOOPS}

    def reset(self) -> None:
        for pid in self.loops().values():
            pid.reset()
        self._mem[UNDERSPEED] = 0.0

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
        _check("attitude", "dt roll pitch p q r airspeed roll_cmd pitch_cmd",
               (dt, roll, pitch, p, q, r, airspeed, roll_cmd, pitch_cmd))
        e, a = kernels().attitude(self._pids, self._lim, float(dt), float(roll), float(pitch), float(p), float(q), float(r),
                         float(airspeed), float(roll_cmd), float(pitch_cmd))
        return float(e), float(a)

    def hold_attitude_integrators(self) -> None:
        """Zero the attitude loops' integrators: on the ground before the throw nothing they do
        moves the wing, and what they would wind up to there kicks the first second of flight
        (ArduPlane's stabilize() zeroes its roll, pitch and yaw integrators alike)."""
        self.roll.set_integrator(0.0)
        self.roll_rate.set_integrator(0.0)
        self.pitch.set_integrator(0.0)
        self.pitch_rate.set_integrator(0.0)

    def bank_limit(self, airspeed: float) -> float:
        """The bank the stall protection allows at this airspeed (bank_limit_for)."""
        L = self.limits
        return bank_limit_for(airspeed, L.airspeed_min, L.roll, L.stall_prevention)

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
        _check("course_to_roll", "dt course_cmd course roll_ff", (dt, course_cmd, course, roll_ff))
        return float(kernels().course(self._pids, float(dt), float(course_cmd), float(course), float(roll_ff)))

    def altitude_to_pitch(self, dt: float, altitude_cmd: float, altitude: float, climb_rate: float,
                          airspeed: float) -> float:
        """Pitch command from altitude, with the zone scheme, the climb-rate and stall limits and
        TECS's underspeed (altitude_loop)."""
        _check("altitude_to_pitch", "dt altitude_cmd altitude climb_rate airspeed",
               (dt, altitude_cmd, altitude, climb_rate, airspeed))
        return float(kernels().altitude(self._pids, self._lim, self._mem, float(dt), float(altitude_cmd), float(altitude),
                               float(climb_rate), float(airspeed)))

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
        _check("airspeed_to_throttle", "dt airspeed_cmd airspeed accel",
               (dt, airspeed_cmd, airspeed, 0.0 if accel is None else accel))
        return float(kernels().airspeed(self._pids, self._lim, self._mem, float(dt), float(airspeed_cmd), float(airspeed),
                               0.0 if accel is None else float(accel), accel is not None))

    def step(self, dt: float, airspeed_cmd: float, course_cmd: float, altitude_cmd: float, airspeed: float,
             course: float, altitude: float, climb_rate: float, roll: float, pitch: float, p: float, q: float,
             r: float) -> tuple[float, float, float]:
        """course_to_roll, altitude_to_pitch, airspeed_to_throttle and attitude in one call:
        (elevator, aileron, throttle)."""
        values = (dt, airspeed_cmd, course_cmd, altitude_cmd, airspeed, course, altitude, climb_rate, roll, pitch,
                  p, q, r)
        _check("step", "dt airspeed_cmd course_cmd altitude_cmd airspeed course altitude climb_rate roll pitch p q r",
               values)
        e, a, t = kernels().all(self._pids, self._lim, self._mem, *map(float, values))
        return float(e), float(a), float(t)


def warm_up() -> None:
    """Run each compiled kernel once on a throwaway controller, so its machine code is loaded (from
    numba's cache, or compiled) before the first frame waits on it."""
    c = StabilityController(PAPER_GAINS, Limits(0.4, 0.8, 0.4, -0.3, 1.0, 1.0, 5.0, 5.0, 10.0, 0.0, 1.0, 0.5, 12.0))
    c.step(0.02, 18.0, 0.0, 100.0, 18.0, 0.0, 100.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    c.attitude(0.02, 0.0, 0.0, 0.0, 0.0, 0.0, 18.0, 0.0, 0.0)
    c.course_to_roll(0.02, 0.0, 0.0)
    c.altitude_to_pitch(0.02, 100.0, 100.0, 0.0, 18.0)
    c.airspeed_to_throttle(0.02, 18.0, 18.0)
    c.pitch.update(0.0, 0.0, 0.02)


PAPER_GAINS = LoopGains(  # Appendix B, read as SI: rad, rad/s, m, m/s in; rad or throttle fraction out
    pitch_rate=Gains(0.3889, 7.5461, 0.0661),
    pitch=Gains(8.2978, 0.2536, 0.1088),
    altitude=Gains(0.6879, 0.2373, 0.1282),
    roll_rate=Gains(0.2631, 5.5033, 0.047),
    roll=Gains(22.2973, 0.0329, 0.7683),
    course=Gains(1.02, 0.0011, 0.0),
    airspeed=Gains(1.4665, 0.0, 0.2171),
)
