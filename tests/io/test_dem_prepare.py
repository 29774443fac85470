"""Tests of DEM preparation: sources, mosaics, reprojection, lon/lat bounds."""

from __future__ import annotations

import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import rasterio
from conftest import DATA, write_dem
from pyproj import CRS, Geod, Transformer
from rasterio.transform import from_origin

from ugvplan.errors import InputError
from ugvplan.io import dem_prepare as dp
from ugvplan.io.raster import bilinear, read_dem

SEC = 1.0 / 3600.0

# A 1-arc-second tile in the San Gabriel Mountains (UTM 11N), pixel centres on whole seconds.
LON0, LAT0, NPIX = -118.17, 34.35, 150


def surface(lon, lat):
    """A smooth elevation field (m) of longitude/latitude (features ≈ 1 km)."""
    u = (np.asarray(lon) - LON0) * 92_000.0
    v = (LAT0 - np.asarray(lat)) * 111_000.0
    return 1200.0 + 60.0 * np.sin(u / 900.0) * np.cos(v / 1300.0) + 0.01 * u - 0.02 * v


def write_geo(
    path,
    lon0=LON0,
    lat0=LAT0,
    cols=NPIX,
    rows=NPIX,
    res=SEC,
    nodata=-9999.0,
    crs="EPSG:4326",
    holes=(),
):
    """Write a float32 lon/lat tile whose upper-left pixel centre is (lon0, lat0)."""
    transform = from_origin(lon0 - res / 2, lat0 + res / 2, res, res)
    c, r = np.meshgrid(np.arange(cols), np.arange(rows))
    lon, lat = transform @ (c + 0.5, r + 0.5)
    z = surface(lon, lat).astype(np.float32)
    for r0, r1, c0, c1 in holes:
        z[r0:r1, c0:c1] = nodata
    return write_dem(path, z, transform.c, transform.f, res, crs, nodata)


def write_utm(path, x0=390_000.0, y0=3_800_000.0, n=100, res=30.0, crs="EPSG:32611"):
    z = 1000.0 + np.add.outer(np.arange(n), np.arange(n)).astype(np.float32)
    return write_dem(path, z, x0, y0, res, crs, nodata=-9999.0)


def split_columns(src_path, out_w, out_e, mid, shared=True):
    """Write the west and east parts of a raster (sharing column ``mid`` if ``shared``)."""
    with rasterio.open(src_path) as src:
        z = src.read(1)
        t, crs, nodata, dtype = src.transform, src.crs, src.nodata, src.dtypes[0]
    c1 = mid + 1 if shared else mid
    for path, a, b in ((out_w, 0, c1), (out_e, mid, z.shape[1])):
        write_dem(path, z[:, a:b], t.c + a * t.a, t.f, t.a, crs, nodata, dtype)


# --------------------------------------------------------------------------- sources


def test_resolve_sources_file_list_and_globs(tmp_path):
    (tmp_path / "tiles").mkdir()
    for name in ("n34_w119.tif", "n34_w118.tif", "n35_w118.tif"):
        write_geo(tmp_path / "tiles" / name)
    one = dp.resolve_sources("tiles/n34_w118.tif", tmp_path)
    assert one == [tmp_path / "tiles" / "n34_w118.tif"]
    many = dp.resolve_sources(["tiles/n35_w118.tif", "tiles/n34_*.tif"], tmp_path)
    assert [p.name for p in many] == ["n34_w118.tif", "n34_w119.tif", "n35_w118.tif"]
    absolute = dp.resolve_sources([str(tmp_path / "tiles" / "*.tif")], Path("/nonexistent"))
    assert len(absolute) == 3
    with pytest.raises(InputError, match=r"n36_w118\.tif.*not found"):
        dp.resolve_sources(["tiles/n34_w118.tif", "tiles/n36_w118.tif"], tmp_path)
    with pytest.raises(InputError, match=r"'tiles/s\*\.tif' matches no file"):
        dp.resolve_sources("tiles/s*.tif", tmp_path)
    with pytest.raises(InputError, match="empty"):
        dp.resolve_sources([], tmp_path)


# --------------------------------------------------------------------------- needs / crs


