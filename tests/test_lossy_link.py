"""Mission and parameter transfers through a loopback proxy that drops 30 % of datagrams each
way, duplicates and reorders some: the spec's retries must deliver exactly what was sent."""
import random
import socket
import threading
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from gcs_tools.client import Client
from gcs_tools.plan import square
from gcs_tools.stack import Stack, free_port
from sitl.simulator import DEFAULT_HOME



class LossyProxy:
    """Client <-> proxy port <-> vehicle udpin port, with loss, duplication and reordering."""

    def __init__(self, listen: int, vehicle: int, loss: float, seed: int = 0) -> None:
        self.rng = random.Random(seed)
        self.loss = loss
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", listen))
        self.up = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.up.bind(("127.0.0.1", 0))
        self.vehicle = ("127.0.0.1", vehicle)
        self.client = None
        self.stop = False
        self.dropped = self.passed = 0
        self.held: list = []
        for target in (self._from_client, self._from_vehicle):
            threading.Thread(target=target, daemon=True).start()

    def _forward(self, sock, data, addr):
        r = self.rng.random()
        if r < self.loss:
            self.dropped += 1
            return
        self.passed += 1
        if r < self.loss + 0.05:  # duplicate
            sock.sendto(data, addr)
        if r > 0.95 and not self.held:  # hold one back: it arrives after the next
            self.held.append((sock, data, addr))
            return
        sock.sendto(data, addr)
        while self.held:
            s, d, a = self.held.pop()
            s.sendto(d, a)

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
    time.sleep(1.0)
    proxy = LossyProxy(proxy_port, vehicle, loss=0.30, seed=3)
    yield proxy, proxy_port
    proxy.stop = True
    st.stop()


def test_mission_round_trips_at_30_percent_loss(lossy):
    proxy, port = lossy
    c = Client(f"udpout:127.0.0.1:{port}", timeout=30)
    items = list(square(DEFAULT_HOME, laps=2))
    for attempt in range(3):  # a transfer the vehicle cancels after its retries is simply redone
        result = c.upload(items, timeout=60)
        if result == mav.MAV_MISSION_ACCEPTED:
            break
    assert result == mav.MAV_MISSION_ACCEPTED
    back = c.download(timeout=60)
    key = lambda i: (i.seq, i.command, i.frame, i.param1, i.param2, round(i.lat_deg, 7), round(i.lon_deg, 7),
                     round(i.alt_m, 3))
    assert [key(i) for i in back] == [key(i) for i in items]
    assert proxy.dropped > 10
    c.close()


def test_full_parameter_download_at_30_percent_loss(lossy):
    proxy, port = lossy
    c = Client(f"udpout:127.0.0.1:{port}", timeout=30)
    params = c.params(timeout=90)
    from autopilot.params import TABLE
    assert set(params) == {p.name for p in TABLE}
    c.close()
