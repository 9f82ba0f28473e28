"""Electric propulsion: ESC, brushless DC motor, fixed-pitch propeller.

Thrust is the paper's T = KT omega^2. Shaft power is not the paper's KM omega^3, which is two orders
of magnitude below the thrust power T V at cruise (see the airframe file and docs/propulsion.md);
it comes from momentum theory with a propeller efficiency, so the energy balance holds at every
airspeed:  P_shaft = T (V + v_i) / eta,  v_i = -V/2 + sqrt(V^2/4 + T/(2 rho A)),  Q_prop = P/omega.
The ESC applies throttle * V_battery to the motor; the motor is a DC machine with back-EMF
omega/kv, winding resistance and a no-load current; the battery supplies throttle * I_motor / eta_esc.

`Propulsion(af)` is the model of one airframe, built once by the simulator; its `state` returns a
plain tuple in PropulsionState's order. `propulsion(...)` is the same model as a one-off function.
"""
from __future__ import annotations

import math
from typing import NamedTuple

from .airframe import Airframe

_sqrt = math.sqrt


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


class Propulsion:
    """ESC, motor and propeller of one airframe, with the derived constants computed once."""

    def __init__(self, af: Airframe) -> None:
        self.KT = af.KT
        self.two_disk_area = 2.0 * disk_area(af)
        self.prop_efficiency = af.prop_efficiency
        self.kv = af.motor_kv
        self.resistance = af.motor_resistance
        self.friction = af.motor_no_load_current / af.motor_kv  # N m, no-load friction torque
        self.rotor_inertia = af.rotor_inertia
        self.esc_efficiency = af.esc_efficiency
        self.avionics_current = af.avionics_current

    def shaft_power(self, thrust: float, v_axial: float, rho: float) -> float:
        v = v_axial if v_axial > 0.0 else 0.0
        v_i = -0.5 * v + _sqrt(0.25 * v * v + thrust / (rho * self.two_disk_area))
        return thrust * (v + v_i) / self.prop_efficiency

    def state(self, omega: float, throttle: float, v_battery: float, v_axial: float, rho: float):
        """(omega_dot, thrust, motor_torque, prop_torque, motor_current, battery_current, shaft_power)."""
        if omega < 0.0:
            omega = 0.0
        thrust = self.KT * omega * omega
        # Momentum theory (shaft_power, inline: this runs four times per physics step).
        v = v_axial if v_axial > 0.0 else 0.0
        v_i = -0.5 * v + _sqrt(0.25 * v * v + thrust / (rho * self.two_disk_area))
        p_shaft = thrust * (v + v_i) / self.prop_efficiency
        q_prop = p_shaft / omega if omega > 1e-6 else 0.0
        v_motor = throttle * v_battery
        kv = self.kv
        # The ESC does not regenerate: when back-EMF exceeds its output the motor draws nothing.
        i_motor = (v_motor - omega / kv) / self.resistance
        if i_motor < 0.0:
            i_motor = 0.0
        q_motor = i_motor / kv - (self.friction if omega > 1e-3 else 0.0)
        omega_dot = (q_motor - q_prop) / self.rotor_inertia
        if omega <= 0.0 and omega_dot < 0.0:
            omega_dot = 0.0
        i_batt = throttle * i_motor / self.esc_efficiency + self.avionics_current
        return omega_dot, thrust, q_motor, q_prop, i_motor, i_batt, p_shaft


def prop_shaft_power(af: Airframe, thrust: float, v_axial: float, rho: float) -> float:
    return Propulsion(af).shaft_power(thrust, v_axial, rho)


def propulsion(af: Airframe, omega: float, throttle: float, v_battery: float, v_axial: float,
               rho: float) -> PropulsionState:
    return PropulsionState(*Propulsion(af).state(omega, throttle, v_battery, v_axial, rho))


def steady_omega(af: Airframe, throttle: float, v_battery: float, v_axial: float, rho: float) -> float:
    """Motor speed where motor and propeller torques balance (bisection: torque balance is monotonic)."""
    state = Propulsion(af).state
    lo, hi = 0.0, af.motor_kv * v_battery * max(throttle, 0.0) + 1.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if state(mid, throttle, v_battery, v_axial, rho)[0] > 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)
