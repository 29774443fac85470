"""Per-member travel times on a hex graph and the C/D aggregation (spec §4, TC8)."""

from __future__ import annotations

import importlib.util
import itertools
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ugvplan.costs import (
    aggregate_costs,
    aggregate_half_costs,
    attach_risk,
    cell_nogo,
    member_times,
)
from ugvplan.errors import InputError
from ugvplan.mobility import (
    FIRST_NOGO,
    LIMIT_CODES,
    ModelParams,
    half_segment_speed,
    maneuver_times,
)
from ugvplan.soils import load_soil_table
from ugvplan.vehicle import load_vehicle

REL = 1e-4
ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("bench_mobility", ROOT / "bench" / "mobility.py")
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)

SOILS = load_soil_table()
HMMWV = load_vehicle()


@pytest.fixture(scope="module")
def graph():
    cells, links, maneuvers = bench.hex_graph(24, 20)
    rng = np.random.default_rng(0)
    cells["soil"] = rng.choice(["ML", "CL", "S", "G", "CH", "SF"], len(cells))
    z = bench.terrain(cells["x"].to_numpy(), cells["y"].to_numpy(), seed=1) * 0.3
    return cells, links, maneuvers, z


def test_graph_shape(graph):
    _cells, links, maneuvers, _ = graph
    inner = maneuvers.groupby("in_link").size()
    assert inner.max() == 7  # thesis adjacency: β ∈ {0, ±30, ±60, ±90}
    assert set(np.unique(links["ring"])) == {1, 2}
    assert maneuvers["turn_deg"].max() == 90.0


def test_member_times_contract(graph):
    cells, links, maneuvers, z = graph
    times, half = member_times(cells, links, maneuvers, z, HMMWV, SOILS)
    assert list(times.columns) == ["maneuver", "t_dry_s", "t_wet_s", "limit_dry", "limit_wet"]
    assert times["t_dry_s"].dtype == np.float64 and times["limit_dry"].dtype == np.int8
    for col, lcol in (("t_dry_s", "limit_dry"), ("t_wet_s", "limit_wet")):
        v = times[col].to_numpy()
        assert not np.isnan(v).any() and (v > 0).all()
        lim = times[lcol].to_numpy()
        assert ((lim >= FIRST_NOGO) == np.isinf(v)).all()
    assert np.isfinite(times["t_dry_s"]).mean() > 0.5
    assert {"link", "t_depart_dry_s", "t_depart_wet_s", "t_arrive_dry_s", "t_arrive_wet_s"} <= set(
        half.columns
    )
    assert len(half) == len(links)
    assert not half.drop(columns="link").isna().any().any()


def test_admissible_lower_bound(graph):
    """Passable ⇒ time ≥ horizontal distance / top speed (heuristic stays admissible)."""
    cells, links, maneuvers, z = graph
    times, half = member_times(cells, links, maneuvers, z, HMMWV, SOILS)
    ll = links["length_m"].to_numpy()
    dist = 0.5 * (ll[maneuvers["in_link"]] + ll[maneuvers["out_link"]])
    for col in ("t_dry_s", "t_wet_s"):
        t = times[col].to_numpy()
        ok = np.isfinite(t)
        assert (t[ok] >= dist[ok] / HMMWV.v_max_mps * (1 - 1e-12)).all()
    for col in ("t_depart_dry_s", "t_depart_wet_s", "t_arrive_dry_s", "t_arrive_wet_s"):
        t = half[col].to_numpy()
        ok = np.isfinite(t)
        assert (t[ok] >= 0.5 * ll[ok] / HMMWV.v_max_mps * (1 - 1e-12)).all()


def test_same_seed_identical_output(graph):
    cells, links, maneuvers, z = graph

    def run(seed):
        zz = z + np.random.default_rng(seed).normal(0, 0.3, z.size)
        return member_times(cells, links, maneuvers, zz, HMMWV, SOILS)

    a, ah = run(7)
    b, bh = run(7)
    c, _ = run(8)
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    pd.testing.assert_frame_equal(ah, bh, check_exact=True)
    assert a["t_dry_s"].to_numpy().tobytes() == b["t_dry_s"].to_numpy().tobytes()
    assert not a.equals(c)


