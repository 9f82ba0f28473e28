"""Load and validate the airframe data file.

The file is TOML; each quantity is a table with `value`, `unit`, and either `source` (the paper's
table, with optional 95 % `bounds`) or `assumed` (a one-line reason). The loader refuses a file with a
missing key, a wrong type, a NaN or a value outside its physical range, naming the key and the file.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path

DEFAULT_AIRFRAME = "wang2021_flying_wing.toml"


class AirframeError(ValueError):
    """A data file that cannot describe a physical aircraft."""


# (section, key) -> (attribute name, lower bound, upper bound). Bounds are physical plausibility
# for a small UAV, wide enough for any sample inside the seed's 95 % bounds.
_NUMBERS: dict[tuple[str, str], tuple[str, float, float]] = {
    ("geometry", "AR"): ("AR", 0.5, 30.0),
    ("geometry", "S"): ("S", 0.01, 5.0),
    ("geometry", "b"): ("b", 0.1, 10.0),
    ("geometry", "c"): ("c", 0.01, 2.0),
    ("mass", "m"): ("mass", 0.05, 50.0),
    ("inertia", "Ixx"): ("Ixx", 1e-5, 50.0),
    ("inertia", "Iyy"): ("Iyy", 1e-5, 50.0),
    ("inertia", "Izz"): ("Izz", 1e-5, 50.0),
    ("inertia", "Ixy"): ("Ixy", -50.0, 50.0),
    ("inertia", "Iyz"): ("Iyz", -50.0, 50.0),
    ("inertia", "Ixz"): ("Ixz", -50.0, 50.0),
    ("aero", "CL0"): ("CL0", -1.0, 1.0),
    ("aero", "CLa"): ("CLa", 0.5, 8.0),
    ("aero", "CLq"): ("CLq", -50.0, 50.0),
    ("aero", "CLde"): ("CLde", -5.0, 5.0),
    ("aero", "CD0"): ("CD0", 0.0, 1.0),
    ("aero", "CDa1"): ("CDa1", -2.0, 2.0),
    ("aero", "CDa2"): ("CDa2", 0.0, 20.0),
    ("aero", "CDde"): ("CDde", 0.0, 5.0),
    ("aero", "CDb1"): ("CDb1", -2.0, 2.0),
    ("aero", "CDb2"): ("CDb2", 0.0, 20.0),
    ("aero", "CYb"): ("CYb", -5.0, 5.0),
    ("aero", "CYp"): ("CYp", -5.0, 5.0),
    ("aero", "CYr"): ("CYr", -5.0, 5.0),
    ("aero", "CYda"): ("CYda", -5.0, 5.0),
    ("aero", "Clb"): ("Clb", -5.0, 5.0),
    ("aero", "Clp"): ("Clp", -5.0, 0.0),
    ("aero", "Clr"): ("Clr", -5.0, 5.0),
    ("aero", "Clda"): ("Clda", -5.0, 5.0),
    ("aero", "Cm0"): ("Cm0", -1.0, 1.0),
    ("aero", "Cma"): ("Cma", -10.0, 10.0),
    ("aero", "Cmq"): ("Cmq", -100.0, 0.0),
    ("aero", "Cmde"): ("Cmde", -10.0, 10.0),
    ("aero", "Cnb"): ("Cnb", -5.0, 5.0),
    ("aero", "Cnr"): ("Cnr", -5.0, 0.0),
    ("aero", "Cnda"): ("Cnda", -5.0, 5.0),
    ("aero", "Cnp"): ("Cnp", -5.0, 5.0),
    ("aero_model", "alpha_stall"): ("alpha_stall", 0.05, 0.6),
    ("aero_model", "stall_blend_M"): ("stall_blend_M", 1.0, 500.0),
    ("aero_model", "min_airspeed"): ("min_airspeed", 0.01, 5.0),
    ("propeller", "KT"): ("KT", 1e-9, 1e-3),
    ("propeller", "KM"): ("KM_seed", 0.0, 1e-3),
    ("propeller", "diameter"): ("prop_diameter", 0.05, 2.0),
    ("propeller", "efficiency"): ("prop_efficiency", 0.3, 1.0),
    ("motor", "kv"): ("motor_kv", 1.0, 2000.0),
    ("motor", "resistance"): ("motor_resistance", 1e-3, 10.0),
    ("motor", "no_load_current"): ("motor_no_load_current", 0.0, 20.0),
    ("motor", "rotor_inertia"): ("rotor_inertia", 1e-7, 1e-1),
    ("motor", "esc_efficiency"): ("esc_efficiency", 0.5, 1.0),
    ("motor", "avionics_current"): ("avionics_current", 0.0, 10.0),
    ("battery", "E0"): ("batt_E0", 1.0, 100.0),
    ("battery", "K"): ("batt_K", 0.0, 10.0),
    ("battery", "C"): ("batt_C", 0.05, 100.0),
    ("battery", "A"): ("batt_A", 0.0, 20.0),
    ("battery", "B"): ("batt_B", 0.0, 100.0),
    ("battery", "R"): ("batt_R", 0.0, 10.0),
    ("battery", "reserve"): ("batt_reserve", 0.0, 0.9),
    ("battery", "min_charge_left"): ("batt_min_left", 1e-4, 0.2),
    ("servos", "natural_frequency"): ("servo_wn", 1.0, 500.0),
    ("servos", "damping"): ("servo_zeta", 0.1, 5.0),
    ("servos", "rate_limit"): ("servo_rate_limit", 0.1, 100.0),
    ("servos", "travel"): ("servo_travel", 0.02, 1.2),
    ("ground", "stiffness"): ("ground_stiffness", 10.0, 1e6),
    ("ground", "damping"): ("ground_damping", 0.0, 1e4),
    ("ground", "friction"): ("ground_friction", 0.0, 2.0),
    ("ground", "crash_sink_rate"): ("crash_sink_rate", 0.1, 50.0),
    ("ground", "crash_bank"): ("crash_bank", 0.05, 3.2),
    ("ground", "crash_pitch_down"): ("crash_pitch_down", 0.05, 1.6),
    ("launch", "speed"): ("launch_speed", 1.0, 50.0),
    ("launch", "pitch"): ("launch_pitch", -0.5, 1.0),
    ("launch", "height"): ("launch_height", 0.0, 10.0),
    ("sensors", "gyro_noise"): ("gyro_noise", 0.0, 1.0),
    ("sensors", "gyro_bias"): ("gyro_bias", 0.0, 1.0),
    ("sensors", "accel_noise"): ("accel_noise", 0.0, 10.0),
    ("sensors", "accel_bias"): ("accel_bias", 0.0, 10.0),
    ("sensors", "baro_noise"): ("baro_noise", 0.0, 1000.0),
    ("sensors", "baro_bias"): ("baro_bias", 0.0, 1000.0),
    ("sensors", "airspeed_noise"): ("airspeed_noise", 0.0, 100.0),
    ("sensors", "airspeed_bias"): ("airspeed_bias", 0.0, 100.0),
    ("sensors", "mag_noise"): ("mag_noise", 0.0, 1e-4),
    ("sensors", "gps_rate"): ("gps_rate", 0.1, 50.0),
    ("sensors", "gps_latency"): ("gps_latency", 0.0, 2.0),
    ("sensors", "gps_h_sigma"): ("gps_h_sigma", 0.0, 100.0),
    ("sensors", "gps_v_sigma"): ("gps_v_sigma", 0.0, 100.0),
    ("sensors", "gps_tau"): ("gps_tau", 0.1, 1e4),
    ("sensors", "gps_vel_noise"): ("gps_vel_noise", 0.0, 10.0),
}
_CHOICES: dict[tuple[str, str], tuple[str, tuple[str, ...]]] = {
    ("aero_model", "CDde_form"): ("CDde_form", ("abs", "linear", "square")),
    ("aero_model", "CDb1_form"): ("CDb1_form", ("abs", "linear")),
}
_ON_RECORD = ("test_stand",)  # checked for shape only: not used by the model


@dataclass(frozen=True)
class Airframe:
    """Every number the model uses, as plain floats (attribute access in the physics step)."""
    AR: float; S: float; b: float; c: float; mass: float
    Ixx: float; Iyy: float; Izz: float; Ixy: float; Iyz: float; Ixz: float
    CL0: float; CLa: float; CLq: float; CLde: float
    CD0: float; CDa1: float; CDa2: float; CDde: float; CDb1: float; CDb2: float
    CYb: float; CYp: float; CYr: float; CYda: float
    Clb: float; Clp: float; Clr: float; Clda: float
    Cm0: float; Cma: float; Cmq: float; Cmde: float
    Cnb: float; Cnr: float; Cnda: float; Cnp: float
    alpha_stall: float; stall_blend_M: float; min_airspeed: float
    CDde_form: str; CDb1_form: str
    KT: float; KM_seed: float; prop_diameter: float; prop_efficiency: float
    motor_kv: float; motor_resistance: float; motor_no_load_current: float; rotor_inertia: float
    esc_efficiency: float; avionics_current: float
    batt_E0: float; batt_K: float; batt_C: float; batt_A: float; batt_B: float; batt_R: float
    batt_reserve: float; batt_min_left: float
    servo_wn: float; servo_zeta: float; servo_rate_limit: float; servo_travel: float
    ground_stiffness: float; ground_damping: float; ground_friction: float
    crash_sink_rate: float; crash_bank: float; crash_pitch_down: float
    launch_speed: float; launch_pitch: float; launch_height: float
    gyro_noise: float; gyro_bias: float; accel_noise: float; accel_bias: float
    baro_noise: float; baro_bias: float; airspeed_noise: float; airspeed_bias: float; mag_noise: float
    gps_rate: float; gps_latency: float; gps_h_sigma: float; gps_v_sigma: float; gps_tau: float
    gps_vel_noise: float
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
    for (section, key), (attr, lo, hi) in _NUMBERS.items():
        entry = _entry(doc, section, key, where)
        name = f"{section}.{key}"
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
            bounds[attr] = (b_lo, b_hi)
        values[attr] = v
    for (section, key), (attr, allowed) in _CHOICES.items():
        v = _entry(doc, section, key, where)["value"]
        if v not in allowed:
            raise AirframeError(f"{where}: {section}.{key} = {v!r}; expected one of {', '.join(allowed)}")
        values[attr] = v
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
    """Load the named TOML file, or the paper's aircraft shipped with the package."""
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
