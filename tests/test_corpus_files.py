"""The corpus (missions/corpus/, described file by file in its SOURCES.md): real mission, fence and
rally files from ArduPilot, QGroundControl, MAVSDK, PX4, MAVProxy and DroneKit, each read into what
its own tool reads from it; the malformed ones, real or broken here on purpose, refused naming the
file, the line or key, and what was expected.

The counts, homes and item values below were read off each file by hand, not computed from it.
`parse` is used throughout; whether the vehicle takes a file's commands is `load`'s question: it
takes what ArduPlane takes, and refuses the others with ArduPlane's answer (tested below)."""
import dataclasses
import json
import math
import re
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as C

from gcs_tools.missionfile import MissionFileError, load, parse

CORPUS = Path(__file__).resolve().parent.parent / "missions" / "corpus"

CMAC = (-35.363262, 149.165237, 584.090027)

# file: (mission items including home, fence items, rally points, home as row 0 or plannedHomePosition says)
EXPECTED = {
    "ardupilot/Circuit_ap-circuit.txt": (8, 0, 0, CMAC),
    "ardupilot/DO_CHANGE_SPEED_mission.txt": (9, 0, 0, (-35.363262, 149.165237, 584.089966)),
    "ardupilot/DeepStall_plane-deepstall-mission.txt": (5, 0, 0, CMAC),
    "ardupilot/FenceAltCeilFloor_flaps.txt": (12, 0, 0, CMAC),
    "ardupilot/Landing-Drift_ap-circuit.txt": (10, 0, 0, (-35.363257, 149.165237, 584.099976)),
    "ardupilot/MAV_CMD_DO_GO_AROUND_mission.txt": (7, 0, 0, (-35.363262, 149.165238, 584.089966)),
    "ardupilot/MISSION_CHECKSUM_empty.txt": (0, 0, 0, None),
    "ardupilot/MainFlight_ap1.txt": (8, 0, 0, (-35.362881, 149.165222, 582.0)),
    "ardupilot/MissionItemTypes_items.txt": (28, 0, 0, (-35.362938, 149.165085, 585.0)),
    "ardupilot/MissionOpaqueID_jumpcount.txt": (8, 0, 0, (-35.363262, 149.165238, 584.090027)),
    "ardupilot/MissionOpaqueID_justhome.txt": (1, 0, 0, (-35.362938, 149.165085, 650.0)),
    "ardupilot/Mission_CMAC-soar.txt": (8, 0, 0, (-35.362938, 149.165085, 584.409973)),
    "ardupilot/TakeoffAuto4_catapult.txt": (12, 0, 0, (-35.363262, 149.165237, 584.390015)),
    "ardupilot/TerrainAvoidAppletPitching_TopOfTheWorldShort.waypoints":
        (24, 0, 0, (64.1624777, -139.8402246, 1108.84)),
    "ardupilot/TerrainMission_ap-terrain.txt": (8, 0, 0, CMAC),
    "ardupilot/ThrottleFailsafeFence_CMAC-fence.txt": (0, 5, 0, None),
    "ardupilot/AdvancedNavigationEAHRS_ap1.txt": (6, 0, 0, CMAC),
    "ardupilot/AerobaticsScripting_rust_mission_rust-aerobatics.txt": (10, 0, 0, (-35.363262, 149.165237, 584.089966)),
    "ardupilot/AltitudeSlopeMaxHeight_rapid-descent-then-climb.txt": (12, 0, 0, CMAC),
    "ardupilot/ArmFeatures_test_arming.txt": (2, 0, 0, (-35.363262, 149.165237, -0.11)),
    "ardupilot/AutoLandMode_autoland_mission.txt": (3, 0, 0, (-35.363262, 149.165238, 584.089966)),
    "ardupilot/BootInAUTO_mission.txt": (3, 0, 0, (0.0, 0.0, 0.0)),  # row 0 all zeros: no home written
    "ardupilot/DO_CHANGE_RADIUS_mission.txt": (10, 0, 0, (-35.363262, 149.165237, 584.390015)),
    "ardupilot/DeepStall_plane-deepstall-relative-mission.txt": (5, 0, 0, CMAC),
    "ardupilot/EKFlaneswitch_CMAC-circuit.txt": (8, 0, 0, (-35.362938, 149.165085, 585.090027)),
    "ardupilot/FenceAltCeilFloor_CMAC-mission.txt": (9, 0, 0, (-35.362938, 149.165086, 585.090027)),
    "ardupilot/FenceBreachedChangeMode_flaps.txt": (12, 0, 0, (-35.363262, 149.165237, 584.390015)),
    "ardupilot/FlyEachFrame_basic.txt": (12, 0, 0, (-35.363262, 149.165237, 584.390015)),
    "ardupilot/FullRateClimbout_mission.txt": (5, 0, 0, (-27.274439, 151.290064, 343.100006)),
    "ardupilot/GUIDEDToAUTO_mission.txt": (35, 0, 0, (-27.272924, 151.290848, 10.0)),
    "ardupilot/GlidePolar_CMAC-glidepolar.txt": (14, 0, 0, (-35.363263, 149.165238, 584.090027)),
    "ardupilot/GlideSlopeThresh_rapid-descent-then-climb.txt": (12, 0, 0, CMAC),
    "ardupilot/LargeMissions_Kingaroy-vlarge.txt": (529, 0, 0, (-26.584778, 151.842333, 0.0)),
    "ardupilot/MAV_CMD_NAV_DELAY_mission.txt": (13, 0, 0, (-27.274439, 151.290064, 343.100006)),
    "ardupilot/MAV_CMD_NAV_LOITER_TO_ALT_mission.txt": (9, 0, 0, (-27.274439, 151.290064, 343.100006)),
    "ardupilot/MissionItemTypes_loiter-unlimited.txt": (8, 0, 0, (-35.362938, 149.165085, 585.0)),
    "ardupilot/MissionItemTypes_rtl.txt": (9, 0, 0, (-35.362938, 149.165085, 585.0)),
    "ardupilot/MissionOpaqueID_text.txt": (373, 0, 0, (-35.363261, 149.165230, 584.090027)),
    "ardupilot/Parachute_plane-parachute-mission.txt": (4, 0, 0, (-35.362045, 149.165878, 584.280029)),
    "ardupilot/PlaneFollowApplet_ap1.txt": (9, 0, 0, (-35.363261, 149.165230, 584.089966)),
    "ardupilot/RelocateMission_plane-CMAC-elbow.txt": (9, 0, 0, (-35.363262, 149.165237, 584.09)),
    "ardupilot/Rewind_On_Resume_mission.txt": (6, 0, 0, (-35.363262, 149.165237, 583.91)),
    "ardupilot/ShipLanding_takeoff100.txt": (2, 0, 0, (37.625620, -122.332354, 0.1)),
    "ardupilot/TECS_LAND_ARSPD_mission.txt": (11, 0, 0, (-35.363262, 149.165237, 584.390015)),
    "ardupilot/TakeoffBadLevelOff_flaps_tkoff_50.txt": (12, 0, 0, (-35.363262, 149.165237, 584.390015)),
    "ardupilot/TerrainMissionInterrupt_ap-terrain.txt": (8, 0, 0, (-35.363262, 149.165237, 584.09)),
    "ardupilot/TestGripperMission_plane-gripper-mission.txt": (9, 0, 0, (-35.362045, 149.165878, 584.280029)),
    "quadplane/FlyEachFrame_basic-quadplane.txt": (12, 0, 0, (-35.363262, 149.165237, 584.390015)),
    "quadplane/ICEngineMission_mission.txt": (6, 0, 0, (-27.274439, 151.290064, 343.089996)),
    "quadplane/KalaupapaCanyonRun_mission.txt": (25, 0, 0, (21.16564233, -156.88680160, 165.25)),
    "quadplane/Mission_Dalby-OBC2016.txt": (35, 0, 0, (-27.274440, 151.290064, 343.100006)),
    "qgc/ArduPilotSITL-ArduPlane.plan": (11, 0, 0, (-35.363261, 149.16523, 584.0)),
    "qgc/MissionPlanner.waypoints": (6, 0, 0, (47.660459, -122.103167, 5.21)),
    "qgc/OldFileFormat.mission": (7, 0, 0, (47.660137763851573, -122.29411931627152, 0.0)),
    "qgc/SectionTest.plan": (6, 0, 0, (47.633389756176875, -122.09076300000001, 20.0)),
    "qgc/TerrainTest-ArduPlane.plan": (11, 0, 0, (47.6305111, -122.0863806, 9.26)),
    "qgc/simple_square.plan": (6, 0, 0, (47.397742, 8.545594, 488.0)),
    "mavsdk/fly_qgc_mission_qgroundcontrol_sample.plan": (10, 0, 0, (47.3977416, 8.5455959, 488.111)),
    "mavsdk/qgroundcontrol_sample_with_survey.plan":
        (14, 0, 0, (47.39801775617688, 8.545149580000002, 483.4261075265049)),
    "mavsdk/mission_planner_sample.txt": (4, 0, 0, (47.3978101, 8.5455380, 15.0)),
    "px4/FW_mission_1.plan": (6, 0, 0, (47.397742, 8.545594, 488.0)),
    "mavproxy/cmac-foamy-mission-cw.txt": (12, 0, 0, (-35.363262, 149.165237, 584.039978)),
    "mavproxy/cmac-foamy-rally.txt": (0, 0, 1, None),
    "mavproxy/plane-mission-geometry.txt": (16, 0, 0, (-35.3632610, 149.1652300, 584.0)),
    "mavproxy/springvalley-foamy-fence.txt": (0, 5, 0, None),
    "dronekit/mpmission.txt": (8, 0, 0, (-35.360500, 149.172363, 747.0)),
}

