"""Per-cell results as Cloud-Optimized GeoTIFFs at the DEM's grid, for GIS.

Each DEM pixel takes the value of the hexagon containing its centre (the hexagon whose
centroid is nearest: the lattice's Voronoi cells are its hexagons), found by
:func:`ugvplan.terrain.hexgrid.xy_to_axial` on the pixel centres; pixels outside every
cell of the graph are nodata. Float layers are float32 with NaN nodata; integer layers
(the cells' ``status``) are uint8 with 255 nodata. The files are written by GDAL's COG
driver (tiled 512 × 512, DEFLATE, overviews down to one tile: a raster of at most 512
pixels on its shorter side has none) into a temporary name, then renamed.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd
import rasterio

from ugvplan.io.files import atomic_path
from ugvplan.io.raster import Dem
from ugvplan.terrain.hexgrid import xy_to_axial

#: The nodata value of integer (uint8) layers.
UINT8_NODATA = 255

#: The codes of ``status.tif`` (:func:`ugvplan.figures.maps.cell_cost_summary`), also
#: stored as the band's ``STATUS_<code>`` tags.
STATUS_CODES = {
    0: "every crossing maneuver passable in every sample",
    1: "some crossing maneuver impassable in some samples",
    2: "some crossing maneuver never passable",
    3: "no passable crossing maneuver",
    4: "inside a no-go area",
    UINT8_NODATA: "nodata (no cell)",
}

#: Pixel rows mapped to cells at a time (bounds the temporary arrays).
_ROWS_PER_CHUNK = 1024


def pixel_cells(dem: Dem, cells: pd.DataFrame, spacing: float) -> np.ndarray:
    """The cell (row of ``cells``) holding each DEM pixel's centre, -1 outside every cell.

    Parameters
    ----------
    dem : Dem
        The grid (its transform and shape).
    cells : pandas.DataFrame
        The graph's cells (``q, r`` columns; row i is cell i).
    spacing : float
        Centroid spacing of the tessellation, metres.

    Returns
    -------
    ndarray of int32, shape ``dem.shape``
    """
    q = cells["q"].to_numpy(np.int64)
    r = cells["r"].to_numpy(np.int64)
    rows, cols = dem.shape
    out = np.full((rows, cols), -1, dtype=np.int32)
    if len(q) == 0:
        return out
    q0, r0 = q.min(), r.min()
    lookup = np.full((q.max() - q0 + 1, r.max() - r0 + 1), -1, dtype=np.int32)
    lookup[q - q0, r - r0] = np.arange(len(q), dtype=np.int32)
    t = dem.transform
    xs = t.c + t.a * (np.arange(cols) + 0.5)
    for start in range(0, rows, _ROWS_PER_CHUNK):
        stop = min(start + _ROWS_PER_CHUNK, rows)
        ys = t.f + t.e * (np.arange(start, stop) + 0.5)
        pq, pr = xy_to_axial(xs[None, :], ys[:, None], spacing)
        pq, pr = pq - q0, pr - r0
        inside = (pq >= 0) & (pq < lookup.shape[0]) & (pr >= 0) & (pr < lookup.shape[1])
        block = np.full(pq.shape, -1, dtype=np.int32)
        block[inside] = lookup[pq[inside], pr[inside]]
        out[start:stop] = block
    return out


def write_cell_rasters(
    dem: Dem,
    cells: pd.DataFrame,
    values: Mapping[str, npt.ArrayLike],
    folder: str | Path,
    *,
    spacing: float,
) -> list[Path]:
    """Write one Cloud-Optimized GeoTIFF ``<folder>/<name>.tif`` per per-cell array.

    Parameters
    ----------
    dem : Dem
        The grid of the rasters (CRS, transform, shape).
    cells : pandas.DataFrame
        The graph's cells (``q, r``; row i is cell i).
    values : mapping of str to array_like
        Name → one value per cell. Float arrays become float32 with NaN nodata (``inf``,
        impassable, stays ``inf``); integer (or bool) arrays become uint8 with
        :data:`UINT8_NODATA` nodata, and must lie in 0–254. A layer named ``status``
        carries the :data:`STATUS_CODES` as band tags.
    folder : path
        Where the files go.
    spacing : float
        Centroid spacing of the tessellation, metres.

    Returns
    -------
    list of pathlib.Path
        The files written, in the order of ``values``.

    Raises
    ------
    ValueError
        An array with another length than ``cells`` or an integer value outside 0–254.
    ugvplan.errors.OutputError
        The disk is full or the folder cannot be written.
    """
    index = pixel_cells(dem, cells, spacing)
    inside = index >= 0
    where = index[inside]
    rows, cols = dem.shape
    written = []
    for name, raw in values.items():
        v = np.asarray(raw)
        dtype: np.dtype[Any]
        nodata: float
        if v.shape != (len(cells),):
            raise ValueError(f"{name}: {v.shape[0] if v.ndim else 0} values for {len(cells)} cells")
        if v.dtype.kind in "biu":
            if v.size and (v.min() < 0 or v.max() >= UINT8_NODATA):
                raise ValueError(f"{name}: integer values must lie in 0–254")
            dtype, nodata = np.dtype(np.uint8), UINT8_NODATA
            grid = np.full((rows, cols), UINT8_NODATA, dtype=np.uint8)
        else:
            dtype, nodata = np.dtype(np.float32), np.nan
            grid = np.full((rows, cols), np.nan, dtype=np.float32)
        grid[inside] = v.astype(dtype)[where]
        path = Path(folder) / f"{name}.tif"
        with (
            atomic_path(path) as tmp,
            rasterio.open(
                tmp,
                "w",
                driver="COG",
                width=cols,
                height=rows,
                count=1,
                dtype=dtype.name,
                crs=dem.crs.to_wkt(),
                transform=dem.transform,
                nodata=nodata,
                compress="deflate",
            ) as dst,
        ):
            dst.write(grid, 1)
            dst.set_band_description(1, name)
            if name == "status":
                dst.update_tags(1, **{f"STATUS_{k}": text for k, text in STATUS_CODES.items()})
        del grid
        written.append(path)
    return written
