"""Batches of missions from a file: many (start, goal) pairs for one region.

:func:`read_missions` accepts three forms (see ``docs/inputs.md``):

* a **CSV** with a ``name`` column and either ``start_x, start_y, goal_x, goal_y`` (in
  ``default_crs``, else the DEM's CRS) or ``start_lon, start_lat, goal_lon, goal_lat``
  (WGS 84 degrees);
* a **line layer** (GeoPackage, GeoJSON, Shapefile, …) with a ``name`` field: each line
  runs from the start (its first vertex) to the goal (its last vertex), through its
  middle vertices as via points (one leg each, in order);
* a **GeoPackage with two point layers** ``start`` and ``goal``, joined on ``name``.

Vector layers may be in any CRS. The points must be finite in the DEM's CRS and, given the
DEM's bounds, some must lie on the DEM (:func:`ugvplan.io.layers.check_layer_extent`, which
names the CRS they were read in); whether each point lies in the region is the caller's
check.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
import pandas as pd
import pyogrio
import shapely
from pyproj import CRS, Transformer

from ugvplan.errors import InputError
from ugvplan.io.layers import check_layer_extent, read_layers
from ugvplan.settings import Mission

if TYPE_CHECKING:
    import geopandas as gpd

#: What a mission name may contain (it becomes part of file names).
NAME_RE = re.compile(r"^[A-Za-z0-9_-]+$")

XY_COLUMNS = ("start_x", "start_y", "goal_x", "goal_y")
LONLAT_COLUMNS = ("start_lon", "start_lat", "goal_lon", "goal_lat")

Missions = dict[str, Mission]


def crs_label(crs: CRS) -> str:
    """How messages name a CRS: ``EPSG:26915 (NAD83 / UTM zone 15N)``, or its name."""
    auth = crs.to_authority()
    return f"{auth[0]}:{auth[1]} ({crs.name})" if auth else str(crs.name)


def lonlat_to_crs(lon: float, lat: float, crs: CRS, field: str, fix: str) -> tuple[float, float]:
    """One WGS 84 longitude, latitude in ``crs``, checked on the way.

    Coordinates in a projected CRS given as lon/lat (``start_lonlat: [429395, 5150595]``,
    ``ugvplan plan --lonlat`` with UTM numbers) transform to infinity, and a point at
    infinity would be reported as outside the region: the message says instead that they
    are not longitudes and latitudes.

    Parameters
    ----------
    lon, lat : float
        Degrees.
    crs : pyproj.CRS
        The DEM's CRS.
    field : str
        What the message names (``regions.r.missions.m.start_lonlat``, ``--start``).
    fix : str
        How to give the point otherwise (drop ``_lonlat``, drop ``--lonlat``).

    Raises
    ------
    InputError
        A value that is not finite, ``|lon| > 180``, ``|lat| > 90``, or a point with no
        finite position in ``crs``.
    """
    shown = f"{field} = ({lon:.10g}, {lat:.10g})"
    if not (math.isfinite(lon) and math.isfinite(lat)) or abs(lon) > 180 or abs(lat) > 90:
        raise InputError(
            f"{shown} is not a longitude, latitude (|lon| <= 180, |lat| <= 90): the "
            f"coordinates are not lon/lat (projected, or swapped?); {fix}"
        )
    x, y = Transformer.from_crs("EPSG:4326", crs, always_xy=True).transform(lon, lat)
    if not (math.isfinite(x) and math.isfinite(y)):
        raise InputError(
            f"{shown} has no position in the DEM CRS {crs_label(crs)} (it transforms to "
            f"({x:g}, {y:g})): is it a longitude, latitude of this region? {fix}"
        )
    return float(x), float(y)


def _check_names(path: Path, names: pd.Series, where: str) -> list[str]:
    """Stripped names, checked for emptiness, characters and duplicates."""
    text = names.astype("string").str.strip()
    missing = np.flatnonzero(text.isna().to_numpy() | (text.fillna("") == "").to_numpy())
    if missing.size:
        rows = ", ".join(str(i + 1) for i in missing[:10])
        raise InputError(f"{path}: {where} {rows} has no name; give every mission a name")
    stripped = text.to_numpy(dtype=object)
    bad = [n for n in stripped if not NAME_RE.match(n)]
    if bad:
        shown = ", ".join(repr(n) for n in sorted(set(bad))[:10])
        raise InputError(
            f"{path}: mission names {shown} may contain only letters, digits, '_' and '-' "
            f"(they become file names); rename them"
        )
    counts = pd.Series(stripped).value_counts()
    dup = sorted(counts.index[counts > 1])
    if dup:
        shown = ", ".join(repr(n) for n in dup[:10])
        raise InputError(f"{path}: duplicate mission names {shown}; make every name unique")
    return list(stripped)


def _to_dem(
    xs: npt.ArrayLike, ys: npt.ArrayLike, src: CRS, dst: CRS
) -> tuple[np.ndarray, np.ndarray]:
    if src == dst:
        return np.asarray(xs, dtype=np.float64), np.asarray(ys, dtype=np.float64)
    tr = Transformer.from_crs(src, dst, always_xy=True)
    gx, gy = tr.transform(np.asarray(xs, dtype=np.float64), np.asarray(ys, dtype=np.float64))
    return np.asarray(gx, dtype=np.float64), np.asarray(gy, dtype=np.float64)


Bounds = tuple[float, float, float, float]


def _check_points(
    path: Path,
    label: str,
    xy: tuple[npt.ArrayLike, npt.ArrayLike],
    raw: tuple[npt.ArrayLike, npt.ArrayLike],
    src: CRS,
    dem_bounds: Bounds | None,
    origin: str,
    dem_crs: CRS | None = None,
) -> None:
    """The starts and goals ``xy`` (DEM CRS; ``raw`` in ``src``) checked against the DEM."""
    rx, ry = (np.asarray(v, dtype=np.float64) for v in raw)
    if not rx.size:
        return
    raw_bounds = (float(rx.min()), float(ry.min()), float(rx.max()), float(ry.max()))
    x, y = (np.asarray(v, dtype=np.float64) for v in xy)
    pts = np.asarray(shapely.points(x, y), dtype=object)
    check_layer_extent(
        pts, label, "missions", dem_bounds, src, raw_bounds, origin, "missions_crs", path,
        dem_crs=dem_crs,
    )  # fmt: skip


def _pack(
    names: Iterable[str],
    sx: Iterable[float],
    sy: Iterable[float],
    gx: Iterable[float],
    gy: Iterable[float],
) -> Missions:
    return {
        n: Mission(start=(float(a), float(b)), goals=((float(c), float(d)),))
        for n, a, b, c, d in zip(names, sx, sy, gx, gy, strict=True)
    }


def _read_csv(path: Path, crs: CRS, default_crs: CRS | None, dem_bounds: Bounds | None) -> Missions:
    try:
        df = pd.read_csv(path, dtype=str, skipinitialspace=True, keep_default_na=False)
    except pd.errors.EmptyDataError as exc:
        raise InputError(f"{path}: the missions file is empty; give a header and rows") from exc
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read the missions CSV ({exc})") from exc
    df.columns = [str(c).strip() for c in df.columns]
    has_xy = all(c in df.columns for c in XY_COLUMNS)
    has_ll = all(c in df.columns for c in LONLAT_COLUMNS)
    if "name" not in df.columns or not (has_xy or has_ll):
        raise InputError(
            f"{path}: a missions CSV needs the columns name and either "
            f"{', '.join(XY_COLUMNS)} or {', '.join(LONLAT_COLUMNS)} (found: "
            f"{', '.join(df.columns) or 'none'}); rename or add columns"
        )
    if has_xy and has_ll:
        raise InputError(
            f"{path}: give either {', '.join(XY_COLUMNS)} or {', '.join(LONLAT_COLUMNS)}, "
            f"not both; drop one set of columns"
        )
    if len(df) == 0:
        raise InputError(f"{path}: the missions file has a header but no mission rows")
    names = _check_names(path, df["name"], "row")
    cols = XY_COLUMNS if has_xy else LONLAT_COLUMNS
    values = {}
    for c in cols:
        v = pd.to_numeric(df[c].str.strip(), errors="coerce").to_numpy(dtype=np.float64)
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            i = int(bad[0])
            raise InputError(
                f"{path}: row {i + 1} (line {i + 2}, mission {names[i]!r}): {c} = "
                f"{df[c].iloc[i]!r} is not a number; fix the value"
            )
        values[c] = v
    if has_ll:
        lon = np.concatenate([values["start_lon"], values["goal_lon"]])
        lat = np.concatenate([values["start_lat"], values["goal_lat"]])
        if (np.abs(lon) > 180).any() or (np.abs(lat) > 90).any():
            raise InputError(
                f"{path}: longitudes must lie in [-180, 180] and latitudes in [-90, 90] "
                f"(columns {', '.join(LONLAT_COLUMNS)}); swapped columns or projected "
                f"coordinates? use start_x … goal_x for projected ones (read in the DEM "
                f"CRS {crs_label(crs)}, or in missions_crs)"
            )
        src = CRS.from_epsg(4326)
        sx, sy = _to_dem(values["start_lon"], values["start_lat"], src, crs)
        gx, gy = _to_dem(values["goal_lon"], values["goal_lat"], src, crs)
        raw, origin = (lon, lat), "lonlat"
    else:
        src = default_crs or crs
        sx, sy = _to_dem(values["start_x"], values["start_y"], src, crs)
        gx, gy = _to_dem(values["goal_x"], values["goal_y"], src, crs)
        raw = (
            np.concatenate([values["start_x"], values["goal_x"]]),
            np.concatenate([values["start_y"], values["goal_y"]]),
        )
        origin = "config" if default_crs is not None else "dem"
    xy = (np.concatenate([sx, gx]), np.concatenate([sy, gy]))
    _check_points(path, str(path), xy, raw, src, dem_bounds, origin, crs)
    return _pack(names, sx, sy, gx, gy)


def _need_name(path: Path, gdf: gpd.GeoDataFrame, label: str) -> None:
    if "name" not in gdf.columns:
        cols = ", ".join(c for c in gdf.columns if c != gdf.geometry.name) or "none"
        raise InputError(
            f"{path}: {label} needs a 'name' field (fields: {cols}); add or rename one"
        )


def _clean(path: Path, gdf: gpd.GeoDataFrame, label: str, kinds: set[str], what: str) -> None:
    if len(gdf) == 0:
        raise InputError(f"{path}: {label} has no features; the missions file is empty")
    if gdf.crs is None:
        raise InputError(f"{path}: {label} has no CRS; assign one (ogr2ogr -a_srs EPSG:…)")
    geoms = gdf.geometry.values
    empty = np.flatnonzero(shapely.is_missing(geoms) | shapely.is_empty(geoms))
    if empty.size:
        raise InputError(
            f"{path}: {label} feature {int(empty[0]) + 1} has no geometry; draw it or drop it"
        )
    types = sorted(set(gdf.geom_type))
    if not set(types) <= kinds:
        raise InputError(f"{path}: {label} must hold {what}, found {', '.join(types)}")
    _need_name(path, gdf, label)


def _read_lines(
    path: Path,
    layer: str,
    gdf: gpd.GeoDataFrame,
    crs: CRS,
    n_layers: int,
    dem_bounds: Bounds | None,
) -> Missions:
    label = "the layer" if n_layers == 1 else f"layer {layer!r}"
    _clean(path, gdf, label, {"LineString", "MultiLineString"}, "lines from start to goal")
    names = _check_names(path, gdf["name"], "feature")
    src, raw_bounds = CRS.from_user_input(gdf.crs), tuple(gdf.total_bounds)
    gdf = gdf.to_crs(crs)
    where = str(path) if n_layers == 1 else f"{path} (layer {layer!r})"
    check_layer_extent(
        gdf.geometry.values, where, "missions", dem_bounds, src, raw_bounds, path=path
    )
    coords, idx = shapely.get_coordinates(gdf.geometry.values, return_index=True)
    first = np.searchsorted(idx, np.arange(len(gdf)), side="left")
    last = np.searchsorted(idx, np.arange(len(gdf)), side="right") - 1
    s, g = coords[first], coords[last]
    same = np.flatnonzero(np.all(s == g, axis=1))
    if same.size:
        raise InputError(
            f"{path}: mission {names[int(same[0])]!r} starts where it ends (the line's "
            f"first and last vertices coincide); draw it from the start to the goal"
        )
    out = _pack(names, s[:, 0], s[:, 1], g[:, 0], g[:, 1])
    for k, name in enumerate(names):
        middle = coords[first[k] + 1 : last[k]]
        # a vertex repeated in place (digitising does that) is no via point
        keep = np.any(np.diff(coords[first[k] : last[k]], axis=0) != 0, axis=1)[: len(middle)]
        via = tuple((float(x), float(y)) for x, y in middle[keep])
        if via:
            out[name] = Mission(start=out[name].start, goals=out[name].goals, via=via)
    return out


def _read_point_pairs(path: Path, layers: dict, crs: CRS, dem_bounds: Bounds | None) -> Missions:
    pts = {}
    for key in ("start", "goal"):
        gdf = layers[key]
        label = f"layer {key!r}"
        _clean(path, gdf, label, {"Point"}, "points")
        names = _check_names(path, gdf["name"], f"{key} feature")
        src, raw_bounds = CRS.from_user_input(gdf.crs), tuple(gdf.total_bounds)
        gdf = gdf.to_crs(crs)
        check_layer_extent(
            gdf.geometry.values, f"{path} ({label})", "missions", dem_bounds, src, raw_bounds,
            path=path,
        )  # fmt: skip
        pts[key] = pd.DataFrame(
            {"x": gdf.geometry.x.to_numpy(), "y": gdf.geometry.y.to_numpy()}, index=names
        )
    s, g = pts["start"], pts["goal"]
    only_s = [n for n in s.index if n not in g.index]
    only_g = [n for n in g.index if n not in s.index]
    if only_s or only_g:
        parts = []
        if only_s:
            parts.append(f"start without goal: {', '.join(repr(n) for n in only_s[:10])}")
        if only_g:
            parts.append(f"goal without start: {', '.join(repr(n) for n in only_g[:10])}")
        raise InputError(
            f"{path}: layers 'start' and 'goal' are joined on name; {'; '.join(parts)}; "
            f"give each mission one point in each layer"
        )
    g = g.loc[s.index]
    return _pack(list(s.index), s["x"], s["y"], g["x"], g["y"])


def read_missions(
    path: str | Path,
    crs: str | CRS,
    default_crs: str | CRS | None = None,
    dem_bounds: Bounds | None = None,
) -> Missions:
    """Read a batch of missions: name → (start, goal) in the DEM's CRS.

    Parameters
    ----------
    path : str or Path
        ``.csv`` (columns ``name`` + ``start_x, start_y, goal_x, goal_y`` or ``start_lon,
        start_lat, goal_lon, goal_lat``); or a vector file with one line layer (or a layer
        named ``missions``) with a ``name`` field; or a GeoPackage with point layers
        ``start`` and ``goal`` and a ``name`` field in each.
    crs : CRS-like
        The DEM's CRS: what the points are returned in.
    default_crs : CRS-like, optional
        CRS of the ``start_x … goal_y`` columns of a CSV (default: ``crs``). Vector layers
        carry their own CRS; lon/lat columns are WGS 84.
    dem_bounds : tuple of 4 float, optional
        (xmin, ymin, xmax, ymax) of the DEM in ``crs``: some start or goal must lie in it
        (:func:`ugvplan.io.layers.check_layer_extent`); None checks only that the points are
        finite in ``crs``.

    Returns
    -------
    dict
        ``{name: Mission}`` in ``crs`` (:class:`ugvplan.settings.Mission`; a line's
        middle vertices are its via points), in file order (CSV, lines) or the order of
        the ``start`` layer.

    Raises
    ------
    InputError
        The file is missing, empty or unreadable; columns or layers are missing (the
        message lists what is needed); mission names are missing, duplicated or contain
        characters other than ``[A-Za-z0-9_-]`` (named); a coordinate is not a number (row
        and line number); a layer has no CRS or the wrong geometry type; the ``start`` and
        ``goal`` layers do not pair up; the points become non-finite in ``crs`` or all lie
        off ``dem_bounds`` (a wrong CRS: the message gives their bounds and the CRS read).
    """
    path = Path(path)
    crs = CRS.from_user_input(crs)
    default = CRS.from_user_input(default_crs) if default_crs is not None else None
    if not path.exists():
        raise InputError(f"{path}: missions file not found; fix missions_file")
    if path.stat().st_size == 0:
        raise InputError(f"{path}: the missions file is empty; give a header and rows")
    if path.suffix.lower() in (".csv", ".txt"):
        return _read_csv(path, crs, default, dem_bounds)
    try:
        names = [str(n) for n, _ in pyogrio.list_layers(path)]
    except Exception as exc:
        raise InputError(
            f"{path}: cannot read the missions file ({exc}); give a CSV, or a GeoPackage/"
            f"GeoJSON of lines or of start/goal points"
        ) from exc
    if "start" in names and "goal" in names:
        layers = dict(read_layers(path, "missions"))
        return _read_point_pairs(path, layers, crs, dem_bounds)
    if len(names) == 1 or "missions" in names:
        layer = names[0] if len(names) == 1 else "missions"
        gdf = dict(read_layers(path, "missions"))[layer]
        return _read_lines(path, layer, gdf, crs, len(names), dem_bounds)
    raise InputError(
        f"{path}: found layers {', '.join(names)}; a missions file needs one line layer (or "
        f"one named 'missions'), or point layers 'start' and 'goal'"
    )
