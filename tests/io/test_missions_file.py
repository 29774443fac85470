"""Tests of batches of missions read from CSV, line layers and start/goal point layers."""

from __future__ import annotations

import geopandas as gpd
import numpy as np
import pandas as pd
import pytest
import shapely
from conftest import DATA, write_raw_geojson
from pyproj import Transformer

from ugvplan.errors import InputError
from ugvplan.io.missions_file import read_missions

CRS = "EPSG:32611"
rng = np.random.default_rng(3)
N = 20
NAMES = [f"m{i:02d}" for i in range(N)]
START = np.c_[rng.uniform(394_300, 396_600, N), rng.uniform(3_797_400, 3_799_700, N)]
GOAL = np.c_[rng.uniform(394_300, 396_600, N), rng.uniform(3_797_400, 3_799_700, N)]


def check(missions, atol=1e-6):
    assert list(missions) == NAMES
    got_s = np.array([missions[n].start for n in NAMES])
    got_g = np.array([missions[n].goal for n in NAMES])
    np.testing.assert_allclose(got_s, START, atol=atol)
    np.testing.assert_allclose(got_g, GOAL, atol=atol)
    points = [p for m in missions.values() for _, p in m.labelled()]
    assert all(isinstance(v, float) for p in points for v in p)


def test_csv_with_xy_in_the_dem_crs(tmp_path):
    df = pd.DataFrame({"name": NAMES, "start_x": START[:, 0], "start_y": START[:, 1]})
    df["goal_x"], df["goal_y"] = GOAL[:, 0], GOAL[:, 1]
    df["note"] = "extra columns are ignored"
    df.to_csv(tmp_path / "m.csv", index=False)
    check(read_missions(tmp_path / "m.csv", CRS))


def test_csv_with_xy_in_a_default_crs(tmp_path):
    to = Transformer.from_crs(CRS, "EPSG:3310", always_xy=True)  # California Albers
    sx, sy = to.transform(START[:, 0], START[:, 1])
    gx, gy = to.transform(GOAL[:, 0], GOAL[:, 1])
    df = pd.DataFrame({"name": NAMES, "start_x": sx, "start_y": sy, "goal_x": gx, "goal_y": gy})
    df.to_csv(tmp_path / "m.csv", index=False)
    check(read_missions(tmp_path / "m.csv", CRS, default_crs="EPSG:3310"), atol=1e-4)


def test_csv_with_lonlat(tmp_path):
    to = Transformer.from_crs(CRS, "EPSG:4326", always_xy=True)
    slon, slat = to.transform(START[:, 0], START[:, 1])
    glon, glat = to.transform(GOAL[:, 0], GOAL[:, 1])
    df = pd.DataFrame(
        {"name": NAMES, "start_lon": slon, "start_lat": slat, "goal_lon": glon, "goal_lat": glat}
    )
    df.to_csv(tmp_path / "m.csv", index=False, float_format="%.10f")
    # default_crs applies to x/y columns only: lon/lat are always WGS 84.
    check(read_missions(tmp_path / "m.csv", CRS, default_crs="EPSG:3310"), atol=1e-3)


@pytest.mark.parametrize("suffix,crs", [(".geojson", "EPSG:4326"), (".gpkg", "EPSG:3857")])
def test_line_layers(tmp_path, suffix, crs):
    # Lines with middle vertices: the first is the start, the last the goal, the middle
    # ones the via points in order (a vertex repeated in place counts once)
    mid = 0.5 * (START + GOAL) + 50
    mid2 = 0.25 * START + 0.75 * GOAL
    lines = shapely.linestrings(np.stack([START, mid, mid, mid2, GOAL], axis=1))
    gdf = gpd.GeoDataFrame({"name": NAMES}, geometry=lines, crs=CRS).to_crs(crs)
    gdf.to_file(tmp_path / f"m{suffix}")
    missions = read_missions(tmp_path / f"m{suffix}", CRS)
    check(missions, atol=1e-4)
    for k, name in enumerate(NAMES):
        np.testing.assert_allclose(missions[name].via, [mid[k], mid2[k]], atol=1e-4)
    # a two-vertex line has none
    two = gpd.GeoDataFrame(
        {"name": NAMES}, geometry=shapely.linestrings(np.stack([START, GOAL], axis=1)), crs=CRS
    )
    two.to_file(tmp_path / f"two{suffix}")
    assert all(m.via == () for m in read_missions(tmp_path / f"two{suffix}", CRS).values())


