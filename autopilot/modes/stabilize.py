"""STABILIZE: the attitude loops hold the bank and pitch the sticks ask for."""
from __future__ import annotations

from .base import StickMode


class Stabilize(StickMode):
    number = 2
    name = "STABILIZE"
