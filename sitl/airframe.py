"""Load and validate the airframe data file.

The file is TOML; each quantity is a table with `value`, `unit`, and either `source` (the paper's
table, with optional 95 % `bounds`) or `assumed` (a one-line reason). The loader refuses a file with a
missing key, a wrong type, a NaN or a value outside its physical range, naming the key and the file.
"""
from __future__ import annotations

import functools
import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path

from uavmath.surfaces import LAYOUTS

DEFAULT_AIRFRAME = "wang2021_flying_wing.toml"


class AirframeError(ValueError):
    """A data file that cannot describe a physical aircraft."""


def _quantity(section: str, low: float, high: float, key: str | None = None):
    """A number read from `[section] key` (the attribute's own name unless `key` is given) and
    refused outside [low, high]: physical plausibility for a small UAV, wide enough for any sample
    inside the seed's 95 % bounds."""
    return field(metadata={"section": section, "key": key, "range": (low, high)})


def _choice(section: str, allowed: tuple[str, ...], key: str | None = None):
    """A word read from `[section] key` (the attribute's own name unless `key` is given), one of `allowed`."""
    return field(metadata={"section": section, "key": key, "choices": allowed})


_ON_RECORD = ("test_stand",)  # checked for shape only: not used by the model


@dataclass(frozen=True)
class Airframe:
    """Every number the model uses, as plain floats (attribute access in the physics step). Each
    attribute is declared once, here, with where the data file keeps it and its physical range:
    the loader and the model constants (e.g. aerodynamics.AeroConstants) read this declaration."""
    AR: float = _quantity("geometry", 0.5, 30.0)
    S: float = _quantity("geometry", 0.01, 5.0)
    b: float = _quantity("geometry", 0.1, 10.0)
    c: float = _quantity("geometry", 0.01, 2.0)

    mass: float = _quantity("mass", 0.05, 50.0, key="m")

    Ixx: float = _quantity("inertia", 1e-5, 50.0)
    Iyy: float = _quantity("inertia", 1e-5, 50.0)
    Izz: float = _quantity("inertia", 1e-5, 50.0)
    Ixy: float = _quantity("inertia", -50.0, 50.0)
    Iyz: float = _quantity("inertia", -50.0, 50.0)
    Ixz: float = _quantity("inertia", -50.0, 50.0)

    CL0: float = _quantity("aero", -1.0, 1.0)
    CLa: float = _quantity("aero", 0.5, 8.0)
    CLq: float = _quantity("aero", -50.0, 50.0)
    CLde: float = _quantity("aero", -5.0, 5.0)
    CD0: float = _quantity("aero", 0.0, 1.0)
    CDa1: float = _quantity("aero", -2.0, 2.0)
    CDa2: float = _quantity("aero", 0.0, 20.0)
    CDde: float = _quantity("aero", 0.0, 5.0)
    CDb1: float = _quantity("aero", -2.0, 2.0)
    CDb2: float = _quantity("aero", 0.0, 20.0)
    CYb: float = _quantity("aero", -5.0, 5.0)
    CYp: float = _quantity("aero", -5.0, 5.0)
    CYr: float = _quantity("aero", -5.0, 5.0)
    CYda: float = _quantity("aero", -5.0, 5.0)
    Clb: float = _quantity("aero", -5.0, 5.0)
    Clp: float = _quantity("aero", -5.0, 0.0)
    Clr: float = _quantity("aero", -5.0, 5.0)
    Clda: float = _quantity("aero", -5.0, 5.0)
    Cm0: float = _quantity("aero", -1.0, 1.0)
    Cma: float = _quantity("aero", -10.0, 10.0)
    Cmq: float = _quantity("aero", -100.0, 0.0)
    Cmde: float = _quantity("aero", -10.0, 10.0)
    Cnb: float = _quantity("aero", -5.0, 5.0)
    Cnr: float = _quantity("aero", -5.0, 0.0)
    Cnda: float = _quantity("aero", -5.0, 5.0)
    Cnp: float = _quantity("aero", -5.0, 5.0)

    alpha_stall: float = _quantity("aero_model", 0.05, 0.6)
    stall_blend_M: float = _quantity("aero_model", 1.0, 500.0)
    flat_plate_cp: float = _quantity("aero_model", 0.0, 1.0)
    min_airspeed: float = _quantity("aero_model", 0.01, 5.0)
    CDde_form: str = _choice("aero_model", ("abs", "linear", "square"))
    CDb1_form: str = _choice("aero_model", ("abs", "linear"))

    KT: float = _quantity("propeller", 1e-9, 1e-3)
    KM_seed: float = _quantity("propeller", 0.0, 1e-3, key="KM")
    prop_diameter: float = _quantity("propeller", 0.05, 2.0, key="diameter")
    prop_efficiency: float = _quantity("propeller", 0.3, 1.0, key="efficiency")

    motor_kv: float = _quantity("motor", 1.0, 2000.0, key="kv")
    motor_resistance: float = _quantity("motor", 1e-3, 10.0, key="resistance")
    motor_no_load_current: float = _quantity("motor", 0.0, 20.0, key="no_load_current")
    rotor_inertia: float = _quantity("motor", 1e-7, 1e-1)
    esc_efficiency: float = _quantity("motor", 0.5, 1.0)
    avionics_current: float = _quantity("motor", 0.0, 10.0)

    batt_E0: float = _quantity("battery", 1.0, 100.0, key="E0")
    batt_K: float = _quantity("battery", 0.0, 10.0, key="K")
    batt_C: float = _quantity("battery", 0.05, 100.0, key="C")
    batt_A: float = _quantity("battery", 0.0, 20.0, key="A")
    batt_B: float = _quantity("battery", 0.0, 100.0, key="B")
    batt_R: float = _quantity("battery", 0.0, 10.0, key="R")
    batt_reserve: float = _quantity("battery", 0.0, 0.9, key="reserve")
    batt_min_left: float = _quantity("battery", 1e-4, 0.2, key="min_charge_left")

    servo_wn: float = _quantity("servos", 1.0, 500.0, key="natural_frequency")
    servo_zeta: float = _quantity("servos", 0.1, 5.0, key="damping")
    servo_rate_limit: float = _quantity("servos", 0.1, 100.0, key="rate_limit")
    servo_travel: float = _quantity("servos", 0.02, 1.2, key="travel")
    # what surfaces 1 and 2 are and how they make elevator and aileron (uavmath.surfaces)
    surface_layout: str = _choice("servos", tuple(LAYOUTS), key="layout")

    ground_stiffness: float = _quantity("ground", 10.0, 1e6, key="stiffness")
    ground_damping: float = _quantity("ground", 0.0, 1e4, key="damping")
    ground_friction: float = _quantity("ground", 0.0, 2.0, key="friction")
    crash_sink_rate: float = _quantity("ground", 0.1, 50.0)
    crash_bank: float = _quantity("ground", 0.05, 3.2)
    crash_pitch_down: float = _quantity("ground", 0.05, 1.6)

    launch_speed: float = _quantity("launch", 1.0, 50.0, key="speed")
    launch_pitch: float = _quantity("launch", -0.5, 1.0, key="pitch")
    launch_height: float = _quantity("launch", 0.0, 10.0, key="height")

    gyro_noise: float = _quantity("sensors", 0.0, 1.0)
    gyro_bias: float = _quantity("sensors", 0.0, 1.0)
    accel_noise: float = _quantity("sensors", 0.0, 10.0)
    accel_bias: float = _quantity("sensors", 0.0, 10.0)
    baro_noise: float = _quantity("sensors", 0.0, 1000.0)
    baro_bias: float = _quantity("sensors", 0.0, 1000.0)
    airspeed_noise: float = _quantity("sensors", 0.0, 100.0)
    airspeed_bias: float = _quantity("sensors", 0.0, 100.0)
    mag_noise: float = _quantity("sensors", 0.0, 1e-4)
    gps_rate: float = _quantity("sensors", 0.1, 50.0)
    gps_latency: float = _quantity("sensors", 0.0, 2.0)
    gps_h_sigma: float = _quantity("sensors", 0.0, 100.0)
    gps_v_sigma: float = _quantity("sensors", 0.0, 100.0)
    gps_tau: float = _quantity("sensors", 0.1, 1e4)
    gps_vel_noise: float = _quantity("sensors", 0.0, 10.0)

    contact_points: tuple[tuple[float, float, float], ...]
    name: str = ""
    source_path: str = ""
    # (attribute -> (low, high)) 95 % bounds from the paper, for Monte Carlo sampling.
    bounds: dict[str, tuple[float, float]] = field(default_factory=dict, compare=False)

    def with_values(self, **values: float) -> "Airframe":
        """A copy with some numbers replaced (Monte Carlo, sensitivity), re-validated."""
        unknown = set(values) - {f.name for f in fields(self)}
        if unknown:
            raise AirframeError(f"unknown airframe attribute(s): {', '.join(sorted(unknown))}")
        new = replace(self, **values)
        _check_consistency(new, new.source_path or "<modified airframe>")
        return new


