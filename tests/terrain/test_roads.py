"""Tests of roads and trails: loading line layers and finding the links that follow them."""

from __future__ import annotations

import math

import geopandas as gpd
import numpy as np
import pandas as pd
import pytest
import shapely
from conftest import DATA, hex_lattice, write_dem, write_raw_geojson

from ugvplan.errors import InputError
from ugvplan.io.raster import read_dem
from ugvplan.terrain.roads import load_roads, road_class_names, road_links

S = 30.0
CRS = "EPSG:32611"
CLASSES = {"track": {"speed_kmh": 36}, "trail": {"speed_kmh": 18}}


BOX = (500_000.0, 3_999_990.0, 500_600.0, 4_000_440.0)


def lattice(box=BOX, spacing=S):
    """Centroids and 12-connected directed links (from, to, direction k); no hexagons."""
    x, y, _, frm, to, k = hex_lattice(box, spacing)
    return x, y, None, frm, to, k


def roads_gdf(lines, classes, crs=CRS):
    cat = pd.Categorical(classes, categories=list(CLASSES))
    speed = np.array([CLASSES[c]["speed_kmh"] / 3.6 for c in classes])
    return gpd.GeoDataFrame({"road_class": cat, "speed_mps": speed}, geometry=lines, crs=crs)


def column(x):
    """The x of a column of centroids in the middle of the lattice."""
    xs = np.unique(np.round(x, 6))
    return float(xs[len(xs) // 2])


def test_a_road_along_a_column_marks_exactly_its_links():
    x, y, _, frm, to, k = lattice()
    xc = column(x)
    road = shapely.LineString([(xc, y.min() - 100), (xc, y.max() + 100)])
    speed, cls = road_links(x, y, frm, to, roads_gdf([road], ["track"]), S / 2)
    along = np.isclose(x[frm], xc) & np.isclose(x[to], xc) & (np.abs(y[to] - y[frm]) < S + 1)
    np.testing.assert_array_equal(cls >= 0, along)
    assert along.sum() >= 20
    assert set(k[along]) == {0, 6}  # north and south: both directions
    np.testing.assert_allclose(speed[along], 10.0)  # 36 km/h
    assert np.isnan(speed[~along]).all() and (cls[~along] == -1).all()
    assert cls.dtype == np.int16 and speed.dtype == np.float64
    # The crossing links (ring-2 at 90°/270° over the road) and those leaving it are off-road.
    crossing = (np.minimum(x[frm], x[to]) < xc - 1) & (np.maximum(x[frm], x[to]) > xc + 1)
    leaving = np.isclose(x[frm], xc) & ~np.isclose(x[to], xc)
    assert crossing.sum() > 10 and (cls[crossing | leaving] == -1).all()


def test_a_road_square_across_links_is_not_followed():
    """A road at 150° crosses the 60° ring-1 links square-on through their midpoints: with a
    tolerance just above s/2 every sample point is in reach, but the direction rule says no."""
    x, y, _, frm, to, k = lattice()
    i = np.flatnonzero(k == 2)[len(np.flatnonzero(k == 2)) // 2]
    mx, my = 0.5 * (x[frm[i]] + x[to[i]]), 0.5 * (y[frm[i]] + y[to[i]])
    u = np.array([math.sin(math.radians(150)), math.cos(math.radians(150))])
    road = shapely.LineString(
        [(mx - 300 * u[0], my - 300 * u[1]), (mx + 300 * u[0], my + 300 * u[1])]
    )
    tol = S / 2 + 0.5
    f = np.linspace(0, 1, 5)
    samples = shapely.points(
        x[frm[i]] + f * (x[to[i]] - x[frm[i]]), y[frm[i]] + f * (y[to[i]] - y[frm[i]])
    )
    assert (shapely.distance(samples, road) <= tol).all()  # rule 1 alone would accept it
    _, cls = road_links(x, y, frm, to, roads_gdf([road], ["trail"]), tol)
    assert cls[i] == -1
    # Links along the road (bearing 150°/330°, ring-2) near it are followed.
    assert (cls[np.isin(k, (5, 11))] == 1).sum() >= 10  # class 1: trail
    assert not (cls[np.isin(k, (2, 8))] >= 0).any()


def test_joints_between_features_and_the_fastest_class():
    x, y, _, frm, to, _ = lattice()
    xc = column(x)
    y_mid = float(np.median(y[np.isclose(x, xc)])) + S / 2  # a joint between two centroids
    south = shapely.LineString([(xc, y.min() - 100), (xc, y_mid)])
    north = shapely.LineString([(xc, y_mid), (xc, y.max() + 100)])
    trail = shapely.LineString([(xc, y.min() - 100), (xc, y.max() + 100)])
    one = road_links(x, y, frm, to, roads_gdf([south, north], ["trail", "trail"]), S / 2)
    whole = road_links(x, y, frm, to, roads_gdf([trail], ["trail"]), S / 2)
    np.testing.assert_array_equal(one[1], whole[1])  # the link over the joint is kept
    np.testing.assert_allclose(one[0], whole[0], equal_nan=True)
    both = roads_gdf([trail, south], ["trail", "track"])
    speed, cls = road_links(x, y, frm, to, both, S / 2)
    names = road_class_names(both)
    assert names == ["track", "trail"]
    on = cls >= 0
    south_links = on & (np.maximum(y[frm], y[to]) <= y_mid)
    assert south_links.any() and (cls[south_links] == 0).all()
    np.testing.assert_allclose(speed[south_links], 10.0)  # track beats trail
    assert (cls[on & ~south_links] == 1).all()
    np.testing.assert_allclose(speed[on & ~south_links], 5.0)


def test_road_links_edge_cases():
    x, y, _, frm, to, _ = lattice()
    empty = roads_gdf([], [])
    speed, cls = road_links(x, y, frm, to, empty, S / 2)
    assert np.isnan(speed).all() and (cls == -1).all()
    far = roads_gdf([shapely.LineString([(0, 0), (10, 10)])], ["track"])
    assert (road_links(x, y, frm, to, far, S / 2)[1] == -1).all()
    with pytest.raises(InputError, match=r"roads\.tolerance_m: 0 must be > 0"):
        road_links(x, y, frm, to, far, 0)


# --------------------------------------------------------------------------- load


def test_load_roads_reprojects_and_assigns_speeds(tmp_path):
    lines = [
        shapely.LineString([(395_000, 3_798_000), (395_500, 3_798_000)]),
        shapely.MultiLineString([[(395_000, 3_798_100), (395_200, 3_798_300)]]),
    ]
    gpd.GeoDataFrame(
        {"highway": ["track", " trail"], "ref": ["A", "B"]}, geometry=lines, crs=CRS
    ).to_crs(4326).to_file(tmp_path / "r.gpkg")
    roads = load_roads(tmp_path / "r.gpkg", "highway", CLASSES, CRS)
    assert list(roads.columns) == ["road_class", "speed_mps", "geometry"]
    assert list(roads["road_class"].astype(str)) == ["track", "trail"]
    np.testing.assert_allclose(roads["speed_mps"], [10.0, 5.0])
    assert roads.crs.to_epsg() == 32611
    assert roads.geometry.iloc[0].length == pytest.approx(500, abs=0.01)
    assert road_class_names(roads) == ["track", "trail"]


def test_the_shipped_roads_example():
    roads = load_roads(DATA / "roads" / "bigtujunga_roads.geojson", "class", CLASSES, CRS)
    assert sorted(roads["road_class"].astype(str)) == ["track", "trail"]
    assert (roads.length > 1000).all()


@pytest.mark.filterwarnings("ignore:'crs' was not provided")
def test_load_roads_errors(tmp_path):
    line = shapely.LineString([(0, 0), (100, 0)])
    good = tmp_path / "good.gpkg"
    gpd.GeoDataFrame({"kind": ["track", "path"]}, geometry=[line, line], crs=CRS).to_file(good)
    with pytest.raises(InputError) as err:
        load_roads(good, "highway", CLASSES, CRS)
    assert "'highway' is not a column" in str(err.value) and "columns: kind" in str(err.value)
    with pytest.raises(InputError) as err:
        load_roads(good, "kind", CLASSES, CRS)
    msg = str(err.value)
    assert "good.gpkg" in msg and "'path'" in msg and "not in roads.classes" in msg
    assert "add them to roads.classes" in msg and "filter" in msg
    for bad in ({"track": {}}, {"track": {"speed_kmh": 0}}, {"track": {"speed_kmh": "fast"}}):
        with pytest.raises(InputError, match=r"roads\.classes\.track: needs a positive speed_kmh"):
            load_roads(good, "kind", {**bad, "path": {"speed_kmh": 5}}, CRS)
    polys = tmp_path / "polys.geojson"
    gpd.GeoDataFrame({"kind": ["track"]}, geometry=[shapely.box(0, 0, 1, 1)], crs=CRS).to_file(
        polys
    )
    with pytest.raises(InputError, match=r"polys\.geojson: roads must be lines .*found Polygon"):
        load_roads(polys, "kind", CLASSES, CRS)
    nocrs = tmp_path / "nocrs.shp"
    gpd.GeoDataFrame({"kind": ["track"]}, geometry=[line]).to_file(nocrs)
    with pytest.raises(InputError, match=r"nocrs\.shp: the roads layer has no CRS"):
        load_roads(nocrs, "kind", CLASSES, CRS)
    with pytest.raises(InputError, match=r"missing\.gpkg: roads file not found"):
        load_roads(tmp_path / "missing.gpkg", "kind", CLASSES, CRS)


def test_roads_in_metres_without_crs_member_or_with_a_wrong_label_are_errors(tmp_path):
    dem = read_dem(write_dem(tmp_path / "dem.tif", np.zeros((45, 60)), x0=BOX[0], res=10))
    line = shapely.LineString([(500_050, 4_000_100), (500_550, 4_000_100)])
    gj = write_raw_geojson(tmp_path / "roads_metres.geojson", [line], [{"class": "track"}])
    with pytest.raises(InputError) as err:
        load_roads(gj, "class", CLASSES, dem.crs, dem.bounds)
    msg = str(err.value)
    assert msg.startswith(f"{gj}: the roads layer") and "CRS" in msg
    assert "EPSG:4326 (GeoJSON's default)" in msg and "look like metres" in msg
    wrong = tmp_path / "wrong.gpkg"
    gpd.GeoDataFrame({"class": ["track"]}, geometry=[line], crs="EPSG:32612").to_file(wrong)
    with pytest.raises(InputError, match=r"wrong\.gpkg: .* labelled EPSG:32612, .*label right"):
        load_roads(wrong, "class", CLASSES, dem.crs, dem.bounds)
    # the same road labelled right, and one running off the DEM, load as before
    ok = tmp_path / "ok.gpkg"
    off = shapely.LineString([(500_550, 4_000_100), (502_000, 4_000_100)])
    gpd.GeoDataFrame({"class": ["track", "trail"]}, geometry=[line, off], crs=CRS).to_file(ok)
    checked = load_roads(ok, "class", CLASSES, dem.crs, dem.bounds)
    pd.testing.assert_frame_equal(checked, load_roads(ok, "class", CLASSES, CRS))
    assert len(checked) == 2