# file: what its refusal says (a regular expression), naming the line or key and what was expected
REFUSED = {
    "ardupilot/locations.txt":
        r"locations\.txt: line 2: expected 'QGC WPL 110', a QGroundControl \.plan .* got 'OSRF0=37",
    "mavsdk/qgroundcontrol_sample_with_structured_scan.plan":
        r"with_structured_scan\.plan: key mission\.items\[1\]\.complexItemType: 'StructureScan': a structure scan "
        r"is not stored as mission items .* expected \"survey\" or \"CorridorScan\"",
    "mavsdk/qgroundcontrol_sample_with_survey_missing_items.plan":
        r"missing_items\.plan: key mission\.items\[1\]\.TransectStyleComplexItem\.Items: missing, expected the "
        r"survey's mission items",
    "mavsdk/qgroundcontrol_sample_with_survey_wrong_version.plan":
        r"wrong_version\.plan: key mission\.items\[1\]\.version: 9: expected 4 or 5",
    "mavsdk/qgroundcontrol_sample_without_mission.plan":
        r"without_mission\.plan: key mission: missing, expected the mission object",
    "mavsdk/qgroundcontrol_sample_wrong_mission_version.plan":
        r"wrong_mission_version\.plan: key mission\.version: 7: expected 2",
}

# Stored CRLF, as their originals: the reader must not be thrown by the carriage returns.
CRLF = {
    "ardupilot/DeepStall_plane-deepstall-mission.txt", "ardupilot/FenceAltCeilFloor_flaps.txt",
    "ardupilot/Landing-Drift_ap-circuit.txt", "ardupilot/MAV_CMD_DO_GO_AROUND_mission.txt",
    "ardupilot/Mission_CMAC-soar.txt", "ardupilot/TerrainAvoidAppletPitching_TopOfTheWorldShort.waypoints",
    "ardupilot/ThrottleFailsafeFence_CMAC-fence.txt", "quadplane/FlyEachFrame_basic-quadplane.txt",
    "quadplane/ICEngineMission_mission.txt", "qgc/MissionPlanner.waypoints", "qgc/OldFileFormat.mission",
    "ardupilot/ArmFeatures_test_arming.txt", "ardupilot/DeepStall_plane-deepstall-relative-mission.txt",
    "ardupilot/FenceBreachedChangeMode_flaps.txt", "ardupilot/GUIDEDToAUTO_mission.txt",
    "ardupilot/GlideSlopeThresh_rapid-descent-then-climb.txt", "ardupilot/Parachute_plane-parachute-mission.txt",
    "ardupilot/Rewind_On_Resume_mission.txt", "ardupilot/TerrainMissionInterrupt_ap-terrain.txt",
    "ardupilot/TestGripperMission_plane-gripper-mission.txt",
}