def numbers_in(section: str) -> tuple[str, ...]:
    """The attributes read as numbers from `[section]`, in declaration order."""
    return tuple(f.name for f in fields(Airframe) if f.metadata.get("section") == section and "range" in f.metadata)


def _entry(doc: dict, section: str, key: str, where: str) -> dict:
    sec = doc.get(section)
    if not isinstance(sec, dict):
        raise AirframeError(f"{where}: missing section [{section}]")
    if key not in sec:
        raise AirframeError(f"{where}: missing key {section}.{key}")
    entry = sec[key]
    if not isinstance(entry, dict) or "value" not in entry:
        raise AirframeError(f"{where}: {section}.{key} must be a table with a 'value'")
    if "source" not in entry and "assumed" not in entry:
        raise AirframeError(f"{where}: {section}.{key} needs a 'source' (paper table) or an 'assumed' reason")
    return entry


def _number(x: object, name: str, where: str) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise AirframeError(f"{where}: {name} must be a number, got {type(x).__name__} {x!r}")
    v = float(x)
    if not math.isfinite(v):
        raise AirframeError(f"{where}: {name} is {v!r}; it must be finite")
    return v


def parse_airframe(doc: dict, where: str = "<airframe>") -> Airframe:
    values: dict[str, object] = {}
    bounds: dict[str, tuple[float, float]] = {}
    for f in fields(Airframe):
        if "section" not in f.metadata:
            continue
        section, key = f.metadata["section"], f.metadata["key"] or f.name
        entry = _entry(doc, section, key, where)
        name = f"{section}.{key}"
        if "choices" in f.metadata:
            allowed = f.metadata["choices"]
            v = entry["value"]
            if v not in allowed:
                raise AirframeError(f"{where}: {name} = {v!r}; expected one of {', '.join(allowed)}")
            values[f.name] = v
            continue
        lo, hi = f.metadata["range"]
        v = _number(entry["value"], name, where)
        if not lo <= v <= hi:
            raise AirframeError(f"{where}: {name} = {v:g} is outside its physical range [{lo:g}, {hi:g}]")
        if "bounds" in entry:
            bd = entry["bounds"]
            if not (isinstance(bd, list) and len(bd) == 2):
                raise AirframeError(f"{where}: {name}.bounds must be [low, high]")
            b_lo, b_hi = (_number(x, f"{name}.bounds", where) for x in bd)
            if not b_lo <= v <= b_hi:
                raise AirframeError(f"{where}: {name} = {v:g} lies outside its own bounds [{b_lo:g}, {b_hi:g}]")
            bounds[f.name] = (b_lo, b_hi)
        values[f.name] = v
    pts = _entry(doc, "ground", "contact_points", where)["value"]
    if not (isinstance(pts, list) and len(pts) >= 3 and all(isinstance(p, list) and len(p) == 3 for p in pts)):
        raise AirframeError(f"{where}: ground.contact_points must be a list of at least three [x, y, z] points")
    values["contact_points"] = tuple(
        tuple(_number(x, "ground.contact_points", where) for x in p) for p in pts)
    for section in _ON_RECORD:
        for key, entry in doc.get(section, {}).items():
            _number(entry.get("value") if isinstance(entry, dict) else entry, f"{section}.{key}", where)
    af = Airframe(**values, name=str(doc.get("meta", {}).get("name", "")), source_path=where, bounds=bounds)
    _check_consistency(af, where)
    return af


