"""Mission and parameter transfers through a loopback proxy that drops 30 % of datagrams each way,
duplicates some, delays some (up to 150 ms, so they arrive out of order) and holds some back:
the spec's retries must deliver exactly what was sent, every time, over several repetitions."""
import heapq
import itertools
import random
import socket
import struct
import threading
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from autopilot.mission import FENCE, MISSION, RALLY
from autopilot.params import TABLE
from gcs_tools.client import Client, ClientError
from harness.plan import fence_box, mission, rally_point
from harness.stack import Stack, free_port
from sitl.simulator import DEFAULT_HOME

LOSS, DUPLICATE, DELAY, MAX_DELAY_S = 0.30, 0.05, 0.25, 0.15


class LossyProxy:
    """Client <-> proxy port <-> vehicle udpin port. Every datagram, each way: dropped with LOSS;
    else sent, twice with DUPLICATE, after a random delay (0..MAX_DELAY_S) with DELAY, so that
    later datagrams overtake it."""

    def __init__(self, listen: int, vehicle: int, seed: int = 0) -> None:
        self.rng = random.Random(seed)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", listen))
        self.up = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.up.bind(("127.0.0.1", 0))
        self.vehicle = ("127.0.0.1", vehicle)
        self.client = None
        self.stop = False
        self.counts = dict.fromkeys(("passed", "dropped", "duplicated", "delayed", "reordered"), 0)
        self._queue: list = []  # (due, order, sock, data, addr)
        self._order = itertools.count()
        self._last_sent: dict[int, int] = {}  # per direction: arrival order of the last one delivered
        self._lock = threading.Condition()
        for target in (self._from_client, self._from_vehicle, self._deliver):
            threading.Thread(target=target, daemon=True).start()

    def _forward(self, sock, data, addr):
        r = self.rng
        with self._lock:
            if r.random() < LOSS:
                self.counts["dropped"] += 1
                return
            self.counts["passed"] += 1
            copies = 2 if r.random() < DUPLICATE else 1
            self.counts["duplicated"] += copies - 1
            order = next(self._order)
            for _ in range(copies):
                delay = r.uniform(0.0, MAX_DELAY_S) if r.random() < DELAY else 0.0
                self.counts["delayed"] += delay > 0
                heapq.heappush(self._queue, (time.monotonic() + delay, order, id(sock), sock, data, addr))
            self._lock.notify()

    def _deliver(self):
        while not self.stop:
            with self._lock:
                if not self._queue:
                    self._lock.wait(0.1)
                    continue
                due = self._queue[0][0]
                if due > time.monotonic():
                    self._lock.wait(due - time.monotonic())
                    continue
                _, order, direction, sock, data, addr = heapq.heappop(self._queue)
                if order < self._last_sent.get(direction, -1):
                    self.counts["reordered"] += 1
                self._last_sent[direction] = max(order, self._last_sent.get(direction, -1))
            sock.sendto(data, addr)

    def _from_client(self):
        self.sock.settimeout(0.2)
        while not self.stop:
            try:
                data, addr = self.sock.recvfrom(65536)
            except socket.timeout:
                continue
            self.client = addr
            self._forward(self.up, data, self.vehicle)

    def _from_vehicle(self):
        self.up.settimeout(0.2)
        while not self.stop:
            try:
                data, _ = self.up.recvfrom(65536)
            except socket.timeout:
                continue
            if self.client:
                self._forward(self.sock, data, self.client)


@pytest.fixture(scope="module")
def lossy(tmp_path_factory):
    vehicle, proxy_port, hil = free_port(), free_port(), free_port()
    st = Stack("1", [f"udpin:127.0.0.1:{vehicle}"], [], str(tmp_path_factory.mktemp("state")), hil_port=hil,
               quiet=True)
    proxy = LossyProxy(proxy_port, vehicle, seed=3)
    yield proxy, proxy_port
    print(f"\nproxy: {proxy.counts}")
    proxy.stop = True
    st.stop()


def wire(items):
    """What a plan is on the wire: every field as MISSION_ITEM_INT carries it (float32 params)."""
    f32 = lambda v: struct.unpack("<f", struct.pack("<f", v))[0]  # noqa: E731
    return [(i.seq, i.command, i.frame, f32(i.param1), f32(i.param2), f32(i.param3), f32(i.param4),
             round(i.lat_deg * 1e7), round(i.lon_deg * 1e7), f32(i.alt_m), i.autocontinue, i.mission_type)
            for i in items]


