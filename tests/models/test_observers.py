"""Observers as a planner knows them: range and sector per observer, detection that fades
with distance, candidate posts and areas drawn per member, and the map helper."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import geopandas as gpd
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
import rasterio
from affine import Affine
from conftest import DATA, TEST_DATA, write_dem, write_raw_geojson
from pyproj import CRS, Transformer
from shapely.geometry import LineString, MultiPolygon, Point, box

from ugvplan.errors import InputError
from ugvplan.figures.common import save, setup_map
from ugvplan.figures.observers import draw_observers
from ugvplan.io.raster import Dem, read_dem
from ugvplan.models.dem_error import HELD_OUT, STREAM_OBSERVERS, MemberSettings, stream_rng
from ugvplan.models.detection import Detection
from ugvplan.models.observers import COLUMNS, load_candidates, load_observers, member_observers
from ugvplan.models.risk import aggregate_risk
from ugvplan.models.visibility import (
    DRAW_COLUMNS,
    HMMWV_HEIGHT_M,
    exposure,
    observers_seeing,
    viewshed,
    visibility_batch,
)

TUJUNGA = DATA / "bigtujunga_srtm30m_utm11.tif"
LIDAR = DATA / "mn_lidar_dem_1m.tif"
#: observers_seeing of the code before per-observer geometry existed (commit 9290cf1):
#: 8 observers (the bigtujunga region's auto placement, heights varied) on every third
#: cell centre of Big Tujunga; default parameters, a 2500 m range, and a 0 m target
#: without curvature.
BEFORE = TEST_DATA / "tujunga_counts_before_sectors.npz"
CRS_UTM = CRS.from_epsg(32611)


def _centre(dem: Dem, row, col):
    t = dem.transform
    return t.c + t.a * (np.asarray(col) + 0.5), t.f + t.e * (np.asarray(row) + 0.5)


def _all_cells(dem: Dem, every: int = 1):
    rows, cols = np.mgrid[0 : dem.shape[0] : every, 0 : dem.shape[1] : every]
    return (rows.ravel(), cols.ravel(), *_centre(dem, rows.ravel(), cols.ravel()))


def _bearing(ox, oy, tx, ty) -> np.ndarray:
    """Bearing in degrees clockwise from north, in [0, 360)."""
    return np.mod(np.degrees(np.arctan2(tx - ox, ty - oy)), 360.0)


def _in_sector(ox, oy, tx, ty, azimuth, fov, tol=1e-7) -> np.ndarray:
    """Targets within the sector; the observer's own spot (distance 0) counts as inside."""
    delta = np.mod(_bearing(ox, oy, tx, ty) - azimuth + 180.0, 360.0) - 180.0
    return (np.abs(delta) <= 0.5 * fov + tol) | ((tx == ox) & (ty == oy))


def _flat(rows=101, cols=101, res=1.0) -> Dem:
    return Dem(np.zeros((rows, cols)), Affine(res, 0, 0, 0, -res, rows * res), CRS_UTM, "flat")


# --- per-observer geometry ------------------------------------------------------------


def test_all_round_unlimited_no_detection_reproduce_the_old_counts_bit_for_bit():
    ref = np.load(BEFORE)
    dem = read_dem(TUJUNGA)
    _, _, tx, ty = _all_cells(dem, int(ref["every"]))
    obs = pd.DataFrame({"x": ref["obs_x"], "y": ref["obs_y"], "height_m": ref["obs_h"]})
    explicit = obs.assign(max_range_m=np.inf, azimuth_deg=77.0, fov_deg=360.0)
    for table in (obs, explicit):
        counts = observers_seeing(dem.z, dem.transform, table, tx, ty)
        assert counts.dtype == np.int32
        assert np.array_equal(counts, ref["counts"])
    flat = observers_seeing(dem.z, dem.transform, obs, tx, ty, 0.0, curvature=False)
    assert np.array_equal(flat, ref["counts_0m_flat"])
    # the global range, or the same range per observer, as before
    capped = observers_seeing(dem.z, dem.transform, obs, tx, ty, max_range_m=2500.0)
    assert np.array_equal(capped, ref["counts_2500m"])
    per_row = observers_seeing(dem.z, dem.transform, obs.assign(max_range_m=2500.0), tx, ty)
    assert np.array_equal(per_row, ref["counts_2500m"])
    # exposure without detection: p_detect = [n > 0], n_detect = n, exactly
    for det in (None, Detection(), Detection("logistic", d50_m=np.inf)):
        n, p, nd = exposure(dem.z, dem.transform, explicit, tx, ty, detection=det)
        assert np.array_equal(n, ref["counts"])
        assert np.array_equal(p, (n > 0).astype(np.float64)) and not np.signbit(p).any()
        assert np.array_equal(nd, n.astype(np.float64))


