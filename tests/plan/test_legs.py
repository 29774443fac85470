"""Missions of several legs (via points) and of several goals (goal_any)."""

from __future__ import annotations

import json
from pathlib import Path

import geopandas as gpd
import numpy as np
import pandas as pd
import pytest
from conftest import computed_region

from ugvplan.errors import InputError
from ugvplan.plan.legs import join_leg_runs, join_routes
from ugvplan.plan.mission import (
    leg_graphs,
    plan_and_write,
    plan_legs,
    plan_region_mission,
    read_region,
)
from ugvplan.plan.planner import PlannerOptions, plan_graph
from ugvplan.settings import Mission
from ugvplan.terrain.grid import locate_cell

START = (500010.0, 4000010.0)
END = (500050.0, 4000010.0)  # along the bottom of the 60 m square
TOP = (500030.0, 4000050.0)  # a via point up at the top: a detour
NEAR, FAR = (500030.0, 4000020.0), (500050.0, 4000050.0)


@pytest.fixture(scope="module")
def region(tmp_path_factory, hmmwv, soils) -> Path:
    """A results folder of a flat 60 m square at 10 m spacing (one member)."""
    return computed_region(tmp_path_factory.mktemp("region"), hmmwv, soils)


def test_goal_any_goes_to_the_goal_the_single_goal_plans_say_is_cheapest(region, hmmwv):
    data = read_region(region)
    v = hmmwv.v_max_mps
    alone = {g: plan_region_mission(data, START, g, v).result.origin_cost for g in (NEAR, FAR)}
    cheapest = min(alone, key=alone.__getitem__)
    for goals in ([NEAR, FAR], [FAR, NEAR]):
        plan = plan_region_mission(data, START, goals, v)
        s = plan.summary
        assert plan.result.origin_cost == pytest.approx(alone[cheapest], rel=1e-9)
        assert s["goal_xy"] == list(cheapest)
        assert s["goal_cell"] == locate_cell(data.graph, *cheapest)
        assert s["most_likely_route"]["cells"][-1] == s["goal_cell"]
        assert s["goal_any_xy"] == [list(g) for g in goals]
        by_xy = {tuple(g["xy"]): g["probability"] for g in s["goal_any"]}
        assert sum(by_xy.values()) == pytest.approx(1.0)
        assert by_xy[cheapest] == pytest.approx(1.0)  # flat ground: no reason to split


def test_a_via_point_forces_a_detour_planned_as_two_legs(region, hmmwv, tmp_path):
    data = read_region(region)
    direct = plan_region_mission(data, START, END, hmmwv.v_max_mps).summary
    mission = Mission(start=START, goals=(END,), via=(TOP,))
    s = plan_and_write(data, mission, hmmwv, PlannerOptions(), tmp_path, {"mission": "detour"})
    legs = s["legs"]
    assert len(legs) == 2 and s["via_xy"] == [list(TOP)]
    assert legs[0]["goal_xy"] == list(TOP) and legs[1]["start_xy"] == list(TOP)
    top = locate_cell(data.graph, *TOP)
    route = s["most_likely_route"]
    assert top in route["cells"] and route["cells"][0] == direct["most_likely_route"]["cells"][0]
    assert route["cells"][-1] == direct["most_likely_route"]["cells"][-1]
    # the detour is longer and slower; the mission's figures are the legs' summed
    assert route["length_m"] > 1.8 * direct["most_likely_route"]["length_m"]
    for key in ("length_m", "time_s", "exposure_s"):
        assert route[key] == pytest.approx(sum(leg["most_likely_route"][key] for leg in legs))
    assert s["sf_cost"] == pytest.approx(sum(leg["sf_cost"] for leg in legs))
    assert s["strategy"]["expected_time_s"] == pytest.approx(
        sum(leg["strategy"]["expected_time_s"] for leg in legs)
    )
    assert route["probability"] == pytest.approx(
        legs[0]["most_likely_route"]["probability"] * legs[1]["most_likely_route"]["probability"]
    )
    assert (
        json.loads((tmp_path / "summary.json").read_text())["legs"][1]["sf_cost"]
        == (legs[1]["sf_cost"])
    )
    # the files: one hyperpath per leg, layers with their leg, the via point, the routes
    table = pd.read_parquet(tmp_path / "hyperpath.parquet")
    assert table.columns[0] == "leg" and set(table["leg"]) == {1, 2}
    via = gpd.read_file(tmp_path / "hyperpath.gpkg", layer="via")
    assert len(via) == 1 and via.geometry.iloc[0].x == pytest.approx(TOP[0])
    links = gpd.read_file(tmp_path / "hyperpath.gpkg", layer="hyperpath_links")
    assert set(links["leg"]) == {1, 2}
    origins = {1: locate_cell(data.graph, *START), 2: top}
    for leg, cell in origins.items():  # each leg's flow leaves its own origin, whole
        out = links[(links.leg == leg) & (links.from_cell == cell)]
        assert out["P"].sum() == pytest.approx(1.0)
    way = pd.read_csv(tmp_path / "waypoints.csv")
    xy = way[["x", "y"]].to_numpy()
    cx, cy = data.cells.loc[top, ["x", "y"]]
    assert np.hypot(xy[:, 0] - cx, xy[:, 1] - cy).min() < 1e-2  # through the via cell (mm)
    assert (np.diff(way["time_s"]) > 0).all()
    assert way["time_s"].iloc[-1] == pytest.approx(route["time_s"], abs=1e-3)


