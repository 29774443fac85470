"""Held-out evaluation: strategies driven through realizations the planner never saw."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from conftest import DATA, REPO, region_costs

from ugvplan.engine.dstar import RouteRepair
from ugvplan.errors import InputError
from ugvplan.evaluation.evaluate import (
    STRATEGIES,
    Evaluator,
    Realization,
    TerrainWorld,
    heldout_tradeoff,
)
from ugvplan.evaluation.settings import EvaluationSettings
from ugvplan.io.raster import read_dem
from ugvplan.models.dem_error import HELD_OUT, MemberSettings
from ugvplan.models.travel_times import GraphArrays
from ugvplan.plan.planner import (
    KIND_ARRIVE,
    KIND_DEPART,
    PlannerOptions,
    PlanningGraph,
    RegionData,
    allowed_arcs,
    plan_graph,
    plan_mission,
)
from ugvplan.terrain.grid import locate_cell, tessellate

# --- a hand-made network with a known answer -------------------------------------------
#
#   origin ─a0 (10 s)─> X ─a1 (10 s, blocked in even realizations)─> goal
#                         └a2 (80 s: the long way round)───────────────┘
#   origin ─a3 (10 s)─> Y ─a4 (11 s, blocked in odd realizations)──> goal
#                         └a5 (13 s, never blocked)─────────────────────┘
#
# The blind fastest route (a0, a1) meets a1 blocked at X in half the realizations and must
# take the long way (90 s); the hyperpath prefers Y, where a blocked a4 has a neighbour.

X, Y, ORIGIN, GOAL = 0, 1, 2, 3
TAIL = np.array([ORIGIN, X, X, ORIGIN, Y, Y], dtype=np.int32)
HEAD = np.array([X, GOAL, GOAL, Y, GOAL, GOAL], dtype=np.int32)
C = np.array([10.0, 10.0, 80.0, 10.0, 11.0, 13.0])
D = np.array([0.1, 4.0, 4.0, 0.1, 4.0, 4.0])
P_BLOCK = np.array([0.0, 0.5, 0.0, 0.0, 0.5, 0.0])


def hand_plan(allowed: np.ndarray | None = None) -> object:
    n = TAIL.size
    kind = np.where(TAIL == ORIGIN, KIND_DEPART, KIND_ARRIVE).astype(np.int8)
    zeros = np.zeros(n)
    cells = np.zeros(n, np.int32)
    g = PlanningGraph(
        tail=TAIL, head=HEAD, C=C, D=D, p_block=P_BLOCK, p=zeros, R_max=zeros, kind=kind,
        ref=np.where(kind == KIND_DEPART, HEAD, TAIL).astype(np.int64), length_m=C * 10,
        from_cell=cells, via_cell=cells, to_cell=cells,
        allowed=np.ones(n, bool) if allowed is None else allowed,
        origin=ORIGIN, destination=GOAL, n_nodes=4, start_cell=0, goal_cell=1,
        heuristic=np.zeros(4), link_xy=np.zeros((4, 2)),
    )  # fmt: skip
    return plan_graph(g, PlannerOptions(tradeoff_weights=(), block_price=0.0))


class HandWorld:
    """Realized times = C, with a1 blocked in even realizations and a4 in odd ones; the
    map's times (what ``soil_clairvoyant`` plans on) are C."""

    link_flanks = np.full((2, 2), -1, dtype=np.int32)
    link_length_m = np.array([100.0, 100.0])
    cell_xy = (np.array([0.0, 1.0]), np.array([0.0, 0.0]))

    def realize(self, graph, r, settings):
        t = graph.C.astype(np.float64).copy()
        t[1 if r % 2 == 0 else 4] = np.inf
        return Realization(index=r, t_arc=t, wet_share=0.0, state=np.zeros(2, np.int8))

    def detect(self, real, cells, settings):
        return np.zeros(cells.size), np.zeros(cells.size)

    def map_times(self, graph, state):
        return graph.C.astype(np.float64)


#: Node-only sensing: the information model of the previous evaluation.
NODE = dict(sensing_radius_m=0.0)


def test_known_answer_on_a_hand_made_network():
    plan = hand_plan()
    # the hyperpath goes by Y and keeps both of Y's ways to the goal
    assert plan.result.P[3] == pytest.approx(1.0) and plan.result.P[0] == 0
    assert plan.result.P[4] > 0 and plan.result.P[5] > 0
    settings = EvaluationSettings(realizations=20, seed=3, **NODE)
    runs, m = Evaluator(plan, HandWorld(), settings).evaluate()
    assert m["hyperpath_adaptive"]["arrived_fraction"] == 1.0
    assert m["hyperpath_adaptive"]["time_mean_s"] == pytest.approx(22.0)  # 21 or 23
    assert m["fastest_C"]["arrived_fraction"] == 1.0
    assert m["fastest_C"]["time_mean_s"] == pytest.approx(55.0)  # 20 or 10 + 80
    assert m["fastest_C"]["replans_mean"] == pytest.approx(0.5)
    assert m["hyperpath_adaptive"]["time_mean_s"] < m["fastest_C"]["time_mean_s"]
    assert m["most_likely_route"]["time_mean_s"] == pytest.approx(23.0)
    assert m["oracle"]["time_mean_s"] == pytest.approx(20.5)
    _oracle_is_a_lower_bound(runs)
    # the single route on the planner's priced cost takes Y and its reliable a5
    assert m["priced_route"]["time_mean_s"] == pytest.approx(23.0)
    # the re-planning route, at Y, senses a4 passable (cheaper than its price) and takes it
    assert m["replanning_route"]["time_mean_s"] == pytest.approx(22.0)  # 21 or 23
    # ... re-planning only then: when a4 is blocked its route (a5) is still the cheapest
    assert m["replanning_route"]["replans_mean"] == pytest.approx(0.5)
    # knowing the soil does not help here (the blocks are not the soil's): it drives like
    # fastest_C on the map's times
    assert m["soil_clairvoyant"]["time_mean_s"] == pytest.approx(55.0)
    for name in STRATEGIES:
        assert m[name]["exposure_mean_s"] == 0
        assert all(v["mean"] == 0 for v in m[name]["p_detected"].values())
    # standard errors come with every metric
    assert m["fastest_C"]["time_mean_s_se"] == pytest.approx(
        runs.loc[runs.strategy == "fastest_C", "time_s"].std() / np.sqrt(20)
    )


def test_a_dead_end_is_backed_out_of():
    """X's only exit blocked (and no long way): the blind route backs out to the origin
    along a0 and takes Y, paying a0 twice."""
    plan = hand_plan()

    class DeadEnd(HandWorld):
        def realize(self, graph, r, settings):
            t = graph.C.astype(np.float64).copy()
            t[[1, 2]] = np.inf
            return Realization(index=r, t_arc=t, wet_share=0.0, state=np.zeros(2, np.int8))

    settings = EvaluationSettings(realizations=2, seed=1, **NODE)
    runs, _ = Evaluator(plan, DeadEnd(), settings).evaluate()
    blind = runs[runs.strategy == "fastest_C"].iloc[0]
    assert blind.arrived and blind.backtracks == 1
    assert blind.time_s == pytest.approx(10 + 10 + 10 + 11)
    _oracle_is_a_lower_bound(runs)


