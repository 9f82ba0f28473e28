"""Several vehicles at once (`uav-gcs up --count N`, harness/fleet.py): the plan of ports, homes,
system ids and state directories, and end to end one ground-station port seeing the whole fleet,
talking to one vehicle of it, and nothing left running afterwards."""
import os
import re
import signal
import subprocess
import sys
import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mav

from autopilot import modes as M
from autopilot.__main__ import DEFAULT_GCS, _set_sysid
from autopilot.persistence import load_params
from gcs_tools.client import Client
from harness.fleet import Fleet, Offset, parse_swarm, plan, split_sim_args
from harness.stack import HIL_PORT, free_port, running
from sitl.locations import resolve
from uavmath.geodesy import geodetic_to_ned

START_S = 90.0  # six processes starting on two loaded cores: generous, it is only a ceiling


def _home(v):
    loc = resolve(v.home)
    return loc.home, loc.heading_deg


# --- the plan (no processes) --------------------------------------------------------------------

def test_three_vehicles_get_sitl_instance_ports_own_ids_and_directories_and_share_the_udp_port():
    vs = plan(3, DEFAULT_GCS, HIL_PORT, "state", [])
    assert [v.sysid for v in vs] == [1, 2, 3]
    assert [v.gcs for v in vs] == [["tcpin:127.0.0.1:5760", "udpout:127.0.0.1:14550"],
                                   ["tcpin:127.0.0.1:5770", "udpout:127.0.0.1:14550"],
                                   ["tcpin:127.0.0.1:5780", "udpout:127.0.0.1:14550"]]
    assert [v.hil_port for v in vs] == [14560, 14570, 14580]
    assert [v.state_dir for v in vs] == [os.path.join("state", f"vehicle-{i}") for i in (1, 2, 3)]
    assert len({a for v in vs for a in v.sim_args if a.startswith("--seed")}) == 3  # noise of their own
    assert [v.sysid for v in plan(3, DEFAULT_GCS, HIL_PORT, "state", [], sysid_start=10)] == [10, 11, 12]


def test_one_vehicle_is_started_exactly_as_before():
    (v,) = plan(1, DEFAULT_GCS, HIL_PORT, ".uav-state", ["--wind=5,270", "--seed", "3"])
    assert (v.sysid, v.gcs, v.hil_port, v.state_dir, v.sim_args) == (
        None, DEFAULT_GCS, HIL_PORT, ".uav-state", ["--wind=5,270", "--seed", "3"])


def test_homes_lie_on_the_offset_line_from_the_first():
    vs = plan(3, DEFAULT_GCS, HIL_PORT, "s", ["--home", "-35.363261,149.165230,584,353", "--wind=3,90"],
              step=(0.0, 50.0))
    first, heading = _home(vs[0])
    assert (first.lat_deg, first.lon_deg, first.alt_m, heading) == pytest.approx((-35.363261, 149.165230, 584, 353))
    for i, v in enumerate(vs):
        home, hdg = _home(v)
        assert geodetic_to_ned(first, home.lat_deg, home.lon_deg, home.alt_m) == pytest.approx((50.0 * i, 0, 0), abs=0.01)
        assert hdg == 353 and "--wind=3,90" in v.sim_args
        assert sum(a.startswith("--home") for a in v.sim_args) == 1


def test_a_swarm_file_in_ardupilots_format_places_the_instances_it_names():
    """Tools/autotest/swarminit.txt: INSTANCE=East,North,Up,Absolute heading; instances from 0."""
    swarm = parse_swarm("#instance=East,North,Up(Offset in meters),Absolute Heading\n"
                        "1=20,20,0,90\n2=40,0,5,45  # abreast\n")
    assert swarm == {1: Offset(20, 20, 0, 90), 2: Offset(40, 0, 5, 45)}
    vs = plan(3, DEFAULT_GCS, HIL_PORT, "s", ["-L", "CMAC"], swarm=swarm)
    first, heading0 = _home(vs[0])  # not in the file: on the offset line, i.e. the home itself
    assert (first.lat_deg, first.lon_deg) == pytest.approx((-35.363261, 149.165230))
    for v, (n, e, d, hdg) in zip(vs[1:], [(20, 20, 0, 90), (0, 40, -5, 45)]):
        home, h = _home(v)
        assert geodetic_to_ned(first, home.lat_deg, home.lon_deg, home.alt_m) == pytest.approx((n, e, d), abs=0.01)
        assert h == hdg
    with pytest.raises(ValueError, match="line 1"):
        parse_swarm("1=20")


