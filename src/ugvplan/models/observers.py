"""Observers: read them from a file, place them automatically, or draw them per member.

Three ways to give observers (see ``docs/visibility.md``; the model of the candidates' draw:
``docs/models/visibility.md``, Observer position uncertainty):

* **A points file**: GeoJSON, GeoPackage (any OGR vector format with point geometries) or
  CSV. Vector files carry their CRS; a CSV has columns ``x`` and ``y`` in the CRS given by
  the ``crs`` argument (default: the DEM's CRS). Points are reprojected to the DEM's CRS.
  Optional columns give each observer's geometry (:data:`GEOMETRY`); a missing column or
  an empty value takes the default:

  - ``height_m``: eye height above the ground (default ``default_height_m``, 2 m), >= 0;
  - ``max_range_m``: farthest distance it sees, > 0 metres (default
    ``default_max_range_m``; empty, ``inf`` or ``None`` = unlimited);
  - ``azimuth_deg``: centre of its field of view, degrees clockwise from grid north (+y
    of the DEM's CRS), any finite number (taken modulo 360; default 0);
  - ``fov_deg``: width of the field of view in degrees, in (0, 360] (default 360, all
    round). The observer sees the sector ``[azimuth - fov/2, azimuth + fov/2]``,
    boundaries included.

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

  Both accept ``"height_m"`` (default ``default_height_m``); the other geometry columns
  take their defaults (range ``default_max_range_m``, all round).

* **Candidates** (:func:`load_candidates`): posts or areas where observers *may* be; each
  Monte Carlo member draws its own ``count`` observers from them
  (:meth:`Candidates.draw`, :func:`member_observers`) from a random stream of its own, so
  adding members never changes the existing members' observers.

The observers table has one row per observer (:data:`COLUMNS`): ``observer`` (0..n-1),
``x``, ``y`` (DEM CRS), ``height_m`` (above ground), ``z_ground`` (the DEM, bilinear at the
point, or the cell's own value where a neighbour is nodata), ``max_range_m`` (``inf`` =
unlimited), ``azimuth_deg`` (in [0, 360)) and ``fov_deg``.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
import pandas as pd
import shapely
from pyproj import CRS, Transformer

from ugvplan.errors import InputError
from ugvplan.io.raster import Dem, bilinear
from ugvplan.models.dem_error import stream_rng

if TYPE_CHECKING:
    from affine import Affine
    from shapely.geometry.base import BaseGeometry

#: Columns of the observers table.
COLUMNS = ["observer", "x", "y", "height_m", "z_ground", "max_range_m", "azimuth_deg", "fov_deg"]
#: Optional per-observer geometry columns of an observers or candidates file.
GEOMETRY = ("height_m", "max_range_m", "azimuth_deg", "fov_deg")
#: Attempts (random points) per observer to draw before giving up on candidate areas.
_MAX_TRIES_PER_OBSERVER = 20_000

_LOG = logging.getLogger(__name__)


def load_observers(
    spec: str | Path | dict[str, Any],
    dem: Dem,
    region_bounds: tuple[float, float, float, float] | None = None,
    default_height_m: float = 2.0,
    crs: str | None = None,
    default_max_range_m: float | None = None,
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
        Height above ground where the file has no ``height_m`` value (or for placements).
    crs : str, optional
        CRS of the ``x``, ``y`` columns of a CSV (default: the DEM's CRS). Ignored for
        vector files, which carry their own.
    default_max_range_m : float, optional
        Range where the file has no ``max_range_m`` value (or for placements); ``None``
        or ``inf`` = unlimited.

    Returns
    -------
    pandas.DataFrame
        Columns :data:`COLUMNS`: ``observer, x, y, height_m, z_ground, max_range_m,
        azimuth_deg, fov_deg``. Rows of a file that repeat an earlier row exactly (same
        position, same values in every column) are kept once, with a logged warning
        naming the file and the rows; ``observer`` numbers the rows kept.

    Raises
    ------
    InputError
        A missing or unreadable file, no observers, a missing column, a bad geometry value
        (negative height or range, ``fov_deg`` outside (0, 360], a non-numeric azimuth;
        named with the file, the column and the row), an observer outside the DEM or on
        nodata (named with its coordinates), a bad placement spec; a file whose points
        become non-finite in the DEM's CRS or all lie off the DEM (a wrong CRS: the
        message gives the bounds and the CRS read; see ``observers.crs``).
    """
    if region_bounds is None:
        region_bounds = dem.bounds
    if isinstance(spec, dict):
        x, y, label = _auto(spec, dem, region_bounds)
        h = spec.get("height_m", default_height_m)
        geo = _geometry(None, len(x), f"observers {spec!r}", h, default_max_range_m)
    elif isinstance(spec, str | Path):
        label = str(spec)
        geoms, attrs = _read_features(Path(spec), dem, crs, "observers", "observers.crs")
        if (shapely.get_type_id(geoms) != 0).any():
            names = sorted({g.geom_type for g in geoms})
            raise InputError(
                f"{label}: observers must be Point geometries, found {names}; "
                f"use load_candidates for candidate areas"
            )
        x, y = shapely.get_x(geoms), shapely.get_y(geoms)
        geo = _geometry(attrs, len(x), label, default_height_m, default_max_range_m)
        repeats = _repeated_rows(x, y, geo, attrs, label)
        out = _finish(x, y, geo, dem, label)
        if repeats.any():
            out = out[~repeats].reset_index(drop=True)
            out["observer"] = np.arange(len(out), dtype=np.int64)
        return out
    else:
        raise InputError(
            f"observers: {spec!r} is neither a points file nor a placement dict "
            f'such as {{"auto": "highest", "count": 10, "band_m": 2000}}'
        )
    return _finish(x, y, geo, dem, label)