# Files whose commands and frames the vehicle accepts (autopilot/mission.py, ArduPlane's command set):
# load() takes them.
LOADS_TODAY = [
    "ardupilot/Circuit_ap-circuit.txt", "ardupilot/DO_CHANGE_SPEED_mission.txt",
    "ardupilot/DeepStall_plane-deepstall-mission.txt", "ardupilot/FenceAltCeilFloor_flaps.txt",
    "ardupilot/Landing-Drift_ap-circuit.txt", "ardupilot/MAV_CMD_DO_GO_AROUND_mission.txt",
    "ardupilot/MainFlight_ap1.txt", "ardupilot/MissionOpaqueID_jumpcount.txt", "ardupilot/Mission_CMAC-soar.txt",
    "ardupilot/TakeoffAuto4_catapult.txt", "ardupilot/ThrottleFailsafeFence_CMAC-fence.txt",
    "ardupilot/MissionOpaqueID_justhome.txt",
    # terrain frame 10 items, DO_SET_CAM_TRIGG_DIST, LOITER_TO_ALT: ArduPlane's own terrain missions
    "ardupilot/TerrainAvoidAppletPitching_TopOfTheWorldShort.waypoints", "ardupilot/TerrainMission_ap-terrain.txt",
    "qgc/MissionPlanner.waypoints", "qgc/simple_square.plan", "mavsdk/mission_planner_sample.txt",
    "px4/FW_mission_1.plan", "mavproxy/cmac-foamy-mission-cw.txt", "mavproxy/cmac-foamy-rally.txt",
    "mavproxy/springvalley-foamy-fence.txt", "mavproxy/plane-mission-geometry.txt",
    # QGroundControl: terrain frames, MAV_FRAME_MISSION positions, DO_MOUNT_CONTROL
    "qgc/ArduPilotSITL-ArduPlane.plan", "qgc/OldFileFormat.mission", "qgc/SectionTest.plan",
    "qgc/TerrainTest-ArduPlane.plan",
    # quadplane missions: ArduPlane takes their VTOL items at upload (a plain plane skips them in flight)
    "quadplane/FlyEachFrame_basic-quadplane.txt", "quadplane/ICEngineMission_mission.txt",
    "quadplane/KalaupapaCanyonRun_mission.txt", "quadplane/Mission_Dalby-OBC2016.txt",
    # the autotest's other plane missions; DO_PARACHUTE, DO_GRIPPER, NAV_DELAY, DO_SET_RESUME_REPEAT_DIST,
    # DO_VTOL_TRANSITION and VTOL items taken as ArduPlane takes them
    "ardupilot/AdvancedNavigationEAHRS_ap1.txt", "ardupilot/AltitudeSlopeMaxHeight_rapid-descent-then-climb.txt",
    "ardupilot/ArmFeatures_test_arming.txt", "ardupilot/AutoLandMode_autoland_mission.txt",
    "ardupilot/BootInAUTO_mission.txt", "ardupilot/DeepStall_plane-deepstall-relative-mission.txt",
    "ardupilot/EKFlaneswitch_CMAC-circuit.txt", "ardupilot/FenceAltCeilFloor_CMAC-mission.txt",
    "ardupilot/FenceBreachedChangeMode_flaps.txt", "ardupilot/FlyEachFrame_basic.txt",
    "ardupilot/FullRateClimbout_mission.txt", "ardupilot/GUIDEDToAUTO_mission.txt",
    "ardupilot/GlidePolar_CMAC-glidepolar.txt", "ardupilot/GlideSlopeThresh_rapid-descent-then-climb.txt",
    "ardupilot/LargeMissions_Kingaroy-vlarge.txt", "ardupilot/MAV_CMD_NAV_DELAY_mission.txt",
    "ardupilot/MAV_CMD_NAV_LOITER_TO_ALT_mission.txt", "ardupilot/MissionItemTypes_loiter-unlimited.txt",
    "ardupilot/MissionItemTypes_rtl.txt", "ardupilot/MissionOpaqueID_text.txt",
    "ardupilot/Parachute_plane-parachute-mission.txt", "ardupilot/PlaneFollowApplet_ap1.txt",
    "ardupilot/RelocateMission_plane-CMAC-elbow.txt", "ardupilot/Rewind_On_Resume_mission.txt",
    "ardupilot/ShipLanding_takeoff100.txt", "ardupilot/TECS_LAND_ARSPD_mission.txt",
    "ardupilot/TakeoffBadLevelOff_flaps_tkoff_50.txt", "ardupilot/TerrainMissionInterrupt_ap-terrain.txt",
    "ardupilot/TestGripperMission_plane-gripper-mission.txt",
]

