"""Make the example inputs of the "real-world inputs" features from the Big Tujunga DEM.

Writes (all small, committed; rerun to regenerate them byte for byte):

* ``data/geographic/bigtujunga_srtm1_4326.tif`` — the Big Tujunga SRTM DEM warped back to
  what a download looks like: EPSG:4326, 1 arc-second pixels with their centres on whole
  arc-seconds (as SRTM / Copernicus tiles), Int16 metres, nodata −32768, bilinear;
  about 5 km × 5 km around the example region;
* ``data/geographic/tiles/bigtujunga_srtm1_4326_{w,e}.tif`` — its west and east halves,
  sharing their middle pixel column as adjacent 1° tiles share their edge;
* ``data/roads/bigtujunga_roads.geojson`` — a ``track`` along the side valley (least-cost
  pixel path between the ``sw_to_ne`` mission points) and a ``trail`` from it up to the
  western ridge (steeper grades allowed), computed on the 30 m DEM with a slope-based cost
  and :func:`scipy.sparse.csgraph.dijkstra`, simplified to within 30 m; field ``class``;
  EPSG:32611;
* ``data/no_go/bigtujunga_no_go.geojson`` — two hand-drawn polygons (a debris basin on the floor
  of a tributary and a private parcel), WGS 84 longitude/latitude;
* ``data/missions/bigtujunga.csv`` — four missions given as WGS 84 lon/lat.

Usage: ``python data/make_examples.py`` (from the repository root or anywhere).
"""

from __future__ import annotations

import math
from pathlib import Path

import geopandas as gpd
import numpy as np
import pandas as pd
import rasterio
import rasterio.warp
import shapely
from affine import Affine
from pyproj import Transformer
from rasterio.enums import Resampling
from rasterio.windows import from_bounds
from scipy import sparse
from scipy.sparse.csgraph import dijkstra

DATA = Path(__file__).resolve().parent
SOURCE = DATA / "bigtujunga_srtm30m_utm11.tif"
UTM = "EPSG:32611"

#: The example region of config/config.yaml (EPSG:32611).
REGION = (394200.0, 3797300.0, 396700.0, 3799800.0)
#: Margin around the region kept in the geographic tile (m).
MARGIN_M = 1200.0
ARCSEC = 1.0 / 3600.0


def geographic_tile() -> Path:
    """Warp the UTM DEM onto a 1-arc-second EPSG:4326 grid, SRTM-like."""
    xmin, ymin, xmax, ymax = REGION
    west, south, east, north = rasterio.warp.transform_bounds(
        UTM,
        "EPSG:4326",
        xmin - MARGIN_M,
        ymin - MARGIN_M,
        xmax + MARGIN_M,
        ymax + MARGIN_M,
        densify_pts=21,
    )
    # Pixel centres on whole arc-seconds, edges half a second out (as 1° SRTM tiles).
    c_west = math.floor(west / ARCSEC)
    c_east = math.ceil(east / ARCSEC)
    c_south = math.floor(south / ARCSEC)
    c_north = math.ceil(north / ARCSEC)
    width = c_east - c_west + 1
    height = c_north - c_south + 1
    transform = Affine(ARCSEC, 0, (c_west - 0.5) * ARCSEC, 0, -ARCSEC, (c_north + 0.5) * ARCSEC)
    with rasterio.open(SOURCE) as src:
        z = np.full((height, width), np.nan, dtype=np.float32)
        rasterio.warp.reproject(
            source=rasterio.band(src, 1),
            destination=z,
            src_nodata=src.nodata,
            dst_transform=transform,
            dst_crs="EPSG:4326",
            dst_nodata=np.nan,
            resampling=Resampling.bilinear,
        )
    nodata = -32768
    zi = np.where(np.isfinite(z), np.rint(z), nodata).astype(np.int16)
    profile = dict(
        driver="GTiff",
        width=width,
        height=height,
        count=1,
        dtype="int16",
        crs="EPSG:4326",
        transform=transform,
        nodata=nodata,
        compress="deflate",
        predictor=2,
    )
    out = DATA / "geographic" / "bigtujunga_srtm1_4326.tif"
    out.parent.mkdir(parents=True, exist_ok=True)
    with rasterio.open(out, "w", **profile) as dst:
        dst.write(zi, 1)
    # Two half tiles sharing the middle column.
    mid = width // 2
    for name, c0, c1 in (("w", 0, mid + 1), ("e", mid, width)):
        part = DATA / "geographic" / "tiles" / f"bigtujunga_srtm1_4326_{name}.tif"
        part.parent.mkdir(parents=True, exist_ok=True)
        p = dict(profile, width=c1 - c0, transform=transform * Affine.translation(c0, 0))
        with rasterio.open(part, "w", **p) as dst:
            dst.write(zi[:, c0:c1], 1)
    print(f"{out.relative_to(DATA)}: {width} x {height} px, lon {west:.4f}..{east:.4f}")
    return out


