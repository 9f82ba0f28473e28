import pytest

from sitl.airframe import load_airframe


@pytest.fixture(scope="session")
def af():
    return load_airframe()