def test_with_every_allowed_way_blocked_the_vehicle_tries_the_left_out_arcs():
    """a2 and a5 not allowed by the plan (say p_block above the maximum); a1 and a4 are
    blocked everywhere: the strategies fall back to the fastest route over every arc."""
    plan = hand_plan(allowed=np.array([True, True, False, True, True, False]))
    assert plan.result.P[2] == 0 and plan.result.P[5] == 0

    class BothBlocked(HandWorld):
        def realize(self, graph, r, settings):
            t = graph.C.astype(np.float64).copy()
            t[[1, 4]] = np.inf
            return Realization(index=r, t_arc=t, wet_share=0.0, state=np.zeros(2, np.int8))

    ev = Evaluator(plan, BothBlocked(), EvaluationSettings(realizations=4, seed=1, **NODE))
    blocked = np.zeros(TAIL.size, bool)
    blocked[1] = True
    assert ev.planner.hyperpath(origin=X, blocked=blocked).status != "ok"
    runs, m = ev.evaluate()
    for name in STRATEGIES:
        assert m[name]["arrived_fraction"] == 1.0, name
    # both go by X (a1 is the quicker allowed way), find a1 blocked and, re-planning from
    # X, take the left-out long way a2: 10 + 80 s, one re-plan
    for name in ("hyperpath_adaptive", "fastest_C_plus_D", "priced_route"):
        assert m[name]["time_mean_s"] == pytest.approx(90.0), name
        assert m[name]["replans_mean"] == pytest.approx(1.0), name
        # their own re-plan finds nothing: they take the named last resort
        assert m[name]["fell_back_fraction"] == 1.0, name
    assert m["soil_clairvoyant"]["fell_back_fraction"] == 0.0  # its map keeps a2
    _oracle_is_a_lower_bound(runs)


def test_the_last_resort_in_a_kept_workspace_finds_the_routes_searched_afresh(lidar, hmmwv, soils):
    """The last resort of a run searches every re-plan in the one workspace it keeps
    (:meth:`RoutesToGoal.route` with the run's ``workspace``), at every step of a vehicle
    that finds arcs of its route blocked one after another, as in closed ground: the
    same routes as a search in fresh arrays and as a D* Lite repair told the arcs found
    blocked since its last re-plan (:class:`RouteRepair`, the peer algorithm), the same
    nothing-left at the end, and the workspace put back as it was after each search."""
    world = _lidar_world(lidar, hmmwv, soils)
    ev = Evaluator(lidar[3], world, EvaluationSettings(realizations=1, seed=3, **NODE))
    g, tree = ev.graph, ev.last_resort
    space = ev.paths.workspace()
    repair = RouteRepair(
        ev.paths, ev.planner.backward_paths, tree.weight, tree.to_goal, g.destination,
        g.link_xy, g.h_scale,
    )  # fmt: skip
    rng = np.random.default_rng(8)
    blocked = np.zeros(g.n_arcs, dtype=bool)
    told = np.zeros(0, dtype=np.int64)  # blocked since the repair's last route
    node, steps, rerouted = g.origin, 0, 0
    while steps < 400:
        afresh = tree.route(node, blocked)
        route = tree.route(node, blocked, space)
        np.testing.assert_array_equal(route, afresh)
        assert np.isinf(space.dist).all() and (space.pred == -1).all() and (space.pos == -1).all()
        if tree.tree_route(node, blocked) is None:
            rerouted += 1
            _, repaired = repair.route(node, told, np.full(told.size, np.inf))
            told = told[:0]
            np.testing.assert_array_equal(repaired, route)
        if route.size == 0:
            break
        # block one of the next arcs of the route, then drive one arc of it
        a = int(route[int(rng.integers(0, min(4, route.size)))])
        blocked[a] = True
        told = np.append(told, a)
        if not blocked[route[0]]:
            node = int(g.head[route[0]])
        if node == g.destination:
            break
        steps += 1
    assert rerouted > 20  # the searches were exercised


def _oracle_is_a_lower_bound(runs: pd.DataFrame) -> None:
    t = runs.pivot(index="realization", columns="strategy", values="time_s")
    for name in STRATEGIES:
        ok = t[name].notna()
        assert (t.loc[ok, "oracle"] <= t.loc[ok, name] + 1e-9).all(), name


# --- a real terrain ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def lidar(hmmwv, soils):
    path = DATA / "mn_lidar_dem_1m.tif"
    dem = read_dem(path)
    graph = tessellate(path, region=(429380, 5150580, 429530, 5150730), spacing=10.0, soil="GF")
    member = MemberSettings(0.30, 10.0, "exponential", 7)
    x, y = graph.cells["x"].to_numpy(), graph.cells["y"].to_numpy()
    zs = [member.at_points(dem, k, x, y) for k in range(4)]
    costs, half = region_costs(graph, zs, hmmwv, soils)
    n = len(graph.cells)
    risk = pd.DataFrame({"cell": np.arange(n), "R": 0.0, "p_mean": 0.0, "p_any": 0.0})
    data = RegionData(graph, costs, half, risk)
    s = locate_cell(graph, 429395, 5150595)
    g = locate_cell(graph, 429515, 5150715)
    plan = plan_mission(data, s, g, hmmwv.v_max_mps, PlannerOptions(tradeoff_weights=()))
    return dem, graph, member, plan


def _world(lidar, hmmwv, soils, observers):
    dem, graph, member, _ = lidar
    return TerrainWorld(
        dem=dem, arrays=GraphArrays.from_graph(graph, soils), member=member, vehicle=hmmwv,
        soils=soils, observers=observers,
    )  # fmt: skip


def test_terrain_evaluation_is_reproducible_and_bounded(lidar, hmmwv, soils):
    observers = pd.DataFrame({"x": [429400.0, 429520.0], "y": [5150720.0, 5150590.0],
                              "height_m": [1.5, 1.5]})  # fmt: skip
    world = _world(lidar, hmmwv, soils, observers)
    settings = EvaluationSettings(realizations=6, seed=11, wetness="patchy")
    a, ma = Evaluator(lidar[3], world, settings).evaluate()
    b, mb = Evaluator(lidar[3], world, settings).evaluate()
    pd.testing.assert_frame_equal(a, b)
    assert ma == mb
    _oracle_is_a_lower_bound(a)
    assert set(a["strategy"]) == set(STRATEGIES) and len(a) == 6 * len(STRATEGIES)
    assert (a["wet_share"].between(0, 1)).all() and a["wet_share"].nunique() > 1
    assert (a.loc[a.arrived, "exposure_s"] > 0).any()
    other = EvaluationSettings(realizations=6, seed=12, wetness="patchy")
    c, _ = Evaluator(lidar[3], world, other).evaluate()
    assert not np.allclose(c["time_s"].to_numpy(), a["time_s"].to_numpy(), equal_nan=True)


def test_a_world_of_the_plans_maneuvers_only_drives_as_the_whole_one(lidar, hmmwv, soils):
    """The evaluation's world keeps only the maneuvers its graphs use: the same runs, bit
    for bit, and a graph asking for another maneuver is refused by name."""
    dem, graph, member, plan = lidar
    observers = pd.DataFrame({"x": [429400.0], "y": [5150720.0], "height_m": [1.5]})
    g = plan.graph
    used = g.maneuver_ids
    assert 0 < np.unique(used).size < len(graph.maneuvers)
    whole = _world(lidar, hmmwv, soils, observers)
    arrays = GraphArrays.from_graph(graph, soils, maneuvers=used[::-1])
    np.testing.assert_array_equal(arrays.maneuver_ids, np.unique(used))
    assert arrays.n_maneuvers == np.unique(used).size
    kept = TerrainWorld(dem=dem, arrays=arrays, member=member, vehicle=hmmwv, soils=soils,
                        observers=observers)  # fmt: skip
    settings = EvaluationSettings(realizations=4, seed=5, wetness="patchy")
    a, ma = Evaluator(plan, whole, settings).evaluate(workers=1)
    b, mb = Evaluator(plan, kept, settings).evaluate(workers=1)
    pd.testing.assert_frame_equal(a, b)
    assert ma == mb
    missing = np.setdiff1d(np.arange(len(graph.maneuvers)), used)[:1]
    with pytest.raises(ValueError, match=f"maneuver {missing[0]} is not among"):
        arrays.maneuver_rows(np.concatenate([np.unique(used)[:3], missing]))
    with pytest.raises(ValueError, match="outside"):
        GraphArrays.from_graph(graph, soils, maneuvers=np.array([len(graph.maneuvers)]))