def test_missing_elevation_is_nogo(graph):
    cells, links, maneuvers, z = graph
    zz = z.copy()
    j = 200
    zz[j] = np.nan
    times, half = member_times(cells, links, maneuvers, zz, HMMWV, SOILS)
    code = LIMIT_CODES["NOGO_MISSING_DATA"]
    via = maneuvers["via_cell"].to_numpy() == j
    assert np.isinf(times.loc[via, ["t_dry_s", "t_wet_s"]].to_numpy()).all()
    assert (times.loc[via, "limit_dry"] == code).all()
    # maneuvers entering or leaving j through a neighbour: grade undefined → missing data
    ent = links["to_cell"].to_numpy()[maneuvers["out_link"]] == j
    assert (times.loc[ent, "limit_wet"] == code).all()
    assert np.isinf(half.loc[links["from_cell"] == j, "t_depart_dry_s"]).all()
    assert not times.isna().any().any()


def test_missing_soil_is_nogo_and_cell_mask(graph):
    cells, links, maneuvers, z = graph
    cells = cells.copy()
    cells["soil"] = cells["soil"].astype(object)
    cells.loc[50, "soil"] = None
    cells.loc[60, "soil"] = "W"
    times, _ = member_times(cells, links, maneuvers, z, HMMWV, SOILS)
    via = maneuvers["via_cell"].to_numpy() == 50
    assert (times.loc[via, "limit_wet"] == LIMIT_CODES["NOGO_MISSING_DATA"]).all()
    zz = z.copy()
    zz[70] = np.nan
    mask = cell_nogo(cells, zz, SOILS)
    assert mask.loc[50, "nogo_dry"] == LIMIT_CODES["NOGO_MISSING_DATA"]
    assert mask.loc[70, "nogo_wet"] == LIMIT_CODES["NOGO_MISSING_DATA"]
    assert mask.loc[60, "nogo_dry"] == LIMIT_CODES["NOGO_SOIL"]
    assert (mask.drop(index=[50, 60, 70])[["nogo_dry", "nogo_wet"]] == -1).all().all()


def test_water_cell_mask(graph):
    cells, links, maneuvers, z = graph
    cells = cells.copy()
    cells.loc[100, "soil"] = "W"
    times, half = member_times(cells, links, maneuvers, z, HMMWV, SOILS)
    via = maneuvers["via_cell"].to_numpy() == 100
    assert (times.loc[via, ["limit_dry", "limit_wet"]] == LIMIT_CODES["NOGO_SOIL"]).all().all()
    assert np.isinf(half.loc[links["to_cell"] == 100, "t_arrive_wet_s"]).all()


def test_straight_path_sum_on_flat_ground():
    """depart + maneuvers + arrive = path length / speed (every piece counted once)."""
    cells, links, maneuvers = bench.hex_graph(8, 3)
    cells["soil"] = "ML"
    z = np.zeros(len(cells))
    times, half = member_times(cells, links, maneuvers, z, HMMWV, SOILS)
    # row r = 1: cells 8..15 along +x, ring-1 links of 30 m
    lk = links.set_index(["from_cell", "to_cell"])["link"]
    path = list(range(8, 16))
    legs = [lk[(a, b)] for a, b in itertools.pairwise(path)]
    mv = maneuvers.set_index(["in_link", "out_link"])["maneuver"]
    total = half.loc[legs[0], "t_depart_dry_s"] + half.loc[legs[-1], "t_arrive_dry_s"]
    total += sum(times.loc[mv[(a, b)], "t_dry_s"] for a, b in itertools.pairwise(legs))
    assert total == pytest.approx(7 * 30.0 / 13.7713, rel=REL)


def test_exit_link_convention_runs(graph):
    cells, links, maneuvers, z = graph
    p = ModelParams(convention="exit_link")
    times, half = member_times(cells, links, maneuvers, z, HMMWV, SOILS, p)
    assert (half["t_arrive_dry_s"] == 0).all()
    assert not times.isna().any().any()


