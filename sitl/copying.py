"""Deep copies of the simulator's seeded parts, for what continues one flight several ways (the
Monte Carlo's three step tests from one trimmed second of flight).

copy.deepcopy walks a random.Random's state, a tuple of 625 ints, one int at a time (about half
a millisecond here); getstate/setstate hand the same tuple over in C. Same stream either way.
"""
from __future__ import annotations

import copy
import random


def deepcopy_object(obj, memo: dict):
    """copy.deepcopy of a plain object (its __dict__), its random.Random attributes through their state."""
    new = object.__new__(type(obj))
    memo[id(obj)] = new
    for v in vars(obj).values():
        if type(v) is random.Random and id(v) not in memo:  # a subclass may hold more: deepcopy's walk
            r = random.Random(0)
            r.setstate(v.getstate())
            memo[id(v)] = r
    new.__dict__.update(copy.deepcopy(vars(obj), memo))
    return new