def test_loaded_geometry_columns_defaults_and_normalised_azimuth(tmp_path):
    dem = read_dem(LIDAR)
    x, y = _centre(dem, np.array([50, 200, 300]), np.array([50, 200, 100]))
    pd.DataFrame(
        {
            "x": x,
            "y": y,
            "height_m": [3.0, None, 1.0],
            "max_range_m": [150.0, None, "inf"],
            "azimuth_deg": [-90.0, 400.0, None],
            "fov_deg": [90.0, None, 360],
        }
    ).to_csv(tmp_path / "o.csv", index=False)
    obs = load_observers(tmp_path / "o.csv", dem, default_height_m=2.5, default_max_range_m=99.0)
    assert list(obs.columns) == COLUMNS
    assert obs["height_m"].tolist() == [3.0, 2.5, 1.0]
    assert obs["max_range_m"].tolist() == [150.0, 99.0, np.inf]
    assert obs["azimuth_deg"].tolist() == [270.0, 40.0, 0.0]
    assert obs["fov_deg"].tolist() == [90.0, 360.0, 360.0]
    auto = load_observers({"auto": "grid", "count": 4}, dem, default_max_range_m=120.0)
    assert (auto["max_range_m"] == 120.0).all() and (auto["fov_deg"] == 360.0).all()
    assert (load_observers({"auto": "grid", "count": 2}, dem)["max_range_m"] == np.inf).all()


@pytest.mark.parametrize(("azimuth", "fov"), [(0.0, 90.0), (300.0, 120.0), (135.0, 10.0)])
def test_sector_observer_sees_nothing_outside_its_sector(tmp_path, azimuth, fov):
    """One observer at the centre of the lidar DEM: p_any over a few members is 0 at every
    target whose bearing lies outside the sector (including one wrapping through north)
    and > 0 at some inside."""
    dem = read_dem(LIDAR)
    ox, oy = _centre(dem, 200, 200)
    one = tmp_path / "one.csv"
    pd.DataFrame({"x": [ox], "y": [oy], "azimuth_deg": [azimuth], "fov_deg": [fov]}).to_csv(
        one, index=False
    )
    obs = load_observers(one, dem)
    _, _, tx, ty = _all_cells(dem, 2)
    cells = pd.DataFrame({"cell": np.arange(tx.size), "x": tx, "y": ty})
    table, _ = visibility_batch(dem, cells, obs, [0, 1, 2], MemberSettings(0.3, 5.0, seed=4))
    p_any = aggregate_risk(
        table.pivot(index="member", columns="cell", values="observers_seeing").to_numpy(), 1
    )["p_any"].to_numpy()
    inside = _in_sector(ox, oy, tx, ty, azimuth, fov)
    assert (p_any[~inside] == 0).all()
    assert (p_any[inside] > 0).mean() > 0.05
    # the sector cuts the all-round visibility exactly: same line of sight inside
    allround = observers_seeing(dem.z, dem.transform, obs.assign(fov_deg=360.0), tx, ty)
    sector = observers_seeing(dem.z, dem.transform, obs, tx, ty)
    assert np.array_equal(sector, np.where(inside, allround, 0))


def test_sector_boundaries_are_included_on_a_flat_dem():
    dem = _flat()
    ox, oy = _centre(dem, 50, 50)
    # targets 20 m away due N, NE, E, SE, S, SW, W, NW
    b = np.arange(0, 360, 45.0)
    tx = ox + 20 * np.sin(np.radians(b))
    ty = oy + 20 * np.cos(np.radians(b))
    obs = pd.DataFrame({"x": [ox], "y": [oy], "azimuth_deg": [0.0], "fov_deg": [90.0]})
    seen = observers_seeing(dem.z, dem.transform, obs, tx, ty)
    assert seen.tolist() == [1, 1, 0, 0, 0, 0, 0, 1]
    obs["azimuth_deg"] = 90.0  # east
    assert observers_seeing(dem.z, dem.transform, obs, tx, ty).tolist() == [0, 1, 1, 1, 0, 0, 0, 0]


def test_per_observer_range_cuts_exactly_at_the_range():
    dem = _flat()
    ox, oy = _centre(dem, 50, 50)
    d = np.array([10.0, 29.999, 30.0, 30.001, 40.0])
    tx, ty = ox + d, np.full(d.size, oy)  # due east along the row
    obs = pd.DataFrame({"x": [ox], "y": [oy], "max_range_m": [30.0]})
    assert observers_seeing(dem.z, dem.transform, obs, tx, ty).tolist() == [1, 1, 1, 0, 0]
    # due south along the column, and at 30 m diagonally (just in, just out)
    ty2 = oy - d
    assert observers_seeing(dem.z, dem.transform, obs, np.full(d.size, ox), ty2).tolist() == [
        1, 1, 1, 0, 0
    ]  # fmt: skip
    diag = np.array([29.99, 30.01]) / np.sqrt(2)
    assert observers_seeing(dem.z, dem.transform, obs, ox + diag, oy + diag).tolist() == [1, 0]
    # the smaller of the observer's range and the global cap applies
    capped = observers_seeing(dem.z, dem.transform, obs, tx, ty, max_range_m=20.0)
    assert capped.tolist() == [1, 0, 0, 0, 0]
    wider = observers_seeing(dem.z, dem.transform, obs, tx, ty, max_range_m=35.0)
    assert wider.tolist() == [1, 1, 1, 0, 0]
    # two observers, each with its own range
    two = pd.DataFrame({"x": [ox, ox], "y": [oy, oy], "max_range_m": [30.0, 12.0]})
    assert observers_seeing(dem.z, dem.transform, two, tx, ty).tolist() == [2, 1, 1, 0, 0]