def test_bad_member_inputs(graph):
    cells, links, maneuvers, z = graph
    with pytest.raises(InputError, match="shape"):
        member_times(cells, links, maneuvers, z[:-1], HMMWV, SOILS)
    bad = cells.copy()
    bad.loc[3, "soil"] = "XYZ"
    with pytest.raises(InputError, match="XYZ"):
        member_times(bad, links, maneuvers, z, HMMWV, SOILS)
    with pytest.raises(InputError, match="via_cell"):
        member_times(cells, links, maneuvers.drop(columns="via_cell"), z, HMMWV, SOILS)
    m = maneuvers.copy()
    m.loc[5, "in_link"] = len(links)
    with pytest.raises(InputError, match="in_link"):
        member_times(cells, links, m, z, HMMWV, SOILS)
    m = maneuvers.copy()
    m.loc[5, "via_cell"] = (m.loc[5, "via_cell"] + 1) % len(cells)
    with pytest.raises(InputError, match="via_cell must be"):
        member_times(cells, links, m, z, HMMWV, SOILS)
    m = maneuvers.copy()
    m.loc[5, "turn_deg"] = np.nan
    with pytest.raises(InputError, match="turn_deg"):
        member_times(cells, links, m, z, HMMWV, SOILS)


# --- TC8 and aggregation --------------------------------------------------------------------


def _tc8_table(tmp_path):
    path = tmp_path / "tc8.csv"
    path.write_text(
        "soil,mu_dry,fr_dry,mu_wet,fr_wet,nogo_dry,nogo_wet\n"
        "X,0.65,0.04,0.35,0.12,false,false\nW,,,,,true,true\n"
    )
    return load_soil_table(path)


def _straight(g_out, table, cls="X"):
    x = np.array([-30.0, 0.0, 30.0])
    z = np.array([0.0, 0.0, 30.0 * g_out])
    t, c = maneuver_times(
        [0], [1], [1], [0.0], [0, 1], [1, 2], [30.0, 30.0], x, np.zeros(3), z,
        np.zeros(3), np.zeros(3), np.full(3, table.code(cls)), table, HMMWV,
    )  # fmt: skip
    return pd.DataFrame({"maneuver": [0], "t_dry_s": t[0], "t_wet_s": t[1],
                         "limit_dry": c[0], "limit_wet": c[1]})  # fmt: skip


def test_tc8_aggregation(tmp_path):
    table = _tc8_table(tmp_path)
    r1 = _straight(0.0, table)
    np.testing.assert_allclose(r1[["t_dry_s", "t_wet_s"]].to_numpy()[0], [2.17845, 2.28809],
                               rtol=REL)  # fmt: skip
    a = aggregate_costs([r1, _straight(0.30, table)])
    assert _straight(0.30, table)["t_dry_s"][0] == pytest.approx(2.55203, rel=REL)
    assert a["C_s"][0] == pytest.approx(2.17845, rel=REL)
    assert np.isposinf(a["D_s"][0]) and a["n_inf"][0] == 1 and a["passable_any"][0]
    assert a["n_samples"][0] == 4
    b = aggregate_costs([r1, _straight(0.20, table)])
    assert b["C_s"][0] == pytest.approx(2.17845, rel=REL)
    assert b["D_s"][0] == pytest.approx(0.81090, rel=REL)
    assert b["n_inf"][0] == 0
    w = _straight(0.0, table, "W")
    c = aggregate_costs([w, w])
    assert np.isposinf(c["C_s"][0]) and np.isposinf(c["D_s"][0])
    assert not c["passable_any"][0] and np.isposinf(c["mean_s"][0])
    assert np.isposinf(c["p95_s"][0])
    for df in (a, b, c):
        assert not df.isna().any().any()


def test_tc8_intermediate_samples(tmp_path):
    """Every sample of TC8: CL-wet speeds, maneuver B's r2 samples, A's r2-wet reason."""
    table = _tc8_table(tmp_path)
    b = _straight(0.20, table)
    assert b["t_dry_s"][0] == pytest.approx(2.26271, rel=REL)
    assert b["t_wet_s"][0] == pytest.approx(2.98935, rel=REL)
    a = _straight(0.30, table)
    assert np.isposinf(a["t_wet_s"][0]) and a["limit_wet"][0] == LIMIT_CODES["NOGO_TRACTION"]
    assert a["t_dry_s"][0] - 15 / 13.7713 == pytest.approx(15.66046 / 10.70575, rel=REL)
    i = table.code("X")
    wet = (float(table.mu["wet"][i]), float(table.fr["wet"][i]))
    dry = (float(table.mu["dry"][i]), float(table.fr["dry"][i]))
    for grade, mu_fr, want in ((0.0, wet, 13.11138), (0.30, dry, 10.70575), (0.20, wet, 8.28973)):
        v, _ = half_segment_speed(grade, *mu_fr, HMMWV)
        assert float(v) == pytest.approx(want, rel=REL)
    assert 15 * math.sqrt(1 + 0.3**2) == pytest.approx(15.66046, rel=REL)


