"""Per-cell Cloud-Optimized GeoTIFFs at the DEM's grid (ugvplan.io.cog)."""

import numpy as np
import pandas as pd
import pytest
import rasterio
import shapely
from affine import Affine
from pyproj import CRS

from ugvplan.io.cog import UINT8_NODATA, pixel_cells, write_cell_rasters
from ugvplan.io.raster import Dem
from ugvplan.terrain import hexgrid

SPACING = 30.0


def _grid(rows, cols, res=1.0, x0=500010.0, y_top=4000610.0):
    transform = Affine(res, 0, x0, 0, -res, y_top)
    dem = Dem(np.zeros((rows, cols)), transform, CRS.from_epsg(32611), "test")
    xmin, ymin, xmax, ymax = dem.bounds
    # the cells whose hexagons fit well inside the DEM (a margin stays outside them)
    q, r = hexgrid.candidates_in_bbox(xmin + 40, ymin + 40, xmax - 40, ymax - 40, SPACING)
    x, y = hexgrid.axial_to_xy(q, r, SPACING)
    cells = pd.DataFrame({"cell": np.arange(len(q)), "q": q, "r": r, "x": x, "y": y})
    return dem, cells


def test_pixels_take_the_value_of_the_cell_holding_their_centre(tmp_path):
    dem, cells = _grid(600, 640)  # more than one 512-pixel tile: overviews
    n = len(cells)
    speed = np.linspace(1.0, 50.0, n)
    speed[3] = np.inf  # impassable stays inf
    status = (np.arange(n) % 5).astype(np.int8)
    files = write_cell_rasters(
        dem, cells, {"speed": speed, "status": status}, tmp_path, spacing=SPACING
    )
    assert [f.name for f in files] == ["speed.tif", "status.tif"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["speed.tif", "status.tif"]
    for path, dtype in zip(files, ["float32", "uint8"], strict=True):
        with rasterio.open(path) as src:
            assert src.tags(ns="IMAGE_STRUCTURE").get("LAYOUT") == "COG"
            assert src.tags(ns="IMAGE_STRUCTURE").get("COMPRESSION") == "DEFLATE"
            assert src.dtypes[0] == dtype
            assert src.overviews(1)  # 600 × 640 pixels: one overview level
            assert src.block_shapes[0] == (512, 512)
            assert CRS.from_user_input(src.crs) == dem.crs
            assert src.transform == dem.transform
            assert src.shape == dem.shape
            band = src.read(1)
            rows, cols = rasterio.transform.rowcol(src.transform, cells["x"], cells["y"])
            got = band[np.asarray(rows), np.asarray(cols)]
            if dtype == "float32":
                assert np.isnan(src.nodata)
                np.testing.assert_array_equal(got, speed.astype(np.float32))
                assert np.isnan(band[0, 0])  # outside every cell
            else:
                assert src.nodata == UINT8_NODATA
                np.testing.assert_array_equal(got, status)
                assert band[0, 0] == UINT8_NODATA
                assert src.tags(1)["STATUS_4"] == "inside a no-go area"


def test_pixel_cells_match_the_hexagons():
    dem, cells = _grid(200, 220, res=2.0)
    index = pixel_cells(dem, cells, SPACING)
    hexes = hexgrid.hexagons(cells["x"].to_numpy(), cells["y"].to_numpy(), SPACING)
    rows, cols = np.mgrid[0 : dem.shape[0] : 7, 0 : dem.shape[1] : 7]
    xs, ys = rasterio.transform.xy(dem.transform, rows.ravel(), cols.ravel())
    points = shapely.points(np.asarray(xs), np.asarray(ys))
    got = index[rows.ravel(), cols.ravel()]
    for p, c in zip(points, got, strict=True):
        holders = np.flatnonzero(shapely.covers(hexes, p))  # a boundary: either
        assert (c == -1) if len(holders) == 0 else (c in holders)


def test_small_raster_has_no_overviews(tmp_path):
    dem, cells = _grid(300, 300)
    (path,) = write_cell_rasters(
        dem, cells, {"risk": np.ones(len(cells))}, tmp_path, spacing=SPACING
    )
    with rasterio.open(path) as src:
        assert src.tags(ns="IMAGE_STRUCTURE").get("LAYOUT") == "COG"
        assert src.overviews(1) == []  # a single tile needs none


def test_wrong_lengths_and_integer_ranges_are_refused(tmp_path):
    dem, cells = _grid(200, 200)
    assert len(cells) > 0
    with pytest.raises(ValueError, match="values for"):
        write_cell_rasters(dem, cells, {"risk": np.ones(2)}, tmp_path, spacing=SPACING)
    with pytest.raises(ValueError, match="0–254"):
        write_cell_rasters(
            dem, cells, {"status": np.full(len(cells), 300)}, tmp_path, spacing=SPACING
        )
    assert list(tmp_path.iterdir()) == []
