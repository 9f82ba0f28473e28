"""matplotlib's pyplot on the Agg backend (files, no display), the one way every plot here gets it.

matplotlib is optional where only the stack runs: the Docker image leaves it out (the simulator
and the autopilot draw nothing), so a plot asked for there fails with a sentence that says how to
get it, not a traceback."""
from __future__ import annotations


class PlotsUnavailable(RuntimeError):
    """matplotlib is not installed here."""


def pyplot():
    try:
        import matplotlib
    except ImportError:
        raise PlotsUnavailable("plots need matplotlib, which this installation leaves out (the Docker image "
                               "does: draw plots where the ground tools run, or pip install matplotlib)") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt
