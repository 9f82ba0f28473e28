"""Flight modes with ArduPlane's custom_mode numbers, so every ground station knows them."""
from __future__ import annotations

MANUAL, CIRCLE, STABILIZE, FBWA, AUTO, RTL, LOITER, TAKEOFF, GUIDED = 0, 1, 2, 5, 10, 11, 12, 13, 15

NAMES = {MANUAL: "MANUAL", CIRCLE: "CIRCLE", STABILIZE: "STABILIZE", FBWA: "FBWA", AUTO: "AUTO",
         RTL: "RTL", LOITER: "LOITER", TAKEOFF: "TAKEOFF", GUIDED: "GUIDED"}
BY_NAME = {v: k for k, v in NAMES.items()}
# Modes that need a position estimate (the others fly on attitude alone).
NEEDS_POSITION = {CIRCLE, AUTO, RTL, LOITER, TAKEOFF, GUIDED}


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