def test_leg_errors_name_the_point_and_the_leg(region, hmmwv):
    data = read_region(region)
    outside = Mission(start=START, goals=(END,), via=(TOP, (600000.0, 4000000.0)))
    with pytest.raises(InputError, match=r"^leg 2 \(via\[0\] → via\[1\]\): via\[1\]: "):
        plan_legs(data, outside, hmmwv.v_max_mps)
    with pytest.raises(InputError, match=r"^goal_any\[1\]: "):
        plan_legs(data, Mission(START, (NEAR, (0.0, 0.0))), hmmwv.v_max_mps)
    with pytest.raises(InputError, match="same cell"):
        plan_legs(data, Mission(START, (END,), via=(START,)), hmmwv.v_max_mps)


def test_the_graphs_of_the_legs_plan_as_the_legs_do_and_name_their_errors(region, hmmwv):
    """``leg_graphs`` builds the graphs that ``plan_legs`` plans (what the evaluation plans
    after dropping the region's tables): the same hyperpaths, bit for bit, and the same
    errors for what is known before planning."""
    data = read_region(region)
    options = PlannerOptions(tradeoff_weights=())
    for mission in (Mission(START, (END,), via=(TOP,)), Mission(START, (NEAR, FAR))):
        planned = plan_legs(data, mission, hmmwv.v_max_mps, options, sweep=False)
        graphs = leg_graphs(data, mission, hmmwv.v_max_mps, options)
        assert len(graphs) == len(planned)
        for plan, graph in zip(planned, graphs, strict=True):
            again = plan_graph(graph, options, sweep=False)
            assert again.result.origin_cost == plan.result.origin_cost
            np.testing.assert_array_equal(again.result.P, plan.result.P)
            np.testing.assert_array_equal(again.route_arcs, plan.route_arcs)
    outside = Mission(start=START, goals=(END,), via=(TOP, (600000.0, 4000000.0)))
    with pytest.raises(InputError, match=r"^leg 2 \(via\[0\] → via\[1\]\): via\[1\]: "):
        leg_graphs(data, outside, hmmwv.v_max_mps, options)
    with pytest.raises(InputError, match=r"^goal_any\[1\]: "):
        leg_graphs(data, Mission(START, (NEAR, (0.0, 0.0))), hmmwv.v_max_mps, options)


def test_released_tables_plan_the_same_and_refuse_another_graph(region, hmmwv, tmp_path):
    """A caller planning one mission may drop the region's maneuver tables once its
    graphs are built: the same plans and written plan; a graph built afterwards is an
    error, and the cells, links and risk are left for writing."""
    mission = Mission(START, (END,), via=(TOP,))
    kept = plan_and_write(read_region(region), mission, hmmwv, PlannerOptions(),
                          tmp_path / "kept", {"mission": "m"})  # fmt: skip
    data = read_region(region)
    n_cells = len(data.cells)
    released = plan_and_write(data, mission, hmmwv, PlannerOptions(), tmp_path / "released",
                              {"mission": "m"}, release_tables=True)  # fmt: skip
    for s in (kept, released):
        for part in (s, *s["legs"]):
            part["work"].pop("planning_time_s")
    assert released == kept
    for name in ("hyperpath.parquet", "waypoints.csv"):
        assert (tmp_path / "kept" / name).read_bytes() == (
            tmp_path / "released" / name
        ).read_bytes()
    assert data.arc_tables_released and len(data.costs) == len(data.maneuvers) == 0
    assert len(data.cells) == n_cells and len(data.risk) == n_cells
    with pytest.raises(RuntimeError, match="read the region again"):
        plan_legs(data, Mission(START, (END,)), hmmwv.v_max_mps)


