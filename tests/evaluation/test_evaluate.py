"""Held-out evaluation: strategies driven through realizations the planner never saw."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from conftest import DATA, REPO, region_costs

from ugvplan.errors import InputError
from ugvplan.evaluation.evaluate import (
    STRATEGIES,
    EvaluationSettings,
    Evaluator,
    Realization,
    TerrainWorld,
)
from ugvplan.io.raster import read_dem
from ugvplan.models.dem_error import HELD_OUT, MemberSettings
from ugvplan.models.travel_times import GraphArrays
from ugvplan.plan.planner import (
    KIND_ARRIVE,
    KIND_DEPART,
    PlannerOptions,
    PlanningGraph,
    RegionData,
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
    """Realized times = C, with a1 blocked in even realizations and a4 in odd ones."""

    link_flanks = np.full((2, 2), -1, dtype=np.int32)
    link_length_m = np.array([100.0, 100.0])

    def realize(self, graph, r, settings):
        t = graph.C.astype(np.float64).copy()
        t[1 if r % 2 == 0 else 4] = np.inf
        return Realization(index=r, t_arc=t, wet_share=0.0)

    def detect(self, real, cells, settings):
        return np.zeros(cells.size), np.zeros(cells.size)


def test_known_answer_on_a_hand_made_network():
    plan = hand_plan()
    # the hyperpath goes by Y and keeps both of Y's ways to the goal
    assert plan.result.P[3] == pytest.approx(1.0) and plan.result.P[0] == 0
    assert plan.result.P[4] > 0 and plan.result.P[5] > 0
    runs, m = Evaluator(plan, HandWorld(), EvaluationSettings(realizations=20, seed=3)).evaluate()
    assert m["hyperpath_adaptive"]["arrived_fraction"] == 1.0
    assert m["hyperpath_adaptive"]["time_mean_s"] == pytest.approx(22.0)  # 21 or 23
    assert m["fastest_C"]["arrived_fraction"] == 1.0
    assert m["fastest_C"]["time_mean_s"] == pytest.approx(55.0)  # 20 or 10 + 80
    assert m["fastest_C"]["replans_mean"] == pytest.approx(0.5)
    assert m["hyperpath_adaptive"]["time_mean_s"] < m["fastest_C"]["time_mean_s"]
    assert m["most_likely_route"]["time_mean_s"] == pytest.approx(23.0)
    assert m["oracle"]["time_mean_s"] == pytest.approx(20.5)
    _oracle_is_a_lower_bound(runs)
    for name in STRATEGIES:
        assert m[name]["exposure_mean_s"] == 0 and m[name]["p_seen"] == 0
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
            return Realization(index=r, t_arc=t, wet_share=0.0)

    runs, _ = Evaluator(plan, DeadEnd(), EvaluationSettings(realizations=2, seed=1)).evaluate()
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
            return Realization(index=r, t_arc=t, wet_share=0.0)

    ev = Evaluator(plan, BothBlocked(), EvaluationSettings(realizations=4, seed=1))
    blocked = np.zeros(TAIL.size, bool)
    blocked[1] = True
    assert ev.planner.hyperpath(origin=X, blocked=blocked).status != "ok"
    runs, m = ev.evaluate()
    for name in STRATEGIES:
        assert m[name]["arrived_fraction"] == 1.0, name
    # both go by X (a1 is the quicker allowed way), find a1 blocked and, re-planning from
    # X, take the left-out long way a2: 10 + 80 s, one re-plan
    for name in ("hyperpath_adaptive", "fastest_C_plus_D"):
        assert m[name]["time_mean_s"] == pytest.approx(90.0), name
        assert m[name]["replans_mean"] == pytest.approx(1.0), name
    _oracle_is_a_lower_bound(runs)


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


def test_exposure_is_zero_with_observers_that_see_nothing(lidar, hmmwv, soils):
    blind = pd.DataFrame({"x": [429270.0], "y": [5150500.0], "height_m": [1.5],
                          "max_range_m": [5.0]})  # fmt: skip
    world = _world(lidar, hmmwv, soils, blind)
    runs, m = Evaluator(lidar[3], world, EvaluationSettings(realizations=3, seed=2)).evaluate()
    assert (runs.loc[runs.arrived, "exposure_s"] == 0).all()
    assert all(m[name]["p_seen"] == 0 for name in STRATEGIES)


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
         "regret_s": 0.0, "exposure_s": 1.0, "observer_seconds": 1.0, "p_detected": 0.1,
         "replans": 0}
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
