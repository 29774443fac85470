"""Per-member travel times on a hex graph and their partial aggregates per member batch."""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd
import pytest
from conftest import DATA

from ugvplan.errors import InputError
from ugvplan.io.raster import read_dem
from ugvplan.models.costs import write_costs, write_half_costs
from ugvplan.models.dem_error import MemberSettings
from ugvplan.models.mobility import FIRST_NOGO, LIMIT_CODES, ModelParams
from ugvplan.models.travel_times import (
    GraphArrays,
    TimeAccumulator,
    batch_partials,
    iter_maneuver_times,
    member_terrain,
    member_times,
    times_table,
    write_batch,
)
from ugvplan.terrain.grid import lattice_graph, square_lattice, tessellate

REL = 1e-4


def hills(x: np.ndarray, y: np.ndarray, seed: int = 0) -> np.ndarray:
    """Smooth random hills (grades up to ~70 %) plus 0.3 m i.i.d. noise."""
    rng = np.random.default_rng(seed)
    z = np.zeros_like(x)
    for _ in range(12):
        k = rng.uniform(2 * np.pi / 3000, 2 * np.pi / 300, 2)
        z += rng.uniform(2, 15) * np.sin(k[0] * x + rng.uniform(0, 6)) * np.cos(k[1] * y)
    return z + rng.normal(0, 0.3, x.size)


@pytest.fixture(scope="module")
def graph():
    g = lattice_graph(*square_lattice(720, 30.0), 30.0)
    rng = np.random.default_rng(0)
    g.cells["soil"] = rng.choice(["ML", "CL", "S", "G", "CH", "SF"], len(g.cells))
    z = hills(g.cells["x"].to_numpy(), g.cells["y"].to_numpy(), seed=1) * 0.3
    return g, z


def test_member_times_contract(graph, hmmwv, soils):
    g, z = graph
    times, half = member_times(g, z, hmmwv, soils)
    assert list(times.columns) == ["maneuver", "t_dry_s", "t_wet_s", "limit_dry", "limit_wet"]
    assert times["t_dry_s"].dtype == np.float32 and times["limit_dry"].dtype == np.int8
    for col, lcol in (("t_dry_s", "limit_dry"), ("t_wet_s", "limit_wet")):
        v = times[col].to_numpy()
        assert not np.isnan(v).any() and (v > 0).all()
        assert ((times[lcol].to_numpy() >= FIRST_NOGO) == np.isinf(v)).all()
    assert np.isfinite(times["t_dry_s"]).mean() > 0.5
    assert len(half) == len(g.links)
    assert not half.drop(columns="link").isna().any().any()


def test_admissible_lower_bound(graph, hmmwv, soils):
    """Passable ⇒ time ≥ horizontal distance / top speed (the heuristic stays admissible)."""
    g, z = graph
    times, half = member_times(g, z, hmmwv, soils)
    ll = g.links["length_m"].to_numpy()
    dist = 0.5 * (ll[g.maneuvers["in_link"]] + ll[g.maneuvers["out_link"]])
    slack = 1 - 1e-6  # float32 times
    for col in ("t_dry_s", "t_wet_s"):
        t = times[col].to_numpy(np.float64)
        ok = np.isfinite(t)
        assert (t[ok] >= dist[ok] / hmmwv.v_max_mps * slack).all()
    for col in ("t_depart_dry_s", "t_depart_wet_s", "t_arrive_dry_s", "t_arrive_wet_s"):
        t = half[col].to_numpy(np.float64)
        ok = np.isfinite(t)
        assert (t[ok] >= 0.5 * ll[ok] / hmmwv.v_max_mps * slack).all()


def test_same_elevations_same_bits(graph, hmmwv, soils):
    g, z = graph

    def run(seed):
        return member_times(g, z + np.random.default_rng(seed).normal(0, 0.3, z.size), hmmwv, soils)

    a, ah = run(7)
    b, bh = run(7)
    c, _ = run(8)
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    pd.testing.assert_frame_equal(ah, bh, check_exact=True)
    assert not a.equals(c)


def test_missing_elevation_is_nogo(graph, hmmwv, soils):
    g, z = graph
    zz = z.copy()
    j = 200
    zz[j] = np.nan
    times, half = member_times(g, zz, hmmwv, soils)
    code = LIMIT_CODES["NOGO_MISSING_DATA"]
    man, links = g.maneuvers, g.links
    via = man["via_cell"].to_numpy() == j
    assert np.isinf(times.loc[via, ["t_dry_s", "t_wet_s"]].to_numpy()).all()
    assert (times.loc[via, "limit_dry"] == code).all()
    ent = links["to_cell"].to_numpy()[man["out_link"]] == j
    assert (times.loc[ent, "limit_wet"] == code).all()
    assert np.isinf(half.loc[links["from_cell"] == j, "t_depart_dry_s"]).all()


