"""No-go areas: polygons the vehicle must not enter (water, buildings, minefields, private
land), and which cells and links of the terrain graph they block.

* :func:`load_no_go` reads polygon layers in any CRS (GeoPackage, GeoJSON, Shapefile),
  reprojects them to the DEM's CRS, unites them and buffers the union;
  (through :mod:`ugvplan.io.layers`, which every vector reader of the package uses);
* :func:`cells_in_areas` marks the cells whose hexagon overlaps the area;
* :func:`links_crossing` marks the links whose straight segment between the two centroids
  enters the area.

"Overlaps" and "enters" mean that the *interiors* meet (DE-9IM ``T********``, up to
:data:`EDGE_TOL_M` = 1 µm so that rounding does not decide it): a polygon
that only touches a hexagon's edge or vertex, or a segment that only runs along or grazes
the area's boundary, blocks nothing. Any positive-area overlap does block, so a thin strip
(a wall, a fence line buffered by ``buffer_m``) over the edge two hexagons share stops the
ring-2 link that runs along that edge between them. User documentation: ``docs/inputs.md``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import shapely
from pyproj import CRS
from shapely.geometry.base import BaseGeometry

from ugvplan.errors import InputError
from ugvplan.io.layers import check_layer_extent, layer_label, read_layers

_POLYGONAL = {"Polygon", "MultiPolygon"}

#: The area is shrunk by this much (metres) before the tests, so that a boundary shared
#: up to rounding (a polygon drawn from the hexagons' own vertices, or along the region's
#: edge) counts as touching, not overlapping. Thinner slivers than 2 µm are ignored.
EDGE_TOL_M = 1e-6


def load_no_go(
    files: Sequence[str | Path],
    crs: str | CRS,
    buffer_m: float = 0.0,
    dem_bounds: Sequence[float] | None = None,
) -> BaseGeometry:
    """Read no-go polygons, reproject them to the DEM's CRS, unite and buffer them.

    Every layer of every file is read (a GeoPackage may hold, say, ``water`` and
    ``buildings`` layers; each must be polygons). Null and empty geometries are skipped;
    invalid polygons are repaired (:func:`shapely.make_valid`).

    Parameters
    ----------
    files : sequence of str or Path
        Vector files (GeoPackage, GeoJSON, Shapefile or any OGR format), any CRS; a single
        path is taken as a list of one.
    crs : CRS-like
        The DEM's (projected, metric) CRS.
    buffer_m : float
        Grow the union by this distance in metres, after reprojection (0: as drawn).
    dem_bounds : sequence of 4 float, optional
        (xmin, ymin, xmax, ymax) of the DEM in ``crs``: every layer must overlap it
        (:func:`check_layer_extent`); None checks only that the reprojected coordinates are
        finite.

    Returns
    -------
    shapely.Polygon or shapely.MultiPolygon
        The union in ``crs``; an empty Polygon when the files hold no polygon.

    Raises
    ------
    InputError
        A negative or non-finite ``buffer_m``; a file that is missing or unreadable; a
        layer without a CRS; a layer holding geometries other than polygons (the message
        lists the types found); a layer whose coordinates become non-finite in ``crs``, or
        that does not overlap ``dem_bounds`` (a wrong or missing CRS label).
    """
    try:
        buffer_m = float(buffer_m)
    except (TypeError, ValueError) as exc:
        raise InputError(f"no_go.buffer_m: {buffer_m!r} is not a number of metres") from exc
    if not np.isfinite(buffer_m) or buffer_m < 0:
        raise InputError(
            f"no_go.buffer_m: {buffer_m} must be ≥ 0 metres (0 keeps the polygons as drawn)"
        )
    crs = CRS.from_user_input(crs)
    if isinstance(files, str | Path):
        files = [files]
    parts = []
    for file in files:
        path = Path(file)
        layers = read_layers(path, "no-go")
        for layer, gdf in layers:
            label = layer_label(path, layer, len(layers))
            geoms = gdf.geometry.values
            keep = ~(shapely.is_missing(geoms) | shapely.is_empty(geoms))
            gdf = gdf[keep]
            if len(gdf) == 0:
                continue
            if gdf.crs is None:
                raise InputError(
                    f"{label}: the no-go layer has no CRS; assign one (ogr2ogr -a_srs EPSG:…)"
                )
            types = sorted(set(gdf.geom_type))
            if not set(types) <= _POLYGONAL:
                raise InputError(
                    f"{label}: no-go areas must be polygons, found {', '.join(types)}; keep "
                    f"only the polygon features, or buffer lines/points into polygons first"
                )
            reprojected = gdf.to_crs(crs).geometry.values
            check_layer_extent(
                reprojected, label, "no-go", dem_bounds, CRS.from_user_input(gdf.crs),
                gdf.total_bounds, path=path,
            )  # fmt: skip
            geoms = shapely.make_valid(reprojected)
            parts.append(geoms)
    if not parts:
        return shapely.Polygon()
    geoms = np.concatenate(parts)
    # make_valid may return collections with stray lines or points: keep polygons only.
    flat = shapely.get_parts(geoms)
    flat = flat[np.isin(shapely.get_type_id(flat), (3, 6))]
    area = shapely.union_all(flat)
    if buffer_m > 0:
        area = shapely.buffer(area, buffer_m)
    if area.is_empty:
        return shapely.Polygon()
    return area


def _area_core(area: BaseGeometry) -> np.ndarray:
    """The polygons of ``area`` shrunk by :data:`EDGE_TOL_M`, prepared."""
    if area is None or area.is_empty:
        return np.empty(0, dtype=object)
    core = shapely.buffer(area, -EDGE_TOL_M, join_style="mitre")
    parts = shapely.get_parts(np.asarray([core], dtype=object))
    parts = parts[np.isin(shapely.get_type_id(parts), (3, 6)) & ~shapely.is_empty(parts)]
    shapely.prepare(parts)
    return parts


def _interior_hits(geoms: np.ndarray, area: BaseGeometry) -> np.ndarray:
    """Whether each geometry meets the interior of ``area`` (more than :data:`EDGE_TOL_M`
    inside it)."""
    out = np.zeros(len(geoms), dtype=bool)
    parts = _area_core(area)
    if len(geoms) == 0 or len(parts) == 0:
        return out
    tree = shapely.STRtree(geoms)
    _, geom_idx = tree.query(parts, predicate="intersects")
    out[geom_idx] = True
    return out


def cells_in_areas(hexagons: np.ndarray, area: BaseGeometry) -> np.ndarray:
    """Which cells the no-go area blocks: those whose hexagon's interior meets it.

    A hexagon that shares only boundary with the area (an edge, a vertex) is not blocked:
    a polygon drawn along the region's edge, or exactly around a block of cells, blocks
    no cell outside it.

    Parameters
    ----------
    hexagons : ndarray of shapely.Polygon, shape (n,)
        The cell polygons (:func:`ugvplan.terrain.hexgrid.hexagons`), in the area's CRS.
    area : shapely geometry
        From :func:`load_no_go` (may be empty).

    Returns
    -------
    ndarray of bool, shape (n,)
    """
    return _interior_hits(np.asarray(hexagons, dtype=object), area)


def links_crossing(
    x0: np.ndarray, y0: np.ndarray, x1: np.ndarray, y1: np.ndarray, area: BaseGeometry
) -> np.ndarray:
    """Which links the no-go area blocks: those whose segment's interior meets its interior.

    A link from (x0, y0) to (x1, y1) is blocked when the straight segment between the two
    centroids passes through the inside of the area, however briefly; a segment that only
    touches the boundary (grazes a vertex, runs exactly along an edge) is not. A ring-2
    link runs along the edge shared by its two flanking cells, so any polygon of positive
    area over that edge blocks it, as it blocks the two ring-1 links through the flanking
    cells when it covers them. Both directions of a link get the same answer.

    Parameters
    ----------
    x0, y0, x1, y1 : array_like of float, shape (m,)
        End points of the links (centroids of the from- and to-cells), in the area's CRS.
    area : shapely geometry
        From :func:`load_no_go` (may be empty).

    Returns
    -------
    ndarray of bool, shape (m,)
    """
    x0, y0, x1, y1 = (np.asarray(v, dtype=np.float64) for v in (x0, y0, x1, y1))
    if not (x0.shape == y0.shape == x1.shape == y1.shape) or x0.ndim != 1:
        raise ValueError("links_crossing: x0, y0, x1, y1 must be 1-D arrays of one length")
    coords = np.empty((x0.size, 2, 2))
    coords[:, 0, 0], coords[:, 0, 1], coords[:, 1, 0], coords[:, 1, 1] = x0, y0, x1, y1
    segments = np.asarray(shapely.linestrings(coords))
    return _interior_hits(segments, area)
