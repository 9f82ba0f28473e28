"""The aerodynamic model: the paper's linear coefficients in attached flow, bounded flat-plate
values past stall (pitching moment included), so that a wing at rest with the wind from behind is
not flipped by a moment that grew with alpha up to 180 deg."""
import math
import random

import pytest

from sitl.aerodynamics import coefficients, stall_blend
from sitl.airframe import load_airframe
from sitl.simulator import Simulator
from sitl.wind import WindModel


@pytest.fixture(scope="module")
def af():
    return load_airframe()


def test_attached_flow_pitching_moment_is_the_papers_linear_form(af):
    for alpha in (-0.05, 0.0, 0.07, 0.15):
        cm = coefficients(af, alpha, 0.0, 0.0, 0.0, 0.0, 0.02, 0.0)[4]
        assert cm == pytest.approx(af.Cm0 + af.Cma * alpha + af.Cmde * 0.02, abs=2e-4)


def test_pitching_moment_past_stall_is_bounded_and_restoring(af):
    cms = [coefficients(af, math.radians(a), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)[4] for a in range(-180, 181, 5)]
    bound = abs(af.Cm0) + 2.0 * af.flat_plate_cp + 1e-9
    assert max(abs(c) for c in cms) <= bound  # Cma x pi was 3x this
    assert coefficients(af, math.radians(45), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)[4] < 0.0  # nose down
    assert coefficients(af, math.radians(-45), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)[4] > 0.0  # nose up
    assert abs(coefficients(af, math.pi, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)[4] - af.Cm0) < 0.02  # flow from behind
    assert stall_blend(af, math.radians(170)) > 0.99


def test_a_landed_wing_with_a_gusting_wind_from_a_rear_quarter_stays_on_its_belly(af):
    """Found by CI: the square in an 8 m/s gusty wind slid to rest after landing with the wind
    from behind its left wing, and a gust flipped it onto its nose ('ground contact at -25 deg
    pitch'): at 75 deg of sideslip the flat plate's drag and moment took the whole dynamic pressure."""
    for seed in range(6):
        wind = WindModel(random.Random(seed), WindModel.steady_from(8.0, 225.0), w20_mps=7.7)
        sim = Simulator(af, wind=wind, seed=seed, heading_rad=math.radians(-29.0))
        sim.held = False  # nobody holds a landed aircraft
        sim.advance(30.0)
        t = sim.truth()
        assert not t.crashed, f"seed {seed}: {t.crash_reason}"
        assert t.on_ground


def test_compiled_kernels_are_cached_per_source_so_an_inlined_change_recompiles(tmp_path, monkeypatch):
    """numba checks only a kernel's own file: an edit to the aerodynamics left the dynamics
    (which inline them) running the old machine code. The cache is keyed on all kernel sources."""
    from uavmath import jit
    before = jit.cache_dir()
    src = tmp_path / "sitl"
    src.mkdir()
    (src / "aerodynamics.py").write_text("x = 1\n")
    monkeypatch.setattr(jit, "_ROOT", tmp_path)
    one = jit.cache_dir()
    (src / "aerodynamics.py").write_text("x = 2\n")
    assert jit.cache_dir() != one != before