# Files ArduPlane 4.5 refuses, and what it answers (the first problem found).
REFUSED_BY_ARDUPLANE = {
    # NAV_ARC_WAYPOINT is newer than the ArduPlane release emulated (4.6's AP_Mission takes it)
    "ardupilot/MissionItemTypes_items.txt": ("MAV_MISSION_UNSUPPORTED", "seq 6: command MAV_CMD_NAV_ARC_WAYPOINT"),
    "dronekit/mpmission.txt": ("MAV_MISSION_UNSUPPORTED", "seq 5: command MAV_CMD_CONDITION_CHANGE_ALT"),
    # AP_Mission's sanity check: NaN is not a number ArduPilot stores in IMAGE_START_CAPTURE's param4
    "mavsdk/fly_qgc_mission_qgroundcontrol_sample.plan":
        ("MAV_MISSION_INVALID_PARAM4", "seq 4 MAV_CMD_IMAGE_START_CAPTURE: param4 (sequence number) is NaN"),
    # a PX4 survey: ArduPilot has no mission item for the camera mode
    "mavsdk/qgroundcontrol_sample_with_survey.plan": ("MAV_MISSION_UNSUPPORTED", "seq 1: command MAV_CMD_SET_CAMERA_MODE"),
}


# Files ArduPlane's autotest flies but this vehicle refuses at upload, and its answer (the first
# problem found): differences, each for a reason given.
REFUSED_HERE = {
    # DO_CHANGE_RADIUS (command 219) between LOITER_TURNS: 219 is unknown to the MAVLink definitions this
    # project uses (pymavlink's ardupilotmega has no MAV_CMD 219), so its meaning is not known here
    "ardupilot/DO_CHANGE_RADIUS_mission.txt":
        ("MAV_MISSION_UNSUPPORTED", "seq 2: command MAV_CMD 219 is not supported in a mission plan"),
    # NAV_SCRIPT_TIME is run by a Lua script (the autotest sets SCR_ENABLE 1): this vehicle runs no scripts,
    # as an ArduPlane build without scripting refuses it
    "ardupilot/AerobaticsScripting_rust_mission_rust-aerobatics.txt":
        ("MAV_MISSION_UNSUPPORTED", "seq 4: command MAV_CMD_NAV_SCRIPT_TIME is not supported in a mission plan: "
                                    "this vehicle runs no scripts"),
}


