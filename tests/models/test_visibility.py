"""Observers, the R3 line of sight, full-raster viewsheds and the gdal_viewshed cross-check."""

from __future__ import annotations

import argparse
import shutil
import subprocess
from pathlib import Path

import geopandas as gpd
import numpy as np
import pandas as pd
import pytest
import rasterio
from affine import Affine
from conftest import DATA
from pyproj import CRS, Transformer
from shapely.geometry import Point

from ugvplan.commands import viewshed as viewshed_cmd
from ugvplan.errors import InputError
from ugvplan.io.raster import Dem, read_dem, write_like
from ugvplan.models.observers import load_observers
from ugvplan.models.visibility import (
    EARTH_DIAMETER_M,
    GDAL_CURVATURE_COEFF,
    TILE,
    _expose_targets,
    _k,
    observers_seeing,
    tile_max,
    viewshed,
)

TUJUNGA = DATA / "bigtujunga_srtm30m_utm11.tif"
LIDAR = DATA / "mn_lidar_dem_1m.tif"
INL = DATA / "inl_esrp_dem_100m.tif"
CRS_UTM = CRS.from_epsg(32611)


def _flat(rows=101, cols=101, res=1.0) -> Dem:
    return Dem(
        z=np.zeros((rows, cols)),
        transform=Affine(res, 0, 0, 0, -res, rows * res),
        crs=CRS_UTM,
        path="flat",
    )


def _centre(dem: Dem, row: float, col: float) -> tuple[float, float]:
    t = dem.transform
    return t.c + t.a * (col + 0.5), t.f + t.e * (row + 0.5)


def _seen(dem: Dem, obs_rc, tgt_rc, oh=2.0, th=1.83, **kw) -> int:
    ox, oy = _centre(dem, *obs_rc)
    tx, ty = _centre(dem, *tgt_rc)
    obs = pd.DataFrame({"x": [ox], "y": [oy], "height_m": [oh]})
    return int(observers_seeing(dem.z, dem.transform, obs, [tx], [ty], th, **kw)[0])


# --- hand-made DEMs -------------------------------------------------------------------


@pytest.mark.parametrize("axis", ["row", "col", "diag"])
def test_wall_blocks_and_lowered_wall_does_not(axis):
    dem = _flat()
    if axis == "row":  # sight line along a row, wall is a column
        obs, tgt = (50, 10), (50, 90)
        dem.z[:, 50] = 5.0
    elif axis == "col":
        obs, tgt = (10, 50), (90, 50)
        dem.z[50, :] = 5.0
    else:
        obs, tgt = (10, 10), (90, 90)
        rr, cc = np.indices(dem.z.shape)
        dem.z[rr + cc == 100] = 5.0
    assert _seen(dem, obs, tgt) == 0
    # the line from eye 2.0 to top 1.83 is at 1.915 midway: a 1.9 m wall does not block
    dem.z[dem.z == 5.0] = 1.9
    assert _seen(dem, obs, tgt) == 1
    dem.z[dem.z == 1.9] = 1.93
    assert _seen(dem, obs, tgt) == 0


def test_target_behind_ridge_appears_when_target_rises():
    dem = _flat()
    dem.z[:, 50] = 5.0
    # eye 2 m at col 10, ridge top 5 m at col 50 -> grazing line is 5.75 m at col 60
    assert _seen(dem, (50, 10), (50, 60), th=1.83) == 0
    assert _seen(dem, (50, 10), (50, 60), th=5.70) == 0
    assert _seen(dem, (50, 10), (50, 60), th=5.80) == 1
    # the observer's height works the same way (eye 5.2 m: line at 60 is 4.95)
    assert _seen(dem, (50, 10), (50, 60), oh=5.2, th=0.0) == 0
    assert _seen(dem, (50, 10), (50, 60), oh=5.2, th=5.0) == 1


