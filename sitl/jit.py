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

import os

ENABLED = os.environ.get("UAV_SITL_JIT", "1") != "0"
try:
    if not ENABLED:
        raise ImportError("disabled by UAV_SITL_JIT=0")
    from numba import njit as _njit
except ImportError:
    ENABLED = False
    _njit = None


def jit(func):
    """Compile func in nopython mode when numba is available; otherwise return it unchanged.

    No fastmath: the compiled kernels keep IEEE semantics, so they compute what the Python does."""
    if _njit is None:
        return func
    return _njit(cache=True, nogil=True)(func)