@pytest.mark.skipif(shutil.which("gdal_viewshed") is None, reason="gdal_viewshed not installed")
@pytest.mark.parametrize(
    ("path", "rc", "azimuth", "fov", "rng"),
    [(TUJUNGA, (300, 600), 45.0, 90.0, 8000.0), (LIDAR, (200, 200), 200.0, 60.0, np.inf)],
)
def test_sector_observer_agrees_with_masked_gdal_viewshed(tmp_path, path, rc, azimuth, fov, rng):
    """gdal_viewshed 3.6 has no angle options: its all-round output, masked afterwards by
    the sector and the range, is compared with our sector observer."""
    dem = read_dem(path)
    ox, oy = (float(v) for v in _centre(dem, *rc))
    out = tmp_path / "g.tif"
    cmd = ["gdal_viewshed", "-q", "-ox", repr(ox), "-oy", repr(oy), "-oz", "2"]
    cmd += ["-tz", str(HMMWV_HEIGHT_M), "-cc", "0.85714", "-vv", "1", "-iv", "0"]
    cmd += [str(path), str(out)]
    subprocess.run(cmd, check=True, capture_output=True)
    with rasterio.open(out) as src:
        ref = src.read(1).ravel()
    _, _, tx, ty = _all_cells(dem)
    mask = _in_sector(ox, oy, tx, ty, azimuth, fov)
    mask &= np.hypot(tx - ox, ty - oy) <= rng
    ref = np.where(mask, ref, 0)
    obs = pd.DataFrame(
        {"x": [ox], "y": [oy], "height_m": 2.0, "azimuth_deg": azimuth, "fov_deg": fov}
    ).assign(max_range_m=rng)
    ours, p_detect, _ = exposure(dem.z, dem.transform, obs, tx, ty)
    assert np.array_equal(p_detect, (ours > 0).astype(float))
    assert float((ours == ref).mean()) >= 0.99
    assert float((ours[mask] == ref[mask]).mean()) >= 0.98  # inside the sector alone
    assert ours[mask].mean() > 0.05 and (ours[~mask] == 0).all()
    # and exactly our own full-raster R3, masked the same way
    r3 = viewshed(dem.z, dem.transform, ox, oy, method="r3").ravel()
    assert np.array_equal(ours, np.where(mask, r3, 0))


# --- detection --------------------------------------------------------------------------


def test_detection_model_values_and_config():
    d = np.array([0.0, 500.0, 1000.0, 2000.0])
    assert Detection().probability(d).tolist() == [1.0, 1.0, 1.0, 1.0]
    log = Detection("logistic", d50_m=1000.0)
    assert log.probability(d) == pytest.approx([1.0, 0.8, 0.5, 0.2])
    steep = Detection("logistic", 1000.0, slope=8.0)
    assert steep.probability(d)[1] > 0.99 and steep.probability(d)[3] < 0.01
    assert Detection.from_config(None) == Detection()
    assert Detection.from_config({}) == Detection()
    assert Detection.from_config({"model": "logistic", "d50_m": 700, "slope": 3}) == Detection(
        "logistic", 700, 3
    )


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        (
            {"model": "logistic", "d50_m": 0.0},
            r"observers\.detection\.d50_m = 0\.0; it must be > 0",
        ),
        ({"model": "logistic", "d50_m": -5}, r"observers\.detection\.d50_m = -5"),
        ({"model": "logistic"}, r"observers\.detection\.d50_m is missing"),
        ({"model": "gauss", "d50_m": 100}, r"observers\.detection\.model = 'gauss'; use one of"),
        ({"model": "logistic", "d50_m": 100, "slope": 0}, r"observers\.detection\.slope = 0"),
        ({"model": "logistic", "d50_m": "far"}, r"observers\.detection\.d50_m = 'far'"),
    ],
)
def test_bad_detection_is_named(kw, match):
    with pytest.raises(InputError, match=match):
        Detection(**kw)
    with pytest.raises(InputError, match=match):
        Detection.from_config(kw)


def test_detection_config_unknown_key():
    with pytest.raises(InputError, match=r"observers\.detection: unknown key\(s\) d50"):
        Detection.from_config({"model": "logistic", "d50": 100})


