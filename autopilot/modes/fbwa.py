"""FBWA (fly by wire A): the sticks command bank and pitch within the limits; the attitude loops
hold them."""
from __future__ import annotations

from .base import StickMode


class Fbwa(StickMode):
    number = 5
    name = "FBWA"
    long_name = "FLY_BY_WIRE_A"
