"""Per-leg flight quality from the flown track: how far after each turn the aircraft captured the
leg, how well it held the leg's middle, how far it overshot the turn.

Pure: positions (local NED, metres) tagged with the mission item being flown (MISSION_CURRENT)
and the items' positions in; one `Leg` per waypoint leg flown out. The cross-track error is
computed here from the leg's own geometry (the straight line between its two waypoints), so a
sample is never judged against the wrong leg, whatever the autopilot reports in
NAV_CONTROLLER_OUTPUT.

Definitions (s: distance along the leg from its start waypoint; x: cross-track, + right):
- a leg: a run of samples with one NAV_WAYPOINT current; it starts at the previous NAV item
  flown (its position; where it has none, a takeoff, where the aircraft was when the leg began:
  both as the autopilot draws the line) and ends at the waypoint. A DO_JUMP's repeat is a new leg.
- capture_m: the s of the first sample from which |x| stays within CAPTURE_BAND_M for the rest
  of the leg; None when it never does. In the leg's second half a trailing departure beyond the
  band to the inside of the next turn is that turn beginning (a fillet, or L1's anticipation), not a loss of
  capture, and is left out; and the band must then be held over at least a tenth of the leg
  (CAPTURE_HOLD), so a crossing of the line as that turn begins is not taken for a capture. With a fillet the aircraft joins the leg
  at the fillet's exit, so a perfect 90-degree fillet turn captures at one turn radius.
- mid_rms_m, mid_max_m: |x| over 0.1 L <= s <= 0.9 L (the turns at either end left out).
- mid_path_rms_m: over the same samples, the autopilot's own cross-track (NAV_CONTROLLER_OUTPUT)
  against the path it was following (line, fillet arc or Dubins arc): mid_rms_m well above it
  means the planned path itself left the leg (the turn geometry), not the follower.
- overshoot_m: the largest x to the outside of the turn onto the leg, over the leg's first half
  (0 <= s <= L/2: before its start the aircraft is turning towards the leg, a teardrop beyond the
  waypoint that joins the leg's line before it begins; the second half belongs to the next turn);
  0 when the aircraft never crossed to the outside, None when there was no turn (under TURN_MIN_DEG).
- as_turn: a connector (autopilot.navigator.is_connector: shorter than two turn radii, between
  two waypoint legs) is flown as one turn from the leg before onto the leg after, not along its
  line, and so is a leg from where the aircraft was (after a takeoff) with a waypoint leg after
  it and a turn onto it of more than navigator.JOIN_TURN_RAD: their figures are shown but left
  out of the summary.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import asdict, dataclass

from autopilot.navigator import JOIN_TURN_RAD, is_connector

# 2 m: the target for a held long leg is a cross-track RMS under 2 m, so "captured"
# means inside the band the aircraft is then expected to hold.
CAPTURE_BAND_M = 2.0
MID_FROM, MID_TO = 0.1, 0.9   # the leg's middle 80 %, by distance along it
CAPTURE_HOLD = 0.1            # of the leg's length: how long "for good" must last at least
TURN_MIN_DEG = 1.0            # less than this is flying straight on: no turn, no overshoot


@dataclass(frozen=True)
class Leg:
    from_seq: int | None      # the NAV item the leg starts at (None: where the aircraft was)
    to_seq: int
    length_m: float
    turn_deg: float | None    # heading change onto the leg (+ right), None when unknown
    capture_m: float | None
    mid_rms_m: float | None
    mid_max_m: float | None
    mid_path_rms_m: float | None
    overshoot_m: float | None
    samples: int
    as_turn: bool = False

    def as_dict(self) -> dict:
        return asdict(self)


def legs_flown(track, items: dict[int, tuple[float, float] | None], waypoints: set[int],
               band_m: float = CAPTURE_BAND_M, turn_radius: float | None = None) -> list[Leg]:
    """`track`: (t, n, e, alt, path_xtrack, seq) samples in time order, seq the current item or
    None (unknown: skipped), path_xtrack the autopilot's NAV_CONTROLLER_OUTPUT one (None: none). `items`: each NAV item's (n, e), None for one without a position; other seqs (DO
    items) are skipped. `waypoints`: the seqs that are NAV_WAYPOINTs (the legs measured).
    `turn_radius`: NAV_TURN_RAD, which says which legs are connectors (None: none are)."""
    runs: list[tuple[int, list[tuple[float, float]]]] = []
    path_xt: list[list[float | None]] = []
    for sample in track:
        seq = sample[-1]
        if seq not in items:
            continue
        if not runs or runs[-1][0] != seq:
            runs.append((seq, []))
            path_xt.append([])
        runs[-1][1].append((sample[1], sample[2]))
        path_xt[-1].append(sample[4])
    out = []
    for k, (seq, pts) in enumerate(runs):
        if seq not in waypoints or items.get(seq) is None:
            continue
        prev = runs[k - 1][0] if k > 0 else None
        origin = items.get(prev) if prev is not None else None
        from_seq = prev if origin is not None else None
        origin = origin or pts[0]
        incoming = _incoming(runs, k, items, pts)
        outgoing = next((items[s] for s, _ in runs[k + 1:] if items.get(s) is not None and s != seq), None)
        leg = measure_leg(pts, origin, items[seq], incoming, outgoing, band_m, from_seq, seq, path_xt[k])
        nxt = next((s for s, _ in runs[k + 1:] if items.get(s) is not None and s != seq), None)
        joined = from_seq is None and leg.turn_deg is not None and abs(leg.turn_deg) > math.degrees(JOIN_TURN_RAD)
        if turn_radius is not None and nxt in waypoints and (
                joined or prev in waypoints and is_connector(origin, items[seq], outgoing, turn_radius)):
            leg = dataclasses.replace(leg, as_turn=True)
        out.append(leg)
    return out


def _incoming(runs, k, items, pts) -> tuple[float, float] | None:
    """The direction flown into the leg: the previous leg's, else the track's own at the start."""
    if k >= 2 and items.get(runs[k - 1][0]) is not None and items.get(runs[k - 2][0]) is not None:
        (an, ae), (bn, be) = items[runs[k - 2][0]], items[runs[k - 1][0]]
        if math.hypot(bn - an, be - ae) > 1.0:
            return bn - an, be - ae
    prev_pts = runs[k - 1][1] if k > 0 else []
    path = prev_pts[-2:] + pts[:2]
    if len(path) >= 2 and math.hypot(path[-1][0] - path[0][0], path[-1][1] - path[0][1]) > 0.1:
        return path[-1][0] - path[0][0], path[-1][1] - path[0][1]
    return None


def _turn(a: tuple[float, float] | None, b: tuple[float, float]) -> float | None:
    """Signed heading change from direction a to b, degrees, + right (clockwise seen from above)."""
    if a is None:
        return None
    return math.degrees(math.atan2(a[0] * b[1] - a[1] * b[0], a[0] * b[0] + a[1] * b[1]))


def measure_leg(pts, origin, target, incoming=None, outgoing=None, band_m: float = CAPTURE_BAND_M,
                from_seq: int | None = None, to_seq: int = 0, path_xt=None) -> Leg:
    """One leg's figures from its samples `pts` [(n, e), ...] (see the module's definitions).
    `incoming`: the direction flown into the leg; `outgoing`: the next position flown to;
    `path_xt`: the autopilot's own cross-track at each sample (None: not known)."""
    an, ae = origin
    dn, de = target[0] - an, target[1] - ae
    length = math.hypot(dn, de)
    if length < 1e-6:
        return Leg(from_seq, to_seq, 0.0, None, None, None, None, None, None, len(pts))
    un, ue = dn / length, de / length
    s = [(n - an) * un + (e - ae) * ue for n, e in pts]
    x = [(e - ae) * un - (n - an) * ue for n, e in pts]   # + right of the direction flown
    turn = _turn(incoming, (un, ue))

    # the capture window: the leg, less a trailing start of the next turn
    end = len(pts)
    nxt = _turn((un, ue), (outgoing[0] - target[0], outgoing[1] - target[1])) if outgoing else None
    if nxt is not None and TURN_MIN_DEG <= abs(nxt) <= 180.0 - TURN_MIN_DEG:  # (a reversal has no inside)
        inside = math.copysign(1.0, nxt)
        while end > 0 and s[end - 1] > 0.5 * length and x[end - 1] * inside > band_m:
            end -= 1
    out_of_band = [i for i in range(end) if abs(x[i]) > band_m]
    first_in = out_of_band[-1] + 1 if out_of_band else 0
    held = end > first_in and s[end - 1] - s[first_in] >= CAPTURE_HOLD * length
    capture = max(0.0, s[first_in]) if held else None

    middle = [i for i in range(len(pts)) if MID_FROM * length <= s[i] <= MID_TO * length]
    mid = [abs(x[i]) for i in middle]
    path = [path_xt[i] for i in middle if path_xt is not None and path_xt[i] is not None]

    overshoot = None
    if turn is not None and abs(turn) >= TURN_MIN_DEG:
        outside = -math.copysign(1.0, turn)   # a right turn overshoots to the left of the new leg
        overshoot = max([0.0] + [x[i] * outside for i in range(len(pts)) if 0.0 <= s[i] <= 0.5 * length])
    return Leg(from_seq, to_seq, length, turn, capture, _rms(mid), max(mid) if mid else None, _rms(path), overshoot,
               len(pts))