def test_detection_fades_with_distance_and_limits():
    dem = read_dem(TUJUNGA)
    ox, oy = (float(v) for v in _centre(dem, 300, 600))
    _, _, tx, ty = _all_cells(dem, 2)
    obs = pd.DataFrame({"x": [ox, ox + 900.0], "y": [oy, oy - 600.0], "height_m": [2.0, 4.0]})
    n0, p0, nd0 = exposure(dem.z, dem.transform, obs, tx, ty)
    # a single observer: n_detect = [seen] * probability(distance), p_detect the same
    det = Detection("logistic", d50_m=1500.0, slope=2.5)
    one = obs.iloc[:1]
    n1, p1, nd1 = exposure(dem.z, dem.transform, one, tx, ty, detection=det)
    dist = np.hypot(tx - ox, ty - oy)
    assert np.allclose(nd1, n1 * det.probability(dist), rtol=1e-12, atol=1e-15)
    assert np.allclose(p1, nd1, rtol=1e-12, atol=1e-15)
    # two observers: p = 1 - (1 - d1)(1 - d2), n = d1 + d2
    n2, p2, nd2 = exposure(dem.z, dem.transform, obs, tx, ty, detection=det)
    assert np.array_equal(n2, n0)
    both = n2 == 2
    assert both.any()
    assert np.all(p2 <= nd2 + 1e-12) and np.all(p2 >= nd2 / 2 - 1e-12)
    assert np.all((p2 > 0) == (n2 > 0))
    # d50 -> 0: nobody detects beyond the observer's own spot; d50 -> inf: as "none"
    far = (dist > 1.0) & (np.hypot(tx - ox - 900.0, ty - oy + 600.0) > 1.0)
    _, pt, ndt = exposure(dem.z, dem.transform, obs, tx, ty, detection=Detection("logistic", 1e-9))
    assert pt[far].max() < 1e-20 and ndt[far].max() < 1e-20
    nh, ph, ndh = exposure(
        dem.z, dem.transform, obs, tx, ty, detection=Detection("logistic", 1e200)
    )
    assert np.array_equal(nh, n0) and np.array_equal(ph, p0) and np.array_equal(ndh, nd0)


# --- candidates ----------------------------------------------------------------------


def _lidar_areas(tmp_path: Path, dem: Dem, name="areas.gpkg", weights=None, crs=4326) -> Path:
    x0, y0, x1, y1 = dem.bounds
    small = box(x0 + 20, y0 + 20, x0 + 120, y0 + 120)  # 100 m x 100 m
    big = box(x1 - 220, y1 - 170, x1 - 20, y1 - 20)  # 200 m x 150 m, 3 times as big
    data = {} if weights is None else {"w": weights}
    g = gpd.GeoDataFrame(data, geometry=[small, big], crs=dem.crs)
    g.to_crs(crs).to_file(tmp_path / name)
    return tmp_path / name


def test_candidate_area_draws_differ_per_member_repeat_and_extend(tmp_path):
    dem = read_dem(LIDAR)
    cand = load_candidates(_lidar_areas(tmp_path, dem), dem, count=3)
    assert cand.kind == "polygons" and cand.count == 3
    fixed = load_observers(DATA / "observers" / "mn_lidar.csv", dem)
    _, _, tx, ty = _all_cells(dem, 25)
    cells = pd.DataFrame({"cell": np.arange(tx.size), "x": tx, "y": ty})
    settings = MemberSettings(0.3, 5.0, seed=11)
    t10, d10 = visibility_batch(dem, cells, fixed, range(10), settings, candidates=cand)
    t20, d20 = visibility_batch(dem, cells, fixed, range(20), settings, candidates=cand)
    assert list(d10.columns) == DRAW_COLUMNS
    assert list(t10.columns) == ["member", "cell", "observers_seeing", "p_detect", "n_detect"]
    assert t10["p_detect"].dtype == np.float32 and t10["n_detect"].dtype == np.float32
    # constant number of observers per member: the 6 fixed ones, then 3 drawn
    per = d20.groupby("member").size()
    assert (per == 9).all() and len(per) == 20
    first = d20[d20.observer < 6]
    assert (first["source"] == "fixed").all() and (
        d20[d20.observer >= 6].source == "candidate"
    ).all()
    # adding members changes none of the first ten (observers and visibility)
    pd.testing.assert_frame_equal(d10, d20[d20.member < 10].reset_index(drop=True))
    pd.testing.assert_frame_equal(t10, t20[t20.member < 10].reset_index(drop=True))
    # a different set per member, the same set again from the same seed
    drawn = d20[d20.source == "candidate"]
    sets = {
        tuple(np.round(g[["x", "y"]].to_numpy().ravel(), 6)) for _, g in drawn.groupby("member")
    }
    assert len(sets) == 20
    again = member_observers(fixed, cand, 11, (3, STREAM_OBSERVERS))
    pd.testing.assert_frame_equal(
        again.drop(columns="z_ground").assign(member=np.int32(3))[DRAW_COLUMNS],
        d20[d20.member == 3].reset_index(drop=True),
    )
    # candidates only: no fixed table, or an empty one (as a parquet file would hold)
    alone = member_observers(None, cand, 11, (3, STREAM_OBSERVERS))
    empty = member_observers(pd.DataFrame(columns=COLUMNS), cand, 11, (3, STREAM_OBSERVERS))
    pd.testing.assert_frame_equal(alone, empty)
    assert len(alone) == 3 and alone.observer.tolist() == [0, 1, 2]
    assert np.array_equal(alone.x.to_numpy(), again.x.to_numpy()[6:])
    other_seed = member_observers(fixed, cand, 12, (3, STREAM_OBSERVERS))
    assert not np.allclose(other_seed.x.to_numpy()[6:], again.x.to_numpy()[6:])
    # held-out realizations draw from their own streams
    held = member_observers(fixed, cand, 11, (HELD_OUT, 3, STREAM_OBSERVERS))
    assert not np.allclose(held.x.to_numpy()[6:], again.x.to_numpy()[6:])
    # the drawn observers are in the areas
    inside = [
        cand.geoms[0].contains(Point(x, y)) or cand.geoms[1].contains(Point(x, y))
        for x, y in drawn[["x", "y"]].to_numpy()
    ]
    assert all(inside)