def test_projected_dem_needs_no_preparation(tmp_path):
    utm = write_utm(tmp_path / "utm.tif")
    assert dp.needs_preparation([utm]) is False
    assert dp.needs_preparation([utm], "EPSG:32611") is False
    assert dp.needs_preparation([utm], "EPSG:32610") is True
    assert dp.target_crs([utm]) == CRS.from_epsg(32611)
    geo = write_geo(tmp_path / "geo.tif")
    assert dp.needs_preparation([geo]) is True
    assert dp.target_crs([geo]).to_epsg() == 32611  # lon −118.1: UTM zone 11N
    assert dp.target_crs([geo], "EPSG:3310").to_epsg() == 3310
    second = write_utm(tmp_path / "utm2.tif", x0=393_000.0)
    assert dp.needs_preparation([utm, second]) is True
    # The shipped DEMs are used as they are.
    for name in ("bigtujunga_srtm30m_utm11.tif", "mn_lidar_dem_1m.tif"):
        assert dp.needs_preparation([DATA / name]) is False


def test_no_crs_is_the_read_dem_error(tmp_path):
    bare = write_utm(tmp_path / "bare.tif", crs=None)
    with pytest.raises(InputError) as expected:
        read_dem(bare)
    with pytest.raises(InputError) as got:
        dp.needs_preparation([bare])
    assert str(got.value) == str(expected.value)
    assert "has no CRS" in str(got.value)
    geo = write_geo(tmp_path / "geo.tif")
    with pytest.raises(InputError, match=r"bare\.tif: the raster has no CRS"):
        dp.prepare_dem([geo, bare], tmp_path / "out.tif")


def test_geographic_dst_crs_is_refused(tmp_path):
    geo = write_geo(tmp_path / "geo.tif")
    with pytest.raises(InputError, match=r"dem_crs: .*not a projected CRS in metres"):
        dp.target_crs([geo], "EPSG:4326")
    with pytest.raises(InputError, match=r"dem_crs: 'EPSG:nonsense' is not a CRS"):
        dp.needs_preparation([geo], "EPSG:nonsense")


def test_tiles_in_different_crs_name_both(tmp_path):
    a = write_geo(tmp_path / "a.tif")
    b = write_geo(tmp_path / "b.tif", crs="EPSG:4269")  # NAD83 lon/lat
    with pytest.raises(InputError) as err:
        dp.prepare_dem([a, b], tmp_path / "out.tif")
    msg = str(err.value)
    assert "a.tif (EPSG:4326)" in msg and "b.tif (EPSG:4269)" in msg
    assert "different CRSs cannot be mosaicked" in msg and "gdalwarp -t_srs EPSG:4326" in msg
    assert "\n" not in msg
    assert not (tmp_path / "out.tif").exists()


def test_tiles_with_different_resolutions_name_both(tmp_path):
    a = write_geo(tmp_path / "one_sec.tif")
    b = write_geo(tmp_path / "three_sec.tif", res=3 * SEC, cols=50, rows=50)
    with pytest.raises(InputError) as err:
        dp.needs_preparation([a, b])
    msg = str(err.value)
    assert "one_sec.tif" in msg and "three_sec.tif" in msg
    assert "0.0002777777778" in msg and "0.0008333333333" in msg
    assert "different resolutions" in msg and "gdalwarp -tr" in msg


def test_a_file_that_is_not_a_raster(tmp_path):
    fake = tmp_path / "n34_w118.tif"
    fake.write_text("this is not a GeoTIFF\n")
    good = write_geo(tmp_path / "good.tif")
    with pytest.raises(InputError, match=r"n34_w118\.tif: not a readable raster"):
        dp.prepare_dem([good, fake], tmp_path / "out.tif")
    with pytest.raises(InputError, match=r"n34_w118\.tif: not a readable raster"):
        dp.needs_preparation([fake])


# --------------------------------------------------------------------------- prepare


def ground_spacing_geod(lon, lat, res=SEC):
    """Mean x/y ground spacing of a res-degree pixel at (lon, lat), from pyproj.Geod."""
    geod = Geod(ellps="WGS84")
    dx = geod.inv(lon, lat, lon + res, lat)[2]
    dy = geod.inv(lon, lat - res / 2, lon, lat + res / 2)[2]
    return 0.5 * (dx + dy)


