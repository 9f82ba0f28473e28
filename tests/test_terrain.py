"""Terrain: SRTM tiles read and interpolated (uavmath/terrain.py), the simulator's ground on them,
terrain-frame missions followed over them, TERRAIN_REPORT and TERRAIN_CHECK as AP_Terrain answers.
The tiles are synthetic, written here: a slope, and a hill north of the simulator's home."""
import dataclasses
import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.navigator import NavState
from autopilot.params import Params
from autopilot.services.gcs import GcsSession, VehicleHub
from autopilot.vehicle import TERRAIN_TEXT, Autopilot
from harness.inprocess import fly, simulator
from harness.stack import terrain_args
from sitl.ground import resting_depth
from sitl.simulator import DEFAULT_HOME, Simulator
from uavmath.geodesy import geodetic_to_ned, ned_to_geodetic
from uavmath.terrain import VOID, Flat, SrtmTerrain, TerrainError, tile_name

from test_mission_commands import TAKEOFF, mission

C = mavlink
SRTM3 = 1201
HOME = DEFAULT_HOME  # 23.1586 N 113.3540 E, 20 m: tile N23E113
HILL_N_M, HILL_HEIGHT_M, HILL_SIGMA_M = 700.0, 40.0, 250.0


def write_tile(directory, name: str, heights: np.ndarray) -> None:
    """An .hgt file: big-endian int16, rows north to south."""
    heights.astype(">i2").tofile(directory / name)


def slope(n: int = SRTM3) -> np.ndarray:
    """Height = 10 x row + column, so every sample is known exactly."""
    i, j = np.mgrid[0:n, 0:n]
    return (10 * i + j).astype(np.int16)


def hill(n: int = SRTM3) -> np.ndarray:
    """N23E113: level at home's altitude with a round hill HILL_N_M north of home."""
    i, j = np.mgrid[0:n, 0:n]
    lat = 24.0 - i / (n - 1)
    lon = 113.0 + j / (n - 1)
    top_lat, top_lon, _ = ned_to_geodetic(HOME, HILL_N_M, 0.0, 0.0)
    dn = (lat - top_lat) * 110_770.0
    de = (lon - top_lon) * 110_770.0 * math.cos(math.radians(HOME.lat_deg))
    return np.round(HOME.alt_m + HILL_HEIGHT_M * np.exp(-(dn * dn + de * de) / (2 * HILL_SIGMA_M ** 2))).astype(np.int16)


def ground_under(terrain, lat: float, lon: float) -> float:
    """Where both programs put the ground (AMSL): home's altitude plus the terrain's rise from
    home's, as ArduPilot SITL and AP_Terrain do."""
    return HOME.alt_m + terrain.height_amsl(lat, lon) - terrain.height_amsl(HOME.lat_deg, HOME.lon_deg)


@pytest.fixture
def hill_terrain(tmp_path):
    write_tile(tmp_path, "N23E113.hgt", hill())
    return SrtmTerrain(tmp_path)


# --- reading and interpolating ---------------------------------------------------------------

def test_tile_names_are_the_south_west_corner():
    assert tile_name(-35.36, 149.16) == "S36E149.hgt"
    assert tile_name(23.1586, 113.354) == "N23E113.hgt"
    assert tile_name(47.6, -122.1) == "N47W123.hgt"
    assert tile_name(0.5, -0.5) == "N00W001.hgt"


def test_height_exact_at_the_samples_and_bilinear_between(tmp_path):
    write_tile(tmp_path, "S36E149.hgt", slope())
    t = SrtmTerrain(tmp_path)
    step = 1.0 / (SRTM3 - 1)
    for i, j in ((0, 0), (10, 20), (600, 601), (1199, 3), (1200, 1200)):
        lat, lon = -35.0 - i * step, 149.0 + j * step
        assert t.height_amsl(lat, lon) == pytest.approx(10 * i + j, abs=1e-6)
    # a quarter of the way down and a third of the way across the cell at (100, 200)
    lat, lon = -35.0 - (100 + 0.25) * step, 149.0 + (200 + 1 / 3) * step
    assert t.height_amsl(lat, lon) == pytest.approx(10 * 100.25 + 200 + 1 / 3, abs=1e-6)
    assert t.tiles_loaded == 1


