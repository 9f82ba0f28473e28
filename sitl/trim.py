"""Trim: the steady flight condition for a given airspeed, climb angle and turn radius.

Unknowns: alpha, beta, roll, elevator, aileron, throttle and motor speed. Equations: the rigid-body
accelerations (u, v, w, p, q, r) and the motor's speed derivative vanish, evaluated by the same
`Model.derivative` the simulator integrates. The flying wing has no rudder, so sideslip and bank
are outcomes of the balance (the propeller's torque is trimmed by aileron, its yaw by sideslip).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.optimize import least_squares

from uavmath.atmosphere import isa
from uavmath.constants import STANDARD_GRAVITY
from uavmath.rotations import euler_to_quat
from uavmath.surfaces import mix

from .airframe import Airframe
from .aerodynamics import coefficients
from .battery import battery_constants, voltage
from .dynamics import Inputs, Model, derivative
from .jit import jit, packed
from .servos import surface_layout
from .state import I_CHARGE, I_OMEGA, I_P, I_PD, I_Q, I_R, I_SURF1, I_SURF2, I_U, I_V, I_W, N_STATE, QUAT

TRIM_ALTITUDE_AGL = 100.0  # m: clear of the ground; density is taken at home altitude + this


@dataclass(frozen=True)
class TrimCondition:
    airspeed: float            # m/s
    climb: float = 0.0         # rad, flight-path angle in the air mass
    turn_radius: float = math.inf  # m, positive turns right, negative left, inf straight
    altitude_amsl: float = 20.0 + TRIM_ALTITUDE_AGL
    battery_charge: float = 1.0  # state of charge the trim is computed at (full pack by default)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.airspeed) and 3.0 <= self.airspeed <= 60.0):
            raise ValueError(f"airspeed {self.airspeed!r} m/s is outside [3, 60]")
        if not (math.isfinite(self.climb) and abs(self.climb) <= math.radians(30.0)):
            raise ValueError(f"climb angle {math.degrees(self.climb)!r} deg is outside [-30, 30]")
        if math.isnan(self.turn_radius) or abs(self.turn_radius) < 5.0:
            raise ValueError(f"turn radius {self.turn_radius!r} m must be at least 5 m in magnitude (or inf)")

    @property
    def turn_rate(self) -> float:
        return 0.0 if math.isinf(self.turn_radius) else self.airspeed * math.cos(self.climb) / self.turn_radius


@dataclass(frozen=True)
class TrimResult:
    airspeed_mps: float
    climb_deg: float
    turn_radius_m: float | None
    alpha_deg: float
    beta_deg: float
    roll_deg: float
    pitch_deg: float
    elevator_deg: float   # the paper's sign: positive de gives a nose-down moment
    aileron_deg: float
    throttle: float
    thrust_N: float
    motor_rad_s: float
    motor_rpm: float
    current_A: float      # from the battery, including avionics
    voltage_V: float
    power_W: float        # electrical power drawn from the battery
    shaft_power_W: float
    CL: float
    CD: float
    lift_to_drag: float
    endurance_min: float  # holding this condition from the trim's charge down to the reserve
    endurance_reserve_pct: float
    residual: float       # norm of the scaled accelerations at the solution
    feasible: bool
    problems: tuple[str, ...]

    @property
    def unknowns(self) -> list[float]:
        """(alpha, beta, roll, elevator, aileron, throttle, motor speed) in SI, as trim_state takes."""
        return [math.radians(self.alpha_deg), math.radians(self.beta_deg), math.radians(self.roll_deg),
                math.radians(self.elevator_deg), math.radians(self.aileron_deg), self.throttle, self.motor_rad_s]

    def as_dict(self) -> dict:
        d = asdict(self)
        d["problems"] = list(self.problems)
        return d


def pitch_for_climb(alpha: float, beta: float, phi: float, gamma: float) -> float:
    """Pitch angle giving flight-path angle gamma (Stevens & Lewis, eq. 3.6-13)."""
    a = math.cos(alpha) * math.cos(beta)
    b = math.sin(phi) * math.sin(beta) + math.cos(phi) * math.sin(alpha) * math.cos(beta)
    sg = math.sin(gamma)
    return math.atan2(a * b + sg * math.sqrt(max(a * a - sg * sg + b * b, 0.0)), a * a - sg * sg)


def trim_state(af: Airframe, cond: TrimCondition, z) -> tuple[list[float], Inputs]:
    """State and inputs for unknowns z = (alpha, beta, phi, de, da, throttle, omega)."""
    alpha, beta, phi, de, da, thr, omega = (float(v) for v in z)
    theta = pitch_for_climb(alpha, beta, phi, cond.climb)
    v = cond.airspeed
    x = [0.0] * N_STATE
    x[I_PD] = -TRIM_ALTITUDE_AGL
    x[I_U] = v * math.cos(alpha) * math.cos(beta)
    x[I_V] = v * math.sin(beta)
    x[I_W] = v * math.sin(alpha) * math.cos(beta)
    x[QUAT] = euler_to_quat(phi, theta, 0.0)
    psi_dot = cond.turn_rate
    x[I_P] = -psi_dot * math.sin(theta)
    x[I_Q] = psi_dot * math.sin(phi) * math.cos(theta)
    x[I_R] = psi_dot * math.cos(phi) * math.cos(theta)
    s1, s2 = mix(surface_layout(af), de, da)
    x[I_SURF1], x[I_SURF2] = s1, s2
    x[I_OMEGA] = omega
    x[I_CHARGE] = (1.0 - cond.battery_charge) * af.batt_C
    _, _, rho = isa(cond.altitude_amsl)
    return x, Inputs(s1, s2, thr, 0.0, 0.0, 0.0, 0.0, rho)


@jit
def _balanced(mc, bk, x, inp):
    """(the battery's terminal voltage, dx/dt) at state x with inputs inp (plain tuples): the
    voltage depends (weakly, R = 6 mOhm) on the current it supplies, so three fixed-point passes.
    One compiled call, as the trim's solver evaluates it about a hundred times."""
    s1, s2, thr, v, wn, we, wd, rho, ground_d = inp
    current = 0.0
    for _ in range(3):
        v = voltage(bk[0], x[I_CHARGE], current)
        dx, aux = derivative(mc, x, Inputs(s1, s2, thr, v, wn, we, wd, rho, ground_d))
        current = aux.battery_current
    return v, dx


def _with_voltage(af: Airframe, model: Model, x, inp: Inputs) -> Inputs:
    v, _ = _balanced(model.constants, packed(battery_constants(af)), tuple(map(float, x)), tuple(map(float, inp)))
    return inp._replace(v_battery=v)


def trim(af: Airframe, cond: TrimCondition) -> TrimResult:
    model = Model(af)
    mc, bk = model.constants, packed(battery_constants(af))
    # Residuals scaled to comparable sizes: accelerations per g, angular accelerations per rad/s^2,
    # motor torque imbalance per 0.01 N m.
    def residual(z):
        x, inp = trim_state(af, cond, z)
        _, dx = _balanced(mc, bk, tuple(x), tuple(inp))  # trim_state's numbers are floats
        g = STANDARD_GRAVITY
        return [dx[I_U] / g, dx[I_V] / g, dx[I_W] / g, dx[I_P], dx[I_Q], dx[I_R],
                dx[I_OMEGA] * af.rotor_inertia / 0.01]

    omega0 = math.sqrt(0.05 * 0.5 * 1.225 * cond.airspeed ** 2 * af.S / af.KT)
    bounds = ([-0.5, -0.5, -1.4, -1.0, -1.0, -0.5, 0.0], [0.8, 0.5, 1.4, 1.0, 1.0, 1.5, 1e4])
    sol = None
    # From a low throttle the solver can slide into the stopped-propeller corner (throttle at its
    # bound, omega 0) and stop there: a few aircraft inside the seed's 95 % bounds do. Start again
    # from more throttle before calling the condition untrimmable.
    for throttle0 in (0.4, 0.6, 0.8):
        z0 = [0.06, 0.0, 0.0, -0.05, 0.0, throttle0, omega0]
        # A trim converges in 10-25 evaluations and a near-stall residual settles in about 150;
        # only a condition with no trim runs to the limit (2000 took 15 s to say so).
        attempt = least_squares(residual, z0, xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=300, bounds=bounds)
        if sol is None or np.linalg.norm(attempt.fun) < np.linalg.norm(sol.fun):
            sol = attempt
        if np.linalg.norm(sol.fun) <= 1e-6:
            break
    alpha, beta, phi, de, da, thr, omega = (float(v) for v in sol.x)
    x, inp = trim_state(af, cond, sol.x)
    inp = _with_voltage(af, model, x, inp)
    _, aux = model.derivative(x, inp, want_aux=True)
    from .propulsion import propulsion
    prop = propulsion(af, omega, thr, inp.v_battery, aux.u_rel, inp.rho)
    k = af.b / (2.0 * cond.airspeed), af.c / (2.0 * cond.airspeed)
    cl, cd, *_ = coefficients(af, alpha, beta, k[0] * x[I_P], k[1] * x[I_Q], k[0] * x[I_R], de, da)
    theta = pitch_for_climb(alpha, beta, phi, cond.climb)
    res = float(np.linalg.norm(sol.fun))
    problems = []
    if res > 1e-6:
        problems.append(f"no steady solution (residual {res:.2e})")
    if not 0.0 <= thr <= 1.0:
        problems.append(f"needs throttle {thr:.2f}, outside 0..1")
    travel = af.servo_travel
    needed = max(map(abs, mix(surface_layout(af), de, da)))  # the surface that moves most
    if needed > travel:
        problems.append(f"needs {math.degrees(needed):.1f} deg of surface, travel is {math.degrees(travel):.1f}")
    if alpha > af.alpha_stall:
        problems.append(f"alpha {math.degrees(alpha):.1f} deg is past the stall ({math.degrees(af.alpha_stall):.1f})")
    p_motor = thr * prop.motor_current / af.esc_efficiency * inp.v_battery
    endurance = endurance_minutes(af, p_motor, cond.battery_charge) if not problems else 0.0
    return TrimResult(
        cond.airspeed, math.degrees(cond.climb), None if math.isinf(cond.turn_radius) else cond.turn_radius,
        math.degrees(alpha), math.degrees(beta), math.degrees(phi), math.degrees(theta),
        math.degrees(de), math.degrees(da), thr, prop.thrust, omega, omega * 30.0 / math.pi,
        prop.battery_current, inp.v_battery, inp.v_battery * prop.battery_current, prop.shaft_power,
        cl, cd, cl / cd if cd > 0 else math.inf, endurance, 100.0 * af.batt_reserve, res,
        not problems, tuple(problems))


def trimmed_point(af: Airframe, cond: TrimCondition):
    """(trim result, model, state, inputs) at a feasible trim, for linearisation."""
    result = trim(af, cond)
    if not result.feasible:
        raise ValueError(f"no feasible trim at {cond.airspeed} m/s: " + "; ".join(result.problems))
    model = Model(af)
    x, inp = trim_state(af, cond, result.unknowns)
    return result, model, x, _with_voltage(af, model, x, inp)


def endurance_minutes(af: Airframe, motor_power_w: float, charge: float = 1.0, n: int = 400) -> float:
    """Minutes to draw the pack from `charge` down to the reserve at constant motor power.

    The current rises as the Shepherd voltage falls: dt = d(it) / I(it), I = P/V(it, I) + I_avionics.
    """
    it0 = (1.0 - charge) * af.batt_C
    it1 = (1.0 - af.batt_reserve) * af.batt_C
    if it1 <= it0:
        return 0.0
    return _endurance_minutes(packed(battery_constants(af)), float(af.avionics_current), float(motor_power_w),
                              float(it0), float(it1), n)


@jit
def _endurance_minutes(bk, avionics_current: float, motor_power_w: float, it0: float, it1: float, n: int) -> float:
    """endurance_minutes' integral from it0 to it1 (A h), in n midpoint steps: 1600 voltages, compiled."""
    k = bk[0]
    h = (it1 - it0) / n
    hours = 0.0
    for j in range(n):
        it = it0 + (j + 0.5) * h
        current = motor_power_w / k.batt_E0 + avionics_current
        for _ in range(4):
            v = voltage(k, it, current)
            if v <= 0.0:
                return 60.0 * hours
            current = motor_power_w / v + avionics_current
        hours += h / current
    return 60.0 * hours