def _repeated_rows(
    x: np.ndarray, y: np.ndarray, geo: dict[str, np.ndarray], attrs: pd.DataFrame, label: str
) -> np.ndarray:
    """Which rows of an observers file repeat an earlier row exactly (bool mask).

    Two rows are the same observer when their position (in the DEM's CRS), their
    geometry (:data:`GEOMETRY`, after defaults) and every other column of the file are
    equal; each would otherwise count as one more observer. The caller keeps the first;
    a warning names the file and the rows. Rows at one position that differ in any column
    (say two sectors of one post) are not repeats.
    """
    table = pd.DataFrame({"x": x, "y": y, **geo})
    for col in attrs.columns:
        if col not in table.columns:
            table[col] = attrs[col].astype("string").reset_index(drop=True)
    dup = table.duplicated(keep="first").to_numpy()
    if not dup.any():
        return dup
    group = table.groupby(list(table.columns), dropna=False, sort=False).ngroup().to_numpy()
    first = pd.Series(np.arange(len(table))).groupby(group).transform("min").to_numpy()
    rows = np.flatnonzero(dup)
    shown = "; ".join(f"row {i} repeats row {first[i]}" for i in rows[:10])
    more = f"; and {rows.size - 10} more" if rows.size > 10 else ""
    _LOG.warning(
        "%s: %d observer row(s) repeat an earlier row exactly (position and every column; "
        "rows counted from 0): %s%s; each is kept once",
        label, rows.size, shown, more,
    )  # fmt: skip
    return dup


def _finish(
    x: npt.ArrayLike, y: npt.ArrayLike, geo: dict[str, np.ndarray], dem: Dem, label: str
) -> pd.DataFrame:
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if x.size == 0:
        raise InputError(f"{label}: no observers; give at least one point (or count >= 1)")
    z = observer_ground(dem.z, dem.transform, x, y, label=label, path=dem.path)
    return pd.DataFrame(
        {
            "observer": np.arange(x.size, dtype=np.int64),
            "x": x,
            "y": y,
            "height_m": geo["height_m"],
            "z_ground": z,
            "max_range_m": geo["max_range_m"],
            "azimuth_deg": geo["azimuth_deg"],
            "fov_deg": geo["fov_deg"],
        }
    )


def _default_range(value: float | None, label: str) -> float:
    if value is None:
        return math.inf
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InputError(f"{label}: default_max_range_m = {value!r}; give a number of metres")
    if math.isnan(value) or value <= 0:
        raise InputError(
            f"{label}: default_max_range_m = {value!r}; it must be > 0 metres (None = unlimited)"
        )
    return float(value)


def _show(value: Any) -> str:
    """``repr`` of a user value, numpy scalars shown as plain Python numbers."""
    return repr(value.item() if isinstance(value, np.generic) else value)


