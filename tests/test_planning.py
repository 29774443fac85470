"""Mission planning on a real (synthetic-DEM) terrain graph with real travel times."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
import rasterio
from rasterio.transform import from_origin

from ugvplan.costs import aggregate_costs, aggregate_half_costs, attach_risk, member_times
from ugvplan.errors import InputError
from ugvplan.grid import locate_cell, tessellate
from ugvplan.planning import (
    KIND_ARRIVE,
    KIND_DEPART,
    PlannerOptions,
    build_planning_graph,
    hyperpath_table,
    link_flow,
    plan_mission,
)
from ugvplan.soils import load_soil_table
from ugvplan.vehicle import load_vehicle

SPACING = 10.0
X0, Y0 = 500000.0, 4000000.0


def _dem(path, z):
    with rasterio.open(
        path,
        "w",
        driver="GTiff",
        height=z.shape[0],
        width=z.shape[1],
        count=1,
        dtype="float32",
        crs="EPSG:32611",
        transform=from_origin(X0, Y0 + z.shape[0], 1, 1),
    ) as dst:
        dst.write(z.astype("float32"), 1)


@pytest.fixture(scope="module")
def terrain(tmp_path_factory):
    """A flat 150 m square at 10 m spacing, soil GF, two members of real travel times."""
    tmp = tmp_path_factory.mktemp("plan")
    z = np.full((150, 150), 100.0)
    _dem(tmp / "flat.tif", z)
    graph = tessellate(tmp / "flat.tif", spacing=SPACING, soil="GF")
    vehicle = load_vehicle("hmmwv")
    soils = load_soil_table()
    rng = np.random.default_rng(3)
    times, halves = [], []
    for _ in range(2):
        zc = graph.cells["z"].to_numpy() + rng.normal(0, 0.05, len(graph.cells))
        t, h = member_times(graph.cells, graph.links, graph.maneuvers, zc, vehicle, soils)
        times.append(t)
        halves.append(h)
    costs = aggregate_costs(times)
    half = aggregate_half_costs(halves)
    return graph, vehicle, costs, half


def _risk(graph, values=None):
    n = len(graph.cells)
    r = np.zeros(n) if values is None else values
    return pd.DataFrame({"cell": np.arange(n), "R": r, "p_mean": r, "p_any": r})


def _plan(terrain, start_xy, goal_xy, risk=None, options=None):
    graph, vehicle, costs, half = terrain
    risk = _risk(graph) if risk is None else risk
    c = attach_risk(costs, graph.maneuvers, risk)
    s = locate_cell(graph, *start_xy)
    g = locate_cell(graph, *goal_xy)
    plan = plan_mission(
        graph.cells,
        graph.links,
        graph.maneuvers,
        c,
        half,
        risk["R"].to_numpy(),
        s,
        g,
        vehicle.v_max_mps,
        options,
    )
    return plan, s, g


def test_flat_straight_mission_matches_hand_computed_time(terrain) -> None:
    graph, vehicle, _, _ = terrain
    cells = graph.cells
    # Two cells on the same column of the lattice (ring-1 neighbours are due north).
    start = cells.iloc[int(np.argmin((cells.x - (X0 + 40)) ** 2 + (cells.y - (Y0 + 30)) ** 2))]
    goal_y = start.y + 8 * SPACING
    plan, s, g = _plan(terrain, (start.x, start.y), (start.x, goal_y))
    assert g != s
    # GF dry (mu 0.60, f_r 0.04): v = v_max (1 - s), s = -ln(1 - f/mu) / 7.5 (spec TC1 form).
    slip = -math.log(1 - 0.04 / 0.60) / 7.5
    v = vehicle.v_max_mps * (1 - slip)
    fastest = plan.summary["baselines"]["fastest_C"]
    assert fastest["length_m"] == pytest.approx(8 * SPACING, rel=1e-9)
    # Noise of 5 cm on 10 m links changes the time by well under 0.5 %.
    assert fastest["time_s"] == pytest.approx(8 * SPACING / v, rel=5e-3)
    assert plan.summary["preferred_route"]["length_m"] == pytest.approx(8 * SPACING, rel=1e-9)


def test_flow_sums_and_is_conserved(terrain) -> None:
    plan, _s, _g = _plan(terrain, (X0 + 25, Y0 + 25), (X0 + 125, Y0 + 120))
    P, gr = plan.result.P, plan.graph
    assert P[gr.kind == KIND_DEPART].sum() == pytest.approx(1.0, abs=1e-12)
    assert P[gr.kind == KIND_ARRIVE].sum() == pytest.approx(1.0, abs=1e-12)
    inflow = np.bincount(gr.head, weights=P, minlength=gr.n_nodes)
    outflow = np.bincount(gr.tail, weights=P, minlength=gr.n_nodes)
    inner = np.arange(gr.n_nodes - 2)
    np.testing.assert_allclose(inflow[inner], outflow[inner], atol=1e-12)
    assert np.all(plan.result.accepted[P > 0])
    table = hyperpath_table(plan)
    assert set(table["kind"].astype(str)) <= {"maneuver", "depart", "arrive"}
    assert table.loc[table["kind"] == "maneuver", "maneuver"].notna().all()
    assert table.loc[table["kind"] != "maneuver", "maneuver"].isna().all()
    flow = link_flow(plan, terrain[0].links)
    assert (flow["P"] > 0).all() and flow["P"].max() <= 1 + 1e-12


def test_heuristic_is_consistent_and_changes_nothing(terrain) -> None:
    graph, vehicle, costs, half = terrain
    risk = _risk(graph, np.random.default_rng(0).uniform(0, 0.9, len(graph.cells)))
    c = attach_risk(costs, graph.maneuvers, risk)
    s = locate_cell(graph, X0 + 20, Y0 + 130)
    g = locate_cell(graph, X0 + 130, Y0 + 20)
    pg = build_planning_graph(
        graph.cells, graph.links, graph.maneuvers, c, half, s, g, vehicle.v_max_mps
    )
    # Consistency h(head) <= h(tail) + C on every arc (h is a bound from the start).
    assert np.all(pg.heuristic[pg.head] <= pg.heuristic[pg.tail] + pg.C + 1e-9)
    assert pg.heuristic[pg.origin] == 0.0
    with_h, _, _ = _plan(terrain, (X0 + 20, Y0 + 130), (X0 + 130, Y0 + 20), risk)
    without, _, _ = _plan(
        terrain, (X0 + 20, Y0 + 130), (X0 + 130, Y0 + 20), risk, PlannerOptions(heuristic="none")
    )
    assert with_h.result.origin_cost == pytest.approx(without.result.origin_cost, rel=1e-12)
    np.testing.assert_allclose(with_h.result.P, without.result.P, atol=1e-9)
    assert with_h.result.links_scanned <= without.result.links_scanned


def test_expected_cost_bounds(terrain) -> None:
    plan, _, _ = _plan(terrain, (X0 + 25, Y0 + 25), (X0 + 125, Y0 + 120))
    s = plan.summary
    fastest = s["baselines"]["fastest_C"]["time_s"]
    worst = s["baselines"]["worst_case_C_plus_D"]["worst_time_s"]
    # With R = 0 the hyperpath's expected cost lies between the best undelayed time and
    # the best guaranteed (worst-case) time.
    assert fastest <= s["expected_cost_s"] <= worst + 1e-9


def test_a_wall_of_fully_visible_cells_cuts_the_mission(terrain) -> None:
    graph = terrain[0]
    x = graph.cells["x"].to_numpy()
    wall = np.where(np.abs(x - (X0 + 75)) < 12, 1.0, 0.0)
    with pytest.raises(InputError, match="R = 1"):
        _plan(terrain, (X0 + 25, Y0 + 75), (X0 + 125, Y0 + 75), _risk(graph, wall))
    # A gap in the wall lets it through, and the route uses the gap.
    gap = wall.copy()
    y = graph.cells["y"].to_numpy()
    gap[np.abs(y - (Y0 + 130)) < 12] = 0.0
    plan, _, _ = _plan(terrain, (X0 + 25, Y0 + 75), (X0 + 125, Y0 + 75), _risk(graph, gap))
    route_cells = np.asarray(plan.summary["preferred_route"]["cells"])
    assert gap[route_cells].max() == 0.0
    assert y[route_cells].max() > Y0 + 110


def test_risk_moves_flow_away_from_exposed_cells(terrain) -> None:
    graph = terrain[0]
    y = graph.cells["y"].to_numpy()
    start, goal = (X0 + 25, Y0 + 75), (X0 + 125, Y0 + 75)
    base, _, _ = _plan(terrain, start, goal)
    exposed = np.where(y < Y0 + 75, 0.9, 0.0)  # the southern half is exposed
    risky, _, _ = _plan(terrain, start, goal, _risk(graph, exposed))

    def southern_share(plan):
        flow = link_flow(plan, graph.links)
        return float((flow["P"] * (y[flow["to_cell"]] < Y0 + 75)).sum() / flow["P"].sum())

    assert southern_share(risky) < southern_share(base)


def test_same_cell_and_impassable_start_are_errors(terrain) -> None:
    graph, _vehicle, costs, half = terrain
    c = attach_risk(costs, graph.maneuvers, _risk(graph))
    s = locate_cell(graph, X0 + 50, Y0 + 50)
    with pytest.raises(InputError, match="same cell"):
        build_planning_graph(graph.cells, graph.links, graph.maneuvers, c, half, s, s, 13.9)
    blocked = half.copy()
    blocked.loc[graph.links["from_cell"].to_numpy() == s, "C_depart_s"] = np.inf
    g = locate_cell(graph, X0 + 100, Y0 + 100)
    with pytest.raises(InputError, match="start cell is impassable"):
        build_planning_graph(graph.cells, graph.links, graph.maneuvers, c, blocked, s, g, 13.9)
    with pytest.raises(InputError, match="heuristic"):
        PlannerOptions(heuristic="manhattan")


def test_inconsistent_heuristic_falls_back_to_none(terrain) -> None:
    """Under the exit-link convention arcs can be faster than midpoint distance / v_max:
    the planner detects it and plans without the bound, so P is unchanged."""
    from ugvplan.mobility import ModelParams

    graph, vehicle, _, _ = terrain
    soils = load_soil_table()
    params = ModelParams(convention="exit_link")
    t, h = member_times(
        graph.cells,
        graph.links,
        graph.maneuvers,
        graph.cells["z"].to_numpy(),
        vehicle,
        soils,
        params,
    )
    costs = attach_risk(aggregate_costs([t]), graph.maneuvers, _risk(graph))
    half = aggregate_half_costs([h])
    s = locate_cell(graph, X0 + 20, Y0 + 130)
    g = locate_cell(graph, X0 + 130, Y0 + 20)
    args = (
        graph.cells,
        graph.links,
        graph.maneuvers,
        costs,
        half,
        np.zeros(len(graph.cells)),
        s,
        g,
        vehicle.v_max_mps,
    )
    guided = plan_mission(*args)
    plain = plan_mission(*args, PlannerOptions(heuristic="none"))
    assert guided.summary["heuristic"] == "none"
    assert guided.result.origin_cost == pytest.approx(plain.result.origin_cost, rel=1e-12)
    np.testing.assert_allclose(guided.result.P, plain.result.P, atol=1e-12)


def test_sometimes_impassable_policy(terrain) -> None:
    """A band of maneuvers that fail in some samples (D = inf) cuts the mission under the
    default policy; 'finite_delay' plans through it and reports it on the route."""
    graph, vehicle, costs, half = terrain
    x = graph.cells["x"].to_numpy()
    band = np.abs(x - (X0 + 75)) < 12
    via = graph.maneuvers["via_cell"].to_numpy()
    flaky = costs.copy()
    hit = band[via]
    flaky.loc[hit, "D_finite_s"] = flaky.loc[hit, "D_s"] + 5.0
    flaky.loc[hit, "D_s"] = np.inf
    c = attach_risk(flaky, graph.maneuvers, _risk(graph))
    s = locate_cell(graph, X0 + 25, Y0 + 75)
    g = locate_cell(graph, X0 + 125, Y0 + 75)
    args = (
        graph.cells,
        graph.links,
        graph.maneuvers,
        c,
        half,
        np.zeros(len(graph.cells)),
        s,
        g,
        vehicle.v_max_mps,
    )
    with pytest.raises(InputError, match=r"D = inf.*finite_delay"):
        plan_mission(*args)
    plan = plan_mission(*args, PlannerOptions(sometimes_impassable="finite_delay"))
    route = plan.summary["preferred_route"]
    assert route["arcs_impassable_in_some_sample"] >= 1
    assert plan.summary["sometimes_impassable"] == "finite_delay"
    # The finite delay (+5 s on each flaky crossing) enters the expected cost.
    unflaky = plan_mission(*args[:3], attach_risk(costs, graph.maneuvers, _risk(graph)), *args[4:])
    assert plan.result.origin_cost > unflaky.result.origin_cost