def test_an_evaluator_sharing_with_another_drives_as_one_of_its_own(lidar, hmmwv, soils):
    """The held-out trade-off's evaluator of a λ: its plan with the graph's baseline
    routes handed over equals the plan searching them, and its evaluator built ``like``
    the plan's (sharing the trees on C and C + D, the sensor and the arc pieces) and
    handed each realization's oracle gives the rows of an evaluator of its own, the
    objective oracle's aside (and the regret it gives)."""
    observers = pd.DataFrame({"x": [429400.0], "y": [5150720.0], "height_m": [1.5]})
    world = _world(lidar, hmmwv, soils, observers)
    settings = EvaluationSettings(realizations=4, seed=3)
    plan = lidar[3]
    base = Evaluator(plan, world, settings)
    at = plan.planner.at_weight(4.0)
    searched = plan_graph(plan.graph, at.options, sweep=False, planner=at, states=False)
    handed = plan_graph(plan.graph, at.options, sweep=False, planner=at, states=False,
                        baselines=plan.baselines)  # fmt: skip
    assert handed.summary == searched.summary
    own = Evaluator(searched, world, settings)
    shared = Evaluator(handed, world, settings, like=base)
    assert shared.tree("fastest_C") is base.tree("fastest_C") is shared.last_resort
    assert shared.tree("priced_route") is not base.tree("priced_route")
    assert shared.tree("most_likely_route") is None
    for r in range(4):
        real = own.realization(r)
        want = pd.DataFrame(own._one(r, real))
        got = pd.DataFrame(shared._one(r, real, oracle=base._oracle(real)))
        want = want[want["strategy"] != "oracle_objective"].reset_index(drop=True)
        assert want["arrived"].any()
        pd.testing.assert_frame_equal(
            got.drop(columns="regret_objective_s"), want.drop(columns="regret_objective_s")
        )
        assert got["regret_objective_s"].isna().all()
    with pytest.raises(ValueError, match="same graph"):
        Evaluator(plan_graph(replace(plan.graph), plan.options, sweep=False), world,
                  settings, like=base)  # fmt: skip
    # the plan's evaluator on the validation stream (the trade-off's) drives as one of
    # its own on that stream, its trees shared; other settings are refused
    val = replace(settings, stream="validation", realizations=2)
    on_val = base.on_stream(val)
    assert on_val.tree("priced_route") is base.tree("priced_route")
    fresh = Evaluator(plan, world, val)
    for r in range(2):
        pd.testing.assert_frame_equal(pd.DataFrame(on_val._one(r)), pd.DataFrame(fresh._one(r)))
    with pytest.raises(ValueError, match="another stream"):
        base.on_stream(replace(settings, seed=4))


@pytest.mark.parametrize(
    ("redraw", "workers", "memory_mb"),
    [(False, 1, None), (True, 1, None), (None, 1, None), (False, 2, None), (True, 2, None),
     (None, 3, None), (True, 2, 1.0)],
)  # fmt: skip
def test_the_held_out_tradeoff_in_groups_is_the_tradeoff_at_once(
    lidar, hmmwv, soils, monkeypatch, redraw, workers, memory_mb
):
    """The trade-off holds its validation realizations in groups that fit
    (``TRADEOFF_HELD_BYTES``), each λ planned again per group (``redraw`` False) or
    each realization drawn again per λ (True), or the cheaper of the two (None), in
    one thread or several (or in one where a second would not fit in ``memory_mb``): the
    same points and baselines as with every realization held at once in one thread."""
    import ugvplan.evaluation.evaluate as evaluate

    plan = lidar[3]
    observers = pd.DataFrame({"x": [429400.0], "y": [5150720.0], "height_m": [1.5]})
    world = _world(lidar, hmmwv, soils, observers)
    weights = (0.0, 1.0, 4.0)
    swept = plan_graph(plan.graph, replace(plan.options, tradeoff_weights=weights), sweep=False)
    settings = EvaluationSettings(realizations=2, seed=3, tradeoff_realizations=5)
    whole = heldout_tradeoff(Evaluator(swept, world, settings), workers=1)
    assert [pt["exposure_weight"] for pt in whole["points"]] == list(weights)
    assert whole["baselines"]["priced_route"]["arrived_fraction"] > 0
    # every realization held at once, the weights shared out among the threads
    ev = Evaluator(swept, world, settings)
    assert heldout_tradeoff(ev, workers=workers, memory_mb=memory_mb) == whole
    monkeypatch.setattr(evaluate, "TRADEOFF_HELD_BYTES", 2 * 8 * swept.graph.n_arcs)
    ev = Evaluator(swept, world, settings)
    grouped = heldout_tradeoff(ev, redraw=redraw, workers=workers, memory_mb=memory_mb)
    assert grouped == whole  # groups of 2, 2, 1


def test_the_held_out_tradeoff_runs_in_the_threads_that_fit():
    """k threads hold the first one's peak and k − 1 further shares: as many as fit in
    the budget, at least one, and one where the resident memory is unknown."""
    from ugvplan.evaluation.evaluate import _tradeoff_threads

    assert _tradeoff_threads(2, 10, 5, budget=15) == 2
    assert _tradeoff_threads(2, 10, 5, budget=14.9) == 1
    assert _tradeoff_threads(4, 10, 5, budget=21) == 3
    assert _tradeoff_threads(3, 30, 5, budget=20) == 1  # over it already: one, as before
    assert _tradeoff_threads(4, None, 5, budget=1e12) == 1
    assert _tradeoff_threads(1, 10, 5, budget=1e12) == 1


def test_exposure_is_zero_with_observers_that_see_nothing(lidar, hmmwv, soils):
    blind = pd.DataFrame({"x": [429270.0], "y": [5150500.0], "height_m": [1.5],
                          "max_range_m": [5.0]})  # fmt: skip
    world = _world(lidar, hmmwv, soils, blind)
    runs, m = Evaluator(lidar[3], world, EvaluationSettings(realizations=3, seed=2)).evaluate()
    assert (runs.loc[runs.arrived, "exposure_s"] == 0).all()
    assert all(v["mean"] == 0 for name in STRATEGIES for v in m[name]["p_detected"].values())


def test_held_out_terrain_is_never_a_planning_member(lidar):
    dem, _, member, _ = lidar
    held = member.field(dem, (HELD_OUT, 0))
    assert not any(np.array_equal(held, member.field(dem, k)) for k in range(40))
    # the held-out stream depends on nothing but (seed, r): planning members do not move it
    np.testing.assert_array_equal(held, member.field(dem, (HELD_OUT, 0)))
    assert not np.array_equal(held, member.field(dem, (HELD_OUT, 1)))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(realizations=-1), "evaluation.realizations"),
        (dict(realizations=2.5), "evaluation.realizations"),
        (dict(wet_probability=1.5), "evaluation.wet_probability"),
        (dict(wet_probability=-0.1), "evaluation.wet_probability"),
        (dict(wetness="soggy"), "evaluation.wetness"),
        (dict(max_time_factor=1.0), "evaluation.max_time_factor"),
    ],
)
def test_bad_settings_name_the_key(kwargs, match):
    with pytest.raises(InputError, match=match):
        EvaluationSettings(**kwargs)


# --- the files -----------------------------------------------------------------------------


def test_zero_realizations_is_an_input_error_before_any_work(tmp_path):
    import yaml

    from ugvplan.evaluation.evaluate import evaluate_plans
    from ugvplan.workflow.config import check_config

    config = yaml.safe_load((REPO / "config" / "test" / "config.yaml").read_text())
    region = check_config(config, REPO / "config" / "schema.yaml", base=REPO)["tiny"]
    region.write(tmp_path / "region.json")
    plan = tmp_path / "plans" / "m"
    with pytest.raises(InputError, match=r"evaluation.realizations = 0: .*>= 1"):
        evaluate_plans(tmp_path, {"m": plan}, overrides={"realizations": 0})
    assert not plan.exists()


def _runs(n: int) -> pd.DataFrame:
    rows = [
        {"realization": r, "strategy": name, "arrived": True, "time_s": 10.0 + r,
         "oracle_time_s": 10.0 + r, "regret_s": 0.0, "objective_s": 10.0 + r,
         "regret_objective_s": 0.0, "exposure_s": 1.0, "observer_seconds": 1.0,
         "in_view_share": 0.1, "replans": 0, "fell_back": False}
        for r in range(n) for name in STRATEGIES
    ]  # fmt: skip
    return pd.DataFrame(rows)


