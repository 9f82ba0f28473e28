"""Electric propulsion: ESC, brushless DC motor, fixed-pitch propeller.

Thrust is the paper's T = KT omega^2. Shaft power is not the paper's KM omega^3, which is two orders
of magnitude below the thrust power T V at cruise (see the airframe file and docs/propulsion.md);
it comes from momentum theory with a propeller efficiency, so the energy balance holds at every
airspeed:  P_shaft = T (V + v_i) / eta,  v_i = -V/2 + sqrt(V^2/4 + T/(2 rho A)),  Q_prop = P/omega.
The ESC applies throttle * V_battery to the motor; the motor is a DC machine with back-EMF
omega/kv, winding resistance and a no-load current; the battery supplies throttle * I_motor / eta_esc.
"""
from __future__ import annotations

import math
from typing import NamedTuple

from .airframe import Airframe


class PropulsionState(NamedTuple):
    omega_dot: float      # rad/s^2
    thrust: float         # N, along body x
    motor_torque: float   # N m, the motor's torque on the rotor (its reaction acts on the airframe)
    prop_torque: float    # N m, aerodynamic torque of the propeller
    motor_current: float  # A
    battery_current: float  # A, including avionics
    shaft_power: float    # W


def disk_area(af: Airframe) -> float:
    return 0.25 * math.pi * af.prop_diameter ** 2


def prop_shaft_power(af: Airframe, thrust: float, v_axial: float, rho: float) -> float:
    v = max(v_axial, 0.0)
    v_i = -0.5 * v + math.sqrt(0.25 * v * v + thrust / (2.0 * rho * disk_area(af)))
    return thrust * (v + v_i) / af.prop_efficiency


def propulsion(af: Airframe, omega: float, throttle: float, v_battery: float, v_axial: float,
               rho: float) -> PropulsionState:
    omega = max(omega, 0.0)
    thrust = af.KT * omega * omega
    p_shaft = prop_shaft_power(af, thrust, v_axial, rho)
    q_prop = p_shaft / omega if omega > 1e-6 else 0.0
    v_motor = throttle * v_battery
    # The ESC does not regenerate: when back-EMF exceeds its output the motor draws nothing.
    i_motor = max((v_motor - omega / af.motor_kv) / af.motor_resistance, 0.0)
    friction = af.motor_no_load_current / af.motor_kv if omega > 1e-3 else 0.0
    q_motor = i_motor / af.motor_kv - friction
    omega_dot = (q_motor - q_prop) / af.rotor_inertia
    if omega <= 0.0 and omega_dot < 0.0:
        omega_dot = 0.0
    i_batt = throttle * i_motor / af.esc_efficiency + af.avionics_current
    return PropulsionState(omega_dot, thrust, q_motor, q_prop, i_motor, i_batt, p_shaft)


def steady_omega(af: Airframe, throttle: float, v_battery: float, v_axial: float, rho: float) -> float:
    """Motor speed where motor and propeller torques balance (bisection: torque balance is monotonic)."""
    lo, hi = 0.0, af.motor_kv * v_battery * max(throttle, 0.0) + 1.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if propulsion(af, mid, throttle, v_battery, v_axial, rho).omega_dot > 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)
