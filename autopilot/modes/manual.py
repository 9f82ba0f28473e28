"""MANUAL: the sticks move the elevons directly, no stabilisation."""
from __future__ import annotations

from .base import Commands, Mode


class Manual(Mode):
    number = 0
    name = "MANUAL"

    def fly(self, ap, st, out, guidance, dt: float) -> Commands:
        r, pi, thr, _ = ap.stick
        travel = ap.surface_travel
        return -pi * travel, r * travel, thr, False  # stick forward: trailing edges down