def test_start_and_goal_point_layers(tmp_path):
    path = tmp_path / "m.gpkg"
    gpd.GeoDataFrame({"name": NAMES}, geometry=shapely.points(START), crs=CRS).to_crs(4326).to_file(
        path, layer="start"
    )
    # The goal layer in another order and another CRS: joined on name.
    order = rng.permutation(N)
    gpd.GeoDataFrame(
        {"name": np.array(NAMES)[order]}, geometry=shapely.points(GOAL[order]), crs=CRS
    ).to_crs(3310).to_file(path, layer="goal")
    check(read_missions(path, CRS), atol=1e-4)


def test_the_shipped_missions_example():
    missions = read_missions(DATA / "missions" / "bigtujunga.csv", CRS)
    assert list(missions) == ["sw_to_ne", "nw_to_se", "w_to_e", "s_to_n"]
    (sx, sy), (gx, gy) = missions["sw_to_ne"].start, missions["sw_to_ne"].goal
    assert abs(sx - 394_726) < 1 and abs(sy - 3_797_415) < 1
    assert abs(gx - 396_648) < 1 and abs(gy - 3_799_455) < 1


# --------------------------------------------------------------------------- errors


def write_csv(path, text):
    path.write_text(text)
    return path


def test_csv_errors(tmp_path):
    with pytest.raises(InputError) as err:
        read_missions(write_csv(tmp_path / "a.csv", "name,start_x,start_y\nx,1,2\n"), CRS)
    msg = str(err.value)
    assert "a.csv" in msg and "start_x, start_y, goal_x, goal_y" in msg
    assert "start_lon, start_lat, goal_lon, goal_lat" in msg and "found: name, start_x" in msg
    head = "name,start_x,start_y,goal_x,goal_y\n"
    with pytest.raises(InputError, match=r"b\.csv: duplicate mission names 'east', 'west'"):
        read_missions(
            write_csv(
                tmp_path / "b.csv",
                head + "west,1,2,3,4\neast,1,2,3,4\nwest,1,2,3,4\neast,5,6,7,8\nok,1,1,2,2\n",
            ),
            CRS,
        )
    with pytest.raises(InputError, match=r"c\.csv: mission names 'a b', 'n/e' may contain only"):
        read_missions(write_csv(tmp_path / "c.csv", head + "a b,1,2,3,4\nn/e,1,2,3,4\n"), CRS)
    with pytest.raises(InputError, match=r"d\.csv: row 2 \(line 3, mission 'two'\): goal_x"):
        read_missions(write_csv(tmp_path / "d.csv", head + "one,1,2,3,4\ntwo,1,2,x3,4\n"), CRS)
    with pytest.raises(InputError, match=r"e\.csv: row 1 .*start_y = ''"):
        read_missions(write_csv(tmp_path / "e.csv", head + "one,1,,3,4\n"), CRS)
    with pytest.raises(InputError, match=r"f\.csv: the missions file is empty"):
        read_missions(write_csv(tmp_path / "f.csv", ""), CRS)
    with pytest.raises(InputError, match=r"g\.csv: the missions file has a header but no"):
        read_missions(write_csv(tmp_path / "g.csv", head), CRS)
    with pytest.raises(InputError, match=r"h\.csv: row 2 has no name"):
        read_missions(write_csv(tmp_path / "h.csv", head + "a,1,2,3,4\n,1,2,3,4\n"), CRS)
    both = "name,start_x,start_y,goal_x,goal_y,start_lon,start_lat,goal_lon,goal_lat\n"
    with pytest.raises(InputError, match="not both"):
        read_missions(write_csv(tmp_path / "i.csv", both + "a,1,2,3,4,5,6,7,8\n"), CRS)
    ll = "name,start_lon,start_lat,goal_lon,goal_lat\n"
    with pytest.raises(InputError, match=r"j\.csv: longitudes must lie in \[-180, 180\]"):
        read_missions(write_csv(tmp_path / "j.csv", ll + "a,394000,3797000,-118,34\n"), CRS)
    with pytest.raises(InputError, match=r"nope\.csv: missions file not found"):
        read_missions(tmp_path / "nope.csv", CRS)


