"""Tests of the hexagonal tessellation (ugvplan.terrain.grid, ugvplan.terrain.hexgrid,
ugvplan.terrain.soilmap)."""

from __future__ import annotations

import logging
import math

import conftest
import geopandas as gpd
import numpy as np
import pytest
import rasterio
import shapely
from conftest import DATA

from ugvplan.errors import InputError
from ugvplan.io.raster import read_dem
from ugvplan.terrain import hexgrid
from ugvplan.terrain.grid import (
    kept_cell,
    locate_cell,
    read_graph,
    region_window,
    tessellate,
    write_graph,
)

SQ3 = math.sqrt(3.0)

# A synthetic DEM grid that does not line up with the lattice (origin off-integer).
X0, Y0, RES, NPIX = 500_000.3, 4_000_400.7, 2.0, 200  # 400 m x 400 m, 2 m pixels


def write_dem(path, z, x0=X0, y_top=Y0, res=RES, crs="EPSG:32611"):
    """A float64 GeoTIFF on this module's grid (NaN → nodata), through conftest's writer."""
    return conftest.write_dem(path, z, x0, y_top, res, crs, nodata=-9999.0, dtype="float64")


def pixel_centres(n=NPIX, x0=X0, y0=Y0, res=RES):
    cols = np.arange(n)
    xs = x0 + (cols + 0.5) * res
    ys = y0 - (cols + 0.5) * res
    return np.meshgrid(xs, ys)


A, B = 0.05, -0.12  # plane z = A x + B y (+ c)


@pytest.fixture(scope="module")
def plane_dem(tmp_path_factory):
    px, py = pixel_centres()
    z = 100.0 + A * (px - X0) + B * (py - Y0)
    return write_dem(tmp_path_factory.mktemp("plane") / "plane.tif", z)


@pytest.fixture(scope="module")
def plane_graph(plane_dem):
    return tessellate(plane_dem, spacing=20.0)


def interior(graph):
    """Cells with all 12 neighbours (out-degree 12)."""
    deg = np.bincount(graph.links["from_cell"], minlength=len(graph.cells))
    return np.flatnonzero(deg == 12)


# ----------------------------------------------------------------------- geometry


def test_planar_dem_gives_plane_slope_and_gradient(plane_graph):
    c = plane_graph.cells
    assert len(c) > 300
    np.testing.assert_allclose(c["gx"], A, atol=1e-9)
    np.testing.assert_allclose(c["gy"], B, atol=1e-9)
    slope = math.degrees(math.atan(math.hypot(A, B)))  # atan(0.13) = 7.4069°
    assert slope == pytest.approx(7.40691, abs=1e-5)
    np.testing.assert_allclose(c["slope_deg"], slope, atol=1e-7)
    assert c["gradient_ok"].all()
    # Bilinear z of a plane is the plane; roughness of a plane is 0.
    np.testing.assert_allclose(c["z"], 100.0 + A * (c["x"] - X0) + B * (c["y"] - Y0), atol=1e-4)
    np.testing.assert_allclose(c["roughness_m"], 0.0, atol=1e-4)
    # 20 m hexagon = 346.4 m² ≈ 86.6 pixel centres of 4 m².
    assert c["n_pixels"].between(84, 90).all()


def test_roughness_of_checkerboard_on_plane(tmp_path):
    px, py = pixel_centres()
    i, j = np.indices(px.shape)
    h = 0.5
    z = 100.0 + A * (px - X0) + B * (py - Y0) + h * np.where((i + j) % 2 == 0, 1.0, -1.0)
    g = tessellate(write_dem(tmp_path / "cb.tif", z), spacing=20.0)
    # Residuals about the plane are ±0.5 m, the plane fit absorbs almost nothing.
    np.testing.assert_allclose(g.cells["roughness_m"], h, rtol=0.02)


def test_roughness_nan_when_dem_not_finer(tmp_path):
    px, _ = pixel_centres(n=40, res=10.0)
    z = 100.0 + A * (px - X0)
    g = tessellate(write_dem(tmp_path / "c.tif", z, res=10.0), spacing=10.0)
    # 86.6 m² hexagons hold 0 or 1 centre of a 10 m pixel: no roughness figure.
    assert g.cells["n_pixels"].max() <= 2
    assert g.cells["roughness_m"].isna().all()


def test_hexagon_area_and_orientation(plane_graph):
    area = plane_graph.cells.geometry.area.to_numpy()
    np.testing.assert_allclose(area, SQ3 / 2 * 20.0**2, rtol=1e-9)
    assert hexgrid.hex_area(30.0) == pytest.approx(779.4229, abs=1e-4)  # the thesis' 779.4 m²
    # Flat sides face ring-1 neighbours: the shared edge of two ring-1 cells has length
    # s/√3 and lies at distance s/2 (the apothem) from both centroids.
    c = plane_graph.cells
    lk = plane_graph.links[plane_graph.links["ring"] == 1].iloc[0]
    i, j = int(lk.from_cell), int(lk.to_cell)
    a, b = c.geometry.iloc[i], c.geometry.iloc[j]
    edge = shapely.intersection(a.boundary, b.boundary)
    assert edge.length == pytest.approx(20.0 / SQ3, rel=1e-9)
    mid = edge.interpolate(0.5, normalized=True)
    assert mid.distance(shapely.Point(c.x[i], c.y[i])) == pytest.approx(10.0, rel=1e-9)
    assert mid.distance(shapely.Point(c.x[j], c.y[j])) == pytest.approx(10.0, rel=1e-9)
    # Neighbouring hexagons do not overlap.
    assert shapely.intersection(a, b).area == pytest.approx(0.0, abs=1e-6)


def test_link_lengths_and_bearings(plane_graph):
    c, lk = plane_graph.cells, plane_graph.links
    dx = c["x"].to_numpy()[lk["to_cell"]] - c["x"].to_numpy()[lk["from_cell"]]
    dy = c["y"].to_numpy()[lk["to_cell"]] - c["y"].to_numpy()[lk["from_cell"]]
    ring1 = lk["ring"].to_numpy() == 1
    np.testing.assert_allclose(np.hypot(dx, dy)[ring1], 20.0, rtol=1e-9)
    np.testing.assert_allclose(np.hypot(dx, dy)[~ring1], 20.0 * SQ3, rtol=1e-9)
    np.testing.assert_allclose(lk["length_m"], np.hypot(dx, dy), rtol=1e-9)
    bearing = np.degrees(np.arctan2(dx, dy)) % 360.0
    diff = (bearing - lk["bearing_deg"].to_numpy() + 180) % 360 - 180
    np.testing.assert_allclose(diff, 0.0, atol=1e-9)
    assert (lk["link"].to_numpy() == np.arange(len(lk))).all()
    assert (c["cell"].to_numpy() == np.arange(len(c))).all()