def test_srtm1_tiles_and_voids(tmp_path):
    h = np.full((3601, 3601), 500, dtype=np.int16)
    h[1800, 1800] = VOID
    write_tile(tmp_path, "N10E010.hgt", h)
    t = SrtmTerrain(tmp_path)
    step = 1.0 / 3600
    assert t.height_amsl(10.5, 10.5 + 0.3 * step) == pytest.approx(500.0)  # next to the void, not a pit
    assert t.height_amsl(10.5, 10.5) == pytest.approx(500.0)                # on it: its neighbours'


def test_flat_is_level_ground():
    assert Flat(20.0).height_amsl(-35.0, 149.0) == 20.0
    with pytest.raises(TerrainError, match="not finite"):
        Flat(math.nan)


@pytest.mark.parametrize("name, size, message", [
    ("S36E149.hgt", 1000, "S36E149.hgt: 1000 bytes is not an SRTM tile"),
    ("N95E000.hgt", SRTM3 * SRTM3 * 2, "N95E000.hgt: no such 1-degree tile"),
])
def test_bad_tiles_are_refused_naming_the_file(tmp_path, name, size, message):
    (tmp_path / name).write_bytes(b"\0" * size)
    with pytest.raises(TerrainError, match=message):
        SrtmTerrain(tmp_path)


def test_a_missing_directory_or_tile_is_named(tmp_path):
    with pytest.raises(TerrainError, match="does not exist"):
        SrtmTerrain(tmp_path / "nowhere")
    with pytest.raises(TerrainError, match="holds no SRTM .hgt tiles"):
        SrtmTerrain(tmp_path)
    write_tile(tmp_path, "S36E149.hgt", slope())
    with pytest.raises(TerrainError, match="no terrain tile S35E149.hgt in"):
        SrtmTerrain(tmp_path).height_amsl(-34.5, 149.5)


def test_the_command_lines_refuse_a_bad_tile_naming_it(tmp_path, capsys):
    from autopilot.__main__ import main as autopilot_main
    from sitl.__main__ import main as sitl_main
    (tmp_path / "N23E113.hgt").write_bytes(b"\0" * 10)
    assert sitl_main(["--terrain", str(tmp_path), "--duration", "0"]) == 2
    assert "N23E113.hgt: 10 bytes is not an SRTM tile" in capsys.readouterr().err
    assert autopilot_main(["--terrain", str(tmp_path), "--state-dir", str(tmp_path / "s")]) == 2
    assert "N23E113.hgt: 10 bytes is not an SRTM tile" in capsys.readouterr().err
    assert terrain_args(["--seed", "1", "--terrain", "D"]) == ["--terrain", "D"]


# --- the simulator's ground ------------------------------------------------------------------

def test_a_flat_model_at_home_altitude_flies_the_same_flight_bit_for_bit():
    """The terrain path (a lookup each wind step) on level ground at home gives today's flight."""
    items = mission(HOME, TAKEOFF, (C.MAV_CMD_NAV_WAYPOINT, 300, 0, 50.0))
    stop = dict(max_s=40.0)
    a = fly(items, seed=2, wind=(4.0, 30.0, 1.0), **stop).sim
    b = fly(items, seed=2, wind=(4.0, 30.0, 1.0), sim=simulator(2, (4.0, 30.0, 1.0), terrain=Flat(HOME.alt_m)),
            **stop).sim
    assert a.x == b.x and a.time_s == b.time_s


