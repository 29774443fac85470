"""Real-world inputs through the pipeline: DEMs as downloaded, no-go areas, roads, exports."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import rasterio
import rasterio.warp
import shapely
from conftest import DATA, region_costs, write_dem

from ugvplan.io.dem_prepare import prepare_dem, target_crs
from ugvplan.plan.mission import export_routes
from ugvplan.plan.planner import PlannerOptions, RegionData, plan_mission
from ugvplan.terrain.grid import locate_cell, tessellate
from ugvplan.terrain.roads import load_roads

GEO = DATA / "geographic"
BOX = [394300, 3797400, 396600, 3799700]


def test_a_geographic_dem_gives_the_cells_of_its_hand_reprojected_copy(tmp_path):
    src = GEO / "bigtujunga_srtm1_4326.tif"
    prepare_dem([src], tmp_path / "prepared.tif")
    with rasterio.open(tmp_path / "prepared.tif") as p, rasterio.open(src) as s:
        hand = np.full((p.height, p.width), np.nan, dtype="float32")
        src_z = s.read(1).astype("float32")
        src_z[src_z == s.nodata] = np.nan
        rasterio.warp.reproject(
            src_z, hand, src_transform=s.transform, src_crs=s.crs, dst_transform=p.transform,
            dst_crs=p.crs, resampling=rasterio.warp.Resampling.bilinear, src_nodata=np.nan,
            dst_nodata=np.nan,
        )  # fmt: skip
        t, crs, nodata = p.transform, p.crs, p.nodata
    write_dem(tmp_path / "hand.tif", hand, t.c, t.f, t.a, crs, nodata)
    a = tessellate(tmp_path / "prepared.tif", region=BOX, spacing=30.0, soil="GF")
    b = tessellate(tmp_path / "hand.tif", region=BOX, spacing=30.0, soil="GF")
    assert len(a.cells) > 5000
    pd.testing.assert_frame_equal(a.cells[["q", "r"]], b.cells[["q", "r"]])
    np.testing.assert_allclose(a.cells["z"], b.cells["z"], atol=0.05)
    assert target_crs([src]).to_epsg() == 32611


def test_two_tiles_give_the_cells_of_the_merged_raster(tmp_path):
    tiles = sorted((GEO / "tiles").glob("*.tif"))
    assert len(tiles) == 2
    prepare_dem(tiles, tmp_path / "tiles.tif")
    prepare_dem([GEO / "bigtujunga_srtm1_4326.tif"], tmp_path / "one.tif")
    a = tessellate(tmp_path / "tiles.tif", region=BOX, spacing=30.0, soil="GF")
    b = tessellate(tmp_path / "one.tif", region=BOX, spacing=30.0, soil="GF")
    pd.testing.assert_frame_equal(
        a.cells.drop(columns="geometry"), b.cells.drop(columns="geometry")
    )


# --- no-go areas and roads on a flat square ------------------------------------------------

X0, Y0, S = 500000.0, 4000000.0, 10.0


@pytest.fixture(scope="module")
def flat(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("inputs")
    return write_dem(tmp / "flat.tif", np.full((200, 400), 100.0), x0=X0, y_top=Y0 + 200)


def _plan(dem, hmmwv, soils, start, goal, params=None, **kw):
    graph = tessellate(dem, spacing=S, soil=kw.pop("soil", "CL"), **kw)
    costs, half = region_costs(graph, [graph.cells["z"].to_numpy()], hmmwv, soils, params)
    n = len(graph.cells)
    risk = pd.DataFrame({"cell": np.arange(n), "R": 0.0, "p_mean": 0.0, "p_any": 0.0})
    data = RegionData(graph, costs, half, risk)
    s, g = locate_cell(graph, *start), locate_cell(graph, *goal)
    opts = PlannerOptions(tradeoff_weights=())
    v_max = params.v_max_mps if params and params.v_max_mps else hmmwv.v_max_mps
    return graph, data, plan_mission(data, s, g, v_max, opts)


def test_a_no_go_polygon_across_the_corridor_forces_the_route_around(flat, hmmwv, soils):
    start, goal = (X0 + 30, Y0 + 100), (X0 + 170, Y0 + 100)
    _, _, free = _plan(flat, hmmwv, soils, start, goal)
    wall = shapely.box(X0 + 95, Y0 + 40, X0 + 105, Y0 + 200)  # open only in the south
    graph, _, plan = _plan(flat, hmmwv, soils, start, goal, no_go=wall)
    assert graph.cells["no_go"].any() and graph.links["no_go"].any()
    route = np.asarray(plan.summary["most_likely_route"]["cells"])
    y = graph.cells["y"].to_numpy()
    assert y[route].min() < Y0 + 45  # through the gap
    assert not graph.cells["no_go"].to_numpy()[route].any()
    assert plan.summary["strategy"]["expected_time_s"] > free.summary["strategy"]["expected_time_s"]
    # no arc with flow crosses the wall (ring-2 links between wall cells included)
    gr = plan.graph
    used = gr.ref[(plan.result.P > 0) & (gr.kind == 0)]
    blocked = graph.links["no_go"].to_numpy()
    man = graph.maneuvers
    assert not blocked[man["in_link"].to_numpy()[used]].any()


def _road_layer(tmp_path, speed_kmh):
    import geopandas as gpd

    line = shapely.LineString([(X0 + 15, Y0 + 110), (X0 + 385, Y0 + 110)])
    gpd.GeoDataFrame({"class": ["track"]}, geometry=[line], crs="EPSG:32611").to_file(
        tmp_path / "road.geojson"
    )
    return load_roads(tmp_path / "road.geojson", "class", {"track": {"speed_kmh": speed_kmh}},
                      "EPSG:32611")  # fmt: skip


def test_a_road_speeds_up_a_route_that_follows_it(flat, hmmwv, soils, tmp_path):
    """Peat stops a vehicle slowly: with a 30 m/s top speed the braking limit holds it to
    16 m/s off the road, while a gravel track 10 m north of the straight line allows 19 m/s
    (a 90 km/h class): the route takes the track. A 5 km/h class is ignored, the terrain
    being faster."""
    from ugvplan.models.mobility import ModelParams

    fast_vehicle = ModelParams(v_max_mps=30.0)
    start, goal = (X0 + 20, Y0 + 100), (X0 + 380, Y0 + 100)
    kw = dict(soil="PT", params=fast_vehicle)
    _, _, off = _plan(flat, hmmwv, soils, start, goal, **kw)
    graph, data, fast = _plan(
        flat, hmmwv, soils, start, goal, roads=_road_layer(tmp_path, 90), **kw
    )
    assert np.isfinite(graph.links["road_speed_mps"]).sum() > 20
    assert fast.summary["most_likely_route"]["road_share"] > 0.5
    t_off = off.summary["strategy"]["expected_time_s"]
    assert fast.summary["strategy"]["expected_time_s"] < 0.95 * t_off
    _, _, slow = _plan(flat, hmmwv, soils, start, goal, roads=_road_layer(tmp_path, 5), **kw)
    assert slow.summary["most_likely_route"]["road_share"] == 0
    assert slow.summary["strategy"]["expected_time_s"] == pytest.approx(t_off, rel=1e-6)
    # the exported routes: most likely first, cumulative time ending at its time on C
    routes = export_routes(fast, data)
    assert routes[0].name == "most_likely_route"
    assert routes[0].time_s[-1] == pytest.approx(fast.summary["most_likely_route"]["time_s"])
    assert np.all(np.diff(routes[0].time_s) > 0)
