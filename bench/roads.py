"""Benchmark: road links and no-go blocking on a 100 km² region at 30 m spacing.

Builds the 12-connected hexagonal lattice of a 10 km × 10 km square (≈128k cells, ≈1.5 M
directed links) with :mod:`ugvplan.terrain.hexgrid`, then times

* :func:`ugvplan.terrain.roads.road_links` against a synthetic network of 10⁴ road features
  (random-walk polylines of 5 vertices, 40–80 m legs, two classes; ≈ 2,000 km of road);
* :func:`ugvplan.terrain.areas.cells_in_areas` and
  :func:`ugvplan.terrain.areas.links_crossing` against
  2,000 building-sized squares (10–40 m) and 30 lake-sized blobs (100–400 m radius),
  buffered by 5 m.

Prints wall times and the counts. Usage: ``.venv/bin/python bench/roads.py``.
"""

from __future__ import annotations

import time

import geopandas as gpd
import numpy as np
import pandas as pd
import shapely

from ugvplan.terrain import hexgrid
from ugvplan.terrain.areas import cells_in_areas, links_crossing
from ugvplan.terrain.roads import road_links

SIZE = 10_000.0
SPACING = 30.0
X0, Y0 = 400_000.0, 3_800_000.0


def lattice():
    """Centroids, hexagons and 12-connected directed links of the square."""
    q, r = hexgrid.candidates_in_bbox(X0, Y0, X0 + SIZE, Y0 + SIZE, SPACING)
    x, y = hexgrid.axial_to_xy(q, r, SPACING)
    frm, to, _ = hexgrid.neighbour_links(q, r)
    return x, y, frm, to


def network(rng, n=10_000):
    """Random-walk polylines, 5 vertices each."""
    start = rng.uniform([X0, Y0], [X0 + SIZE, Y0 + SIZE], size=(n, 1, 2))
    heading = rng.uniform(0, 2 * np.pi, size=(n, 1))
    turns = np.cumsum(rng.normal(0, 0.3, size=(n, 4)), axis=1) + heading
    legs = rng.uniform(40, 80, size=(n, 4))
    steps = np.stack([legs * np.sin(turns), legs * np.cos(turns)], axis=-1)
    coords = np.concatenate([start, start + np.cumsum(steps, axis=1)], axis=1)
    lines = shapely.linestrings(coords)
    cls = np.where(rng.random(n) < 0.3, "track", "trail")
    speed = np.where(cls == "track", 40 / 3.6, 15 / 3.6)
    return gpd.GeoDataFrame(
        {
            "road_class": pd.Categorical(cls, categories=["track", "trail"]),
            "speed_mps": speed,
        },
        geometry=lines,
        crs="EPSG:32611",
    )


def areas(rng):
    """2,000 buildings and 30 lakes, buffered by 5 m, united."""
    c = rng.uniform([X0, Y0], [X0 + SIZE, Y0 + SIZE], size=(2000, 2))
    half = rng.uniform(5, 20, size=2000)
    boxes = shapely.box(c[:, 0] - half, c[:, 1] - half, c[:, 0] + half, c[:, 1] + half)
    lc = rng.uniform([X0, Y0], [X0 + SIZE, Y0 + SIZE], size=(30, 2))
    lakes = shapely.buffer(shapely.points(lc), rng.uniform(100, 400, size=30))
    return shapely.buffer(shapely.union_all(np.concatenate([boxes, lakes])), 5.0)


def main() -> None:
    rng = np.random.default_rng(7)
    t = time.perf_counter()
    x, y, frm, to = lattice()
    print(f"lattice: {x.size} cells, {frm.size} links ({time.perf_counter() - t:.2f} s)")

    roads = network(rng)
    total_km = roads.length.sum() / 1000
    t = time.perf_counter()
    _, klass = road_links(x, y, frm, to, roads, SPACING / 2)
    dt = time.perf_counter() - t
    print(
        f"road_links: {len(roads)} features ({total_km:.0f} km), tolerance {SPACING / 2:g} m: "
        f"{int((klass >= 0).sum())} on-road links in {dt:.2f} s"
    )

    area = areas(rng)
    hexes = hexgrid.hexagons(x, y, SPACING)
    t = time.perf_counter()
    blocked = cells_in_areas(hexes, area)
    dt_c = time.perf_counter() - t
    t = time.perf_counter()
    crossing = links_crossing(x[frm], y[frm], x[to], y[to], area)
    dt_l = time.perf_counter() - t
    print(
        f"cells_in_areas: {int(blocked.sum())} of {x.size} cells blocked in {dt_c:.2f} s; "
        f"links_crossing: {int(crossing.sum())} of {frm.size} links in {dt_l:.2f} s"
    )


if __name__ == "__main__":
    main()