def test_the_three_evaluation_files_are_written_together_or_not_at_all(tmp_path, monkeypatch):
    import ugvplan.figures.evaluation
    from ugvplan.evaluation.evaluate import summarise, write_evaluation

    runs = _runs(2)
    settings = EvaluationSettings(realizations=2)
    old = tmp_path / "evaluation.json"
    old.write_text("old")

    def broken(*args, **kwargs):
        raise RuntimeError("the figure failed")

    monkeypatch.setattr(ugvplan.figures.evaluation, "evaluation_figure", broken)
    with pytest.raises(RuntimeError, match="the figure failed"):
        write_evaluation(runs, summarise(runs), settings, tmp_path, "t")
    assert [p.name for p in tmp_path.iterdir()] == ["evaluation.json"]
    assert old.read_text() == "old"
    monkeypatch.undo()
    write_evaluation(runs, summarise(runs), settings, tmp_path, "t")
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["evaluation.json", "evaluation.parquet", "evaluation.png"]
    assert pd.read_parquet(tmp_path / "evaluation.parquet").shape[0] == len(runs)


def test_an_empty_evaluation_still_draws_its_figure(tmp_path):
    from ugvplan.evaluation.evaluate import summarise, write_evaluation

    runs = pd.DataFrame()
    write_evaluation(runs, summarise(runs), EvaluationSettings(realizations=0), tmp_path, "t")
    assert (tmp_path / "evaluation.png").exists()


# --- the judge: sensing, competitors, truths, streams, hazard ------------------------------

#: Runs of the previous evaluation (node-only sensing; commit df77fe9) on the lidar fixture
#: with patchy soil, seed 11: the times of three strategies in realizations 0..7.
PREVIOUS = {
    "hyperpath_adaptive": [14.708869302, 14.686609677, 14.696539108, 14.747318095,
                           14.697425708, 15.6872034, 15.689446886, 14.866538373],
    "fastest_C": [14.026989222, 14.195377202, 14.195292999, 13.922748918, 14.029998321,
                  15.497640833, 15.851143615, 14.173765486],
    "fastest_C_plus_D": [13.901086391, 14.10768308, 14.165918082, 14.315012357,
                         14.192758139, 22.918819174, 22.896356446, 14.529575683],
}  # fmt: skip


def _lidar_world(lidar, hmmwv, soils, truth=None):
    observers = pd.DataFrame({"x": [429400.0, 429520.0], "y": [5150720.0, 5150590.0],
                              "height_m": [1.5, 1.5], "azimuth_deg": [135.0, np.nan],
                              "fov_deg": [120.0, np.nan]})  # fmt: skip
    dem, graph, member, _ = lidar
    from ugvplan.evaluation.truth import Truth

    return TerrainWorld(
        dem=dem, arrays=GraphArrays.from_graph(graph, soils), member=member, vehicle=hmmwv,
        soils=soils, observers=observers, truth=Truth.from_config(truth),
    )  # fmt: skip


def test_node_only_sensing_reproduces_the_previous_runs_exactly(lidar, hmmwv, soils):
    world = _lidar_world(lidar, hmmwv, soils)
    world.observers = world.observers.drop(columns=["azimuth_deg", "fov_deg"])
    settings = EvaluationSettings(realizations=8, seed=11, wetness="patchy", **NODE)
    runs, _ = Evaluator(lidar[3], world, settings).evaluate(workers=1)
    for name, times in PREVIOUS.items():
        got = runs[runs.strategy == name].sort_values("realization")["time_s"].to_numpy()
        np.testing.assert_allclose(got, times, rtol=0, atol=1e-8, err_msg=name)