def test_terrain_is_interpolated_between_straddling_cells():
    dem = _flat()
    dem.z[50, 30:71] = 4.0  # a wall in row 50 only; row 51 is ground
    # a sight line along row 50.5 (half-way between rows 50 and 51, cell-centre units)
    # meets the wall interpolated to 2.0 m
    ox, oy = dem.transform.c + 10.5, dem.transform.f - 51.0
    tx, ty = dem.transform.c + 90.5, dem.transform.f - 51.0
    obs = pd.DataFrame({"x": [ox], "y": [oy], "height_m": [1.9]})
    assert observers_seeing(dem.z, dem.transform, obs, [tx], [ty], 1.9)[0] == 0
    obs["height_m"] = 2.1
    assert observers_seeing(dem.z, dem.transform, obs, [tx], [ty], 2.1)[0] == 1


def test_curvature_hides_a_flat_target_beyond_the_horizon():
    # eye 2 m over flat ground, target at ground level: hidden iff cc*d^2/D > 2 m,
    # i.e. d > sqrt(2 D / cc) = 5456 m with GDAL's cc = 0.85714.
    horizon = np.sqrt(2.0 * EARTH_DIAMETER_M / 0.85714)
    assert horizon == pytest.approx(5455.6, abs=0.5)
    dem = _flat(rows=3, cols=200, res=100.0)
    assert _seen(dem, (1, 0), (1, 50), th=0.0) == 1  # 5000 m
    assert _seen(dem, (1, 0), (1, 60), th=0.0) == 0  # 6000 m
    assert _seen(dem, (1, 0), (1, 60), th=0.0, curvature=False) == 1
    assert _seen(dem, (1, 0), (1, 60), th=0.0, curvature_coeff=0.0) == 1
    # a 1.83 m vehicle at 6 km is still visible: hidden only beyond ~(2.0, 1.83) horizons
    assert _seen(dem, (1, 0), (1, 60), th=1.83) == 1
    assert _seen(dem, (1, 0), (1, 150), th=1.83) == 0


def test_max_range_and_nodata_rules():
    dem = _flat()
    assert _seen(dem, (50, 10), (50, 90), max_range_m=79.0) == 0
    assert _seen(dem, (50, 10), (50, 90), max_range_m=81.0) == 1
    assert _seen(dem, (50, 10), (50, 90), max_range_m=80.0) == 1  # the range is included
    assert _seen(dem, (50, 10), (50, 90), max_range_m=np.inf) == 1  # inf = unlimited
    # nodata on the path is ignored; a target on nodata is not visible
    dem.z[:, 50] = np.nan
    assert _seen(dem, (50, 10), (50, 90)) == 1
    assert _seen(dem, (50, 10), (50, 50)) == 0
    vis = viewshed(dem.z, dem.transform, *_centre(dem, 50, 10))
    assert (vis[:, 50] == 255).all() and vis[50, 90] == 1


def test_observers_seeing_sums_single_observer_viewsheds():
    dem = read_dem(LIDAR)
    rc = [(200, 200), (37, 351), (380, 20)]
    xy = [_centre(dem, r, c) for r, c in rc]
    obs = pd.DataFrame({"x": [p[0] for p in xy], "y": [p[1] for p in xy], "height_m": 2.0})
    rows, cols = np.mgrid[0 : dem.shape[0] : 3, 0 : dem.shape[1] : 3]
    tx, ty = _centre(dem, rows.ravel(), cols.ravel())
    calls = []
    counts = observers_seeing(
        dem.z, dem.transform, obs, tx, ty, progress=lambda i, n: calls.append((i, n))
    )
    assert counts.dtype == np.int32 and calls == [(1, 3), (2, 3), (3, 3)]
    total = sum(
        viewshed(dem.z, dem.transform, x, y, method="r3")[rows.ravel(), cols.ravel()] for x, y in xy
    )
    assert np.array_equal(counts, total)
    assert 0.2 < counts.mean() / 3 < 0.9
    # with a perturbed DEM the observer ground moves with the DEM
    bumped = dem.z + 100.0
    assert np.array_equal(observers_seeing(bumped, dem.transform, obs, tx, ty), counts)


def test_r2_agrees_with_exact_r3():
    for path, rc in [(TUJUNGA, (300, 600)), (LIDAR, (200, 200))]:
        dem = read_dem(path)
        x, y = _centre(dem, *rc)
        r3 = viewshed(dem.z, dem.transform, x, y, method="r3")
        r2 = viewshed(dem.z, dem.transform, x, y, method="r2")
        assert (r2 == r3).mean() >= 0.995


