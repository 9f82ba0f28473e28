"""Take off first, as ArduPilot's autotest does for a mission whose first NAV item is not a
NAV_TAKEOFF: such a mission sits on the ground in AUTO, armed at zero throttle, as ArduPlane does
(and this wing is hand-launched), so TAKEOFF mode climbs to TKOFF_ALT, then AUTO. One rule for
both ways of flying: `uav-gcs fly` over MAVLink (gcs_tools/fly.py) and in-process
(harness/inprocess.py's fly, through take_off below)."""
from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot import modes as M
from autopilot.mission import NAV_COMMANDS
from autopilot.navigator import SKIPPED_NAV

# TAKEOFF mode's climb ends this far short of TKOFF_ALT (ArduPlane's mode_takeoff): reaching it is
# the take-off done.
TAKEOFF_SHORT_M = 2.0
TAKEOFF_LIMIT_S = 120.0  # simulated time a take-off may take before it is called failed


def needs_takeoff_first(mission) -> bool:
    """Whether the mission has something to fly but its first NAV item the vehicle flies is not a
    NAV_TAKEOFF (AP_Mission's starts_with_takeoff_cmd, which steps over NAV_DELAY)."""
    for it in mission[1:]:
        if it.command in NAV_COMMANDS - SKIPPED_NAV and it.command != mavlink.MAV_CMD_NAV_DELAY:
            return it.command != mavlink.MAV_CMD_NAV_TAKEOFF
    return False


def takeoff_note(alt: float) -> str:
    return f"no NAV_TAKEOFF first: took off in TAKEOFF mode to TKOFF_ALT {alt:g} m, then AUTO"


def take_off(ls) -> str:
    """In lockstep (harness.lockstep.Lockstep, disarmed on the ground): arm in TAKEOFF and climb to
    TKOFF_ALT; the note to report. Raises RuntimeError as uav-gcs fly does when it cannot."""
    ap, sim = ls.ap, ls.sim
    alt = ap.params["TKOFF_ALT"]
    for ok, why in (ap.set_mode(M.TAKEOFF), ap.arm()):
        if not ok:
            raise RuntimeError(f"TAKEOFF refused: {why}")

    def up(l) -> bool:
        return -l.sim.truth().pos_ned[2] >= alt - TAKEOFF_SHORT_M
    ls.run(TAKEOFF_LIMIT_S, until=lambda l: l.sim.crashed or up(l))
    if sim.crashed or not up(ls):
        raise RuntimeError(f"TAKEOFF did not climb to {alt:g} m: " + "; ".join(x for _, x in ap.events[-3:]))
    return takeoff_note(alt)
