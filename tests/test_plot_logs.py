"""`uav-gcs plot` reads both kinds of log: the onboard DataFlash .BIN (pymavlink's DFReader) and
the ground station's .tlog, told apart by their first bytes, into the same series for one plot.
No sockets: the .BIN is written by a flight in lockstep, the .tlog frame by frame."""
import math
import struct

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from autopilot import modes as M
from gcs_tools.logs import log_kind, plot, read_bin, read_log, read_tlog
from harness.inprocess import fly
from harness.plan import square
from sitl.simulator import DEFAULT_HOME

SIDE = 300.0
RTL_AFTER_S = 5.0  # on the last leg (item 5, back to home), RTL for this long: a mode change in the log


def _ne(lat, lon):
    """North and east of home (m), as the plot draws them."""
    k = 111_320.0
    return (lat - DEFAULT_HOME.lat_deg) * k, (lon - DEFAULT_HOME.lon_deg) * k * math.cos(math.radians(DEFAULT_HOME.lat_deg))


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """A 300 m square in AUTO (no landing); on its last leg, home, the pilot switches to RTL."""
    d = tmp_path_factory.mktemp("binplot")
    items = square(DEFAULT_HOME, side=SIDE, land=False)
    switched = []

    def rtl_on_the_last_leg(ls):
        if not switched and ls.ap.mode == M.AUTO and ls.ap.mission_current == 5:
            assert ls.ap.set_mode(M.RTL)[0]
            switched.append(ls.sim.time_s)
        return bool(switched) and ls.sim.time_s > switched[0] + RTL_AFTER_S

    flight = fly(items, seed=2, max_s=150.0, stop_when=rtl_on_the_last_leg, log_dir=d)
    assert switched, "the mission never reached its last leg"
    return d / "00000001.BIN", items, flight, switched[0]


def test_the_bin_s_series_are_the_flight_s(flown):
    path, items, flight, t_rtl = flown
    assert log_kind(str(path)) == "bin"
    d = read_bin(str(path))
    # home and the mission as the log's CMD messages say them, the waypoints as uploaded
    assert d["home"] == pytest.approx((DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg), abs=1e-7)
    expected = {it.seq: (it.lat_deg, it.lon_deg) for it in items[1:] if it.lat_deg or it.lon_deg}
    assert set(d["wps"]) == set(expected)
    for seq, (lat, lon) in expected.items():
        assert d["wps"][seq] == pytest.approx((lat, lon), abs=1e-7)
    # the track: the square's extent, within the turns' overshoot, and the truth's within GPS noise
    ne = [_ne(la, lo) for la, lo in zip(d["lat"], d["lon"])]
    north, east = [p[0] for p in ne], [p[1] for p in ne]
    assert min(north) == pytest.approx(0.0, abs=40) and max(north) == pytest.approx(SIDE, abs=40)
    assert min(east) == pytest.approx(0.0, abs=40) and max(east) == pytest.approx(SIDE, abs=40)
    truth = [s for s in flight.lockstep.log if s.armed]
    for got, want in ((north, [s.pos[0] for s in truth]), (east, [s.pos[1] for s in truth])):
        assert min(got) == pytest.approx(min(want), abs=5) and max(got) == pytest.approx(max(want), abs=5)
    # altitude above home: ground level at the launch, the mission's 60 m until RTL (which climbs to
    # ALT_HOLD_RTL), the truth's throughout
    auto = [a for t, a in zip(d["t"], d["alt"]) if t < t_rtl]
    assert abs(d["alt"][0]) < 3 and max(auto) == pytest.approx(60.0, abs=6)
    assert max(d["alt"]) == pytest.approx(max(-s.pos[2] for s in truth), abs=3)
    # airspeed (CTUN.As) and battery (BAT) at 10 Hz, from the same flight's truth
    assert len(d["airspeed"]) == pytest.approx(10 * (d["as_t"][-1] - d["as_t"][0]), abs=2)
    cruise = [a for t, a in zip(d["as_t"], d["airspeed"]) if 30 < t < t_rtl]
    assert sum(cruise) / len(cruise) == pytest.approx(flight.ap.params["AIRSPEED_CRUISE"], abs=1.5)
    assert d["batt"][0] == 100 and d["batt"][-1] < 100 and all(14 < v < 17.5 for v in d["volt"])
    # the mode changes: AUTO from arming, RTL when the pilot switched
    assert [name for _, name in d["modes"]] == ["AUTO", "RTL"]
    assert d["modes"][1][0] == pytest.approx(t_rtl, abs=0.05)