def corpus_files() -> list[str]:
    return sorted(str(p.relative_to(CORPUS)) for p in CORPUS.rglob("*")
                  if p.is_file() and p.name not in ("SOURCES.md", ".gitattributes"))


def test_every_corpus_file_is_in_a_table_here_and_in_sources():
    assert corpus_files() == sorted([*EXPECTED, *REFUSED])
    sources = (CORPUS / "SOURCES.md").read_text()
    for name in corpus_files():
        assert f"`{Path(name).name}`" in sources, name


def test_no_corpus_file_is_a_flown_test():
    # An .expect.toml beside a mission file makes the regression plugin fly it.
    assert not list(CORPUS.rglob("*.expect.toml"))


@pytest.mark.parametrize("name", sorted(CRLF))
def test_crlf_files_are_stored_crlf(name):
    data = (CORPUS / name).read_bytes()
    assert data.count(b"\r\n") == data.count(b"\n") > 0


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_corpus_file_parses_to_its_items(name):
    n_mission, n_fence, n_rally, home = EXPECTED[name]
    plan = parse(CORPUS / name)
    assert (len(plan.mission), len(plan.fence), len(plan.rally)) == (n_mission, n_fence, n_rally)
    assert plan.home == (pytest.approx(home, abs=1e-9) if home else None)
    if plan.mission:
        home_item = plan.mission[0]
        assert (home_item.seq, home_item.command, home_item.frame) == (0, C.MAV_CMD_NAV_WAYPOINT, C.MAV_FRAME_GLOBAL)
    assert [it.seq for it in plan.mission] == list(range(n_mission))
    assert [it.seq for it in plan.fence] == list(range(n_fence))
    assert [it.seq for it in plan.rally] == list(range(n_rally))


@pytest.mark.parametrize("name", sorted(REFUSED))
def test_malformed_corpus_file_is_refused_naming_the_key_or_line(name):
    with pytest.raises(MissionFileError, match=REFUSED[name]):
        parse(CORPUS / name)


@pytest.mark.parametrize("name", LOADS_TODAY)
def test_load_takes_the_files_whose_commands_the_vehicle_accepts(name):
    has_mission = EXPECTED[name][0] > 0
    plan = load(CORPUS / name, require_mission=has_mission)
    assert (len(plan.mission), len(plan.fence), len(plan.rally)) == EXPECTED[name][:3]
    if not has_mission:  # a fence or rally file is not a mission to fly
        with pytest.raises(MissionFileError, match=r": no mission in this file \(\d (fence|rally) items\): "
                                                   r"expected a mission, home first"):
            load(CORPUS / name)


@pytest.mark.parametrize("name", sorted({**REFUSED_BY_ARDUPLANE, **REFUSED_HERE}))
def test_load_refuses_what_arduplane_refuses_with_its_answer(name):
    result, words = {**REFUSED_BY_ARDUPLANE, **REFUSED_HERE}[name]
    with pytest.raises(MissionFileError, match=re.escape(f"{result}: {words}")):
        load(CORPUS / name)


def test_every_mission_file_is_either_loaded_or_refused_as_arduplane_does():
    missions = {n for n, (count, *_) in EXPECTED.items() if count > 0}
    refused = set(REFUSED_BY_ARDUPLANE) | set(REFUSED_HERE)
    assert missions - {"ardupilot/MISSION_CHECKSUM_empty.txt"} == (set(LOADS_TODAY) | refused) & missions
    assert not set(LOADS_TODAY) & refused


def commands(plan) -> list[int]:
    return [it.command for it in plan.mission]


# --- what particular files hold, read by hand -----------------------------------------------------

