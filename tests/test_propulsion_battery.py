"""Propulsion and battery against hand calculations and energy conservation."""
import math

import pytest

from sitl.battery import terminal_voltage
from sitl.propulsion import disk_area, propulsion, prop_shaft_power, steady_omega


def test_thrust_is_the_papers_kt_omega_squared(af):
    # 1000 rad/s: T = 2.015e-6 * 1e6 = 2.015 N, whatever the throttle or airspeed.
    for v in (0.0, 18.0):
        assert propulsion(af, 1000.0, 0.5, 16.0, v, 1.225).thrust == pytest.approx(2.015, rel=1e-12)


def test_static_shaft_power_is_momentum_theory(af):
    t, rho = 5.0, 1.225
    ideal = t ** 1.5 / math.sqrt(2 * rho * disk_area(af))
    assert prop_shaft_power(af, t, 0.0, rho) == pytest.approx(ideal / af.prop_efficiency, rel=1e-12)


@pytest.mark.parametrize("v_air", [0.0, 10.0, 18.0, 25.0])
def test_energy_is_conserved_from_battery_to_thrust(af, v_air):
    v_batt = 16.0
    omega = steady_omega(af, 0.7, v_batt, v_air, 1.225)
    s = propulsion(af, omega, 0.7, v_batt, v_air, 1.225)
    assert abs(s.omega_dot) < 1e-3
    electrical = v_batt * (s.battery_current - af.avionics_current)
    assert electrical > s.shaft_power > s.thrust * v_air
    # efficiency of the whole chain stays physical: ESC * motor between 50 and 95 %
    assert 0.5 < s.shaft_power / electrical < 0.95


def test_seed_km_would_violate_energy_conservation(af):
    # The record of why KM is not used: at cruise its shaft power is far below thrust power.
    omega = 1035.0
    thrust = af.KT * omega ** 2
    assert af.KM_seed * omega ** 3 < 0.01 * thrust * 18.0


def test_full_throttle_static_thrust_allows_a_hand_launch(af):
    omega = steady_omega(af, 1.0, 16.8, 0.0, 1.225)
    s = propulsion(af, omega, 1.0, 16.8, 0.0, 1.225)
    assert 0.6 * af.mass * 9.81 < s.thrust < 1.5 * af.mass * 9.81
    assert 5.0 < s.battery_current < 30.0  # a 2.2 Ah pack at up to ~14 C


def test_no_current_when_the_motor_freewheels(af):
    s = propulsion(af, 1500.0, 0.0, 16.0, 18.0, 1.225)
    assert s.motor_current == 0.0 and s.battery_current == af.avionics_current and s.omega_dot < 0


@pytest.mark.parametrize("it, i", [(0.0, 0.0), (0.5, 3.0), (1.5, 5.0), (2.0, 10.0)])
def test_shepherd_voltage(af, it, i):
    e0, k, q, a, b, r = 14.88, 0.0138, 2.191, 1.937, 1.546, 0.006
    expected = e0 - r * i - k * q / (q - it) * it + a * math.exp(-b * it)
    assert terminal_voltage(af, it, i) == pytest.approx(expected, abs=1e-12)


def test_battery_full_empty_and_sag(af):
    assert terminal_voltage(af, 0.0, 0.0) == pytest.approx(16.817, abs=1e-3)  # a full 4S pack
    assert terminal_voltage(af, 1.0, 0.0) < terminal_voltage(af, 0.2, 0.0)
    assert terminal_voltage(af, 1.0, 10.0) < terminal_voltage(af, 1.0, 0.0)  # sags under load
    assert terminal_voltage(af, af.batt_C, 1.0) == 0.0  # empty, not a negative or infinite voltage