@pytest.mark.parametrize("rc", [(70, 325), (259, 365), (388, 291)])
def test_r2_agrees_with_r3_for_ground_targets_on_lidar(rc):
    """A 0 m target on noisy 1 m lidar: R2 without the re-check of the cells its rays
    disagree on matched R3 on only 98.0 % of cells."""
    dem = read_dem(LIDAR)
    x, y = _centre(dem, *rc)
    r3 = viewshed(dem.z, dem.transform, x, y, 2.0, 0.0, method="r3")
    r2 = viewshed(dem.z, dem.transform, x, y, 2.0, 0.0, method="r2")
    assert (r2 == r3).mean() >= 0.99
    # deterministic whatever the thread schedule
    assert np.array_equal(r2, viewshed(dem.z, dem.transform, x, y, 2.0, 0.0, method="r2"))


def test_tile_max_is_the_highest_elevation_of_each_tile():
    rng = np.random.default_rng(3)
    z = rng.normal(100.0, 30.0, (3 * TILE + 5, 2 * TILE + 1))
    z[TILE + 2, 3] = np.nan
    got = tile_max(z)
    assert got.shape == (4, 3)
    for i in range(4):
        for j in range(3):
            tile = z[i * TILE : (i + 1) * TILE, j * TILE : (j + 1) * TILE]
            if i == 1 and j == 0:
                assert np.isnan(got[i, j])  # a nodata pixel: never a bound
            else:
                assert got[i, j] == tile.max()


def _all_seen(z, zmax, orc, eye_m, target_m, curvature):
    """Counts of one all-round observer at pixel ``orc`` over every pixel of ``z``."""
    rows, cols = np.mgrid[0 : z.shape[0], 0 : z.shape[1]]
    counts = np.zeros(z.size, dtype=np.int32)
    k = _k(curvature, GDAL_CURVATURE_COEFF)
    _expose_targets(
        z, zmax, float(orc[1]), float(orc[0]), z[orc] + eye_m, cols.ravel().astype(float),
        rows.ravel().astype(float), (z + target_m).ravel(), 30.0, 30.0, k, np.inf, 0.0, 1.0,
        -1.0, 0, 1.0, 1.0, counts, np.zeros(z.size), np.zeros(z.size),
    )  # fmt: skip
    return counts


@pytest.mark.parametrize(
    ("path", "orc", "eye_m", "target_m", "curvature"),
    [
        (TUJUNGA, (300, 600), 2.0, 1.83, True),
        (TUJUNGA, (120, 200), 2.0, 0.0, False),
        (LIDAR, (200, 200), 2.0, 0.0, True),
        (None, (40, 60), 0.0, 0.0, False),  # flat ground, eye and target on it: grazing
        (None, (10, 10), 2.0, 1.83, True),  # with nodata holes
    ],
)
def test_passing_over_clear_stretches_changes_no_line_of_sight(
    path, orc, eye_m, target_m, curvature
):
    """A ray's stretches whose tiles lie below the line are passed over at once; the same
    targets are seen as when every sample is tested (tiles of +inf)."""
    if path is None:
        z = np.zeros((90, 130))
        if orc == (10, 10):
            z = np.random.default_rng(1).normal(0.0, 2.0, z.shape).cumsum(0)
            z[30:33, 40:90] = np.nan
    else:
        z = read_dem(path).z[:400, :700].astype(np.float64)
    zmax = tile_max(z)
    every_sample = np.full_like(zmax, np.inf)
    fast = _all_seen(z, zmax, orc, eye_m, target_m, curvature)
    slow = _all_seen(z, every_sample, orc, eye_m, target_m, curvature)
    np.testing.assert_array_equal(fast, slow)
    assert 0 < fast.sum() < fast.size or path is None