def test_vector_errors(tmp_path):
    line = shapely.LineString([(395_000, 3_798_000), (395_500, 3_798_500)])
    nameless = tmp_path / "nameless.geojson"
    gpd.GeoDataFrame({"id": [1]}, geometry=[line], crs=CRS).to_file(nameless)
    with pytest.raises(InputError, match=r"nameless\.geojson: the layer needs a 'name' field"):
        read_missions(nameless, CRS)
    pts = tmp_path / "points.geojson"
    gpd.GeoDataFrame({"name": ["a"]}, geometry=[shapely.Point(0, 0)], crs=CRS).to_file(pts)
    with pytest.raises(InputError, match=r"points\.geojson: the layer must hold lines .*Point"):
        read_missions(pts, CRS)
    dup = tmp_path / "dup.gpkg"
    gpd.GeoDataFrame({"name": ["a", "a"]}, geometry=[line, line], crs=CRS).to_file(dup)
    with pytest.raises(InputError, match=r"dup\.gpkg: duplicate mission names 'a'"):
        read_missions(dup, CRS)
    pairs = tmp_path / "pairs.gpkg"
    p = shapely.points([(395_000, 3_798_000), (395_100, 3_798_100)])
    gpd.GeoDataFrame({"name": ["a", "b"]}, geometry=p, crs=CRS).to_file(pairs, layer="start")
    gpd.GeoDataFrame({"name": ["a", "c"]}, geometry=p, crs=CRS).to_file(pairs, layer="goal")
    with pytest.raises(InputError) as err:
        read_missions(pairs, CRS)
    msg = str(err.value)
    assert "start without goal: 'b'" in msg and "goal without start: 'c'" in msg
    other = tmp_path / "other.gpkg"
    gpd.GeoDataFrame({"name": ["a"]}, geometry=[line], crs=CRS).to_file(other, layer="x")
    gpd.GeoDataFrame({"name": ["a"]}, geometry=[line], crs=CRS).to_file(other, layer="y")
    with pytest.raises(InputError, match=r"other\.gpkg: found layers x, y"):
        read_missions(other, CRS)


BOUNDS = (394_000.0, 3_797_000.0, 397_000.0, 3_800_000.0)  # a DEM around START and GOAL


def test_missions_off_the_dem_or_in_a_wrong_crs_are_errors(tmp_path):
    head = "name,start_x,start_y,goal_x,goal_y\n"
    # the file's own region: fine, with or without the bounds
    ok = write_csv(tmp_path / "ok.csv", head + "a,395000,3798000,395500,3798500\n")
    assert read_missions(ok, CRS, dem_bounds=BOUNDS) == read_missions(ok, CRS)
    # degrees in the x/y columns, read in the DEM's CRS: the key to set is named
    deg = write_csv(tmp_path / "deg.csv", head + "a,-118.2,34.3,-118.19,34.31\n")
    with pytest.raises(InputError) as err:
        read_missions(deg, CRS, dem_bounds=BOUNDS)
    msg = str(err.value)
    assert msg.startswith(f"{deg}: the missions layer") and "does not overlap the DEM" in msg
    assert "read in the DEM's CRS (EPSG:32611)" in msg and "set missions_crs" in msg
    # missions_crs given, but wrong
    with pytest.raises(InputError, match=r"ok\.csv: .* read in EPSG:32612 as missions_crs says"):
        read_missions(ok, CRS, default_crs="EPSG:32612", dem_bounds=BOUNDS)
    # lon/lat columns of another region
    ll = "name,start_lon,start_lat,goal_lon,goal_lat\n"
    far = write_csv(tmp_path / "far.csv", ll + "a,-117.0,34.3,-117.01,34.31\n")
    with pytest.raises(InputError, match=r"far\.csv: .* longitudes and latitudes lie off"):
        read_missions(far, CRS, dem_bounds=BOUNDS)
    # a line GeoJSON in metres without a crs member: non-finite even without the bounds
    line = shapely.LineString([(395_000, 3_798_000), (395_500, 3_798_500)])
    gj = write_raw_geojson(tmp_path / "lines.geojson", [line], [{"name": "a"}])
    with pytest.raises(InputError, match=r"lines\.geojson: .*CRS.*GeoJSON's default.*metres"):
        read_missions(gj, CRS)
    # start/goal point layers labelled with the wrong zone
    pairs = tmp_path / "pairs.gpkg"
    p = shapely.points([(395_000, 3_798_000)])
    gpd.GeoDataFrame({"name": ["a"]}, geometry=p, crs="EPSG:32612").to_file(pairs, layer="start")
    gpd.GeoDataFrame({"name": ["a"]}, geometry=p, crs="EPSG:32612").to_file(pairs, layer="goal")
    with pytest.raises(InputError, match=r"pairs\.gpkg \(layer 'start'\): .*labelled EPSG:32612"):
        read_missions(pairs, CRS, dem_bounds=BOUNDS)
