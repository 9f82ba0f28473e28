"""Homes as ArduPilot SITL users give them: any sign, or a named location (sim_vehicle.py -L)."""
import subprocess
import sys

import pytest

from sitl.locations import join_negative_values, read_locations, resolve


def test_named_locations_are_ardupilots():
    cmac = resolve("cmac")  # any case, as sim_vehicle.py -L
    assert (cmac.home.lat_deg, cmac.home.lon_deg, cmac.home.alt_m, cmac.heading_deg) == \
        (-35.363261, 149.165230, 584.0, 353.0)
    assert len(read_locations()) >= 10


@pytest.mark.parametrize("text, lat, lon, heading", [
    ("-35.363418,149.163394,584", -35.363418, 149.163394, 0.0),
    ("40.07,-105.23,1586,80", 40.07, -105.23, 80.0),
    (" -26.58 , 151.84 , 444 , -10", -26.58, 151.84, 350.0),
])
def test_coordinates_of_any_sign(text, lat, lon, heading):
    loc = resolve(text)
    assert (loc.home.lat_deg, loc.home.lon_deg, loc.heading_deg) == (lat, lon, heading)


@pytest.mark.parametrize("text, where", [
    ("-35.3,149.1", "expected LAT,LON,ALT"), ("-95,149.1,584", "latitude in"), ("a,b,c", "expected numbers"),
    ("Atlantis", "not a location name"), ("nan,1,2", "all finite")])
def test_bad_homes_are_refused_naming_what_is_wrong(text, where):
    with pytest.raises(ValueError, match=where):
        resolve(text)


def test_a_negative_home_value_is_not_taken_for_an_option():
    assert join_negative_values(["--home", "-35.3,149.1,584", "--seed", "-1"]) == \
        ["--home=-35.3,149.1,584", "--seed", "-1"]


def test_uav_sitl_takes_a_southern_home_and_refuses_an_unknown_name():
    run = lambda *a: subprocess.run([sys.executable, "-m", "sitl", *a], capture_output=True, text=True,  # noqa: E731
                                    timeout=120)
    assert run("--home", "-35.363418,149.163394,584", "--duration", "0.1").returncode == 0
    bad = run("-L", "Nowhere", "--duration", "0.1")
    assert bad.returncode == 2 and "CMAC" in bad.stderr