def least_cost_path(z, transform, start, goal, grade_scale: float) -> shapely.LineString:
    """Least-cost 8-connected path over pixel centres, edge cost = length · (1 + (grade /
    scale)²), simplified to within one pixel (Douglas-Peucker) to drop the pixel staircase."""
    rows, cols = z.shape
    res = abs(transform.a)
    idx = np.arange(rows * cols).reshape(rows, cols)
    heads, tails, costs = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        r0, r1 = max(0, -dr), rows - max(0, dr)
        c0, c1 = max(0, -dc), cols - max(0, dc)
        a = idx[r0:r1, c0:c1]
        b = idx[r0 + dr : r1 + dr, c0 + dc : c1 + dc]
        length = res * math.hypot(dr, dc)
        grade = np.abs(z[r0 + dr : r1 + dr, c0 + dc : c1 + dc] - z[r0:r1, c0:c1]) / length
        cost = length * (1.0 + (grade / grade_scale) ** 2)
        heads += [a.ravel(), b.ravel()]
        tails += [b.ravel(), a.ravel()]
        costs += [cost.ravel(), cost.ravel()]
    graph = sparse.csr_matrix(
        (np.concatenate(costs), (np.concatenate(heads), np.concatenate(tails))),
        shape=(rows * cols, rows * cols),
    )
    inv = ~transform
    (sc, sr), (gc, gr) = (inv @ start), (inv @ goal)
    s = int(sr) * cols + int(sc)
    g = int(gr) * cols + int(gc)
    _, pred = dijkstra(graph, indices=s, return_predecessors=True)
    path = [g]
    while path[-1] != s:
        path.append(int(pred[path[-1]]))
    path = np.array(path[::-1])
    r, c = np.divmod(path, cols)
    x, y = transform @ (c + 0.5, r + 0.5)
    return shapely.simplify(shapely.LineString(np.column_stack([x, y])), res)


def roads() -> Path:
    """A track along the side valley and a trail up to the western ridge."""
    with rasterio.open(SOURCE) as src:
        window = from_bounds(*REGION, src.transform).round_offsets().round_lengths()
        z = src.read(1, window=window).astype(np.float64)
        t = src.window_transform(window)
    track = least_cost_path(z, t, (394726.0, 3797415.0), (396648.0, 3799455.0), 0.08)
    # The trail leaves the track where it is closest to the ridge point.
    ridge = shapely.Point(394420.0, 3798640.0)
    along = track.project(ridge)
    fork = track.interpolate(along)
    trail = least_cost_path(z, t, (fork.x, fork.y), (ridge.x, ridge.y), 0.30)
    gdf = gpd.GeoDataFrame(
        {"name": ["side valley track", "west ridge trail"], "class": ["track", "trail"]},
        geometry=[track, trail],
        crs=UTM,
    )
    gdf["geometry"] = shapely.set_precision(gdf.geometry.values, 0.01)
    out = DATA / "roads" / "bigtujunga_roads.geojson"
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.exists():
        out.unlink()
    gdf.to_file(out, driver="GeoJSON", RFC7946="NO", WRITE_NAME="NO")
    print(f"{out.relative_to(DATA)}: track {track.length:.0f} m, trail {trail.length:.0f} m")
    return out


def no_go() -> Path:
    """Two hand-drawn no-go polygons, stored in WGS 84 lon/lat."""
    basin = shapely.Polygon(
        [
            (395360, 3798260),
            (395480, 3798250),
            (395560, 3798310),
            (395550, 3798420),
            (395450, 3798460),
            (395370, 3798400),
        ]
    )
    parcel = shapely.box(395640.0, 3798700.0, 395900.0, 3798930.0)
    gdf = gpd.GeoDataFrame(
        {
            "name": ["debris basin", "private parcel"],
            "kind": ["water", "private"],
        },
        geometry=[basin, parcel],
        crs=UTM,
    ).to_crs("EPSG:4326")
    out = DATA / "no_go" / "bigtujunga_no_go.geojson"
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.exists():
        out.unlink()
    gdf.to_file(out, driver="GeoJSON", COORDINATE_PRECISION=7, WRITE_NAME="NO")
    print(f"{out.relative_to(DATA)}: {len(gdf)} polygons")
    return out


def missions() -> Path:
    """Four missions of the example region as WGS 84 lon/lat."""
    pts = {
        "sw_to_ne": ((394726.0, 3797415.0), (396648.0, 3799455.0)),
        "nw_to_se": ((394250.0, 3799760.0), (396620.0, 3797350.0)),
        "w_to_e": ((394300.0, 3798500.0), (396600.0, 3798400.0)),
        "s_to_n": ((395500.0, 3797400.0), (395400.0, 3799700.0)),
    }
    to_ll = Transformer.from_crs(UTM, "EPSG:4326", always_xy=True)
    rows = []
    for name, (s, g) in pts.items():
        slon, slat = to_ll.transform(*s)
        glon, glat = to_ll.transform(*g)
        rows.append(
            {
                "name": name,
                "start_lon": round(slon, 6),
                "start_lat": round(slat, 6),
                "goal_lon": round(glon, 6),
                "goal_lat": round(glat, 6),
            }
        )
    out = DATA / "missions" / "bigtujunga.csv"
    out.parent.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_csv(out, index=False)
    print(f"{out.relative_to(DATA)}: {len(rows)} missions")
    return out


def main() -> None:
    geographic_tile()
    roads()
    no_go()
    missions()


if __name__ == "__main__":
    main()
