"""Mission planning on a real (synthetic-DEM) terrain graph with real travel times."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest
from conftest import region_costs, write_dem

from ugvplan.errors import InputError
from ugvplan.plan.planner import (
    H_SLACK,
    KIND_ARRIVE,
    KIND_DEPART,
    PlannerOptions,
    RegionData,
    build_planning_graph,
    hyperpath_table,
    least_arc_costs,
    likely_routes,
    link_flow,
    mission_graph,
    most_likely_route,
    plan_graph,
    plan_mission,
    route_probability,
)
from ugvplan.terrain.grid import locate_cell, tessellate

SPACING = 10.0
X0, Y0 = 500000.0, 4000000.0


@pytest.fixture(scope="module")
def terrain(tmp_path_factory, hmmwv, soils):
    """A flat 150 m square at 10 m spacing, soil GF, two members of real travel times."""
    tmp = tmp_path_factory.mktemp("plan")
    write_dem(tmp / "flat.tif", np.full((150, 150), 100.0), x0=X0, y_top=Y0 + 150)
    graph = tessellate(tmp / "flat.tif", spacing=SPACING, soil="GF")
    rng = np.random.default_rng(3)
    zs = [graph.cells["z"].to_numpy() + rng.normal(0, 0.05, len(graph.cells)) for _ in range(2)]
    costs, half = region_costs(graph, zs, hmmwv, soils)
    return graph, hmmwv, costs, half


def _risk(graph, values=None) -> pd.DataFrame:
    n = len(graph.cells)
    r = np.zeros(n) if values is None else values
    return pd.DataFrame({"cell": np.arange(n), "R": r, "p_mean": r, "p_any": r, "n_mean": 3 * r})


def _pooled_only(table: pd.DataFrame) -> pd.DataFrame:
    """A cost table without its per-state columns: the planner then plans on its pooled
    C_s, D_s, p_block as given (what the tests that edit those columns want)."""
    return table[[c for c in table.columns if not c.endswith(("_dry_s", "_wet_s", "_dry", "_wet"))]]


def _data(terrain, risk=None, costs=None) -> RegionData:
    """The terrain's region data; ``costs``, an edited pooled cost table, replaces both
    states' costs."""
    graph, _, c, half = terrain
    return RegionData(
        graph=graph,
        costs=c if costs is None else _pooled_only(costs),
        half_costs=half if costs is None else _pooled_only(half),
        risk=_risk(graph) if risk is None else risk,
    )


def _plan(terrain, start_xy, goal_xy, risk=None, options=None, costs=None):
    graph, vehicle, _, _ = terrain
    s = locate_cell(graph, *start_xy)
    g = locate_cell(graph, *goal_xy)
    return plan_mission(_data(terrain, risk, costs), s, g, vehicle.v_max_mps, options)


def test_flat_straight_mission_matches_hand_computed_time(terrain) -> None:
    graph, vehicle, _, _ = terrain
    cells = graph.cells
    # Two cells on the same column of the lattice (ring-1 neighbours are due north).
    start = cells.iloc[int(np.argmin((cells.x - (X0 + 40)) ** 2 + (cells.y - (Y0 + 30)) ** 2))]
    plan = _plan(terrain, (start.x, start.y), (start.x, start.y + 8 * SPACING))
    # GF dry (mu 0.60, f_r 0.04): v = v_max (1 - s), s = -ln(1 - f/mu) / 7.5 (TC1's form).
    slip = -math.log(1 - 0.04 / 0.60) / 7.5
    v = vehicle.v_max_mps * (1 - slip)
    fastest = plan.summary["baselines"]["fastest_C_allowed"]
    assert fastest["length_m"] == pytest.approx(8 * SPACING, rel=1e-9)
    assert fastest["time_s"] == pytest.approx(8 * SPACING / v, rel=5e-3)
    assert plan.summary["most_likely_route"]["length_m"] == pytest.approx(8 * SPACING, rel=1e-9)
    # no visibility: the expected time of the strategy is the fastest time
    st = plan.summary["strategy"]
    assert st["expected_time_s"] == pytest.approx(fastest["time_s"], rel=1e-6)
    assert st["expected_exposure_s"] == 0 and st["p_uses_sometimes_impassable"] == 0


def test_flow_sums_and_is_conserved(terrain) -> None:
    plan = _plan(terrain, (X0 + 25, Y0 + 25), (X0 + 125, Y0 + 120))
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
    # the label of an arc's head is below the label of its tail (an acyclic strategy)
    flow = table[table["P"] > 0]
    assert (flow["u_head_s"] < plan.result.origin_cost + 1e-9).all()
    lf = link_flow(plan, terrain[0].links)
    assert (lf["P"] > 0).all() and lf["P"].max() <= 1 + 1e-12
    prob = plan.summary["most_likely_route"]["probability"]
    assert 0 < prob <= 1


