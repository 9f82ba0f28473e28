"""The fleet clock's server (the protocol: uavlink/clock.py), a thread of the process that starts
the fleet. `FleetClock(members, speedup)`; `url` is what each simulator's --clock takes; `stop()`.

Its rule is a pure function, `grantable`, tested without sockets: once every member has asked,
the least request, and at a speedup no more than speedup x the wall time since all had asked.
"""
from __future__ import annotations

import socket
import threading
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from uavlink import clock as wire


def grantable(requests: dict, members: int, speedup: float | None, wall_since_start_s: float | None) -> int | None:
    """The simulated time (us) every member may advance to, or None while not all have asked."""
    if len(requests) < members or not requests:
        return None
    t = min(requests.values())
    if speedup is not None and wall_since_start_s is not None:
        t = min(t, int(wall_since_start_s * speedup * 1e6))
    return t


class FleetClock:
    def __init__(self, members: int, speedup: float | None = None, host: str = "127.0.0.1") -> None:
        self.members, self.speedup = members, speedup
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind((host, 0))
        self._sock.settimeout(0.05)
        self.url = f"udpout:{host}:{self._sock.getsockname()[1]}"
        self._mav = mavlink.MAVLink(None, srcSystem=wire.CLOCK_SYSTEM, srcComponent=0)
        self._rx = mavlink.MAVLink(None)
        self._rx.robust_parsing = True
        self.requests: dict = {}     # peer -> the time it asked for (us)
        self._seen: dict = {}        # peer -> wall time it was last heard
        self._told: dict = {}        # peer -> the last time granted to it
        self._started: float | None = None
        self.granted = -1            # the last time granted to all (us)
        self.left: list = []         # peers that fell silent and left
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="fleet-clock", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self._sock.close()

    def _leave(self, peer) -> None:
        if peer in self.requests:
            self.left.append(peer)
            del self._seen[peer], self.requests[peer]
            self._told.pop(peer, None)
            self.members -= 1

    def _wait_s(self, now: float) -> float:
        """How long to listen before looking again: paced, until the least request falls due."""
        if self.speedup is None or self._started is None or not self.requests:
            return 0.05
        due = self._started + min(self.requests.values()) / (self.speedup * 1e6)
        return min(0.05, max(0.0005, due - now))

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data, peer = self._sock.recvfrom(4096)
            except socket.timeout:
                data, peer = None, None
            except OSError:
                return
            now = time.monotonic()
            if data is not None:
                for tc1, ts1 in wire.decode(self._rx, data):
                    if tc1 == 0 and ts1 == wire.LEAVE:
                        self._leave(peer)
                    elif tc1 == 0 and peer not in self.left:
                        self.requests[peer] = max(ts1, self.requests.get(peer, 0))
                        self._seen[peer] = now
            for gone in [p for p, t in self._seen.items() if now - t > wire.MEMBER_TIMEOUT_S]:
                self._leave(gone)
            if self._started is None and len(self.requests) >= self.members:
                self._started = now
            t = grantable(self.requests, self.members, self.speedup,
                          None if self._started is None else now - self._started)
            self._sock.settimeout(self._wait_s(now))
            if t is None:
                continue
            self.granted = max(self.granted, t)
            for p, asked in self.requests.items():
                # each member once per grant that covers its request; again when it asks again
                # (its grant was lost)
                if asked <= self.granted and (self._told.get(p, -1) < asked or p == peer):
                    self._told[p] = self.granted
                    self._sock.sendto(wire.grant(self._mav, self.granted, asked), p)
