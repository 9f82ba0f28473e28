"""Control-surface layouts: which two surfaces an airframe has and how elevator and aileron move them.

A layout gives each of its two surface channels a share of elevator and of aileron:

    surface_i = elevator_share[i] * elevator + aileron_share[i] * aileron

Signs as everywhere else: a surface deflection is positive trailing edge down, elevator positive
nose down (trailing edges down), aileron positive rolling right (the left surface down). The
simulator reads its airframe's layout from the data file and unmixes the surface angles into the
paper's de and da; the autopilot builds its mixer from ArduPilot's SERVOn_FUNCTION parameters,
whose functions are these layouts' channels.
"""
from __future__ import annotations

from typing import NamedTuple


class Layout(NamedTuple):
    name: str
    channels: tuple[str, str]              # what surface 1 and surface 2 are
    elevator_share: tuple[float, float]
    aileron_share: tuple[float, float]


# A flying wing: left = e + a, right = e - a (ArduPilot's ElevonLeft, ElevonRight).
ELEVON = Layout("elevon", ("left elevon", "right elevon"), (1.0, 1.0), (1.0, -1.0))
# Aileron on channel 1, elevator on channel 2: ArduPlane's default SERVO1_FUNCTION = 4 (Aileron),
# SERVO2_FUNCTION = 19 (Elevator). The aileron channel is the left aileron (+ = left down, rolling
# right); its mirror on the right wing moves the other way, as a Y-lead or a reversed servo does.
CONVENTIONAL = Layout("conventional", ("aileron", "elevator"), (0.0, 1.0), (1.0, 0.0))

LAYOUTS: dict[str, Layout] = {lay.name: lay for lay in (ELEVON, CONVENTIONAL)}


def mix(layout: Layout, elevator: float, aileron: float) -> tuple[float, float]:
    """(surface 1, surface 2) from elevator and aileron, in the same unit (rad)."""
    (e1, e2), (a1, a2) = layout.elevator_share, layout.aileron_share
    return e1 * elevator + a1 * aileron, e2 * elevator + a2 * aileron


def unmix_coefficients(layout: Layout) -> tuple[float, float, float, float]:
    """(ke1, ke2, ka1, ka2) with elevator = ke1 s1 + ke2 s2 and aileron = ka1 s1 + ka2 s2: the
    inverse of the mixing matrix (for the elevon layout 0.5, 0.5, 0.5, -0.5, exactly)."""
    (e1, e2), (a1, a2) = layout.elevator_share, layout.aileron_share
    det = e1 * a2 - a1 * e2
    if det == 0.0:
        raise ValueError(f"layout {layout.name!r}: elevator and aileron cannot be told apart")
    return a2 / det, -a1 / det, -e2 / det, e1 / det


def unmix(layout: Layout, s1: float, s2: float) -> tuple[float, float]:
    """(elevator, aileron) from the two surface values: the paper's de and da."""
    ke1, ke2, ka1, ka2 = unmix_coefficients(layout)
    return ke1 * s1 + ke2 * s2, ka1 * s1 + ka2 * s2


def mix_normalised(layout: Layout, elevator: float, aileron: float, travel: float) -> tuple[float, float]:
    """Normalised (surface 1, surface 2) commands, -1..1 of travel, from elevator and aileron angles.

    Elevator has priority: a surface that carries both gets the aileron only within the travel the
    elevator leaves it (on a conventional layout each surface has its whole travel).
    """
    (e1, e2), (a1, a2) = layout.elevator_share, layout.aileron_share
    e = max(-travel, min(travel, elevator))
    shared = max(abs(e1) if a1 else 0.0, abs(e2) if a2 else 0.0)  # elevator share of an aileron surface
    room = travel - shared * abs(e)
    a = max(-room, min(room, aileron))
    return (e1 * e + a1 * a) / travel, (e2 * e + a2 * a) / travel
