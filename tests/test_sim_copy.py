"""A deep-copied simulator (sitl/copying.py: the Monte Carlo continues one trimmed flight three
ways) flies on exactly as its original: the same sensor noise, turbulence and GPS draws."""
import copy
import random

from sitl.simulator import Simulator
from sitl.wind import WindModel


def _flown(sim: Simulator, steps: int = 120) -> list:
    out = []
    for k in range(steps):
        out.append((tuple(sim.x), sim.sample_sensors()))   # every reading: IMU, baro, pitot, GPS
        sim.set_controls(0.02 * (k % 5), -0.01, 0.6)
        sim.advance(0.02)
    return out


def test_a_deep_copy_flies_the_same_flight_as_its_original():
    wind = WindModel(random.Random(3), WindModel.steady_from(4.0, 30.0), w20_mps=7.7)
    sim = Simulator(wind=wind, seed=3)
    sim.start_in_trim(18.0)
    for _ in range(37):   # part-way through a block of noise rows and between GPS fixes
        sim.sample_sensors()
        sim.advance(0.02)
    twin = copy.deepcopy(sim, {id(sim.af): sim.af, id(sim.model): sim.model})
    assert twin.sensors.rng is not sim.sensors.rng and twin.wind._rng is not sim.wind._rng
    assert _flown(twin) == _flown(sim)


def test_copies_do_not_share_their_streams():
    sim = Simulator(wind=WindModel(random.Random(5), w20_mps=7.7), seed=5)
    sim.start_in_trim(18.0)
    a, b = copy.deepcopy(sim), copy.deepcopy(sim)
    first = _flown(a, 30)
    assert _flown(b, 30) == first   # a's draws took nothing from b's streams
