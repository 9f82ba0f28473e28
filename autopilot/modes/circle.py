"""CIRCLE: circles where the mode was entered, as LOITER does."""
from __future__ import annotations

from .loiter import Loiter


class Circle(Loiter):
    number = 1
    name = "CIRCLE"
