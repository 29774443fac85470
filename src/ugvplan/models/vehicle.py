"""Vehicle profiles: the vehicle parameters of the speed model, read from a YAML file.

A profile lives in ``config/vehicles/<name>.yaml`` (the shipped ones are package data in
``ugvplan/data/vehicles``, copied there; the HMMWV, ``hmmwv.yaml``, is the default; fields,
units and values: ``docs/models/speed.md``, Vehicle profile). The file uses the units
people quote (km/h, kW, degrees, percent) and says so in every key name; :class:`Vehicle`
holds everything in SI (m, s, kg, W, rad, tangent for slopes). Every parameter is
validated: a missing key, an unknown key, a value that is not a number, or a non-physical
value raises :class:`~ugvplan.errors.InputError` naming the file, the key and the value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from ugvplan.data import data_path
from ugvplan.errors import InputError

#: Directory of the shipped vehicle profiles (package data).
VEHICLE_DIR = data_path("vehicles")
#: The default profile (``docs/models/speed.md``, Vehicle profile).
DEFAULT_VEHICLE = VEHICLE_DIR / "hmmwv.yaml"

# key -> (lower bound, upper bound, lower inclusive, upper inclusive, what it is)
_NUMERIC: dict[str, tuple[float, float, bool, bool, str]] = {
    "mass_kg": (0.0, 1.0e6, False, True, "vehicle mass"),
    "engine_power_kw": (0.0, 1.0e5, False, True, "engine (or motor) power"),
    "driveline_efficiency": (0.0, 1.0, False, True, "power fraction reaching the ground"),
    "top_speed_kmh": (0.0, 300.0, False, True, "planning top speed"),
    "track_m": (0.0, 20.0, False, True, "track width"),
    "wheelbase_m": (0.0, 50.0, False, True, "wheelbase"),
    "max_wheel_angle_deg": (0.0, 90.0, False, False, "maximum road-wheel angle"),
    "min_turn_radius_m": (0.0, 1.0e3, True, True, "minimum turning radius"),
    "cg_height_m": (0.0, 20.0, False, True, "centre-of-gravity height"),
    "gradeability_pct": (0.0, 500.0, False, True, "maximum grade"),
    "side_slope_max_pct": (0.0, 500.0, False, True, "maximum side slope"),
    # informational (not used by the model; kept for documentation and soil-strength mode)
    "height_m": (0.0, 20.0, False, True, "overall height (the target seen by observers)"),
    "base_width_m": (0.0, 50.0, False, True, "thesis 'base width'"),
    "ground_clearance_m": (0.0, 10.0, False, True, "ground clearance"),
    "overall_width_m": (0.0, 20.0, False, True, "overall width"),
    "overall_length_m": (0.0, 50.0, False, True, "overall length"),
    "tire_radius_m": (0.0, 10.0, False, True, "unloaded tire radius"),
    "tire_width_m": (0.0, 10.0, False, True, "tire section width"),
    "tire_section_height_m": (0.0, 10.0, False, True, "tire section height"),
}
_REQUIRED = (
    "name",
    "mass_kg",
    "engine_power_kw",
    "driveline_efficiency",
    "top_speed_kmh",
    "track_m",
    "wheelbase_m",
    "cg_height_m",
    "gradeability_pct",
    "side_slope_max_pct",
)
_TEXT = ("name", "description", "steering")
_ALLOWED = frozenset(_NUMERIC) | frozenset(_TEXT)

G = 9.81  #: gravity, m/s² (``docs/models/speed.md``, Units and constants)


@dataclass(frozen=True)
class Vehicle:
    """Vehicle parameters in SI units (``docs/models/speed.md``, Vehicle profile).

    Attributes
    ----------
    name : str
        Profile name.
    v_max_mps : float
        Planning top speed, m/s (also the planner's heuristic speed).
    mass_kg : float
        Mass, kg.
    power_w : float
        Engine or motor power, W.
    driveline_efficiency : float
        Fraction of ``power_w`` available at the ground, in (0, 1].
    track_m : float
        Track width, m (static stability factor).
    wheelbase_m : float
        Wheelbase, m.
    max_wheel_angle_rad : float
        Maximum road-wheel angle, rad (NaN when the file gives ``min_turn_radius_m``).
    r_min_m : float
        Minimum turning radius, m: ``wheelbase / tan(max wheel angle)`` (bicycle model) unless
        given directly (skid-steer vehicles).
    cg_height_m : float
        Centre-of-gravity height, m.
    grade_max : float
        Gradeability as a tangent (0.60 = 60 %).
    side_slope_max : float
        Side-slope limit as a tangent.
    extra : tuple of (str, float)
        Informational parameters not used by the model (SI, as in the file).
    source : str
        File the profile was read from.
    """

    name: str
    v_max_mps: float
    mass_kg: float
    power_w: float
    driveline_efficiency: float
    track_m: float
    wheelbase_m: float
    max_wheel_angle_rad: float
    r_min_m: float
    cg_height_m: float
    grade_max: float
    side_slope_max: float
    extra: tuple[tuple[str, float], ...] = ()
    source: str = ""

    @property
    def weight_n(self) -> float:
        """Weight m·g, N."""
        return self.mass_kg * G

    @property
    def wheel_power_w(self) -> float:
        """Power at the ground η·P, W."""
        return self.driveline_efficiency * self.power_w

    @property
    def height_m(self) -> float | None:
        """Overall height, m (the target observers see), or None when the file has none."""
        return dict(self.extra).get("height_m")

    @property
    def ssf(self) -> float:
        """Static stability factor t / (2 h_cg)."""
        return self.track_m / (2.0 * self.cg_height_m)


def _number(path: Path, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"{path}: key {key!r} = {value!r} is not a number; give a plain number")
    lo, hi, lo_inc, hi_inc, what = _NUMERIC[key]
    v = float(value)
    ok = math.isfinite(v) and (v >= lo if lo_inc else v > lo) and (v <= hi if hi_inc else v < hi)
    if not ok:
        lo_s = "[" if lo_inc else "("
        hi_s = "]" if hi_inc else ")"
        raise InputError(
            f"{path}: key {key!r} = {value!r} is not physical for the {what}; "
            f"give a value in {lo_s}{lo:g}, {hi:g}{hi_s}"
        )
    return v


def vehicle_from_dict(data: dict[str, Any], source: str | Path = "<dict>") -> Vehicle:
    """Build and validate a :class:`Vehicle` from a mapping with the file's keys.

    Parameters
    ----------
    data : dict
        Keys as in ``config/vehicles/hmmwv.yaml``.
    source : str or Path
        Name used in error messages.

    Returns
    -------
    Vehicle

    Raises
    ------
    InputError
        Missing, unknown, non-numeric or non-physical parameter.
    """
    path = Path(source)
    if not isinstance(data, dict):
        raise InputError(f"{path}: a vehicle file must be a mapping of key: value, got {data!r}")
    unknown = sorted(str(k) for k in data if k not in _ALLOWED)
    if unknown:
        raise InputError(
            f"{path}: unknown key {unknown[0]!r} = {data[unknown[0]]!r}; "
            f"allowed keys: {', '.join(sorted(_ALLOWED))}"
        )
    missing = [k for k in _REQUIRED if k not in data or data[k] is None]
    if missing:
        raise InputError(
            f"{path}: key {missing[0]!r} is missing (value None); add it, see {DEFAULT_VEHICLE}"
        )
    for key in _TEXT:
        if key in data and (not isinstance(data[key], str) or not data[key].strip()):
            raise InputError(f"{path}: key {key!r} = {data[key]!r}; give a non-empty text")
    has_angle = data.get("max_wheel_angle_deg") is not None
    has_radius = data.get("min_turn_radius_m") is not None
    if has_angle == has_radius:
        raise InputError(
            f"{path}: key 'max_wheel_angle_deg' = {data.get('max_wheel_angle_deg')!r} and "
            f"'min_turn_radius_m' = {data.get('min_turn_radius_m')!r}; give exactly one of them"
        )
    num = {k: _number(path, k, v) for k, v in data.items() if k in _NUMERIC and v is not None}
    wheelbase = num["wheelbase_m"]
    if has_angle:
        delta = math.radians(num["max_wheel_angle_deg"])
        r_min = wheelbase / math.tan(delta)
    else:
        delta = math.nan
        r_min = num["min_turn_radius_m"]
    used = set(_REQUIRED) | {"max_wheel_angle_deg", "min_turn_radius_m"}
    extra = tuple(sorted((k, v) for k, v in num.items() if k not in used))
    return Vehicle(
        name=data["name"].strip(),
        v_max_mps=num["top_speed_kmh"] / 3.6,
        mass_kg=num["mass_kg"],
        power_w=num["engine_power_kw"] * 1000.0,
        driveline_efficiency=num["driveline_efficiency"],
        track_m=num["track_m"],
        wheelbase_m=wheelbase,
        max_wheel_angle_rad=delta,
        r_min_m=r_min,
        cg_height_m=num["cg_height_m"],
        grade_max=num["gradeability_pct"] / 100.0,
        side_slope_max=num["side_slope_max_pct"] / 100.0,
        extra=extra,
        source=str(path),
    )


def load_vehicle(path: str | Path | None = None) -> Vehicle:
    """Read and validate a vehicle profile.

    Parameters
    ----------
    path : str or Path, optional
        A YAML file, or the bare name of a shipped profile (``"hmmwv"``,
        ``"small_ugv"``). Defaults to :data:`DEFAULT_VEHICLE`.

    Returns
    -------
    Vehicle

    Raises
    ------
    InputError
        Unreadable file, invalid YAML, or any invalid parameter (the message names the file,
        the key and the value).
    """
    if path is None:
        path = DEFAULT_VEHICLE
    path = Path(path)
    if not path.suffix and not path.exists() and (VEHICLE_DIR / f"{path}.yaml").exists():
        path = VEHICLE_DIR / f"{path}.yaml"
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{path}: cannot read vehicle file ({exc.strerror})") from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise InputError(f"{path}: invalid YAML ({str(exc).splitlines()[0]})") from exc
    return vehicle_from_dict(data, path)