def _check_consistency(af: Airframe, where: str) -> None:
    """Relations between numbers that a physical aircraft must satisfy."""
    if abs(af.b * af.b / af.S - af.AR) > 0.02 * af.AR:
        raise AirframeError(f"{where}: geometry.AR = {af.AR:g} disagrees with b^2/S = {af.b * af.b / af.S:.3f}")
    ixx, iyy, izz = af.Ixx, af.Iyy, af.Izz
    if ixx + iyy < izz or iyy + izz < ixx or izz + ixx < iyy:
        raise AirframeError(f"{where}: inertia violates the triangle inequality (Ixx+Iyy >= Izz etc.)")
    # Positive definite tensor: leading minors of [[Ixx,-Ixy,-Ixz],[-Ixy,Iyy,-Iyz],[-Ixz,-Iyz,Izz]].
    m2 = ixx * iyy - af.Ixy ** 2
    det = (ixx * (iyy * izz - af.Iyz ** 2) + af.Ixy * (-af.Ixy * izz - af.Iyz * af.Ixz)
           - af.Ixz * (af.Ixy * af.Iyz + iyy * af.Ixz))
    if m2 <= 0.0 or det <= 0.0:
        raise AirframeError(f"{where}: inertia tensor is not positive definite (check the products of inertia)")


def load_airframe(path: str | Path | None = None) -> Airframe:
    """Load the named TOML file, or the paper's aircraft shipped with the package (read and
    checked once per process: an Airframe is frozen, so every simulator may share it; a Monte
    Carlo worker would otherwise parse the TOML twice per run)."""
    if path is None:
        return _packaged_airframe()
    return _load(path)


@functools.lru_cache(maxsize=1)
def _packaged_airframe() -> Airframe:
    return _load(None)


def _load(path: str | Path | None) -> Airframe:
    if path is None:
        ref = resources.files("sitl.data").joinpath(DEFAULT_AIRFRAME)
        where = f"sitl/data/{DEFAULT_AIRFRAME}"
        text = ref.read_text(encoding="utf-8")
    else:
        where = str(path)
        try:
            text = Path(path).read_text(encoding="utf-8")
        except OSError as e:
            raise AirframeError(f"{where}: cannot read airframe file: {e.strerror}") from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise AirframeError(f"{where}: not valid TOML: {e}") from None
    return parse_airframe(doc, where)
