"""Tests of no-go areas: loading polygon layers and blocking cells and links."""

from __future__ import annotations

import math

import geopandas as gpd
import numpy as np
import pyproj
import pytest
import shapely
from conftest import DATA, hex_lattice, write_dem, write_raw_geojson

from ugvplan.errors import InputError
from ugvplan.io.layers import check_layer_extent
from ugvplan.io.raster import read_dem
from ugvplan.terrain.areas import cells_in_areas, links_crossing, load_no_go

S = 30.0
SQ3 = math.sqrt(3.0)
BOX = (500_000.0, 3_999_990.0, 500_600.0, 4_000_440.0)  # y: multiples of 15 m, edges align
CRS = "EPSG:32611"


def lattice(box=BOX, spacing=S):
    """Centroids, hexagons and 12-connected directed links (from, to, direction k)."""
    return hex_lattice(box, spacing)


def test_a_corridor_blocks_its_cells_and_every_link_through_it():
    x, y, hexes, frm, to, k = lattice()
    xc = float(np.unique(x)[len(np.unique(x)) // 2])  # a column of centroids
    strip = shapely.box(xc - 5.0, BOX[1] - 50, xc + 5.0, BOX[3] + 50)
    cells = cells_in_areas(hexes, strip)
    # Exactly the column: the neighbouring columns' hexagons end 26 − 17.3 = 8.7 m away.
    np.testing.assert_array_equal(cells, np.isclose(x, xc))
    assert cells.sum() >= 10
    blocked = links_crossing(x[frm], y[frm], x[to], y[to], strip)
    lo, hi = np.minimum(x[frm], x[to]), np.maximum(x[frm], x[to])
    np.testing.assert_array_equal(blocked, (hi > xc - 5.0) & (lo < xc + 5.0))
    # Among them the ring-2 links at 90°/270° between the columns either side, which pass
    # between two cells of the column, along the edge those two share.
    jump = (
        (k % 6 == 3)
        & np.isclose(np.abs(x[to] - x[frm]), SQ3 * S)
        & np.isclose(0.5 * (x[frm] + x[to]), xc)
    )
    assert jump.sum() > 10 and blocked[jump].all()
    assert not cells[frm[jump]].any() and not cells[to[jump]].any()
    # Both directions alike.
    pair = {(a, b): v for a, b, v in zip(frm, to, blocked, strict=True)}
    assert all(pair[(b, a)] == v for (a, b), v in pair.items())


def test_a_thin_wall_on_a_shared_edge_is_a_barrier():
    x, y, hexes, frm, to, k = lattice()
    # Pick a ring-2 link at 90° in the middle; its flanking cells share the edge it runs on.
    mid = np.flatnonzero(k == 3)
    i = mid[np.argmin(np.hypot(x[frm[mid]] - 500_300, y[frm[mid]] - 4_000_225))]
    a, b = frm[i], to[i]
    mx = 0.5 * (x[a] + x[b])
    half_edge = S / SQ3 / 2
    wall = shapely.box(mx - half_edge, y[a] - 0.1, mx + half_edge, y[a] + 0.1)  # 20 cm thick
    blocked = links_crossing(x[frm], y[frm], x[to], y[to], wall)
    assert blocked[i]
    back = np.flatnonzero((frm == b) & (to == a))
    assert blocked[back].all()
    # The wall overlaps the two flanking hexagons (and no other cell).
    cells = cells_in_areas(hexes, wall)
    assert cells.sum() == 2
    flank = np.flatnonzero(cells)
    assert np.allclose(x[flank], mx) and np.allclose(np.abs(y[flank] - y[a]), S / 2)


def test_touching_only_blocks_nothing():
    x, y, hexes, frm, to, _ = lattice()
    top = np.max(shapely.get_coordinates(hexes)[:, 1])
    assert top == pytest.approx(BOX[3], abs=1e-6)  # some hexagons reach the region's edge
    outside = shapely.box(BOX[0] - 100, BOX[3], BOX[2] + 100, BOX[3] + 100)
    assert shapely.intersects(outside, hexes).any()  # they touch it (or miss by rounding)
    assert not cells_in_areas(hexes, outside).any()
    assert not links_crossing(x[frm], y[frm], x[to], y[to], outside).any()
    # A polygon drawn exactly around one cell blocks that cell only, and a ring-2 link
    # running along its edge is not blocked (it only touches the polygon).
    i = int(np.argmin(np.hypot(x - 500_300, y - 4_000_225)))
    one = cells_in_areas(hexes, hexes[i])
    assert one.sum() == 1 and one[i]
    blocked = links_crossing(x[frm], y[frm], x[to], y[to], hexes[i])
    through = (frm == i) | (to == i)
    assert blocked[through].all()
    # The ring-2 links that run along its six edges (two directions each) only touch it.
    seg = shapely.linestrings(np.stack([np.c_[x[frm], y[frm]], np.c_[x[to], y[to]]], axis=1))
    grazing = shapely.intersects(seg, hexes[i]) & ~through
    assert grazing.sum() == 12
    assert not blocked[grazing].any()
    # An empty area blocks nothing.
    assert not cells_in_areas(hexes, shapely.Polygon()).any()
    assert not links_crossing(x[:3], y[:3], x[1:4], y[1:4], shapely.Polygon()).any()


# --------------------------------------------------------------------------- load


def write(gdf, path, **kw):
    gdf.to_file(path, **kw)
    return path


def test_load_reprojects_unites_and_buffers(tmp_path):
    a = shapely.box(395_000, 3_798_000, 395_100, 3_798_100)
    b = shapely.box(395_100, 3_798_000, 395_200, 3_798_100)  # shares an edge with a
    gj = write(
        gpd.GeoDataFrame({"kind": ["water"]}, geometry=[a], crs=CRS).to_crs(4326),
        tmp_path / "water.geojson",
    )
    gpkg = tmp_path / "land.gpkg"
    gpd.GeoDataFrame({"kind": ["private"]}, geometry=[b], crs=CRS).to_crs(3857).to_file(
        gpkg, layer="private"
    )
    mines = shapely.box(396_000, 3_799_000, 396_050, 3_799_050)
    shp = write(
        gpd.GeoDataFrame({"kind": ["mines"]}, geometry=[mines], crs=CRS).to_crs(4269),
        tmp_path / "mines.shp",
    )
    area = load_no_go([gj, gpkg, shp], CRS)
    assert area.geom_type == "MultiPolygon" and len(area.geoms) == 2  # a ∪ b is one
    assert area.area == pytest.approx(200 * 100 + 50 * 50, rel=1e-6)
    grown = load_no_go([gj, gpkg, shp], CRS, buffer_m=10.0)
    # Buffer in metres after reprojection: (200+20)(100+20) − corners + 70·70 − corners.
    corners = 4 * 10.0**2 * (1 - math.pi / 4)
    assert grown.area == pytest.approx(220 * 120 - corners + 70 * 70 - corners, rel=1e-3)
    assert load_no_go([], CRS).is_empty


def test_the_shipped_no_go_example():
    area = load_no_go([DATA / "no_go" / "bigtujunga_no_go.geojson"], "EPSG:32611")
    assert len(area.geoms) == 2
    xmin, ymin, xmax, ymax = area.bounds
    assert 394_200 < xmin < xmax < 396_700 and 3_797_300 < ymin < ymax < 3_799_800


@pytest.mark.filterwarnings("ignore:'crs' was not provided")
def test_load_errors(tmp_path):
    with pytest.raises(InputError, match=r"nothere\.gpkg: no-go file not found"):
        load_no_go([tmp_path / "nothere.gpkg"], CRS)
    (tmp_path / "empty.geojson").write_text("")
    with pytest.raises(InputError, match=r"empty\.geojson: the no-go file is empty"):
        load_no_go([tmp_path / "empty.geojson"], CRS)
    (tmp_path / "junk.geojson").write_text("{ not json")
    with pytest.raises(InputError, match=r"junk\.geojson: cannot read the no-go file"):
        load_no_go([tmp_path / "junk.geojson"], CRS)
    lines = write(
        gpd.GeoDataFrame(
            geometry=[
                shapely.LineString([(0, 0), (1, 1)]),
                shapely.Point(3, 3),
                shapely.box(0, 0, 1, 1),
            ],
            crs=CRS,
        ),
        tmp_path / "mixed.gpkg",
    )
    with pytest.raises(InputError) as err:
        load_no_go([lines], CRS)
    msg = str(err.value)
    assert "mixed.gpkg" in msg and "must be polygons" in msg
    assert "LineString" in msg and "Point" in msg
    nocrs = write(gpd.GeoDataFrame(geometry=[shapely.box(0, 0, 1, 1)]), tmp_path / "nocrs.shp")
    with pytest.raises(InputError, match=r"nocrs\.shp: the no-go layer has no CRS"):
        load_no_go([nocrs], CRS)
    good = write(gpd.GeoDataFrame(geometry=[shapely.box(0, 0, 1, 1)], crs=CRS), tmp_path / "g.gpkg")
    with pytest.raises(InputError, match=r"no_go\.buffer_m: -5.0 must be ≥ 0"):
        load_no_go([good], CRS, buffer_m=-5)
    # A second, non-polygon layer in a GeoPackage is named.
    gpd.GeoDataFrame(geometry=[shapely.Point(0, 0)], crs=CRS).to_file(good, layer="posts")
    with pytest.raises(InputError, match=r"g\.gpkg \(layer 'posts'\): .*found Point"):
        load_no_go([good], CRS)


def test_a_single_path_is_a_list_of_one():
    one = load_no_go(DATA / "no_go" / "bigtujunga_no_go.geojson", "EPSG:32611")
    assert len(one.geoms) == 2


# ----------------------------------------------------------------- layers off the DEM


def _dem_bounds(tmp_path):
    """A 600 × 450 m DEM over BOX (EPSG:32611) and its bounds."""
    path = write_dem(tmp_path / "dem.tif", np.zeros((45, 60)), x0=BOX[0], y_top=BOX[3], res=10)
    return read_dem(path).bounds


def test_a_geojson_in_metres_without_crs_member_is_an_error_naming_the_file(tmp_path):
    bounds = _dem_bounds(tmp_path)
    poly = shapely.box(500_100, 4_000_100, 500_200, 4_000_200)  # inside the DEM, in metres
    gj = write_raw_geojson(tmp_path / "nogo_metres.geojson", [poly])
    for dem_bounds in (bounds, None):  # the non-finite check needs no bounds
        with pytest.raises(InputError) as err:
            load_no_go([gj], CRS, dem_bounds=dem_bounds)
        msg = str(err.value)
        assert msg.startswith(f"{gj}: ") and "\n" not in msg
        assert "CRS" in msg and "EPSG:4326 (GeoJSON's default)" in msg
        assert "look like metres" in msg and "`crs` member" in msg
        assert "500100, 4000100, 500200, 4000200" in msg  # what was found


def test_a_layer_labelled_with_the_wrong_epsg_is_an_error(tmp_path):
    bounds = _dem_bounds(tmp_path)
    poly = shapely.box(500_100, 4_000_100, 500_200, 4_000_200)
    # UTM 11N coordinates labelled UTM 12N: they land ~550 km east of the DEM
    wrong = write(gpd.GeoDataFrame(geometry=[poly], crs="EPSG:32612"), tmp_path / "w.gpkg")
    with pytest.raises(InputError) as err:
        load_no_go([wrong], CRS, dem_bounds=bounds)
    msg = str(err.value)
    assert msg.startswith(f"{wrong}: ") and "labelled EPSG:32612" in msg
    assert "is the label right?" in msg and "the DEM covers [500000, 3999990, 500600" in msg


def test_layers_on_or_partly_on_the_dem_are_kept_as_they_were(tmp_path):
    bounds = _dem_bounds(tmp_path)
    inside = shapely.box(500_100, 4_000_100, 500_200, 4_000_200)
    partly = shapely.box(500_500, 4_000_100, 501_500, 4_000_200)  # mostly east of the DEM
    gj = write(
        gpd.GeoDataFrame(geometry=[inside, partly], crs=CRS).to_crs(4326), tmp_path / "ok.geojson"
    )
    checked = load_no_go([gj], CRS, dem_bounds=bounds)
    assert checked.equals_exact(load_no_go([gj], CRS), 0.0)
    assert checked.area == pytest.approx(100 * 100 + 1000 * 100, rel=1e-6)


def test_check_layer_extent_accepts_a_touching_layer_and_names_the_origin_of_the_crs():
    geoms = np.array([shapely.Point(10.0, 5.0)])
    check_layer_extent(geoms, "p.csv", "observers", (0, 0, 10, 10), pyproj.CRS(CRS), (10, 5, 10, 5))
    with pytest.raises(InputError, match=r"p\.csv: .*read in the DEM's CRS .* set observers\.crs"):
        check_layer_extent(
            geoms, "p.csv", "observers", (20, 0, 30, 10), pyproj.CRS(CRS), (10, 5, 10, 5),
            crs_origin="dem", crs_key="observers.crs",
        )  # fmt: skip