def test_the_aircraft_rests_on_the_terrain_under_it(hill_terrain):
    """Set down a few centimetres above the hill's top, the aircraft settles there, on the
    terrain's height; thrown from there, it is thrown from the hill."""
    sim = Simulator(seed=0, terrain=hill_terrain)
    sim.x[0] = HILL_N_M
    sim._state_changed()
    sim.x[2] = sim._ground_d + resting_depth(sim.af) - 0.05
    sim.held = False
    sim._state_changed()
    sim.advance(2.0)
    t = sim.truth()
    ground = ground_under(hill_terrain, t.lat_deg, t.lon_deg)
    assert t.on_ground and not t.crashed, t.crash_reason
    assert ground > HOME.alt_m + HILL_HEIGHT_M - 2.0
    assert abs(t.alt_m - ground) < 0.3          # resting on the hill, not on home's level
    assert sim.hand_launch()
    assert sim.truth().alt_m == pytest.approx(ground + sim.af.launch_height, abs=0.3)


# --- terrain-frame missions over the hill -----------------------------------------------------

def hill_mission(height: float):
    items = list(mission(HOME, TAKEOFF, (C.MAV_CMD_NAV_WAYPOINT, HILL_N_M, 0, height),
                         (C.MAV_CMD_NAV_WAYPOINT, 1400.0, 0, height)))
    for k in (2, 3):
        items[k] = dataclasses.replace(items[k], frame=C.MAV_FRAME_GLOBAL_TERRAIN_ALT)
    return tuple(items)


def clearances(flight, terrain, when) -> list[float]:
    """The aircraft's height above the ground under it at each logged step `when(sample)` holds."""
    out = []
    for s in flight.lockstep.log:
        if when(s):
            lat, lon, alt = ned_to_geodetic(HOME, *s.pos)
            out.append(alt - ground_under(terrain, lat, lon))
    return out


def test_a_terrain_frame_mission_clears_the_hill_by_its_height_above_terrain(hill_terrain):
    """Takeoff to 40 m, then 45 m above the terrain to the hill's top and on down its far side:
    the first leg climbs from the takeoff's height above the terrain to 45 m over the leg (the
    altitude slope, as ArduPlane's set_offset_altitude_location in the terrain), the second holds
    45 m above the terrain as it falls away."""
    height = 45.0
    f = fly(hill_mission(height), seed=1, max_s=200, terrain=hill_terrain, stop_when=lambda ls: 3 in ls.ap.reached)
    said = [t for _, t in f.ap.events]
    assert TERRAIN_TEXT not in said and not f.sim.crashed and 3 in f.ap.reached
    assert min(clearances(f, hill_terrain, lambda s: s.pos[0] > 200.0)) > 33.0  # never nearer the hill
    down = clearances(f, hill_terrain, lambda s: s.current == 3)
    assert all(abs(c - height) < 4.0 for c in down)       # down the far side: 45 m above it
    peak = max(-s.pos[2] for s in f.lockstep.log)
    assert peak > HILL_HEIGHT_M + height - 5.0            # over the top: the hill's height higher


def test_without_data_the_same_mission_flies_above_home_and_says_so(hill_terrain):
    f = fly(hill_mission(45.0), seed=1, max_s=120, stop_when=lambda ls: 2 in ls.ap.reached)
    assert [t for _, t in f.ap.events].count(TERRAIN_TEXT) == 1
    peak = max(-s.pos[2] for s in f.lockstep.log if abs(s.pos[0] - HILL_N_M) < 50.0)
    assert abs(peak - 45.0) < 8.0                         # level ground: above home


# --- TERRAIN_REPORT, TERRAIN_CHECK -----------------------------------------------------------

def located_ap(terrain, north: float, up: float) -> Autopilot:
    ap = Autopilot(terrain=terrain)
    lat, lon, alt = ned_to_geodetic(HOME, north, 0.0, -up)
    ap.home = HOME
    ap.state = NavState(1.0, geodetic_to_ned(HOME, lat, lon, alt), (18.0, 0.0, 0.0), 0, 0, 0, 0, 0, 0, 18.0)
    ap.state_time = 1.0
    return ap