def test_candidate_areas_are_covered_uniformly_or_by_weight(tmp_path):
    dem = read_dem(LIDAR)
    by_area = load_candidates(_lidar_areas(tmp_path, dem), dem, count=2000)
    obs = by_area.draw(np.random.default_rng(1))
    assert list(obs.columns) == COLUMNS and len(obs) == 2000
    in_small = np.array([by_area.geoms[0].contains(Point(p)) for p in obs[["x", "y"]].to_numpy()])
    assert in_small.mean() == pytest.approx(0.25, abs=0.03)  # areas 1 : 3
    # uniform inside: the four quadrants of the big area get a quarter each
    big = obs[~in_small]
    x0, y0, x1, y1 = by_area.geoms[1].bounds
    quad = (big.x > (x0 + x1) / 2).astype(int) * 2 + (big.y > (y0 + y1) / 2).astype(int)
    assert np.bincount(quad, minlength=4) / len(big) == pytest.approx([0.25] * 4, abs=0.04)
    # equal weights: each area half the draws whatever its size
    path = _lidar_areas(tmp_path, dem, "w.gpkg", weights=[1.0, 1.0])
    by_weight = load_candidates(path, dem, count=2000, weight_field="W")
    o2 = by_weight.draw(np.random.default_rng(1))
    in_small2 = np.array([by_weight.geoms[0].contains(Point(p)) for p in o2[["x", "y"]].to_numpy()])
    assert in_small2.mean() == pytest.approx(0.5, abs=0.03)
    # deterministic for a given generator
    pd.testing.assert_frame_equal(obs, by_area.draw(np.random.default_rng(1)))


def test_candidate_areas_skip_nodata_and_carry_their_geometry(tmp_path):
    dem = read_dem(LIDAR)
    z = dem.z.copy()
    z[:, :200] = np.nan  # the western half is nodata
    holed = Dem(z, dem.transform, dem.crs, "holed")
    x0, y0, x1, y1 = dem.bounds
    xm = (x0 + x1) / 2
    area = box(xm - 100, y0 + 50, xm + 100, y0 + 150)  # half on nodata
    parts = MultiPolygon([area, box(xm + 150, y1 - 60, xm + 190, y1 - 20)])
    g = gpd.GeoDataFrame(
        {"height_m": [6.0], "fov_deg": [120.0], "azimuth_deg": [10.0]}, geometry=[parts]
    )
    g.set_crs(dem.crs).to_file(tmp_path / "a.geojson", driver="GeoJSON")
    cand = load_candidates(tmp_path / "a.geojson", holed, count=500, default_max_range_m=300.0)
    obs = cand.draw(np.random.default_rng(0))
    assert (obs.x >= xm).all()  # never on the nodata half
    assert np.isfinite(obs.z_ground).all()
    assert (obs.height_m == 6.0).all() and (obs.fov_deg == 120.0).all()
    assert (obs.azimuth_deg == 10.0).all() and (obs.max_range_m == 300.0).all()


