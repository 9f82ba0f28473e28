"""The output mixer: ArduPilot's SERVOn_FUNCTION numbers on channels 1 and 2 as a surface layout.

Each SRV_Channel function the mixer serves is one channel of a shared layout (uavmath.surfaces):
what that output moves per elevator and per aileron. The vehicle builds its layout from
SERVO1_FUNCTION and SERVO2_FUNCTION and mixes the loops' elevator and aileron with it.
"""
from __future__ import annotations

from uavmath.surfaces import CONVENTIONAL, ELEVON, Layout

# SRV_Channel::Aux_servo_function_t -> (name, elevator share, aileron share)
SERVO_FUNCTIONS: dict[int, tuple[str, float, float]] = {
    0: ("Disabled", 0.0, 0.0),
    4: ("Aileron", CONVENTIONAL.elevator_share[0], CONVENTIONAL.aileron_share[0]),
    19: ("Elevator", CONVENTIONAL.elevator_share[1], CONVENTIONAL.aileron_share[1]),
    77: ("ElevonLeft", ELEVON.elevator_share[0], ELEVON.aileron_share[0]),
    78: ("ElevonRight", ELEVON.elevator_share[1], ELEVON.aileron_share[1]),
}


def output_layout(function1: float, function2: float) -> Layout:
    """The layout channels 1 and 2 drive with these SERVOn_FUNCTION values."""
    (n1, e1, a1), (n2, e2, a2) = SERVO_FUNCTIONS[int(function1)], SERVO_FUNCTIONS[int(function2)]
    return Layout(f"{n1}/{n2}", (n1, n2), (e1, e2), (a1, a2))
