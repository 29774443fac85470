"""Soil class per cell: one class, a polygon layer with a class column, or a code raster.

Every class is validated against the speed model's soil table
(:func:`ugvplan.terrain.soils.load_soil_table`; ``docs/models/speed.md``, Soil table); USCS groups
such as ``SM`` are accepted and mapped to the table's class id (``SF``). A cell takes the
class at its centroid.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import geopandas as gpd
import numpy as np
import pandas as pd
import rasterio
import shapely
from pyproj import CRS, Transformer

from ugvplan.errors import InputError
from ugvplan.terrain.soils import SoilClasses

#: The class given to every cell when no soil input is given (silt/loam, the table's
#: middle-of-the-road class; see ``docs/grid.md``).
DEFAULT_SOIL = "ML"

_RASTER_SUFFIXES = {".tif", ".tiff", ".vrt", ".img", ".asc"}


@dataclass(frozen=True)
class SoilKeys:
    """How messages name the soil settings: the flags of ``ugvplan tessellate`` (the
    default), or a region's configuration keys in a workflow run (:meth:`config`)."""

    field: str = "--soil-field FIELD"
    one_class: str = "--soil CLASS"
    codes: str = "--soil-codes CODE=CLASS,..."

    @classmethod
    def config(cls, region: str) -> SoilKeys:
        """The keys of ``regions.<region>.soil``."""
        at = f"regions.{region}.soil"
        return cls(field=f"{at}.field", one_class=f"{at}.class", codes=f"{at}.codes")


def is_path_like(soil: object) -> bool:
    """Whether a ``soil`` argument names a file rather than a class id.

    A :class:`~pathlib.Path` is always a file; a string is a file if it exists or
    contains a path separator or a dot (class ids such as ``CL-ML`` have neither).
    """
    if isinstance(soil, Path):
        return True
    text = str(soil)
    return os.path.exists(text) or "/" in text or os.sep in text or "." in text


def assign_soil(
    x: np.ndarray,
    y: np.ndarray,
    crs: CRS,
    table: SoilClasses,
    soil: str | Path | None = None,
    soil_field: str | None = None,
    soil_codes: dict | None = None,
    keys: SoilKeys | None = None,
) -> np.ndarray:
    """Soil class code (index into ``table.classes``) of each centroid.

    Parameters
    ----------
    x, y : ndarray of float
        Cell centroids in ``crs``.
    crs : pyproj.CRS
        CRS of the centroids (the DEM's).
    table : SoilClasses
        The soil table whose classes are valid.
    soil : str or Path, optional
        ``None`` → :data:`DEFAULT_SOIL` everywhere; a class id or USCS group → that class
        everywhere; a polygon file (GPKG/GeoJSON/Shapefile, needs ``soil_field``); a
        raster of integer codes (``.tif`` …), mapped through ``soil_codes``.
    soil_field : str, optional
        Class column of a polygon layer.
    soil_codes : dict of int to str, optional
        Raster code → class id or USCS group. Default: code i is ``table.classes[i]``.
    keys : SoilKeys, optional
        How the messages name ``soil_field``, a single class and ``soil_codes``: the
        command-line flags (default), or a region's configuration keys.

    Returns
    -------
    ndarray of int16
        Class code per cell.

    Raises
    ------
    InputError
        Unknown class (naming it and the file), missing file or field, a centroid not
        covered by the soil layer, a soil layer whose coordinates become non-finite in
        ``crs`` or that does not overlap the cells at all (a wrong or missing CRS label),
        raster nodata or an unmapped code at a centroid.
    """
    n = len(x)
    if soil is None:
        return np.full(n, table.code(DEFAULT_SOIL), dtype=np.int16)
    if not is_path_like(soil):
        return np.full(n, table.code(str(soil)), dtype=np.int16)
    path = Path(soil)
    if not path.exists():
        raise InputError(f"{path}: soil file not found")
    if path.stat().st_size == 0:
        raise InputError(f"{path}: the soil file is empty")
    keys = keys or SoilKeys()
    if path.suffix.lower() in _RASTER_SUFFIXES:
        return _from_raster(x, y, crs, table, path, soil_codes, keys)
    return _from_polygons(x, y, crs, table, path, soil_field, keys)


def _validated(table: SoilClasses, names: Iterable[object], path: Path) -> dict:
    """Map distinct class names to codes, re-raising unknown ones with the file name."""
    out: dict[str, int] = {}
    for name in names:
        name = str(name) if not isinstance(name, str) else name
        try:
            out[name] = table.code(name)
        except InputError:
            raise InputError(
                f"{path}: unknown soil class {name!r}; the soil table {table.source} has "
                f"{', '.join(table.classes)} (or USCS groups {', '.join(sorted(table.aliases))})"
            ) from None
    return out