def session(ap) -> GcsSession:
    return GcsSession(VehicleHub(ap, 0.0), 0.0)


def test_terrain_report_at_the_aircraft_as_ap_terrain_sends_it(hill_terrain):
    from autopilot.services.telemetry import SENDERS
    ap = located_ap(hill_terrain, HILL_N_M, 100.0)
    r = SENDERS["TERRAIN_REPORT"](session(ap))
    lat, lon, _ = ned_to_geodetic(HOME, HILL_N_M, 0.0, 0.0)
    ground = hill_terrain.height_amsl(lat, lon)
    assert (r.lat, r.lon) == (round(lat * 1e7), round(lon * 1e7))
    assert r.spacing == 100 and r.pending == 0 and r.loaded == 1
    assert r.terrain_height == pytest.approx(ground, abs=1e-3)
    at_home = hill_terrain.height_amsl(HOME.lat_deg, HOME.lon_deg)
    assert r.current_height == pytest.approx(100.0 - (ground - at_home), abs=1e-3)  # above the hilltop
    ap.params.set("TERRAIN_SPACING", 30)
    assert SENDERS["TERRAIN_REPORT"](session(ap)).spacing == 30
    ap.params.set("TERRAIN_ENABLE", 0)
    assert SENDERS["TERRAIN_REPORT"](session(ap)) is None


def test_terrain_report_without_data_says_spacing_0():
    from autopilot.services.telemetry import SENDERS
    r = SENDERS["TERRAIN_REPORT"](session(located_ap(None, 0.0, 50.0)))
    assert (r.spacing, r.terrain_height, r.current_height, r.pending, r.loaded) == (0, 0.0, 0.0, 0, 0)


def test_terrain_check_is_answered_with_the_report_for_that_place(hill_terrain):
    ap = located_ap(hill_terrain, 0.0, 60.0)
    lat, lon, _ = ned_to_geodetic(HOME, HILL_N_M, 0.0, 0.0)
    s = session(ap)
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    frame = mavlink.MAVLink_terrain_check_message(round(lat * 1e7), round(lon * 1e7)).pack(gcs)
    out = [m for m in mavlink.MAVLink(None).parse_buffer(s.receive(frame, 1.0)) or []
           if m.get_type() == "TERRAIN_REPORT"]
    assert len(out) == 1
    r = out[0]
    assert (r.lat, r.lon, r.spacing) == (round(lat * 1e7), round(lon * 1e7), 100)
    assert r.terrain_height == pytest.approx(hill_terrain.height_amsl(lat, lon), abs=1e-3)
    at_home = hill_terrain.height_amsl(HOME.lat_deg, HOME.lon_deg)
    assert r.current_height == pytest.approx(60.0 - (r.terrain_height - at_home), abs=1e-3)


def terrain_frame_plan():
    items = list(mission(HOME, (C.MAV_CMD_NAV_TAKEOFF, 0, 0, 40.0), (C.MAV_CMD_NAV_WAYPOINT, 600.0, 0.0, 50.0)))
    items[2] = dataclasses.replace(items[2], frame=C.MAV_FRAME_GLOBAL_TERRAIN_ALT)
    return tuple(items)