def test_geographic_dem_is_reprojected_faithfully(tmp_path):
    geo = write_geo(tmp_path / "geo.tif", holes=[(10, 14, 20, 25)])
    info = dp.prepare_dem([geo], tmp_path / "dem.tif")
    dem = read_dem(tmp_path / "dem.tif")
    assert dem.crs.to_epsg() == 32611 and info["target_crs"] == "EPSG:32611"
    assert info["source_crs"] == "EPSG:4326" and info["reprojected"] is True
    # Resolution: the source's ground spacing (1″ at 34.33° N ≈ 25.5 × 30.8 m → 28 m).
    lat_c = LAT0 - (NPIX - 1) / 2 * SEC
    expected = ground_spacing_geod(LON0, lat_c)
    assert dem.res[0] == dem.res[1] == info["resolution_m"] == 28.0
    assert abs(info["resolution_m"] - expected) < 0.5
    # Elevations: the analytic surface at the output pixel centres (bilinear error only).
    rows, cols = dem.shape
    c, r = np.meshgrid(np.arange(cols), np.arange(rows))
    x, y = dem.transform @ (c + 0.5, r + 0.5)
    lon, lat = Transformer.from_crs(32611, 4326, always_xy=True).transform(x, y)
    ok = np.isfinite(dem.z)
    assert 0.8 < ok.mean() < 1.0  # wedges at the corners of the rotated tile are nodata
    # Away from the outer source pixels and the hole, where GDAL's kernel is complete.
    sc, sr = (lon - (LON0 - SEC / 2)) / SEC, ((LAT0 + SEC / 2) - lat) / SEC
    inner = (sc > 2) & (sc < NPIX - 2) & (sr > 2) & (sr < NPIX - 2)
    inner &= ~((sc > 18) & (sc < 27) & (sr > 8) & (sr < 16))
    err = np.abs(dem.z - surface(lon, lat))[ok & inner]
    assert err.size > 0.8 * ok.sum()
    assert np.median(err) < 0.03 and err.max() < 0.15  # relief ±60 m, slopes up to 7 %
    assert np.nanmax(np.abs(dem.z - surface(lon, lat))) < 1.0  # edges and hole too
    # The hole (source nodata) stays nodata: its centre maps to NaN.
    hole_lon, hole_lat = LON0 + 22 * SEC, LAT0 - 12 * SEC
    hx, hy = Transformer.from_crs(4326, 32611, always_xy=True).transform(hole_lon, hole_lat)
    hc, hr = ~dem.transform @ (hx, hy)
    assert np.isnan(dem.z[int(hr), int(hc)])
    assert 0 < info["nodata_fraction"] < 0.2
    assert info["shape"] == [rows, cols]
    # The file: float32, NaN nodata, tiled and DEFLATE compressed.
    with rasterio.open(tmp_path / "dem.tif") as src:
        assert src.dtypes[0] == "float32" and math.isnan(src.nodata)
        assert src.profile["tiled"] and src.compression.name.lower() == "deflate"
    assert not list(tmp_path.glob(".*"))  # no temporary files left


@pytest.mark.skipif(shutil.which("gdalwarp") is None, reason="gdalwarp not installed")
def test_same_as_gdalwarp_on_the_same_grid(tmp_path):
    geo = write_geo(tmp_path / "geo.tif")
    info = dp.prepare_dem([geo], tmp_path / "dem.tif")
    xmin, ymin, xmax, ymax = info["bounds"]
    res = info["resolution_m"]
    cmd = ["gdalwarp", "-q", "-t_srs", "EPSG:32611", "-r", "bilinear", "-te", str(xmin)]
    cmd += [str(ymin), str(xmax), str(ymax), "-tr", str(res), str(res), "-ot", "Float32"]
    cmd += ["-dstnodata", "nan", str(geo), str(tmp_path / "gdal.tif")]
    subprocess.run(cmd, check=True)
    ours, theirs = read_dem(tmp_path / "dem.tif"), read_dem(tmp_path / "gdal.tif")
    assert ours.transform.almost_equals(theirs.transform)
    both = np.isfinite(ours.z) & np.isfinite(theirs.z)
    assert both.mean() > 0.8
    assert np.abs(ours.z[both] - theirs.z[both]).max() < 0.05
    assert (np.isfinite(ours.z) != np.isfinite(theirs.z)).mean() < 0.02