def test_counters_hold_the_workflow_member_cap():
    """10,000 members (the schema's maximum) = 20,000 samples: int16 counters must not wrap."""
    n_members = 10_000
    base = pd.DataFrame({"maneuver": [0, 1], "t_dry_s": [np.inf, 2.0], "t_wet_s": [np.inf, 3.0]})
    last = pd.DataFrame({"maneuver": [0, 1], "t_dry_s": [np.inf, 1.0], "t_wet_s": [np.inf, 9.0]})
    agg = aggregate_costs([base] * (n_members - 1) + [last])
    assert agg["n_samples"][0] == 2 * n_members
    assert agg["n_inf"][0] == 2 * n_members and not agg["passable_any"][0]
    assert agg["n_inf"][1] == 0 and agg["passable_any"][1]
    assert agg["argmin_sample"][1] == 2 * n_members - 2  # last member, dry
    assert agg["argmax_sample"][1] == 2 * n_members - 1  # last member, wet
    assert (agg["C_s"][1], agg["D_s"][1]) == (1.0, 8.0)
    hc = aggregate_half_costs(
        [
            pd.DataFrame({"link": [0], "t_depart_dry_s": [np.inf], "t_depart_wet_s": [np.inf],
                          "t_arrive_dry_s": [1.0], "t_arrive_wet_s": [np.inf]})
        ] * n_members
    )  # fmt: skip
    assert hc["n_inf_depart"][0] == 2 * n_members and hc["n_inf_arrive"][0] == n_members
    assert not hc["passable_any_depart"][0] and hc["passable_any_arrive"][0]


def test_too_many_members_raise_instead_of_wrapping():
    base = pd.DataFrame({"maneuver": [0], "t_dry_s": [1.0], "t_wet_s": [2.0]})
    with pytest.raises(InputError, match="int16"):
        aggregate_costs([base] * 16_384)


def _frames(values):
    """values: array (members, 2, n) → list of times frames."""
    m, _, n = values.shape
    return [
        pd.DataFrame(
            {
                "maneuver": np.arange(n),
                "t_dry_s": values[i, 0],
                "t_wet_s": values[i, 1],
                "limit_dry": np.int8(0),
                "limit_wet": np.int8(0),
            }
        )
        for i in range(m)
    ]


def test_aggregation_matches_reference_and_blocks():
    rng = np.random.default_rng(11)
    vals = rng.uniform(1, 10, (5, 2, 1003))
    vals[rng.random(vals.shape) < 0.1] = np.inf
    vals[:, :, :7] = np.inf  # all-inf rows
    frames = _frames(vals)
    agg = aggregate_costs(frames)
    agg_small = aggregate_costs(frames, block=97)
    pd.testing.assert_frame_equal(agg, agg_small)
    samples = vals.reshape(10, -1)
    fin = np.isfinite(samples)
    np.testing.assert_array_equal(agg["C_s"], samples.min(0))
    n_inf = (~fin).sum(0)
    assert (agg["n_inf"].to_numpy() == n_inf).all()
    none = n_inf == 0
    fin_rows = samples[:, none]
    np.testing.assert_allclose(agg["D_s"][none], fin_rows.max(0) - fin_rows.min(0))
    assert np.isposinf(agg["D_s"][~none]).all()
    assert (agg["passable_any"].to_numpy() == (n_inf < 10)).all()
    for j in (10, 500, 1002):
        f = samples[:, j][fin[:, j]]
        assert agg["p95_s"][j] == pytest.approx(np.percentile(f, 95), rel=1e-12)
        assert agg["mean_s"][j] == pytest.approx(f.mean(), rel=1e-12)
    assert not agg.isna().any().any()
    lean = aggregate_costs(frames, percentiles=False)
    assert "p95_s" not in lean.columns
    np.testing.assert_array_equal(lean["D_s"], agg["D_s"])


