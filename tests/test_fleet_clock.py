"""The fleet's one clock (uavlink/clock.py, harness/clock.py): its rule, pure, and the server on
loopback with made-up members."""
import socket
import time

import pytest

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from harness.clock import FleetClock, grantable
from uavlink import clock as wire


def test_nothing_is_granted_until_every_member_has_asked_then_the_least_request():
    assert grantable({"a": 40_000}, 2, None, None) is None
    assert grantable({"a": 40_000, "b": 20_000}, 2, None, None) == 20_000
    assert grantable({}, 0, None, None) is None


def test_at_a_speedup_the_grant_follows_the_wall_clock():
    reqs = {"a": 2_000_000, "b": 2_000_000}
    assert grantable(reqs, 2, 10.0, 0.1) == 1_000_000   # 0.1 s of wall at 10x: 1 s simulated
    assert grantable(reqs, 2, 10.0, 5.0) == 2_000_000   # never past what was asked


class Member:
    def __init__(self, clock: FleetClock):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        _, host, port = clock.url.split(":")
        self.sock.connect((host, int(port)))
        self.sock.settimeout(0.05)
        self.mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=0)
        self.rx = mavlink.MAVLink(None)

    def ask(self, t_usec: int) -> None:
        self.sock.send(wire.request(self.mav, t_usec))

    def granted(self, within_s: float) -> int | None:
        deadline = time.monotonic() + within_s
        best = None
        while time.monotonic() < deadline:
            try:
                data = self.sock.recv(4096)
            except socket.timeout:
                if best is not None:
                    return best
                continue
            for tc1, _ in wire.decode(self.rx, data):
                best = tc1 if best is None else max(best, tc1)
        return best


def test_two_members_advance_together_and_one_waits_for_the_other():
    clock = FleetClock(2)
    try:
        a, b = Member(clock), Member(clock)
        a.ask(20_000)
        assert a.granted(0.3) is None          # b has not asked: a waits
        b.ask(20_000)
        assert a.granted(5.0) == 20_000 and b.granted(5.0) == 20_000
        a.ask(40_000)
        assert a.granted(0.3) is None          # one step ahead of b: held
        b.ask(40_000)
        assert a.granted(5.0) == 40_000
    finally:
        clock.stop()


@pytest.fixture
def started():
    """A clock of two members that have both taken their first step."""
    clock = FleetClock(2)
    a, b = Member(clock), Member(clock)
    a.ask(20_000)
    b.ask(20_000)
    assert a.granted(5.0) == 20_000
    yield clock, a, b
    clock.stop()


def test_a_member_that_falls_silent_leaves_and_the_fleet_goes_on(started):
    clock, a, _ = started
    got, deadline = None, time.monotonic() + wire.MEMBER_TIMEOUT_S + 10.0
    while got is None and time.monotonic() < deadline:   # b never asks again; a asks on, as
        a.ask(40_000)                                    # a waiting simulator does
        got = a.granted(wire.RESEND_S)
    assert got == 40_000 and len(clock.left) == 1 and clock.members == 1


def test_a_paced_clock_grants_no_faster_than_the_speedup():
    clock = FleetClock(1, speedup=10.0)
    try:
        a = Member(clock)
        a.ask(20_000)
        assert a.granted(5.0) is not None      # the fleet starts
        t0 = time.monotonic()
        a.ask(1_020_000)                       # one more simulated second: 0.1 s of wall at 10x
        assert a.granted(10.0) == 1_020_000
        assert time.monotonic() - t0 >= 0.09
    finally:
        clock.stop()


def test_a_member_that_says_it_leaves_is_not_waited_for(started):
    clock, a, b = started
    b.sock.send(wire.leave(b.mav))
    a.ask(40_000)
    assert a.granted(2.0) == 40_000 and clock.members == 1


def test_a_members_lag_holds_its_grant_behind_the_paced_time_but_never_past_the_least_request():
    reqs = {"a": 40_000, "b": 40_000}
    assert grantable(reqs, 2, 1.0, 0.041, lag_us=0) == 40_000
    assert grantable(reqs, 2, 1.0, 0.041, lag_us=5_000) == 36_000   # 5 ms of wall behind at 1x
    assert grantable(reqs, 2, 1.0, 0.046, lag_us=5_000) == 40_000
    assert grantable({"a": 20_000, "b": 40_000}, 2, 1.0, 1.0, lag_us=5_000) == 20_000


def test_a_paced_fleet_is_granted_in_a_stagger_within_each_step():
    """Real time, two members stepping 20 ms: the second to have joined gets each step's grant
    about STAGGER * 20 ms / 2 = 8 ms after the first (the median over ten steps), so the two
    simulators and their autopilots do not wake at one instant."""
    import select
    from harness.clock import STAGGER
    clock = FleetClock(2, speedup=1.0)
    try:
        a, b = Member(clock), Member(clock)
        a.ask(20_000)
        time.sleep(0.05)   # a is first in the stagger
        b.ask(20_000)
        assert a.granted(5.0) == 20_000 and b.granted(5.0) == 20_000
        gaps = []
        for step in range(2, 13):
            a.ask(20_000 * step)
            b.ask(20_000 * step)
            got = {}
            deadline = time.monotonic() + 5.0
            while len(got) < 2 and time.monotonic() < deadline:
                ready, _, _ = select.select([a.sock, b.sock], [], [], 0.5)
                for s in ready:
                    t = time.monotonic()
                    if any(tc1 >= 20_000 * step for tc1, _ in wire.decode(a.rx, s.recv(4096))):
                        got.setdefault(s, t)
            assert len(got) == 2, f"step {step}: not both granted"
            if step > 2:   # (the first paced step learns each member's step)
                gaps.append(got[b.sock] - got[a.sock])
        gaps.sort()
        expected = STAGGER * 0.020 / 2
        assert 0.5 * expected <= gaps[len(gaps) // 2] <= 3.0 * expected, gaps
    finally:
        clock.stop()
