"""No-go areas: polygons the vehicle must not enter (water, buildings, minefields, private
land), and which cells and links of the terrain graph they block.

* :func:`load_no_go` reads polygon layers in any CRS (GeoPackage, GeoJSON, Shapefile),
  reprojects them to the DEM's CRS, unites them and buffers the union;
* :func:`read_layers` reads every layer of a vector file, and :func:`check_layer_extent`
  checks that a layer reprojected to the DEM's CRS lies (partly) on the DEM: every vector
  reader of the package (no-go areas, roads, observers, candidates, soil polygons,
  missions) calls both, so that a layer in the wrong CRS stops with its bounds instead of
  silently blocking nothing;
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

import json
from collections.abc import Sequence
from pathlib import Path

import geopandas as gpd
import numpy as np
import numpy.typing as npt
import pyogrio
import shapely
from pyproj import CRS
from shapely.geometry.base import BaseGeometry

from ugvplan.errors import InputError

_POLYGONAL = {"Polygon", "MultiPolygon"}

#: The area is shrunk by this much (metres) before the tests, so that a boundary shared
#: up to rounding (a polygon drawn from the hexagons' own vertices, or along the region's
#: edge) counts as touching, not overlapping. Thinner slivers than 2 µm are ignored.
EDGE_TOL_M = 1e-6


def read_layers(path: Path, what: str) -> list[tuple[str, gpd.GeoDataFrame]]:
    """Every layer of a vector file as (layer name, GeoDataFrame), in the file's CRS.

    Parameters
    ----------
    path : Path
        A vector file (GeoPackage, GeoJSON, Shapefile or any OGR format).
    what : str
        What the file holds (``"no-go"``, ``"roads"``, ...), for the messages.

    Returns
    -------
    list of (str, geopandas.GeoDataFrame)
        One entry per layer, in the file's order.

    Raises
    ------
    InputError
        The file is missing, empty (0 bytes) or unreadable, or a layer cannot be read.
    """
    if not path.exists():
        raise InputError(f"{path}: {what} file not found; fix the path")
    if path.stat().st_size == 0:
        raise InputError(f"{path}: the {what} file is empty (0 bytes); give a vector file")
    try:
        layers = [str(name) for name, _ in pyogrio.list_layers(path)]
    except Exception as exc:  # pyogrio raises DataSourceError and a few others
        raise InputError(
            f"{path}: cannot read the {what} file ({exc}); give a GeoPackage, GeoJSON or Shapefile"
        ) from exc
    out = []
    for layer in layers:
        try:
            gdf = gpd.read_file(path, layer=layer)
        except Exception as exc:
            raise InputError(f"{path}: cannot read layer {layer!r} ({exc})") from exc
        out.append((layer, gdf))
    return out


def _layer_label(path: Path, layer: str, n_layers: int) -> str:
    return f"{path}" if n_layers == 1 else f"{path} (layer {layer!r})"


def _show_bounds(bounds: Sequence[float]) -> str:
    return "[" + ", ".join(f"{v:.7g}" for v in bounds) + "]"


def _geojson_declares_crs(path: Path | None) -> bool | None:
    """Whether a GeoJSON file has a top-level ``crs`` member (None: not GeoJSON, or
    unreadable as JSON)."""
    if path is None or path.suffix.lower() not in (".geojson", ".json"):
        return None
    try:
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
    except (OSError, ValueError):
        return None
    return isinstance(doc, dict) and "crs" in doc


def _crs_hint(
    layer_crs: CRS,
    layer_bounds: Sequence[float],
    crs_origin: str,
    crs_key: str | None,
    path: Path | None,
    against: str,
) -> str:
    """The likely cause of a layer off the DEM, and its fix, from where its CRS came from."""
    name = layer_crs.to_string()
    x0, y0, x1, y1 = layer_bounds
    metres = layer_crs.is_geographic and not (-180 <= x0 <= x1 <= 180 and -90 <= y0 <= y1 <= 90)
    key = f" or set {crs_key}" if crs_key else ""
    if crs_origin == "file":
        if (
            metres
            and layer_crs.equals(CRS.from_epsg(4326))
            and _geojson_declares_crs(path) is False
        ):
            return (
                f"the file has no CRS and was read as {name} (GeoJSON's default), but its "
                f"coordinates look like metres: add a `crs` member (ogr2ogr -a_srs EPSG:…){key}"
            )
        if metres:
            return (
                f"it is labelled {name}, but its coordinates look like metres, not degrees: "
                f"fix the label (ogr2ogr -a_srs EPSG:…){key}"
            )
        return (
            f"it is labelled {name}, but it lies outside {against}; is the label right? "
            f"(relabel it with ogr2ogr -a_srs EPSG:…, or give the file of this region)"
        )
    if crs_origin == "dem":
        return (
            f"no CRS was given, so its coordinates were read in the DEM's CRS ({name}): "
            + (f"set {crs_key} to their CRS" if crs_key else "give their CRS")
            + ", or give the file of this region"
        )
    if crs_origin == "lonlat":
        return (
            f"its longitudes and latitudes lie off {against}: swapped columns, or another region?"
        )
    where = f" as {crs_key} says" if crs_key else ""
    return f"its coordinates were read in {name}{where}; is that the right CRS?"


def check_layer_extent(
    geoms: npt.ArrayLike,
    label: str,
    what: str,
    dem_bounds: Sequence[float] | None,
    layer_crs: CRS,
    layer_bounds: Sequence[float],
    crs_origin: str = "file",
    crs_key: str | None = None,
    path: Path | None = None,
    against: str = "the DEM",
) -> None:
    """Check that a layer reprojected to the DEM's CRS lies, at least partly, on the DEM.

    A layer in the wrong CRS does not fail to load: a GeoJSON in metres without a ``crs``
    member is read as EPSG:4326 (GeoJSON's default) and its coordinates reproject to
    infinity; a layer labelled with another region's CRS lands far from the DEM. Either way
    it would block, follow or see nothing, silently. Partial overlap is fine (a layer may
    cover more than the region); only finite coordinates and some overlap are required.

    Parameters
    ----------
    geoms : array_like of shapely geometries
        The layer's geometries, in the DEM's CRS (after reprojection).
    label : str
        The file (and layer) named in the message.
    what : str
        What the layer holds (``"no-go"``, ``"roads"``, ``"observers"``, ...).
    dem_bounds : sequence of 4 float or None
        (xmin, ymin, xmax, ymax) of the DEM (or of the area the layer must meet) in its CRS;
        None checks only that the coordinates are finite.
    layer_crs : pyproj.CRS
        The CRS the layer was read in (declared by the file, assumed or configured).
    layer_bounds : sequence of 4 float
        The layer's bounds in ``layer_crs``, before reprojection.
    crs_origin : {"file", "dem", "config", "lonlat"}
        Where ``layer_crs`` came from: the file's own label (or GeoJSON's default), the
        DEM's CRS assumed for lack of one, the configuration key ``crs_key``, or WGS 84
        longitude/latitude columns. It decides the suggested fix.
    crs_key : str, optional
        The configuration key that sets the layer's CRS, when there is one.
    path : Path, optional
        The file, to tell a GeoJSON without a ``crs`` member from one labelled EPSG:4326.
    against : str, default "the DEM"
        What ``dem_bounds`` are, in the message.

    Raises
    ------
    InputError
        Non-finite coordinates after reprojection, or no overlap with ``dem_bounds``: the
        message gives the layer's bounds, its CRS, the DEM's bounds and the likely fix.
    """
    geoms = np.asarray(geoms, dtype=object)
    if geoms.size == 0:
        return
    coords = shapely.get_coordinates(geoms)
    if coords.size == 0:
        return
    finite = bool(np.isfinite(coords).all())
    if finite:
        bounds = (*coords.min(axis=0), *coords.max(axis=0))
        if dem_bounds is None:
            return
        dx0, dy0, dx1, dy1 = dem_bounds
        if bounds[0] <= dx1 and bounds[2] >= dx0 and bounds[1] <= dy1 and bounds[3] >= dy0:
            return
    src = layer_crs.to_string()
    found = (
        "has coordinates out of that CRS's range, which become non-finite in the DEM's CRS"
        if not finite
        else f"does not overlap {against} (in the DEM's CRS: {_show_bounds(bounds)})"
    )
    on = f"; {against} covers {_show_bounds(dem_bounds)}" if dem_bounds is not None else ""
    hint = _crs_hint(layer_crs, layer_bounds, crs_origin, crs_key, path, against)
    raise InputError(
        f"{label}: the {what} layer (bounds {_show_bounds(layer_bounds)} in {src}) "
        f"{found}{on}; {hint}"
    )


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
            label = _layer_label(path, layer, len(layers))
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