def test_candidate_points_by_weight(tmp_path):
    dem = read_dem(LIDAR)
    x, y = _centre(dem, np.array([50, 100, 150, 200, 250]), np.array([60, 120, 180, 240, 300]))
    pd.DataFrame({"x": x, "y": y, "weight": [0.0, 1.0, 2.0, 3.0, 4.0], "fov_deg": 180}).to_csv(
        tmp_path / "posts.csv", index=False
    )
    one = load_candidates(tmp_path / "posts.csv", dem, count=1, weight_field="weight")
    assert one.kind == "points"
    hits = np.zeros(5)
    for k in range(4000):
        o = one.draw(stream_rng(5, (k, STREAM_OBSERVERS)))
        hits[np.flatnonzero(np.isclose(x, o.x.iloc[0]))] += 1
        assert o.fov_deg.iloc[0] == 180.0
    assert hits[0] == 0  # a zero weight is never drawn
    assert hits / hits.sum() == pytest.approx([0, 0.1, 0.2, 0.3, 0.4], abs=0.025)
    # four of the five without replacement: always the four with a weight > 0
    four = load_candidates(tmp_path / "posts.csv", dem, count=4, weight_field="weight")
    for k in range(50):
        o = four.draw(stream_rng(5, (k, STREAM_OBSERVERS)))
        assert sorted(o.x.round(6)) == sorted(np.round(x[1:], 6))
    # no weight field: equally likely
    flat = load_candidates(tmp_path / "posts.csv", dem, count=5)
    assert sorted(flat.draw(np.random.default_rng(3)).x.round(6)) == sorted(np.round(x, 6))
    # a CSV in lon/lat with crs=...
    lon, lat = Transformer.from_crs(dem.crs, 4326, always_xy=True).transform(x, y)
    pd.DataFrame({"X": lon, "Y": lat}).to_csv(tmp_path / "ll.csv", index=False)
    ll = load_candidates(tmp_path / "ll.csv", dem, count=5, crs="EPSG:4326")
    drawn = ll.draw(np.random.default_rng(3)).sort_values("x")
    assert np.allclose(drawn.x, np.sort(x), atol=1e-3) and (drawn.fov_deg == 360.0).all()


def test_member_observers_without_candidates_is_the_fixed_set():
    dem = read_dem(LIDAR)
    fixed = load_observers(DATA / "observers" / "mn_lidar.csv", dem)
    out = member_observers(fixed, None, 3, (0, STREAM_OBSERVERS))
    pd.testing.assert_frame_equal(out.drop(columns="source"), fixed)
    assert (out.source == "fixed").all()
    with pytest.raises(InputError, match="no fixed observers and no candidates"):
        member_observers(None, None, 3, (0, STREAM_OBSERVERS))


# --- bad input ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("column", "value", "match"),
    [
        ("fov_deg", 0, r"row 1 \(observer 1\), column fov_deg = 0(\.0)?; it must be in \(0, 360\]"),
        ("fov_deg", 400, r"column fov_deg = 400(\.0)?; it must be in \(0, 360\]"),
        ("fov_deg", "wide", r"column fov_deg = 'wide'"),
        ("max_range_m", -10, r"column max_range_m = -10(\.0)?; it must be > 0 metres"),
        ("azimuth_deg", "north", r"row 1 \(observer 1\), column azimuth_deg = 'north'; it must"),
        ("azimuth_deg", "inf", r"column azimuth_deg = inf; it must be a finite number"),
        ("height_m", -1, r"column height_m = -1(\.0)?; it must be a number >= 0"),
    ],
)
def test_bad_geometry_columns_are_named(tmp_path, column, value, match):
    dem = read_dem(LIDAR)
    x, y = _centre(dem, np.array([50, 60]), np.array([50, 60]))
    df = pd.DataFrame({"x": x, "y": y, column: pd.Series([None, value], dtype=object)})
    df.to_csv(tmp_path / "bad.csv", index=False)
    with pytest.raises(InputError, match=str(tmp_path / "bad.csv").replace(".", r"\.")):
        load_observers(tmp_path / "bad.csv", dem)
    with pytest.raises(InputError, match=match):
        load_observers(tmp_path / "bad.csv", dem)
    # candidates report the feature, the same rule
    with pytest.raises(InputError, match=rf"bad\.csv: row 1 \(feature 1\), column {column}"):
        load_candidates(tmp_path / "bad.csv", dem, count=1)


def test_a_bad_observers_table_is_named_by_row():
    dem = _flat()
    obs = pd.DataFrame({"x": [10.5, 20.5], "y": [10.5, 20.5], "fov_deg": [90.0, 720.0]})
    with pytest.raises(InputError, match=r"observers table: row 1 \(observer 1\), column fov"):
        exposure(dem.z, dem.transform, obs, [30.5], [30.5])
    with pytest.raises(InputError, match=r"max_range_m = 0; it must be > 0 metres"):
        exposure(dem.z, dem.transform, obs.iloc[:1], [30.5], [30.5], max_range_m=0)


def test_bad_default_range():
    dem = read_dem(LIDAR)
    with pytest.raises(InputError, match=r"default_max_range_m = -1\.0; it must be > 0"):
        load_observers({"auto": "grid", "count": 2}, dem, default_max_range_m=-1.0)


def _write(tmp_path: Path, name: str, geoms, crs, **cols) -> Path:
    gpd.GeoDataFrame(cols, geometry=geoms, crs=crs).to_file(tmp_path / name)
    return tmp_path / name