def test_uav_gcs_plot_draws_a_bin_and_tells_it_by_its_content(flown, uav_gcs, tmp_path):
    path = flown[0]
    png = tmp_path / "flight.png"
    r = uav_gcs("plot", str(path), "--out", str(png))
    assert r.returncode == 0, r.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    renamed = tmp_path / "flight.tlog"  # a .BIN by any name is read as a .BIN
    renamed.write_bytes(path.read_bytes())
    assert read_log(str(renamed))["wps"] == read_bin(str(path))["wps"]
    assert plot(str(renamed), str(tmp_path / "renamed.png")) == 0


def test_a_file_that_is_neither_is_named_with_what_was_expected(uav_gcs, tmp_path):
    bad = tmp_path / "notes.BIN"
    bad.write_bytes(b"this is not a log at all\n")
    r = uav_gcs("plot", str(bad), "--out", str(tmp_path / "x.png"))
    assert r.returncode == 2 and str(bad) in r.stderr
    assert "DataFlash" in r.stderr and "0xA3 0x95" in r.stderr and ".tlog" in r.stderr
    assert not (tmp_path / "x.png").exists()
    empty = tmp_path / "empty.tlog"
    empty.write_bytes(b"")
    with pytest.raises(ValueError, match="neither a DataFlash log"):
        read_log(str(empty))


def _tlog(path):
    """A short .tlog as `uav-gcs record` writes one: a timestamp before each frame from the vehicle."""
    link = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    frames = [mav.MAVLink_home_position_message(int(DEFAULT_HOME.lat_deg * 1e7), int(DEFAULT_HOME.lon_deg * 1e7),
                                                0, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0)]
    for k in range(20):
        mode = M.AUTO if k < 10 else M.RTL
        frames.append(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_FIXED_WING, mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                    mav.MAV_MODE_FLAG_SAFETY_ARMED, mode, 4, 3))
        frames.append(mav.MAVLink_global_position_int_message(
            1000 * k, int(DEFAULT_HOME.lat_deg * 1e7) + 100 * k, int(DEFAULT_HOME.lon_deg * 1e7), 0, 1000 * k,
            0, 0, 0, 0))
        frames.append(mav.MAVLink_vfr_hud_message(18.0, 18.0, 0, 50, 100.0, 0.0))
        frames.append(mav.MAVLink_battery_status_message(0, 0, 0, 0, [16000] + [0xFFFF] * 9, 500, -1, -1,
                                                         100 - k))
    with open(path, "wb") as f:
        for i, msg in enumerate(frames):
            f.write(struct.pack(">Q", 1_700_000_000_000_000 + 100_000 * i) + msg.pack(link))


def test_a_tlog_still_plots_with_its_modes_from_the_heartbeat(tmp_path):
    path = tmp_path / "flight.tlog"
    _tlog(path)
    assert log_kind(str(path)) == "tlog"
    d = read_log(str(path))
    assert d == read_tlog(str(path))
    assert len(d["t"]) == 20 and d["alt"][-1] == pytest.approx(19.0)
    assert d["airspeed"][0] == 18.0 and d["batt"][-1] == 81 and d["volt"][0] == pytest.approx(16.0)
    assert [(t, name) for t, name in d["modes"]] == [(0.0, "AUTO"), (10.0, "RTL")]
    png = tmp_path / "flight.png"
    assert plot(str(path), str(png)) == 0 and png.stat().st_size > 20_000