def _from_polygons(
    x: np.ndarray,
    y: np.ndarray,
    crs: CRS,
    table: SoilClasses,
    path: Path,
    field: str | None,
    keys: SoilKeys,
) -> np.ndarray:
    try:
        layer = gpd.read_file(path)
    except Exception as exc:  # pyogrio raises several types for unreadable files
        raise InputError(f"{path}: cannot read the soil layer ({exc})") from exc
    if field is None:
        raise InputError(
            f"{path}: name the soil class column with {keys.field}; "
            f"fields are {', '.join(c for c in layer.columns if c != 'geometry')}"
        )
    if field not in layer.columns:
        raise InputError(
            f"{path}: field {field!r} not found; fields are "
            f"{', '.join(c for c in layer.columns if c != 'geometry')}"
        )
    if len(layer) == 0:
        raise InputError(f"{path}: the soil layer has no features")
    if layer.crs is None:
        raise InputError(
            f"{path}: the soil layer has no CRS; assign one (ogr2ogr -a_srs EPSG:… out.gpkg "
            f"{path}), or give one class with {keys.one_class}"
        )
    layer_crs = CRS.from_user_input(layer.crs)
    raw_bounds = tuple(layer[layer.geometry.notna() & ~layer.geometry.is_empty].total_bounds)
    layer = layer.to_crs(crs)
    layer = layer[layer.geometry.notna() & ~layer.geometry.is_empty]
    if len(layer) and len(x):
        from ugvplan.io.layers import check_layer_extent

        # the cells must meet the layer: their centroids' box stands for the region
        cells = (float(x.min()), float(y.min()), float(x.max()), float(y.max()))
        check_layer_extent(
            layer.geometry.values,
            str(path),
            "soil",
            cells,
            layer_crs,
            raw_bounds,
            path=path,
            against="the cells",
        )
    points = shapely.points(x, y)
    tree = shapely.STRtree(layer.geometry.values)
    pt_idx, poly_idx = tree.query(points, predicate="intersects")
    # Overlapping polygons: the first feature (lowest row) wins.
    order = np.lexsort((poly_idx, pt_idx))
    pt_idx, poly_idx = pt_idx[order], poly_idx[order]
    first = np.r_[True, pt_idx[1:] != pt_idx[:-1]] if pt_idx.size else np.zeros(0, bool)
    which = np.full(len(x), -1, dtype=np.int64)
    which[pt_idx[first]] = poly_idx[first]
    missing = which < 0
    if missing.any():
        i = int(np.flatnonzero(missing)[0])
        raise InputError(
            f"{path}: {int(missing.sum())} cell centroid(s) are not covered by the soil "
            f"layer (first at x={x[i]:.1f}, y={y[i]:.1f}); extend the layer or give one "
            f"class with {keys.one_class}"
        )
    values = layer[field].to_numpy(dtype=object)[which]
    null = pd.isna(values)
    if null.any():
        raise InputError(
            f"{path}: field {field!r} is empty for {int(null.sum())} cell(s); fill it in"
        )
    values = np.array([str(v) for v in values], dtype=object) if values.size else values
    uniq, inv = np.unique(values.astype(str), return_inverse=True)
    names = [str(u) for u in uniq]
    codes = _validated(table, names, path)
    return np.array([codes[u] for u in names], dtype=np.int16)[inv]


def _from_raster(
    x: np.ndarray,
    y: np.ndarray,
    crs: CRS,
    table: SoilClasses,
    path: Path,
    soil_codes: dict | None,
    keys: SoilKeys,
) -> np.ndarray:
    try:
        with rasterio.open(path) as src:
            band = src.read(1)
            transform = src.transform
            nodata = src.nodata
            src_crs = src.crs
    except rasterio.errors.RasterioIOError as exc:
        raise InputError(f"{path}: cannot read the soil raster ({exc})") from exc
    if src_crs is None:
        raise InputError(
            f"{path}: the soil raster has no CRS; assign one (gdal_edit.py -a_srs EPSG:… "
            f"{path}), or give one class with {keys.one_class}"
        )
    src_crs = CRS.from_user_input(src_crs)
    if src_crs != crs:
        xx, yy = Transformer.from_crs(crs, src_crs, always_xy=True).transform(x, y)
    else:
        xx, yy = x, y
    col, row = ~transform @ (np.asarray(xx), np.asarray(yy))
    col = np.floor(col).astype(np.int64)
    row = np.floor(row).astype(np.int64)
    outside = (col < 0) | (row < 0) | (row >= band.shape[0]) | (col >= band.shape[1])
    if outside.any():
        raise InputError(
            f"{path}: {int(outside.sum())} cell centroid(s) fall outside the soil raster; "
            f"extend it or give one class with {keys.one_class}"
        )
    values = band[row, col]
    if nodata is not None and (values == nodata).any():
        raise InputError(
            f"{path}: {int((values == nodata).sum())} cell centroid(s) fall on soil "
            f"nodata; fill it or give one class with {keys.one_class}"
        )
    if not np.issubdtype(values.dtype, np.integer):
        if not np.all(np.isfinite(values)) or not np.all(values == np.round(values)):
            raise InputError(f"{path}: soil raster values must be integer class codes")
    values = values.astype(np.int64)
    if soil_codes is None:
        soil_codes = dict(enumerate(table.classes))
    uniq, inv = np.unique(values, return_inverse=True)
    lut = np.empty(uniq.size, dtype=np.int16)
    for i, code in enumerate(uniq):
        if int(code) not in soil_codes:
            raise InputError(
                f"{path}: soil code {int(code)} has no class; map it with {keys.codes}"
            )
        name = str(soil_codes[int(code)])
        lut[i] = _validated(table, [name], path)[name]
    return lut[inv]