def test_survey_is_the_items_qgroundcontrol_stored_with_it():
    plan = parse(CORPUS / "mavsdk/qgroundcontrol_sample_with_survey.plan")
    wp, trig = C.MAV_CMD_NAV_WAYPOINT, C.MAV_CMD_DO_SET_CAM_TRIGG_DIST
    assert commands(plan) == [wp, C.MAV_CMD_SET_CAMERA_MODE, wp, trig, wp, trig, wp, wp, wp, wp, trig, wp, wp, trig]
    mode = plan.mission[1]
    assert (mode.frame, mode.param1, mode.param2) == (C.MAV_FRAME_MISSION, 0.0, 2.0)
    assert all(math.isnan(mode.param(i)) for i in (3, 4, 5, 6, 7))  # null params
    first = plan.mission[2]
    assert (first.frame, first.lat_deg, first.lon_deg, first.alt_m) == (3, 47.397705960554916, 8.546339694155481, 50)
    assert math.isnan(first.param4)
    assert (plan.mission[3].param1, plan.mission[3].param3) == (25.0, 1.0)  # trigger every 25 m
    assert plan.mission[13].param1 == 0.0  # the last: stop triggering
    assert (plan.mission[12].lat_deg, plan.mission[12].lon_deg) == (47.39748113014056, 8.546342098220613)


def test_calculated_above_terrain_item_is_amsl_over_the_ground_and_keeps_its_frame():
    # LOITER_TURNS with AltitudeMode 3, frame 0, params[6] null, Altitude 150: the ground is level
    # with home here (the simulator's), so QGroundControl would put 584 + 150 in param7.
    plan = parse(CORPUS / "qgc/ArduPilotSITL-ArduPlane.plan")
    loiter = plan.mission[4]
    assert (loiter.command, loiter.frame, loiter.alt_m) == (C.MAV_CMD_NAV_LOITER_TURNS, C.MAV_FRAME_GLOBAL, 734.0)
    assert (loiter.param1, loiter.param3, loiter.param4) == (2.0, 250.0, 1.0)
    terrain_wp = plan.mission[5]
    assert (terrain_wp.frame, terrain_wp.alt_m) == (C.MAV_FRAME_GLOBAL_TERRAIN_ALT, 100.0)
    amsl_wp = plan.mission[3]
    assert (amsl_wp.frame, amsl_wp.alt_m) == (C.MAV_FRAME_GLOBAL, 784.0)
    seattle = parse(CORPUS / "qgc/TerrainTest-ArduPlane.plan").mission[4]
    assert seattle.alt_m == pytest.approx(9.26 + 150.0)


def test_older_item_form_coordinate_and_four_params():
    mission = parse(CORPUS / "qgc/OldFileFormat.mission").mission
    assert commands(parse(CORPUS / "qgc/OldFileFormat.mission")) == [16, 22, 18, 18, 16, 16, 21]
    takeoff = mission[1]
    assert (takeoff.frame, takeoff.lat_deg, takeoff.lon_deg, takeoff.alt_m) == (
        2, 47.660137763851573, -122.29411931627152, 50)
    assert mission[3].param1 == 3.0  # LOITER_TURNS: 3 turns
    section = parse(CORPUS / "qgc/SectionTest.plan").mission
    assert math.isnan(section[1].param4)  # null
    mount = section[4]
    assert (mount.command, mount.frame, mount.lat_deg, mount.lon_deg, mount.alt_m) == (205, 2, 0.0, 0.0, 2.0)


def test_mission_planner_row_0_is_home_whatever_it_holds():
    plan = parse(CORPUS / "mavsdk/mission_planner_sample.txt")  # row 0 is a NAV_TAKEOFF, frame 5
    assert commands(plan) == [C.MAV_CMD_NAV_WAYPOINT, C.MAV_CMD_NAV_WAYPOINT, C.MAV_CMD_NAV_WAYPOINT,
                              C.MAV_CMD_NAV_RETURN_TO_LAUNCH]
    assert plan.mission[1].frame == C.MAV_FRAME_GLOBAL  # frame 5, GLOBAL_INT, is stored as GLOBAL
    assert plan.mission[3].alt_m == 0.0


def test_comment_lines_are_skipped():
    plan = parse(CORPUS / "ardupilot/MissionItemTypes_items.txt")
    arc = plan.mission[6]
    assert (arc.command, arc.param1, arc.alt_m) == (36, 90.0, 100.0)  # NAV_ARC_WAYPOINT
    assert (plan.mission[23].command, plan.mission[23].param1, plan.mission[23].param2) == (177, 20.0, 1.0)
    assert plan.mission[27].command == C.MAV_CMD_NAV_LAND
    geometry = parse(CORPUS / "mavproxy/plane-mission-geometry.txt")
    assert (geometry.mission[12].frame, geometry.mission[15].command) == (10, C.MAV_CMD_NAV_LOITER_UNLIM)


def test_crlf_file_reads_its_last_column():
    plan = parse(CORPUS / "ardupilot/TerrainAvoidAppletPitching_TopOfTheWorldShort.waypoints")
    assert all(it.autocontinue for it in plan.mission)
    assert [it.frame for it in plan.mission[2:5]] == [10, 0, 10]
    assert plan.mission[23].command == C.MAV_CMD_NAV_LAND


