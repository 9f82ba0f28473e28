"""Optional compilation of the physics kernels with numba.

The flight model's per-step functions are plain Python over floats, tuples and NamedTuples: the
subset numba compiles. With numba installed they run as machine code (each RK4 step costs about a
microsecond instead of about thirty), which is what lets a closed-loop mission fly at hundreds of
times real time and a Monte Carlo campaign of a thousand runs finish in a minute. Without numba, or
with UAV_SITL_JIT=0 in the environment, the very same functions run as Python: one source, two
speeds, and a test checks that both fly the same flight.

Compiled code is cached beside the sources (__pycache__), so only the first run on a machine pays
the compilation, a few seconds.
"""
from __future__ import annotations

import numpy as np

from uavmath.jit import compiler

ENABLED, jit = compiler("UAV_SITL_JIT")  # jit(func): compiled in nopython mode when ENABLED


def packed(constants):
    """A NamedTuple of constants (nested NamedTuples, floats, ints, bools, tuples of floats) as the
    kernels take it: a kernel reads `mc[0].field` either way.

    Compiled, it is a one-element read-only structured array. Handing numba a NamedTuple costs
    unboxing every float in it on every call (about 6 us for the airframe's 85 numbers, more than
    the four RK4 steps of an exchange); an array is one pointer. Uncompiled, it is `(constants,)`.

    Every array of one structure shares one dtype object (_interned): numba recognises a
    structured array's type by its dtype object, and for a dtype it has not cached it types the
    array afresh on every call (about 25 us, more than the four RK4 steps once more), so a second
    simulator in the process (every Monte Carlo run after the first) paid that on every step."""
    if not ENABLED:
        return (constants,)
    arr = np.zeros(1, dtype=_interned(_dtype_of(constants)))
    _fill(arr[0], constants)
    arr.setflags(write=False)
    return arr


_DTYPES: dict[np.dtype, np.dtype] = {}


def _interned(dtype: np.dtype) -> np.dtype:
    """The first dtype object equal to this one (equal dtypes hash alike)."""
    return _DTYPES.setdefault(dtype, dtype)


def _dtype_of(nt) -> np.dtype:
    fields = []
    for name, v in zip(nt._fields, nt):
        if hasattr(v, "_fields"):
            fields.append((name, _dtype_of(v)))
        elif isinstance(v, tuple):
            fields.append((name, np.float64, np.shape(v)))
        elif isinstance(v, (bool, int)):
            fields.append((name, np.bool_ if isinstance(v, bool) else np.int64))
        else:
            fields.append((name, np.float64))
    return np.dtype(fields)


def _fill(record, nt) -> None:
    for name, v in zip(nt._fields, nt):
        if hasattr(v, "_fields"):
            _fill(record[name], v)  # indexing a structured scalar gives a view: filled in place
        else:
            record[name] = v
