"""LOITER: orbit where the mode was entered, at WP_LOITER_RAD and the altitude it had."""
from __future__ import annotations

from ..navigator import LoiterTask, NavState
from .base import NavigatedMode


class Loiter(NavigatedMode):
    number = 12
    name = "LOITER"

    def task(self, ap, st: NavState) -> LoiterTask:
        return LoiterTask((st.pos[0], st.pos[1], st.pos[2]), ap.params["WP_LOITER_RAD"], 1)