def test_bad_observers_are_named():
    dem = read_dem(LIDAR)
    x0, y0, x1, _ = dem.bounds
    obs = pd.DataFrame({"x": [x0 + 10, x1 + 5], "y": [y0 + 10, y0 + 10], "height_m": 2.0})
    with pytest.raises(InputError, match=r"observer 1 at \(429657\.31"):
        observers_seeing(dem.z, dem.transform, obs, [x0 + 50], [y0 + 50])
    z = dem.z.copy()
    z[390, 10] = np.nan
    obs = pd.DataFrame({"x": [x0 + 10.5], "y": [y0 + 9.5], "height_m": 2.0})
    with pytest.raises(InputError, match=r"observer 0 .* nodata"):
        observers_seeing(z, dem.transform, obs, [x0 + 50], [y0 + 50])
    with pytest.raises(InputError, match="zero observers"):
        observers_seeing(z, dem.transform, obs.iloc[:0], [x0 + 50], [y0 + 50])


# --- gdal_viewshed cross-check and the command ------------------------------------------


def _gdal(path: Path, x: float, y: float, out: Path, cc: float, oz=2.0, tz=1.83) -> np.ndarray:
    cmd = ["gdal_viewshed", "-q", "-ox", repr(x), "-oy", repr(y), "-oz", str(oz)]
    cmd += ["-tz", str(tz), "-cc", str(cc), "-vv", "1", "-iv", "0", str(path), str(out)]
    subprocess.run(cmd, check=True, capture_output=True)
    with rasterio.open(out) as src:
        return src.read(1)


@pytest.mark.skipif(shutil.which("gdal_viewshed") is None, reason="gdal_viewshed not installed")
@pytest.mark.parametrize(
    ("path", "rc", "curv"),
    [
        (TUJUNGA, (300, 600), True),
        (TUJUNGA, (100, 1000), True),
        (LIDAR, (200, 200), True),
        (INL, (571, 572), True),
        (INL, (571, 572), False),
        (LIDAR, (70, 325), True),
    ],
)
@pytest.mark.parametrize("tz", [1.83, 0.0])
def test_agrees_with_gdal_viewshed(tmp_path, path, rc, curv, tz):
    dem = read_dem(path)
    x, y = _centre(dem, *rc)
    ref = _gdal(path, x, y, tmp_path / "g.tif", cc=0.85714 if curv else 0.0, tz=tz)
    for method in ("r3", "r2"):
        ours = viewshed(dem.z, dem.transform, x, y, 2.0, tz, curvature=curv, method=method)
        agree = float((ours == ref).mean())
        assert agree >= 0.99, (path.name, method, agree)
        assert abs(float(ours.mean()) - float(ref.mean())) < 0.01


def _run_cmd(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="ugvplan")
    viewshed_cmd.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    return args.func(args)


def test_viewshed_command_writes_01_uint8_with_nodata(tmp_path):
    dem = read_dem(LIDAR)
    z = dem.z.copy()
    z[:20, :30] = np.nan
    src = tmp_path / "dem.tif"
    write_like(dem, z, src, dtype="float32", nodata=-9999.0)
    x, y = _centre(dem, 200, 200)
    out = tmp_path / "vis.tif"
    rc = _run_cmd(["viewshed", str(src), "--observer", str(x), str(y), "--out", str(out)])
    assert rc == 0
    with rasterio.open(out) as ds:
        vis = ds.read(1)
        assert ds.dtypes[0] == "uint8" and ds.nodata == 255 and ds.crs == dem.crs
    assert (vis[:20, :30] == 255).all()
    assert set(np.unique(vis[20:, :])) == {0, 1}
    ref = viewshed(read_dem(src).z, dem.transform, x, y)
    assert np.array_equal(vis, ref)
    out3 = tmp_path / "vis3.tif"
    argv = ["viewshed", str(src), "--observer", str(x), str(y), "--out", str(out3)]
    _run_cmd([*argv, "--method", "r3", "--max-range", "100", "--target-height", "0"])
    with rasterio.open(out3) as ds:
        v3 = ds.read(1)
    rr, cc = np.indices(v3.shape)
    far = np.hypot(rr - 200, cc - 200) > 100.5
    assert (v3[far & (v3 != 255)] == 0).all() and v3[~far].mean() > 0.1
    with pytest.raises(InputError, match=r"observer 0 at \(0\.00, 0\.00\) is outside"):
        _run_cmd(["viewshed", str(src), "--observer", "0", "0", "--out", str(tmp_path / "o.tif")])
    assert not (tmp_path / "o.tif").exists()


# --- observers ----------------------------------------------------------------------------