def test_bad_candidates_are_named(tmp_path):
    dem = read_dem(LIDAR)
    x0, y0, x1, y1 = dem.bounds
    p = [Point(x0 + 10, y0 + 10), Point(x0 + 50, y0 + 50)]
    a = box(x0 + 10, y0 + 10, x0 + 60, y0 + 60)
    (tmp_path / "empty.csv").write_text("x,y\n")
    with pytest.raises(InputError, match=r"empty\.csv: no candidate features"):
        load_candidates(tmp_path / "empty.csv", dem, 1)
    (tmp_path / "empty.geojson").write_text('{"type": "FeatureCollection", "features": []}')
    with pytest.raises(InputError, match=r"empty\.geojson: no candidate features"):
        load_candidates(tmp_path / "empty.geojson", dem, 1)
    lines = _write(tmp_path, "l.gpkg", [LineString([(x0, y0), (x1, y1)])], dem.crs)
    with pytest.raises(InputError, match=r"l\.gpkg: the candidates file holds \['LineString'\]"):
        load_candidates(lines, dem, 1)
    mixed = _write(tmp_path, "m.geojson", [p[0], a], dem.crs)
    with pytest.raises(InputError, match=r"m\.geojson: .* mixes points and polygons"):
        load_candidates(mixed, dem, 1)
    pts = _write(
        tmp_path, "p.gpkg", p, dem.crs, w=[1.0, -2.0], z=[0.0, 0.0], e=[1.0, np.nan], o=[1.0, 0]
    )
    with pytest.raises(InputError, match=r"p\.gpkg: no column 'weight' .*weight_field"):
        load_candidates(pts, dem, 1, weight_field="weight")
    with pytest.raises(InputError, match=r"p\.gpkg: row 1, column w = -2\.0; weights"):
        load_candidates(pts, dem, 1, weight_field="w")
    with pytest.raises(InputError, match=r"p\.gpkg: row 1, column e = nan; weights .* finite"):
        load_candidates(pts, dem, 1, weight_field="e")
    with pytest.raises(InputError, match=r"p\.gpkg: every value of column z .* is 0"):
        load_candidates(pts, dem, 1, weight_field="z")
    with pytest.raises(InputError, match=r"p\.gpkg: observers\.candidates\.count = 0; .* >= 1"):
        load_candidates(pts, dem, 0)
    with pytest.raises(InputError, match=r"count = 3 but there are only 2 candidate points"):
        load_candidates(pts, dem, 3)
    with pytest.raises(InputError, match=r"only 1 candidate points with o > 0 .*without repl"):
        load_candidates(pts, dem, 2, weight_field="o")
    off = _write(tmp_path, "off.gpkg", [Point(x1 + 500, y0 + 10)], dem.crs)
    with pytest.raises(InputError, match=r"off\.gpkg: the candidates layer .* does not overlap"):
        load_candidates(off, dem, 1)
    offside = _write(
        tmp_path, "offside.gpkg", [Point(x0 + 5, y0 + 5), Point(x1 + 500, y0)], dem.crs
    )
    with pytest.raises(InputError, match=r"offside\.gpkg: candidate point 1 at .* outside the DEM"):
        load_candidates(offside, dem, 1)
    far = _write(tmp_path, "far.gpkg", [a, box(x1 + 100, y0, x1 + 200, y0 + 100)], dem.crs)
    with pytest.raises(InputError, match=r"far\.gpkg: candidate area 1 lies entirely outside"):
        load_candidates(far, dem, 1)
    z = dem.z.copy()
    z[:100, :100] = np.nan  # the north-west corner
    holed = Dem(z, dem.transform, dem.crs, "holed")
    nw = _write(tmp_path, "nw.gpkg", [box(x0 + 10, y1 - 60, x0 + 60, y1 - 10)], dem.crs)
    with pytest.raises(InputError, match=r"nw\.gpkg: candidate area 0 .* only on nodata"):
        load_candidates(nw, holed, 1)
    # an area of weight 0 is never drawn and so not checked
    ok = load_candidates(_write(tmp_path, "ok.gpkg", [a, box(x1 + 100, y0, x1 + 200, y0 + 100)],
                                dem.crs, w=[1.0, 0.0]), dem, 2, weight_field="w")  # fmt: skip
    assert (ok.draw(np.random.default_rng(0)).x < x0 + 60).all()


# --- the map helper -------------------------------------------------------------------


