"""Two short in-process flights against stored digests of their whole trace (harness/flight_digest.py:
every datagram both ways, the simulator's state vector and the autopilot's targets, every exchange).

A speed-up must not move a single bit of a flight. When one of these fails after a change that
was meant to be behaviour-neutral (an optimisation, a refactor), the change altered the flight:
find out why rather than updating the digest.

Regenerating the digests is legitimate only for a change that is meant to change flights (the
physics, the sensors or their noise, a message's rate or content, the control laws or their
parameters, the mission logic), or a new pymavlink, numba or C library that moves the last bit of
a result; say which in the commit message. To regenerate:

    .venv/bin/python -c "import tests.test_flight_reference as t; t.print_digests()"

The compiled and the uncompiled kernels fly the same flight, so the digests hold for both
(UAV_SITL_JIT=0 UAV_EKF_JIT=0).
"""
from pathlib import Path

from gcs_tools import missionfile
from harness.flight_digest import flight_digest
from harness.plan import square
from sitl.simulator import DEFAULT_HOME
from uavmath.geodesy import Home

SECONDS = 25.0
EXPECTED = {
    # The bench mission (hand launch, laps of a 300 m square), calm air, seed 0.
    "bench_square": "2d71fd9e0d3ed6888ece3501a8a464677759c02833b6ebdebfb4036ece3ada4b",
    # missions/survey_lawnmower.waypoints from its own home, 4 m/s from the east, W20 2 m/s turbulence, seed 1.
    "survey_lawnmower_turbulent": "dca2811acce0db8b8f2215e340c0347228f4ae73915570714e2834503ed66f38",
}


def _digests() -> dict:
    plan = missionfile.load(Path(__file__).resolve().parent.parent / "missions" / "survey_lawnmower.waypoints")
    return {
        "bench_square": flight_digest(square(DEFAULT_HOME, laps=10, land=False), SECONDS, 0),
        "survey_lawnmower_turbulent": flight_digest(plan.mission, SECONDS, 1, (4.0, 90.0, 2.0), Home(*plan.home)),
    }


def print_digests() -> None:
    for name, digest in _digests().items():
        print(f'    "{name}": "{digest}",')


def test_flights_are_bit_identical_to_the_stored_reference():
    got = _digests()
    wrong = {name: got[name] for name in EXPECTED if got[name] != EXPECTED[name]}
    assert not wrong, (
        f"the flight trace changed: {wrong}. If the change was meant to be behaviour-neutral it is "
        "not; if it was meant to change flights, regenerate (see this module's docstring) and say why.")
