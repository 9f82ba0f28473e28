"""Electric propulsion: ESC, brushless DC motor, fixed-pitch propeller.

Thrust is the paper's T = KT omega^2. Shaft power is not the paper's KM omega^3, which is two orders
of magnitude below the thrust power T V at cruise (see the airframe file and docs/propulsion.md);
it comes from momentum theory with a propeller efficiency, so the energy balance holds at every
airspeed:  P_shaft = T (V + v_i) / eta,  v_i = -V/2 + sqrt(V^2/4 + T/(2 rho A)),  Q_prop = P/omega.
The ESC applies throttle * V_battery to the motor; the motor is a DC machine with back-EMF
omega/kv, winding resistance and a no-load current; the battery supplies throttle * I_motor / eta_esc.

`propulsion_constants(af)` gathers one airframe's derived constants once; `propulsion_state` is the
compiled kernel (see jit.py) the dynamics call; `propulsion(...)` is the same model as a one-off.
"""
from __future__ import annotations

import math
from typing import NamedTuple

from .airframe import Airframe
from .jit import jit


class PropulsionState(NamedTuple):
    omega_dot: float      # rad/s^2
    thrust: float         # N, along body x
    motor_torque: float   # N m, the motor's torque on the rotor (its reaction acts on the airframe)
    prop_torque: float    # N m, aerodynamic torque of the propeller
    motor_current: float  # A
    battery_current: float  # A, including avionics
    shaft_power: float    # W


class PropulsionConstants(NamedTuple):
    KT: float
    two_disk_area: float     # m^2, 2 A of the propeller disk (momentum theory)
    prop_efficiency: float
    kv: float                # rad/s per V
    resistance: float        # ohm
    friction: float          # N m, the no-load current's friction torque
    rotor_inertia: float     # kg m^2
    esc_efficiency: float
    avionics_current: float  # A


def disk_area(af: Airframe) -> float:
    return 0.25 * math.pi * af.prop_diameter ** 2


def propulsion_constants(af: Airframe) -> PropulsionConstants:
    return PropulsionConstants(
        float(af.KT), 2.0 * disk_area(af), float(af.prop_efficiency), float(af.motor_kv),
        float(af.motor_resistance), af.motor_no_load_current / af.motor_kv, float(af.rotor_inertia),
        float(af.esc_efficiency), float(af.avionics_current))


@jit
def shaft_power_of(k: PropulsionConstants, thrust: float, v_axial: float, rho: float) -> float:
    v = v_axial if v_axial > 0.0 else 0.0
    v_i = -0.5 * v + math.sqrt(0.25 * v * v + thrust / (rho * k.two_disk_area))
    return thrust * (v + v_i) / k.prop_efficiency


@jit
def propulsion_state(k: PropulsionConstants, omega: float, throttle: float, v_battery: float,
                     v_axial: float, rho: float):
    """(omega_dot, thrust, motor_torque, prop_torque, motor_current, battery_current, shaft_power)."""
    if omega < 0.0:
        omega = 0.0
    thrust = k.KT * omega * omega
    p_shaft = shaft_power_of(k, thrust, v_axial, rho)
    q_prop = p_shaft / omega if omega > 1e-6 else 0.0
    v_motor = throttle * v_battery
    # The ESC does not regenerate: when back-EMF exceeds its output the motor draws nothing.
    i_motor = (v_motor - omega / k.kv) / k.resistance
    if i_motor < 0.0:
        i_motor = 0.0
    q_motor = i_motor / k.kv - (k.friction if omega > 1e-3 else 0.0)
    omega_dot = (q_motor - q_prop) / k.rotor_inertia
    if omega <= 0.0 and omega_dot < 0.0:
        omega_dot = 0.0
    i_batt = throttle * i_motor / k.esc_efficiency + k.avionics_current
    return omega_dot, thrust, q_motor, q_prop, i_motor, i_batt, p_shaft


def prop_shaft_power(af: Airframe, thrust: float, v_axial: float, rho: float) -> float:
    return shaft_power_of(propulsion_constants(af), thrust, v_axial, rho)


def propulsion(af: Airframe, omega: float, throttle: float, v_battery: float, v_axial: float,
               rho: float) -> PropulsionState:
    return PropulsionState(*propulsion_state(propulsion_constants(af), omega, throttle, v_battery,
                                             v_axial, rho))


def steady_omega(af: Airframe, throttle: float, v_battery: float, v_axial: float, rho: float) -> float:
    """Motor speed where motor and propeller torques balance (bisection: torque balance is monotonic)."""
    k = propulsion_constants(af)
    lo, hi = 0.0, af.motor_kv * v_battery * max(throttle, 0.0) + 1.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if propulsion_state(k, mid, throttle, v_battery, v_axial, rho)[0] > 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)