def test_most_likely_route_is_the_most_probable_route_of_the_strategy(terrain) -> None:
    costs = terrain[2]
    c = costs.copy()
    c["D_s"] = np.random.default_rng(1).uniform(0.0, 2.0, len(c)) * c["C_s"]
    plan = _plan(terrain, (X0 + 25, Y0 + 25), (X0 + 125, Y0 + 120), costs=c)
    g, res = plan.graph, plan.result
    assert res.P[res.P > 0].size > 2 * plan.route_arcs.size  # a real choice of routes
    routes = likely_routes(g, res, k=5)
    np.testing.assert_array_equal(plan.route_arcs, routes[0][1])
    assert [p for p, _ in routes] == sorted((p for p, _ in routes), reverse=True)
    prob = route_probability(g, res, plan.route_arcs)
    assert prob == pytest.approx(routes[0][0], rel=1e-9)
    assert plan.summary["most_likely_route"]["probability"] == pytest.approx(prob)
    # at least as likely as the greedy route (the largest share at every node)
    assert prob >= route_probability(g, res, res.route_links) - 1e-15
    # a route: consecutive arcs, from the origin to the destination
    assert g.tail[plan.route_arcs[0]] == g.origin and g.head[plan.route_arcs[-1]] == g.destination
    np.testing.assert_array_equal(g.head[plan.route_arcs[:-1]], g.tail[plan.route_arcs[1:]])
    # from another node of the strategy: the route starts there
    node = int(g.head[plan.route_arcs[2]])
    sub = most_likely_route(g, res, origin=node)
    assert g.tail[sub[0]] == node and g.head[sub[-1]] == g.destination


def test_heuristic_is_consistent_and_changes_nothing(terrain) -> None:
    graph, vehicle, _, _ = terrain
    risk = _risk(graph, np.random.default_rng(0).uniform(0, 0.9, len(graph.cells)))
    s = locate_cell(graph, X0 + 20, Y0 + 130)
    g = locate_cell(graph, X0 + 130, Y0 + 20)
    data = _data(terrain, risk)
    pg = build_planning_graph(data, data.cell_risk("p_any"), s, g, vehicle.v_max_mps)
    assert np.all(pg.heuristic[pg.head] <= pg.heuristic[pg.tail] + pg.C + 1e-9)
    assert pg.heuristic[pg.origin] == 0.0
    opts = PlannerOptions(tradeoff_weights=())
    with_h = _plan(terrain, (X0 + 20, Y0 + 130), (X0 + 130, Y0 + 20), risk, opts)
    plain = PlannerOptions(heuristic="none", tradeoff_weights=())
    without = _plan(terrain, (X0 + 20, Y0 + 130), (X0 + 130, Y0 + 20), risk, plain)
    assert with_h.result.origin_cost == pytest.approx(without.result.origin_cost, rel=1e-12)
    np.testing.assert_allclose(with_h.result.P, without.result.P, atol=1e-9)
    assert with_h.result.links_scanned <= without.result.links_scanned