_RULES = {
    "height_m": "it must be a number >= 0 metres",
    "max_range_m": "it must be > 0 metres (leave it empty or write inf for unlimited)",
    "azimuth_deg": "it must be a finite number of degrees clockwise from grid north",
    "fov_deg": "it must be in (0, 360] degrees (360 = all round)",
}


def _geometry(
    attrs: pd.DataFrame | None,
    n: int,
    label: str,
    default_height_m: float,
    default_max_range_m: float | None,
    noun: str = "observer",
) -> dict[str, np.ndarray]:
    """The per-observer geometry columns of a file (defaults where missing or empty).

    Raises
    ------
    InputError
        A value that is not a number or breaks its column's rule, named with the file
        (``label``), the column and the row.
    """
    h0 = default_height_m
    if isinstance(h0, bool) or not isinstance(h0, int | float | np.integer | np.floating):
        raise InputError(f"{label}: height_m = {h0!r}; {_RULES['height_m']}")
    if not math.isfinite(h0) or h0 < 0:
        raise InputError(f"{label}: height_m = {h0!r}; {_RULES['height_m']}")
    defaults = {
        "height_m": float(h0),
        "max_range_m": _default_range(default_max_range_m, label),
        "azimuth_deg": 0.0,
        "fov_deg": 360.0,
    }
    out = {}
    for col in GEOMETRY:
        values = np.full(n, defaults[col])
        if attrs is not None and col in attrs.columns:
            raw = attrs[col].reset_index(drop=True)
            empty = raw.isna().to_numpy() | raw.map(
                lambda v: isinstance(v, str) and not v.strip()
            ).to_numpy(dtype=bool)
            num = pd.to_numeric(raw.where(~empty), errors="coerce").to_numpy(np.float64)
            given = ~empty
            if col == "max_range_m":
                ok = num > 0  # inf = unlimited
            elif col == "fov_deg":
                ok = (num > 0) & (num <= 360)
            elif col == "height_m":
                ok = np.isfinite(num) & (num >= 0)
            else:
                ok = np.isfinite(num)
            bad = np.flatnonzero(given & ~ok)
            if bad.size:
                i = int(bad[0])
                raise InputError(
                    f"{label}: row {i} ({noun} {i}), column {col} = {_show(raw[i])}; {_RULES[col]}"
                )
            values = np.where(given, num, values)
        out[col] = values
    out["azimuth_deg"] = np.mod(out["azimuth_deg"], 360.0)
    return out


def with_geometry(observers: pd.DataFrame) -> pd.DataFrame:
    """The observers table with every geometry column, defaults filled where absent.

    A table written before the geometry columns existed (``x``, ``y``, ``height_m``)
    gets ``max_range_m = inf``, ``azimuth_deg = 0``, ``fov_deg = 360`` (and a 2 m height
    if it has none).

    Raises
    ------
    InputError
        A missing ``x`` or ``y`` column, or a bad geometry value (named by row).
    """
    for col in ("x", "y"):
        if col not in observers.columns:
            raise InputError(f"observers: the observers table has no column {col!r}")
    geo = _geometry(observers, len(observers), "observers table", 2.0, None)
    out = observers.copy()
    for col, values in geo.items():
        out[col] = values
    return out


