"""Flight modes, one class a module, with ArduPlane's custom_mode numbers so every ground station
knows them.

A new mode is a module here with its `Mode` subclass (see base.py: a stick mode, a navigated mode
with a task, or its own `fly`), and its class in `_CLASSES` below.
"""
from __future__ import annotations

from .auto import Auto
from .base import Mode
from .circle import Circle
from .fbwa import Fbwa
from .guided import Guided
from .loiter import Loiter
from .manual import Manual
from .rtl import Rtl
from .stabilize import Stabilize
from .takeoff import Takeoff

_CLASSES = (Manual, Circle, Stabilize, Fbwa, Auto, Rtl, Loiter, Takeoff, Guided)

# One instance of each (modes hold no state), by number.
MODES: dict[int, Mode] = {m.number: m for m in sorted((cls() for cls in _CLASSES), key=lambda m: m.number)}

MANUAL = Manual.number
CIRCLE = Circle.number
STABILIZE = Stabilize.number
FBWA = Fbwa.number
AUTO = Auto.number
RTL = Rtl.number
LOITER = Loiter.number
TAKEOFF = Takeoff.number
GUIDED = Guided.number

NAMES = {n: m.name for n, m in MODES.items()}
BY_NAME = {name: n for n, name in NAMES.items()}
# Modes that need a position estimate (the others fly on attitude alone).
NEEDS_POSITION = {n for n, m in MODES.items() if m.needs_position}


def mode_name(mode: int) -> str:
    return NAMES.get(mode, f"MODE({mode})")


def parse_mode(text: str) -> int:
    """A mode from its name (any case) or its number; ValueError naming the valid ones."""
    t = text.strip().upper()
    if t in BY_NAME:
        return BY_NAME[t]
    if t.isdigit() and int(t) in NAMES:
        return int(t)
    raise ValueError(f"unknown mode {text!r}; modes: {', '.join(NAMES.values())}")