def test_missing_soil_and_water_are_nogo(graph, hmmwv, soils):
    g, z = graph
    cells = g.cells.copy()
    cells["soil"] = cells["soil"].astype(object)
    cells.loc[50, "soil"] = None
    cells.loc[60, "soil"] = "W"
    g2 = type(g)(cells, g.links, g.maneuvers, g.crs, g.spacing)
    times, half = member_times(g2, z, hmmwv, soils)
    via = g.maneuvers["via_cell"].to_numpy()
    assert (times.loc[via == 50, "limit_wet"] == LIMIT_CODES["NOGO_MISSING_DATA"]).all()
    water = times.loc[via == 60, ["limit_dry", "limit_wet"]]
    assert (water == LIMIT_CODES["NOGO_SOIL"]).all().all()
    assert np.isinf(half.loc[g.links["to_cell"] == 60, "t_arrive_wet_s"]).all()


def test_straight_path_sum_on_flat_ground(hmmwv, soils):
    """depart + maneuvers + arrive = path length / speed (every piece counted once)."""
    g = lattice_graph(*square_lattice(300, 30.0), 30.0, soil="ML")
    times, half = member_times(g, np.zeros(len(g.cells)), hmmwv, soils)
    c = g.cells
    q0 = int(c["q"].min()) + 2
    column = c[c["q"] == q0].sort_values("r")["cell"].to_numpy()  # a straight line north
    lk = g.links.set_index(["from_cell", "to_cell"])["link"]
    legs = [lk[(a, b)] for a, b in itertools.pairwise(column)]
    mv = g.maneuvers.set_index(["in_link", "out_link"])["maneuver"]
    total = float(half.loc[legs[0], "t_depart_dry_s"] + half.loc[legs[-1], "t_arrive_dry_s"])
    total += sum(float(times.loc[mv[(a, b)], "t_dry_s"]) for a, b in itertools.pairwise(legs))
    assert total == pytest.approx((len(column) - 1) * 30.0 / 13.7713, rel=REL)


