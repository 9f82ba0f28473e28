"""The executive's state derivative: actuators, propulsion, aerodynamics, gravity, ground, rigid body.

The simulator and the trim and linearisation tools all call this one function, so what is trimmed
and analysed is exactly what is flown. It and the integrator are compiled kernels (see jit.py):
plain functions of the state tuple, the held inputs and one airframe's constants. The state's 19
slots (rigid body, the two surfaces, motor, battery charge) are named in state.py.
"""
from __future__ import annotations

from typing import NamedTuple

from uavmath.constants import STANDARD_GRAVITY

from .aerodynamics import AeroConstants, aero_constants, loads as aero_loads
from .airframe import Airframe
from .ground import GroundConstants, any_touching, contact_loads, ground_constants
from .jit import jit, packed
from .propulsion import PropulsionConstants, propulsion_constants, propulsion_state
from .rigid_body import Inertia, dcm, inertia_of, normalized, rigid_body_derivative
from .servos import (ServoConstants, SurfaceConstants, accel as servo_accel, clamp as servo_clamp, servo_constants,
                     surface_constants)
from .state import (I_CHARGE, I_OMEGA, I_P, I_PD, I_PE, I_PN, I_Q, I_Q0, I_Q1, I_Q2, I_Q3, I_R, I_SURF1,
                    I_SURF1_RATE, I_SURF2, I_SURF2_RATE, I_U, I_V, I_W)


class Inputs(NamedTuple):
    """What the environment and the autopilot impose over one physics step."""
    surf1_cmd: float   # rad, commanded angle of surface 1 of the layout (elevon: left)
    surf2_cmd: float   # rad, surface 2 (elevon: right)
    throttle: float    # 0..1
    v_battery: float   # V, terminal voltage held over the step
    wind_n: float      # m/s, NED wind at the aircraft
    wind_e: float
    wind_d: float
    rho: float         # kg/m^3
    ground_d: float = 0.0  # m, NED down of the ground under the aircraft (0: home's altitude)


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


class ModelConstants(NamedTuple):
    """Every constant of one airframe's model, gathered once; the kernels only do arithmetic."""
    aero: AeroConstants
    propulsion: PropulsionConstants
    ground: GroundConstants
    servos: ServoConstants
    surfaces: SurfaceConstants
    inertia: Inertia
    mass: float
    weight: float


def model_constants(af: Airframe):
    """The airframe's ModelConstants, packed for the kernels (jit.packed): read as mc[0]."""
    return packed(ModelConstants(aero_constants(af), propulsion_constants(af), ground_constants(af),
                                 servo_constants(af), surface_constants(af), inertia_of(af, af.rotor_inertia),
                                 float(af.mass),
                                 float(af.mass * STANDARD_GRAVITY)))


@jit
def derivative(mc, x, inp: Inputs):
    """(dx/dt as a tuple in state order, Aux at x); mc from model_constants."""
    m = mc[0]
    r = dcm(x[I_Q0], x[I_Q1], x[I_Q2], x[I_Q3])
    r0, r1, r2, r3, r4, r5, r6, r7, r8 = r
    surf1_cmd, surf2_cmd, throttle, v_battery, wn, we, wd, rho, ground_d = inp
    # Air-relative velocity in body axes: body velocity minus the wind rotated into the body.
    ur = x[I_U] - (r0 * wn + r3 * we + r6 * wd)
    vr = x[I_V] - (r1 * wn + r4 * we + r7 * wd)
    wr = x[I_W] - (r2 * wn + r5 * we + r8 * wd)
    s1, s2, omega = x[I_SURF1], x[I_SURF2], x[I_OMEGA]
    k = m.surfaces  # the layout's unmixing (for elevons 0.5, 0.5, 0.5, -0.5: exactly 0.5 (l + r) etc.)
    de, da = k.ke1 * s1 + k.ke2 * s2, k.ka1 * s1 + k.ka2 * s2
    fxa, fya, fza, la, ma, na, va, alpha, beta = aero_loads(
        m.aero, rho, ur, vr, wr, x[I_P], x[I_Q], x[I_R], de, da)
    omega_dot, thrust, motor_torque, _, motor_current, battery_current, _ = propulsion_state(
        m.propulsion, omega, throttle, v_battery, ur, rho)
    gfx, gfy, gfz, glx, gly, glz, touching = contact_loads(m.ground, x, r, ground_d)
    fx = fxa + thrust + gfx
    fy = fya + gfy
    fz = fza + gfz
    mg = m.weight
    b0, b1, b2, b3, b4, b5, b6, b7, b8, b9, b10, b11, b12 = rigid_body_derivative(
        m.inertia, x, r,
        fx + mg * r6, fy + mg * r7, fz + mg * r8,
        la - motor_torque + glx, ma + gly, na + glz, omega)
    s1_rate, s2_rate = x[I_SURF1_RATE], x[I_SURF2_RATE]
    dx = (b0, b1, b2, b3, b4, b5, b6, b7, b8, b9, b10, b11, b12,
          s1_rate, servo_accel(m.servos, s1, s1_rate, surf1_cmd),
          s2_rate, servo_accel(m.servos, s2, s2_rate, surf2_cmd),
          omega_dot, battery_current / 3600.0)
    mass = m.mass
    aux = Aux((fx / mass, fy / mass, fz / mass), va, alpha, beta, ur, thrust, motor_current,
              battery_current, de, da, touching)
    return dx, aux