def test_interior_cell_12_out_links_and_7_maneuvers(plane_graph):
    g = plane_graph
    inner = interior(g)
    assert inner.size > 100
    cell = inner[len(inner) // 2]
    out = g.links[g.links["from_cell"] == cell]
    assert len(out) == 12
    assert sorted(out["bearing_deg"]) == [30.0 * k for k in range(12)]
    assert sorted(out["ring"].tolist()) == [1] * 6 + [2] * 6
    # Each in-link of an interior cell: exactly 7 maneuvers, β ∈ {0, ±30, ±60, ±90}.
    into = g.links.loc[g.links["to_cell"] == cell, "link"].to_numpy()
    assert into.size == 12
    m = g.maneuvers[g.maneuvers["via_cell"] == cell]
    assert len(m) == 12 * 7
    counts = m.groupby("in_link").size()
    assert set(counts.index) == set(into) and (counts == 7).all()
    for _, grp in m.groupby("in_link"):
        assert sorted(grp["turn_signed_deg"]) == [-90, -60, -30, 0, 30, 60, 90]
        assert sorted(grp["turn_deg"]) == [0, 30, 30, 60, 60, 90, 90]
    # Signed turn: + = left (counter-clockwise) = bearing decreasing.
    lk = g.links.set_index("link")
    b_in = lk.loc[m["in_link"], "bearing_deg"].to_numpy()
    b_out = lk.loc[m["out_link"], "bearing_deg"].to_numpy()
    expect = -(((b_out - b_in) + 180.0) % 360.0 - 180.0)
    np.testing.assert_allclose(m["turn_signed_deg"], expect)
    # No U-turns anywhere; ids contiguous; via = head of in-link = tail of out-link.
    allm = g.maneuvers
    assert (allm["maneuver"].to_numpy() == np.arange(len(allm))).all()
    frm = g.links["from_cell"].to_numpy()
    to = g.links["to_cell"].to_numpy()
    assert (to[allm["in_link"]] == allm["via_cell"]).all()
    assert (frm[allm["out_link"]] == allm["via_cell"]).all()
    assert (to[allm["out_link"]] != frm[allm["in_link"]]).all()
    assert allm["turn_deg"].max() == 90.0


def test_connectivity_6_and_turn_limit(plane_dem):
    g6 = tessellate(plane_dem, spacing=20.0, connectivity=6)
    cell = interior(g6)[0] if interior(g6).size else None
    deg = np.bincount(g6.links["from_cell"], minlength=len(g6.cells))
    assert deg.max() == 6 and (g6.links["ring"] == 1).all()
    inner = np.flatnonzero(deg == 6)
    m = g6.maneuvers[np.isin(g6.maneuvers["via_cell"], inner)]
    assert (m.groupby("in_link").size() == 3).all()  # 0, ±60 with a 90° limit
    assert cell is None or sorted(set(m["turn_deg"])) == [0.0, 60.0]
    g60 = tessellate(plane_dem, spacing=20.0, max_turn_deg=60)
    inner12 = interior(g60)
    m = g60.maneuvers[np.isin(g60.maneuvers["via_cell"], inner12)]
    assert (m.groupby("in_link").size() == 5).all()


def test_links_come_in_opposite_pairs(plane_graph):
    lk = plane_graph.links
    fwd = set(zip(lk["from_cell"], lk["to_cell"], strict=True))
    rev = set(zip(lk["to_cell"], lk["from_cell"], strict=True))
    assert fwd == rev and len(fwd) == len(lk)
    pair = lk.merge(
        lk, left_on=["from_cell", "to_cell"], right_on=["to_cell", "from_cell"], suffixes=("", "_r")
    )
    assert len(pair) == len(lk)
    np.testing.assert_allclose((pair["bearing_deg"] - pair["bearing_deg_r"]) % 360, 180.0)
    assert (pair["ring"] == pair["ring_r"]).all()


def test_lattice_is_global_and_axial_round_trip():
    q = np.array([0, 1, -3, 7, 120])
    r = np.array([0, -1, 5, 2, -40])
    x, y = hexgrid.axial_to_xy(q, r, 30.0)
    assert (x[1], y[1]) == pytest.approx((15 * SQ3, -15.0))
    qq, rr = hexgrid.xy_to_axial(x + 14.9, y, 30.0)  # 14.9 < apothem 15 eastward-ish
    # (bearing 90° is a vertex direction: the vertex is at s/√3 = 17.3 m)
    assert (qq == q).all() and (rr == r).all()
    qq, rr = hexgrid.xy_to_axial(x, y + 15.1, 30.0)  # past the flat top edge → north cell
    assert (qq == q).all() and (rr == r + 1).all()


# ----------------------------------------------------------------------- nodata


def _hole_dem(tmp_path, holes):
    px, py = pixel_centres()
    z = 100.0 + A * (px - X0) + B * (py - Y0)
    for row, col in holes:
        z[row, col] = np.nan
    return write_dem(tmp_path / f"hole{len(holes)}_{holes[0][0]}.tif", z)


def _pixel_of(x, y):
    return int((Y0 - y) // RES), int((x - X0) // RES)


@pytest.mark.parametrize(
    ("where", "expected_removed"),
    [("centroid", 1), ("edge", 2), ("vertex", 3)],
)
def test_single_nodata_pixel_removes_the_cells_it_touches(
    plane_graph, tmp_path, where, expected_removed
):
    c = plane_graph.cells
    cell = interior(plane_graph)[40]
    cx, cy = c.x[cell], c.y[cell]
    s = plane_graph.spacing
    if where == "centroid":
        px, py = cx, cy
    elif where == "edge":  # middle of the top (flat, horizontal) edge: 2 hexagons share it
        px, py = cx, cy + s / 2
    else:  # the east vertex, shared by 3 hexagons
        px, py = cx + s / SQ3, cy
    row, col = _pixel_of(px, py)
    g = tessellate(_hole_dem(tmp_path, [(row, col)]), spacing=s)
    assert len(plane_graph.cells) - len(g.cells) == expected_removed
    before = set(zip(c.q, c.r, strict=True))
    after = set(zip(g.cells.q, g.cells.r, strict=True))
    removed = before - after
    box = shapely.box(X0 + col * RES, Y0 - (row + 1) * RES, X0 + (col + 1) * RES, Y0 - row * RES)
    geom = dict(zip(zip(c.q, c.r, strict=True), c.geometry, strict=True))
    assert removed == {k for k, hexa in geom.items() if hexa.intersects(box)}
    assert (c.q[cell], c.r[cell]) in removed
    assert after < before


def test_nodata_block_removes_exactly_touching_cells(plane_graph, tmp_path, caplog):
    holes = [(r, k) for r in range(60, 71) for k in range(90, 97)] + [(150, 20)]
    with caplog.at_level(logging.INFO, logger="ugvplan.terrain.grid"):
        g = tessellate(_hole_dem(tmp_path, holes), spacing=20.0)
    c = plane_graph.cells
    hole = shapely.union_all(
        [
            shapely.box(X0 + k * RES, Y0 - (r + 1) * RES, X0 + (k + 1) * RES, Y0 - r * RES)
            for r, k in holes
        ]
    )
    expect = {(q, r) for q, r, h in zip(c.q, c.r, c.geometry, strict=True) if h.intersects(hole)}
    removed = set(zip(c.q, c.r, strict=True)) - set(zip(g.cells.q, g.cells.r, strict=True))
    assert removed == expect
    assert len(removed) == len(c) - len(g.cells)
    assert 4 <= len(removed) <= 12
    assert f"{len(removed)} touching DEM nodata" in caplog.text
    # No link or maneuver refers to a removed cell; ids stay contiguous.
    assert g.links["to_cell"].max() < len(g.cells)
    assert (g.cells["cell"].to_numpy() == np.arange(len(g.cells))).all()


def test_kept_cell_is_the_tessellation_rule(tmp_path):
    """Every candidate hexagon of a region with nodata holes and a polygon: kept_cell says
    kept exactly for the cells the tessellation has."""
    holes = [(r, k) for r in range(60, 64) for k in range(90, 93)] + [(150, 20), (31, 177)]
    dem_path = _hole_dem(tmp_path, holes)
    circle = gpd.GeoDataFrame(
        geometry=[shapely.Point(X0 + 200, Y0 - 200).buffer(150.0)], crs="EPSG:32611"
    )
    circle.to_file(tmp_path / "circle.gpkg")
    dem = read_dem(dem_path)
    for region in (None, (X0 + 30, Y0 - 370, X0 + 330, Y0 - 60), tmp_path / "circle.gpkg"):
        g = tessellate(dem_path, region=region, spacing=20.0)
        box, poly = region_window(dem, region)
        q, r = hexgrid.candidates_in_bbox(*box, 20.0)
        x, y = hexgrid.axial_to_xy(q, r, 20.0)
        # a point off the centroid, inside its hexagon
        kept = {
            kept_cell(dem, a + 4.0, b - 3.0, 20.0, box, poly) for a, b in zip(x, y, strict=True)
        }
        assert kept - {None} == set(zip(g.cells.q, g.cells.r, strict=True))
        assert None in kept
    assert kept_cell(dem, X0 - 50, Y0 + 50, 20.0, box, poly) is None  # off the DEM


# ----------------------------------------------------------------------- region


def test_bbox_and_polygon_region(plane_dem, tmp_path):
    bbox = (X0 + 100, Y0 - 300, X0 + 300, Y0 - 100)
    g = tessellate(plane_dem, region=bbox, spacing=20.0)
    rad = 20.0 / SQ3
    c = g.cells
    assert (c.x - rad >= bbox[0] - 1e-6).all() and (c.x + rad <= bbox[2] + 1e-6).all()
    assert (c.y - 10 >= bbox[1] - 1e-6).all() and (c.y + 10 <= bbox[3] + 1e-6).all()
    # 200 m x 200 m / 346.4 m² ≈ 115 hexagons; edges lose part of a row.
    assert 90 <= len(c) <= 115
    # A circle of radius 80 m, given in WGS 84: reprojected, cells lie inside it.
    centre = shapely.Point(X0 + 200, Y0 - 200)
    circle = gpd.GeoDataFrame(geometry=[centre.buffer(80.0)], crs="EPSG:32611").to_crs(4326)
    path = tmp_path / "region.geojson"
    circle.to_file(path, driver="GeoJSON")
    gp = tessellate(plane_dem, region=path, spacing=20.0)
    assert gp.cells.geometry.within(centre.buffer(80.5)).all()
    area = math.pi * 80**2 / (SQ3 / 2 * 400)  # 58 hexagons' worth
    assert 0.6 * area <= len(gp.cells) <= area


def test_mn_lidar_counts_and_crs_round_trip(tmp_path):
    g = tessellate(DATA / "mn_lidar_dem_1m.tif", spacing=5.0)
    with rasterio.open(DATA / "mn_lidar_dem_1m.tif") as src:
        left, bottom, right, top = src.bounds
    # Independent count: lattice points whose hexagon bbox fits in the 400 m x 400 m DEM.
    w, rad = 5.0 * SQ3 / 2, 5.0 / SQ3
    qs = np.arange(int(left / w) - 2, int(right / w) + 3)
    count = 0
    for q in qs:
        x = w * q
        if x - rad < left or x + rad > right:
            continue
        rs = np.arange(int(bottom / 5 - q / 2) - 2, int(top / 5 - q / 2) + 3)
        y = 5.0 * (rs + q / 2)
        count += int(((y - 2.5 >= bottom) & (y + 2.5 <= top)).sum())
    assert count == 7189
    assert len(g.cells) == count  # the DEM has no nodata
    # 84,418 neighbour pairs less the 178 ring-2 links on the edge whose two flanking
    # cells are not both in the region (a ring-2 link needs both)
    assert len(g.links) == 84240
    assert len(g.maneuvers) == 578340
    assert g.crs.to_epsg() == 26915
    assert g.cells["soil"].eq("ML").all()
    assert g.cells["roughness_m"].notna().all() and g.cells["n_pixels"].between(19, 24).all()
    write_graph(g, tmp_path / "grid")
    names = sorted(p.name for p in (tmp_path / "grid").iterdir())
    assert names == ["cells.gpkg", "cells.parquet", "links.parquet", "maneuvers.parquet"]
    back = read_graph(tmp_path / "grid")
    assert back.crs.to_epsg() == 26915 and back.cells.crs.to_epsg() == 26915
    assert back.spacing == 5.0 and back.connectivity == 12 and back.max_turn_deg == 90.0
    assert back.cells.drop(columns="geometry").equals(g.cells.drop(columns="geometry"))
    assert shapely.equals(back.cells.geometry.values, g.cells.geometry.values).all()
    assert back.links.equals(g.links) and back.maneuvers.equals(g.maneuvers)
    gpkg = gpd.read_file(tmp_path / "grid" / "cells.gpkg")
    assert len(gpkg) == 7189 and gpkg.crs.to_epsg() == 26915


def test_write_graph_is_all_or_nothing(plane_graph, tmp_path, monkeypatch):
    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(gpd.GeoDataFrame, "to_file", boom)  # the last file written
    with pytest.raises(OSError, match="disk full"):
        write_graph(plane_graph, tmp_path / "out")
    assert list((tmp_path / "out").iterdir()) == []
    with pytest.raises(InputError, match=r"cells\.parquet: not found"):
        read_graph(tmp_path / "out")


def test_locate_cell(plane_graph):
    g = plane_graph
    c = g.cells
    i = interior(g)[10]
    assert locate_cell(g, c.x[i], c.y[i]) == i
    assert locate_cell(c, c.x[i] + 9.9, c.y[i]) == i  # inside, toward the east vertex
    north = locate_cell(g, c.x[i], c.y[i] + 10.5)  # past the flat top edge
    assert (c.q[north], c.r[north]) == (c.q[i], c.r[i] + 1)
    with pytest.raises(InputError, match="outside the tessellated region"):
        locate_cell(g, X0 - 50.0, Y0 + 50.0)
    # a point that did not transform (lon/lat that are not) is not "outside the region"
    with pytest.raises(InputError, match=r"point \(inf, inf\) is not a finite point in the DEM"):
        locate_cell(g, float("inf"), float("inf"))


# ----------------------------------------------------------------------- soil


def test_soil_constant_polygons_and_raster(plane_dem, tmp_path):
    g = tessellate(plane_dem, spacing=40.0, soil="sf")
    assert g.cells["soil"].eq("SF").all()
    # Polygons: west half "SM" (USCS group → class SF), east half "CL".
    mid = X0 + 200
    polys = gpd.GeoDataFrame(
        {"unified": ["SM", "CL"]},
        geometry=[
            shapely.box(X0 - 10, Y0 - 410, mid, Y0 + 10),
            shapely.box(mid, Y0 - 410, X0 + 410, Y0 + 10),
        ],
        crs="EPSG:32611",
    )
    path = tmp_path / "soils.gpkg"
    polys.to_file(path, driver="GPKG")
    g = tessellate(plane_dem, spacing=40.0, soil=path, soil_field="unified")
    c = g.cells
    assert (c.loc[c.x < mid, "soil"] == "SF").all() and (c.loc[c.x > mid, "soil"] == "CL").all()
    assert (c["soil"] == "SF").sum() > 20 and (c["soil"] == "CL").sum() > 20
    # Raster of codes on its own grid: 1 north of the middle, 2 south.
    codes = np.where(np.arange(50)[:, None] < 25, 1, 2) * np.ones((1, 50))
    rpath = conftest.write_dem(tmp_path / "soil.tif", codes, X0 - 50, Y0 + 50, 10.0, dtype="uint8")
    ymid = Y0 + 50 - 250
    g = tessellate(plane_dem, spacing=40.0, soil=rpath, soil_codes={1: "G", 2: "GM"})
    c = g.cells
    assert (c.loc[c.y > ymid + 5, "soil"] == "G").all()
    assert (c.loc[c.y < ymid - 5, "soil"] == "GF").all()


def test_unknown_soil_class_is_named(plane_dem, tmp_path):
    with pytest.raises(InputError, match="unknown soil class 'XX'"):
        tessellate(plane_dem, spacing=40.0, soil="XX")
    polys = gpd.GeoDataFrame(
        {"unified": ["LAVA"]},
        geometry=[shapely.box(X0 - 10, Y0 - 410, X0 + 410, Y0 + 10)],
        crs="EPSG:32611",
    )
    path = tmp_path / "bad_soils.gpkg"
    polys.to_file(path, driver="GPKG")
    with pytest.raises(InputError, match=r"bad_soils\.gpkg: unknown soil class 'LAVA'"):
        tessellate(plane_dem, spacing=40.0, soil=path, soil_field="unified")
    with pytest.raises(InputError, match="field 'musym' not found; fields are unified"):
        tessellate(plane_dem, spacing=40.0, soil=path, soil_field="musym")


# ----------------------------------------------------------------------- bad input


def test_bad_inputs(plane_dem, plane_graph, tmp_path):
    with pytest.raises(InputError, match="does not overlap the DEM"):
        tessellate(plane_dem, region=(0, 0, 1000, 1000), spacing=20.0)
    with pytest.raises(InputError, match=r"spacing 0\.5 m is smaller than half the DEM"):
        tessellate(plane_dem, spacing=0.5)
    with pytest.raises(InputError, match=r"leaves 1 cell\(s\)"):
        cx, cy = plane_graph.cells.x[50], plane_graph.cells.y[50]
        tessellate(plane_dem, region=(cx - 12, cy - 12, cx + 12, cy + 12), spacing=20.0)
    empty = tmp_path / "empty.tif"
    empty.write_bytes(b"")
    with pytest.raises(InputError, match=r"empty\.tif: the DEM file is empty"):
        tessellate(empty)
    junk = tmp_path / "junk.tif"
    junk.write_bytes(b"not a tiff at all")
    with pytest.raises(InputError, match=r"junk\.tif: cannot read the DEM"):
        tessellate(junk)
    with pytest.raises(InputError, match="DEM file not found"):
        tessellate(tmp_path / "missing.tif")
    px, _ = pixel_centres(n=20)
    nocrs = write_dem(tmp_path / "nocrs.tif", px * 0.0, crs=None)
    with pytest.raises(InputError, match=r"nocrs\.tif: the raster has no CRS"):
        tessellate(nocrs)
    geo = write_dem(tmp_path / "geo.tif", px * 0.0, -117.0, 34.0, res=0.0003, crs="EPSG:4326")
    with pytest.raises(InputError, match=r"geo\.tif: the CRS is geographic.*EPSG:32611"):
        tessellate(geo)
    with pytest.raises(InputError, match="connectivity must be 6 or 12"):
        tessellate(plane_dem, connectivity=8)
    emptyregion = tmp_path / "region.gpkg"
    emptyregion.write_bytes(b"")
    with pytest.raises(InputError, match=r"region\.gpkg: the region file is empty"):
        tessellate(plane_dem, region=emptyregion)


def test_neighbour_links_are_every_pair_one_direction_apart() -> None:
    """hexgrid.neighbour_links against a brute force over a ragged set of cells."""
    rng = np.random.default_rng(3)
    qq, rr = np.meshgrid(np.arange(-3, 4), np.arange(-3, 4), indexing="ij")
    keep = rng.random(qq.size) < 0.7
    q, r = qq.ravel()[keep], rr.ravel()[keep]
    frm, to, k = hexgrid.neighbour_links(q, r)
    expected = {
        (a, b, d)
        for a in range(q.size)
        for b in range(q.size)
        for d, (dq, dr) in enumerate(hexgrid.DIRECTIONS)
        if q[b] - q[a] == dq and r[b] - r[a] == dr
    }
    assert set(zip(frm.tolist(), to.tolist(), k.tolist(), strict=True)) == expected
    assert len(frm) == len(expected)
    # every link has its reverse, in the opposite direction
    assert {(b, a, (d + 6) % 12) for a, b, d in expected} == expected