@pytest.mark.parametrize("shared", [True, False])
def test_two_tiles_give_the_whole(tmp_path, shared):
    whole = write_geo(tmp_path / "whole.tif", holes=[(40, 45, 70, 80)])
    split_columns(whole, tmp_path / "w.tif", tmp_path / "e.tif", mid=75, shared=shared)
    a = dp.prepare_dem([whole], tmp_path / "from_whole.tif")
    tiles = dp.resolve_sources(["?.tif"], tmp_path)
    b = dp.prepare_dem(tiles, tmp_path / "from_tiles.tif")
    assert a["shape"] == b["shape"] and a["bounds"] == b["bounds"]
    assert len(b["tiles"]) == 2
    za, zb = read_dem(tmp_path / "from_whole.tif"), read_dem(tmp_path / "from_tiles.tif")
    assert za.transform == zb.transform
    np.testing.assert_array_equal(np.isnan(za.z), np.isnan(zb.z))
    np.testing.assert_allclose(za.z, zb.z, atol=1e-3, equal_nan=True)


def test_projected_tiles_keep_their_grid(tmp_path):
    whole = write_utm(tmp_path / "whole.tif")
    split_columns(whole, tmp_path / "w.tif", tmp_path / "e.tif", mid=40, shared=False)
    info = dp.prepare_dem([tmp_path / "w.tif", tmp_path / "e.tif"], tmp_path / "dem.tif")
    assert info["reprojected"] is False and info["resolution_m"] == 30.0
    assert info["nodata_fraction"] == 0.0
    za, zb = read_dem(whole), read_dem(tmp_path / "dem.tif")
    assert za.transform == zb.transform
    np.testing.assert_array_equal(za.z, zb.z)


def test_the_shipped_geographic_example(tmp_path):
    tiles = dp.resolve_sources("geographic/tiles/*.tif", DATA)
    one = dp.resolve_sources("geographic/bigtujunga_srtm1_4326.tif", DATA)
    a = dp.prepare_dem(one, tmp_path / "one.tif")
    b = dp.prepare_dem(tiles, tmp_path / "two.tif")
    assert a["target_crs"] == b["target_crs"] == "EPSG:32611"
    assert a["resolution_m"] == 28.0
    za, zb = read_dem(tmp_path / "one.tif"), read_dem(tmp_path / "two.tif")
    np.testing.assert_allclose(za.z, zb.z, atol=1e-3, equal_nan=True)
    # Close to the 30 m UTM DEM it was made from (two bilinear resamplings, Int16 rounding).
    src = read_dem(DATA / "bigtujunga_srtm30m_utm11.tif")
    xs = np.linspace(394_300, 396_600, 40)
    xx, yy = np.meshgrid(xs, np.linspace(3_797_400, 3_799_700, 40))
    diff = bilinear(za.z, za.transform, xx, yy) - bilinear(src.z, src.transform, xx, yy)
    assert np.isfinite(diff).all()
    assert np.median(np.abs(diff)) < 3.0


def test_all_nodata_leaves_no_output(tmp_path):
    geo = write_geo(tmp_path / "void.tif", holes=[(0, NPIX, 0, NPIX)])
    with pytest.raises(InputError, match="no valid elevation"):
        dp.prepare_dem([geo], tmp_path / "out.tif")
    assert not (tmp_path / "out.tif").exists()


