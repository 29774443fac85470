"""Vector layers: every layer of a vector file, and the check that a layer reprojected to
the DEM's CRS lies (partly) on the DEM.

Every vector reader of the package (no-go areas, roads, observers, candidates, soil
polygons, missions) calls both, so that a layer in the wrong CRS stops with its bounds and
the likely fix instead of silently blocking nothing. User documentation:
``docs/inputs.md``.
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

from ugvplan.errors import InputError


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


def layer_label(path: Path, layer: str, n_layers: int) -> str:
    """How messages name a layer: the file, and the layer when the file has several."""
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
    dem_crs: CRS | None = None,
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
    if metres and crs_key:
        dem = f", {dem_crs.to_string()}" if dem_crs is not None else ""
        return (
            f"its coordinates were read in {name}{where}, but they look like metres, not "
            f"longitudes and latitudes: remove {crs_key} (they are then read in the DEM's "
            f"CRS{dem}) or set it to their CRS"
        )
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
    dem_crs: CRS | None = None,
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
    dem_crs : pyproj.CRS, optional
        The DEM's CRS, named when the fix is to read the layer in it.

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
    hint = _crs_hint(layer_crs, layer_bounds, crs_origin, crs_key, path, against, dem_crs)
    raise InputError(
        f"{label}: the {what} layer (bounds {_show_bounds(layer_bounds)} in {src}) "
        f"{found}{on}; {hint}"
    )