def test_columns_split_on_spaces_as_well_as_tabs():
    # the DO_PARACHUTE row has spaces where tabs belong: "3\t0\t0      208\t2.000000\t...\t  0.000000\t..."
    chute = parse(CORPUS / "ardupilot/Parachute_plane-parachute-mission.txt").mission[3]
    assert (chute.command, chute.frame, chute.param1, chute.lat_deg, chute.lon_deg, chute.alt_m) == (
        C.MAV_CMD_DO_PARACHUTE, 0, 2.0, 0.0, 0.0, 0.0)


def test_rows_out_of_order_in_arduplanes_file_are_taken_in_file_order():
    plan = parse(CORPUS / "ardupilot/DO_CHANGE_RADIUS_mission.txt")  # its seq column: 0 2 2 2 3 2 4 2 4 5
    assert commands(plan) == [16, 18, 219, 18, 219, 18, 219, 18, 219, 16]
    assert [(it.param1, it.param2) for it in plan.mission if it.command == 219] == [
        (120.0, 1.0), (80.0, 0.0), (120.0, -1.0), (1000.0, -1.0)]


def test_here_items_and_a_home_row_of_zeros():
    loiter = parse(CORPUS / "ardupilot/ArmFeatures_test_arming.txt").mission[1]
    assert (loiter.command, loiter.frame, loiter.lat_deg, loiter.lon_deg, loiter.alt_m) == (
        C.MAV_CMD_NAV_LOITER_UNLIM, C.MAV_FRAME_GLOBAL_RELATIVE_ALT, 0.0, 0.0, 0.0)
    boot = parse(CORPUS / "ardupilot/BootInAUTO_mission.txt").mission
    assert (boot[1].command, boot[1].lat_deg, boot[1].lon_deg, boot[1].alt_m) == (C.MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, 50.0)
    assert (boot[2].lat_deg, boot[2].lon_deg, boot[2].alt_m) == (-35.361300, 149.169710, 100.0)


def test_mavproxy_fence_files_give_the_return_point_and_the_polygon():
    fence = parse(CORPUS / "mavproxy/springvalley-foamy-fence.txt").fence
    ret, *vertices = fence
    assert (ret.command, ret.lat_deg, ret.lon_deg) == (C.MAV_CMD_NAV_FENCE_RETURN_POINT, -35.281086, 149.007370)
    assert [(v.lat_deg, v.lon_deg) for v in vertices] == [
        (-35.282536, 149.005096), (-35.280277, 149.004623), (-35.279636, 149.009476), (-35.281803, 149.010056)]
    assert {(v.command, v.param1, v.mission_type) for v in vertices} == {
        (C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, 4.0, C.MAV_MISSION_TYPE_FENCE)}
    cmac = parse(CORPUS / "ardupilot/ThrottleFailsafeFence_CMAC-fence.txt").fence
    assert (cmac[0].lat_deg, cmac[1].lat_deg, cmac[4].lon_deg) == (-35.363720, -35.358738, 149.166809)


def test_mavproxy_rally_file_gives_its_point():
    (point,) = parse(CORPUS / "mavproxy/cmac-foamy-rally.txt").rally
    assert (point.command, point.frame, point.lat_deg, point.lon_deg, point.alt_m) == (
        C.MAV_CMD_NAV_RALLY_POINT, C.MAV_FRAME_GLOBAL_RELATIVE_ALT, -35.363160, 149.164101, 60.0)


# --- corpus files broken on purpose ---------------------------------------------------------------

def broken(tmp_path, name: str, edit) -> Path:
    """A copy of a corpus file, bytes edited by `edit`, under its own name."""
    out = tmp_path / Path(name).name
    out.write_bytes(edit((CORPUS / name).read_bytes()))
    return out


def edit_line(lineno: int, change):
    def edit(data: bytes) -> bytes:
        lines = data.split(b"\n")
        lines[lineno - 1] = change(lines[lineno - 1])
        return b"\n".join(lines)
    return edit


def test_truncated_row_is_refused_naming_the_line(tmp_path):
    f = broken(tmp_path, "ardupilot/Circuit_ap-circuit.txt",
               edit_line(9, lambda line: b"\t".join(line.split(b"\t")[:10])))
    with pytest.raises(MissionFileError, match=r"Circuit_ap-circuit\.txt: line 9: expected 12 columns "
                                               r"\(seq current frame .* autocontinue\), found 10"):
        parse(f)


def test_non_number_in_a_crlf_file_is_refused_naming_line_and_column(tmp_path):
    f = broken(tmp_path, "ardupilot/FenceAltCeilFloor_flaps.txt",
               edit_line(4, lambda line: line.replace(b"-35.361229", b"-35.36l229")))
    with pytest.raises(MissionFileError, match=r"flaps\.txt: line 4: column 9 \(latitude\): expected a number, "
                                               r"got '-35\.36l229'$"):
        parse(f)


