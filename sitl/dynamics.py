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

from .aerodynamics import aero_loads
from .airframe import Airframe
from .ground import ground_loads
from .propulsion import propulsion
from .rigid_body import Inertia, rigid_body_derivative
from .servos import servo_accel, unmix_elevons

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
    def __init__(self, af: Airframe) -> None:
        self.af = af
        self.inertia = Inertia(af, af.rotor_inertia)

    def derivative(self, x, inp: Inputs, want_aux: bool = False):
        af = self.af
        r = quat_to_dcm(x[6], x[7], x[8], x[9])
        wn, we, wd = inp.wind_n, inp.wind_e, inp.wind_d
        ur = x[3] - (r[0] * wn + r[3] * we + r[6] * wd)
        vr = x[4] - (r[1] * wn + r[4] * we + r[7] * wd)
        wr = x[5] - (r[2] * wn + r[5] * we + r[8] * wd)
        de, da = unmix_elevons(x[I_LEFT], x[I_RIGHT])
        fxa, fya, fza, la, ma, na, va, alpha, beta = aero_loads(
            af, inp.rho, ur, vr, wr, x[10], x[11], x[12], de, da)
        prop = propulsion(af, x[I_OMEGA], inp.throttle, inp.v_battery, ur, inp.rho)
        gfx, gfy, gfz, glx, gly, glz, touching = ground_loads(af, x, r)
        fx = fxa + prop.thrust + gfx
        fy = fya + gfy
        fz = fza + gfz
        mg = af.mass * G
        dx = rigid_body_derivative(
            self.inertia, x, r,
            fx + mg * r[6], fy + mg * r[7], fz + mg * r[8],
            la - prop.motor_torque + glx, ma + gly, na + glz, x[I_OMEGA])
        dx.append(x[I_LEFT + 1])
        dx.append(servo_accel(af, x[I_LEFT], x[I_LEFT + 1], inp.left_cmd))
        dx.append(x[I_RIGHT + 1])
        dx.append(servo_accel(af, x[I_RIGHT], x[I_RIGHT + 1], inp.right_cmd))
        dx.append(prop.omega_dot)
        dx.append(prop.battery_current / 3600.0)
        if not want_aux:
            return dx
        m = af.mass
        aux = Aux((fx / m, fy / m, fz / m), va, alpha, beta, ur, prop.thrust, prop.motor_current,
                  prop.battery_current, de, da, touching)
        return dx, aux


def rk4(model: Model, x: list[float], inp: Inputs, dt: float) -> tuple[list[float], Aux]:
    """One classical RK4 step with inputs held; also returns the derived quantities at the start."""
    f = model.derivative
    k1, aux = f(x, inp, True)
    k2 = f([a + 0.5 * dt * b for a, b in zip(x, k1)], inp)
    k3 = f([a + 0.5 * dt * b for a, b in zip(x, k2)], inp)
    k4 = f([a + dt * b for a, b in zip(x, k3)], inp)
    h6 = dt / 6.0
    return [a + h6 * (b + 2.0 * (c + d) + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4)], aux
