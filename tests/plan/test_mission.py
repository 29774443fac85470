"""Reading a region's results for planning: every table is checked against the graph."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import computed_region

from ugvplan.errors import InputError
from ugvplan.io.files import write_table
from ugvplan.plan.mission import REGION_FILES, plan_region_mission, read_region


@pytest.fixture(scope="module")
def region(tmp_path_factory, hmmwv, soils) -> Path:
    """A results folder of a flat 60 m square at 10 m spacing (one member)."""
    return computed_region(tmp_path_factory.mktemp("region"), hmmwv, soils)


def _copy(region: Path, tmp_path: Path) -> Path:
    out = tmp_path / "r"
    shutil.copytree(region, out)
    return out


def _fails(base: Path, key: str) -> str:
    path = base / REGION_FILES[key][0]
    with pytest.raises(InputError) as err:
        read_region(base)
    msg = str(err.value)
    assert msg.startswith(f"{path}: ") and "\n" not in msg, msg
    assert msg.endswith("; delete it and re-run the workflow") or "re-run the workflow" in msg
    return msg


def test_the_region_reads(region: Path) -> None:
    data = read_region(region)
    assert len(data.costs) == len(data.maneuvers) and len(data.risk) == len(data.cells)


@pytest.mark.parametrize("key", ["costs", "half_costs", "risk", "maneuvers", "links"])
def test_a_truncated_table_is_named_with_its_fix(region: Path, tmp_path: Path, key) -> None:
    base = _copy(region, tmp_path)
    path = base / REGION_FILES[key][0]
    path.write_bytes(path.read_bytes()[:500])
    assert "not a Parquet file (truncated or corrupted" in _fails(base, key)


def test_a_short_cost_table_is_named_not_broadcast(region: Path, tmp_path: Path) -> None:
    """A maneuver_costs.parquet of fewer rows than the graph's maneuvers (valid Parquet)
    used to crash the plan with a numpy broadcast error."""
    base = _copy(region, tmp_path)
    n = len(pd.read_parquet(base / "grid" / "maneuvers.parquet"))
    costs = pd.read_parquet(base / "maneuver_costs.parquet")
    write_table(costs.iloc[: n - 7], base / "maneuver_costs.parquet")
    msg = _fails(base, "costs")
    assert f"{n - 7:,} rows, the graph has {n:,} maneuvers" in msg
    write_table(costs, base / "maneuver_costs.parquet")
    half = pd.read_parquet(base / "half_costs.parquet")
    write_table(pd.concat([half, half.iloc[:3]]), base / "half_costs.parquet")
    assert f"{len(half) + 3:,} rows, the graph has {len(half):,} links" in _fails(
        base, "half_costs"
    )


def test_a_table_with_other_columns_is_named(region: Path, tmp_path: Path) -> None:
    base = _copy(region, tmp_path)
    costs = pd.read_parquet(base / "maneuver_costs.parquet")
    write_table(costs.rename(columns={"D_wet_s": "delay"}), base / "maneuver_costs.parquet")
    assert "missing column D_wet_s" in _fails(base, "costs")
    risk = pd.read_parquet(base / "risk.parquet").drop(columns="cell")
    write_table(risk, base / "risk.parquet")
    write_table(costs, base / "maneuver_costs.parquet")
    assert "missing column cell" in _fails(base, "risk")


def test_graph_tables_of_different_runs_are_named(region: Path, tmp_path: Path) -> None:
    base = _copy(region, tmp_path)
    links = pd.read_parquet(base / "grid" / "links.parquet")
    write_table(links.iloc[:-5], base / "grid" / "links.parquet")
    msg = _fails(base, "links")
    assert f"{len(links) - 5:,} links, but maneuvers.parquet refers to link" in msg
    assert f"delete {base / 'grid'} and re-run the workflow" in msg


def test_a_start_that_is_not_a_point_is_named(region: Path) -> None:
    data = read_region(region)
    with pytest.raises(InputError, match=r"^start: point \(inf, inf\) is not a finite point"):
        plan_region_mission(data, (np.inf, np.inf), (500030.0, 4000030.0), 10.0)


def test_a_plan_released_for_writing_writes_the_same_files(region: Path, tmp_path: Path) -> None:
    """Once a plan is made, what only further searches use goes before it is written
    (Plan.release_search: the search structures, the soil states' hyperpaths): the plan
    folder is the same file for file, and a search with the released planner raises."""
    from ugvplan.plan.mission import plan_legs, write_plan
    from ugvplan.settings import Mission

    data = read_region(region)
    start, goal = (500010.0, 4000010.0), (500050.0, 4000050.0)
    kept = plan_region_mission(data, start, goal, 10.0)
    released = plan_region_mission(data, start, goal, 10.0)
    assert released.states  # the contingency's routes are written from the states
    released.release_search()
    # a plan whose states keep their routes alone as they are planned (plan_and_write's)
    (routes_only,) = plan_legs(data, Mission(start=start, goals=(goal,)), 10.0, keep_states=False)
    assert routes_only.summary["contingency"] == kept.summary["contingency"]
    for plan in (released, routes_only):
        assert set(plan.states) == set(kept.states)
        assert all(sp.result is None for sp in plan.states.values())
    routes_only.release_search()
    for name, plan in (("kept", kept), ("released", released), ("routes_only", routes_only)):
        write_plan(plan, data, tmp_path / name)
    for other in ("released", "routes_only"):
        for f in ("waypoints.csv", "routes.gpx", "routes.kml"):
            assert (tmp_path / "kept" / f).read_bytes() == (tmp_path / other / f).read_bytes(), f
        summary = json.loads((tmp_path / other / "summary.json").read_text())
        summary["work"].pop("planning_time_s", None)  # plan_legs times its legs
        expected = json.loads((tmp_path / "kept" / "summary.json").read_text())
        assert json.dumps(summary) == json.dumps(expected)  # key order too
        pd.testing.assert_frame_equal(
            pd.read_parquet(tmp_path / "kept" / "hyperpath.parquet"),
            pd.read_parquet(tmp_path / other / "hyperpath.parquet"),
        )
    assert "route_if_dry" in (tmp_path / "released" / "routes.gpx").read_text()
    with pytest.raises(RuntimeError, match="released"):
        released.planner.hyperpath()
