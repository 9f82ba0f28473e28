import pytest

collect_ignore = ["fuzz"]  # tests/fuzz/atheris_gcs.py is run by hand, with atheris installed

from sitl.airframe import load_airframe


@pytest.fixture(scope="session")
def af():
    return load_airframe()
