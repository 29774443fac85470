"""Observers: read them from a points file or place them automatically on the DEM.

Two ways to give observers (see ``docs/visibility.md``):

* **A points file**: GeoJSON, GeoPackage (any OGR vector format with point geometries) or
  CSV. Vector files carry their CRS; a CSV has columns ``x`` and ``y`` in the CRS given by
  the ``crs`` argument (default: the DEM's CRS). An optional column ``height_m`` gives each
  observer's height above the ground (default ``default_height_m``, 2 m). Points are
  reprojected to the DEM's CRS.
* **An automatic placement**, a dict:

  - ``{"auto": "highest", "count": n, "band_m": b}``: ``n`` observers on the highest DEM
    cells within the band of width ``b`` metres *outside* the region's bounding box (the
    box grown by ``b``, minus the box, clipped to the DEM), as a lookout would sit on the
    hills around an area. If that band holds no valid cell (the region covers the DEM, or
    ``b`` is 0 or missing) the band is taken just *inside* the box edge instead (``b`` = 0:
    the whole region). Observers are picked greedily from the highest down, skipping any
    cell closer than ``min_separation_m`` to one already picked (default: half the side
    of a square of the band's area divided by ``n``, i.e. ``0.5 * sqrt(area / n)``).
  - ``{"auto": "grid", "count": n}``: a regular ``nx x ny`` lattice over the region's box
    (``nx / ny`` close to the box's aspect ratio, points at the centres of the lattice's
    tiles), filled row by row from the north-west and cut at ``n`` points.

  Both accept ``"height_m"`` (default ``default_height_m``).

The result has one row per observer: ``observer`` (0..n-1), ``x``, ``y`` (DEM CRS),
``height_m`` (above ground) and ``z_ground`` (the DEM, bilinear at the point, or the cell's
own value where a neighbour is nodata).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from pyproj import CRS, Transformer

from ugvplan.errors import InputError
from ugvplan.raster import Dem, bilinear

COLUMNS = ["observer", "x", "y", "height_m", "z_ground"]


def load_observers(
    spec: str | Path | dict[str, Any],
    dem: Dem,
    region_bounds: tuple[float, float, float, float] | None = None,
    default_height_m: float = 2.0,
    crs: str | None = None,
) -> pd.DataFrame:
    """Load or place observers on a DEM.

    Parameters
    ----------
    spec : str, Path or dict
        A points file (``.geojson``, ``.gpkg``, ``.csv``, ...) or an automatic placement
        ``{"auto": "highest"|"grid", "count": n, "band_m": b, "min_separation_m": s,
        "height_m": h}`` (see the module doc).
    dem : Dem
        The DEM: observers are returned in its CRS and must lie on valid cells.
    region_bounds : tuple of float, optional
        (xmin, ymin, xmax, ymax) of the region in the DEM's CRS (default: the DEM's extent).
    default_height_m : float, default 2.0
        Height above ground where the file has no ``height_m`` column (or for placements).
    crs : str, optional
        CRS of the ``x``, ``y`` columns of a CSV (default: the DEM's CRS). Ignored for
        vector files, which carry their own.

    Returns
    -------
    pandas.DataFrame
        Columns ``observer, x, y, height_m, z_ground``.

    Raises
    ------
    InputError
        A missing or unreadable file, no observers, a missing column, a negative height,
        an observer outside the DEM or on nodata (named with its coordinates), a bad
        placement spec.
    """
    if region_bounds is None:
        region_bounds = dem.bounds
    if isinstance(spec, dict):
        x, y, h, label = _auto(spec, dem, region_bounds, default_height_m)
    elif isinstance(spec, str | Path):
        x, y, h, label = _read_points(Path(spec), dem, default_height_m, crs)
    else:
        raise InputError(
            f"observers: {spec!r} is neither a points file nor a placement dict "
            f'such as {{"auto": "highest", "count": 10, "band_m": 2000}}'
        )
    return _finish(x, y, h, dem, label)


def _finish(x, y, h, dem: Dem, label: str) -> pd.DataFrame:
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    h = np.asarray(h, dtype=np.float64)
    if x.size == 0:
        raise InputError(f"{label}: no observers; give at least one point (or count >= 1)")
    z = observer_ground(dem.z, dem.transform, x, y, label=label, path=dem.path)
    for i, hi in enumerate(h):
        if not math.isfinite(hi) or hi < 0:
            raise InputError(f"{label}: observer {i} has height_m = {hi!r}; it must be >= 0 metres")
    return pd.DataFrame(
        {
            "observer": np.arange(x.size, dtype=np.int64),
            "x": x,
            "y": y,
            "height_m": h,
            "z_ground": z,
        }
    )


def observer_ground(
    z: np.ndarray,
    transform,
    x: np.ndarray,
    y: np.ndarray,
    label: str = "observers",
    path: str | None = None,
) -> np.ndarray:
    """Ground elevation under observers: bilinear, or the containing cell near nodata.

    Raises
    ------
    InputError
        An observer outside the raster or on a nodata cell (named, with its coordinates).
    """
    x = np.atleast_1d(np.asarray(x, dtype=np.float64))
    y = np.atleast_1d(np.asarray(y, dtype=np.float64))
    where = f"the DEM {path}" if path else "the DEM"
    rows, cols = z.shape
    col = (x - transform.c) / transform.a
    row = (y - transform.f) / transform.e
    for i in range(x.size):
        if not (0 <= col[i] < cols and 0 <= row[i] < rows) or not np.isfinite(col[i] + row[i]):
            raise InputError(
                f"{label}: observer {i} at ({x[i]:.2f}, {y[i]:.2f}) is outside {where}; "
                f"move it inside the raster or check the CRS of the observers"
            )
    ci = np.floor(col).astype(np.int64)
    ri = np.floor(row).astype(np.int64)
    own = z[ri, ci]
    for i in range(x.size):
        if not np.isfinite(own[i]):
            raise InputError(
                f"{label}: observer {i} at ({x[i]:.2f}, {y[i]:.2f}) is on a nodata cell of "
                f"{where}; move it onto valid terrain"
            )
    zb = bilinear(z, transform, x, y)
    return np.where(np.isfinite(zb), zb, own)


def _read_points(path: Path, dem: Dem, default_h: float, crs: str | None):
    label = str(path)
    if not path.exists():
        raise InputError(f"{label}: observers file not found")
    if path.suffix.lower() in (".csv", ".txt"):
        try:
            df = pd.read_csv(path)
        except Exception as exc:  # pandas raises many types
            raise InputError(f"{label}: cannot read the observers CSV ({exc})") from exc
        df.columns = [str(c).strip().lower() for c in df.columns]
        for col in ("x", "y"):
            if col not in df.columns:
                raise InputError(
                    f"{label}: no column {col!r}; the CSV needs columns x, y "
                    f"(and optionally height_m); found {', '.join(df.columns)}"
                )
        x = pd.to_numeric(df["x"], errors="coerce").to_numpy(np.float64)
        y = pd.to_numeric(df["y"], errors="coerce").to_numpy(np.float64)
        bad = np.flatnonzero(~np.isfinite(x) | ~np.isfinite(y))
        if bad.size:
            raise InputError(f"{label}: observer {bad[0]} has a non-numeric x or y")
        src_crs = CRS.from_user_input(crs) if crs else dem.crs
    else:
        import geopandas as gpd

        try:
            gdf = gpd.read_file(path)
        except Exception as exc:
            raise InputError(f"{label}: cannot read the observers file ({exc})") from exc
        if len(gdf) and not (gdf.geom_type == "Point").all():
            kinds = sorted(set(gdf.geom_type.astype(str)))
            raise InputError(f"{label}: observers must be Point geometries, found {kinds}")
        df = pd.DataFrame(gdf.drop(columns=gdf.geometry.name))
        df.columns = [str(c).strip().lower() for c in df.columns]
        x = gdf.geometry.x.to_numpy(np.float64)
        y = gdf.geometry.y.to_numpy(np.float64)
        if gdf.crs is not None:
            src_crs = CRS.from_user_input(gdf.crs)
        else:
            src_crs = CRS.from_user_input(crs) if crs else dem.crs
    if x.size and not src_crs.equals(dem.crs):
        tr = Transformer.from_crs(src_crs, dem.crs, always_xy=True)
        x, y = tr.transform(x, y)
    if "height_m" in df.columns:
        h = pd.to_numeric(df["height_m"], errors="coerce").to_numpy(np.float64)
        h = np.where(np.isnan(h), default_h, h)
    else:
        h = np.full(x.size, float(default_h))
    return x, y, h, label


def _auto(spec: dict, dem: Dem, bounds, default_h: float):
    label = f"observers {spec!r}"
    kind = spec.get("auto")
    count = spec.get("count")
    if isinstance(count, bool) or not isinstance(count, int | np.integer) or count < 1:
        raise InputError(f"{label}: count = {count!r}; it must be an integer >= 1")
    h = float(spec.get("height_m", default_h))
    if kind == "highest":
        band = float(spec.get("band_m", 0.0) or 0.0)
        if not math.isfinite(band) or band < 0:
            raise InputError(f"{label}: band_m = {band!r}; it must be >= 0 metres")
        x, y = _highest(dem, bounds, int(count), band, spec.get("min_separation_m"), label)
    elif kind == "grid":
        x, y = _grid(bounds, int(count))
    else:
        raise InputError(f'{label}: unknown placement auto = {kind!r}; use "highest" or "grid"')
    return x, y, np.full(len(x), h), label


def _cell_centres(dem: Dem):
    rows, cols = dem.shape
    t = dem.transform
    xc = t.c + t.a * (np.arange(cols) + 0.5)
    yc = t.f + t.e * (np.arange(rows) + 0.5)
    return xc, yc


def _highest(dem: Dem, bounds, count: int, band: float, min_sep, label: str):
    xmin, ymin, xmax, ymax = bounds
    xc, yc = _cell_centres(dem)
    inside_x = (xc >= xmin) & (xc <= xmax)
    inside_y = (yc >= ymin) & (yc <= ymax)
    inside = inside_y[:, None] & inside_x[None, :]
    valid = np.isfinite(dem.z)
    mask = np.zeros_like(valid)
    if band > 0:
        grown = ((xc >= xmin - band) & (xc <= xmax + band))[None, :] & (
            (yc >= ymin - band) & (yc <= ymax + band)
        )[:, None]
        mask = grown & ~inside & valid
        if not mask.any():
            shrunk = ((xc > xmin + band) & (xc < xmax - band))[None, :] & (
                (yc > ymin + band) & (yc < ymax - band)
            )[:, None]
            mask = inside & ~shrunk & valid
    else:
        mask = inside & valid
    ri, ci = np.nonzero(mask)
    if ri.size == 0:
        raise InputError(f"{label}: no valid DEM cell in the band around the region {bounds}")
    area = ri.size * dem.res[0] * dem.res[1]
    sep = 0.5 * math.sqrt(area / count) if min_sep is None else float(min_sep)
    if not math.isfinite(sep) or sep < 0:
        raise InputError(f"{label}: min_separation_m = {min_sep!r}; it must be >= 0 metres")
    order = np.argsort(-dem.z[ri, ci], kind="stable")
    px = xc[ci[order]]
    py = yc[ri[order]]
    alive = np.ones(px.size, dtype=bool)
    picked: list[int] = []
    start = 0
    while len(picked) < count:
        nxt = np.flatnonzero(alive[start:])
        if nxt.size == 0:
            raise InputError(
                f"{label}: only {len(picked)} observers fit {sep:.1f} m apart in the band; "
                f"lower count or min_separation_m, or widen band_m"
            )
        k = start + int(nxt[0])
        picked.append(k)
        start = k + 1
        if sep > 0:
            alive &= (px - px[k]) ** 2 + (py - py[k]) ** 2 >= sep * sep
        alive[k] = False
    return px[picked], py[picked]


def _grid(bounds, count: int):
    xmin, ymin, xmax, ymax = bounds
    w = max(xmax - xmin, 1e-9)
    h = max(ymax - ymin, 1e-9)
    nx = max(1, round(math.sqrt(count * w / h)))
    ny = math.ceil(count / nx)
    gx = xmin + (np.arange(nx) + 0.5) * w / nx
    gy = ymax - (np.arange(ny) + 0.5) * h / ny
    xx, yy = np.meshgrid(gx, gy)
    return xx.ravel()[:count], yy.ravel()[:count]
