"""Benchmark: prepare full 1° × 1° 1-arc-second tiles (3601 × 3601 pixels each).

Writes synthetic SRTM-like tiles (Int16, nodata −32768, a few voids, pixel centres on
whole arc-seconds, EPSG:4326) at N34 W118/W119 to a temporary folder and times
:func:`ugvplan.io.dem_prepare.prepare_dem` on one tile and on the two side by side (their
shared edge column overlaps), each run in a fresh process. Prints wall time, output size
and the peak resident memory of that process (``VmHWM``; making the synthetic tiles, which
takes more, is not counted).

Usage: ``.venv/bin/python bench/dem_prepare.py``
"""

from __future__ import annotations

import multiprocessing
import resource
import tempfile
import time
from pathlib import Path

import numpy as np
import rasterio
from rasterio.transform import from_origin

from ugvplan.io.dem_prepare import prepare_dem

N = 3601
SEC = 1.0 / 3600.0


def tile(path: Path, lon0: float, lat0: float, seed: int) -> Path:
    """An SRTM-like tile whose north-west pixel centre is (lon0, lat0 + 1)."""
    rng = np.random.default_rng(seed)
    jj, ii = np.meshgrid(np.arange(N, dtype=np.float32), np.arange(N, dtype=np.float32))
    lon = lon0 + jj * SEC
    lat = lat0 + 1 - ii * SEC
    z = 1200 + 500 * np.sin(lon * 40.0) * np.cos(lat * 33.0) + 80 * np.sin(lon * 300 + lat * 170)
    z = np.rint(z).astype(np.int16)
    for _ in range(20):  # voids
        r, c = rng.integers(0, N - 30, 2)
        z[r : r + 25, c : c + 25] = -32768
    with rasterio.open(
        path,
        "w",
        driver="GTiff",
        width=N,
        height=N,
        count=1,
        dtype="int16",
        crs="EPSG:4326",
        transform=from_origin(lon0 - SEC / 2, lat0 + 1 + SEC / 2, SEC, SEC),
        nodata=-32768,
        compress="deflate",
        tiled=True,
    ) as dst:
        dst.write(z, 1)
    return path


def run(paths: list[Path], out: Path, queue) -> None:
    t = time.perf_counter()
    info = prepare_dem(paths, out, dst_crs="EPSG:32611")
    dt = time.perf_counter() - t
    queue.put((info, dt, peak_rss_mb()))


def peak_rss_mb() -> float:
    """High-water mark of this process's resident memory (VmHWM: reset by exec, unlike
    ``getrusage``'s ru_maxrss, which a spawned child inherits from its parent)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main() -> None:
    ctx = multiprocessing.get_context("spawn")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        a = tile(tmp / "N34W119.tif", -119.0, 34.0, 1)
        b = tile(tmp / "N34W118.tif", -118.0, 34.0, 2)
        for label, paths in (("one tile", [a]), ("two tiles", [a, b])):
            out = tmp / f"out_{len(paths)}.tif"
            queue = ctx.Queue()
            proc = ctx.Process(target=run, args=(paths, out, queue))
            proc.start()
            info, dt, rss = queue.get()
            proc.join()
            size = out.stat().st_size / 2**20
            rows, cols = info["shape"]
            print(
                f"{label}: {dt:.1f} s → {rows} × {cols} px at {info['resolution_m']:g} m, "
                f"{info['nodata_fraction']:.1%} nodata, {size:.0f} MB; peak RSS {rss:.0f} MB"
            )


if __name__ == "__main__":
    main()
