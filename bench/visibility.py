"""Benchmark the visibility kernels against ``gdal_viewshed`` in the same run.

Run: ``.venv/bin/python bench/visibility.py`` (about a minute on 2 cores).

For each 2000 x 2000 DEM (a synthetic hilly one, a synthetic gentle one and Big Tujunga
tiled by mirroring) and an observer at the centre it times, median of 3 runs:

* ``gdal_viewshed`` (the CLI, read + compute + write): the reference, ratio 1;
* ``observers_seeing`` for 10^5 random target cells, one observer (exact R3) — goal <= 1.0;
* the full raster in process, R2 (the default) and exact R3;
* the ``ugvplan viewshed`` command end to end (a new Python process: imports, read,
  compute, write) — goal within 10x;

and the agreement of each full raster with gdal_viewshed. It then times one Monte Carlo
member with 20 observers (perturb the DEM + 10^5 targets) and the error-field draw, and
the same member as a planner knows its observers: with distance-fading detection
(logistic, d50 = 3 km), the draw of 20 observers from candidate areas (one box near each
corner) alone, and a member with those 20 drawn observers, each a 120° sector facing the
DEM's centre, with detection.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
import rasterio
from affine import Affine
from pyproj import CRS

from ugvplan.io.raster import Dem, read_dem, write_like
from ugvplan.models.dem_error import STREAM_OBSERVERS, _sqrt_spectrum, error_field, perturb_dem
from ugvplan.models.detection import Detection
from ugvplan.models.observers import load_candidates, load_observers, member_observers
from ugvplan.models.visibility import HMMWV_HEIGHT_M, exposure, observers_seeing, viewshed

ROOT = Path(__file__).resolve().parents[1]
N = 2000
N_TARGETS = 100_000


def _median_time(fn, repeat: int = 3) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), out


def _markdown(df: pd.DataFrame) -> str:
    def fmt(v):
        return f"{v:.3f}" if isinstance(v, float) else str(v)

    lines = ["| " + " | ".join(df.columns) + " |", "|" + "---|" * len(df.columns)]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join(lines)


def _dems(tmp: Path) -> list[tuple[str, Path]]:
    crs = CRS.from_epsg(32611)
    tr = Affine(10.0, 0, 500000.0, 0, -10.0, 4_000_000.0)
    out = []
    hilly = 500 + error_field((N, N), 10.0, 40.0, 2000.0, "gaussian", 1, 0)
    hilly += error_field((N, N), 10.0, 3.0, 200.0, "exponential", 1, 1)
    gentle = 500 + error_field((N, N), 10.0, 4.0, 3000.0, "gaussian", 2, 0)
    gentle += error_field((N, N), 10.0, 0.5, 100.0, "exponential", 2, 1)
    for name, z in (("synthetic hilly 10 m", hilly), ("synthetic gentle 10 m", gentle)):
        p = tmp / f"{name.split()[1]}.tif"
        write_like(Dem(z, tr, crs, "syn"), z, p, dtype="float32")
        out.append((name, p))
    tj = read_dem(ROOT / "data" / "bigtujunga_srtm30m_utm11.tif")
    r, c = tj.shape
    z = np.pad(tj.z, ((0, max(0, N - r)), (0, max(0, N - c))), mode="symmetric")
    while z.shape[0] < N or z.shape[1] < N:
        z = np.pad(z, ((0, max(0, N - z.shape[0])), (0, max(0, N - z.shape[1]))), "symmetric")
    z = z[:N, :N]
    p = tmp / "tujunga_tiled.tif"
    write_like(Dem(z, tj.transform, tj.crs, "tj"), z, p, dtype="float32")
    out.append(("Big Tujunga 30 m, mirrored", p))
    return out


def _gdal(path: Path, x: float, y: float, out: Path) -> None:
    cmd = [
        "gdal_viewshed",
        "-q",
        "-ox",
        repr(x),
        "-oy",
        repr(y),
        "-oz",
        "2",
        "-tz",
        str(HMMWV_HEIGHT_M),
    ]
    cmd += ["-cc", "0.85714", "-vv", "1", "-iv", "0", str(path), str(out)]
    subprocess.run(cmd, check=True, capture_output=True)


def _cli(path: Path, x: float, y: float, out: Path) -> None:
    cmd = [sys.executable, "-m", "ugvplan.cli", "viewshed", str(path), "--observer", repr(x)]
    cmd += [
        repr(y),
        "--observer-height",
        "2",
        "--target-height",
        str(HMMWV_HEIGHT_M),
        "--out",
        str(out),
        "--force",  # timed more than once: the command keeps an existing file otherwise
    ]
    subprocess.run(cmd, check=True, capture_output=True)


def _bench_dem(name: str, path: Path, tmp: Path, tr_: np.ndarray, tc_: np.ndarray) -> dict:
    dem = read_dem(path)
    t = dem.transform
    x, y = t.c + t.a * (N // 2 + 0.5), t.f + t.e * (N // 2 + 0.5)
    tx, ty = t.c + t.a * (tc_ + 0.5), t.f + t.e * (tr_ + 0.5)
    obs = pd.DataFrame({"x": [x], "y": [y], "height_m": [2.0]})
    observers_seeing(dem.z, t, obs, tx[:10], ty[:10])  # compile / load cache
    viewshed(dem.z[:50, :50], t, t.c + t.a * 25.5, t.f + t.e * 25.5, method="r3")
    viewshed(dem.z[:50, :50], t, t.c + t.a * 25.5, t.f + t.e * 25.5, method="r2")
    g_out = tmp / "g.tif"
    t_gdal, _ = _median_time(lambda: _gdal(path, x, y, g_out))
    with rasterio.open(g_out) as src:
        ref = src.read(1)
    t_tg, _ = _median_time(lambda: observers_seeing(dem.z, t, obs, tx, ty))
    t_r2, v2 = _median_time(lambda: viewshed(dem.z, t, x, y, method="r2"))
    t_r3, v3 = _median_time(lambda: viewshed(dem.z, t, x, y, method="r3"), repeat=1)
    c_out = tmp / "c.tif"
    t_cli, _ = _median_time(lambda: _cli(path, x, y, c_out))
    return {
        "DEM (2000x2000)": name,
        "visible %": 100 * float((ref == 1).mean()),
        "gdal_viewshed s": t_gdal,
        "1e5 targets R3 s": t_tg,
        "ratio targets": t_tg / t_gdal,
        "full R2 s": t_r2,
        "ratio R2": t_r2 / t_gdal,
        "full R3 s": t_r3,
        "ratio R3": t_r3 / t_gdal,
        "CLI s": t_cli,
        "ratio CLI": t_cli / t_gdal,
        "R2~gdal %": 100 * float((v2 == ref).mean()),
        "R3~gdal %": 100 * float((v3 == ref).mean()),
        "R2~R3 %": 100 * float((v2 == v3).mean()),
    }


def _corner_areas(dem: Dem, tmp: Path) -> Path:
    """Four 2 km boxes, one near each corner, each with a 120° sector facing the centre."""
    import geopandas as gpd
    from shapely.geometry import box

    x0, y0, x1, y1 = dem.bounds
    m, s = 1000.0, 2000.0
    boxes = [
        box(x0 + m, y1 - m - s, x0 + m + s, y1 - m),  # north-west, faces south-east
        box(x1 - m - s, y1 - m - s, x1 - m, y1 - m),  # north-east, faces south-west
        box(x1 - m - s, y0 + m, x1 - m, y0 + m + s),  # south-east, faces north-west
        box(x0 + m, y0 + m, x0 + m + s, y0 + m + s),  # south-west, faces north-east
    ]
    g = gpd.GeoDataFrame(
        {"azimuth_deg": [135.0, 225.0, 315.0, 45.0], "fov_deg": 120.0, "height_m": 2.0},
        geometry=boxes,
        crs=dem.crs,
    )
    path = tmp / "candidate_areas.gpkg"
    g.to_file(path)
    return path


def main() -> None:
    if shutil.which("gdal_viewshed") is None:
        sys.exit("gdal_viewshed not found (apt-get install gdal-bin)")
    rows = []
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        dems = _dems(tmp)
        rng = np.random.default_rng(0)
        idx = rng.choice(N * N, N_TARGETS, replace=False)
        tr_, tc_ = np.divmod(idx, N)
        for name, path in dems:
            rows.append(_bench_dem(name, path, tmp, tr_, tc_))
        table = pd.DataFrame(rows)
        print(_markdown(table))

        # one member, 20 observers, 1e5 targets, on the gentle DEM
        dem = read_dem(dems[1][1])
        t = dem.transform
        obs = load_observers({"auto": "grid", "count": 20}, dem)
        tx, ty = t.c + t.a * (tc_ + 0.5), t.f + t.e * (tr_ + 0.5)

        def member():
            z = perturb_dem(dem, 0.3, 30.0, root_seed=0, member=1)
            return observers_seeing(z, t, obs, tx, ty)

        detection = Detection("logistic", d50_m=3000.0)
        cand = load_candidates(_corner_areas(dem, tmp), dem, count=20)

        def member_detect():
            z = perturb_dem(dem, 0.3, 30.0, root_seed=0, member=1)
            return exposure(z, t, obs, tx, ty, detection=detection)

        def member_sectors():
            z = perturb_dem(dem, 0.3, 30.0, root_seed=0, member=1)
            obs_k = member_observers(None, cand, 0, (1, STREAM_OBSERVERS))
            return exposure(z, t, obs_k, tx, ty, detection=detection)

        # interleaved, median of 3: the shared machine's load drifts between runs
        variants = {"plain": member, "detect": member_detect, "sectors": member_sectors}
        runs: dict[str, list[float]] = {k: [] for k in variants}
        results = {k: f() for k, f in variants.items()}  # warm up
        for _ in range(3):
            for k, f in variants.items():
                t0 = time.perf_counter()
                f()
                runs[k].append(time.perf_counter() - t0)
        t_member, t_detect, t_sectors = (float(np.median(runs[k])) for k in variants)
        counts = results["plain"]
        _, p_det, _ = results["detect"]
        n_sec, p_sec, _ = results["sectors"]
        t_draw_obs, drawn = _median_time(
            lambda: member_observers(None, cand, 0, (1, STREAM_OBSERVERS)), repeat=3
        )
        _sqrt_spectrum.cache_clear()
        t0 = time.perf_counter()
        error_field((N, N), 10.0, 0.3, 30.0, root_seed=0, member=0)
        t_first = time.perf_counter() - t0
        t_draw, _ = _median_time(
            lambda: error_field((N, N), 10.0, 0.3, 30.0, root_seed=0, member=1)
        )
        t_ind, _ = _median_time(lambda: error_field((N, N), 10.0, 0.3, 0.0, root_seed=0, member=1))
        print()
        print(
            f"one member, 20 observers (grid), 1e5 targets, gentle DEM: {t_member:.2f} s "
            f"(mean observers seeing {counts.mean():.2f})"
        )
        print(
            f"  the same with logistic detection (d50 3 km): {t_detect:.2f} s "
            f"({100 * (t_detect / t_member - 1):+.0f} %) "
            f"(mean p_detect {p_det.mean():.3f}); drawing 20 observers from candidate areas: "
            f"{1000 * t_draw_obs:.1f} ms"
        )
        print(
            f"  20 drawn observers, 120° sectors facing the centre, detection: {t_sectors:.2f} s "
            f"(mean observers seeing {n_sec.mean():.2f}, mean p_detect {p_sec.mean():.3f}; "
            f"{len(drawn)} observers)"
        )
        print(
            f"error field 2000x2000, exponential L = 30 m: first {t_first:.2f} s "
            f"(incl. spectrum), then {t_draw:.2f} s per member; L = 0: {t_ind:.2f} s"
        )


if __name__ == "__main__":
    main()
