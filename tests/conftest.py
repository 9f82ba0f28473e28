import os
import subprocess
import sys

import pytest
from hypothesis import settings

collect_ignore = ["fuzz"]  # tests/fuzz/atheris_gcs.py is run by hand, with atheris installed

from sitl.airframe import load_airframe

# Property tests draw the same examples on every run (a CI failure replays as it failed); set
# HYPOTHESIS_PROFILE=explore for fresh random examples when hunting for new bugs.
settings.register_profile("ci", derandomize=True)
settings.register_profile("explore", derandomize=False, max_examples=2000)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="session")
def af():
    return load_airframe()


@pytest.fixture
def uav_gcs():
    """Run `uav-gcs ARGS...` as a user would (a subprocess); returns the CompletedProcess."""
    def run(*args, timeout=120):
        return subprocess.run([sys.executable, "-m", "gcs_tools", *args], capture_output=True, text=True,
                              timeout=timeout)
    return run


# `make test-fast` runs `pytest -m "not slow"`: the pure cores' tests. Slow are the end-to-end
# modules (processes, sockets, clients, whole flights) and a few long tests of core modules; the
# mission files collected by the plugin are slow too. One list, so a new module is fast unless
# it is named here (or marks itself with @pytest.mark.slow).
SLOW_MODULES = {
    "test_cli", "test_compare_paths", "test_docker", "test_e2e_dronekit", "test_e2e_logs", "test_e2e_mavproxy",
    "test_e2e_mavsdk", "test_e2e_persistence", "test_e2e_pymavlink", "test_e2e_signing", "test_e2e_terrain",
    "test_failsafes_lockstep",
    "test_fuzz", "test_link_drops", "test_qgc_connect",
    "test_lossy_link", "test_mission_check", "test_missions_lockstep", "test_montecarlo", "test_pytest_plugin",
    "test_security", "test_sim_link_loss", "test_soak", "test_trim_modes", "test_up",
}
SLOW_TESTS = (
    "tests/test_takeoff_first.py::test_fly_takes_off_first_in_takeoff_mode_then_flies_the_mission",  # two processes
    "tests/test_plot_logs.py::test_uav_gcs_plot_draws_a_bin_and_tells_it_by_its_content",  # a uav-gcs subprocess
    "tests/test_locations.py::test_uav_sitl_takes_a_southern_home_and_refuses_an_unknown_name",  # uav-sitl ones
    "tests/test_wind.py::test_dryden_psd_matches_analytic",
    "tests/test_wind.py::test_dryden_std_matches_sigma",
    "tests/test_simulator.py::test_compiled_and_python_physics_fly_the_same_flight",
    "tests/test_param_service.py::test_garbage_never_raises_and_never_stores_an_invalid_value",
    "tests/test_persistence.py::test_sigkill_mid_write_leaves_old_or_new_never_partial",
    "tests/test_fuzz_core.py::test_session_survives_every_message_with_hostile_fields_while_flying",
)


# `make test` runs the rest two at a time (pytest-xdist: -n 2, one per core) and these modules one
# at a time after them: each starts the two programs, a client or a process pool, and runs in
# real time (a stack at 1x, a link's timeouts, a pool that wants both cores), so it gets the
# machine to itself as it would alone. Flights in lockstep are in the first part (the mission
# files, the pytest plugin's, the take-off-first one, the two-process SIM_ one): `uav-gcs fly
# --speedup max` waits on nothing but the two programs, so a loaded machine makes it slower, not
# different (a mission file's items on one worker: harness/pytest_plugin.py's xdist_group).
SERIAL_MODULES = {
    "test_cli", "test_docker", "test_e2e_dronekit", "test_e2e_ground_view", "test_e2e_logs", "test_e2e_mavproxy",
    "test_e2e_mavsdk", "test_e2e_persistence", "test_e2e_pymavlink", "test_e2e_signing", "test_e2e_terrain",
    "test_fleet", "test_fleet_clock", "test_fuzz",
    "test_locations", "test_lossy_link", "test_montecarlo", "test_persistence", "test_plot_logs",
    "test_qgc_connect", "test_security", "test_sim_link_loss",
    "test_up", "test_gcs_cli", "test_endpoints",
}
# Fleets flown in lockstep (`fly`/`regress --count`): slower on a loaded machine, not different.
PARALLEL_TESTS = (
    "tests/test_fleet.py::test_fly_count_flies_a_mission_per_vehicle_and_reports_each_and_the_fleet",
    "tests/test_fleet.py::test_regress_count_flies_each_mission_with_the_fleet_and_fails_the_one_a_vehicle_missed",
)


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: end-to-end or long; left out of `make test-fast`")
    config.addinivalue_line("markers", "serial: runs alone after the parallel part of `make test` (real time, processes)")


def pytest_collection_modifyitems(config, items):
    for item in items:
        module = item.nodeid.split("::", 1)[0]
        name = module.rsplit("/", 1)[-1].removesuffix(".py")
        if module.startswith("missions/") or name in SLOW_MODULES or item.nodeid.startswith(SLOW_TESTS):
            item.add_marker(pytest.mark.slow)
        if module.startswith("tests/") and name in SERIAL_MODULES and not item.nodeid.startswith(PARALLEL_TESTS):
            item.add_marker(pytest.mark.serial)