def _rms(values) -> float | None:
    return math.sqrt(sum(v * v for v in values) / len(values)) if values else None


@dataclass(frozen=True)
class Summary:
    """A mission's legs in three figures (what `regress` shows)."""
    capture_worst_m: float | None      # the latest capture among the legs captured
    legs_uncaptured: int
    xtrack_mid_rms_m: float | None     # the mean over the legs of their middle-80 % RMS
    overshoot_worst_m: float | None


def summarise(legs: list[Leg]) -> Summary:
    legs = [leg for leg in legs if not leg.as_turn]
    caps = [leg.capture_m for leg in legs if leg.capture_m is not None]
    rms = [leg.mid_rms_m for leg in legs if leg.mid_rms_m is not None]
    over = [leg.overshoot_m for leg in legs if leg.overshoot_m is not None]
    return Summary(max(caps, default=None), sum(leg.capture_m is None for leg in legs),
                   sum(rms) / len(rms) if rms else None, max(over, default=None))


def table(legs: list[Leg], band_m: float = CAPTURE_BAND_M) -> str:
    """The per-leg table `uav-gcs fly` prints."""
    f = lambda v, d=1: "-" if v is None else f"{v:.{d}f}"  # noqa: E731
    rows = [f"{'leg':>9} {'length m':>9} {'turn deg':>9} {'capture m':>10} {'mid RMS m':>10} "
            f"{'mid max m':>10} {'path RMS m':>11} {'overshoot m':>12}"]
    for leg in legs:
        name = f"{'' if leg.from_seq is None else leg.from_seq}>{leg.to_seq}"
        cap = "turn" if leg.as_turn else "never" if leg.capture_m is None else f(leg.capture_m)
        rows.append(f"{name:>9} {f(leg.length_m, 0):>9} {f(leg.turn_deg, 0):>9} {cap:>10} {f(leg.mid_rms_m):>10} "
                    f"{f(leg.mid_max_m):>10} {f(leg.mid_path_rms_m):>11} {f(leg.overshoot_m):>12}")
    rows.append(f"(capture: from the leg's start until within {band_m:g} m for good; mid: the leg's middle 80 %;\n"
                " path RMS: the autopilot's own cross-track there, against the line or arc it was flying;\n"
                " turn: flown as one turn onto the next leg (a connector, the climb-out's), left out of the summary)")
    return "\n".join(rows)