def test_line_numbers_count_comment_lines(tmp_path):
    # Line 10 is row 3 (a comment line before every row).
    f = broken(tmp_path, "ardupilot/MissionItemTypes_items.txt",
               edit_line(10, lambda line: line.replace(b"3\t0\t3\t16", b"3\t0\tthree\t16", 1)))
    with pytest.raises(MissionFileError, match=r"line 10: column 3 \(frame\): expected an integer, got 'three'"):
        parse(f)


def test_rows_are_numbered_by_their_order_in_the_file(tmp_path):
    """ArduPilot's own DO_CHANGE_RADIUS test mission numbers its rows 0 2 2 2 3 2 4 2 4 5: MAVProxy's
    loader (mavwp, which the autotest uses) and QGroundControl number them by their order."""
    f = broken(tmp_path, "qgc/MissionPlanner.waypoints", edit_line(4, lambda line: b"7" + line[1:]))
    plan = parse(f)
    assert [it.seq for it in plan.mission] == list(range(len(plan.mission)))
    assert plan.mission[2] == dataclasses.replace(parse(CORPUS / "qgc/MissionPlanner.waypoints").mission[2])


def test_unknown_wpl_version_is_refused(tmp_path):
    f = broken(tmp_path, "dronekit/mpmission.txt", lambda data: data.replace(b"QGC WPL 110", b"QGC WPL 120", 1))
    with pytest.raises(MissionFileError, match=r"mpmission\.txt: line 1: 'QGC WPL 120': only 'QGC WPL 110' is read"):
        parse(f)


def json_edit(change):
    def edit(data: bytes) -> bytes:
        doc = json.loads(data)
        change(doc)
        return json.dumps(doc, indent=4).encode()
    return edit


def test_params_of_the_wrong_length_are_refused_naming_the_key(tmp_path):
    f = broken(tmp_path, "qgc/ArduPilotSITL-ArduPlane.plan",
               json_edit(lambda d: d["mission"]["items"][2]["params"].__delitem__(slice(5, None))))
    with pytest.raises(MissionFileError, match=r"ArduPilotSITL-ArduPlane\.plan: key mission\.items\[2\]\.params: "
                                               r"expected 7 numbers \(or 4 and a 'coordinate' \[lat, lon, alt\]\), "
                                               r"found 5"):
        parse(f)


def test_a_string_for_a_number_is_refused_naming_the_key(tmp_path):
    def change(doc):
        doc["mission"]["items"][0]["params"][4] = "47.39"
    f = broken(tmp_path, "qgc/simple_square.plan", json_edit(change))
    with pytest.raises(MissionFileError, match=r"key mission\.items\[0\]\.params\[4\]: expected a number or null, "
                                               r"got the string '47\.39'"):
        parse(f)


def test_a_missing_key_is_refused_naming_it(tmp_path):
    f = broken(tmp_path, "px4/FW_mission_1.plan", json_edit(lambda d: d["mission"]["items"][3].pop("command")))
    with pytest.raises(MissionFileError, match=r"FW_mission_1\.plan: key mission\.items\[3\]\.command: missing, "
                                               r"expected an integer \(MAV_CMD\)"):
        parse(f)


def test_older_form_coordinate_without_altitude_is_refused(tmp_path):
    f = broken(tmp_path, "qgc/OldFileFormat.mission", json_edit(lambda d: d["items"][1]["coordinate"].pop()))
    with pytest.raises(MissionFileError, match=r"OldFileFormat\.mission: key items\[1\]\.coordinate: "
                                               r"expected \[lat, lon, alt\], found 2 values"):
        parse(f)


def test_truncated_json_is_refused_naming_the_line(tmp_path):
    f = broken(tmp_path, "qgc/SectionTest.plan", lambda data: data[:len(data) // 2])
    with pytest.raises(MissionFileError, match=r"SectionTest\.plan: line \d+: not valid JSON"):
        parse(f)


def test_fence_file_not_closed_is_refused(tmp_path):
    f = broken(tmp_path, "mavproxy/springvalley-foamy-fence.txt", lambda data: data.rsplit(b"\n", 2)[0] + b"\n")
    with pytest.raises(MissionFileError, match=r"springvalley-foamy-fence\.txt: line 5: -35\.2818 149\.01: expected "
                                               r"the first vertex -35\.2825 149\.005 \(line 2\) again"):
        parse(f)


def test_rally_line_short_of_a_field_is_refused(tmp_path):
    f = broken(tmp_path, "mavproxy/cmac-foamy-rally.txt", lambda data: data.replace(b"\t0\n", b"\n"))
    with pytest.raises(MissionFileError, match=r"cmac-foamy-rally\.txt: line 1: expected 'RALLY lat lon alt "
                                               r"break_alt land_dir flags' \(7 fields\)"):
        parse(f)