def test_aggregation_rejects_nan_and_mismatch():
    vals = np.ones((2, 2, 5))
    frames = _frames(vals)
    frames[1].loc[2, "t_wet_s"] = np.nan
    with pytest.raises(InputError, match="NaN"):
        aggregate_costs(frames)
    frames = _frames(vals)
    frames[1] = frames[1].iloc[::-1].reset_index(drop=True)
    with pytest.raises(InputError, match="same rows"):
        aggregate_costs(frames)
    with pytest.raises(InputError, match="no member"):
        aggregate_costs([])


def test_parquet_round_trip_of_inf(tmp_path, graph):
    cells, links, maneuvers, z = graph
    times, _half = member_times(cells, links, maneuvers, z, HMMWV, SOILS)
    assert np.isinf(times["t_wet_s"]).any()
    paths = []
    for seed in (1, 2):
        p = tmp_path / "members" / str(seed) / "times.parquet"
        p.parent.mkdir(parents=True)
        times.to_parquet(p, index=False)
        paths.append(p)
    back = pd.read_parquet(paths[0])
    pd.testing.assert_frame_equal(back, times, check_exact=True)
    assert np.isposinf(back["t_wet_s"]).sum() == np.isposinf(times["t_wet_s"]).sum()
    agg = aggregate_costs(paths)
    agg.to_parquet(tmp_path / "costs.parquet", index=False)
    agg2 = pd.read_parquet(tmp_path / "costs.parquet")
    pd.testing.assert_frame_equal(agg2, agg, check_exact=True)
    assert np.isposinf(agg2["D_s"]).any() and agg2["passable_any"].dtype == bool


def test_half_costs(graph):
    cells, links, maneuvers, z = graph
    members = [
        member_times(
            cells,
            links,
            maneuvers,
            z + np.random.default_rng(s).normal(0, 0.3, z.size),
            HMMWV,
            SOILS,
        )[1]
        for s in range(3)
    ]
    hc = aggregate_half_costs(members)
    assert list(hc.columns[:5]) == ["link", "C_depart_s", "D_depart_s", "C_arrive_s", "D_arrive_s"]
    assert not hc.isna().any().any()
    dep = np.stack([m[["t_depart_dry_s", "t_depart_wet_s"]].to_numpy() for m in members])
    dep = dep.transpose(0, 2, 1).reshape(6, -1)
    np.testing.assert_array_equal(hc["C_depart_s"], dep.min(0))
    n_inf = np.isinf(dep).sum(0)
    assert (hc["n_inf_depart"].to_numpy() == n_inf).all()
    assert np.isposinf(hc["D_depart_s"][(n_inf > 0)]).all()


def test_attach_risk(graph):
    cells, links, maneuvers, z = graph
    times, _ = member_times(cells, links, maneuvers, z, HMMWV, SOILS)
    costs = aggregate_costs([times])
    rng = np.random.default_rng(2)
    risk = pd.DataFrame({"cell": np.arange(len(cells)), "R": rng.random(len(cells)),
                         "p_mean": 0.1, "p_any": 0.2})  # fmt: skip
    out = attach_risk(costs, maneuvers, risk)
    assert list(out.columns[:4]) == ["maneuver", "C_s", "D_s", "R"]
    np.testing.assert_array_equal(out["R"], risk["R"].to_numpy()[maneuvers["via_cell"]])
    out2 = attach_risk(costs, maneuvers, risk, column="p_mean")
    assert (out2["R"] == 0.1).all()
    bad = risk.copy()
    bad.loc[5, "R"] = 1.5
    with pytest.raises(InputError, match=r"1\.5.*\[0, 1\]"):
        attach_risk(costs, maneuvers, bad)
    bad.loc[5, "R"] = np.nan
    with pytest.raises(InputError, match="nan"):
        attach_risk(costs, maneuvers, bad)
    with pytest.raises(InputError, match="no 'R' for crossed cell"):
        attach_risk(costs, maneuvers, risk.iloc[10:])
    # a negative id must not silently fill the last cell's risk
    neg = risk.copy()
    neg.loc[len(cells) - 1, "cell"] = -1
    with pytest.raises(InputError, match="cell id -1"):
        attach_risk(costs, maneuvers, neg)
    assert math.isclose(out["R"].max(), risk["R"].max()) or out["R"].max() <= 1
