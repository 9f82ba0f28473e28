"""A whole in-process flight as one SHA-256: every exchange's datagram from the simulator, the
autopilot's answer, the simulator's full state vector (float64 bits) and the autopilot's targets,
mode and mission item; the vehicle's events at the end. Equal digests: bit for bit the same
flight. tests/test_flight_reference.py holds stored digests; benchmarks/flight_hash.py prints a
set of them for comparing two checkouts."""
from __future__ import annotations

import hashlib
import struct

from .inprocess import fly, simulator


def flight_digest(items, seconds: float, seed: int = 0, wind=(0.0, 0.0, 0.0), home=None) -> str:
    """The SHA-256 (hex) of `items` flown by harness.inprocess.fly for `seconds` after the arm."""
    h = hashlib.sha256()
    sim = simulator(seed, wind, **({} if home is None else {"home": home}))

    def hook(ls) -> bool:  # fly()'s stop_when, after every exchange: wrap the two links once
        if not hasattr(ls, "_digest"):
            ls._digest = True
            for link, name in ((ls.sim_link, "frames"), (ls.ap_link, "actuator_frame")):
                original = getattr(link, name)

                def wrapped(*args, _original=original):
                    out = _original(*args)
                    h.update(out)
                    return out
                setattr(link, name, wrapped)  # on this instance only
        ap, tel = ls.ap, ls.ap.telemetry
        h.update(struct.pack(f"<{len(ls.sim.x)}d", *ls.sim.x))
        h.update(struct.pack("<3d3i", tel.target_altitude, tel.target_airspeed, tel.xtrack_error,
                             ap.mode, ap.armed, ap.mission_current))
        return False
    f = fly(items, seed=seed, wind=wind, sim=sim, max_s=seconds, record=False, stop_when=hook)
    h.update(repr(f.ap.events).encode())
    return h.hexdigest()
