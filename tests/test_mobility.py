"""Speed maneuver function: the spec's test cases TC1–TC7, the §1.6 properties, bad input."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from ugvplan.errors import InputError
from ugvplan.mobility import (
    FIRST_NOGO,
    LIMIT_CODES,
    LIMIT_NAMES,
    ModelParams,
    half_segment_speed,
    maneuver_times,
)
from ugvplan.soils import load_soil_table
from ugvplan.vehicle import DEFAULT_VEHICLE, load_vehicle

REL = 1e-4
SOILS = load_soil_table()
HMMWV = load_vehicle()


def soil(cls: str, state: str) -> tuple[float, float]:
    i = SOILS.code(cls)
    return float(SOILS.mu[state][i]), float(SOILS.fr[state][i])


def half(grade, cls, state, **kw):
    mu, fr = soil(cls, state)
    v, c = half_segment_speed(grade, mu, fr, HMMWV, **kw)
    return float(v), LIMIT_NAMES[int(c)]


def one_maneuver(g_in, g_out, beta_deg, cls, grad=(0.0, 0.0), params=None, length=30.0):
    """Times (dry, wet) and codes of a single maneuver i→j→k with the given geometry."""
    b = math.radians(beta_deg)
    x = np.array([-length, 0.0, length * math.cos(b)])
    y = np.array([0.0, 0.0, length * math.sin(b)])
    z = np.array([-length * g_in, 0.0, length * g_out])
    code = np.full(3, SOILS.code(cls))
    t, c = maneuver_times(
        [0], [1], [1], [beta_deg], [0, 1], [1, 2], [length, length],
        x, y, z, np.full(3, grad[0]), np.full(3, grad[1]), code, SOILS, HMMWV, params,
    )  # fmt: skip
    return t[:, 0], [LIMIT_NAMES[k] for k in c[:, 0]]


# --- the vehicle ----------------------------------------------------------------------------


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
    # skid steer: no kinematic turn limit even at 180°
    v, c = half_segment_speed(0.0, 0.65, 0.04, ugv, beta_deg=180.0)
    assert LIMIT_NAMES[int(c)] != "NOGO_TURN_KINEMATIC"


def test_limit_names():
    assert LIMIT_NAMES[0] == "TOP_SPEED" and LIMIT_NAMES[1] == "POWER"
    assert all(n.startswith("NOGO_") for n in LIMIT_NAMES[FIRST_NOGO:])
    assert len(LIMIT_NAMES) < 128  # int8 codes
    assert LIMIT_CODES["NOGO_GRADE"] == LIMIT_NAMES.index("NOGO_GRADE")


# --- TC1–TC7 --------------------------------------------------------------------------------


def test_tc1_flat_straight():
    v, lim = half(0.0, "ML", "dry")
    assert v == pytest.approx(13.7713, rel=REL) and lim == "TOP_SPEED"
    t, c = one_maneuver(0.0, 0.0, 0.0, "ML")
    assert t[0] == pytest.approx(2.17845, rel=REL) and c[0] == "TOP_SPEED"


def test_tc2_climbing():
    v, lim = half(0.20, "ML", "dry")
    assert v == pytest.approx(13.0355, rel=REL) and lim == "TOP_SPEED"
    assert 15 * math.sqrt(1.04) / v == pytest.approx(1.17349, rel=REL)
    v, lim = half(0.50, "G", "dry")
    assert v == pytest.approx(5.8227, rel=REL) and lim == "POWER"


@pytest.mark.parametrize(
    ("grade", "cls", "state", "reason"),
    [
        (0.25, "CL", "wet", "NOGO_TRACTION"),
        (0.65, "ML", "dry", "NOGO_GRADE"),
        (0.65, "R", "dry", "NOGO_GRADE"),
        (0.60, "G", "dry", "NOGO_TRACTION"),
        (-0.50, "CH", "wet", "NOGO_HOLD"),
        (0.0, "O", "wet", "NOGO_SOIL"),
        (-0.3, "O", "wet", "NOGO_SOIL"),
        (-0.65, "ML", "dry", "NOGO_GRADE"),
    ],
)
def test_tc3_nogo(grade, cls, state, reason):
    v, lim = half(grade, cls, state)
    assert v == 0.0 and lim == reason


def test_tc3_passable_counterparts():
    v, _ = half(0.20, "CL", "wet")
    assert v == pytest.approx(8.2897, rel=REL)


def test_tc3f_side_slope_from_cell_gradient():
    # |g| = 0.45 with 0.10 along the link → Σ = 0.43875 > 0.40
    t, c = one_maneuver(0.10, 0.10, 0.0, "ML", grad=(0.10, math.sqrt(0.45**2 - 0.01)))
    assert np.isinf(t).all() and c == ["NOGO_SIDE_SLOPE"] * 2
    t, c = one_maneuver(0.10, 0.10, 0.0, "ML", grad=(0.10, math.sqrt(0.30**2 - 0.01)))
    assert np.isfinite(t[0])
    v, _ = half(0.10, "ML", "dry", side=0.282843)
    assert 30 * math.sqrt(1.01) / t[0] == pytest.approx(v, rel=REL)


def test_tc3g_water_both_states():
    t, c = one_maneuver(0.0, 0.0, 0.0, "W")
    assert np.isinf(t).all() and c == ["NOGO_SOIL", "NOGO_SOIL"]


def test_tc4_turn_120():
    v, lim = half(0.0, "ML", "dry", beta_deg=120.0, tangent_m=15.0)
    assert v == pytest.approx(7.4241, rel=REL) and lim == "TURN_SLIDE"
    t, c = one_maneuver(0.0, 0.0, 120.0, "ML")
    assert t[0] == pytest.approx(4.04089, rel=REL) and c[0] == "TURN_SLIDE"
    v, _ = half(0.0, "ML", "dry", beta_deg=120.0, side=0.282843)
    assert v == pytest.approx(5.1252, rel=REL)


def test_tc5_turns_ch_wet_and_kinematic_limit():
    v, lim = half(0.0, "CH", "wet", beta_deg=60.0)
    assert v == pytest.approx(6.9971, rel=REL) and lim == "TURN_SLIDE"
    t, c = one_maneuver(0.0, 0.0, 60.0, "CH")
    assert t[1] == pytest.approx(4.28750, rel=REL) and c[1] == "TURN_SLIDE"
    for beta, want in ((90.0, 5.3166), (140.0, 3.2075)):
        assert half(0.0, "CH", "wet", beta_deg=beta)[0] == pytest.approx(want, rel=REL)
    assert half(0.0, "CH", "wet", beta_deg=145.0)[0] > 0
    for beta in (146.0, 150.0, 180.0):
        assert half(0.0, "CH", "wet", beta_deg=beta) == (0.0, "NOGO_TURN_KINEMATIC")


def test_tc6_descent_braking():
    v, lim = half(-0.40, "CL", "wet")
    assert v == pytest.approx(6.1851, rel=REL) and lim == "BRAKING"
    assert 15 * math.sqrt(1.16) / v == pytest.approx(2.61201, rel=REL)
    v, lim = half(-0.40, "ML", "dry")
    assert v == pytest.approx(12.5891, rel=REL) and lim == "BRAKING"


def test_tc7_composed_and_exit_link():
    t, c = one_maneuver(0.0, 0.10, 60.0, "ML")
    assert t[0] == pytest.approx(2.35171, rel=REL) and c[0] == "TURN_SLIDE"
    t, _ = one_maneuver(0.0, 0.10, 60.0, "ML", params=ModelParams(convention="exit_link"))
    assert t[0] == pytest.approx(2.37040, rel=REL)


def test_conventions_agree_straight_uniform():
    a, _ = one_maneuver(0.05, 0.05, 0.0, "SF")
    b, _ = one_maneuver(0.05, 0.05, 0.0, "SF", params=ModelParams(convention="exit_link"))
    np.testing.assert_allclose(a, b, rtol=1e-12)


# --- §1.6 properties ------------------------------------------------------------------------


def test_speed_never_above_top_speed_and_no_nan():
    rng = np.random.default_rng(3)
    n = 20000
    g = rng.uniform(-0.8, 0.8, n)
    side = rng.uniform(0, 0.5, n)
    beta = rng.uniform(0, 180, n)
    mu = rng.uniform(0.05, 1.0, n)
    fr = rng.uniform(0.0, 0.3, n)
    v, c = half_segment_speed(g, mu, fr, HMMWV, side=side, beta_deg=beta)
    assert not np.isnan(v).any()
    passable = c < FIRST_NOGO
    assert (v[passable] > 0).all() and (v[passable] <= HMMWV.v_max_mps).all()
    assert (v[~passable] == 0).all()


def test_monotone_in_friction():
    rng = np.random.default_rng(4)
    g = rng.uniform(-0.7, 0.7, 400)[:, None]
    side = rng.uniform(0, 0.45, 400)[:, None]
    beta = rng.choice([0.0, 30.0, 60.0, 90.0, 120.0], 400)[:, None]
    mu = np.linspace(0.05, 1.0, 60)[None, :]
    v, _ = half_segment_speed(g, mu, 0.05, HMMWV, side=side, beta_deg=beta)
    assert (np.diff(v, axis=1) >= -1e-12).all()


@pytest.mark.parametrize("state", ["dry", "wet"])
def test_monotone_in_uphill_grade(state):
    grades = np.linspace(0.0, 0.7, 141)
    for cls in SOILS.classes:
        mu, fr = soil(cls, state)
        for beta in (0.0, 60.0, 90.0):
            v, c = half_segment_speed(grades, mu, fr, HMMWV, beta_deg=beta)
            assert (np.diff(v) <= 1e-12).all(), (cls, beta)
            nogo = c >= FIRST_NOGO
            if np.isfinite(mu):
                assert nogo[(grades > 0.60) | (grades + fr >= mu)].all()


def test_monotone_in_turn_angle_and_nogo_beyond_beta_star():
    beta_star = math.degrees(2 * math.atan(15.0 / HMMWV.r_min_m))
    assert beta_star == pytest.approx(145.56, abs=0.01)
    betas = np.linspace(0, 180, 721)
    for cls in ("ML", "S", "CH"):
        for state in ("dry", "wet"):
            mu, fr = soil(cls, state)
            v, c = half_segment_speed(0.1, mu, fr, HMMWV, side=0.1, beta_deg=betas)
            inside = betas <= beta_star - 1e-9
            assert (np.diff(v[inside]) <= 1e-12).all()
            assert (c[betas > beta_star + 1e-9] >= FIRST_NOGO).all()


def test_left_right_turns_equal():
    # mirror-symmetric geometry about the entry direction (gradient along the entry link)
    x = np.array([-30.0, 0.0, 15.0, 15.0])
    y = np.array([0.0, 0.0, 30 * math.sin(math.radians(60)), -30 * math.sin(math.radians(60))])
    z = np.array([-1.0, 0.0, 2.0, 2.0])
    t, c = maneuver_times(
        [0, 0], [1, 2], [1, 1], [60.0, 60.0], [0, 1, 1], [1, 2, 3], [30.0, 30.0, 30.0],
        x, y, z, np.full(4, 0.2), np.zeros(4), np.full(4, SOILS.code("ML")), SOILS, HMMWV,
    )  # fmt: skip
    np.testing.assert_array_equal(t[:, 0], t[:, 1])
    np.testing.assert_array_equal(c[:, 0], c[:, 1])


def test_reversal_is_asymmetric():
    fwd, _ = one_maneuver(0.3, 0.3, 0.0, "ML")
    rev, _ = one_maneuver(-0.3, -0.3, 0.0, "ML")
    assert fwd[0] != pytest.approx(rev[0], rel=1e-3)


def test_wet_not_faster_than_dry_except_clean_sand():
    rng = np.random.default_rng(5)
    g = rng.uniform(-0.7, 0.7, 3000)
    side = rng.uniform(0, 0.45, 3000)
    beta = rng.choice([0.0, 30.0, 60.0, 90.0], 3000)
    for cls in SOILS.classes:
        if cls in ("S", "W"):
            continue
        vd, _ = half_segment_speed(g, *soil(cls, "dry"), HMMWV, side=side, beta_deg=beta)
        vw, _ = half_segment_speed(g, *soil(cls, "wet"), HMMWV, side=side, beta_deg=beta)
        assert (vw <= vd + 1e-12).all(), cls


def test_admissible_time_bound_on_maneuvers():
    rng = np.random.default_rng(6)
    n = 2000
    g_in = rng.uniform(-0.6, 0.6, n)
    g_out = rng.uniform(-0.6, 0.6, n)
    beta = rng.choice([0.0, 30.0, 60.0, 90.0], n)
    for i in range(0, n, 400):  # a few hundred geometries, each a tiny graph
        t, _ = one_maneuver(g_in[i], g_out[i], beta[i], "SF")
        bound = 30.0 / HMMWV.v_max_mps
        assert ((t >= bound) | np.isinf(t)).all()


def test_model_params_validation():
    with pytest.raises(ValueError, match="convention"):
        ModelParams(convention="sideways")
    with pytest.raises(ValueError, match="bank_mode"):
        ModelParams(bank_mode="signed")


def test_params_overrides():
    mu, fr = soil("ML", "dry")
    v, c = half_segment_speed(0.55, mu, fr, HMMWV, ModelParams(grade_max=0.5))
    assert LIMIT_NAMES[int(c)] == "NOGO_GRADE"
    v, c = half_segment_speed(
        -0.55, mu, fr, HMMWV, ModelParams(grade_max=0.5, grade_limit_downhill=False)
    )
    assert float(v) > 0
    v, c = half_segment_speed(0.0, mu, fr, HMMWV, ModelParams(a_cap_g=0.3), beta_deg=90.0)
    assert LIMIT_NAMES[int(c)] == "TURN_CAP"
    assert float(v) == pytest.approx(math.sqrt(0.3 * 9.81 * 15.0), rel=1e-9)
    v0, _ = half_segment_speed(-0.3, mu, fr, HMMWV)
    v1, _ = half_segment_speed(-0.3, mu, fr, HMMWV, ModelParams(t_r_s=0.5))
    assert float(v1) < float(v0)
    v2, _ = half_segment_speed(0.3, mu, fr, HMMWV, ModelParams(slip_model="none"))
    assert float(v2) >= half(0.3, "ML", "dry")[0]


# --- bad input ------------------------------------------------------------------------------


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


def _soil_csv(tmp_path: Path, row: str) -> Path:
    path = tmp_path / "soils.csv"
    path.write_text("soil,mu_dry,fr_dry,mu_wet,fr_wet,nogo_dry,nogo_wet\n" + row + "\n")
    return path


def test_bad_soil_table_missing_wet_coefficient(tmp_path):
    path = _soil_csv(tmp_path, "ML,0.65,0.04,,0.13,false,false")
    with pytest.raises(InputError) as err:
        load_soil_table(path)
    msg = str(err.value)
    assert str(path) in msg and "'ML'" in msg and "mu_wet" in msg and "nan" in msg


def test_bad_soil_table_class_without_coefficients(tmp_path):
    path = _soil_csv(tmp_path, "XX,,,,,false,false")
    with pytest.raises(InputError, match=r"soils\.csv.*'XX'.*mu_dry"):
        load_soil_table(path)


def test_bad_soil_table_missing_column(tmp_path):
    path = tmp_path / "soils.csv"
    path.write_text("soil,mu_dry,fr_dry,nogo_dry,nogo_wet\nML,0.6,0.04,false,false\n")
    with pytest.raises(InputError, match=r"soils\.csv.*mu_wet"):
        load_soil_table(path)


def test_nogo_class_needs_no_coefficients(tmp_path):
    table = load_soil_table(_soil_csv(tmp_path, "W,,,,,true,true"))
    assert table.nogo["dry"][0] and table.nogo["wet"][0]


# §2 "consequences of the defaults": km/h at uphill 0..60 % and downhill 10..60 % (0 = NO-GO)
SPEC_TABLE = {
    ("ML", "dry"): (
        [49.6, 48.4, 46.9, 38.5, 29.0, 22.0, 11.3],
        [50.0, 50.0, 50.0, 45.3, 36.0, 24.3],
    ),
    ("ML", "wet"): ([46.2, 40.3, 0, 0, 0, 0, 0], [49.3, 41.5, 30.8, 14.6, 0, 0]),
    ("CL", "wet"): ([47.2, 43.4, 29.8, 0, 0, 0, 0], [49.6, 44.9, 35.2, 22.3, 0, 0]),
    ("CH", "wet"): ([43.2, 0, 0, 0, 0, 0, 0], [48.2, 39.6, 28.3, 8.4, 0, 0]),
    ("S", "dry"): ([47.2, 43.4, 29.8, 0, 0, 0, 0], [49.6, 44.9, 35.2, 22.3, 0, 0]),
    ("S", "wet"): ([48.7, 46.6, 43.5, 28.8, 0, 0, 0], [50.0, 49.7, 41.0, 30.3, 14.3, 0]),
    ("G", "dry"): ([49.7, 48.4, 46.8, 39.4, 29.0, 21.0, 0], [50.0, 50.0, 49.1, 40.4, 29.8, 14.0]),
}


@pytest.mark.parametrize(("cls", "state"), list(SPEC_TABLE))
def test_spec_section2_speed_table(cls, state):
    up, down = SPEC_TABLE[(cls, state)]
    mu, fr = soil(cls, state)
    v_up, _ = half_segment_speed(np.linspace(0, 0.6, 7), mu, fr, HMMWV)
    v_dn, _ = half_segment_speed(-np.linspace(0.1, 0.6, 6), mu, fr, HMMWV)
    np.testing.assert_allclose(v_up * 3.6, up, atol=0.051)
    np.testing.assert_allclose(v_dn * 3.6, down, atol=0.051)
