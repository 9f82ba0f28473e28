"""The pytest plugin as a user's CI meets it: a folder of mission files with expectations beside
them is collected, flown and judged item by item; the fixtures start a stack and a lockstep."""
from pathlib import Path

import pytest

pytest_plugins = ["pytester"]

MISSIONS = Path(__file__).resolve().parent.parent / "missions"


def test_collects_one_item_per_expectation_and_skips_files_without_one(pytester):
    (pytester.path / "square.waypoints").write_text((MISSIONS / "square.waypoints").read_text())
    (pytester.path / "square.expect.toml").write_text((MISSIONS / "square.expect.toml").read_text())
    (pytester.path / "lonely.waypoints").write_text((MISSIONS / "square.waypoints").read_text())
    result = pytester.runpytest_subprocess("--collect-only", "-q")
    out = result.stdout.str()
    for key in ("completed", "landed", "waypoints", "xtrack_max_m", "alt_err_rms_m", "battery_remaining_min_pct",
                "sim_time_max_s", "xtrack_mid_rms_m_max", "capture_m_max", "overshoot_m_max", "crashed"):
        assert f"square.waypoints::{key}" in out
    assert "lonely" not in out
    assert "11 tests collected" in out


@pytest.mark.parametrize("xdist", [True, False])
def test_mission_files_collect_under_strict_markers_with_or_without_xdist(pytester, xdist):
    """Each file's items carry pytest-xdist's xdist_group mark (so `-n 2 --dist loadgroup` flies a
    file once, on one worker); a user's `--strict-markers` run without xdist must not refuse it."""
    (pytester.path / "square.waypoints").write_text((MISSIONS / "square.waypoints").read_text())
    (pytester.path / "square.expect.toml").write_text((MISSIONS / "square.expect.toml").read_text())
    result = pytester.runpytest_subprocess("--collect-only", "-q", "--strict-markers",
                                           *(() if xdist else ("-p", "no:xdist")))
    assert result.ret == 0, result.stdout.str()[-2000:]
    assert "11 tests collected" in result.stdout.str()


def test_a_bad_expectations_file_is_a_collection_error_naming_the_key(pytester):
    (pytester.path / "m.waypoints").write_text((MISSIONS / "square.waypoints").read_text())
    (pytester.path / "m.expect.toml").write_text("[expect]\nxtrack_maxx_m = 3.0\n")
    result = pytester.runpytest_subprocess("-q")
    assert result.ret != 0
    result.stdout.fnmatch_lines(["*'xtrack_maxx_m' is not an expectation*"])


def test_flies_once_and_reports_each_expectation_with_its_measured_figure(pytester):
    # A short flight: the square's first leg, cut by the time limit, so one expectation passes,
    # two fail, each saying what was measured.
    (pytester.path / "short.waypoints").write_text((MISSIONS / "square.waypoints").read_text())
    (pytester.path / "short.expect.toml").write_text(
        "[conditions]\nseed = 1\nmax_sim_s = 40\n"
        "[expect]\ncompleted = true\nsim_time_max_s = 10.0\nbattery_remaining_min_pct = 50.0\n")
    result = pytester.runpytest_subprocess("-q", "-rA")
    result.assert_outcomes(passed=2, failed=2)  # battery and not crashed pass
    out = result.stdout.str()
    assert "completed: expected True, got False" in out
    assert "sim_time_s = 4" in out and "exceeds 10.0" in out  # the measured figure, 40-41 s
    # Why the flight ended, in each failure's own report (the short summary repeats it only as far
    # as the terminal is wide, so it is not counted).
    reports = [line for line in out.splitlines() if line.startswith("short.waypoints: ")]
    assert len(reports) == 2 and all("simulated time limit 40 s" in line for line in reports)


def test_uav_stack_and_uav_lockstep_fixtures(pytester):
    pytester.makepyfile(test_user="""
        from pymavlink import mavutil

        def test_stack_serves_a_fixed_wing_ardupilot(uav_stack):
            m = mavutil.mavlink_connection(uav_stack.url)
            hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=30)
            assert hb is not None and hb.type == mavutil.mavlink.MAV_TYPE_FIXED_WING
            assert hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA

        def test_lockstep_rests_at_home_disarmed(uav_lockstep):
            ls = uav_lockstep(seed=3)
            ls.run(2.0)
            assert not ls.ap.armed and ls.sim.truth().on_ground and ls.ap.home is not None
    """)
    result = pytester.runpytest_subprocess("-q")
    result.assert_outcomes(passed=2)


def test_uav_fleet_fixture_serves_each_vehicle_on_its_own_port_with_its_own_id(pytester):
    pytester.makepyfile(test_user_fleet="""
        import pytest

        @pytest.mark.uav_fleet(count=2)
        def test_two_vehicles(uav_fleet):
            assert uav_fleet.sysids == [1, 2]
            for i in range(2):
                c = uav_fleet.client(i, connect_timeout=90)
                c.wait_ready(90)
                assert c.last_heartbeat.get_srcSystem() == uav_fleet.sysids[i]
                assert c.params()["SYSID_THISMAV"] == uav_fleet.sysids[i]
                c.close()
    """)
    result = pytester.runpytest_subprocess("-q")
    result.assert_outcomes(passed=1)


def test_uav_count_flies_each_mission_file_with_a_fleet_and_names_the_vehicle_that_failed(pytester):
    # The short flight again, with two vehicles on one clock: the battery holds for both, the
    # time limit fails for both, and each item reports both vehicles' figures.
    (pytester.path / "short.waypoints").write_text((MISSIONS / "square.waypoints").read_text())
    (pytester.path / "short.expect.toml").write_text(
        "[conditions]\nseed = 1\nmax_sim_s = 40\n"
        "[expect]\nsim_time_max_s = 10.0\nbattery_remaining_min_pct = 50.0\n")
    result = pytester.runpytest_subprocess("-q", "-rA", "--uav-count", "2")
    result.assert_outcomes(passed=2, failed=1)  # battery and not crashed pass
    out = result.stdout.str()
    failure = [line for line in out.splitlines() if line.startswith("short.waypoints: sysid ")]
    assert len(failure) == 1 and "2 of 2 vehicles failed" in failure[0], out[-3000:]
    measured = [line for line in out.splitlines() if line.startswith("sysid 1: battery_remaining_pct")]
    assert measured and "; sysid 2: battery_remaining_pct" in measured[0], out[-3000:]