def test_a_fleet_that_cannot_start_is_refused_before_anything_starts():
    with pytest.raises(ValueError, match="1-255"):
        plan(3, DEFAULT_GCS, HIL_PORT, "s", [], sysid_start=254)
    # vehicle 1's UDP server would take vehicle 0's HIL port
    with pytest.raises(ValueError, match="udp port 14560"):
        plan(2, ["udpin:127.0.0.1:14550"], HIL_PORT, "s", [])


def test_simulator_options_split_from_the_home_and_seed_a_fleet_lays_out():
    assert split_sim_args(["--home", "-35.36,149.16,584", "--seed=4", "--wind", "5,270"]) == (
        "-35.36,149.16,584", 4, ["--wind", "5,270"])


def test_autopilot_sysid_option_sets_and_keeps_sysid_thismav(tmp_path):
    path = tmp_path / "params.parm"
    path.write_text("WP_RADIUS 42\n")
    _set_sysid(path, 7)
    params, _ = load_params(path)
    assert (params["SYSID_THISMAV"], params["WP_RADIUS"]) == (7, 42)


# --- end to end ---------------------------------------------------------------------------------

def _next(m, kind, sysid, timeout, cond=lambda msg: True):
    """The next `kind` from system `sysid`'s autopilot on a raw mavutil link (None on timeout)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        msg = m.recv_match(type=kind, blocking=True, timeout=0.2)
        if msg is not None and msg.get_srcSystem() == sysid and msg.get_srcComponent() == 1 and cond(msg):
            return msg
    return None


@pytest.mark.slow
def test_one_udp_port_sees_three_vehicles_and_talks_to_one_of_them(tmp_path, uav_gcs):
    udp = free_port()
    vs = plan(3, [f"udpout:127.0.0.1:{udp}"], free_port(), str(tmp_path), [])
    fleet = Fleet(vs, "1", quiet=True)  # no listening link: the test itself waits for the vehicles
    try:
        assert len(fleet.processes) == 6
        c = Client(f"udpin:127.0.0.1:{udp}", sysid=2, connect_timeout=START_S)
        assert c.target == (2, 1)
        m = c.m  # the one link: every vehicle's telemetry arrives here
        modes, lons = {}, {}
        deadline = time.monotonic() + START_S
        while len(lons) < 3 and time.monotonic() < deadline:
            msg = m.recv_match(type=["HEARTBEAT", "GLOBAL_POSITION_INT"], blocking=True, timeout=0.5)
            if msg is None or msg.get_srcComponent() != 1:
                continue
            if msg.get_type() == "HEARTBEAT":
                modes[msg.get_srcSystem()] = msg.custom_mode
            elif msg.get_srcSystem() in modes:
                lons[msg.get_srcSystem()] = msg.lon
        assert sorted(modes) == [1, 2, 3] and sorted(lons) == [1, 2, 3], (modes, lons)
        assert lons[1] < lons[2] < lons[3]  # each at its own home, abreast eastwards
        before = modes[2]
        assert before != M.FBWA

        assert c.set_mode(M.FBWA) == mav.MAV_RESULT_ACCEPTED
        assert c.set_param("WP_RADIUS", 77) == 77
        assert c.last_heartbeat.get_srcSystem() == 2 and c.last_heartbeat.custom_mode == M.FBWA
        for other in (1, 3):
            hb = _next(m, "HEARTBEAT", other, 10)
            assert hb is not None and hb.custom_mode == modes[other] != M.FBWA
            for _ in range(3):
                m.mav.param_request_read_send(other, 1, b"WP_RADIUS", -1)
                pv = _next(m, "PARAM_VALUE", other, 3, lambda p: p.param_id == "WP_RADIUS")
                if pv is not None:
                    break
            assert pv is not None and pv.param_value == 20.0
        c.close()
        # the fleet view a user watches on that port: a line per vehicle, vehicle 2 in its new mode
        r = uav_gcs("watch", "--all", "--once", "--connect", f"udpin:127.0.0.1:{udp}")
        assert r.returncode == 0, r.stdout + r.stderr
        lines = {int(line.split()[1]): line.split()[2] for line in r.stdout.splitlines() if line.startswith("sysid")}
        assert lines == {1: M.mode_name(modes[1]), 2: "FBWA", 3: M.mode_name(modes[3])}, r.stdout
    finally:
        fleet.stop()
    assert [p.returncode for p in fleet.processes] == [0] * 6  # each stopped itself on SIGTERM
    # each vehicle kept its own state: its id, and vehicle 2 its new radius
    stored = [load_params(tmp_path / f"vehicle-{i}" / "params.parm")[0] for i in (1, 2, 3)]
    assert [p["SYSID_THISMAV"] for p in stored] == [1, 2, 3]
    assert [p["WP_RADIUS"] for p in stored] == [20, 77, 20]


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_up_count_serves_the_fleet_to_client_commands_and_leaves_nothing_when_killed(tmp_path, uav_gcs):
    """`uav-gcs up --count 2` as a user runs it: `uav-gcs param set --sysid 2` on the shared port
    reaches vehicle 2 only, and a SIGKILL of `up` (no chance to clean up) stops all four children."""
    udp = free_port()
    p = subprocess.Popen([sys.executable, "-m", "gcs_tools", "up", "--count", "2", "--hil-port", str(free_port()),
                          "--gcs", f"udpout:127.0.0.1:{udp}", "--state-dir", str(tmp_path)],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    pids = []
    try:
        for line in p.stdout:
            pids += [int(x) for x in re.findall(r"(\d+) \((?:sim|autopilot)\)", line)]
            if "Ctrl-C stops them all" in line:
                break
        assert len(pids) == 4 and p.poll() is None, pids
        m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{udp}", source_system=255)
        try:
            for sysid in (1, 2):
                assert _next(m, "HEARTBEAT", sysid, START_S) is not None, f"no vehicle {sysid}"
        finally:
            m.close()
        r = uav_gcs("param", "set", "WP_RADIUS", "33", "--connect", f"udpin:127.0.0.1:{udp}", "--sysid", "2")
        assert r.returncode == 0, r.stdout + r.stderr
        p.kill()
        p.wait(5)
        deadline = time.monotonic() + 15  # they notice within 0.5 s; the margin is for a loaded machine
        while time.monotonic() < deadline and any(running(k) for k in pids):
            time.sleep(0.1)
        assert [k for k in pids if running(k)] == []
    finally:
        for pid in pids:
            if running(pid):
                os.kill(pid, signal.SIGKILL)
        if p.poll() is None:
            p.kill()
        p.wait(5)
    assert [load_params(tmp_path / f"vehicle-{i}" / "params.parm")[0]["WP_RADIUS"] for i in (1, 2)] == [20, 33]


# --- uav-gcs fly FILE... --count N ----------------------------------------------------------------

SQUARE = os.path.join(os.path.dirname(__file__), "..", "missions", "square.waypoints")


def test_one_mission_file_is_moved_to_each_vehicles_home_as_the_fleet_is_laid_out():
    from gcs_tools import missionfile
    from gcs_tools.fleet_fly import assign
    from pathlib import Path
    base = missionfile.load(SQUARE)
    a = assign([Path(SQUARE)], 3, sysid_start=7, seed=4)
    assert [x.sysid for x in a] == [7, 8, 9] and [x.seed for x in a] == [4, 5, 6]
    home0 = base.home
    for x in a:
        h = x.plan.home
        n, e, _ = geodetic_to_ned(_as_home(home0), h[0], h[1], h[2])
        assert (round(n, 3), round(e, 3)) == (0.0, 20.0 * x.index)   # 20 m apart abreast, as `up` lays them
        for it, orig in zip(x.plan.mission, base.mission):   # every waypoint moved with its home
            if orig.lat_deg or orig.lon_deg:
                n, e, _ = geodetic_to_ned(_as_home(home0), it.lat_deg, it.lon_deg, 0.0)
                n0, e0, _ = geodetic_to_ned(_as_home(home0), orig.lat_deg, orig.lon_deg, 0.0)
                assert abs(n - n0) < 1e-3 and abs(e - e0 - 20.0 * x.index) < 1e-3
            assert (it.command, it.alt_m, it.frame) == (orig.command, orig.alt_m, orig.frame)


def _as_home(h):
    from uavmath.geodesy import Home
    return Home(*h)


@pytest.mark.parametrize("files, count, message", [
    ([SQUARE, SQUARE], 3, "2 mission files for --count 3"),
    ([SQUARE], 0, "--count 0"),
])
def test_a_fleet_flight_that_does_not_fit_is_refused_naming_why(files, count, message):
    from pathlib import Path
    from gcs_tools.fleet_fly import assign
    with pytest.raises(ValueError, match=message):
        assign([Path(f) for f in files], count)


def test_fly_count_flies_a_mission_per_vehicle_and_reports_each_and_the_fleet(uav_gcs):
    p = uav_gcs("fly", SQUARE, "--count", "2", "--sysid-start", "3", "--check", "--json", timeout=600)
    assert p.returncode == 0, (p.stdout[-2000:], p.stderr[-2000:])
    import json
    out = json.loads(p.stdout)
    fleet, vehicles = out["fleet"], out["vehicles"]
    assert fleet["vehicles"] == 2 and fleet["completed"] == 2 and fleet["passed"] and fleet["sysids"] == [3, 4]
    assert [v["sysid"] for v in vehicles] == [3, 4]
    for v in vehicles:
        assert v["completed"] and v["landed"] and v["check_failures"] == []
        assert v["waypoints_reached"] == v["waypoints_total"] > 0
    # each flew its own copy: landed at its own home, 20 m apart
    assert all(v["landed_distance_from_home_m"] < 30.0 for v in vehicles)


def test_a_fleet_shares_one_clock_so_a_stopped_vehicle_holds_the_others(tmp_path):
    """Lockstep, two vehicles: vehicle 2's autopilot stopped (SIGSTOP) holds vehicle 1 within a
    step of where it was (alone at --speedup max it would run on, tens of seconds a second), and
    both go on when it continues."""
    port = free_port()
    vehicles = plan(2, [f"udpin:127.0.0.1:{port}"], free_port(), str(tmp_path), [])
    with Fleet(vehicles, "max", quiet=True) as fleet:
        c1 = Client(fleet.stacks[0].served_url(), sysid=1, connect_timeout=START_S)
        c1.wait_ready(START_S)
        c1.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 100_000)
        assert c1.wait("GLOBAL_POSITION_INT", 30) is not None
        stopped = fleet.stacks[1].autopilot.pid
        os.kill(stopped, signal.SIGSTOP)
        try:
            ref, deadline = 0, time.monotonic() + 30.0
            while time.monotonic() < deadline:   # until vehicle 1 says nothing new for 2 s: held
                m = c1.wait("GLOBAL_POSITION_INT", 2.0)
                if m is None:
                    break
                ref = max(ref, m.time_boot_ms)
            else:
                pytest.fail("vehicle 1 ran on while vehicle 2 was stopped")
        finally:
            os.kill(stopped, signal.SIGCONT)
        on = c1.wait("GLOBAL_POSITION_INT", START_S, cond=lambda m: m.time_boot_ms > ref + 2000)
        assert on is not None, "the fleet did not go on"
        c1.close()


def test_regress_count_flies_each_mission_with_the_fleet_and_fails_the_one_a_vehicle_missed(tmp_path, uav_gcs):
    # Two short flights (the square's first 40 s): one within its expectations, one whose time
    # limit no vehicle can meet. Each is flown by two vehicles at once, each judged on its own.
    square = open(SQUARE).read()
    for name, limit in (("a_within", 60.0), ("b_beyond", 10.0)):
        (tmp_path / f"{name}.waypoints").write_text(square)
        (tmp_path / f"{name}.expect.toml").write_text(
            f"[conditions]\nseed = 1\nmax_sim_s = 40\n[expect]\ncompleted = false\nsim_time_max_s = {limit}\n")
    p = uav_gcs("regress", str(tmp_path), "--count", "2", "--json", timeout=600)
    assert p.returncode == 1, (p.stdout[-2000:], p.stderr[-2000:])
    import json
    rows = json.loads(p.stdout)
    assert [r["mission"] for r in rows] == ["a_within.waypoints", "b_beyond.waypoints"]
    assert [r["passed"] for r in rows] == [True, False]
    for r in rows:
        assert [v["sysid"] for v in r["vehicles"]] == [1, 2] and r["fleet"]["crashed"] == 0
        assert all(39.0 <= v["sim_time_s"] <= 42.0 for v in r["vehicles"])
    assert all(v["check_failures"] == [] for v in rows[0]["vehicles"])
    assert all(any("exceeds 10.0" in f for f in v["check_failures"]) for v in rows[1]["vehicles"])
