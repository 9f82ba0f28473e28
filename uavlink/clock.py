"""The fleet's one clock: how a fleet's simulators share one simulated time.

Each simulator of a fleet (`uav-sitl --clock URL`) asks the clock before every exchange step for
leave to advance to its next frame's time, and waits for it; the clock (harness/clock.py, run by
`uav-gcs up --count N` and `uav-gcs fly --count N`) grants every member the least of their
requests once all have asked, so no simulator is ever a step ahead of another. At `--speedup N`
the clock also holds the grant to N times the wall time since the fleet started: it paces the
fleet, and the simulators stop pacing themselves. A member silent for MEMBER_TIMEOUT_S (killed,
or stopped for good) leaves the fleet, and the others go on.

On the wire, MAVLink TIMESYNC (pymavlink's encoding): a request is tc1 = 0, ts1 = the time asked
for (us of simulated time); a grant is tc1 = the time granted, ts1 = the request it answers; a
member that stops says so with tc1 = 0, ts1 = LEAVE, and the others need not wait for it.
"""
from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

MEMBER_TIMEOUT_S = 5.0
CLOCK_SYSTEM = 250        # the clock's MAVLink system id (a simulator's is its HIL link's)
RESEND_S = 0.25           # a request not granted this long is sent again (a lost datagram)
LEAVE = -1                # ts1 of a member's goodbye


def request(mav: mavlink.MAVLink, time_usec: int) -> bytes:
    return mavlink.MAVLink_timesync_message(0, int(time_usec)).pack(mav)


def leave(mav: mavlink.MAVLink) -> bytes:
    return mavlink.MAVLink_timesync_message(0, LEAVE).pack(mav)


def grant(mav: mavlink.MAVLink, granted_usec: int, asked_usec: int) -> bytes:
    return mavlink.MAVLink_timesync_message(int(granted_usec), int(asked_usec)).pack(mav)


def decode(mav: mavlink.MAVLink, data: bytes) -> list[tuple[int, int]]:
    """The (tc1, ts1) of each TIMESYNC in a datagram; anything else (or garbage) is ignored."""
    try:
        msgs = mav.parse_buffer(data) or []
    except mavlink.MAVError:
        return []
    return [(m.tc1, m.ts1) for m in msgs if m.get_type() == "TIMESYNC"]
