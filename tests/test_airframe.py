"""The airframe file holds the paper's numbers exactly, and the loader refuses what is not physical."""
import math
import tomllib
from importlib import resources

import pytest

from sitl.airframe import AirframeError, load_airframe, parse_airframe

# Typed from the paper's tables (the seed), independently of the data file.
SEED = {
    "geometry": {"AR": 3.68, "S": 0.22, "b": 0.9, "c": 0.26},
    "mass": {"m": 0.9},
    "inertia": {"Ixx": 0.023, "Ixy": 0.0, "Iyy": 0.02, "Iyz": 0.0, "Izz": 0.033, "Ixz": 0.006},
    "aero": {
        "CL0": (0.0389, 0.027, 0.0508), "CLa": (3.2684, 3.1721, 3.3641), "CLq": (6.1523, 6.0438, 6.2608),
        "CLde": (0.7237, 0.6567, 0.7913), "CD0": (0.0208, 0.0169, 0.0247), "CDa1": (0.0084, -0.0237, 0.0405),
        "CDa2": (1.3225, 1.1948, 1.4502), "CDde": (0.2, 0.1703, 0.2297), "CDb1": (-0.0001, -0.001, 0.0007),
        "CDb2": (0.0796, 0.0744, 0.0848), "CYb": (-0.1285, -0.13, -0.1274), "CYp": (-0.0292, -0.032, -0.0263),
        "CYr": (-0.0355, -0.037, -0.0336), "CYda": (0.0299, 0.0249, 0.0348), "Clb": (-0.0345, -0.035, -0.0339),
        "Clp": (-0.3318, -0.3338, -0.33), "Clr": (0.0304, 0.0273, 0.0335), "Clda": (0.182, 0.1477, 0.2163),
        "Cm0": (-0.0112, -0.0134, -0.009), "Cma": (-0.2625, -0.28, -0.2444), "Cmq": (-1.8522, -1.888, -1.8155),
        "Cmde": (-0.2845, -0.311, -0.2565), "Cnb": (0.0252, 0.0248, 0.0256), "Cnr": (-0.0192, -0.0196, -0.019),
        "Cnda": (-0.0102, -0.011, -0.0092),
    },
    "propeller": {"KT": (2.015e-6, 1.994e-6, 2.036e-6), "KM": (2.444e-10, 2.379e-10, 2.508e-10)},
    "battery": {"E0": 14.88, "K": 0.0138, "C": 2.191, "A": 1.937, "B": 1.546, "R": 0.006},
    "test_stand": {"speed_range": 21428.0, "thrust_range": 100.0, "torque_range": 5.0, "voltage_range": 65.0},
}


def _doc():
    return tomllib.loads(resources.files("sitl.data").joinpath("wang2021_flying_wing.toml").read_text())


def test_every_seed_number_is_in_the_file_exactly_with_unit_source_and_bounds():
    doc = _doc()
    for section, entries in SEED.items():
        for key, expected in entries.items():
            entry = doc[section][key]
            value, *bounds = expected if isinstance(expected, tuple) else (expected,)
            assert entry["value"] == value, f"{section}.{key}"
            assert entry.get("unit"), f"{section}.{key} has no unit"
            assert entry.get("source", "").startswith("Table"), f"{section}.{key} has no source table"
            if bounds:
                assert entry["bounds"] == bounds, f"{section}.{key} bounds"


def test_every_number_not_from_the_paper_says_why():
    doc = _doc()
    for section, entries in doc.items():
        if section == "meta":
            continue
        for key, entry in entries.items():
            assert "source" in entry or len(entry.get("assumed", "")) > 20, f"{section}.{key}"


def test_loaded_values_and_bounds(af):
    assert af.CLa == 3.2684 and af.bounds["CLa"] == (3.1721, 3.3641)
    assert af.Ixz == 0.006 and af.KM_seed == 2.444e-10
    assert len(af.bounds) == 27  # 25 aerodynamic coefficients plus KT and KM


def _broken(mutate):
    doc = _doc()
    mutate(doc)
    return doc


@pytest.mark.parametrize("mutate, message", [
    (lambda d: d["aero"].pop("Cma"), "missing key aero.Cma"),
    (lambda d: d.pop("battery"), "missing section [battery]"),
    (lambda d: d["aero"]["CLa"].update(value="3.2"), "aero.CLa must be a number"),
    (lambda d: d["mass"]["m"].update(value=True), "mass.m must be a number"),
    (lambda d: d["aero"]["Cmq"].update(value=math.nan), "aero.Cmq is nan"),
    (lambda d: d["mass"]["m"].update(value=-0.9), "mass.m = -0.9 is outside"),
    (lambda d: d["aero"]["CL0"].update(value=0.06), "lies outside its own bounds"),
    (lambda d: d["inertia"]["Ixz"].update(value=0.03), "not positive definite"),
    (lambda d: d["geometry"]["b"].update(value=1.2), "disagrees with b^2/S"),
    (lambda d: d["servos"]["travel"].pop("assumed"), "needs a 'source'"),
    (lambda d: d["aero_model"]["CDde_form"].update(value="cubic"), "expected one of"),
    (lambda d: d["servos"]["layout"].update(value="canard"),
     "servos.layout = 'canard'; expected one of elevon, conventional"),
    (lambda d: d["servos"].pop("layout"), "missing key servos.layout"),
])
def test_refuses_bad_files_naming_key_and_file(mutate, message):
    with pytest.raises(AirframeError) as e:
        parse_airframe(_broken(mutate), "my_plane.toml")
    assert message in str(e.value) and "my_plane.toml" in str(e.value)


def test_refuses_unreadable_and_invalid_toml(tmp_path):
    with pytest.raises(AirframeError, match="cannot read"):
        load_airframe(tmp_path / "absent.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[aero\nCL0 = 1")
    with pytest.raises(AirframeError, match="bad.toml: not valid TOML"):
        load_airframe(bad)


def test_modified_copy_is_revalidated(af):
    assert af.with_values(CLa=3.3).CLa == 3.3
    with pytest.raises(AirframeError, match="positive definite"):
        af.with_values(Ixz=0.03)
