"""Optional compilation with numba: one switch per program part.

A part's kernels are plain Python over floats and tuples (and small numpy arrays); with numba
installed they run as machine code, without it, or with the part's environment variable set to
0, as the very same Python: one source, two speeds. Compiled code is cached, so only a machine's
first run of a given source pays the compilation. No fastmath: the compiled kernels keep IEEE
semantics, so they compute what the Python does.

The cache lives in a directory named by a hash of every source file a kernel can inline: numba
checks only the timestamp of a kernel's own file, so a change to a kernel it calls in another
module (the aerodynamics, inlined into the dynamics) would otherwise run the old machine code.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

_ROOT = Path(__file__).resolve().parent.parent
KERNEL_SOURCES = ("sitl", "uavmath", "autopilot/estimation", "autopilot/control")  # the packages whose kernels inline each other


def cache_dir() -> Path:
    """Where compiled kernels of the present sources are cached ($NUMBA_CACHE_DIR wins)."""
    h = hashlib.sha256()
    for d in KERNEL_SOURCES:
        for f in sorted((_ROOT / d).rglob("*.py")):
            h.update(f.relative_to(_ROOT).as_posix().encode())
            h.update(f.read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "uav-sitl" / "numba" / h.hexdigest()[:16]


def compiler(env_var: str):
    """(enabled, jit) for the part switched by env_var: jit(func) compiles func in nopython mode
    when enabled and returns it unchanged otherwise."""
    njit = None
    if os.environ.get(env_var, "1") != "0":
        if "NUMBA_CACHE_DIR" not in os.environ:  # read when numba is imported
            try:
                d = cache_dir()
                d.mkdir(parents=True, exist_ok=True)
                os.environ["NUMBA_CACHE_DIR"] = str(d)
            except OSError:
                pass  # unwritable home: numba's own cache beside the sources
        try:
            from numba import njit
        except ImportError:
            njit = None
    if njit is None:
        return False, lambda func: func
    return True, lambda func: njit(cache=True, nogil=True)(func)


def inlinable(enabled: bool):
    """A decorator for a helper that compiled kernels call: with `enabled` it is registered with
    numba (register_jitable), so a kernel compiles it inline, while Python callers keep calling
    the plain function at Python's cost (no dispatch); otherwise it is returned unchanged."""
    if not enabled:
        return lambda func: func
    from numba.extending import register_jitable
    return register_jitable
