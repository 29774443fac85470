"""Tests of the route profiles: values against the route's own points and arcs."""

from __future__ import annotations

import numpy as np
import pytest
from affine import Affine
from conftest import computed_region
from pyproj import CRS

from ugvplan.io.raster import Dem, bilinear
from ugvplan.plan.mission import plan_region_mission, read_region
from ugvplan.plan.planner import Plan, RegionData
from ugvplan.plan.profile import PROFILE_COLUMNS, route_profile, route_profiles


def tilted_dem() -> Dem:
    """A plane rising 0.1 m per metre east and 0.05 per metre north over the region."""
    x, y = np.meshgrid(500000.5 + np.arange(60), 4000059.5 - np.arange(60))
    z = 100.0 + 0.1 * (x - 500000.0) + 0.05 * (y - 4000000.0)
    return Dem(z, Affine(1, 0, 500000, 0, -1, 4000060), CRS.from_epsg(32611), "plane")


@pytest.fixture(scope="module")
def planned(tmp_path_factory, hmmwv, soils) -> tuple[Plan, RegionData]:
    data = read_region(computed_region(tmp_path_factory.mktemp("region"), hmmwv, soils))
    plan = plan_region_mission(data, (500010.0, 4000010.0), (500050.0, 4000050.0), 10.0)
    return plan, data


def test_a_profile_follows_the_route_s_own_points(planned) -> None:
    plan, data = planned
    dem = tilted_dem()
    arcs = plan.route_arcs
    df = route_profile(plan, data, dem, arcs)
    assert tuple(df.columns) == PROFILE_COLUMNS
    g = plan.graph
    # the start and goal centres and every crossed cell's centre are points, in order
    centres = df[df["cell"] >= 0]
    crossed = [g.start_cell, *g.via_cell[arcs[1:-1]], g.goal_cell]
    assert centres["cell"].tolist() == [int(c) for c in crossed]
    cx, cy = data.cells["x"].to_numpy(), data.cells["y"].to_numpy()
    np.testing.assert_allclose(centres["x"], cx[crossed])
    np.testing.assert_allclose(centres["y"], cy[crossed])
    # the link midpoints are the heads of the arcs before the last
    mids = df[df["cell"] < 0]
    np.testing.assert_allclose(mids[["x", "y"]].to_numpy(), g.link_xy[g.head[arcs[:-1]]])
    # elevation is the DEM at the points (bilinear: the plane itself)
    z = df["elevation_m"].to_numpy()
    np.testing.assert_array_equal(z, bilinear(dem.z, dem.transform, df["x"], df["y"]))
    np.testing.assert_allclose(z, 100 + 0.1 * (df["x"] - 500000) + 0.05 * (df["y"] - 4000000))
    d = df["distance_m"].to_numpy()
    assert d[0] == 0 and (np.diff(d) > 0).all()
    np.testing.assert_allclose(d[-1], g.length_m[arcs].sum(), rtol=1e-6)
    np.testing.assert_allclose(df["slope_pct"][:-1], 100 * np.diff(z) / np.diff(d))
    # time: 0 at the start, Σ C of the route's arcs at the goal, increasing
    t = df["time_s"].to_numpy()
    assert t[0] == 0 and (np.diff(t) > 0).all()
    np.testing.assert_allclose(t[-1], g.C[arcs].astype(np.float64).sum(), rtol=1e-12)
    np.testing.assert_allclose(t[-1], plan.summary["most_likely_route"]["time_s"], rtol=1e-6)
    # the segment values are those of the arc each segment lies in
    seg = df.iloc[:-1]
    a = seg["arc"].to_numpy()
    assert set(a) == set(arcs.tolist())
    np.testing.assert_allclose(seg["p_block"], g.p_block[a])
    np.testing.assert_allclose(seg["p"], g.p[a])
    np.testing.assert_allclose(seg["speed_mps"], g.length_m[a] / g.C[a], rtol=1e-6)
    assert df.iloc[-1][["slope_pct", "speed_mps", "p_block", "p"]].isna().all()
    assert df["arc"].iloc[-1] == -1


def test_every_route_of_the_plan_is_profiled(planned) -> None:
    plan, data = planned
    profiles = route_profiles(plan, data, tilted_dem())
    assert list(profiles) == [
        "most_likely_route",
        "fastest_C",
        "fastest_C_allowed",
        "fastest_C_plus_D",
    ]
    for name, arcs in plan.baselines.items():
        t = profiles[name]["time_s"].iloc[-1]
        np.testing.assert_allclose(t, plan.summary["baselines"][name]["time_s"], rtol=1e-6)
        assert profiles[name]["arc"].iloc[:-1].isin(arcs).all()


def test_no_route_is_an_empty_profile(planned) -> None:
    plan, data = planned
    df = route_profile(plan, data, tilted_dem(), np.empty(0, np.int64))
    assert df.empty and tuple(df.columns) == PROFILE_COLUMNS


def test_a_plan_folder_with_a_dem_gets_elevations_and_its_profile(planned, tmp_path) -> None:
    import gpxpy
    import pandas as pd

    from ugvplan.plan.mission import write_plan

    plan, data = planned
    dem = tilted_dem()
    write_plan(plan, data, tmp_path, dem=dem)
    assert (tmp_path / "profile.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    profile = route_profile(plan, data, dem, plan.route_arcs)
    centres = profile[profile["cell"] >= 0]
    way = pd.read_csv(tmp_path / "waypoints.csv")
    np.testing.assert_allclose(way[["x", "y"]], centres[["x", "y"]], atol=1e-3)
    np.testing.assert_allclose(way["z"], centres["elevation_m"], atol=0.005)
    np.testing.assert_allclose(way["time_s"], centres["time_s"], atol=1e-3)
    gpx = gpxpy.parse((tmp_path / "routes.gpx").read_text())
    assert gpx.routes[0].name == "most_likely_route"
    ele = [p.elevation for p in gpx.routes[0].points]
    np.testing.assert_allclose(ele, centres["elevation_m"], atol=0.005)
    for rte in gpx.routes:
        assert all(p.elevation is not None and p.time is not None for p in rte.points)


def test_a_plan_folder_without_a_dem_has_no_profile(planned, tmp_path) -> None:
    import pandas as pd

    from ugvplan.plan.mission import write_plan

    plan, data = planned
    write_plan(plan, data, tmp_path)
    assert not (tmp_path / "profile.png").exists()
    assert pd.read_csv(tmp_path / "waypoints.csv")["z"].isna().all()