def test_draw_observers_adds_wedges_circles_and_candidates(tmp_path):
    dem = read_dem(LIDAR)
    x, y = _centre(dem, np.array([100, 300, 200]), np.array([100, 300, 50]))
    obs = pd.DataFrame(
        {
            "x": x,
            "y": y,
            "max_range_m": [80.0, np.inf, 60.0],
            "azimuth_deg": [90.0, 0.0, 0.0],
            "fov_deg": [60.0, 90.0, 360.0],
        }
    )
    cand = load_candidates(_lidar_areas(tmp_path, dem), dem, count=2)
    cells = gpd.GeoDataFrame(geometry=[box(*dem.bounds)], crs=dem.crs)
    fig, ax = plt.subplots()
    setup_map(ax, dem, cells, "observers")
    handles = draw_observers(ax, obs, cand)
    labels = [h.get_label() for h in handles]
    assert labels == [
        "candidate area (2 drawn per member)", "observer", "field of view", "observer range"
    ]  # fmt: skip
    from matplotlib.patches import Circle, Wedge

    wedges = [p for p in ax.patches if isinstance(p, Wedge)]
    circles = [p for p in ax.patches if isinstance(p, Circle) and not isinstance(p, Wedge)]
    assert len(wedges) == 2 and len(circles) == 1
    # the east-facing 60° sector spans -30°..30° from east; the unlimited one a fifth
    assert (wedges[0].theta1, wedges[0].theta2, wedges[0].r) == (-30.0, 30.0, 80.0)
    assert (wedges[1].theta1, wedges[1].theta2) == (45.0, 135.0)
    assert wedges[1].r == pytest.approx(max(np.ptp(ax.get_xlim()), np.ptp(ax.get_ylim())) / 5)
    assert circles[0].radius == 60.0
    save(fig, tmp_path / "obs.png")
    assert (tmp_path / "obs.png").read_bytes()[:4] == b"\x89PNG"
    # candidate points: hollow markers
    pd.DataFrame({"x": x, "y": y}).to_csv(tmp_path / "c.csv", index=False)
    fig, ax = plt.subplots()
    h = draw_observers(ax, None, load_candidates(tmp_path / "c.csv", dem, 1))
    assert [a.get_label() for a in h] == ["candidate post (1 drawn per member)"]
    assert ax.collections[0].get_facecolors().size == 0
    plt.close(fig)


# --- files off the DEM, repeated rows ------------------------------------------------


def _flat_dem(tmp_path: Path) -> Dem:
    """A flat 500 × 500 m DEM (EPSG:32611, x from 500,000, y from 4,000,000)."""
    return read_dem(write_dem(tmp_path / "flat.tif", np.full((50, 50), 100.0), res=10.0))


def test_an_observers_file_off_the_dem_names_its_crs_and_the_fix(tmp_path):
    dem = _flat_dem(tmp_path)
    # longitudes and latitudes in a CSV read in the DEM's CRS (no observers.crs)
    (tmp_path / "lonlat.csv").write_text("x,y\n-117.0,36.1\n-117.01,36.12\n")
    with pytest.raises(InputError) as err:
        load_observers(tmp_path / "lonlat.csv", dem)
    msg = str(err.value)
    assert msg.startswith(f"{tmp_path / 'lonlat.csv'}: the observers layer")
    assert "does not overlap the DEM" in msg and "[500000, 4000000, 500500, 4000500]" in msg
    assert "read in the DEM's CRS (EPSG:32611)" in msg and "set observers.crs" in msg
    # the same CSV with the CRS that is given, but wrong: the key is named
    (tmp_path / "utm.csv").write_text("x,y\n500100,4000100\n")
    with pytest.raises(InputError, match=r"utm\.csv: .* read in EPSG:32612 as observers\.crs"):
        load_observers(tmp_path / "utm.csv", dem, crs="EPSG:32612")
    # a GeoJSON in metres without a crs member
    gj = write_raw_geojson(tmp_path / "posts.geojson", [Point(500_100, 4_000_100)])
    with pytest.raises(InputError, match=r"posts\.geojson: .*CRS.*GeoJSON's default.*metres"):
        load_observers(gj, dem)
    with pytest.raises(InputError, match=r"posts\.geojson: .*observers\.candidates\.crs"):
        load_candidates(gj, dem, 1)


def test_repeated_observer_rows_are_kept_once_with_a_warning(tmp_path, caplog):
    dem = _flat_dem(tmp_path)
    path = tmp_path / "o.csv"
    path.write_text(
        "x,y,height_m,name\n"
        "500100,4000100,2,a\n"
        "500300,4000300,2,b\n"
        "500100,4000100,2.0,a\n"  # row 0 again (2.0 is 2)
        "500100,4000100,5,a\n"  # same post, another height: another observer
        "500300,4000300,,b\n"  # row 1 again (empty height = the 2 m default)
    )
    with caplog.at_level("WARNING", logger="ugvplan.models.observers"):
        obs = load_observers(path, dem)
    assert obs["observer"].tolist() == [0, 1, 2]
    assert obs[["x", "y", "height_m"]].values.tolist() == [
        [500100, 4000100, 2], [500300, 4000300, 2], [500100, 4000100, 5]
    ]  # fmt: skip
    (record,) = caplog.records
    assert str(path) in record.getMessage()
    assert "row 2 repeats row 0; row 4 repeats row 1" in record.getMessage()
    # without repeats nothing is logged and nothing changes
    caplog.clear()
    path.write_text("x,y\n500100,4000100\n500300,4000300\n")
    with caplog.at_level("WARNING", logger="ugvplan.models.observers"):
        assert len(load_observers(path, dem)) == 2
    assert not caplog.records
