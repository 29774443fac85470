"""Roads and trails: which links of the terrain graph follow a road, and at what speed.

* :func:`load_roads` reads a line layer, maps each feature's class (a field of the layer)
  to a speed from the configured classes, and reprojects it to the DEM's CRS;
* :func:`road_links` decides, for every hex link, whether it *follows* a road of some
  class, and returns the class's speed (the fastest class when several qualify).

The "follows a road" rule (for a link from centroid A to centroid B, length L, and a road
class c, with tolerance t):

1. every one of the five points A + k/4·(B − A), k = 0…4 (both centroids, the quarter
   points and the midpoint) lies within t of a line of class c, and
2. near the midpoint the road runs along the link: some straight piece of a class-c line
   within t of the midpoint makes an angle of at most :data:`MAX_ANGLE_DEG` (45°) with
   the link.

Rule 1 is "the whole segment lies within t of the road", sampled at quarter points (the
distance of a segment point to a straight road piece is linear between samples, so only a
bend sharper than the sample step can escape it). Rule 2 stops a link that *crosses* a
road from counting as on-road: with the suggested t = spacing / 2 both centroids of a
ring-1 link crossing the road square-on lie exactly t from it, so rule 1 alone would be
decided by rounding. The lattice directions are 30° apart, so 45° separates "along" from
"across" cleanly for a straight road.

The lines of one class count together (the network of that class), so a road split into
many features — an OSM way at every junction, a survey in sheets — is followed across the
joints. The tolerance the workflow is meant to use is half the hexagon spacing, t = s/2:
a cell whose centroid is within s/2 of the road is a road cell, and a road running through
a column of centroids marks that column's links and no others. Speeds are the class
speeds; capping them by the vehicle's top speed, and the grade, turn and rollover limits,
belong to the speed kernel. User documentation: ``docs/inputs.md``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import geopandas as gpd
import numpy as np
import pandas as pd
import shapely
from pyproj import CRS

from ugvplan.errors import InputError
from ugvplan.io.layers import check_layer_extent, read_layers

_LINEAR = {"LineString", "MultiLineString"}

#: Largest angle between a link and the road piece near its midpoint for "follows".
MAX_ANGLE_DEG = 45.0

#: Fractions along a link at which rule 1 samples the distance to the road.
SAMPLES = (0.0, 0.25, 0.5, 0.75, 1.0)


def _class_speeds(classes: dict[str, dict]) -> dict[str, float]:
    """{class name: speed in m/s} from ``{name: {speed_kmh: v}}``, checked."""
    if not isinstance(classes, dict) or not classes:
        raise InputError(
            "roads.classes: give at least one class, e.g. {track: {speed_kmh: 40}, "
            "trail: {speed_kmh: 15}}"
        )
    speeds = {}
    for name, spec in classes.items():
        value: Any = spec.get("speed_kmh") if isinstance(spec, dict) else None
        try:
            kmh = float(value)
        except (TypeError, ValueError):
            kmh = math.nan
        if not (math.isfinite(kmh) and kmh > 0):
            raise InputError(
                f"roads.classes.{name}: needs a positive speed_kmh (got {value!r}), e.g. "
                f"{{speed_kmh: 30}}"
            )
        speeds[str(name)] = kmh / 3.6
    return speeds


def load_roads(
    file: str | Path,
    class_field: str,
    classes: dict[str, dict],
    crs: str | CRS,
    dem_bounds: tuple[float, float, float, float] | None = None,
) -> gpd.GeoDataFrame:
    """Read a road/trail line layer and give each feature its class speed.

    Parameters
    ----------
    file : str or Path
        A vector file with exactly one layer, of lines (GeoPackage, GeoJSON, Shapefile,
        …), any CRS. Extract the road layer of a multi-layer file first
        (``ogr2ogr roads.gpkg in.gpkg LAYER``).
    class_field : str
        The field holding each feature's class (e.g. ``highway`` for OSM extracts).
    classes : dict
        ``{class value: {speed_kmh: float > 0}, …}``; values of ``class_field`` are
        compared as strings.
    crs : CRS-like
        The DEM's (projected, metric) CRS.
    dem_bounds : tuple of 4 float, optional
        (xmin, ymin, xmax, ymax) of the DEM in ``crs``: the layer must overlap it
        (:func:`ugvplan.io.layers.check_layer_extent`); None checks only that the reprojected
        coordinates are finite.

    Returns
    -------
    geopandas.GeoDataFrame
        One row per feature with a non-empty geometry: ``road_class`` (pandas
        Categorical whose categories are the keys of ``classes`` in their order — the
        index :func:`road_links` returns), ``speed_mps`` (float64) and ``geometry``
        (LineString / MultiLineString in ``crs``). Other fields are dropped.

    Raises
    ------
    InputError
        File missing or unreadable, several layers, no CRS, geometries other than lines
        (the types found are listed), ``class_field`` absent (the columns are listed), a
        class without a positive ``speed_kmh``, or features whose class is not in
        ``classes`` (the values are listed); coordinates that become non-finite in
        ``crs``, or a layer that does not overlap ``dem_bounds`` (a wrong or missing CRS
        label).
    """
    path = Path(file)
    speeds = _class_speeds(classes)
    layers = read_layers(path, "roads")
    if len(layers) != 1:
        names = ", ".join(name for name, _ in layers)
        raise InputError(
            f"{path}: the roads file holds {len(layers)} layers ({names}); give a file with "
            f"the road layer only (ogr2ogr roads.gpkg {path.name} LAYER)"
        )
    _, gdf = layers[0]
    geoms = gdf.geometry.values
    gdf = gdf[~(shapely.is_missing(geoms) | shapely.is_empty(geoms))]
    if len(gdf) == 0:
        raise InputError(f"{path}: the roads layer has no line features")
    if gdf.crs is None:
        raise InputError(f"{path}: the roads layer has no CRS; assign one (ogr2ogr -a_srs)")
    types = sorted(set(gdf.geom_type))
    if not set(types) <= _LINEAR:
        raise InputError(
            f"{path}: roads must be lines (LineString/MultiLineString), found "
            f"{', '.join(types)}; keep only the line features"
        )
    if class_field not in gdf.columns or class_field == gdf.geometry.name:
        cols = ", ".join(c for c in gdf.columns if c != gdf.geometry.name) or "none"
        raise InputError(
            f"{path}: roads.class_field {class_field!r} is not a column of the layer "
            f"(columns: {cols}); set roads.class_field to one of them"
        )
    values = gdf[class_field].astype("string").str.strip()
    unknown = sorted(set(values[~values.isin(list(speeds))].fillna("<empty>")))
    if unknown:
        shown = ", ".join(repr(v) for v in unknown[:10])
        more = f" and {len(unknown) - 10} more" if len(unknown) > 10 else ""
        raise InputError(
            f"{path}: {class_field} values {shown}{more} are not in roads.classes "
            f"({', '.join(speeds)}); add them to roads.classes with a speed_kmh, or filter "
            f"the layer (ogr2ogr -where)"
        )
    road_class = pd.Categorical(values.to_numpy(dtype=object), categories=list(speeds))
    out = gpd.GeoDataFrame(
        {
            "road_class": road_class,
            "speed_mps": np.array([speeds[v] for v in road_class.categories])[road_class.codes],
        },
        geometry=gdf.geometry.values,
        crs=gdf.crs,
    ).to_crs(CRS.from_user_input(crs))
    check_layer_extent(
        out.geometry.values, str(path), "roads", dem_bounds, CRS.from_user_input(gdf.crs),
        gdf.total_bounds, path=path,
    )  # fmt: skip
    return out.reset_index(drop=True)


def road_class_names(roads: gpd.GeoDataFrame) -> list[str]:
    """The class names that the indices of :func:`road_links` refer to.

    The categories of ``roads.road_class`` when it is Categorical (as :func:`load_roads`
    makes it), else its distinct values sorted.
    """
    col = roads["road_class"]
    if isinstance(col.dtype, pd.CategoricalDtype):
        return [str(c) for c in col.cat.categories]
    return sorted(str(c) for c in col.unique())


def _pieces(roads: gpd.GeoDataFrame, names: list[str]) -> dict[str, Any]:
    """Every road as straight two-point pieces: coordinates, class index, direction."""
    geoms = roads.geometry.values
    lines = shapely.get_parts(np.asarray(geoms, dtype=object), return_index=True)
    parts, owner = lines
    coords, vidx = shapely.get_coordinates(parts, return_index=True)
    same = vidx[1:] == vidx[:-1]
    a = coords[:-1][same]
    b = coords[1:][same]
    piece_owner = owner[vidx[:-1][same]]
    cls_of_road = pd.Categorical(roads["road_class"].astype(str), categories=names).codes
    cls = cls_of_road[piece_owner].astype(np.int64)
    d = b - a
    length = np.hypot(d[:, 0], d[:, 1])
    ok = length > 0
    a, b, d, length, cls = a[ok], b[ok], d[ok], length[ok], cls[ok]
    seg = np.stack([a, b], axis=1)
    return {
        "geom": shapely.linestrings(seg),
        "cls": cls,
        "ux": d[:, 0] / length,
        "uy": d[:, 1] / length,
    }


def road_links(
    x: np.ndarray,
    y: np.ndarray,
    link_from: np.ndarray,
    link_to: np.ndarray,
    roads: gpd.GeoDataFrame,
    tolerance_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """For every link, whether it follows a road, and the road's speed and class.

    The rule is in the module docstring: all five quarter points of the link within
    ``tolerance_m`` of the lines of one class (distance ≤ tolerance), and a piece of that
    class near the midpoint within 45° of the link's direction. Directed links A→B and
    B→A get the same answer. Vectorised: one :class:`shapely.STRtree` of the straight road
    pieces, queried with ``predicate="dwithin"`` for the cell centroids first (a link is
    a candidate only if both its cells are near the class) and then for the three inner
    sample points of the candidates only.

    Parameters
    ----------
    x, y : ndarray of float, shape (n_cells,)
        Cell centroids in the roads' CRS (the DEM's).
    link_from, link_to : ndarray of int, shape (n_links,)
        Cell ids (row numbers of ``x``, ``y``) at the two ends of every link.
    roads : geopandas.GeoDataFrame
        From :func:`load_roads`: columns ``road_class``, ``speed_mps``, line geometry.
        The speed of a class is the largest ``speed_mps`` among its features.
    tolerance_m : float
        Distance from the road within which a point counts as on it; suggested: half the
        hexagon spacing.

    Returns
    -------
    speed_mps : ndarray of float64, shape (n_links,)
        The class speed of the fastest class the link follows; NaN for off-road links.
    road_class : ndarray of int16, shape (n_links,)
        Index of that class in :func:`road_class_names` (``roads.road_class`` categories,
        i.e. the order of ``classes`` given to :func:`load_roads`); −1 off-road.

    Raises
    ------
    InputError
        A tolerance that is not a positive number.
    """
    try:
        tol = float(tolerance_m)
    except (TypeError, ValueError) as exc:
        raise InputError(f"roads.tolerance_m: {tolerance_m!r} is not a number") from exc
    if not (math.isfinite(tol) and tol > 0):
        raise InputError(
            f"roads.tolerance_m: {tolerance_m} must be > 0 metres (suggested: half the "
            f"hexagon spacing)"
        )
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    link_from = np.asarray(link_from, dtype=np.int64)
    link_to = np.asarray(link_to, dtype=np.int64)
    n_links = link_from.size
    speed = np.full(n_links, np.nan)
    klass = np.full(n_links, -1, dtype=np.int16)
    if n_links == 0 or len(roads) == 0:
        return speed, klass
    names = road_class_names(roads)
    n_cls = len(names)
    codes = pd.Categorical(roads["road_class"].astype(str), categories=names).codes
    cls_speed = np.full(n_cls, np.nan)
    np.fmax.at(cls_speed, codes[codes >= 0], roads["speed_mps"].to_numpy(np.float64)[codes >= 0])

    pieces = _pieces(roads, names)
    if pieces["cls"].size == 0:
        return speed, klass
    tree = shapely.STRtree(pieces["geom"])
    cls = pieces["cls"]

    # Cells within tol of each class.
    cell_idx, piece_idx = tree.query(shapely.points(x, y), predicate="dwithin", distance=tol)
    near = np.zeros((x.size, n_cls), dtype=bool)
    near[cell_idx, cls[piece_idx]] = True
    cand = near[link_from] & near[link_to]  # (n_links, n_cls)
    li, ci = np.nonzero(cand)
    if li.size == 0:
        return speed, klass

    # Rule 1 at the inner samples, rule 2 at the midpoint, for candidate (link, class).
    ax, ay = x[link_from[li]], y[link_from[li]]
    dx, dy = x[link_to[li]] - ax, y[link_to[li]] - ay
    ok = np.ones(li.size, dtype=bool)
    inner = [f for f in SAMPLES if 0.0 < f < 1.0]
    for f in inner:  # three samples: a loop over fractions, not over links
        pts = shapely.points(ax + f * dx, ay + f * dy)
        q_idx, p_idx = tree.query(pts, predicate="dwithin", distance=tol)
        hit = np.zeros(li.size, dtype=bool)
        match = cls[p_idx] == ci[q_idx]
        if f == 0.5:
            length = np.hypot(dx, dy)
            ux, uy = dx[q_idx] / length[q_idx], dy[q_idx] / length[q_idx]
            cos = np.abs(ux * pieces["ux"][p_idx] + uy * pieces["uy"][p_idx])
            match &= cos >= math.cos(math.radians(MAX_ANGLE_DEG)) - 1e-12
        hit[q_idx[match]] = True
        ok &= hit
    li, ci = li[ok], ci[ok]
    if li.size == 0:
        return speed, klass
    # Fastest qualifying class per link.
    order = np.lexsort((-cls_speed[ci], li))
    li, ci = li[order], ci[order]
    first = np.ones(li.size, dtype=bool)
    first[1:] = li[1:] != li[:-1]
    speed[li[first]] = cls_speed[ci[first]]
    klass[li[first]] = ci[first]
    return speed, klass
