"""Speed maneuver function: hand-checked cases TC1–TC7, the properties of
docs/models/speed.md (Properties), the kernels' contracts (vehicle files: test_vehicle.py,
soil tables: test_soils.py)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import HMMWV, SOILS

from ugvplan.models.mobility import (
    CONVENTIONS,
    FIRST_NOGO,
    LIMIT_CODES,
    LIMIT_NAMES,
    ModelParams,
    half_link_times,
    half_segment_speed,
    maneuver_times,
)
from ugvplan.models.vehicle import load_vehicle

REL = 1e-4


# parameter overrides that expose one limit of docs/models/speed.md, Speed limits, at a time
NO_STOP = {"d_stop_m": 1e9}
NO_TOP = {"v_max_mps": 1e9}


def soil(cls: str, state: str) -> tuple[float, float]:
    i = SOILS.code(cls)
    return float(SOILS.mu[state][i]), float(SOILS.fr[state][i])


def half(grade, cls, state, vehicle=HMMWV, params=None, **kw):
    mu, fr = soil(cls, state)
    v, c = half_segment_speed(grade, mu, fr, vehicle, params, **kw)
    return float(v), LIMIT_NAMES[int(c)]


def slip(grade, cls, state):
    """s from v_trac = min(v_max, v_P)·(1 − s) with the stopping limit switched off."""
    v, lim = half(grade, cls, state, params=ModelParams(**NO_STOP))
    assert lim in ("TOP_SPEED", "POWER")
    return 1.0 - v / min(HMMWV.v_max_mps, v_power(grade, cls, state))


def v_power(grade, cls, state):
    """v_P alone: no slip, no top speed, no stopping limit."""
    v, lim = half(grade, cls, state, params=ModelParams(slip_model="none", **NO_STOP, **NO_TOP))
    assert lim == "POWER"
    return v


def v_stop(grade, cls, state):
    """v_stop alone (top speed and slip off; v_P must be larger)."""
    v, lim = half(grade, cls, state, params=ModelParams(slip_model="none", **NO_TOP))
    assert lim == "BRAKING"
    return v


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


# --- pivot turns and codes ------------------------------------------------------------------


def test_zero_radius_turn_is_nogo_even_without_r_min():
    """β = 180° gives R = 0, hence v_turn = 0: that is NO-GO, never a passable speed of 0."""
    ugv = load_vehicle("small_ugv")
    assert ugv.r_min_m == 0.0
    v, c = half_segment_speed(0.0, 0.65, 0.04, ugv, beta_deg=180.0)
    assert float(v) == 0.0 and LIMIT_NAMES[int(c)] == "NOGO_TURN_KINEMATIC"
    v, c = half_segment_speed(0.0, 0.65, 0.04, ugv, beta_deg=60.0, tangent_m=0.0)
    assert float(v) == 0.0 and LIMIT_NAMES[int(c)] == "NOGO_TURN_KINEMATIC"
    # through the maneuver kernel: inf time must carry a NO-GO code
    x = np.array([-30.0, 0.0, -30.0])
    t, c = maneuver_times(
        [0], [1], [1], [180.0], [0, 1], [1, 2], [30.0, 30.0], x, np.zeros(3), np.zeros(3),
        np.zeros(3), np.zeros(3), np.full(3, SOILS.code("ML")), SOILS, ugv,
    )  # fmt: skip
    assert np.isinf(t).all() and (c == LIMIT_CODES["NOGO_TURN_KINEMATIC"]).all()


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
    assert slip(0.20, "CL", "wet") == pytest.approx(0.327565, rel=REL)
    assert v_power(0.20, "CL", "wet") == pytest.approx(12.328, rel=REL)


@pytest.mark.parametrize("grade", [0.0, -0.1, -0.3, -0.5, -0.6, -0.7])
@pytest.mark.parametrize("cls", ["O", "PT"])
def test_tc3e_soil_nogo_on_every_descent(cls, grade):
    assert half(grade, cls, "wet") == (0.0, "NOGO_SOIL")


def test_nogo_precedence_slip_before_side_slide():
    """Slip ≥ 1 (NOGO_TRACTION) outranks NOGO_SIDE_SLIDE when both hold (precedence:
    docs/models/speed.md, NO-GO rules)."""
    mu, fr, g = 0.5, 0.04, 0.4598  # D/μ = 0.9996 → s = 1.04; μ_lat = 0.0141 < Σ = 0.02
    assert -math.log(1 - (g + fr) / mu) / 7.5 > 1
    v, c = half_segment_speed(g, mu, fr, HMMWV, side=0.02)
    assert float(v) == 0.0 and LIMIT_NAMES[int(c)] == "NOGO_TRACTION"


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


def test_tc_intermediate_values():
    """The remaining numbers of TC1–TC7 (slip, v_P, v_stop, a_b, radii, half times)."""
    # TC1
    assert slip(0.0, "ML", "dry") == pytest.approx(0.008468, rel=REL)
    assert v_power(0.0, "ML", "dry") == pytest.approx(96.71, rel=REL)
    vs = v_stop(0.0, "ML", "dry")
    assert vs == pytest.approx(20.153, rel=REL)
    assert vs**2 / (2 * 30.0) == pytest.approx(6.7689, rel=REL)  # a_b
    # TC2
    assert slip(0.20, "ML", "dry") == pytest.approx(0.061442, rel=REL)
    assert v_power(0.20, "ML", "dry") == pytest.approx(16.437, rel=REL)
    t, _ = one_maneuver(0.0, 0.20, 0.0, "ML")
    assert t[0] - 15 / 13.7713 == pytest.approx(1.17349, rel=REL)
    assert v_power(0.50, "G", "dry") == pytest.approx(8.1602, rel=REL)
    assert slip(0.50, "G", "dry") == pytest.approx(0.286458, rel=REL)
    # TC4: μ_lat, a_slide/g, a_roll/g and R from v² = a·g·R
    r120 = 15 / math.tan(math.radians(60))
    assert r120 == pytest.approx(8.66025, rel=REL)
    v, _ = half(0.0, "ML", "dry", beta_deg=120.0)
    assert v**2 / (9.81 * r120) == pytest.approx(0.648768, rel=REL)
    v, _ = half(0.0, "ML", "dry", beta_deg=120.0, side=0.282843)
    assert v**2 / (9.81 * r120) == pytest.approx(0.309189, rel=REL)
    v, lim = half(0.0, "ML", "dry", beta_deg=120.0, side=0.282843,
                  params=ModelParams(k_lat=100.0))  # fmt: skip
    assert lim == "TURN_ROLLOVER" and v**2 / (9.81 * r120) == pytest.approx(0.692352, rel=REL)
    # TC5: straight CH wet, radii from a capped lateral acceleration
    assert slip(0.0, "CH", "wet") == pytest.approx(0.136220, rel=REL)
    assert half(0.0, "CH", "wet")[0] == pytest.approx(11.9969, rel=REL)
    cap = ModelParams(a_cap_g=0.05)
    pivot = dataclasses.replace(HMMWV, r_min_m=0.0)
    for beta, radius in ((60.0, 25.98076), (140.0, 5.45955), (145.0, 4.72948), (146.0, 4.58596)):
        v, lim = half(0.0, "CH", "wet", vehicle=pivot, params=cap, beta_deg=beta)
        assert lim == "TURN_CAP" and v**2 / (0.05 * 9.81) == pytest.approx(radius, rel=REL)
    assert 4.58596 < HMMWV.r_min_m < 4.72948
    # TC6: a_b and half times through the maneuver kernel
    assert v_stop(-0.40, "CL", "wet") ** 2 / 60 == pytest.approx(0.637585, rel=REL)
    assert v_stop(-0.40, "ML", "dry") ** 2 / 60 == pytest.approx(2.641423, rel=REL)
    t, c = one_maneuver(-0.40, -0.40, 0.0, "CL")
    assert t[1] == pytest.approx(2 * 2.61201, rel=REL) and c[1] == "BRAKING"
    t, c = one_maneuver(-0.40, -0.40, 0.0, "ML")
    assert t[0] == pytest.approx(2 * 1.28329, rel=REL) and c[0] == "BRAKING"
    # TC7 halves
    v_in, lim_in = half(0.0, "ML", "dry", beta_deg=60.0)
    assert v_in == pytest.approx(12.8589, rel=REL) and lim_in == "TURN_SLIDE"
    assert 15 / v_in == pytest.approx(1.16650, rel=REL)
    assert slip(0.10, "ML", "dry") == pytest.approx(0.032342, rel=REL)
    assert half(0.10, "ML", "dry")[0] == pytest.approx(13.4397, rel=REL)
    v_out, _ = half(0.10, "ML", "dry", beta_deg=60.0)
    assert v_out == pytest.approx(12.7192, rel=REL)
    assert v_out**2 / (9.81 * 25.98076) == pytest.approx(0.634744, rel=REL)
    assert 15 * math.sqrt(1.01) / v_out == pytest.approx(1.18520, rel=REL)


def test_ring2_half_lengths_and_tangent_from_shorter_link():
    """Ring-2 halves are √3·30/2 = 25.98 m; T_t = τ·min(ℓ_in, ℓ_out)/2 = 15 m (TC5 speed)."""
    l2 = 30.0 * math.sqrt(3.0)
    b = math.radians(60.0)
    x = np.array([-l2, 0.0, 30.0 * math.cos(b)])
    y = np.array([0.0, 0.0, 30.0 * math.sin(b)])
    args = ([0, 1], [1, 2], [l2, 30.0], x, y, np.zeros(3), np.zeros(3), np.zeros(3))
    code = np.full(3, SOILS.code("CH"))
    t, c = maneuver_times([0], [1], [1], [60.0], *args, code, SOILS, HMMWV)
    assert t[1, 0] == pytest.approx((l2 / 2 + 15.0) / 6.9971, rel=REL)
    assert c[1, 0] == LIMIT_CODES["TURN_SLIDE"]
    dep, arr, _, _ = half_link_times(*args, np.full(3, SOILS.code("ML")), SOILS, HMMWV)
    assert dep[0, 0] == pytest.approx(25.98076 / 13.7713, rel=REL)
    assert arr[0, 1] == pytest.approx(15.0 / 13.7713, rel=REL)


def test_side_slope_is_rotation_invariant():
    """Σ = |g_x u_y − g_y u_x|: rotating links and gradient together changes nothing."""
    b = math.radians(30.0)
    base = np.array([[-30.0, 0.0], [0.0, 0.0], [30 * math.cos(b), 30 * math.sin(b)]])
    grad = np.array([0.05, 0.25])
    z = np.array([-30 * 0.02, 0.0, 30 * 0.08])
    want = None
    for phi in np.radians([0.0, 37.0, 90.0, 200.0, 311.0]):
        rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
        xy = base @ rot.T
        g = rot @ grad
        t, _c = maneuver_times(
            [0], [1], [1], [30.0], [0, 1], [1, 2], [30.0, 30.0], xy[:, 0], xy[:, 1], z,
            np.full(3, g[0]), np.full(3, g[1]), np.full(3, SOILS.code("ML")), SOILS, HMMWV,
        )  # fmt: skip
        want = t if want is None else want
        np.testing.assert_allclose(t, want, rtol=1e-12)
    # and the value: in-half along +x sees Σ = |g_y| = 0.25, out-half at 30° sees
    # |0.05 sin 30° − 0.25 cos 30°|
    s_out = abs(0.05 * math.sin(b) - 0.25 * math.cos(b))
    v_in, _ = half(0.02, "ML", "dry", side=0.25, beta_deg=30.0)
    v_out, _ = half(0.08, "ML", "dry", side=s_out, beta_deg=30.0)
    expect = 15 * math.sqrt(1 + 0.02**2) / v_in + 15 * math.sqrt(1 + 0.08**2) / v_out
    assert want[0] == pytest.approx(expect, rel=1e-12)


@pytest.mark.parametrize("vehicle", ["hmmwv", "small_ugv"])
@pytest.mark.parametrize("convention", CONVENTIONS)
def test_kernels_contract_fuzz(vehicle, convention):
    """Random geometry, soils, NaN/inf z, β up to 180°: inf ⇔ NO-GO code, no NaN, t > 0."""
    veh = load_vehicle(vehicle)
    params = ModelParams(convention=convention)
    rng = np.random.default_rng(21)
    n = 3000
    x = np.zeros(3 * n)
    y = np.zeros(3 * n)
    z = rng.normal(0, 8, 3 * n)
    z[rng.random(3 * n) < 0.03] = np.nan
    z[rng.random(3 * n) < 0.01] = np.inf
    beta = rng.choice([0.0, 30.0, 60.0, 90.0, 120.0, 150.0, 170.0, 179.9, 180.0], n)
    ring = rng.choice([1.0, math.sqrt(3.0)], (n, 2)) * 30.0
    for m in range(n):
        h = rng.uniform(0, 2 * math.pi)
        x[3 * m] = -ring[m, 0] * math.cos(h)
        y[3 * m] = -ring[m, 0] * math.sin(h)
        b = h + math.radians(beta[m]) * rng.choice([-1, 1])
        x[3 * m + 2] = ring[m, 1] * math.cos(b)
        y[3 * m + 2] = ring[m, 1] * math.sin(b)
    j = 3 * np.arange(n) + 1
    lf = np.stack([j - 1, j], 1).ravel()
    lt = np.stack([j, j + 1], 1).ravel()
    ll = ring.ravel()
    soil_code = rng.integers(-1, len(SOILS.classes), 3 * n)
    gx = rng.normal(0, 0.2, 3 * n)
    gy = rng.normal(0, 0.2, 3 * n)
    t, c = maneuver_times(
        2 * np.arange(n), 2 * np.arange(n) + 1, j, beta, lf, lt, ll, x, y, z, gx, gy,
        soil_code, SOILS, veh, params,
    )  # fmt: skip
    dep, arr, dep_c, arr_c = half_link_times(
        lf, lt, ll, x, y, z, gx, gy, soil_code, SOILS, veh, params
    )
    for tt, cc in ((t, c), (dep, dep_c), (arr, arr_c)):
        assert not np.isnan(tt).any()
        assert (np.isinf(tt) == (cc >= FIRST_NOGO)).all()
        assert (tt[np.isfinite(tt)] >= 0).all()
    assert np.isfinite(t).mean() > 0.05 and np.isinf(t).mean() > 0.05
    # non-finite z at the crossed cell or a link end → NOGO_MISSING_DATA
    # (exit_link does not use the entry link's grade)
    bad = ~np.isfinite(z)
    hit = bad[j] | bad[j + 1] | (bad[j - 1] & (convention == "cell_crossing"))
    assert hit.any() and (c[:, hit] == LIMIT_CODES["NOGO_MISSING_DATA"]).all()
    hit = bad[lf] | bad[lt]
    missing = LIMIT_CODES["NOGO_MISSING_DATA"]
    assert (dep_c[:, hit] == missing).all()
    if convention == "cell_crossing":
        assert (arr_c[:, hit] == missing).all()


@pytest.mark.parametrize("convention", CONVENTIONS)
def test_half_link_kernel_combines_codes_as_the_maneuver_kernel(convention):
    """A straight maneuver i→j→k is its two terminal half-links: under cell_crossing the
    arrival into j plus the departure from j, under exit_link the departure's whole link
    j→k. Cells with different codes (NO-GO soils, missing data, steep side slopes, ring-2
    flanks) must give the same times and codes through both kernels."""
    params = ModelParams(convention=convention)
    rng = np.random.default_rng(8)
    n = 4000
    ring = rng.choice([1.0, math.sqrt(3.0)], (n, 2)) * 30.0
    heading = rng.uniform(0, 2 * math.pi, n)
    ux, uy = np.cos(heading), np.sin(heading)
    x = np.zeros((n, 5))  # cells i, j, k and the two flanks of j→k
    y = np.zeros((n, 5))
    x[:, 0], y[:, 0] = -ring[:, 0] * ux, -ring[:, 0] * uy
    x[:, 2], y[:, 2] = ring[:, 1] * ux, ring[:, 1] * uy
    z = rng.normal(0, 3, (n, 5))
    z[rng.random((n, 5)) < 0.03] = np.nan
    soil_code = rng.choice([SOILS.code(c) for c in ("ML", "CH", "S", "W", "O")], (n, 5))
    soil_code[rng.random((n, 5)) < 0.03] = -1
    gx, gy = rng.normal(0, 0.2, (2, n, 5))
    base = 5 * np.arange(n)
    flanks = np.full((n, 2, 2), -1)
    has = ring[:, 1] > 30.0
    flanks[has, 1, 0] = base[has] + 3
    flanks[has, 1, 1] = base[has] + 4
    lf = np.stack([base, base + 1], 1).ravel()
    lt = np.stack([base + 1, base + 2], 1).ravel()
    cells = (x.ravel(), y.ravel(), z.ravel(), gx.ravel(), gy.ravel(), soil_code.ravel())
    links = (lf, lt, ring.ravel())
    a, b = 2 * np.arange(n), 2 * np.arange(n) + 1
    t, c = maneuver_times(
        a, b, base + 1, np.zeros(n), *links, *cells, SOILS, HMMWV, params,
        link_flanks=flanks.reshape(-1, 2),
    )  # fmt: skip
    dep, arr, dep_c, arr_c = half_link_times(
        *links, *cells, SOILS, HMMWV, params, link_flanks=flanks.reshape(-1, 2)
    )
    if convention == "exit_link":
        np.testing.assert_array_equal(t, dep[:, b])
        np.testing.assert_array_equal(c, dep_c[:, b])
    else:
        np.testing.assert_array_equal(t, arr[:, a] + dep[:, b])
        k1, k2 = arr_c[:, a], dep_c[:, b]
        nogo1, nogo2 = k1 >= FIRST_NOGO, k2 >= FIRST_NOGO
        worse = np.where(nogo1 & nogo2, np.minimum(k1, k2), np.where(nogo1, k1, k2))
        np.testing.assert_array_equal(c[nogo1 | nogo2], worse[nogo1 | nogo2])
        passable = ~(nogo1 | nogo2)
        assert ((c == k1) | (c == k2))[passable].all()
    # j and k both NO-GO, j's code after k's: the earlier code wins, not the first cell's
    _, _, in_j, in_k = half_link_times(*links, *cells, SOILS, HMMWV)  # ring 1: one cell each
    j, k = in_j[:, b], in_k[:, b]
    both = (j >= FIRST_NOGO) & (k > FIRST_NOGO) & (j > k) & ~has
    assert both.sum() > 20
    if convention == "exit_link":
        np.testing.assert_array_equal(dep_c[:, b][both], k[both])
    assert np.isinf(t).mean() > 0.1 and np.isfinite(t).mean() > 0.1


def test_exit_link_departure_takes_the_earlier_nogo_code():
    """j: side slope 0.45 (NOGO_SIDE_SLOPE), k: water (NOGO_SOIL, earlier in the
    precedence): the exit-link link j→k and its departure half-link are NOGO_SOIL."""
    x = np.array([-30.0, 0.0, 30.0])
    zeros = np.zeros(3)
    code = np.array([SOILS.code("ML"), SOILS.code("ML"), SOILS.code("W")])
    gy = np.array([0.0, 0.45, 0.0])
    args = ([0, 1], [1, 2], [30.0, 30.0], x, zeros, zeros, zeros, gy, code, SOILS, HMMWV)
    exit_link = ModelParams(convention="exit_link")
    t, c = maneuver_times([0], [1], [1], [0.0], *args, exit_link)
    dep, _, dep_c, _ = half_link_times(*args, exit_link)
    assert np.isinf(t).all() and np.isinf(dep[:, 1]).all()
    assert (c[:, 0] == LIMIT_CODES["NOGO_SOIL"]).all()
    assert (dep_c[:, 1] == LIMIT_CODES["NOGO_SOIL"]).all()
    _, _, cc_dep, cc_arr = half_link_times(*args)  # cell_crossing: each half its own cell
    assert (cc_dep[:, 1] == LIMIT_CODES["NOGO_SIDE_SLOPE"]).all()
    assert (cc_arr[:, 1] == LIMIT_CODES["NOGO_SOIL"]).all()


def test_conventions_agree_straight_uniform():
    a, _ = one_maneuver(0.05, 0.05, 0.0, "SF")
    b, _ = one_maneuver(0.05, 0.05, 0.0, "SF", params=ModelParams(convention="exit_link"))
    np.testing.assert_allclose(a, b, rtol=1e-12)


# --- docs/models/speed.md, Properties -------------------------------------------------------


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


# docs/models/speed.md, Soil table: km/h at uphill 0..60 % and downhill 10..60 % (0 = NO-GO)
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