def test_viewshed_command_checks_its_out_first(tmp_path):
    x, y = _centre(read_dem(LIDAR), 200, 200)
    argv = ["viewshed", str(LIDAR), "--observer", str(x), str(y), "--out"]
    missing = tmp_path / "nope" / "vis.tif"
    with pytest.raises(InputError, match=r"folder .*nope does not exist; create it first"):
        _run_cmd([*argv, str(missing)])
    assert not (tmp_path / "nope").exists()
    out = tmp_path / "vis.tif"
    out.write_text("mine")
    with pytest.raises(InputError, match="the file exists; pass --force"):
        _run_cmd([*argv, str(out)])
    assert out.read_text() == "mine"
    assert _run_cmd([*argv, str(out), "--force", "--max-range", "20"]) == 0
    with rasterio.open(out) as ds:
        assert ds.dtypes[0] == "uint8"


def test_observers_from_csv_geojson_and_gpkg_are_reprojected(tmp_path):
    dem = read_dem(TUJUNGA)
    xs = np.array([_centre(dem, 100, 100)[0], _centre(dem, 500, 900)[0]])
    ys = np.array([_centre(dem, 100, 100)[1], _centre(dem, 500, 900)[1]])
    # CSV in the DEM's CRS, one height given
    pd.DataFrame({"x": xs, "y": ys, "height_m": [10.0, np.nan]}).to_csv(tmp_path / "o.csv")
    a = load_observers(tmp_path / "o.csv", dem)
    assert list(a.columns) == [
        "observer", "x", "y", "height_m", "z_ground", "max_range_m", "azimuth_deg", "fov_deg"
    ]  # fmt: skip
    assert a["height_m"].tolist() == [10.0, 2.0]
    # no geometry columns: unlimited range, all round
    assert (a["max_range_m"] == np.inf).all() and (a["fov_deg"] == 360.0).all()
    assert (a["azimuth_deg"] == 0.0).all()
    assert np.allclose(a["z_ground"], [dem.z[100, 100], dem.z[500, 900]])
    # CSV in lon/lat with crs=...
    lon, lat = Transformer.from_crs(dem.crs, 4326, always_xy=True).transform(xs, ys)
    pd.DataFrame({"X": lon, "Y": lat}).to_csv(tmp_path / "ll.csv", index=False)
    b = load_observers(tmp_path / "ll.csv", dem, crs="EPSG:4326", default_height_m=3.0)
    assert np.allclose(b["x"], xs, atol=1e-3) and np.allclose(b["y"], ys, atol=1e-3)
    assert (b["height_m"] == 3.0).all()
    # GeoJSON (lon/lat) and GeoPackage (Web Mercator)
    g = gpd.GeoDataFrame(
        {"height_m": [4.0, 5.0]}, geometry=[Point(p) for p in zip(lon, lat, strict=True)]
    )
    g = g.set_crs(4326)
    g.to_file(tmp_path / "o.geojson", driver="GeoJSON")
    g.to_crs(3857).to_file(tmp_path / "o.gpkg", driver="GPKG")
    for name in ("o.geojson", "o.gpkg"):
        c = load_observers(tmp_path / name, dem)
        assert np.allclose(c["x"], xs, atol=1e-3) and np.allclose(c["y"], ys, atol=1e-3)
        assert c["height_m"].tolist() == [4.0, 5.0]


def test_observer_file_errors(tmp_path):
    dem = read_dem(LIDAR)
    with pytest.raises(InputError, match="not found"):
        load_observers(tmp_path / "missing.csv", dem)
    (tmp_path / "empty.csv").write_text("x,y\n")
    with pytest.raises(InputError, match="no observers"):
        load_observers(tmp_path / "empty.csv", dem)
    (tmp_path / "noy.csv").write_text("x,z\n1,2\n")
    with pytest.raises(InputError, match="no column 'y'"):
        load_observers(tmp_path / "noy.csv", dem)
    x0, y0, x1, _ = dem.bounds
    (tmp_path / "out.csv").write_text(f"x,y\n{x0 + 5},{y0 + 5}\n{x1 + 1000},{y0 + 5}\n")
    with pytest.raises(InputError, match=r"observer 1 at \(430652\.31, .* outside"):
        load_observers(tmp_path / "out.csv", dem)
    with pytest.raises(InputError, match="unknown placement"):
        load_observers({"auto": "random", "count": 3}, dem)
    with pytest.raises(InputError, match="count = 0"):
        load_observers({"auto": "grid", "count": 0}, dem)


