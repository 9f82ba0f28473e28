"""The controller's compiled kernels, built when the first controller or PID is (numba imported
then, not when the autopilot's modules are: a ground tool that reads the parameter table or a
mission does not pay numba's second of import).

The loops' helpers (pid.py's `pid_update`, stability.py's loop functions, the angle wrap) are
registered as inlinable, so each entry kernel compiles them in while Python callers of a helper
call it as Python; the entries are compiled (cached) once per process. With numba missing, or
UAV_CONTROL_JIT=0, each entry is the Python function itself: one source, two speeds.
"""
from __future__ import annotations

from functools import cache
from types import SimpleNamespace

from uavmath.jit import compiler, inlinable
from uavmath.rotations import wrap_2pi, wrap_pi


@cache
def kernels() -> SimpleNamespace:
    from . import pid, stability as s
    enabled, jit = compiler("UAV_CONTROL_JIT")
    inline = inlinable(enabled)
    for helper in (wrap_2pi, wrap_pi, pid.pid_update, s._min, s._max, s.bank_limit_for, s.attitude_loops,
                   s.altitude_loop, s.underspeed_pitch, s.airspeed_loop, s.course_loop, s.all_loops):
        inline(helper)
    return SimpleNamespace(enabled=enabled, update=jit(pid.pid_update), attitude=jit(s.attitude_loops),
                           altitude=jit(s.altitude_loop), airspeed=jit(s.airspeed_loop), course=jit(s.course_loop),
                           all=jit(s.all_loops))