def test_an_implausible_elevation_stops_the_preparation(tmp_path):
    """A tile with a 1e30 spike and a -32767 void it does not declare as nodata: the job
    names the tile, the value and its pixel, and writes no DEM (the config check of a
    DEM that is prepared by the job, with the same message)."""
    geo = write_geo(tmp_path / "spike.tif", holes=[(40, 41, 70, 71)], nodata=1e30)
    with rasterio.open(geo, "r+") as dst:
        dst.nodata = None  # the spike is no longer declared as nodata
    with pytest.raises(InputError) as err:
        dp.prepare_dem([geo], tmp_path / "out.tif")
    msg = str(err.value)
    assert msg.startswith(f"{geo}: elevation 1e+30 m at pixel row 40, col 70 (x -118.15")
    assert "outside the plausible [-500, 9000] m" in msg and "-a_nodata 1e+30" in msg
    assert "\n" not in msg and not (tmp_path / "out.tif").exists()
    void = write_geo(tmp_path / "void.tif", holes=[(0, 3, 0, NPIX)], nodata=-32767.0)
    with rasterio.open(void, "r+") as dst:
        dst.nodata = None
    with pytest.raises(InputError, match=r"void\.tif: elevation -32767 m at pixel row 0, col 0"):
        dp.prepare_dem([void], tmp_path / "out.tif")


def test_metres_per_degree_and_rounding():
    m_lon, m_lat = dp.metres_per_degree(0.0)
    assert m_lon == pytest.approx(111_319.5, abs=1.0)
    assert m_lat == pytest.approx(110_574.3, abs=1.0)
    geod = Geod(ellps="WGS84")
    m_lon60, _ = dp.metres_per_degree(60.0)
    assert m_lon60 == pytest.approx(geod.inv(0, 60, 1, 60)[2], rel=1e-4)
    assert dp.round_resolution(28.24) == 28.0
    assert dp.round_resolution(92.6) == 93.0
    assert dp.round_resolution(1.04) == 1.0


# --------------------------------------------------------------------------- bounds


def test_bounds_from_lonlat():
    box = dp.bounds_from_lonlat([-118.16, 34.30, -118.12, 34.34], "EPSG:32611")
    tr = Transformer.from_crs(4326, 32611, always_xy=True)
    xs, ys = tr.transform([-118.16, -118.12, -118.16, -118.12], [34.30, 34.30, 34.34, 34.34])
    assert box[0] <= min(xs) and box[2] >= max(xs)
    assert box[1] <= min(ys) and box[3] >= max(ys)
    assert box[2] - box[0] < 1.01 * (max(xs) - min(xs))
    # Densified: the box bounds the curved edge too (an edge midpoint is inside).
    mx, my = tr.transform(-118.14, 34.34)
    assert box[1] <= my <= box[3] and box[0] <= mx <= box[2]
    with pytest.raises(InputError, match=r"west -118\.1 must be < east -118\.2"):
        dp.bounds_from_lonlat([-118.1, 34.3, -118.2, 34.4], "EPSG:32611")
    with pytest.raises(InputError, match=r"south 34\.4 must be < north 34\.3"):
        dp.bounds_from_lonlat([-118.2, 34.4, -118.1, 34.3], "EPSG:32611")
    with pytest.raises(InputError, match=r"latitudes .* \[-90, 90\]"):
        dp.bounds_from_lonlat([-118.2, 34.3, -118.1, 95.0], "EPSG:32611")
    with pytest.raises(InputError, match=r"longitudes .* \[-180, 180\]"):
        dp.bounds_from_lonlat([394_000, 3_797_000, 396_000, 3_799_000], "EPSG:32611")
    with pytest.raises(InputError, match="four numbers"):
        dp.bounds_from_lonlat([1, 2, 3], "EPSG:32611")


def test_a_dem_in_feet_is_reprojected_to_metres(tmp_path):
    # NAD83 / California zone 5 (US survey feet), 100 ft pixels, around Big Tujunga.
    feet = write_utm(
        tmp_path / "feet.tif", x0=6_500_000.0, y0=1_900_000.0, res=100.0, crs="EPSG:2229"
    )
    assert dp.needs_preparation([feet]) is True
    assert dp.target_crs([feet]).to_epsg() == 32611
    assert dp.ground_spacing([feet]) == pytest.approx(30.48, abs=0.01)
    info = dp.prepare_dem([feet], tmp_path / "dem.tif")
    assert info["resolution_m"] == 30.0 and info["target_crs"] == "EPSG:32611"
    assert read_dem(tmp_path / "dem.tif").crs.to_epsg() == 32611
    geo = write_geo(tmp_path / "geo.tif")
    m_lon, m_lat = dp.metres_per_degree(34.0)
    assert dp.ground_spacing([geo], lat=34.0) == pytest.approx((m_lon + m_lat) / 2 / 3600)