def upload(c, items, kind):
    """Upload; a transfer the vehicle cancels after its retries is redone (at most twice)."""
    for attempt in range(1, 4):
        result = c.upload(items, kind, timeout=90)
        if result == mav.MAV_MISSION_ACCEPTED:
            return attempt
    pytest.fail(f"upload of {len(items)} items not accepted in 3 attempts (last {result})")


def plans():
    c = mav
    out = []
    for k in range(3):
        steps = [(c.MAV_CMD_NAV_TAKEOFF, 0, 0, 40.0 + k)]
        steps += [(c.MAV_CMD_NAV_WAYPOINT, 100.0 * j + 7 * k, 50.0 * (j % 3) - k, 50.0 + j, 0, 5.0 + j, 0, 0)
                  for j in range(1, 4 + 2 * k)]
        steps += [(c.MAV_CMD_DO_JUMP, 2, k + 1), (c.MAV_CMD_NAV_LAND, 0, 0, 0.0)]
        out.append(mission(DEFAULT_HOME, *steps))
    return out


def fence_and_rally():
    fence = fence_box(DEFAULT_HOME, -500, -500, 900, 500)
    rally = [rally_point(DEFAULT_HOME, 200, 100, 70.0)]
    return fence, rally


def test_missions_round_trip_exactly_every_time_at_30_percent_loss(lossy):
    proxy, port = lossy
    c = Client(f"udpout:127.0.0.1:{port}", timeout=30)
    c.retry_s = 0.4  # a GCS asking again sooner than the vehicle (1.5 s): both sides retry
    for rep, items in enumerate(plans()):
        attempts = upload(c, list(items), MISSION)
        back = c.download(MISSION, timeout=90)
        # seq 0 comes back as the vehicle's home (its first GPS fix), whatever was uploaded there,
        # as ArduPilot's AP_Mission gives it; the rest exactly
        assert wire(back[1:]) == wire(items[1:]), f"repetition {rep}"
        assert abs(back[0].lat_deg - items[0].lat_deg) < 1e-5 and abs(back[0].alt_m - items[0].alt_m) < 5
        print(f"mission {rep}: {len(items)} items up ({attempts} attempt(s)) and down, identical")
    fence, rally = fence_and_rally()
    for kind, items in ((FENCE, fence), (RALLY, rally)):
        upload(c, items, kind)
        assert wire(c.download(kind, timeout=90)) == wire(items)
    assert proxy.counts["dropped"] > 50 and proxy.counts["reordered"] > 5 and proxy.counts["duplicated"] > 5
    c.close()


def test_download_after_a_late_duplicate_count_restarted_our_upload(lossy):
    """What a lossy link did once in CI: a delayed copy of our MISSION_COUNT arrives after the
    upload finished and starts a new one, and the vehicle refuses downloads of that type while an
    upload is in progress (as ArduPilot does). The client cancels its own stale upload and reads
    back what was stored."""
    proxy, _ = lossy
    c = Client(f"udpout:127.0.0.1:{proxy.vehicle[1]}", timeout=30)  # direct: the loss is staged here
    _, rally = fence_and_rally()
    assert c.upload(rally, RALLY) == mav.MAV_MISSION_ACCEPTED
    c.m.mav.mission_count_send(*c.target, len(rally), RALLY)  # the late duplicate
    assert c.wait("MISSION_REQUEST", 5, cond=lambda m: m.mission_type == RALLY) is not None
    assert wire(c.download(RALLY, timeout=20)) == wire(rally)
    c.close()


def test_full_parameter_download_exactly_every_time_at_30_percent_loss(lossy):
    proxy, port = lossy
    c = Client(f"udpout:127.0.0.1:{port}", timeout=30)
    c.retry_s = 0.4
    f32 = lambda v: struct.unpack("<f", struct.pack("<f", v))[0]  # noqa: E731
    expected = {p.name: f32(p.default) for p in TABLE}
    for name, value in (("WP_RADIUS", 23.5), ("RTL_ALTITUDE", 120.0)):
        for _ in range(5):  # the set or its answer may be lost: the client resends
            try:
                if c.set_param(name, value, timeout=3) == value:
                    break
            except ClientError:
                continue
        expected[name] = f32(value)
    for rep in range(2):
        got = c.params(timeout=90)
        assert got == expected, f"repetition {rep}: {set(got.items()) ^ set(expected.items())}"
        print(f"parameters {rep}: all {len(got)} names and values identical")
    c.close()
