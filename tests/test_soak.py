"""The soak in short (20 simulated minutes: five sorties, two missions flown twice); `uav-gcs soak
--hours 2` is the long run the README quotes, and the only one that judges loop-time drift: timing
is a benchmark's business, and a 12 s run on a shared CI machine measured a 1.5x "drift" that was
its neighbours."""
import pytest

from autopilot import modes as M
from autopilot.services.gcs import GcsSession, VehicleHub
from autopilot.vehicle import Autopilot
from harness.lockstep import Lockstep
from harness.plan import square
from analysis.soak import Gcs, soak, text
from sitl.simulator import DEFAULT_HOME, Simulator


def test_short_soak_flies_every_waypoint_without_memory_growth():
    r = soak(sim_hours=20 / 60, seed=1, drift_bound=None, progress=print)
    print(text(r))
    assert r["passed"], r["failures"]
    assert r["sorties_ok"] == r["sorties"] >= 5
    assert r["waypoints_reached"] == r["waypoints_expected"] >= 35
    assert r["mode_changes"] >= 4 * r["sorties"] - 4
    assert r["rss_growth_mb"] < 5.0
    assert r["drift"] is not None  # measured and reported, not judged


def test_a_mission_uploaded_after_landing_starts_from_the_beginning():
    """Found by the soak: after a landing, still in AUTO, a new mission kept the old landing's seq
    (the in-flight rule), so the next sortie began at seq 7 on the ground, with no takeoff."""
    sim = Simulator(seed=1)
    ap = Autopilot()
    ls = Lockstep(sim, ap)
    ls.record = False
    hub = VehicleHub(ap, 0.0)
    gcs = Gcs(GcsSession(hub, 0.0))
    ls.run(1.0)
    assert gcs.upload(list(square(DEFAULT_HOME)), 0.0) == 0
    assert ap.set_mode(M.AUTO)[0] and ap.arm()[0]
    ls.run(400.0, until=lambda l: not l.ap.armed)
    assert not ap.armed and ap.mode == M.AUTO and ap.mission_current == 7  # landed, disarmed
    assert gcs.upload(list(square(DEFAULT_HOME, side=400, laps=2)), 1.0) == 0
    assert sim.swap_battery() and ap.arm()[0]
    assert ap.mission_current == 1  # the takeoff
    ls.run(30.0)
    assert -sim.truth().pos_ned[2] > 20.0


def test_battery_swap_only_at_rest():
    sim = Simulator(seed=1)
    sim.start_in_trim(18.0, altitude_agl=100.0)
    assert not sim.swap_battery()
    with pytest.raises(ValueError):
        Simulator(seed=1).swap_battery(0.0)
    resting = Simulator(seed=1, battery_charge=0.5)
    assert resting.swap_battery() and resting.truth().battery_used_ah == 0.0