def observer_ground(
    z: np.ndarray,
    transform: Affine,
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    label: str = "observers",
    path: str | None = None,
    noun: str = "observer",
) -> np.ndarray:
    """Ground elevation under observers: bilinear, or the containing cell near nodata.

    ``label`` (the file) and ``noun`` (``"observer"``, ``"candidate point"``) name the
    point in messages.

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
                f"{label}: {noun} {i} at ({x[i]:.2f}, {y[i]:.2f}) is outside {where}; "
                f"move it inside the raster or check the CRS of the observers"
            )
    ci = np.floor(col).astype(np.int64)
    ri = np.floor(row).astype(np.int64)
    own = z[ri, ci]
    for i in range(x.size):
        if not np.isfinite(own[i]):
            raise InputError(
                f"{label}: {noun} {i} at ({x[i]:.2f}, {y[i]:.2f}) is on a nodata cell of "
                f"{where}; move it onto valid terrain"
            )
    zb = bilinear(z, transform, x, y)
    return np.where(np.isfinite(zb), zb, own)


def _read_features(
    path: Path, dem: Dem, crs: str | None, what: str, crs_key: str
) -> tuple[np.ndarray, pd.DataFrame]:
    """Geometries (in the DEM's CRS) and attributes (lower-case columns) of a file.

    A CSV gives points from its ``x``, ``y`` columns in ``crs`` (default: the DEM's CRS);
    a vector file its own geometries, in its own CRS (``crs`` or the DEM's if it has none).
    The reprojected layer must overlap the DEM (:func:`ugvplan.io.layers.check_layer_extent`;
    ``crs_key`` is the configuration key of ``crs``, named in its message).
    """
    from ugvplan.io.layers import check_layer_extent

    label = str(path)
    if not path.exists():
        raise InputError(f"{label}: {what} file not found")
    if path.suffix.lower() in (".csv", ".txt"):
        try:
            df = pd.read_csv(path)
        except Exception as exc:  # pandas raises many types
            raise InputError(f"{label}: cannot read the {what} CSV ({exc})") from exc
        df.columns = [str(c).strip().lower() for c in df.columns]
        for col in ("x", "y"):
            if col not in df.columns:
                raise InputError(
                    f"{label}: no column {col!r}; the CSV needs columns x, y "
                    f"(and optionally {', '.join(GEOMETRY)}); found {', '.join(df.columns)}"
                )
        x = pd.to_numeric(df["x"], errors="coerce").to_numpy(np.float64)
        y = pd.to_numeric(df["y"], errors="coerce").to_numpy(np.float64)
        bad = np.flatnonzero(~np.isfinite(x) | ~np.isfinite(y))
        if bad.size:
            raise InputError(
                f"{label}: row {bad[0]} has a non-numeric x or y; give numbers in the CRS "
                f"{crs or 'of the DEM'}"
            )
        src_crs = CRS.from_user_input(crs) if crs else dem.crs
        origin = "config" if crs else "dem"
        geoms = np.asarray(shapely.points(x, y)) if x.size else np.array([], dtype=object)
    else:
        import geopandas as gpd

        try:
            gdf = gpd.read_file(path)
        except Exception as exc:
            raise InputError(f"{label}: cannot read the {what} file ({exc})") from exc
        missing = np.flatnonzero(gdf.geometry.isna().to_numpy() | gdf.geometry.is_empty)
        if missing.size:
            raise InputError(
                f"{label}: feature {missing[0]} has no geometry; delete it or draw its shape"
            )
        df = pd.DataFrame(gdf.drop(columns=gdf.geometry.name))
        df.columns = [str(c).strip().lower() for c in df.columns]
        geoms = np.asarray(gdf.geometry.to_numpy(), dtype=object)
        if gdf.crs is not None:
            src_crs = CRS.from_user_input(gdf.crs)
            origin = "file"
        else:
            src_crs = CRS.from_user_input(crs) if crs else dem.crs
            origin = "config" if crs else "dem"
    raw_bounds = tuple(shapely.total_bounds(geoms)) if len(geoms) else ()
    if len(geoms) and not src_crs.equals(dem.crs):
        tr = Transformer.from_crs(src_crs, dem.crs, always_xy=True)
        geoms = shapely.transform(geoms, lambda xy: np.column_stack(tr.transform(*xy.T)))
    if len(geoms):
        check_layer_extent(
            geoms, label, what, dem.bounds, src_crs, raw_bounds, origin, crs_key, path
        )
    return np.asarray(geoms, dtype=object), df.reset_index(drop=True)


def _auto(spec: dict, dem: Dem, bounds: Sequence[float]) -> tuple[np.ndarray, np.ndarray, str]:
    label = f"observers {spec!r}"
    kind = spec.get("auto")
    count = spec.get("count")
    if isinstance(count, bool) or not isinstance(count, int | np.integer) or count < 1:
        raise InputError(f"{label}: count = {count!r}; it must be an integer >= 1")
    if kind == "highest":
        band = float(spec.get("band_m", 0.0) or 0.0)
        if not math.isfinite(band) or band < 0:
            raise InputError(f"{label}: band_m = {band!r}; it must be >= 0 metres")
        x, y = _highest(dem, bounds, int(count), band, spec.get("min_separation_m"), label)
    elif kind == "grid":
        x, y = _grid(bounds, int(count))
    else:
        raise InputError(f'{label}: unknown placement auto = {kind!r}; use "highest" or "grid"')
    return x, y, label


def _cell_centres(dem: Dem) -> tuple[np.ndarray, np.ndarray]:
    rows, cols = dem.shape
    t = dem.transform
    xc = t.c + t.a * (np.arange(cols) + 0.5)
    yc = t.f + t.e * (np.arange(rows) + 0.5)
    return xc, yc


def _highest(
    dem: Dem, bounds: Sequence[float], count: int, band: float, min_sep: float | None, label: str
) -> tuple[np.ndarray, np.ndarray]:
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


def _grid(bounds: Sequence[float], count: int) -> tuple[np.ndarray, np.ndarray]:
    xmin, ymin, xmax, ymax = bounds
    w = max(xmax - xmin, 1e-9)
    h = max(ymax - ymin, 1e-9)
    nx = max(1, round(math.sqrt(count * w / h)))
    ny = math.ceil(count / nx)
    gx = xmin + (np.arange(nx) + 0.5) * w / nx
    gy = ymax - (np.arange(ny) + 0.5) * h / ny
    xx, yy = np.meshgrid(gx, gy)
    return xx.ravel()[:count], yy.ravel()[:count]


# --------------------------------------------------------------------------- candidates

_POINT_TYPES = (0, 4)  # shapely type ids: Point, MultiPoint
_POLYGON_TYPES = (3, 6)  # Polygon, MultiPolygon


def _on_dem(dem: Dem, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """True where a point lies inside the raster on a valid (non-nodata) cell."""
    t = dem.transform
    rows, cols = dem.shape
    col = np.floor((np.asarray(x, np.float64) - t.c) / t.a)
    row = np.floor((np.asarray(y, np.float64) - t.f) / t.e)
    inside = (col >= 0) & (col < cols) & (row >= 0) & (row < rows)
    ok = np.zeros(col.shape, dtype=bool)
    ci = col[inside].astype(np.int64)
    ri = row[inside].astype(np.int64)
    ok[inside] = np.isfinite(dem.z[ri, ci])
    return ok


def _touches_valid_cells(dem: Dem, geom: BaseGeometry) -> bool:
    """True if the polygon covers (or touches) at least one valid DEM cell."""
    from affine import Affine
    from rasterio.features import geometry_mask

    rows, cols = dem.shape
    t = dem.transform
    xmin, ymin, xmax, ymax = geom.bounds
    c0 = max(math.floor((xmin - t.c) / t.a), 0)
    c1 = min(math.ceil((xmax - t.c) / t.a), cols)
    r0 = max(math.floor((ymax - t.f) / t.e), 0)
    r1 = min(math.ceil((ymin - t.f) / t.e), rows)
    if r0 >= r1 or c0 >= c1:
        return False
    inside = geometry_mask(
        [geom],
        out_shape=(r1 - r0, c1 - c0),
        transform=Affine(t.a, 0.0, t.c + c0 * t.a, 0.0, t.e, t.f + r0 * t.e),
        all_touched=True,
        invert=True,
    )
    return bool((inside & np.isfinite(dem.z[r0:r1, c0:c1])).any())


@dataclass(frozen=True, eq=False)
class Candidates:
    """Where observers may be: candidate posts (points) or areas (polygons).

    Built by :func:`load_candidates`; each Monte Carlo member draws its observers with
    :meth:`draw`. All coordinates are in the DEM's CRS.

    Attributes
    ----------
    path : str
        The file they came from (for messages).
    kind : {"points", "polygons"}
    count : int
        Observers drawn per member.
    geoms : ndarray of shapely geometries
        One per candidate: a Point (``points``) or a (Multi)Polygon (``polygons``).
    weights : ndarray of float64
        Relative weight of each candidate (>= 0, not all 0).
    attrs : pandas.DataFrame
        Per candidate, the geometry columns :data:`GEOMETRY` (defaults filled) that the
        observers drawn from it get.
    dem : Dem
        The DEM: drawn points must lie on its valid cells.
    parts, part_of, part_bounds, part_p : ndarray
        ``polygons`` only: the single polygons of every candidate area, the candidate
        each belongs to, their bounding boxes and the probability of proposing a point in
        each box (bounding-box area times the candidate's density, normalised).
    """

    path: str
    kind: str
    count: int
    geoms: np.ndarray
    weights: np.ndarray
    attrs: pd.DataFrame
    dem: Dem
    parts: np.ndarray
    part_of: np.ndarray
    part_bounds: np.ndarray
    part_p: np.ndarray

    def draw(self, rng: np.random.Generator) -> pd.DataFrame:
        """Draw ``count`` observers.

        * **Points**: ``count`` distinct candidates, each draw with probability
          proportional to its weight among those not yet drawn
          (``rng.choice(n, count, replace=False, p=w / w.sum())``).
        * **Polygons**: ``count`` independent points, uniform over the candidate areas
          (each area's share in proportion to its weight when weights are given, then
          uniform within it): a polygon's bounding box is picked with probability
          proportional to its area times the density, a point drawn uniformly in it and
          kept if it falls inside the polygon on a valid DEM cell. The kept points are
          thus uniform over the valid part of the areas.

        Parameters
        ----------
        rng : numpy.random.Generator
            The member's generator; the same generator state gives the same observers.

        Returns
        -------
        pandas.DataFrame
            Columns :data:`COLUMNS` (``z_ground`` from the unperturbed DEM).

        Raises
        ------
        InputError
            Polygon areas so nearly off the DEM (or on nodata) that ``count`` points could
            not be placed after ``20 000 · count`` random tries.
        """
        if self.kind == "points":
            w = self.weights
            pick = rng.choice(w.size, size=self.count, replace=False, p=w / w.sum())
            x = shapely.get_x(self.geoms[pick])
            y = shapely.get_y(self.geoms[pick])
        else:
            x, y, pick = self._draw_in_areas(rng)
        geo = {c: self.attrs[c].to_numpy(np.float64)[pick] for c in GEOMETRY}
        return _finish(x, y, geo, self.dem, self.path)

    def _draw_in_areas(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        need = self.count
        limit = _MAX_TRIES_PER_OBSERVER * self.count
        b = self.part_bounds
        xs, ys, fs = [], [], []
        tries = 0
        while need > 0:
            if tries >= limit:
                raise InputError(
                    f"{self.path}: placed only {self.count - need} of {self.count} observers "
                    f"after {tries} random points in the candidate areas (they lie mostly "
                    f"outside the DEM {self.dem.path} or on nodata); move the areas onto "
                    f"valid terrain or check their CRS"
                )
            m = max(256, 4 * need)
            j = rng.choice(self.parts.size, size=m, p=self.part_p)
            u = rng.random((m, 2))
            px = b[j, 0] + u[:, 0] * (b[j, 2] - b[j, 0])
            py = b[j, 1] + u[:, 1] * (b[j, 3] - b[j, 1])
            ok = _on_dem(self.dem, px, py)
            for part in np.unique(j[ok]):
                sel = np.flatnonzero(ok & (j == part))
                ok[sel] = shapely.contains_xy(self.parts[part], px[sel], py[sel])
            acc = np.flatnonzero(ok)[:need]
            xs.append(px[acc])
            ys.append(py[acc])
            fs.append(self.part_of[j[acc]])
            need -= acc.size
            tries += m
        return np.concatenate(xs), np.concatenate(ys), np.concatenate(fs)


def load_candidates(
    path: str | Path,
    dem: Dem,
    count: int,
    weight_field: str | None = None,
    crs: str | None = None,
    default_height_m: float = 2.0,
    default_max_range_m: float | None = None,
) -> Candidates:
    """Read candidate observer posts (points) or areas (polygons) for per-member draws.

    Parameters
    ----------
    path : str or Path
        A vector file (GeoPackage, GeoJSON, ...) of Points/MultiPoints or of
        Polygons/MultiPolygons, in any CRS (reprojected to the DEM's), or a CSV of points
        with columns ``x``, ``y`` in ``crs``. A MultiPoint gives one candidate per point,
        each with the feature's attributes and weight.
    dem : Dem
        The DEM.
    count : int
        Observers drawn per member (>= 1; for points at most the number of candidate
        points with a weight > 0, since points are drawn without replacement).
    weight_field : str, optional
        Column of relative weights (finite, >= 0, not all 0). Points: the probability
        of being drawn. Polygons: each area's share of the draws (uniform within it).
        Without it, points are equally likely and areas are covered uniformly (a larger
        area gets more observers).
    crs : str, optional
        CRS of a CSV's ``x``, ``y`` (default: the DEM's), or of a vector file without one.
    default_height_m, default_max_range_m : float, optional
        Defaults of the per-feature columns ``height_m`` and ``max_range_m`` (``None`` =
        unlimited); ``azimuth_deg`` defaults to 0 and ``fov_deg`` to 360.

    Returns
    -------
    Candidates

    Raises
    ------
    InputError
        No features; geometries neither all points nor all polygons; ``weight_field``
        missing, with a negative, non-numeric or non-finite value, or all zero; ``count``
        < 1 or (points) larger than the candidates with a weight > 0; a candidate point
        (with a weight > 0) outside the DEM or on nodata; a candidate area (with a weight
        > 0) of zero area or entirely outside the DEM or on nodata; a bad geometry column.
        Each message names the file and the column or key.
    """
    label = str(path)
    if isinstance(count, bool) or not isinstance(count, int | np.integer) or count < 1:
        raise InputError(
            f"{label}: observers.candidates.count = {_show(count)}; it must be an integer >= 1"
        )
    count = int(count)
    geoms, attrs = _read_features(Path(path), dem, crs, "candidates", "observers.candidates.crs")
    if len(geoms) == 0:
        raise InputError(f"{label}: no candidate features; add at least one point or polygon")
    types = shapely.get_type_id(geoms)
    points = np.isin(types, _POINT_TYPES)
    polygons = np.isin(types, _POLYGON_TYPES)
    if not (points.all() or polygons.all()):
        names = sorted({g.geom_type for g in geoms})
        why = "mixes points and polygons" if points.any() and polygons.any() else "holds"
        raise InputError(
            f"{label}: the candidates file {why} {names}; give either points (posts) or "
            f"polygons (areas), in separate files"
        )
    w = _weights(attrs, len(geoms), weight_field, label)
    geo = _geometry(attrs, len(geoms), label, default_height_m, default_max_range_m, "feature")
    table = pd.DataFrame(geo)
    if points.all():
        return _point_candidates(label, dem, count, geoms, w, table, weight_field)
    return _area_candidates(label, dem, count, geoms, w, table, weight_field)


def _weights(attrs: pd.DataFrame, n: int, weight_field: str | None, label: str) -> np.ndarray:
    if weight_field is None:
        return np.ones(n)
    col = str(weight_field).strip().lower()
    if col not in attrs.columns:
        raise InputError(
            f"{label}: no column {weight_field!r} (observers.candidates.weight_field); "
            f"found {', '.join(attrs.columns) or 'no attribute columns'}; fix the name or "
            f"drop weight_field"
        )
    raw = attrs[col]
    w = pd.to_numeric(raw, errors="coerce").to_numpy(np.float64)
    bad = np.flatnonzero(~np.isfinite(w) | (w < 0))
    if bad.size:
        i = int(bad[0])
        raise InputError(
            f"{label}: row {i}, column {col} = {_show(raw.iloc[i])}; weights "
            f"(observers.candidates.weight_field) must be finite numbers >= 0"
        )
    if not (w > 0).any():
        raise InputError(
            f"{label}: every value of column {col} (observers.candidates.weight_field) is 0; "
            f"give at least one candidate a weight > 0"
        )
    return w


def _point_candidates(
    label: str,
    dem: Dem,
    count: int,
    geoms: np.ndarray,
    w: np.ndarray,
    table: pd.DataFrame,
    weight_field: str | None,
) -> Candidates:
    pts, idx = shapely.get_parts(geoms, return_index=True)
    w = w[idx]
    table = table.iloc[idx].reset_index(drop=True)
    x, y = shapely.get_x(pts), shapely.get_y(pts)
    positive = w > 0
    bad = np.flatnonzero(positive & ~_on_dem(dem, x, y))
    if bad.size:
        i = int(bad[0])
        raise InputError(
            f"{label}: candidate point {i} at ({x[i]:.2f}, {y[i]:.2f}) is outside the DEM "
            f"{dem.path} or on nodata; move it onto valid terrain or check the CRS"
        )
    n_pos = int(positive.sum())
    if count > n_pos:
        which = f"with {weight_field} > 0 " if weight_field is not None else ""
        raise InputError(
            f"{label}: observers.candidates.count = {count} but there are only {n_pos} "
            f"candidate points {which}and points are drawn without replacement; lower "
            f"count or add candidate points"
        )
    empty = np.array([], dtype=np.int64)
    return Candidates(
        label, "points", count, pts, w, table, dem, np.array([], dtype=object), empty,
        np.zeros((0, 4)), np.zeros(0),
    )  # fmt: skip


def _area_candidates(
    label: str,
    dem: Dem,
    count: int,
    geoms: np.ndarray,
    w: np.ndarray,
    table: pd.DataFrame,
    weight_field: str | None,
) -> Candidates:
    invalid = ~shapely.is_valid(geoms)
    if invalid.any():
        geoms = geoms.copy()
        geoms[invalid] = shapely.make_valid(geoms[invalid])
    parts, part_of = shapely.get_parts(geoms, return_index=True)
    keep = shapely.get_type_id(parts) == 3  # make_valid may leave lines or points
    parts, part_of = parts[keep], part_of[keep]
    area = np.bincount(part_of, weights=shapely.area(parts), minlength=len(geoms))
    for f in np.flatnonzero(w > 0):
        if area[f] <= 0:
            raise InputError(
                f"{label}: candidate area {f} has zero area; delete it or draw its outline"
            )
        if not _touches_valid_cells(dem, geoms[f]):
            raise InputError(
                f"{label}: candidate area {f} lies entirely outside the DEM {dem.path} or "
                f"only on nodata; move it onto valid terrain or check the file's CRS"
            )
    # Density per unit area: uniform over all areas, or each area's weight spread over it.
    density = np.ones(len(geoms)) if weight_field is None else w / np.where(area > 0, area, 1)
    density[w <= 0] = 0.0
    bounds = shapely.bounds(parts)
    box = (bounds[:, 2] - bounds[:, 0]) * (bounds[:, 3] - bounds[:, 1])
    p = box * density[part_of]
    shapely.prepare(parts)
    return Candidates(
        label, "polygons", count, geoms, w, table, dem, parts, part_of.astype(np.int64),
        bounds, p / p.sum(),
    )  # fmt: skip


#: Columns of :func:`member_observers`' result.
MEMBER_COLUMNS = [*COLUMNS, "source"]


def member_observers(
    fixed: pd.DataFrame | None,
    candidates: Candidates | None,
    root_seed: int,
    key: tuple[int, ...],
) -> pd.DataFrame:
    """The observers of one member: the fixed ones, then a draw from the candidates.

    The draw uses ``ugvplan.models.dem_error.stream_rng(root_seed, key)``: pass
    ``key=(k, STREAM_OBSERVERS)`` for planning member ``k`` and
    ``key=(HELD_OUT, r, STREAM_OBSERVERS)`` for held-out realization ``r``. The set
    depends on nothing but ``(root_seed, key)``: adding members changes none of the
    existing members' observers and the same seed gives the same observers.

    Parameters
    ----------
    fixed : pandas.DataFrame, optional
        Observers from :func:`load_observers` (missing geometry columns take their
        defaults, see :func:`with_geometry`); ``None`` or an empty table with candidates
        only.
    candidates : Candidates, optional
        Where the member's other ``candidates.count`` observers are drawn.
    root_seed : int
        The region's root seed.
    key : tuple of int
        The member's stream key.

    Returns
    -------
    pandas.DataFrame
        Columns :data:`MEMBER_COLUMNS` (:data:`COLUMNS` and ``source``, ``"fixed"`` or
        ``"candidate"``), ``observer`` renumbered 0..n-1: ``len(fixed)`` fixed rows first.
        Without candidates, ``fixed`` itself (with ``source``).

    Raises
    ------
    InputError
        Neither fixed observers nor candidates, a bad key or seed, a failed draw.
    """
    frames = []
    if fixed is not None and (len(fixed) or candidates is None):
        f = with_geometry(fixed).reindex(columns=COLUMNS)
        f["source"] = "fixed"
        frames.append(f)
    if candidates is not None:
        drawn = candidates.draw(stream_rng(root_seed, key))
        drawn["source"] = "candidate"
        frames.append(drawn)
    if not frames or sum(len(f) for f in frames) == 0:
        raise InputError(
            "observers: no fixed observers and no candidates; give observers.file or "
            "observers.auto, or observers.candidates"
        )
    out = pd.concat(frames, ignore_index=True) if len(frames) > 1 else frames[0]
    out["observer"] = np.arange(len(out), dtype=np.int64)
    return out.reset_index(drop=True)