def test_replan_bound_is_consistent_and_changes_no_replan(terrain) -> None:
    """The re-plans' landmark bound (the larger of the straight line and the least costs
    from the start and to the goal): 0 at the node, at least the straight line,
    consistent on every arc for the least cost of any soil state at the planner's
    weight, and a re-plan with it from the middle of the route is the re-plan with the
    straight line alone, with fewer scans: in either soil state, and at a smaller
    exposure weight (whose landmarks are its own)."""
    risk = _risk(terrain[0], np.random.default_rng(1).uniform(0, 0.9, len(terrain[0].cells)))
    plan = _plan(terrain, (X0 + 20, Y0 + 130), (X0 + 130, Y0 + 20), risk)
    g, planner = plan.graph, plan.planner
    assert g.states is not None and planner.options.exposure_weight > 0
    node = int(g.tail[plan.route_arcs[len(plan.route_arcs) // 2]])
    h = planner.replan_bound(node)
    line = g.bound_from(node)
    line[node] = 0.0
    assert h[node] == 0.0 and np.all(h >= line) and np.all(np.isfinite(h))
    lam, beta = planner.options.exposure_weight, planner.options.block_price
    least_c = np.minimum(g.C, g.states.C.min(axis=0))
    least_p = np.minimum(g.p_block, g.states.p_block.min(axis=0))
    least = (least_c * (1 + lam * g.p + beta * least_p)).astype(np.float64)
    np.testing.assert_array_equal(least_arc_costs(g, planner.options, lam), least)
    ok = np.isfinite(least)
    assert np.all(h[g.head[ok]] <= h[g.tail[ok]] + least[ok])
    assert np.any(h > line + 1.0)  # the terrain tells more than the straight line
    # the exposure tells more than the least time: the bound at weight 0 is lower
    assert np.all(planner.replan_bound(node, 0.0) <= h)
    assert np.any(planner.replan_bound(node, 0.0) < h - 1.0)
    # the compiled passes equal the bound written out in arrays, to the last bit
    xy, slack = g.link_xy, H_SLACK
    straight = np.hypot(*(xy - xy[node]).T)
    straight[g.destination] = np.hypot(*(g.goal_xy - xy[node]).T).min()
    np.testing.assert_array_equal(g.bound_from(node), straight * g.h_scale)
    d_s, d_g = planner.landmarks()
    want = np.maximum(straight * g.h_scale, slack * (d_g[node] - d_g))
    ahead = slack * (d_s - d_s[node])
    reached = np.isfinite(ahead)
    want = np.maximum(want, np.where(reached, ahead, -np.inf))
    want[~reached] = want[reached].max()
    want[node] = 0.0
    np.testing.assert_array_equal(h, want)
    wet, low = planner.in_state(1), planner.at_weight(0.0)
    assert wet.landmarks() is planner.landmarks()  # computed once, shared
    assert low.landmarks() is planner.landmarks(0.0) is not planner.landmarks()
    for p in (planner, wet, low):
        guided = p.hyperstar.run(node, g.destination, heuristic=p._heuristic(node))
        plain = p.hyperstar.run(node, g.destination, heuristic=line)
        assert guided.origin_cost == plain.origin_cost
        np.testing.assert_array_equal(guided.P, plain.P)
        assert guided.links_scanned < plain.links_scanned
    # a search at a smaller weight than the planner's is bounded at that weight
    guided = planner.hyperpath(weight=0.0, origin=node)
    plain = low.hyperstar.run(node, g.destination, heuristic=line)
    assert guided.origin_cost == plain.origin_cost
    np.testing.assert_array_equal(guided.P, plain.P)


def test_a_planner_at_another_weight_plans_as_one_built_afresh(terrain) -> None:
    """``Planner.at_weight``: the hyperpaths of a planner built afresh at that weight, from
    the start and from the middle of the route with arcs left out, on the same search
    structures; the planner it came from is unchanged."""
    from ugvplan.plan.planner import Planner

    risk = _risk(terrain[0], np.random.default_rng(4).uniform(0, 0.9, len(terrain[0].cells)))
    plan = _plan(terrain, (X0 + 20, Y0 + 130), (X0 + 130, Y0 + 20), risk)
    planner, g = plan.planner, plan.graph
    node = int(g.tail[plan.route_arcs[len(plan.route_arcs) // 2]])
    blocked = np.zeros(g.n_arcs, bool)
    blocked[plan.route_arcs[len(plan.route_arcs) // 2 :]] = True
    before = planner.hyperpath()
    for lam in (0.0, 4.0):
        at = planner.at_weight(lam)
        fresh = Planner(g, dataclasses.replace(plan.options, exposure_weight=lam))
        assert at.options == fresh.options
        assert at.hyperstar._in_idx is planner.hyperstar._in_idx
        assert at.hyperstar._ws is planner.hyperstar._ws
        for kw in ({}, {"origin": node, "blocked": blocked}):
            got, want = at.hyperpath(**kw), fresh.hyperpath(**kw)
            assert got.origin_cost == want.origin_cost
            np.testing.assert_array_equal(got.P, want.P)
        assert at.hyperpath().origin_cost != before.origin_cost
    again = planner.hyperpath()
    assert again.origin_cost == before.origin_cost
    np.testing.assert_array_equal(again.P, before.P)


def test_soil_states_search_in_their_planners_workspace(terrain) -> None:
    """A planner's soil-state planners search in its workspace (one workspace's memory),
    a clone's in the clone's, and the hyperpaths are those of a planner of their own."""
    plan = _plan(terrain, (X0 + 20, Y0 + 130), (X0 + 130, Y0 + 20))
    planner = plan.planner
    clone = planner.clone()
    for s in (0, 1):
        assert planner.in_state(s).hyperstar._ws is planner.hyperstar._ws
        assert clone.in_state(s).hyperstar._ws is clone.hyperstar._ws
        assert clone.hyperstar._ws is not planner.hyperstar._ws
    node = int(plan.graph.tail[plan.route_arcs[2]])
    for s in (0, 1):
        own = type(planner)(planner.graph.in_state(s, planner.options), planner.options)
        want = own.hyperpath(origin=node)
        for p in (planner, clone):
            planner.hyperpath(origin=node)  # the shared workspace used in between
            got = p.in_state(s).hyperpath(origin=node)
            assert got.origin_cost == want.origin_cost
            np.testing.assert_array_equal(got.P, want.P)


def test_strategy_bounds(terrain) -> None:
    plan = _plan(terrain, (X0 + 25, Y0 + 25), (X0 + 125, Y0 + 120))
    s = plan.summary
    fastest = s["baselines"]["fastest_C_allowed"]["time_s"]
    # the strategy's undelayed time is at least the fastest route's, and its objective
    # adds the waiting terms on top of it
    assert fastest <= s["strategy"]["expected_time_s"] + 1e-9
    assert s["strategy"]["expected_time_s"] <= s["sf_cost"] + 1e-9
    for name in ("fastest_C_allowed", "fastest_C_plus_D", "fastest_C"):
        assert s["baselines"][name]["time_s"] >= s["baselines"]["fastest_C"]["time_s"]


def _wall(graph, gap=False):
    """One column of water cells across the square (soil W, NO-GO in both states)."""
    cells = graph.cells.copy()
    x, y = cells["x"].to_numpy(), cells["y"].to_numpy()
    col = np.abs(x - (X0 + 75)) < SPACING * 0.5
    if gap:
        col &= ~(np.abs(y - (Y0 + 130)) < SPACING * 0.7)
    cells.loc[col, "soil"] = "W"
    return cells, col


def test_a_one_cell_nogo_wall_stops_every_route_and_a_gap_is_used(terrain, hmmwv, soils) -> None:
    """12-connected: no ring-2 maneuver may leak between two wall cells (both flanks of a
    link across the wall are water), so the wall is a barrier; a gap in it is used."""
    graph = terrain[0]
    z = [graph.cells["z"].to_numpy()]
    cells, col = _wall(graph)
    walled = dataclasses.replace(graph, cells=cells)
    costs, half = region_costs(walled, z, hmmwv, soils)
    data = RegionData(walled, costs, half, _risk(graph))
    s = locate_cell(graph, X0 + 25, Y0 + 75)
    g = locate_cell(graph, X0 + 125, Y0 + 75)
    with pytest.raises(InputError, match="no passable path"):
        plan_mission(data, s, g, hmmwv.v_max_mps, PlannerOptions(tradeoff_weights=()))
    cells, col = _wall(graph, gap=True)
    gapped = dataclasses.replace(graph, cells=cells)
    costs, half = region_costs(gapped, z, hmmwv, soils)
    data = RegionData(gapped, costs, half, _risk(graph))
    plan = plan_mission(data, s, g, hmmwv.v_max_mps, PlannerOptions(tradeoff_weights=()))
    route = np.asarray(plan.summary["most_likely_route"]["cells"])
    assert not col[route].any()
    assert graph.cells["y"].to_numpy()[route].max() > Y0 + 115
    # every arc with flow: none crosses the wall column between two wall cells
    gr = plan.graph
    flow = plan.result.P > 0
    assert not col[gr.via_cell[flow]].any()


def test_thesis_model_r1_wall_cuts_and_gap_passes(terrain) -> None:
    graph = terrain[0]
    x, y = graph.cells["x"].to_numpy(), graph.cells["y"].to_numpy()
    wall = np.where(np.abs(x - (X0 + 75)) < SPACING * 0.5, 1.0, 0.0)
    thesis = PlannerOptions(risk_model="thesis", risk_measure="R", tradeoff_weights=())
    with pytest.raises(InputError, match="cells with risk 1"):
        _plan(terrain, (X0 + 25, Y0 + 75), (X0 + 125, Y0 + 75), _risk(graph, wall), thesis)
    gap = wall.copy()
    gap[np.abs(y - (Y0 + 130)) < SPACING * 0.7] = 0.0
    plan = _plan(terrain, (X0 + 25, Y0 + 75), (X0 + 125, Y0 + 75), _risk(graph, gap), thesis)
    route = np.asarray(plan.summary["most_likely_route"]["cells"])
    assert gap[route].max() == 0.0 and y[route].max() > Y0 + 115
    # a ring-2 arc passing between two R = 1 cells carries R_max = 1 (never used)
    assert (plan.graph.R_max[plan.result.P > 0] < 1).all()
    with pytest.raises(InputError, match="measure in \\[0, 1\\]"):
        _plan(terrain, (X0 + 25, Y0 + 75), (X0 + 125, Y0 + 75), _risk(graph, gap),
              PlannerOptions(risk_model="thesis", risk_measure="n_mean"))  # fmt: skip


def test_exposure_price_moves_flow_away_from_exposed_cells(terrain) -> None:
    graph = terrain[0]
    y = graph.cells["y"].to_numpy()
    start, goal = (X0 + 25, Y0 + 75), (X0 + 125, Y0 + 75)
    exposed = np.abs(y - (Y0 + 75)) < 2.5 * SPACING  # a band along the straight line
    risk = _risk(graph, np.where(exposed, 0.9, 0.0))
    plans = {
        lam: _plan(terrain, start, goal, risk, PlannerOptions(exposure_weight=lam))
        for lam in (0.0, 4.0)
    }

    def exposed_share(plan):
        flow = link_flow(plan, graph.links)
        return float((flow["P"] * exposed[flow["to_cell"]]).sum() / flow["P"].sum())

    assert exposed_share(plans[4.0]) < 0.5 * exposed_share(plans[0.0])
    e0 = plans[0.0].summary["strategy"]["expected_exposure_s"]
    e4 = plans[4.0].summary["strategy"]["expected_exposure_s"]
    t0 = plans[0.0].summary["strategy"]["expected_time_s"]
    t4 = plans[4.0].summary["strategy"]["expected_time_s"]
    assert e4 < e0 and t4 > t0


def test_tradeoff_is_monotone_and_lambda_zero_is_fastest(terrain) -> None:
    graph = terrain[0]
    rng = np.random.default_rng(4)
    risk = _risk(graph, rng.uniform(0, 1, len(graph.cells)) ** 3)
    sweep = (0.0, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 64.0)
    plan = _plan(
        terrain, (X0 + 20, Y0 + 20), (X0 + 130, Y0 + 130), risk,
        PlannerOptions(tradeoff_weights=sweep),
    )  # fmt: skip
    trade = plan.summary["tradeoff"]
    assert [e["exposure_weight"] for e in trade] == list(sweep)
    exposure = np.array([e["expected_exposure_s"] for e in trade])
    assert np.all(np.diff(exposure) <= 1e-9 * exposure[0])
    assert exposure[-1] < exposure[0]
    # λ = 0: the strategy's expected time lies between the fastest route and the slowest
    # route the hyperpath uses
    lam0 = plan.planner.hyperpath(0.0)
    g = plan.graph
    fastest = plan.summary["baselines"]["fastest_C_allowed"]["time_s"]
    slowest = _slowest_route(g, lam0)
    assert fastest - 1e-9 <= trade[0]["expected_time_s"] <= slowest + 1e-9
    assert trade[0]["expected_time_s"] <= fastest * 1.02


def _slowest_route(g, res) -> float:
    """Longest time (Σ C) of a route through the arcs with flow (they form a DAG)."""
    ids = np.flatnonzero(res.P > 0)
    order = ids[np.argsort(-res.u[g.tail[ids]], kind="stable")]
    best = np.full(g.n_nodes, -np.inf)
    best[g.origin] = 0.0
    for a in order:
        best[g.head[a]] = max(best[g.head[a]], best[g.tail[a]] + g.C[a])
    return float(best[g.destination])


def test_raising_p_block_never_raises_the_arcs_P(terrain) -> None:
    graph, vehicle, costs, _ = terrain
    s = locate_cell(graph, X0 + 25, Y0 + 25)
    g = locate_cell(graph, X0 + 125, Y0 + 120)
    opts = PlannerOptions(tradeoff_weights=())
    base = plan_mission(_data(terrain), s, g, vehicle.v_max_mps, opts)
    flow = np.flatnonzero((base.result.P > 0) & (base.graph.kind == 0))
    rng = np.random.default_rng(1)
    for a in rng.choice(flow, 8, replace=False):
        m = int(base.graph.ref[a])
        p_prev = base.result.P[a]
        for pb in (0.1, 0.3, 0.5):
            c = costs.copy()
            c.loc[m, "p_block"] = pb
            plan = plan_mission(_data(terrain, costs=c), s, g, vehicle.v_max_mps, opts)
            assert plan.result.P[a] <= p_prev + 1e-12
            p_prev = plan.result.P[a]


def test_default_plans_through_sometimes_impassable_ground(terrain) -> None:
    """A band crossing the square where every maneuver fails in some samples: the default
    plans through it (and reports it); forbid names what cuts the mission."""
    graph, _, costs, _ = terrain
    x = graph.cells["x"].to_numpy()
    band = np.abs(x - (X0 + 75)) < 12
    flaky = costs.copy()
    hit = band[graph.maneuvers["via_cell"].to_numpy()]
    flaky.loc[hit, "p_block"] = 0.25
    flaky.loc[hit, "D_s"] = flaky.loc[hit, "D_s"] + 2.0
    start, goal = (X0 + 25, Y0 + 75), (X0 + 125, Y0 + 75)
    plan = _plan(terrain, start, goal, costs=flaky)
    assert plan.summary["strategy"]["p_uses_sometimes_impassable"] == pytest.approx(1.0)
    route = plan.summary["most_likely_route"]
    assert route["arcs_sometimes_impassable"] >= 1 and route["p_blocked"] > 0
    with pytest.raises(InputError, match="sometimes_impassable: forbid"):
        _plan(terrain, start, goal, costs=flaky,
              options=PlannerOptions(sometimes_impassable="forbid"))  # fmt: skip
    cut = flaky.copy()
    cut.loc[hit, "p_block"] = 0.75
    with pytest.raises(InputError, match="max_block_probability"):
        _plan(terrain, start, goal, costs=cut)
    # a maneuver passable in a single sample (D = 0) never gets an infinite preference
    one = flaky.copy()
    one.loc[hit, "D_s"] = 0.0
    plan = _plan(terrain, start, goal, costs=one)
    assert np.isfinite(plan.F).all()


def test_planning_graph_by_hand_and_unreachable_message() -> None:
    """plan_graph on a hand-made graph: a fast route blocked half the time beside a slow one."""
    from ugvplan.plan.planner import PlanningGraph

    # origin 3 -> node 0 -> {1 fast, blocked half the time; 2 slow} -> destination 4
    tail = np.array([3, 0, 0, 1, 2], dtype=np.int32)
    head = np.array([0, 1, 2, 4, 4], dtype=np.int32)
    C = np.array([1.0, 5.0, 8.0, 1.0, 1.0])
    D = np.array([0.1, 2.0, 0.5, 0.1, 0.1])
    pb = np.array([0.0, 0.5, 0.0, 0.0, 0.0])
    z = np.zeros(5)
    g = PlanningGraph(
        tail=tail, head=head, C=C, D=D, p_block=pb, p=z, R_max=z,
        kind=np.zeros(5, np.int8), ref=np.arange(5), length_m=C * 10,
        from_cell=np.zeros(5, np.int32), via_cell=np.zeros(5, np.int32),
        to_cell=np.zeros(5, np.int32), allowed=np.ones(5, bool), origin=3, destination=4,
        n_nodes=5, start_cell=0, goal_cell=1, heuristic=np.zeros(5),
        link_xy=np.zeros((5, 2)),
    )  # fmt: skip
    plan = plan_graph(g, PlannerOptions(tradeoff_weights=(), block_price=0.0))
    P = plan.result.P
    # both branches are attractive; the blocked one is preferred less than its delay alone
    # would give it: F = (1 - 0.5) / 2 = 0.25 against 1 / 0.5 = 2
    assert P[1] > 0 and P[2] > 0
    assert P[1] / P[2] == pytest.approx(0.25 / 2.0)
    assert plan.summary["strategy"]["p_uses_sometimes_impassable"] == pytest.approx(P[1])
    cut = PlanningGraph(**{**g.__dict__, "allowed": np.array([True, False, False, True, True])})
    with pytest.raises(InputError, match="unreachable"):
        plan_graph(cut, PlannerOptions(tradeoff_weights=(), block_price=0.0))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(exposure_weight=-1.0), "exposure_weight"),
        (dict(tradeoff_weights=(0.5, 1.0)), "must contain 0"),
        (dict(tradeoff_weights=(0.0, 1.0, 1.0)), "repeats"),
        (dict(tradeoff_weights=(0.0, -1.0)), "tradeoff_weights"),
        (dict(max_block_probability=0.0), r"\(0, 1\]"),
        (dict(max_block_probability=1.5), r"\(0, 1\]"),
        (dict(delay_floor_s=0.0), "floor"),
        (dict(delay_ref_s=0.0), "delay_ref_s"),
        (dict(risk_model="cheap"), "risk_model"),
        (dict(heuristic="manhattan"), "heuristic"),
        (dict(sometimes_impassable="finite_delay"), "sometimes_impassable"),
        (dict(wet_probability=1.5), r"wet_probability = 1.5: give a probability in \[0, 1\]"),
        (dict(wet_probability=-0.1), "wet_probability"),
    ],
)
def test_bad_planner_options_name_the_key(kwargs, match) -> None:
    with pytest.raises(InputError, match=match) as err:
        PlannerOptions(**kwargs)
    assert str(err.value).startswith("planner.")


def test_unknown_planner_key_is_named() -> None:
    with pytest.raises(InputError, match="exposure_wieght"):
        PlannerOptions.from_config({"exposure_wieght": 2})


def test_same_cell_and_impassable_start_are_errors(terrain) -> None:
    graph, _vehicle, _costs, half = terrain
    data = _data(terrain)
    s = locate_cell(graph, X0 + 50, Y0 + 50)
    r = data.cell_risk("p_any")
    with pytest.raises(InputError, match="same cell"):
        build_planning_graph(data, r, s, s, 13.9)
    blocked = half.copy()
    leaving = graph.links["from_cell"].to_numpy() == s
    for col in ("C_depart_s", "C_depart_dry_s", "C_depart_wet_s"):
        blocked.loc[leaving, col] = np.inf
    data.half_costs = blocked
    g = locate_cell(graph, X0 + 100, Y0 + 100)
    with pytest.raises(InputError, match="start cell is impassable"):
        build_planning_graph(data, r, s, g, 13.9)


def test_inconsistent_heuristic_falls_back_to_none(terrain, hmmwv, soils) -> None:
    """Under the exit-link convention arcs can be faster than midpoint distance / v_max:
    the planner detects it and plans without the bound, so P is unchanged."""
    from ugvplan.models.mobility import ModelParams

    graph = terrain[0]
    costs, half = region_costs(
        graph, [graph.cells["z"].to_numpy()], hmmwv, soils, ModelParams(convention="exit_link")
    )
    data = RegionData(graph, costs, half, _risk(graph))
    s = locate_cell(graph, X0 + 20, Y0 + 130)
    g = locate_cell(graph, X0 + 130, Y0 + 20)
    opts = PlannerOptions(tradeoff_weights=(), block_price=0.0)
    guided = plan_mission(data, s, g, hmmwv.v_max_mps, opts)
    plain_opts = PlannerOptions(heuristic="none", tradeoff_weights=())
    plain = plan_mission(data, s, g, hmmwv.v_max_mps, plain_opts)
    assert guided.summary["work"]["heuristic"] == "none"
    assert guided.result.origin_cost == pytest.approx(plain.result.origin_cost, rel=1e-12)
    np.testing.assert_allclose(guided.result.P, plain.result.P, atol=1e-12)


def test_each_soil_state_is_planned_on_its_own_costs(terrain) -> None:
    """The contingency plans: each state's graph carries that state's C, D, p_block; its
    hyperpath is Hyperstar on them; pooling at w = 0 or 1 plans exactly that state."""
    start, goal = (X0 + 25, Y0 + 25), (X0 + 125, Y0 + 120)
    plan = _plan(terrain, start, goal)
    g = plan.graph
    assert g.states is not None and set(plan.states) == {"dry", "wet"}
    for s, name in enumerate(("dry", "wet")):
        sg = plan.states[name].graph
        ok = np.isfinite(g.states.C[s])
        np.testing.assert_array_equal(sg.C[ok], g.states.C[s][ok])
        np.testing.assert_array_equal(sg.p_block, g.states.p_block[s])
        assert not sg.allowed[~ok].any()
        assert np.all(g.C <= sg.C + 1e-6)  # pooled C is the smaller of the states'
        c = plan.summary["contingency"][name]
        assert c["status"] == "ok"
        assert c["sf_cost"] == pytest.approx(plan.states[name].result.origin_cost)
        advice = plan.summary["contingency"][f"if_{name}"]
        assert advice.startswith(f"if the soil turns out {name}: ")
        options = PlannerOptions(tradeoff_weights=(), wet_probability=float(s))
        only = _plan(terrain, start, goal, options=options)
        assert only.result.origin_cost == pytest.approx(
            plan.states[name].result.origin_cost, rel=1e-6
        )


def test_planning_the_soil_states_first_changes_nothing_of_the_plan(terrain) -> None:
    """The soil states are planned before the hyperpath, in its planner's workspace: the
    hyperpath, its routes and the summary are those of the plan without the states; a
    plan made to be written has the same summary and lets go of the per-state costs."""
    graph, vehicle, _, _ = terrain
    s = locate_cell(graph, X0 + 25, Y0 + 125)
    g = locate_cell(graph, X0 + 125, Y0 + 30)
    options = PlannerOptions(tradeoff_weights=(0.0, 4.0))
    with_states = plan_graph(
        mission_graph(_data(terrain), s, g, vehicle.v_max_mps, options), options
    )
    assert set(with_states.states) == {"dry", "wet"}
    alone = plan_graph(with_states.graph, options, states=False)
    for field in ("u", "y", "P", "accepted"):
        np.testing.assert_array_equal(
            getattr(with_states.result, field), getattr(alone.result, field)
        )
    np.testing.assert_array_equal(with_states.route_arcs, alone.route_arcs)
    summary = dict(with_states.summary)
    contingency = summary.pop("contingency")
    assert summary == alone.summary
    assert list(contingency) == ["wet_probability", "dry", "if_dry", "wet", "if_wet"]
    # a plan made to be written: the same summary, the states' routes alone, and the
    # graph without its per-state costs once the states are planned
    graph_copy = dataclasses.replace(with_states.graph)
    written = plan_graph(graph_copy, options, keep_states=False)
    assert written.summary == with_states.summary
    assert graph_copy.states is None and with_states.graph.states is not None
    for name, sp in written.states.items():
        assert sp.result is None
        np.testing.assert_array_equal(
            sp.graph.ref, with_states.graph.ref[with_states.states[name].route_arcs]
        )


def _assert_same_graph(a, b) -> None:
    """Every field of two planning graphs is the same (arrays: values and dtypes)."""
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if f.name == "states":
            for k in ("C", "D", "p_block", "mean"):
                np.testing.assert_array_equal(getattr(x, k), getattr(y, k))
        elif isinstance(x, np.ndarray):
            assert x.dtype == y.dtype, f.name
            np.testing.assert_array_equal(x, y, err_msg=f.name)
        else:
            assert x == y, f.name


def test_a_graph_that_releases_the_tables_is_the_same_graph(terrain) -> None:
    """The last graph built from a region may drop its tables as it goes (a plan job's
    memory on a big region): the graph is the one built keeping them, the tables are
    gone afterwards (another build is refused), and a build that fails its checks drops
    nothing."""
    graph, vehicle, _, _ = terrain
    s = locate_cell(graph, X0 + 20, Y0 + 130)
    g = locate_cell(graph, X0 + 130, Y0 + 20)
    kept = _data(terrain)
    expected = build_planning_graph(kept, kept.cell_risk("p_mean"), s, g, vehicle.v_max_mps)
    assert not kept.arc_tables_released and len(kept.costs) == len(kept.maneuvers) > 0
    # tables of its own: the build drops the columns of the frames it is given
    data = dataclasses.replace(kept, costs=kept.costs.copy(), half_costs=kept.half_costs.copy())
    risk = data.cell_risk("p_mean")
    with pytest.raises(InputError, match="same cell"):
        build_planning_graph(data, risk, s, s, vehicle.v_max_mps, release_tables=True)
    assert not data.arc_tables_released and data.costs.shape == kept.costs.shape
    released = build_planning_graph(data, risk, s, g, vehicle.v_max_mps, release_tables=True)
    _assert_same_graph(expected, released)
    assert data.arc_tables_released
    assert len(data.costs) == len(data.half_costs) == len(data.maneuvers) == 0
    with pytest.raises(RuntimeError, match="released"):
        build_planning_graph(data, risk, s, g, vehicle.v_max_mps)


def test_graph_built_chunk_by_chunk_is_the_graph_built_at_once(terrain, monkeypatch) -> None:
    """The maneuver arcs' columns, the pooled costs and the heuristic's consistency check
    go chunk by chunk (planner.CHUNK_ROWS) to bound their temporaries on big regions: with
    chunks of 7 rows (many, the last one short) every array of the graph is the same as
    with one chunk, on a risk field that differs from cell to cell (the flank shares, the
    via cell's risk and the lengths all enter p)."""
    import ugvplan.plan.planner as planner

    graph, vehicle, _, _ = terrain
    risk = _risk(graph, np.random.default_rng(5).uniform(0, 1, len(graph.cells)))
    s = locate_cell(graph, X0 + 20, Y0 + 130)
    g = locate_cell(graph, X0 + 130, Y0 + 20)

    def built(rows: int):
        monkeypatch.setattr(planner, "CHUNK_ROWS", rows)
        data = _data(terrain, risk)
        return build_planning_graph(data, data.cell_risk("p_mean"), s, g, vehicle.v_max_mps)

    whole, chunked = built(1 << 30), built(7)
    assert whole.n_arcs > 1000 and whole.heuristic_kind == "euclidean"
    _assert_same_graph(whole, chunked)
    # the consistency check counts the same arcs in chunks as at once
    h = whole.heuristic.copy()
    h[whole.head[::5]] += 1e3  # breaks the bound on the arcs into those nodes
    expected = int(
        np.count_nonzero(h[whole.tail] + whole.C < h[whole.head] - 1e-9 * np.maximum(whole.C, 1.0))
    )
    assert expected > 0
    assert planner._inconsistent_arcs(h, whole.tail, whole.head, whole.C) == expected
