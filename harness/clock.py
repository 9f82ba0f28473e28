"""The fleet clock's server (the protocol: uavlink/clock.py), a thread of the process that starts
the fleet. `FleetClock(members, speedup)`; `url` is what each simulator's --clock takes; `stop()`.

Its rule is a pure function, `grantable`, tested without sockets: once every member has asked,
the least request, and at a speedup no more than speedup x the wall time since all had asked,
less the member's lag. The lags stagger a paced fleet: member i (in the order they first asked)
is granted each step i/N of STAGGER of a step after member 0, so the N simulators, and the N
autopilots they wake, do not all want the processor at one instant of every period (ten pairs
woken at once on two cores ran their last frames 5 ms late). No member is ever granted past the
least request, so none is ever a step ahead of another; the last member has the rest of the
step (a fifth, and its share) to ask for its next before the first's next grant is due.
"""
from __future__ import annotations

import socket
import threading
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from uavlink import clock as wire


STAGGER = 0.8   # of a step: the spread of a paced fleet's grants within each step


def grantable(requests: dict, members: int, speedup: float | None, wall_since_start_s: float | None,
              lag_us: int = 0) -> int | None:
    """The simulated time (us) a member may advance to, or None while not all have asked;
    `lag_us`: how far behind the paced time this member is held (its place in the stagger)."""
    if len(requests) < members or not requests:
        return None
    t = min(requests.values())
    if speedup is not None and wall_since_start_s is not None:
        t = min(t, int(wall_since_start_s * speedup * 1e6) - lag_us)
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
        self._rank: dict = {}        # peer -> its place in the stagger (the order of first requests)
        self._step: dict = {}        # peer -> its step (us), from its last two requests
        self._started: float | None = None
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

    def _lag_us(self, peer) -> int:
        return int(self._rank[peer] * STAGGER * self._step.get(peer, 0) / max(1, len(self._rank)))

    def _wait_s(self, now: float) -> float:
        """How long to listen before looking again: paced, until the next member's request falls due."""
        if self.speedup is None or self._started is None or not self.requests:
            return 0.05
        least = min(self.requests.values())   # (a request above it waits for the others, not the time)
        pending = [asked + self._lag_us(p) for p, asked in self.requests.items()
                   if self._told.get(p, -1) < asked <= least]
        if not pending:
            return 0.05
        due = self._started + min(pending) / (self.speedup * 1e6)
        return min(0.05, max(0.0, due - now))

    def _run(self) -> None:
        wait = 0.05
        while not self._stop.is_set():
            # A socket's timeout waits whole milliseconds, rounded up: listen until a millisecond
            # before the next grant falls due and sleep the rest, or every grant is up to 1 ms late.
            t0 = time.monotonic()
            self._sock.settimeout(max(0.0, wait - 0.001))
            try:
                data, peer = self._sock.recvfrom(4096)
            except (socket.timeout, BlockingIOError):
                data, peer = None, None
                rest = wait - (time.monotonic() - t0)
                if rest > 0.0:
                    time.sleep(rest)
            except OSError:
                return
            now = time.monotonic()
            if data is not None:
                for tc1, ts1 in wire.decode(self._rx, data):
                    if tc1 == 0 and ts1 == wire.LEAVE:
                        self._leave(peer)
                    elif tc1 == 0 and peer not in self.left:
                        before = self.requests.get(peer)
                        if before is not None and ts1 > before:
                            self._step[peer] = ts1 - before
                        self._rank.setdefault(peer, len(self._rank))
                        self.requests[peer] = max(ts1, before or 0)
                        self._seen[peer] = now
            for gone in [p for p, t in self._seen.items() if now - t > wire.MEMBER_TIMEOUT_S]:
                self._leave(gone)
            if self._started is None and len(self.requests) >= self.members:
                self._started = now
            elapsed = None if self._started is None else now - self._started
            for p, asked in self.requests.items():
                t = grantable(self.requests, self.members, self.speedup, elapsed, self._lag_us(p))
                # each member once per grant that covers its request; again when it asks again
                # (its grant was lost)
                if t is not None and asked <= t and (self._told.get(p, -1) < asked or p == peer):
                    self._told[p] = t
                    self._sock.sendto(wire.grant(self._mav, t, asked), p)
            wait = self._wait_s(time.monotonic())