def test_join_routes_by_hand():
    a = {
        "cells": [1, 2, 3],
        "length_m": 10.0,
        "time_s": 5.0,
        "worst_time_s": 6.0,
        "exposure_s": 1.0,
        "risk_max": 0.2,
        "arcs_sometimes_impassable": 1,
        "max_p_block": 0.1,
        "p_blocked": 0.1,
        "probability": 0.5,
        "road_share": 0.0,
    }
    b = {"cells": [3, 4], "length_m": 30.0, "time_s": 2.0, "worst_time_s": 2.0,
         "exposure_s": 0.0, "risk_max": 0.1, "arcs_sometimes_impassable": 1,
         "max_p_block": 0.5, "p_blocked": 0.5, "probability": 0.4, "road_share": 1.0}  # fmt: skip
    j = join_routes([a, b])
    assert j["cells"] == [1, 2, 3, 4] and j["length_m"] == 40.0 and j["time_s"] == 7.0
    assert j["arcs_sometimes_impassable"] == 2 and j["risk_max"] == 0.2
    assert j["p_blocked"] == pytest.approx(1 - 0.9 * 0.5) and j["probability"] == 0.2
    assert j["road_share"] == pytest.approx(30.0 / 40.0)
    assert join_routes([a, {}]) == {}


def _runs(times, arrived):
    return pd.DataFrame({
        "realization": [0, 0, 1, 1], "strategy": ["x", "oracle"] * 2, "arrived": arrived,
        "time_s": times, "oracle_time_s": [1.0, 1.0, 2.0, 2.0],
        "regret_s": np.asarray(times) - [1.0, 1.0, 2.0, 2.0], "exposure_s": [1.0] * 4,
        "replans": [1, 0, 2, 0], "steps": [3, 3, 4, 4], "fell_back": [False] * 4,
    })  # fmt: skip


def test_leg_runs_join_one_after_the_other():
    a = _runs([2.0, 1.0, 3.0, 2.0], [True] * 4)
    b = _runs([5.0, 1.0, np.nan, 2.0], [True, True, False, True])
    j = join_leg_runs([a, b]).set_index(["realization", "strategy"])
    assert j.loc[(0, "x"), "time_s"] == 7.0 and j.loc[(0, "x"), "replans"] == 2
    assert j.loc[(0, "x"), "oracle_time_s"] == 2.0 and j.loc[(0, "x"), "regret_s"] == 5.0
    assert j.loc[(0, "x"), "in_view_share"] == pytest.approx(2.0 / 7.0)
    assert not j.loc[(1, "x"), "arrived"] and np.isnan(j.loc[(1, "x"), "time_s"])
    assert j.loc[(1, "x"), "steps"] == 8 and j.loc[(1, "oracle"), "arrived"]
    assert join_leg_runs([a]) is a


def test_the_maps_of_a_two_leg_mission_and_of_several_goals(region, hmmwv, tmp_path):
    """The PNG map draws, and the interactive map holds the via point, every candidate
    goal with its arrival probability, and each leg's links with that leg's labels."""
    from ugvplan.figures.interactive import write_mission_map
    from ugvplan.plan.mission import MapBase

    data = read_region(region)
    base = MapBase(region / "flat.tif", region / "grid" / "cells.parquet", None, data)
    for name, mission in (
        ("detour", Mission(start=START, goals=(END,), via=(TOP,))),
        ("any", Mission(start=START, goals=(FAR, NEAR))),
    ):
        out = tmp_path / name
        plan_and_write(data, mission, hmmwv, PlannerOptions(), out, {"mission": name}, base)
        assert (out / "map.png").stat().st_size > 0 and (out / "profile.png").stat().st_size > 0
        write_mission_map(out, region / "flat.tif", region / "grid" / "cells.parquet",
                          out / "map.html")  # fmt: skip
        page = (out / "map.html").read_text()
        if name == "detour":
            assert '"name": "Via"' in page or '"name":"Via"' in page
        else:
            goals = gpd.read_file(out / "hyperpath.gpkg", layer="goal")
            assert len(goals) == 2 and goals["probability"].sum() == pytest.approx(1.0)
            assert "P(arrive here)" in page