def test_auto_highest_picks_high_separated_cells_in_the_band():
    dem = read_dem(TUJUNGA)
    x0, y0, x1, y1 = dem.bounds
    region = (x0 + 6000, y0 + 6000, x1 - 6000, y1 - 6000)
    obs = load_observers({"auto": "highest", "count": 6, "band_m": 3000}, dem, region)
    assert len(obs) == 6 and (obs["height_m"] == 2.0).all()
    # all in the band outside the region and within 3 km of it
    inside = (obs.x > region[0]) & (obs.x < region[2]) & (obs.y > region[1]) & (obs.y < region[3])
    assert not inside.any()
    assert (obs.x > region[0] - 3000).all() and (obs.x < region[2] + 3000).all()
    # the first is the highest cell of the band
    xc = dem.transform.c + 30 * (np.arange(dem.shape[1]) + 0.5)
    yc = dem.transform.f - 30 * (np.arange(dem.shape[0]) + 0.5)
    gx, gy = np.meshgrid(xc, yc)
    band = (gx >= region[0] - 3000) & (gx <= region[2] + 3000)
    band &= (gy >= region[1] - 3000) & (gy <= region[3] + 3000)
    band &= ~((gx >= region[0]) & (gx <= region[2]) & (gy >= region[1]) & (gy <= region[3]))
    assert obs["z_ground"].iloc[0] == pytest.approx(dem.z[band].max())
    assert obs["z_ground"].is_monotonic_decreasing
    d = np.hypot(
        obs.x.to_numpy()[:, None] - obs.x.to_numpy(), obs.y.to_numpy()[:, None] - obs.y.to_numpy()
    )
    area = band.sum() * 900.0
    assert d[np.triu_indices(6, 1)].min() >= 0.5 * np.sqrt(area / 6)
    tight = load_observers({"auto": "highest", "count": 3, "min_separation_m": 0}, dem)
    assert tight["z_ground"].iloc[0] == pytest.approx(np.nanmax(dem.z))


def test_auto_grid_is_regular_over_the_region():
    dem = read_dem(LIDAR)
    x0, _, _, y1 = dem.bounds
    obs = load_observers({"auto": "grid", "count": 9, "height_m": 5.0}, dem)
    assert len(obs) == 9 and (obs["height_m"] == 5.0).all()
    assert sorted(set(np.round(obs.x - x0, 6))) == pytest.approx([400 / 6, 200, 400 - 400 / 6])
    assert sorted(set(np.round(y1 - obs.y, 6))) == pytest.approx([400 / 6, 200, 400 - 400 / 6])
    assert len(load_observers({"auto": "grid", "count": 7}, dem)) == 7


def test_the_default_target_is_the_default_vehicle(tmp_path):
    """One height for the target: the HMMWV file's, in the library, the evaluation, the
    ``viewshed`` command and the workflow (for a vehicle file without ``height_m``)."""
    import yaml

    from ugvplan.evaluation.evaluate import TerrainWorld
    from ugvplan.models.vehicle import DEFAULT_VEHICLE, load_vehicle
    from ugvplan.models.visibility import HMMWV_HEIGHT_M
    from ugvplan.workflow.config import target_height

    assert load_vehicle().height_m == HMMWV_HEIGHT_M
    assert TerrainWorld.__dataclass_fields__["target_height_m"].default == HMMWV_HEIGHT_M
    data = yaml.safe_load(DEFAULT_VEHICLE.read_text())
    del data["height_m"]
    (tmp_path / "flat.yaml").write_text(yaml.safe_dump(data))
    region = {"visibility": {"target_height_m": None}, "vehicle": str(tmp_path / "flat.yaml")}
    assert load_vehicle(region["vehicle"]).height_m is None
    assert target_height(region) == HMMWV_HEIGHT_M
    assert target_height({**region, "visibility": {"target_height_m": 3.0}}) == 3.0
