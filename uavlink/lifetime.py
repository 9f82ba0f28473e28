"""Child processes that end with the tool that started them.

`uav-gcs up` (and every tool that starts a stack) names itself in the children's environment.
A SIGTERM or Ctrl-C to it stops them in order; a SIGKILL gives it no chance to, so each child
also watches for its parent to vanish (it is then re-parented) and stops itself cleanly.
"""
from __future__ import annotations

import asyncio
import os

PARENT_ENV = "UAV_STOP_WITH_PARENT"


def child_environment() -> dict[str, str]:
    """The environment for a child that must not outlive this process."""
    return {**os.environ, PARENT_ENV: str(os.getpid())}


def watch_parent(stop: asyncio.Event, period_s: float = 0.5) -> asyncio.Task | None:
    """In a child started with child_environment(): a task that sets `stop` once the parent is
    gone. None when this process was not started that way (or the variable is not a pid)."""
    try:
        parent = int(os.environ.get(PARENT_ENV, ""))
    except ValueError:
        return None
    os.environ.pop(PARENT_ENV)  # not inherited further: it names our parent only

    async def watch() -> None:
        while not stop.is_set():
            if os.getppid() != parent:
                stop.set()
                return
            await asyncio.sleep(period_s)
    return asyncio.get_running_loop().create_task(watch())


def exit_now(code: int | None) -> None:
    """End a program whose main has returned without the interpreter's teardown: with numba's
    compiled kernels loaded that teardown (freeing its type and code graph) takes most of a
    second, which every stopped stack (each `fly`, each test) waits for. Everything the programs
    write is closed before main returns; the standard streams and logging are flushed here. Under
    a profiler or a tracer (coverage), which write their results at exit, the normal exit."""
    import logging
    import sys
    if sys.getprofile() is not None or sys.gettrace() is not None:
        sys.exit(code)
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code or 0)