def test_ring2_link_is_as_slow_as_its_flanks_and_cut_by_a_nogo_flank(hmmwv, soils):
    """A ring-2 half runs a third of its length on the edge between two flanking cells: a
    NO-GO flank makes it impassable, a slower flank slows it, and terrain far away is
    unchanged."""
    g = lattice_graph(*square_lattice(300, 30.0), 30.0, soil="G")
    z = np.zeros(len(g.cells))
    base, _ = member_times(g, z, hmmwv, soils)
    links, man = g.links, g.maneuvers
    ring2 = links.index[links["ring"] == 2]
    link = int(ring2[len(ring2) // 2])
    fa = int(links.loc[link, "flank_a"])
    uses = ((man["in_link"] == link) | (man["out_link"] == link)) & (man["via_cell"] != fa)
    x, y = g.cells["x"].to_numpy(), g.cells["y"].to_numpy()
    far = np.hypot(x - x[fa], y - y[fa]) > 4 * 30.0
    away = far[man["via_cell"].to_numpy()]
    for soil in ("W", "CH"):
        cells = g.cells.copy()
        cells.loc[fa, "soil"] = soil
        t, h = member_times(type(g)(cells, links, man, g.crs, g.spacing), z, hmmwv, soils)
        hit = t.loc[uses, "t_wet_s"].to_numpy()
        if soil == "W":
            assert np.isinf(hit).all()
            assert (t.loc[uses, "limit_wet"] == LIMIT_CODES["NOGO_SOIL"]).all()
            assert np.isinf(h.loc[link, ["t_depart_dry_s", "t_arrive_dry_s"]].to_numpy()).all()
        else:
            # never faster; slower where the flank is slower than the turn-limited cell
            # piece (every straight crossing)
            ref = base.loc[uses, "t_wet_s"].to_numpy()
            straight = man.loc[uses, "turn_deg"].to_numpy() == 0
            assert np.isfinite(hit).all() and (hit >= ref).all()
            assert straight.any() and (hit[straight] > ref[straight] * (1 + 1e-3)).all()
        np.testing.assert_array_equal(t.loc[away, "t_wet_s"], base.loc[away, "t_wet_s"])


def test_exit_link_convention_runs(graph, hmmwv, soils):
    g, z = graph
    times, half = member_times(g, z, hmmwv, soils, ModelParams(convention="exit_link"))
    assert (half["t_arrive_dry_s"] == 0).all()
    assert not times.isna().any().any()


def test_bad_member_inputs(graph, hmmwv, soils):
    g, z = graph
    T = type(g)
    with pytest.raises(InputError, match="shape"):
        member_times(g, z[:-1], hmmwv, soils)
    bad = g.cells.copy()
    bad.loc[3, "soil"] = "XYZ"
    with pytest.raises(InputError, match="XYZ"):
        member_times(T(bad, g.links, g.maneuvers, g.crs, g.spacing), z, hmmwv, soils)
    m = g.maneuvers.drop(columns="via_cell")
    with pytest.raises(InputError, match="via_cell"):
        member_times(T(g.cells, g.links, m, g.crs, g.spacing), z, hmmwv, soils)
    m = g.maneuvers.copy()
    m.loc[5, "in_link"] = len(g.links)
    with pytest.raises(InputError, match="in_link"):
        member_times(T(g.cells, g.links, m, g.crs, g.spacing), z, hmmwv, soils)
    m = g.maneuvers.copy()
    m.loc[5, "via_cell"] = (m.loc[5, "via_cell"] + 1) % len(g.cells)
    with pytest.raises(InputError, match="via_cell must be"):
        member_times(T(g.cells, g.links, m, g.crs, g.spacing), z, hmmwv, soils)
    m = g.maneuvers.copy()
    m.loc[5, "turn_deg"] = np.nan
    with pytest.raises(InputError, match="turn_deg"):
        member_times(T(g.cells, g.links, m, g.crs, g.spacing), z, hmmwv, soils)


# --- partial aggregates ---------------------------------------------------------------


@pytest.fixture(scope="module")
def lidar():
    path = DATA / "mn_lidar_dem_1m.tif"
    g = tessellate(path, region=(429380, 5150580, 429530, 5150730), spacing=10.0, soil="GF")
    return read_dem(path), g, MemberSettings(0.30, 10.0, "exponential", 7)


def _aggregate(tmp_path, dem, g, settings, batches, hmmwv, soils, tag):
    parts, halves = [], []
    for b, members in enumerate(batches):
        bp = batch_partials(dem, g, members, settings, hmmwv, soils)
        p, h = tmp_path / f"{tag}_p{b}.parquet", tmp_path / f"{tag}_h{b}.parquet"
        write_batch(bp, p, h)
        parts.append(p)
        halves.append(h)
    write_costs(parts, tmp_path / f"{tag}_costs.parquet")
    write_half_costs(halves, tmp_path / f"{tag}_half.parquet")
    return (
        pd.read_parquet(tmp_path / f"{tag}_costs.parquet"),
        pd.read_parquet(tmp_path / f"{tag}_half.parquet"),
    )


def test_partials_are_bit_identical_whatever_the_batch_size(tmp_path, lidar, hmmwv, soils):
    dem, g, settings = lidar
    a, ah = _aggregate(tmp_path, dem, g, settings, [[0, 1, 2, 3, 4]], hmmwv, soils, "one")
    b, bh = _aggregate(tmp_path, dem, g, settings, [[0], [1, 2], [3, 4]], hmmwv, soils, "three")
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    pd.testing.assert_frame_equal(ah, bh, check_exact=True)
    # against the raw per-member times
    raw = times_table(dem, g, range(5), settings, hmmwv, soils)
    t = np.stack(
        [raw.loc[raw.member == k, c].to_numpy() for k in range(5) for c in ("t_dry_s", "t_wet_s")]
    )
    np.testing.assert_array_equal(a["C_s"].to_numpy(), t.min(0))
    n_inf = np.isinf(t).sum(0)
    np.testing.assert_array_equal(a["n_inf"].to_numpy(), n_inf)
    np.testing.assert_allclose(a["p_block"].to_numpy(), n_inf / 10, rtol=1e-6)
    passes = n_inf < 10
    fin = np.where(np.isfinite(t), t, -np.inf)
    np.testing.assert_allclose(
        a["D_s"].to_numpy()[passes], (fin.max(0) - t.min(0))[passes], rtol=1e-6, atol=1e-6
    )
    assert np.isposinf(a["D_s"].to_numpy()[~passes]).all()
    assert not a.isna().any().any() and not ah.isna().any().any()


def test_maneuver_times_folded_as_computed_equal_the_table_folded(lidar, hmmwv, soils):
    """The fused fold (no table of times) and the table of times folded in chunks give
    the same partials to the last bit, over several members."""
    dem, g, settings = lidar
    arrays = GraphArrays.from_graph(g, soils)
    fused = TimeAccumulator.empty(arrays.n_maneuvers)
    tabled = TimeAccumulator.empty(arrays.n_maneuvers)
    for k in range(3):
        z = settings.at_points(dem, k, arrays.x, arrays.y)
        terrain = member_terrain(arrays, z, hmmwv, soils)
        blocked = fused.add_maneuver_times(terrain, arrays)
        n_inf = 0
        for a, _b, t, code in iter_maneuver_times(terrain, arrays, chunk=997):
            tabled.add(t, code, offset=a, samples=t.shape[0] if a == 0 else 0)
            n_inf += int(np.isinf(t[0]).sum())
        assert blocked == n_inf > 0
    assert fused.n_samples == tabled.n_samples == 6
    for name in ("t_min", "t_max", "t_sum", "n_inf", "limit", "nogo"):
        np.testing.assert_array_equal(getattr(fused, name), getattr(tabled, name), err_msg=name)
    with pytest.raises(InputError, match="do not fold"):
        TimeAccumulator.empty(arrays.n_maneuvers - 1).add_maneuver_times(terrain, arrays)


def test_adding_members_adds_batches_only(tmp_path, lidar, hmmwv, soils):
    dem, g, settings = lidar
    one = batch_partials(dem, g, [0, 1], settings, hmmwv, soils)
    again = batch_partials(dem, g, [0, 1], settings, hmmwv, soils)
    np.testing.assert_array_equal(one.maneuvers.t_min, again.maneuvers.t_min)
    more = batch_partials(dem, g, [2, 3], settings, hmmwv, soils)
    assert not np.array_equal(one.maneuvers.t_min, more.maneuvers.t_min)


def test_accumulator_rules():
    """Per state (rows 2k dry, 2k + 1 wet): earliest sample wins ties; -inf max and inf min
    for no passable sample; NaN refused; samples come in (dry, wet) pairs."""
    acc = TimeAccumulator.empty(3)
    t = np.array([[1.0, np.inf, 2.0], [1.5, np.inf, 3.0], [1.0, 4.0, 2.0], [1.5, np.inf, 9.0]])
    code = np.array([[1, 8, 2], [3, 9, 4], [5, 6, 7], [0, 5, 1]], dtype=np.int8)
    acc.add(t, code)
    assert acc.limit.tolist() == [[1, 6, 2], [3, -1, 4]]
    assert acc.nogo.tolist() == [[-1, 8, -1], [-1, 9, -1]]
    assert acc.t_min[1, 1] == np.inf and acc.t_max[1, 1] == -np.inf
    assert acc.n_inf.tolist() == [[0, 1, 0], [0, 2, 0]]
    assert acc.t_sum.tolist() == [[2.0, 4.0, 4.0], [3.0, 0.0, 12.0]]
    later = TimeAccumulator.empty(3)
    later.add(np.array([[0.5, 4.0, 3.0], [2.0, 1.0, 1.0]]), np.full((2, 3), 5, dtype=np.int8))
    acc.merge(later)
    assert acc.t_min.tolist() == [[0.5, 4.0, 2.0], [1.5, 1.0, 1.0]]
    assert acc.limit.tolist() == [[5, 6, 2], [3, 5, 5]]
    assert acc.t_max.tolist() == [[1.0, 4.0, 3.0], [2.0, 1.0, 9.0]] and acc.n_samples == 6
    with pytest.raises(InputError, match="NaN"):
        TimeAccumulator.empty(1).add(np.array([[np.nan], [1.0]]), np.zeros((2, 1), np.int8))
    with pytest.raises(InputError, match=r"\(dry, wet\) pairs"):
        TimeAccumulator.empty(1).add(np.array([[1.0]]), np.zeros((1, 1), np.int8))
    with pytest.raises(InputError, match="same maneuvers"):
        acc.merge(TimeAccumulator.empty(2))


def test_counters_hold_the_workflow_member_cap():
    """10,000 members = 20,000 samples fit the int16 counters (10,000 per state); 32,768
    members do not."""
    acc = TimeAccumulator.empty(2)
    block = np.tile(np.array([[np.inf, 2.0]]), (2000, 1))
    for _ in range(10):
        acc.add(block, np.zeros(block.shape, np.int8))
    assert acc.n_samples == 20_000 and acc.n_inf[:, 0].tolist() == [10_000, 10_000]
    assert acc.n_inf[:, 1].tolist() == [0, 0]
    with pytest.raises(InputError, match="int16"):
        acc.add(np.tile(block, (23, 1)), np.zeros((46000, 2), np.int8))
