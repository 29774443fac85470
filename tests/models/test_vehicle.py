"""Vehicle profiles (ugvplan.models.vehicle): the HMMWV's derived values, the second profile, bad
vehicle files."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import HMMWV

from ugvplan.errors import InputError
from ugvplan.models.mobility import LIMIT_NAMES, half_segment_speed
from ugvplan.models.vehicle import DEFAULT_VEHICLE, load_vehicle

REL = 1e-4


def test_hmmwv_defaults_match_spec():
    assert HMMWV.mass_kg == 2359
    assert HMMWV.wheel_power_w == pytest.approx(89520)
    assert HMMWV.weight_n == pytest.approx(23141.79)
    assert HMMWV.v_max_mps == pytest.approx(13.8889, rel=REL)
    assert HMMWV.r_min_m == pytest.approx(4.64942, rel=REL)
    assert HMMWV.ssf == pytest.approx(1.212667, rel=REL)
    assert (HMMWV.grade_max, HMMWV.side_slope_max) == (0.60, 0.40)


def test_second_profile_loads():
    ugv = load_vehicle("small_ugv")
    assert ugv.v_max_mps == pytest.approx(5.0)
    v, c = half_segment_speed(0.0, 0.65, 0.04, ugv)
    assert 0 < float(v) <= ugv.v_max_mps
    # skid steer: no kinematic turn limit short of 180°
    v, c = half_segment_speed(0.0, 0.65, 0.04, ugv, beta_deg=179.0)
    assert LIMIT_NAMES[int(c)] == "TURN_SLIDE" and float(v) > 0


def _write_vehicle(tmp_path: Path, replace: dict | None = None, drop: str | None = None) -> Path:
    lines = []
    for line in DEFAULT_VEHICLE.read_text().splitlines():
        key = line.split(":", 1)[0].strip()
        if drop and key == drop:
            continue
        if replace and key in replace:
            line = f"{key}: {replace[key]}"
        lines.append(line)
    path = tmp_path / "vehicle.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize(
    ("replace", "drop", "key", "value"),
    [
        (None, "mass_kg", "mass_kg", "None"),
        (None, "track_m", "track_m", "None"),
        ({"mass_kg": "-2359"}, None, "mass_kg", "-2359"),
        ({"mass_kg": "0"}, None, "mass_kg", "0"),
        ({"max_wheel_angle_deg": "90"}, None, "max_wheel_angle_deg", "90"),
        ({"max_wheel_angle_deg": "120"}, None, "max_wheel_angle_deg", "120"),
        ({"driveline_efficiency": "1.5"}, None, "driveline_efficiency", "1.5"),
        ({"top_speed_kmh": "fast"}, None, "top_speed_kmh", "fast"),
        ({"cg_height_m": "true"}, None, "cg_height_m", "True"),
        ({"cg_height_m": ".nan"}, None, "cg_height_m", "nan"),
    ],
)
def test_bad_vehicle_file(tmp_path, replace, drop, key, value):
    path = _write_vehicle(tmp_path, replace, drop)
    with pytest.raises(InputError) as err:
        load_vehicle(path)
    msg = str(err.value)
    assert str(path) in msg and key in msg and value in msg
    assert "\n" not in msg


def test_unknown_vehicle_key(tmp_path):
    path = tmp_path / "v.yaml"
    path.write_text(DEFAULT_VEHICLE.read_text() + "masss_kg: 12\n")
    with pytest.raises(InputError, match=r"v\.yaml.*'masss_kg' = 12"):
        load_vehicle(path)


def test_vehicle_angle_and_radius_exclusive(tmp_path):
    path = tmp_path / "v.yaml"
    path.write_text(DEFAULT_VEHICLE.read_text() + "min_turn_radius_m: 5\n")
    with pytest.raises(InputError, match="exactly one"):
        load_vehicle(path)


def test_vehicle_not_a_mapping_and_missing_file(tmp_path):
    path = tmp_path / "v.yaml"
    path.write_text("- 1\n- 2\n")
    with pytest.raises(InputError, match="mapping"):
        load_vehicle(path)
    with pytest.raises(InputError, match="cannot read"):
        load_vehicle(tmp_path / "nope.yaml")