def test_a_terrain_mission_will_not_arm_with_terrain_disabled_or_before_its_terrain_is_known(hill_terrain):
    """AP_Arming::terrain_checks, under ARMING_CHECK's parameters bit: TERRAIN_ENABLE 0 refuses,
    "terrain disabled"; with tiles, the look-ahead over the mission's waypoints (five points
    each: 10 grid spacings out at 45, 135, 225, 315 degrees, then the waypoint) must be done
    first, and a waypoint off the tiles keeps it "waiting for terrain data"."""
    from autopilot.mission import MISSION
    from autopilot.terrain_prefetch import mission_points
    ap = located_ap(hill_terrain, 0.0, 0.0)
    assert not ap.plans.replace(MISSION, terrain_frame_plan())
    assert "waiting for terrain data" in ap.arming_problems()    # not looked ahead yet
    ap._fetch_terrain()
    assert not any("terrain" in p for p in ap.arming_problems())
    ap.params.set("TERRAIN_ENABLE", 0)
    assert "terrain disabled" in ap.arming_problems()
    ap.params.set("ARMING_CHECK", 1 << 4)                      # INS only: the terrain check is not made
    assert not any("terrain" in p for p in ap.arming_problems())
    ap.params.set("ARMING_CHECK", 1)
    ap.params.set("TERRAIN_ENABLE", 1)
    wp = ap.plans.get(MISSION)[2]
    pts = mission_points(ap.plans.get(MISSION), 100.0)
    assert len(pts) == 5 and pts[-1] == (wp.lat_deg, wp.lon_deg)
    first = geodetic_to_ned(HOME, *pts[0], 0.0)                 # 1 km out at 45 degrees from the waypoint
    there = geodetic_to_ned(HOME, wp.lat_deg, wp.lon_deg, 0.0)
    assert (first[0] - there[0], first[1] - there[1]) == pytest.approx((707.1, 707.1), abs=5.0)  # (flat earth)
    far = dataclasses.replace(wp, lat_deg=wp.lat_deg + 3.0)      # no tile there
    assert not ap.plans.replace(MISSION, ap.plans.get(MISSION)[:2] + (far,))
    ap._fetch_terrain()
    assert "waiting for terrain data" in ap.arming_problems()


def ridge(n: int = SRTM3) -> np.ndarray:
    """N23E113: level at home's altitude, then a 100 m rise over 200 m from 700 m north of home
    (a slope of 1 in 2, steeper than this aircraft climbs at its cruise speed), level on top."""
    i = np.mgrid[0:n, 0:n][0]
    lat = 24.0 - i / (n - 1)
    top_lat, _, _ = ned_to_geodetic(HOME, 900.0, 0.0, 0.0)
    dn = (lat - top_lat) * 110_770.0
    return np.round(HOME.alt_m + 100.0 * np.clip((dn + 200.0) / 200.0, 0.0, 1.0)).astype(np.int16)


@pytest.mark.parametrize("lookahead", [0, 2000])
def test_terrain_lookahead_climbs_early_for_a_ridge_too_steep_to_follow(tmp_path, lookahead):
    """Plane::lookahead_adjustment: 40 m above the terrain toward a ridge that rises 100 m in
    200 m. Looking ahead (TERRAIN_LOOKAHD, ArduPlane's 2000 m) the aircraft climbs early, at half
    TECS_CLMB_MAX, and clears the ridge by more than 30 m; tracking only the terrain under it
    (TERRAIN_LOOKAHD 0) it cannot climb as fast as the ground rises and flies into the slope."""
    write_tile(tmp_path, "N23E113.hgt", ridge())
    t = SrtmTerrain(tmp_path)
    items = list(mission(HOME, TAKEOFF, (C.MAV_CMD_NAV_WAYPOINT, 400.0, 0, 40.0),
                         (C.MAV_CMD_NAV_WAYPOINT, 1600.0, 0, 40.0)))
    for k in (2, 3):
        items[k] = dataclasses.replace(items[k], frame=C.MAV_FRAME_GLOBAL_TERRAIN_ALT)
    p = Params()
    p.set("TERRAIN_LOOKAHD", lookahead)
    f = fly(tuple(items), params=p, seed=1, max_s=300, terrain=t, stop_when=lambda ls: 3 in ls.ap.reached)
    if lookahead:
        assert not f.sim.crashed and 3 in f.ap.reached
        assert min(clearances(f, t, lambda s: s.current == 3)) > 30.0
    else:
        assert f.sim.crashed and 3 not in f.ap.reached
