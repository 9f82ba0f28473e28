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
    "bench_square": "bdccb6af0ec25abaa6bc28aa1c53f2e8d98dcd9ff18b716cd1cc32ac013a36e1",
    # missions/survey_lawnmower.waypoints from its own home, 4 m/s from the east, W20 2 m/s turbulence, seed 1.
    "survey_lawnmower_turbulent": "2b951fa7e7d06e9fbe0f0d23b5c20fdacabc36f8697b8538084b94ad0305f2be",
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


def test_a_deferred_dcm_update_reports_and_flies_the_same():
    """The autopilot process answers the simulator before it updates DCM (receive(defer_dcm=True),
    then update_dcm()): the same answers, and AHRS2's estimator sees the same samples in the same
    order, so it reports the same, as when DCM runs inside receive."""
    from harness.inprocess import lockstep
    from autopilot import modes as M
    from autopilot.mission import MISSION

    def flown(defer: bool):
        ls = lockstep(seed=2, wind=(5.0, 200.0, 2.0))
        ls.ap.plans.replace(MISSION, square(DEFAULT_HOME, laps=2, land=False))
        answers, reports = [], []
        for k in range(700):   # 14 s: at rest, armed in AUTO at 1 s, the throw and the climb
            if k == 50:
                assert ls.ap.set_mode(M.AUTO)[0] and ls.ap.arm()[0]
            sim, ap, link = ls.sim, ls.ap, ls.ap_link
            truth = sim.truth()
            if link.receive(ls.sim_link.frames(truth, sim.sample_sensors(truth)), defer_dcm=defer):
                answer = link.actuator_frame(ap.step(truth.time_s))
                link.update_dcm()
                answers.append(answer)
                for cmd in ls.sim_link.receive(answer):
                    cmd.apply(sim)
            d = link.dcm
            reports.append((d.euler, d.error_rp, d.error_yaw, d.wind, d.omega_i, d.location()))
            sim.advance(ls.exchange_dt)
        return answers, reports
    assert flown(True) == flown(False)
