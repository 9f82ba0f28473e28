"""Trim agrees with the seed's coefficients solved by hand; the modes are complete and physical."""
import math

import pytest

from sitl.modes import modes
from sitl.simulator import Simulator
from sitl.trim import TrimCondition, trim


RHO_120M = 1.225 * (1 - 0.0065 * 120 / 288.15) ** 4.2559  # trim altitude: home 20 m + 100 m


def hand_trim(v, thrust=0.0, rho=RHO_120M):
    """Straight level flight from the paper's table by hand: lift + T sin(a) = weight, Cm = 0.

    Returns (alpha, elevator, drag) with the drag from the paper's CD terms (|de| form)."""
    cl0, cla, clde, cm0, cma, cmde = 0.0389, 3.2684, 0.7237, -0.0112, -0.2625, -0.2845
    qs = 0.5 * rho * v * v * 0.22
    a = 0.05
    for _ in range(50):  # fixed point on the thrust's lift component
        cl = (0.9 * 9.80665 - thrust * math.sin(a)) / qs
        det = cla * cmde - clde * cma  # [cla clde; cma cmde] [a; de] = [cl - cl0; -cm0]
        a = ((cl - cl0) * cmde - clde * (-cm0)) / det
        de = (cla * (-cm0) - cma * (cl - cl0)) / det
    cd = 0.0208 + 0.0084 * a + 1.3225 * a * a + 0.2 * abs(de)
    return math.degrees(a), math.degrees(de), qs * cd


@pytest.mark.parametrize("v", [14.0, 18.0, 24.0])
def test_trim_matches_the_hand_solution(af, v):
    r = trim(af, TrimCondition(v))
    assert r.feasible and r.residual < 1e-8
    a0, de0, _ = hand_trim(v)
    # Neglecting thrust, the hand solution is within a few tenths of a degree ...
    assert r.alpha_deg == pytest.approx(a0, abs=0.3) and r.elevator_deg == pytest.approx(de0, abs=0.3)
    # ... and with the thrust's lift component it agrees closely; thrust balances the table's drag.
    a, de, drag = hand_trim(v, r.thrust_N)
    assert r.alpha_deg == pytest.approx(a, abs=0.02)
    assert r.elevator_deg == pytest.approx(de, abs=0.02)
    assert r.thrust_N * math.cos(math.radians(r.alpha_deg)) == pytest.approx(drag, rel=0.02)
    assert r.elevator_deg < 0  # trailing edge up holds the nose up, in the paper's sign


def test_cruise_current_and_endurance_are_plausible(af):
    r = trim(af, TrimCondition(18.0))
    assert 2.0 < r.current_A < 8.0
    assert 15.0 < r.endurance_min < 60.0
    assert r.shaft_power_W > r.thrust_N * 18.0  # the propeller makes no free energy
    assert 0.0 < r.throttle < 1.0


def test_turn_and_climb_trims(af):
    v, radius = 18.0, 60.0
    r = trim(af, TrimCondition(v, turn_radius=radius))
    assert r.roll_deg == pytest.approx(math.degrees(math.atan(v * v / (9.80665 * radius))), abs=0.5)
    left = trim(af, TrimCondition(v, turn_radius=-radius))
    assert left.roll_deg == pytest.approx(-r.roll_deg, abs=0.3)
    c = trim(af, TrimCondition(v, climb=math.radians(5.0)))
    assert c.pitch_deg - c.alpha_deg == pytest.approx(5.0, abs=0.1)
    assert c.throttle > trim(af, TrimCondition(v)).throttle


def test_below_the_minimum_speed_there_is_no_trim(af):
    r = trim(af, TrimCondition(9.0))
    assert not r.feasible and r.problems


def test_the_simulator_holds_the_trim(af):
    sim = Simulator(af)
    sim.start_in_trim(18.0, altitude_agl=100.0)
    sim.advance(5.0)
    t = sim.truth()
    assert t.airspeed == pytest.approx(18.0, abs=0.05)
    assert -t.pos_ned[2] == pytest.approx(100.0, abs=0.3)
    assert abs(t.euler[0]) < math.radians(2.0)


def test_modes_complete_and_as_the_seed_implies(af):
    m = modes(af, TrimCondition(18.0))["modes"]
    assert set(m) == {"short_period", "phugoid", "roll", "dutch_roll", "spiral"}
    for name in m:
        assert {"eigenvalue", "natural_frequency_rad_s", "damping"} <= set(m[name])
    # No fin: a lightly damped Dutch roll and a divergent spiral (Clb Cnr < Cnb Clr).
    assert 0.01 < m["dutch_roll"]["damping"] < 0.08
    assert not m["spiral"]["stable"] and m["spiral"]["time_to_double_s"] > 5.0
    # Roll subsidence ~ rho V S b^2 Clp / (4 Ixx'), Ixx' = Ixx - Ixz^2/Izz.
    rho = 1.225 * (1 - 0.0065 * 120 / 288.15) ** 4.2559
    lam = rho * 18.0 * 0.22 * 0.81 * -0.3318 / (4 * (0.023 - 0.006 ** 2 / 0.033))
    assert m["roll"]["eigenvalue"]["real"] == pytest.approx(lam, rel=0.05)
    # Phugoid ~ sqrt(2) g / V (Lanchester), well within its crudeness.
    assert m["phugoid"]["natural_frequency_rad_s"] == pytest.approx(math.sqrt(2) * 9.81 / 18.0, rel=0.25)
    assert m["short_period"]["damping"] > 0.3 and m["short_period"]["natural_frequency_rad_s"] > 5


_TRIM_SCRIPT = """
import json, math
from sitl import jit
from sitl.airframe import load_airframe
from sitl.trim import TrimCondition, trim
af = load_airframe().with_values(Cma=-0.3, batt_R=0.02)
out = [trim(af, TrimCondition(v, climb, radius, battery_charge=0.7)).as_dict()
       for v, climb, radius in ((18.0, 0.0, math.inf), (15.0, 0.05, 80.0))]
print(json.dumps({"jit": jit.ENABLED, "trims": out}))
"""


def test_compiled_and_python_trims_agree_bit_for_bit():
    """The trim's residual and endurance are compiled kernels (sitl/trim.py); with UAV_SITL_JIT=0 the
    same functions run as Python and every number of the result is the same float."""
    import json
    import os
    import subprocess
    import sys
    runs = {}
    for flag in ("1", "0"):
        out = subprocess.run([sys.executable, "-c", _TRIM_SCRIPT], env={**os.environ, "UAV_SITL_JIT": flag},
                             capture_output=True, text=True, check=True, timeout=300).stdout
        runs[flag] = json.loads(out.splitlines()[-1])
    assert runs["0"]["jit"] is False
    assert runs["1"]["trims"] == runs["0"]["trims"]   # json keeps a float's every bit (repr)
    assert all(t["feasible"] for t in runs["1"]["trims"])
