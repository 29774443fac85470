"""Benchmark: tessellate a 100 km² region at 30 m spacing (~128k cells).

The INL DEM (``data/inl_esrp_dem_100m.tif``) has 100 m pixels: 30 m spacing is below
half its resolution, which the spacing rule forbids (and there would be no roughness).
The benchmark therefore writes a synthetic 10 m DEM covering 10 km × 10 km (1000 × 1000
pixels, EPSG:32611, smooth hills plus 0.3 m noise) to a temporary GeoTIFF and tessellates
all of it (100 km², 30 m spacing, 12-connected, 90° turn limit, default soil).

Prints wall time of :func:`ugvplan.terrain.grid.tessellate` and
:func:`ugvplan.terrain.grid.write_graph`,
the counts, and the peak memory (``resource.getrusage`` maximum resident set size of
the process; with ``--tracemalloc``, also the tracemalloc peak of a second run).

Usage: ``.venv/bin/python bench/tessellate.py [--tracemalloc]``
"""

from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np
import rasterio
from rasterio.transform import from_origin

from ugvplan.terrain.grid import tessellate, write_graph


def synthetic_dem(path: Path, size_m: float = 10_000.0, res: float = 10.0) -> None:
    """Write a smooth-hills-plus-noise 10 m DEM of ``size_m`` × ``size_m``."""
    n = int(size_m / res)
    rng = np.random.default_rng(42)
    yy, xx = np.mgrid[0:n, 0:n] * res
    z = (
        1500.0
        + 80.0 * np.sin(xx / 1700.0) * np.cos(yy / 2300.0)
        + 25.0 * np.sin(xx / 410.0 + yy / 530.0)
        + rng.normal(0.0, 0.3, (n, n))
    )
    with rasterio.open(
        path,
        "w",
        driver="GTiff",
        width=n,
        height=n,
        count=1,
        dtype="float32",
        crs="EPSG:32611",
        transform=from_origin(400_000.0, 3_800_000.0, res, res),
        nodata=-9999.0,
    ) as dst:
        dst.write(z.astype("float32"), 1)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tracemalloc", action="store_true", help="also report tracemalloc")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        dem = tmp / "synthetic_10m.tif"
        synthetic_dem(dem)
        region = None
        label = "synthetic 10 m DEM, 10 km x 10 km (1000 x 1000 px), EPSG:32611"
        t0 = time.perf_counter()
        graph = tessellate(dem, region=region, spacing=30.0)
        t1 = time.perf_counter()
        write_graph(graph, tmp / "out")
        t2 = time.perf_counter()
        rss_gb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2
        print(f"input: {label}")
        print(
            f"cells {len(graph.cells)}, links {len(graph.links)}, "
            f"maneuvers {len(graph.maneuvers)} (spacing 30 m, 12-connected, max turn 90°)"
        )
        print(f"tessellate: {t1 - t0:.2f} s; write_graph (3 Parquet + GPKG): {t2 - t1:.2f} s")
        print(f"peak RSS (getrusage ru_maxrss): {rss_gb:.2f} GB")
        if args.tracemalloc:
            del graph
            tracemalloc.start()
            tessellate(dem, region=region, spacing=30.0)
            _, peak = tracemalloc.get_traced_memory()
            tracemalloc.stop()
            print(f"tracemalloc peak of tessellate (second run): {peak / 1024**3:.2f} GB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
