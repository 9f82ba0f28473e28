import os
import subprocess
import sys

import pytest
from hypothesis import settings

collect_ignore = ["fuzz"]  # tests/fuzz/atheris_gcs.py is run by hand, with atheris installed

from sitl.airframe import load_airframe

# Property tests draw the same examples on every run (a CI failure replays as it failed); set
# HYPOTHESIS_PROFILE=explore for fresh random examples when hunting for new bugs.
settings.register_profile("ci", derandomize=True)
settings.register_profile("explore", derandomize=False, max_examples=2000)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="session")
def af():
    return load_airframe()


@pytest.fixture
def uav_gcs():
    """Run `uav-gcs ARGS...` as a user would (a subprocess); returns the CompletedProcess."""
    def run(*args, timeout=120):
        return subprocess.run([sys.executable, "-m", "gcs_tools", *args], capture_output=True, text=True,
                              timeout=timeout)
    return run
