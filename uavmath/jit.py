"""Optional compilation with numba: one switch per program part.

A part's kernels are plain Python over floats and tuples (and small numpy arrays); with numba
installed they run as machine code, without it, or with the part's environment variable set to
0, as the very same Python: one source, two speeds. Compiled code is cached beside the sources
(__pycache__), so only a machine's first run pays the compilation. No fastmath: the compiled
kernels keep IEEE semantics, so they compute what the Python does.
"""
from __future__ import annotations

import os


def compiler(env_var: str):
    """(enabled, jit) for the part switched by env_var: jit(func) compiles func in nopython mode
    when enabled and returns it unchanged otherwise."""
    njit = None
    if os.environ.get(env_var, "1") != "0":
        try:
            from numba import njit
        except ImportError:
            njit = None
    if njit is None:
        return False, lambda func: func
    return True, lambda func: njit(cache=True, nogil=True)(func)