def test_hyperpath_re_plans_reusing_their_searches_drive_as_searches_afresh(
    lidar, hmmwv, soils, monkeypatch
):
    """The hyperpath strategies' re-plans (the belief strategy's per soil state among
    them) repair the last search (:meth:`Planner.hyperpath_again`) instead of searching
    afresh: the same runs, bit for bit, on patchy and on wet uniform soil, with repairs
    among the re-plans."""
    from ugvplan.evaluation.evaluate import _Searches
    from ugvplan.plan.planner import Planner, plan_graph

    world = _lidar_world(lidar, hmmwv, soils)
    # the plan with its search kept, as the evaluation re-plans it (PlanSummary.replan)
    plan = plan_graph(lidar[3].graph, lidar[3].options, sweep=False, keep_search=True)
    assert plan.result.search is not None
    repairs = []
    again = Planner.hyperpath_again

    def counted(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        res = again(self, *args, **kwargs)
        repairs.append(res.links_scanned)
        return res

    monkeypatch.setattr(Planner, "hyperpath_again", counted)
    for wetness, wet in (("patchy", 0.6), ("uniform", 0.9)):
        settings = EvaluationSettings(realizations=8, seed=5, wetness=wetness, wet_probability=wet)
        reused, m_reused = Evaluator(plan, world, settings).evaluate(workers=1)
        with monkeypatch.context() as m:
            m.setattr(_Searches, "reuse", False)
            afresh, m_afresh = Evaluator(plan, world, settings).evaluate(workers=1)
        pd.testing.assert_frame_equal(reused, afresh)
        assert m_reused == m_afresh
    assert len(repairs) > 0


def test_a_sensing_radius_senses_ahead_and_never_hurts_on_average(lidar, hmmwv, soils):
    world = _lidar_world(lidar, hmmwv, soils)
    base = dict(realizations=12, seed=5, wetness="patchy", wet_probability=0.6)
    near, m0 = Evaluator(lidar[3], world, EvaluationSettings(**base, **NODE)).evaluate()
    far, m1 = Evaluator(
        lidar[3], world, EvaluationSettings(**base, sensing_radius_m=1000.0)
    ).evaluate()
    ev = Evaluator(lidar[3], world, EvaluationSettings(**base, sensing_radius_m=1000.0))
    g = ev.graph
    # at the start, a 1 km radius covers every arc of this 150 m region
    assert ev.sensor.at(g.origin).size == g.n_arcs
    assert ev.sensor.at(g.origin).size > ev.paths.out_arcs(g.origin).size
    for name in ("fastest_C", "fastest_C_plus_D", "priced_route", "replanning_route"):
        assert (
            m1[name]["time_failure_counted_mean_s"]
            <= m0[name]["time_failure_counted_mean_s"] + 1e-9
        ), name
    # the oracles do not sense: the same in both
    pd.testing.assert_series_equal(
        near[near.strategy == "oracle"]["time_s"].reset_index(drop=True),
        far[far.strategy == "oracle"]["time_s"].reset_index(drop=True),
    )


def test_the_priced_route_equals_a_hyperpath_without_branches(lidar, hmmwv, soils):
    plan = lidar[3]
    res, g = plan.result, plan.graph
    flow = np.flatnonzero(res.P > 1e-12)
    assert np.bincount(g.tail[flow]).max() == 1  # no branch node: one route, P = 1
    world = _lidar_world(lidar, hmmwv, soils)
    runs, _ = Evaluator(plan, world, EvaluationSettings(realizations=6, seed=2)).evaluate()
    t = runs.pivot(index="realization", columns="strategy", values="time_s")
    np.testing.assert_allclose(t["priced_route"], t["most_likely_route"], rtol=0, atol=1e-9)


def test_knowing_the_soil_is_a_bound_on_average(lidar, hmmwv, soils):
    world = _lidar_world(lidar, hmmwv, soils)
    settings = EvaluationSettings(realizations=10, seed=4, wet_probability=0.5)
    _, m = Evaluator(lidar[3], world, settings).evaluate()
    clair = m["soil_clairvoyant"]["time_failure_counted_mean_s"]
    for name in ("hyperpath_adaptive", "most_likely_route", "priced_route", "fastest_C"):
        assert clair <= m[name]["time_failure_counted_mean_s"] + 1e-9, name
    assert m["oracle"]["time_mean_s"] <= clair


def test_uniform_soil_is_stratified_exactly(lidar, hmmwv, soils):
    world = _lidar_world(lidar, hmmwv, soils)
    for p, n in ((0.5, 10), (0.3, 10), (0.25, 8)):
        s = EvaluationSettings(realizations=n, seed=9, wet_probability=p)
        wet = [world._soil_state(r, s).max() for r in range(n)]
        assert sum(wet) == round(n * p), (p, n)


def test_validation_and_test_streams_share_no_realization(lidar, hmmwv, soils):
    world = _lidar_world(lidar, hmmwv, soils)
    g = lidar[3].graph
    test = [world.realize(g, r, EvaluationSettings(seed=3)) for r in range(5)]
    val = [world.realize(g, r, EvaluationSettings(seed=3, stream="validation")) for r in range(5)]
    for a in test:
        for b in val:
            assert not np.array_equal(a.field, b.field)
    # the test stream is the previous evaluation's: (HELD_OUT, r)
    np.testing.assert_array_equal(test[0].field, world.member.field(world.dem, (HELD_OUT, 0)))


def test_a_truth_changes_only_what_it_names(lidar, hmmwv, soils):
    g = lidar[3].graph
    s = EvaluationSettings(seed=3)
    plain = _lidar_world(lidar, hmmwv, soils)
    moved = _lidar_world(
        lidar, hmmwv, soils,
        {"observers": {"position_jitter_m": 60.0, "heading_jitter_deg": 90.0,
                       "extra": {"count": 2}}},
    )  # fmt: skip
    rougher = _lidar_world(lidar, hmmwv, soils, {"dem_error": {"rmse_m": 0.9}})
    for r in range(3):
        a, b, c = plain.realize(g, r, s), moved.realize(g, r, s), rougher.realize(g, r, s)
        # observers moved: the same terrain, the same times
        np.testing.assert_array_equal(a.field, b.field)
        np.testing.assert_array_equal(a.t_arc, b.t_arc)
        # three times the error: the same draw, scaled
        np.testing.assert_allclose(c.field, 3 * a.field, rtol=1e-12)
        cells = np.arange(20)
        pa, _ = plain.detect(a, cells, s)
        pb, _ = moved.detect(b, cells, s)
        assert not np.array_equal(pa, pb)
    true = moved.true_observers(0, s)
    assert len(true) == 4  # two moved, two extra
    assert not np.allclose(true["x"].to_numpy()[:2], plain.observers["x"].to_numpy())


@pytest.mark.parametrize(
    ("truth", "match"),
    [
        ({"observer": {}}, r"evaluation.truth: unknown key\(s\) \['observer'\]"),
        ({"observers": {"jitter_m": 5}}, r"truth.observers: unknown key\(s\) \['jitter_m'\]"),
        ({"observers": {"position_jitter_m": -1}}, "position_jitter_m = -1"),
        ({"soil": {"wet_probability": 2}}, "truth.soil.wet_probability"),
        ({"speed_model": {"no_such": 1}}, "truth.speed_model"),
    ],
)
def test_a_bad_truth_names_the_key(truth, match):
    with pytest.raises(InputError, match=match):
        EvaluationSettings(truth=truth)


def test_bad_sensing_or_rates_name_the_key():
    with pytest.raises(InputError, match=r"evaluation\.sensing_radius_m"):
        EvaluationSettings(sensing_radius_m=-1.0)
    with pytest.raises(InputError, match=r"evaluation\.detection_rates_per_s"):
        EvaluationSettings(detection_rates_per_s=[0.01, -1])
    with pytest.raises(InputError, match=r"evaluation\.stream"):
        EvaluationSettings(stream="train")


def test_detection_is_a_hazard_over_observer_seconds():
    """Two observers detect in every cell: P(detected) at rate r is 1 − exp(−r·2·t) for a
    run of t seconds, averaged over the runs."""
    plan = hand_plan()

    class Watched(HandWorld):
        def detect(self, real, cells, settings):
            return np.ones(cells.size), np.full(cells.size, 2.0)

    rates = (1 / 60, 1 / 10)
    settings = EvaluationSettings(realizations=4, seed=3, detection_rates_per_s=rates, **NODE)
    runs, m = Evaluator(plan, Watched(), settings).evaluate()
    for name in ("hyperpath_adaptive", "fastest_C"):
        t = runs.loc[runs.strategy == name, "time_s"].to_numpy()
        np.testing.assert_allclose(
            runs.loc[runs.strategy == name, "observer_seconds"].to_numpy(), 2 * t
        )
        for rate in rates:
            got = m[name]["p_detected"][f"{rate:.6g}"]["mean"]
            assert got == pytest.approx(np.mean(1 - np.exp(-rate * 2 * t))), (name, rate)
        assert m[name]["in_view_share_mean"] == pytest.approx(1.0)


def test_every_strategy_is_compared_paired_with_the_baselines(lidar, hmmwv, soils):
    world = _lidar_world(lidar, hmmwv, soils)
    runs, m = Evaluator(lidar[3], world, EvaluationSettings(realizations=6, seed=1)).evaluate()
    import json

    json.dumps(m, allow_nan=False)
    block = m["hyperpath_adaptive"]["paired"]
    assert set(block) == {"fastest_C", "priced_route"}
    d = block["fastest_C"]["failure_counted_time_s"]
    t = runs.pivot(index="realization", columns="strategy", values="time_s")
    diff = (t["hyperpath_adaptive"] - t["fastest_C"]).to_numpy()
    assert d["mean_difference"] == pytest.approx(diff.mean())
    assert d["se"] == pytest.approx(diff.std(ddof=1) / np.sqrt(diff.size))


# --- the belief over the soil state -----------------------------------------------------
#
#   origin ─b0 (10 s)─> X ─b1 (10 s, blocked when wet)─────────────────> goal
#                         ├b2 (5 s)─> W ─b3 (10 s, blocked when wet)──> goal
#                         │             └b4 (30 s)─────────────────────> goal
#                         └b5 (20 s)─> V ─b6 (10 s)─────────────────────> goal
#
# Wet soil blocks b1 and b3 together. Treating them as independent, the pooled hyperpath,
# finding b1 blocked at X, goes on to W (b3 passes with probability 1/2 in its model), finds
# b3 blocked too and takes b4 (45 s). A vehicle whose belief learns "wet" from b1 knows b3
# is blocked and takes V (40 s).

B_TAIL = np.array([ORIGIN, X, X, Y, Y, X, 4], dtype=np.int32)
B_HEAD = np.array([X, GOAL, Y, GOAL, GOAL, 4, GOAL], dtype=np.int32)
B_C = np.array([10.0, 10.0, 5.0, 10.0, 30.0, 20.0, 10.0])
WET_BLOCKS = np.array([False, True, False, True, False, False, False])


def belief_plan(
    wet_probability: float = 0.5, unreliable: float = 0.0, max_block_probability: float = 1.0
):
    """The network above with per-state costs, pooled at ``wet_probability``; b2, b4 and
    b5 block with probability ``unreliable`` in either soil (in the planner's samples;
    the realizations never block them)."""
    from ugvplan.plan.planner import StateCosts

    n = B_TAIL.size
    D = np.full(n, 0.1)
    p_state = np.stack([np.zeros(n), WET_BLOCKS.astype(float)])
    p_state[:, [2, 4, 5]] = unreliable
    C_state = np.stack([B_C, np.where(WET_BLOCKS, np.inf, B_C)])
    D_state = np.stack([D, np.where(WET_BLOCKS, np.inf, D)])
    states = StateCosts(C=C_state, D=D_state, p_block=p_state, mean=C_state)
    w = wet_probability
    p_block = (1 - w) * p_state[0] + w * p_state[1]
    kind = np.where(B_TAIL == ORIGIN, KIND_DEPART, 0).astype(np.int8)
    kind[B_HEAD == GOAL] = KIND_ARRIVE
    zeros = np.zeros(n)
    cells = np.zeros(n, np.int32)
    g = PlanningGraph(
        tail=B_TAIL, head=B_HEAD, C=B_C, D=D, p_block=p_block, p=zeros, R_max=zeros,
        kind=kind, ref=np.arange(n), length_m=B_C * 10, from_cell=cells, via_cell=cells,
        to_cell=cells, allowed=p_block <= max_block_probability, origin=ORIGIN,
        destination=GOAL, n_nodes=5,
        start_cell=0, goal_cell=1, heuristic=np.zeros(5), link_xy=np.zeros((5, 2)),
        states=states, wet_probability=w,
    )  # fmt: skip
    options = PlannerOptions(tradeoff_weights=(), block_price=0.0, wet_probability=w,
                             max_block_probability=max_block_probability)  # fmt: skip
    return plan_graph(g, options)


class SoilWorld(HandWorld):
    """Wet soil in even realizations (b1 and b3 blocked), dry in odd ones."""

    def realize(self, graph, r, settings):
        t = graph.C.astype(np.float64).copy()
        wet = r % 2 == 0
        if wet:
            t[WET_BLOCKS] = np.inf
        state = np.full(2, 1 if wet else 0, np.int8)
        return Realization(index=r, t_arc=t, wet_share=float(wet), state=state)


def test_one_blocked_arc_reveals_the_wet_soil_and_its_other_blocks():
    plan = belief_plan()
    assert set(plan.states) == {"dry", "wet"}
    settings = EvaluationSettings(realizations=4, seed=2, **NODE)
    runs, _ = Evaluator(plan, SoilWorld(), settings).evaluate()
    by = runs.set_index(["strategy", "realization"])
    for r in (0, 2):  # wet
        assert by.loc[("hyperpath_adaptive", r), "time_s"] == pytest.approx(45.0)
        assert by.loc[("hyperpath_belief", r), "time_s"] == pytest.approx(40.0)
        assert by.loc[("hyperpath_belief", r), "replans"] == 0
    for r in (1, 3):  # dry: straight through
        for name in ("hyperpath_adaptive", "hyperpath_belief"):
            assert by.loc[(name, r), "time_s"] == pytest.approx(20.0)
    # the belief run never enters W, whose way on blocks with b1
    ev = Evaluator(plan, SoilWorld(), settings)
    run = ev.drive("hyperpath_belief", SoilWorld().realize(plan.graph, 0, settings), 40.0)
    assert run.arcs == [0, 5, 6]
    # the plan says what to do when wet: the wet route, after the shared first arc
    c = plan.summary["contingency"]
    assert c["wet"]["most_likely_route"]["time_s"] == pytest.approx(40.0)
    assert c["dry"]["same_as_plan"] and c["wet"]["shared_from_start_m"] == pytest.approx(100)
    assert c["if_wet"].startswith("if the soil turns out wet: follow the plan's most likely")


@pytest.mark.parametrize("w", [0.0, 1.0])
def test_a_certain_soil_state_drives_that_states_own_hyperpath(w):
    plan = belief_plan(w)
    settings = EvaluationSettings(realizations=4, seed=2, **NODE)
    runs, _ = Evaluator(plan, SoilWorld(), settings).evaluate()
    mine = runs[runs.strategy == "hyperpath_belief"].reset_index(drop=True)
    own = runs[runs.strategy == "hyperpath_adaptive"].reset_index(drop=True)
    cols = ["realization", "arrived", "time_s", "replans", "steps"]
    pd.testing.assert_frame_equal(mine[cols], own[cols])


def test_a_strategy_that_knows_the_soil_falls_back_on_that_soils_arcs():
    """b2, b4 and b5 block in 60 % of the planner's samples of either soil, above its
    maximum of 55 %: it allows b0, b1 and b3 only. Wet soil blocks b1, so at X every strategy's own
    re-plan finds no way on and it falls back. The pooled last resort takes the quickest
    way over the arcs passable in some sample of either soil: by W (b2 then b3, 15 s),
    finds b3 blocked there and takes b4: 45 s, two re-plans. With ``last_resort:
    soil_state``, the belief strategy, certain of wet once b1 is found blocked, falls back
    on the arcs passable when wet and takes V: 40 s, one re-plan; so does the clairvoyant
    route; the pooled hyperpath, which learns nothing of the soil, drives as before; and
    dry runs go straight through either way."""
    plan = belief_plan(unreliable=0.6, max_block_probability=0.55)
    by = {}
    for last_resort in ("pooled", "soil_state"):
        settings = EvaluationSettings(realizations=2, seed=2, last_resort=last_resort, **NODE)
        runs, _ = Evaluator(plan, SoilWorld(), settings).evaluate()
        by[last_resort] = runs.set_index(["strategy", "realization"])
    wet, dry = 0, 1
    for name in ("hyperpath_belief", "hyperpath_adaptive"):
        run = by["pooled"].loc[(name, wet)]
        assert run.fell_back and run.time_s == pytest.approx(45.0), name
        assert run.replans == 2, name
    known = by["soil_state"].loc[("hyperpath_belief", wet)]
    assert known.fell_back and known.time_s == pytest.approx(40.0) and known.replans == 1
    assert by["soil_state"].loc[("hyperpath_adaptive", wet), "time_s"] == pytest.approx(45.0)
    for name in STRATEGIES:
        assert by["soil_state"].loc[(name, dry), "time_s"] == pytest.approx(20.0), name
        assert by["pooled"].loc[(name, dry), "time_s"] == pytest.approx(20.0), name
    pd.testing.assert_frame_equal(
        by["pooled"].drop(index=["hyperpath_belief", "soil_clairvoyant"], level=0),
        by["soil_state"].drop(index=["hyperpath_belief", "soil_clairvoyant"], level=0),
    )


def test_a_bad_last_resort_is_named():
    with pytest.raises(InputError, match=r"evaluation\.last_resort = 'x'.*'soil_state'"):
        EvaluationSettings(last_resort="x")


def test_the_bayesian_update_by_hand():
    """A block where dry never blocks: odds × (1 − ε)/ε. A passable time inside the dry
    range only: odds × floor / ((1 − ε)/width + floor)."""
    from ugvplan.evaluation.evaluate import BELIEF_EPS as eps
    from ugvplan.evaluation.evaluate import BELIEF_MARGIN as k
    from ugvplan.evaluation.evaluate import SoilBelief
    from ugvplan.plan.planner import StateCosts

    C = np.array([[10.0, 10.0], [10.0, 20.0]])
    D = np.array([[1.0, 2.0], [1.0, 4.0]])
    pb = np.array([[0.0, 0.0], [1.0, 0.0]])
    belief = SoilBelief(StateCosts(C=C, D=D, p_block=pb, mean=C), prior=0.3)
    t = np.array([np.inf, 11.0])
    b = belief.update(np.array([0]), t)
    odds = 0.3 / 0.7 * (1 - eps) / eps
    assert b == pytest.approx(odds / (1 + odds))
    assert belief.update(np.array([0]), t) == b  # an arc counts once
    b2 = belief.update(np.array([1]), t)
    top = (20.0 + 4.0) * (1 + k)
    floor = eps / top
    width = (10.0 + 2.0) * (1 + k) - 10.0 * (1 - k)
    odds *= floor / ((1 - eps) / width + floor)
    assert b2 == pytest.approx(odds / (1 + odds))
    assert b2 < b


def test_a_missions_legs_are_driven_one_after_the_other(lidar, hmmwv, soils):
    """Via points: each leg is evaluated on the same realizations and the runs joined;
    no route through the via point beats the direct oracle, and the joined figures are
    the legs' sums."""
    from ugvplan.evaluation.evaluate import evaluate_together
    from ugvplan.plan.legs import join_leg_runs
    from ugvplan.plan.mission import plan_legs, plan_region_mission
    from ugvplan.settings import Mission

    dem, graph, member, _ = lidar
    x, y = graph.cells["x"].to_numpy(), graph.cells["y"].to_numpy()
    costs, half = region_costs(graph, [member.at_points(dem, k, x, y) for k in range(4)],
                               hmmwv, soils)  # fmt: skip
    n = len(graph.cells)
    risk = pd.DataFrame({"cell": np.arange(n), "R": 0.0, "p_mean": 0.0, "p_any": 0.0})
    data = RegionData(graph, costs, half, risk)
    options = PlannerOptions(tradeoff_weights=())
    start, goal, via = (429395.0, 5150595.0), (429515.0, 5150715.0), (429505.0, 5150600.0)
    direct = plan_region_mission(data, start, goal, hmmwv.v_max_mps, options)
    legs = plan_legs(data, Mission(start, (goal,), via=(via,)), hmmwv.v_max_mps, options)
    assert len(legs) == 2
    observers = pd.DataFrame({"x": [429400.0], "y": [5150720.0], "height_m": [1.5]})
    world = _world(lidar, hmmwv, soils, observers)
    settings = EvaluationSettings(realizations=5, seed=3)
    (d, _), (a, _), (b, _) = evaluate_together(
        [Evaluator(p, world, settings) for p in (direct, *legs)], workers=1
    )
    joined = join_leg_runs([a, b])
    key = ["realization", "strategy"]
    j, a, b, d = (t.set_index(key).sort_index() for t in (joined, a, b, d))
    assert (j["arrived"] == (a["arrived"] & b["arrived"])).all()
    ok = j["arrived"]
    np.testing.assert_allclose(j.loc[ok, "time_s"], (a["time_s"] + b["time_s"])[ok])
    np.testing.assert_array_equal(j["replans"], a["replans"] + b["replans"])
    oracle = j.xs("oracle", level="strategy")
    assert (oracle["arrived"]).all()
    assert (oracle["time_s"] >= d.xs("oracle", level="strategy")["time_s"] - 1e-9).all()
    assert (j.loc[ok, "time_s"] >= j.loc[ok, "oracle_time_s"] - 1e-9).all()


class PatchyWorld(SoilWorld):
    """The belief network's soil per cell: b1 crosses cell 0, b3 cell 1; cell 0 is wet
    in every realization, cell 1 as ``far`` says: wet too when the cells lie together,
    dry when they lie far apart (patches smaller than their distance)."""

    def __init__(self, far: bool) -> None:
        self.far = far
        self.cell_xy = (np.array([0.0, 5000.0 if far else 0.0]), np.array([0.0, 0.0]))

    def realize(self, graph, r, settings):
        t = graph.C.astype(np.float64).copy()
        t[1] = np.inf  # b1, in the wet cell 0
        if not self.far:
            t[3] = np.inf  # b3, in cell 1: wet with cell 0
        state = np.array([1, 0 if self.far else 1], np.int8)
        return Realization(index=r, t_arc=t, wet_share=float(state.mean()), state=state)


@pytest.mark.parametrize("far", [False, True])
def test_the_spatial_belief_learns_from_near_cells_only(far):
    """One blocked arc says its cell is wet. Where the other wet-blocking arc lies in the
    same patch, the spatial belief avoids it as the global belief does (40 s, the route
    by V); where it lies far beyond the correlation length, only the global belief
    generalises (and detours: 40 s), while the spatial belief keeps the prior there and
    takes it (25 s), as the pooled hyperpath does."""
    plan = belief_plan()
    plan.graph.via_cell[:] = 0
    plan.graph.via_cell[3] = 1
    settings = EvaluationSettings(realizations=2, seed=2, wetness="patchy",
                                  wet_corr_length_m=500.0, **NODE)  # fmt: skip
    runs, _ = Evaluator(plan, PatchyWorld(far), settings).evaluate()
    by = runs.set_index(["strategy", "realization"])
    for r in (0, 1):
        assert by.loc[("hyperpath_belief", r), "time_s"] == pytest.approx(40.0)
        assert by.loc[("hyperpath_spatial", r), "time_s"] == pytest.approx(25.0 if far else 40.0)
        assert by.loc[("hyperpath_adaptive", r), "time_s"] == pytest.approx(25.0 if far else 45.0)


def test_the_spatial_belief_keeps_what_it_senses_without_a_hyperpath():
    """After backing out of a dead end the vehicle holds no hyperpath; what it senses
    there still moves its belief, and the next plan is priced under it."""
    from ugvplan.evaluation.evaluate import _SpatialBeliefPolicy

    plan = belief_plan()
    settings = EvaluationSettings(realizations=1, seed=2, wetness="patchy",
                                  wet_corr_length_m=500.0, **NODE)  # fmt: skip
    ev = Evaluator(plan, PatchyWorld(far=False), settings)
    policy = _SpatialBeliefPolicy(ev)
    assert policy.belief is not None
    policy.invalidate()
    assert policy.res is None
    t = plan.graph.C.astype(np.float64).copy()
    t[1] = np.inf  # b1 blocked: wet
    before = policy.belief.wet_probability(np.array([0]))[0]
    policy.sense(X, np.array([1, 2, 5]), np.array([1]), t)
    assert policy.belief.wet_probability(np.array([0]))[0] > before + 0.4
    assert policy.replan(X, np.isinf(t))
    assert policy.next(X, t, np.isinf(t)) == 5  # b3 blocks with b1: by V


@pytest.mark.parametrize("reach", [95.0, 100.0, 1e7])
def test_cells_within_reach_are_scipys(reach):
    """The spatial belief's buckets find the cells scipy's k-d tree finds within reach:
    on a lattice (cells at exactly the reach included) with random cells among it, and
    with a reach far beyond the cells' extent."""
    from scipy.spatial import cKDTree

    from ugvplan.evaluation.evaluate import _CellBuckets

    rng = np.random.default_rng(4)
    gx, gy = np.meshgrid(np.arange(40) * 50.0, np.arange(30) * 50.0 * np.sqrt(0.75))
    x = np.concatenate([gx.ravel(), rng.uniform(0, 2000, 300)]) + 377500.0
    y = np.concatenate([gy.ravel(), rng.uniform(0, 1300, 300)]) + 3798000.0
    buckets = _CellBuckets(x, y, reach)
    cells = rng.choice(x.size, 60, replace=False)
    source, around, d2 = buckets.within(cells)
    assert np.all(np.diff(source) >= 0)  # grouped by source, in the order of the cells
    near = cKDTree(np.column_stack([x, y])).query_ball_point(
        np.column_stack([x[cells], y[cells]]), reach
    )
    for k, c in enumerate(cells):
        mine = around[source == k]
        np.testing.assert_array_equal(np.sort(mine), np.sort(near[k]))
        np.testing.assert_array_equal(
            d2[source == k], (x[mine] - x[c]) ** 2 + (y[mine] - y[c]) ** 2
        )


def test_the_spatial_belief_is_the_global_one_for_one_patch():
    """With a correlation length far beyond the region, every cell's P(wet) is the
    global belief's after the same arcs; at a cell far beyond it, the prior."""
    from ugvplan.evaluation.evaluate import SoilBelief, SpatialSoilBelief
    from ugvplan.plan.planner import StateCosts

    rng = np.random.default_rng(5)
    n = 12
    C = rng.uniform(5, 20, (2, n))
    D = rng.uniform(0.5, 4, (2, n))
    pb = np.stack([np.zeros(n), rng.uniform(0, 0.8, n)])
    states = StateCosts(C=C, D=D, p_block=pb, mean=C)
    t = np.where(rng.random(n) < 0.3, np.inf, C[1] + 0.5 * D[1])
    cells = rng.integers(0, 4, n)
    x, y = np.array([0.0, 30.0, 60.0, 1e7]), np.zeros(4)
    one = SpatialSoilBelief(states, 0.3, cells, x, y, corr_length_m=1e12)
    far = SpatialSoilBelief(states, 0.3, cells, x, y, corr_length_m=10.0)
    glob = SoilBelief(states, 0.3)
    arcs = np.flatnonzero(cells < 3)
    for part in np.array_split(arcs, 3):
        one.update(part, t)
        far.update(part, t)
        b = glob.update(part, t)
    np.testing.assert_allclose(one.wet_probability(np.arange(4)), b, rtol=1e-9)
    assert far.wet_probability(np.array([3]))[0] == pytest.approx(0.3)


def _random_states_graph(
    graph: PlanningGraph,
    rng: np.random.Generator,
    n: int,
    dry_impassable: float,
    max_p_block: float,
) -> PlanningGraph:
    """``graph`` made of ``n`` arcs with random per-state costs: C in [1, 50] s and D in
    [0, 9] s per state, a share ``dry_impassable`` of the arcs impassable dry and 0.3 wet
    (D and p_block then inf and 1), p_block up to ``max_p_block``, random exposure; the
    pooled C the least of the states' (7 s where both are impassable)."""
    from ugvplan.plan.planner import StateCosts

    C = rng.uniform(1, 50, (2, n)).astype(np.float32)
    D = rng.uniform(0, 9, (2, n)).astype(np.float32)
    if dry_impassable:
        C[0, rng.random(n) < dry_impassable] = np.inf
    C[1, rng.random(n) < 0.3] = np.inf
    D[~np.isfinite(C)] = np.inf
    pb = np.where(np.isfinite(C), rng.uniform(0, max_p_block, (2, n)), 1.0).astype(np.float32)
    pooled = np.fmin(C[0], C[1])
    pooled[~np.isfinite(pooled)] = 7.0
    states = StateCosts(C=C, D=D, p_block=pb, mean=C)
    return replace(graph, C=pooled, D=np.zeros(n, np.float32), p_block=pb.mean(axis=0),
                   p=rng.uniform(0, 1, n).astype(np.float32), R_max=np.zeros(n, np.float32),
                   allowed=np.ones(n, bool), states=states)  # fmt: skip


def test_prices_under_a_mixed_belief_as_the_formula_says():
    """Pricing under a belief that mixes the states (one pass over the arcs) against the
    formula written out in arrays: every weight on either side of ε, arcs impassable
    dry, wet or in both states; exactly equal, float32 rounding included."""
    from ugvplan.plan.planner import BELIEF_EPS

    plan = belief_plan()
    options = plan.options
    rng = np.random.default_rng(11)
    n = 4000
    g = _random_states_graph(plan.graph, rng, n, dry_impassable=0.2, max_p_block=0.6)
    assert g.states is not None
    C, D, pb, pooled = g.states.C, g.states.D, g.states.p_block, g.C
    eps = BELIEF_EPS
    wet = rng.choice([0.0, eps / 2, eps, 0.3, 0.5, 0.9, 1 - eps, 1 - eps / 2, 1.0], n)
    wet[: n // 2] = rng.uniform(0, 1, n // 2)
    priced = g.under_belief(wet, options)

    w = np.where(wet <= eps, 0.0, np.where(wet >= 1 - eps, 1.0, wet))
    dry, wetw = w < 1, w > 0
    p_block = ((1 - w) * pb[0] + w * pb[1]).astype(np.float32)
    with np.errstate(invalid="ignore"):
        least = np.minimum(np.where(dry, C[0], np.inf), np.where(wetw, C[1], np.inf))
        top = [np.where(m & np.isfinite(C[k]), C[k] + D[k], -np.inf)
               for k, m in enumerate((dry, wetw))]  # fmt: skip
    passable = np.isfinite(least)
    assert passable.any() and not passable.all()
    np.testing.assert_array_equal(priced.C, np.where(passable, least, pooled))
    np.testing.assert_array_equal(priced.D, np.where(passable, np.maximum(*top) - least, np.inf))
    np.testing.assert_array_equal(priced.p_block, p_block)
    allowed = allowed_arcs(p_block, g.R_max, options) & passable
    np.testing.assert_array_equal(priced.allowed, allowed)
    assert priced.C.dtype == priced.D.dtype == priced.p_block.dtype == np.float32


def test_prices_updated_where_the_belief_changed_equal_prices_afresh():
    """:class:`BeliefPrices` re-priced where the belief of a place moved equals the arcs
    priced afresh at their places' P(wet) (:meth:`PlanningGraph.under_belief` and
    :func:`arc_costs`) to the last bit, after each of a run of updates: small patches, a
    belief made certain everywhere (the state's own arrays) and mixed again; so do the
    costs per second of any arcs; a place no arc is priced at weighs nothing; and the
    record of the arcs re-priced since the last search, with the least cost each had."""
    from ugvplan.plan.planner import BeliefPrices, arc_costs, cost_factor

    plan = belief_plan()
    options = plan.options
    rng = np.random.default_rng(12)
    n, places = 3000, 401
    g = _random_states_graph(plan.graph, rng, n, dry_impassable=0.0, max_p_block=0.8)
    assert g.states is not None
    C, D, pb = g.states.C, g.states.D, g.states.p_block
    place = rng.integers(0, places - 1, n)  # the last place: no arc
    wet = np.full(places, 0.5)
    prices = BeliefPrices(g, options, wet, place)
    assert prices.take_changes() is None  # priced afresh: every arc
    states_before = (C.copy(), D.copy(), pb.copy())
    for step in range(9):
        costs_before = prices.costs.copy()
        if step == 4:
            moved = np.arange(places - 1)
            wet[moved] = 0.0  # certain: dry everywhere an arc is priced ...
        elif step == 5:
            moved = np.array([places - 1])
            wet[moved] = 0.5  # ... and still so: the place without arcs does not count
        else:
            moved = rng.choice(places, 40, replace=False)
            wet[moved] = rng.uniform(0, 1, moved.size)
        done = prices.update(moved, wet[moved])
        assert isinstance(done, slice) == (step in (4, 5, 6))  # to, at and from certainty
        changes = prices.take_changes()  # what a search reusing the last one must know
        if not isinstance(done, slice):
            # each arc of the moved places once, place by place
            np.testing.assert_array_equal(np.sort(done), np.flatnonzero(np.isin(place, moved)))
            np.testing.assert_array_equal(
                place[done], np.repeat(moved, np.bincount(place, minlength=places)[moved])
            )
            assert changes is not None
            np.testing.assert_array_equal(changes[0], done)
            floor = np.minimum(costs_before[done], prices.costs[done])
            np.testing.assert_array_equal(changes[1], floor)
        else:
            assert changes is None
        fresh = g.under_belief(wet[place], options)
        for name in ("C", "D", "p_block", "allowed"):
            np.testing.assert_array_equal(getattr(prices.graph, name), getattr(fresh, name))
        costs = arc_costs(fresh, options)
        np.testing.assert_array_equal(prices.costs, costs)
        some = rng.choice(n, 50, replace=False)
        every = cost_factor(fresh.C, costs)
        np.testing.assert_array_equal(prices.cost_factor(some), every[some])
    for before, now in zip(states_before, (C, D, pb), strict=True):
        np.testing.assert_array_equal(before, now)  # the states' own arrays untouched
    with pytest.raises(ValueError, match="one index per arc"):
        BeliefPrices(g, options, wet, place[:-1])


def test_prices_under_a_belief_by_hand():
    """A certain belief gives the state's own costs (its blocked arcs not allowed); an
    even one the pooled blocking probability, the least C and the largest C + D."""
    plan = belief_plan()
    g, options = plan.graph, plan.options
    st = g.states
    for state, w in ((0, 0.0), (1, 0.995)):  # within ε of 1: certain
        priced = g.under_belief(np.full(g.n_arcs, w), options)
        own = np.isfinite(st.C[state])
        np.testing.assert_array_equal(priced.C[own], st.C[state][own].astype(np.float32))
        np.testing.assert_array_equal(priced.D[own], st.D[state][own].astype(np.float32))
        np.testing.assert_array_equal(priced.p_block, st.p_block[state])
        np.testing.assert_array_equal(priced.allowed, own)
        assert g.in_state(state, options).wet_probability == state
    half = g.under_belief(np.full(g.n_arcs, 0.5), options)
    np.testing.assert_allclose(half.p_block, g.p_block)
    np.testing.assert_allclose(half.C, B_C)  # the dry C: the least
    np.testing.assert_allclose(half.D, 0.1, rtol=1e-6)  # wet blocks: the dry spread only
    assert half.allowed.all()