@jit
def _stage(x, h: float, k):
    """x + h k for the N_STATE-float state, spelled out (tuples, for the compiler and for speed)."""
    x0, x1, x2, x3, x4, x5, x6, x7, x8, x9, x10, x11, x12, x13, x14, x15, x16, x17, x18 = x
    k0, k1, k2, k3, k4, k5, k6, k7, k8, k9, k10, k11, k12, k13, k14, k15, k16, k17, k18 = k
    return (x0 + h * k0, x1 + h * k1, x2 + h * k2, x3 + h * k3, x4 + h * k4, x5 + h * k5, x6 + h * k6,
            x7 + h * k7, x8 + h * k8, x9 + h * k9, x10 + h * k10, x11 + h * k11, x12 + h * k12,
            x13 + h * k13, x14 + h * k14, x15 + h * k15, x16 + h * k16, x17 + h * k17, x18 + h * k18)


@jit
def rk4(mc, x, inp: Inputs, dt: float):
    """One classical RK4 step with inputs held: (new state, Aux at the start)."""
    h = 0.5 * dt
    k1, aux = derivative(mc, x, inp)
    k2 = derivative(mc, _stage(x, h, k1), inp)[0]
    k3 = derivative(mc, _stage(x, h, k2), inp)[0]
    k4 = derivative(mc, _stage(x, dt, k3), inp)[0]
    # x + dt/6 (k1 + k4) + dt/3 (k2 + k3), through _stage to keep the 19-fold spelling once
    return _stage(_stage(x, dt / 6.0, _stage(k1, 1.0, k4)), dt / 3.0, _stage(k2, 1.0, k3)), aux


@jit
def _limits(m: ModelConstants, x):
    """After a step: unit quaternion, servo travel and rate limits, a motor that does not reverse."""
    q0, q1, q2, q3 = normalized(x[I_Q0], x[I_Q1], x[I_Q2], x[I_Q3])
    s1, s1_rate = servo_clamp(m.servos, x[I_SURF1], x[I_SURF1_RATE])
    s2, s2_rate = servo_clamp(m.servos, x[I_SURF2], x[I_SURF2_RATE])
    omega = x[I_OMEGA] if x[I_OMEGA] > 0.0 else 0.0
    return (x[I_PN], x[I_PE], x[I_PD], x[I_U], x[I_V], x[I_W], q0, q1, q2, q3, x[I_P], x[I_Q], x[I_R],
            s1, s1_rate, s2, s2_rate, omega, x[I_CHARGE])


@jit
def integrate(mc, x, inputs: tuple, dt: float, n: int):
    """Up to n RK4 steps of dt with `inputs` (the fields of Inputs, as a plain tuple) held,
    stopping after the first step that ends touching the ground (the caller checks for a crash).
    Returns (state, (battery current, airspeed) at the start of the last step, the fields of Aux
    at the end (`[:]` of it), steps taken, touching). Plain tuples across the call: each NamedTuple that crosses
    between Python and the compiled code costs about a microsecond, more than a physics step."""
    m = mc[0]
    inp = Inputs(*inputs)
    aux = derivative(mc, x, inp)[1]
    for i in range(n):
        x, aux = rk4(mc, x, inp, dt)
        x = _limits(m, x)
        if any_touching(m.ground, x, inp.ground_d):
            return x, (aux.battery_current, aux.airspeed), derivative(mc, x, inp)[1][:], i + 1, True
    return x, (aux.battery_current, aux.airspeed), derivative(mc, x, inp)[1][:], n, False



class Model:
    """One airframe's model for the analysis tools (trim, linearisation): the derivative of any
    sequence of N_STATE numbers, with the constants gathered once."""

    def __init__(self, af: Airframe) -> None:
        self.af = af
        self.constants = model_constants(af)

    def derivative(self, x, inp: Inputs, want_aux: bool = False):
        dx, aux = derivative(self.constants, tuple(map(float, x)), Inputs(*map(float, inp)))
        return (dx, aux) if want_aux else dx
