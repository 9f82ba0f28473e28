"""The executive's state derivative: actuators, propulsion, aerodynamics, gravity, ground, rigid body.

The simulator and the trim and linearisation tools all call this one function, so what is trimmed
and analysed is exactly what is flown. State (19 floats):
    0-12  rigid body (see rigid_body.py)
    13,14 left elevon angle and rate    15,16 right elevon angle and rate
    17    motor speed omega (rad/s)     18    battery charge drawn (A h)
"""
from __future__ import annotations

from typing import NamedTuple

from uavmath.rotations import quat_to_dcm

from .aerodynamics import Aerodynamics
from .airframe import Airframe
from .ground import Ground
from .propulsion import Propulsion
from .rigid_body import Inertia, rigid_body_derivative
from .servos import Servos

G = 9.80665
N_STATE = 19
I_LEFT, I_RIGHT, I_OMEGA, I_CHARGE = 13, 15, 17, 18


class Inputs(NamedTuple):
    """What the environment and the autopilot impose over one physics step."""
    left_cmd: float    # rad, commanded left elevon angle
    right_cmd: float   # rad
    throttle: float    # 0..1
    v_battery: float   # V, terminal voltage held over the step
    wind_n: float      # m/s, NED wind at the aircraft
    wind_e: float
    wind_d: float
    rho: float         # kg/m^3


class Aux(NamedTuple):
    """Quantities derived at a state, for sensors and telemetry."""
    specific_force: tuple[float, float, float]  # body, m/s^2: what an accelerometer measures
    airspeed: float
    alpha: float
    beta: float
    u_rel: float        # body-x component of the air-relative velocity (what a pitot sees)
    thrust: float
    motor_current: float
    battery_current: float
    elevator: float
    aileron: float
    touching: bool


class Model:
    """The executive's derivative for one airframe. Each domain's model is built here once, with its
    constants read from the airframe, so the four evaluations per RK4 step only do arithmetic."""

    def __init__(self, af: Airframe) -> None:
        self.af = af
        self.inertia = Inertia(af, af.rotor_inertia)
        self.aero = Aerodynamics(af)
        self.propulsion = Propulsion(af)
        self.ground = Ground(af)
        self.servos = Servos(af)
        self.mass = af.mass
        self.weight = af.mass * G

    def derivative(self, x, inp: Inputs, want_aux: bool = False):
        r = quat_to_dcm(x[6], x[7], x[8], x[9])
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = r
        left_cmd, right_cmd, throttle, v_battery, wn, we, wd, rho = inp
        # Air-relative velocity in body axes: body velocity minus the wind rotated into the body.
        ur = x[3] - (r0 * wn + r3 * we + r6 * wd)
        vr = x[4] - (r1 * wn + r4 * we + r7 * wd)
        wr = x[5] - (r2 * wn + r5 * we + r8 * wd)
        left, right, omega = x[I_LEFT], x[I_RIGHT], x[I_OMEGA]
        de, da = 0.5 * (left + right), 0.5 * (left - right)  # servos.unmix_elevons
        fxa, fya, fza, la, ma, na, va, alpha, beta = self.aero.loads(
            rho, ur, vr, wr, x[10], x[11], x[12], de, da)
        omega_dot, thrust, motor_torque, _, motor_current, battery_current, _ = self.propulsion.state(
            omega, throttle, v_battery, ur, rho)
        gfx, gfy, gfz, glx, gly, glz, touching = self.ground.loads(x, r)
        fx = fxa + thrust + gfx
        fy = fya + gfy
        fz = fza + gfz
        mg = self.weight
        dx = rigid_body_derivative(
            self.inertia, x, r,
            fx + mg * r6, fy + mg * r7, fz + mg * r8,
            la - motor_torque + glx, ma + gly, na + glz, omega)
        servo_accel = self.servos.accel
        left_rate, right_rate = x[I_LEFT + 1], x[I_RIGHT + 1]
        dx += (left_rate, servo_accel(left, left_rate, left_cmd),
               right_rate, servo_accel(right, right_rate, right_cmd),
               omega_dot, battery_current / 3600.0)
        if not want_aux:
            return dx
        m = self.mass
        aux = Aux((fx / m, fy / m, fz / m), va, alpha, beta, ur, thrust, motor_current,
                  battery_current, de, da, touching)
        return dx, aux


def _stage(x: list[float], h: float, k: list[float]) -> list[float]:
    """x + h k for the 19-float state, spelled out: a comprehension over zip(x, k) costs half as much
    again, and this runs three times per physics step."""
    x0, x1, x2, x3, x4, x5, x6, x7, x8, x9, x10, x11, x12, x13, x14, x15, x16, x17, x18 = x
    k0, k1, k2, k3, k4, k5, k6, k7, k8, k9, k10, k11, k12, k13, k14, k15, k16, k17, k18 = k
    return [x0 + h * k0, x1 + h * k1, x2 + h * k2, x3 + h * k3, x4 + h * k4, x5 + h * k5, x6 + h * k6,
            x7 + h * k7, x8 + h * k8, x9 + h * k9, x10 + h * k10, x11 + h * k11, x12 + h * k12,
            x13 + h * k13, x14 + h * k14, x15 + h * k15, x16 + h * k16, x17 + h * k17, x18 + h * k18]


def rk4(model: Model, x: list[float], inp: Inputs, dt: float) -> tuple[list[float], Aux]:
    """One classical RK4 step with inputs held; also returns the derived quantities at the start."""
    f = model.derivative
    h = 0.5 * dt
    k1, aux = f(x, inp, True)
    k2 = f(_stage(x, h, k1), inp)
    k3 = f(_stage(x, h, k2), inp)
    k4 = f(_stage(x, dt, k3), inp)
    h6 = dt / 6.0
    return [a + h6 * (b + 2.0 * (c + d) + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4)], aux
