"""Tessellation of a DEM into the hexagonal terrain graph: cells, links and maneuvers.

:func:`tessellate` builds a :class:`TerrainGraph` (everything vectorised, no Python loop
over cells, links or maneuvers); :func:`write_graph` / :func:`read_graph` store it as
``cells.parquet`` (GeoParquet, CRS in the metadata), ``links.parquet``,
``maneuvers.parquet`` and ``cells.gpkg`` (for QGIS). The lattice itself is in
:mod:`ugvplan.terrain.hexgrid`, soil assignment in :mod:`ugvplan.terrain.soilmap`. User
documentation: ``docs/grid.md``.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import geopandas as gpd
import numpy as np
import numpy.typing as npt
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import shapely
from pyproj import CRS
from scipy import ndimage
from shapely.geometry.base import BaseGeometry

from ugvplan.errors import InputError
from ugvplan.io.files import atomic_paths, check_table, read_table
from ugvplan.io.raster import Dem, DemGrid, bilinear, read_dem
from ugvplan.terrain import hexgrid
from ugvplan.terrain.gradient import neighbour_table, plane_gradient
from ugvplan.terrain.soilmap import SoilKeys, assign_soil, is_path_like
from ugvplan.terrain.soils import SoilClasses, load_soil_table

_LOG = logging.getLogger(__name__)

#: Fewest DEM pixel centres inside a hexagon for a roughness figure (else NaN).
MIN_ROUGHNESS_PIXELS = 6

#: Key of the graph parameters in the Parquet schema metadata of ``links.parquet``.
META_KEY = b"ugvplan.terrain.grid"

CELL_FILES = ("cells.parquet", "links.parquet", "maneuvers.parquet", "cells.gpkg")


@dataclass
class TerrainGraph:
    """The hexagonal terrain graph.

    Attributes
    ----------
    cells : geopandas.GeoDataFrame
        One row per cell, row i has ``cell == i``. Columns ``cell, q, r, x, y, z,
        slope_deg, gx, gy, gradient_ok, roughness_m, n_pixels, soil, soil_code,
        geometry``.
    links : pandas.DataFrame
        Directed links, row i has ``link == i``. Columns ``link, from_cell, to_cell``
        (int32), ``length_m``, ``bearing_deg``, ``ring`` (1 or 2), ``flank_a, flank_b``
        (int32: the two cells a ring-2 link passes between, -1 for ring 1); sorted by
        ``from_cell`` then bearing.
    maneuvers : pandas.DataFrame
        Row i has ``maneuver == i``. Columns ``maneuver, in_link, out_link, via_cell``
        (int32), ``turn_deg, turn_signed_deg`` (float32); sorted by ``in_link`` then
        ``turn_signed_deg`` descending (leftmost first).
    crs : pyproj.CRS
        The DEM's projected CRS.
    spacing : float
        Centroid spacing in metres.
    connectivity : int
        6 or 12.
    max_turn_deg : float
        Largest heading change of a maneuver.
    road_classes : list of str
        Names of the road classes (``links.road_class`` indexes them).
    road_surface : str
        Soil class whose traction road links use.
    """

    cells: gpd.GeoDataFrame
    links: pd.DataFrame
    maneuvers: pd.DataFrame
    crs: CRS | None
    spacing: float
    connectivity: int = 12
    max_turn_deg: float = 90.0
    road_classes: list = dataclasses.field(default_factory=list)
    road_surface: str = "G"


# --------------------------------------------------------------------------- region


def _read_region(
    region: str | Path | Sequence[float], crs: CRS
) -> tuple[tuple[float, ...], BaseGeometry | None, str]:
    """Return (bbox, polygon or None) of the region in ``crs``."""
    if isinstance(region, (str, Path)):
        path = Path(region)
        if not path.exists():
            raise InputError(f"{path}: region file not found")
        if path.stat().st_size == 0:
            raise InputError(f"{path}: the region file is empty")
        try:
            layer = gpd.read_file(path)
        except Exception as exc:  # pyogrio raises several types
            raise InputError(f"{path}: cannot read the region ({exc})") from exc
        layer = layer[layer.geometry.notna()] if len(layer) else layer
        if len(layer) == 0:
            raise InputError(f"{path}: the region file has no features")
        if layer.crs is None:
            raise InputError(f"{path}: the region has no CRS; assign one (ogr2ogr -a_srs)")
        layer = layer.to_crs(crs)
        poly = shapely.union_all(layer.geometry.values)
        poly = shapely.make_valid(poly)
        poly = shapely.intersection(poly, shapely.box(*poly.bounds))  # drop stray points
        if poly.is_empty or poly.area <= 0:
            raise InputError(f"{path}: the region holds no polygon area")
        return tuple(poly.bounds), poly, str(path)
    try:
        xmin, ymin, xmax, ymax = (float(v) for v in region)
    except (TypeError, ValueError) as exc:
        raise InputError(
            f"region must be (xmin, ymin, xmax, ymax) or a polygon file, got {region!r}"
        ) from exc
    if not (xmax > xmin and ymax > ymin):
        raise InputError(
            f"bbox {xmin} {ymin} {xmax} {ymax}: need xmin < xmax and ymin < ymax (DEM CRS)"
        )
    return (xmin, ymin, xmax, ymax), None, "bbox"


def region_window(
    dem: Dem | DemGrid, region: str | Path | Sequence[float] | None = None
) -> tuple[tuple[float, float, float, float], BaseGeometry | None]:
    """The part of the DEM that a tessellation of ``region`` covers.

    Parameters
    ----------
    dem : Dem or DemGrid
        Only its grid (bounds, CRS) is read.
    region : None, tuple or str or Path
        As in :func:`tessellate`.

    Returns
    -------
    box : tuple of float
        The region's box clipped to the DEM extent (candidate hexagons lie inside it).
    polygon : shapely geometry or None
        The region's polygon in the DEM CRS (None for a box or the whole DEM).

    Raises
    ------
    InputError
        An unreadable region, or one that does not overlap the DEM.
    """
    dbox = dem.bounds
    bbox: tuple[float, ...]
    if region is None:
        bbox, poly, rname = dbox, None, "the whole DEM"
    else:
        bbox, poly, rname = _read_region(region, dem.crs)
    ix0, iy0 = max(bbox[0], dbox[0]), max(bbox[1], dbox[1])
    ibox = (ix0, iy0, min(bbox[2], dbox[2]), min(bbox[3], dbox[3]))
    overlap = ibox[2] > ibox[0] and ibox[3] > ibox[1]
    if overlap and poly is not None:
        overlap = poly.intersects(shapely.box(*dbox))
    if not overlap:
        raise InputError(
            f"{rname}: the region {tuple(round(v, 1) for v in bbox)} does not overlap the "
            f"DEM {dem.path} (extent {tuple(round(v, 1) for v in dbox)}, {dem.crs.name}); "
            "give it in the DEM's CRS"
        )
    return ibox, poly


# --------------------------------------------------------------------------- kept cells


@dataclass
class _Kept:
    """Which candidate hexagons the tessellation keeps (:func:`_kept_hexagons`)."""

    keep: np.ndarray
    z: np.ndarray
    hexagons: np.ndarray
    n_outside: int
    n_nodata: int
    n_no_z: int


def _kept_hexagons(
    dem: Dem,
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    spacing: float,
    window: Sequence[float],
    poly: BaseGeometry | None = None,
) -> _Kept:
    """The rule that keeps a candidate hexagon (centroids ``x, y``, already inside the
    region's box): inside the region polygon, touching no nodata pixel, with a bilinear
    elevation at its centroid. ``window`` bounds the DEM pixels searched for nodata (it
    must cover the hexagons). The one rule of :func:`tessellate` and :func:`kept_cell`."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    geom = hexgrid.hexagons(x, y, spacing)
    inside = np.ones(x.size, dtype=bool)
    if poly is not None and x.size:
        shapely.prepare(poly)
        inside = shapely.contains(poly, geom)
    idx = np.flatnonzero(inside)
    touched = np.zeros(x.size, dtype=bool)
    if idx.size:
        touched[idx] = _nodata_touched(dem, geom[idx], x[idx], y[idx], window)
    z = np.full(x.size, np.nan)
    z[idx] = bilinear(dem.z, dem.transform, x[idx], y[idx])
    no_z = inside & ~touched & ~np.isfinite(z)
    return _Kept(
        keep=inside & ~touched & ~no_z,
        z=z,
        hexagons=geom,
        n_outside=int((~inside).sum()),
        n_nodata=int(touched.sum()),
        n_no_z=int(no_z.sum()),
    )


def kept_cell(
    dem: Dem,
    x: float,
    y: float,
    spacing: float,
    box: tuple[float, float, float, float],
    poly: BaseGeometry | None = None,
) -> tuple[int, int] | None:
    """Axial ``(q, r)`` of the hexagon containing the point (x, y) if :func:`tessellate`
    keeps it, else None.

    Parameters
    ----------
    dem : Dem
        The DEM the region is tessellated on.
    x, y : float
        The point, in the DEM CRS.
    spacing : float
        Centroid spacing of the tessellation.
    box, poly
        The region (:func:`region_window`).
    """
    q, r = hexgrid.xy_to_axial([float(x)], [float(y)], spacing)
    cx, cy = hexgrid.axial_to_xy(q, r, spacing)
    if not hexgrid.hexagons_in_box(cx, cy, spacing, box)[0]:
        return None
    rad = hexgrid.circumradius(spacing)
    hexagon_box = (cx[0] - rad, cy[0] - spacing / 2, cx[0] + rad, cy[0] + spacing / 2)
    if not _kept_hexagons(dem, cx, cy, spacing, hexagon_box, poly).keep[0]:
        return None
    return int(q[0]), int(r[0])


# --------------------------------------------------------------------------- nodata


def _nodata_touched(
    dem: Dem, poly: np.ndarray, x: np.ndarray, y: np.ndarray, bbox: Sequence[float]
) -> np.ndarray:
    """Whether each hexagon touches (intersects) a nodata pixel of the DEM.

    A hexagon is connected, so if its centroid pixel is valid and it touches nodata it
    touches a nodata pixel adjacent (8-connected) to a valid one: only those boundary
    pixels are tested geometrically.
    """
    t = dem.transform
    rows, cols = dem.shape
    inv = ~t
    c0, r0 = inv @ (bbox[0], bbox[3])
    c1, r1 = inv @ (bbox[2], bbox[1])
    c0 = max(int(np.floor(c0)) - 1, 0)
    r0 = max(int(np.floor(r0)) - 1, 0)
    c1 = min(int(np.ceil(c1)) + 1, cols)
    r1 = min(int(np.ceil(r1)) + 1, rows)
    window = np.isnan(dem.z[r0:r1, c0:c1])
    touched = np.zeros(len(x), dtype=bool)
    if not window.any():
        return touched
    col, row = inv @ (x, y)
    col = np.clip(np.floor(col).astype(np.int64), 0, cols - 1)
    row = np.clip(np.floor(row).astype(np.int64), 0, rows - 1)
    touched |= np.isnan(dem.z[row, col])
    edge = window & ndimage.binary_dilation(~window, structure=np.ones((3, 3), bool))
    er, ec = np.nonzero(edge)
    if er.size == 0:
        return touched
    er = er + r0
    ec = ec + c0
    # affine's hints take (x, y) floats; it maps arrays of them the same way
    px0, py0 = t @ (ec, er)  # type: ignore[operator]
    px1, py1 = t @ (ec + 1, er + 1)  # type: ignore[operator]
    boxes = shapely.box(
        np.minimum(px0, px1), np.minimum(py0, py1), np.maximum(px0, px1), np.maximum(py0, py1)
    )
    keep = np.flatnonzero(~touched)
    tree = shapely.STRtree(poly[keep])
    _, hit = tree.query(boxes, predicate="intersects")
    touched[keep[np.unique(hit)]] = True
    return touched


# --------------------------------------------------------------------------- roughness


def _roughness(
    dem: Dem, cell_index: dict, x: np.ndarray, y: np.ndarray, z: np.ndarray, spacing: float
) -> tuple[np.ndarray, np.ndarray]:
    """RMS of the DEM pixels inside each hexagon about their least-squares plane.

    Pixel centres are assigned to hexagons by axial rounding; the plane fit is done per
    cell from bincount sums (one pass, in row blocks to bound memory).

    Returns
    -------
    roughness : ndarray of float64
        NaN where fewer than :data:`MIN_ROUGHNESS_PIXELS` pixel centres fall inside.
    n_pixels : ndarray of int64
        Pixel centres inside each hexagon.
    """
    n = len(x)
    lut, qmin, rmin = cell_index["lut"], cell_index["qmin"], cell_index["rmin"]
    t = dem.transform
    inv = ~t
    rad = hexgrid.circumradius(spacing)
    xmin, xmax = x.min() - rad, x.max() + rad
    ymin, ymax = y.min() - spacing, y.max() + spacing
    rows, cols = dem.shape
    c0, r0 = inv @ (xmin, ymax)
    c1, r1 = inv @ (xmax, ymin)
    c0, r0 = max(int(np.floor(c0)), 0), max(int(np.floor(r0)), 0)
    c1, r1 = min(int(np.ceil(c1)) + 1, cols), min(int(np.ceil(r1)) + 1, rows)
    sums = np.zeros((10, n))
    cc = np.arange(c0, c1)
    px = t.c + t.a * (cc + 0.5)
    block = max(1, 4_000_000 // max(cc.size, 1))
    for b0 in range(r0, r1, block):
        rr = np.arange(b0, min(b0 + block, r1))
        py = t.f + t.e * (rr + 0.5)
        gx, gy = np.meshgrid(px, py)
        zz = dem.z[b0 : b0 + rr.size, c0:c1]
        q, r = hexgrid.xy_to_axial(gx, gy, spacing)
        qi, ri = q - qmin, r - rmin
        ok = (qi >= 0) & (ri >= 0) & (qi < lut.shape[0]) & (ri < lut.shape[1])
        cid = np.full(q.shape, -1, dtype=np.int64)
        cid[ok] = lut[qi[ok], ri[ok]]
        ok = (cid >= 0) & np.isfinite(zz)
        cid = cid[ok]
        dx = gx[ok] - x[cid]
        dy = gy[ok] - y[cid]
        dz = zz[ok] - z[cid]
        for k, w in enumerate((None, dx, dy, dx * dx, dy * dy, dx * dy, dz, dx * dz, dy * dz)):
            sums[k] += np.bincount(cid, weights=w, minlength=n)
        sums[9] += np.bincount(cid, weights=dz * dz, minlength=n)
    s1, sx, sy, sxx, syy, sxy, sz, sxz, syz, szz = sums
    a = np.stack(
        [np.stack([s1, sx, sy], -1), np.stack([sx, sxx, sxy], -1), np.stack([sy, sxy, syy], -1)],
        axis=1,
    )
    b = np.stack([sz, sxz, syz], -1)
    valid = s1 >= MIN_ROUGHNESS_PIXELS
    a_safe = np.where(valid[:, None, None], a, np.eye(3))
    b_safe = np.where(valid[:, None], b, 0.0)
    beta = np.linalg.solve(a_safe, b_safe[..., None])[..., 0]
    ssr = szz - (beta * b_safe).sum(1)
    rough = np.sqrt(np.maximum(ssr, 0.0) / np.maximum(s1, 1.0))
    rough = np.where(valid, rough, np.nan)
    return rough, s1.astype(np.int64)


# --------------------------------------------------------------------------- graph


def _links(
    q: np.ndarray, r: np.ndarray, connectivity: int, spacing: float
) -> tuple[pd.DataFrame, np.ndarray, np.ndarray, dict[str, Any]]:
    """Directed links to the ring-1 (and ring-2) neighbours, plus the cell lookup.

    A ring-2 link passes between the two ring-1 neighbours it is the sum of (its flanking
    cells, directions k ± 1), along their shared edge: it exists only when both are kept
    cells, so that a one-cell-wide band of left-out cells is a barrier.
    """
    n = q.size
    qmin, rmin = int(q.min()) - 2, int(r.min()) - 2
    lut = np.full((int(q.max()) - qmin + 3, int(r.max()) - rmin + 3), -1, dtype=np.int64)
    lut[q - qmin, r - rmin] = np.arange(n)
    dirs = np.arange(12) if connectivity == 12 else np.arange(0, 12, 2)

    def neighbour(d: np.ndarray) -> np.ndarray:
        dq = hexgrid.DIRECTIONS[d, 0]
        dr = hexgrid.DIRECTIONS[d, 1]
        ids: np.ndarray = lut[(q - qmin)[:, None] + dq[None, :], (r - rmin)[:, None] + dr[None, :]]
        return ids

    to = neighbour(dirs)
    ring2 = dirs % 2 == 1
    flank_a = np.where(ring2[None, :], neighbour((dirs - 1) % 12), -1)
    flank_b = np.where(ring2[None, :], neighbour((dirs + 1) % 12), -1)
    has = (to >= 0) & (~ring2[None, :] | ((flank_a >= 0) & (flank_b >= 0)))
    out_table = np.full((n, 12), -1, dtype=np.int64)
    from_cell = np.broadcast_to(np.arange(n)[:, None], to.shape)[has]
    to_cell = to[has]
    direction = np.broadcast_to(dirs[None, :], to.shape)[has]
    link_ids = np.arange(from_cell.size, dtype=np.int64)
    out_table[from_cell, direction] = link_ids
    ring = hexgrid.RINGS[direction]
    length = np.where(ring == 1, spacing, hexgrid.SQRT3 * spacing)
    links = pd.DataFrame(
        {
            "link": link_ids.astype(np.int32),
            "from_cell": from_cell.astype(np.int32),
            "to_cell": to_cell.astype(np.int32),
            "length_m": length.astype(np.float64),
            "bearing_deg": hexgrid.BEARINGS[direction].astype(np.float32),
            "ring": ring.astype(np.int8),
            "flank_a": flank_a[has].astype(np.int32),
            "flank_b": flank_b[has].astype(np.int32),
        }
    )
    index = {"lut": lut, "qmin": qmin, "rmin": rmin}
    return links, direction, out_table, index


def _maneuvers(
    links: pd.DataFrame,
    direction: np.ndarray,
    out_table: np.ndarray,
    connectivity: int,
    max_turn: float,
) -> pd.DataFrame:
    """(in_link, out_link) pairs through a cell with heading change ≤ ``max_turn``."""
    step = 1 if connectivity == 12 else 2
    # Offsets in direction steps of 30°, clockwise positive; the U-turn (±6) is excluded.
    offsets = np.array(
        [k for k in range(-5, 6) if k % step == 0 and abs(30 * k) <= max_turn + 1e-9]
    )
    # Ascending k = descending turn_signed_deg: the leftmost exit first.
    to_cell = links["to_cell"].to_numpy()
    out_dir = (direction[:, None] + offsets[None, :]) % 12
    out_link = out_table[to_cell[:, None], out_dir]
    has = out_link >= 0
    in_link = np.broadcast_to(links["link"].to_numpy()[:, None], out_link.shape)[has]
    via = np.broadcast_to(to_cell[:, None], out_link.shape)[has]
    turn = np.broadcast_to(offsets[None, :], out_link.shape)[has]
    return pd.DataFrame(
        {
            "maneuver": np.arange(in_link.size, dtype=np.int32),
            "in_link": in_link.astype(np.int32),
            "out_link": out_link[has].astype(np.int32),
            "via_cell": via.astype(np.int32),
            "turn_deg": np.abs(30.0 * turn).astype(np.float32),
            "turn_signed_deg": (-30.0 * turn + 0.0).astype(np.float32),
        }
    )


def tessellate(
    dem: str | Path,
    region: str | Path | Sequence[float] | None = None,
    spacing: float = 30.0,
    connectivity: int = 12,
    max_turn_deg: float = 90.0,
    soil: str | Path | None = None,
    soil_field: str | None = None,
    soil_table: SoilClasses | None = None,
    soil_codes: dict | None = None,
    no_go: BaseGeometry | None = None,
    roads: gpd.GeoDataFrame | None = None,
    road_tolerance_m: float | None = None,
    road_surface: str = "G",
    log: logging.Logger | None = None,
    soil_keys: SoilKeys | None = None,
) -> TerrainGraph:
    """Tessellate a DEM region into a hexagonal terrain graph.

    Parameters
    ----------
    dem : str or Path
        GeoTIFF DEM in a projected CRS in metres (see :func:`ugvplan.io.raster.read_dem`).
    region : None, tuple or str or Path
        ``None``: the whole DEM; ``(xmin, ymin, xmax, ymax)`` in the DEM CRS; or a polygon
        file (GPKG/GeoJSON), reprojected to the DEM CRS. A cell is kept only if its
        whole hexagon is inside the region and the DEM extent and touches no nodata.
    spacing : float
        Centroid spacing in metres (30 m: the thesis' 779.4 m² hexagons). Must be at
        least half the DEM pixel size.
    connectivity : {12, 6}
        Ring-1 neighbours only (6) or also the ring-2 "diagonal" ones (12).
    max_turn_deg : float
        Largest heading change of a maneuver, in [0, 180); U-turns are never maneuvers.
    soil : str or Path, optional
        ``None`` → ``"ML"`` everywhere; a class id (``"SF"``) or USCS group everywhere;
        a polygon file (class column ``soil_field``) or a raster of integer codes
        (mapped by ``soil_codes``). See :func:`ugvplan.terrain.soilmap.assign_soil`.
    soil_field : str, optional
        Class column of a soil polygon layer.
    soil_table : SoilClasses or SoilTable, optional
        Valid classes (only the classes and aliases are read); default
        :func:`ugvplan.terrain.soils.load_soil_table` ().
    soil_codes : dict of int to str, optional
        Raster code → class. Default: code i is ``soil_table.classes[i]``.
    no_go : shapely geometry, optional
        No-go areas in the DEM CRS (:func:`ugvplan.terrain.areas.load_no_go`): a cell whose
        hexagon's interior meets them and a link whose segment crosses them are
        impassable (columns ``no_go`` of the cells and the links).
    roads : geopandas.GeoDataFrame, optional
        Roads and trails (:func:`ugvplan.terrain.roads.load_roads`): a link that follows one gets
        its class speed (``road_speed_mps``, NaN off-road) and class (``road_class``, -1).
    road_tolerance_m : float, optional
        How far from a road a link may run and still follow it (default half the
        spacing).
    road_surface : str
        Soil class whose traction road links use (recorded with the graph).
    log : logging.Logger, optional
        Where the counts (kept and left-out cells, links, maneuvers) are logged.
    soil_keys : SoilKeys, optional
        How soil messages name the settings (:class:`ugvplan.terrain.soilmap.SoilKeys`:
        the command-line flags by default, a region's keys in a workflow run).

    Returns
    -------
    TerrainGraph

    Raises
    ------
    InputError
        Unreadable/empty DEM or region, missing or geographic CRS, region not
        overlapping the DEM, spacing below half the DEM resolution, fewer than 2 cells,
        bad connectivity/turn limit, unknown soil class.
    """
    log = log or _LOG
    t_start = time.perf_counter()
    path = Path(dem)
    if path.exists() and path.is_file() and path.stat().st_size == 0:
        raise InputError(f"{path}: the DEM file is empty")
    if connectivity not in (6, 12):
        raise InputError(f"connectivity must be 6 or 12, got {connectivity!r}")
    try:
        spacing = float(spacing)
        max_turn_deg = float(max_turn_deg)
    except (TypeError, ValueError) as exc:
        raise InputError(f"spacing and max turn must be numbers ({exc})") from exc
    if not (0.0 <= max_turn_deg < 180.0):
        raise InputError(f"max turn must be in [0, 180) degrees, got {max_turn_deg}")
    d = read_dem(path)
    res = max(d.res)
    if not (np.isfinite(spacing) and spacing >= 0.5 * res):
        raise InputError(
            f"{path}: spacing {spacing} m is smaller than half the DEM resolution "
            f"({res:g} m); use --spacing {0.5 * res:g} or more"
        )
    table = soil_table if soil_table is not None else load_soil_table()
    if soil is not None and not is_path_like(soil):
        table.code(str(soil))  # fail fast on an unknown class, before any work
    ibox, poly = region_window(d, region)
    q, r = hexgrid.candidates_in_bbox(*ibox, spacing)
    n_candidates = q.size
    x, y = hexgrid.axial_to_xy(q, r, spacing)
    kept = _kept_hexagons(d, x, y, spacing, ibox, poly)
    keep = kept.keep
    q, r, x, y, z, geom = q[keep], r[keep], x[keep], y[keep], kept.z[keep], kept.hexagons[keep]
    n = q.size
    log.info(
        "tessellate %s: %d candidate hexagons in the region box; left out %d outside the "
        "region polygon, %d touching DEM nodata, %d without a bilinear elevation; kept %d",
        path,
        n_candidates,
        kept.n_outside,
        kept.n_nodata,
        kept.n_no_z,
        n,
    )
    if n < 2:
        raise InputError(
            f"{path}: the region {tuple(round(v, 1) for v in ibox)} leaves {n} cell(s) at "
            f"spacing {spacing:g} m (need at least 2); enlarge the region or reduce the spacing"
        )

    links, direction, out_table, index = _links(q, r, connectivity, spacing)
    ring1 = links["ring"].to_numpy() == 1
    nb = neighbour_table(
        links["from_cell"].to_numpy()[ring1], links["to_cell"].to_numpy()[ring1], n, 6
    )
    gx, gy, gok = plane_gradient(x, y, z, nb)
    rough, npix = _roughness(d, index, x, y, z, spacing)
    codes = assign_soil(x, y, d.crs, table, soil, soil_field, soil_codes, soil_keys)
    maneuvers = _maneuvers(links, direction, out_table, connectivity, max_turn_deg)
    cell_no_go, road_classes = _areas_and_roads(
        links, x, y, geom, no_go, roads, road_tolerance_m or spacing / 2, table, road_surface, log
    )

    cells = gpd.GeoDataFrame(
        {
            "cell": np.arange(n, dtype=np.int64),
            "q": q,
            "r": r,
            "x": x,
            "y": y,
            "z": z,
            "slope_deg": np.degrees(np.arctan(np.hypot(gx, gy))),
            "gx": gx,
            "gy": gy,
            "gradient_ok": gok,
            "roughness_m": rough,
            "n_pixels": npix,
            "soil": np.asarray(table.classes, dtype=object)[codes],
            "soil_code": codes.astype(np.int16),
            "no_go": cell_no_go,
        },
        geometry=geom,
        crs=d.crs,
    )
    log.info(
        "tessellate %s: %d cells, %d links, %d maneuvers (spacing %g m, %d-connected, "
        "max turn %g°) in %.1f s",
        path,
        n,
        len(links),
        len(maneuvers),
        spacing,
        connectivity,
        max_turn_deg,
        time.perf_counter() - t_start,
    )
    return TerrainGraph(
        cells=cells,
        links=links,
        maneuvers=maneuvers,
        crs=d.crs,
        spacing=spacing,
        connectivity=connectivity,
        max_turn_deg=max_turn_deg,
        road_classes=road_classes,
        road_surface=road_surface,
    )


def _areas_and_roads(
    links: pd.DataFrame,
    x: np.ndarray,
    y: np.ndarray,
    hexagons: np.ndarray,
    no_go: BaseGeometry | None,
    roads: gpd.GeoDataFrame | None,
    tolerance: float,
    table: SoilClasses,
    surface: str,
    log: logging.Logger,
) -> tuple[np.ndarray, list[str]]:
    """Mark the cells and links of no-go areas and the links that follow roads (in place
    on ``links``: columns ``no_go``, ``road_speed_mps``, ``road_class``); returns the
    cells' no-go mask and the road class names."""
    from ugvplan.terrain.areas import cells_in_areas, links_crossing
    from ugvplan.terrain.roads import road_class_names, road_links

    lf = links["from_cell"].to_numpy()
    lt = links["to_cell"].to_numpy()
    cell_no_go = np.zeros(x.size, dtype=bool)
    link_no_go = np.zeros(lf.size, dtype=bool)
    if no_go is not None and not no_go.is_empty:
        cell_no_go = cells_in_areas(hexagons, no_go)
        link_no_go = links_crossing(x[lf], y[lf], x[lt], y[lt], no_go)
        link_no_go |= cell_no_go[lf] | cell_no_go[lt]
        log.info(
            "no-go areas: %d cells and %d links impassable", cell_no_go.sum(), link_no_go.sum()
        )
    speed = np.full(lf.size, np.nan, dtype=np.float32)
    cls = np.full(lf.size, -1, dtype=np.int16)
    names: list[str] = []
    if roads is not None and len(roads):
        table.code(surface)  # an unknown road surface class fails here, named
        v, c = road_links(x, y, lf, lt, roads, tolerance)
        speed, cls = v.astype(np.float32), c.astype(np.int16)
        names = road_class_names(roads)
        log.info(
            "roads: %d links follow a road (tolerance %g m)", np.isfinite(speed).sum(), tolerance
        )
    links["no_go"] = link_no_go
    links["road_speed_mps"] = speed
    links["road_class"] = cls
    return cell_no_go, names


def lattice_graph(
    q: np.ndarray,
    r: np.ndarray,
    spacing: float = 30.0,
    connectivity: int = 12,
    max_turn_deg: float = 90.0,
    soil: str | np.ndarray = "ML",
    crs: Any = None,
) -> TerrainGraph:
    """The terrain graph of given lattice cells, without a DEM (synthetic terrains, tests).

    The links and maneuvers are built exactly as by :func:`tessellate`; the cells get
    ``cell, q, r, x, y, soil`` only (elevations come from the caller's members).

    Parameters
    ----------
    q, r : ndarray of int
        Axial coordinates of the cells (unique).
    spacing, connectivity, max_turn_deg
        As in :func:`tessellate`.
    soil : str or ndarray of str
        One class for every cell, or one per cell.
    crs : optional
        CRS to record (default none).
    """
    q = np.asarray(q, dtype=np.int64)
    r = np.asarray(r, dtype=np.int64)
    x, y = hexgrid.axial_to_xy(q, r, spacing)
    links, direction, out_table, _ = _links(q, r, connectivity, spacing)
    maneuvers = _maneuvers(links, direction, out_table, connectivity, max_turn_deg)
    cells = pd.DataFrame(
        {
            "cell": np.arange(q.size, dtype=np.int64),
            "q": q,
            "r": r,
            "x": x,
            "y": y,
            "soil": np.broadcast_to(np.asarray(soil, dtype=object), q.shape).copy(),
        }
    )
    return TerrainGraph(
        cells=cells,
        links=links,
        maneuvers=maneuvers,
        crs=CRS.from_user_input(crs) if crs is not None else None,
        spacing=float(spacing),
        connectivity=connectivity,
        max_turn_deg=max_turn_deg,
    )


def square_lattice(side_m: float, spacing: float = 30.0) -> tuple[np.ndarray, np.ndarray]:
    """Axial coordinates of the cells whose hexagons fit in a ``side_m`` square at the
    origin (for :func:`lattice_graph`)."""
    return hexgrid.candidates_in_bbox(0.0, 0.0, side_m, side_m, spacing)


# --------------------------------------------------------------------------- I/O


def write_graph(graph: TerrainGraph, outdir: str | Path) -> None:
    """Write the graph to ``outdir`` atomically.

    Writes ``cells.parquet`` (GeoParquet with the CRS), ``links.parquet`` (the graph
    parameters in its schema metadata under ``ugvplan.terrain.grid``), ``maneuvers.parquet`` and
    ``cells.gpkg`` (layer ``cells``, for QGIS). Every file is first written under a
    temporary name in ``outdir`` and renamed only when all are complete
    (:func:`ugvplan.io.files.atomic_paths`), so a failed run leaves no partial file
    behind.
    """
    outdir = Path(outdir)
    meta = {
        "spacing": graph.spacing,
        "connectivity": graph.connectivity,
        "max_turn_deg": graph.max_turn_deg,
        "road_classes": list(graph.road_classes),
        "road_surface": graph.road_surface,
    }
    with atomic_paths([outdir / name for name in CELL_FILES]) as paths:
        tmp = dict(zip(CELL_FILES, paths, strict=True))
        graph.cells.to_parquet(tmp["cells.parquet"], index=False)
        table = pa.Table.from_pandas(graph.links, preserve_index=False)
        schema_meta = dict(table.schema.metadata or {})
        schema_meta[META_KEY] = json.dumps(meta).encode()
        pq.write_table(table.replace_schema_metadata(schema_meta), tmp["links.parquet"])
        pq.write_table(
            pa.Table.from_pandas(graph.maneuvers, preserve_index=False),
            tmp["maneuvers.parquet"],
        )
        graph.cells.to_file(tmp["cells.gpkg"], driver="GPKG", layer="cells", engine="pyogrio")


def read_graph(
    outdir: str | Path,
    geometry: bool = True,
    columns: dict[str, list[str]] | None = None,
) -> TerrainGraph:
    """Read a graph written by :func:`write_graph`.

    ``geometry=False`` reads the cells as a plain table without their hexagons (what the
    speed kernel needs; much less memory on large regions). ``columns`` maps ``cells``,
    ``links`` or ``maneuvers`` to the columns to read (default all).

    Raises
    ------
    InputError
        A file is missing or unreadable.
    """
    outdir = Path(outdir)
    cells, links, maneuvers = (outdir / name for name in CELL_FILES[:3])
    return read_graph_files(cells, links, maneuvers, geometry, columns)


def read_graph_files(
    cells_path: str | Path,
    links_path: str | Path,
    maneuvers_path: str | Path,
    geometry: bool = True,
    columns: Mapping[str, list[str] | None] | None = None,
) -> TerrainGraph:
    """:func:`read_graph` from the three tables' paths (e.g. a rule's inputs).

    Optional link and maneuver columns (``road_speed_mps`` of a graph without roads) that
    a file lacks are left out.
    """
    paths = {
        "cells": Path(cells_path),
        "links": Path(links_path),
        "maneuvers": Path(maneuvers_path),
    }
    for path in paths.values():
        if not path.exists():
            raise InputError(f"{path}: not found; run `ugvplan tessellate` first")
    columns = columns or {}
    where = paths["cells"].parent
    # every table is a readable Parquet file with the columns asked for (optional link
    # and maneuver columns aside), before anything is read
    files = {}
    for key, path in paths.items():
        wanted = columns.get(key) or []
        needed = wanted if key == "cells" else [c for c in wanted if c in GRAPH_CORE[key]]
        with check_table(path, needed) as pf:
            files[key] = (pf.schema_arrow.names, pf.schema_arrow.metadata or {})
    try:
        if geometry:
            cells = gpd.read_parquet(paths["cells"], columns=columns.get("cells"))
            crs = cells.crs
        else:
            cols = columns.get("cells")
            if cols is None:
                cols = [c for c in files["cells"][0] if c != "geometry"]
            cells = read_table(paths["cells"], cols)
            crs = _geoparquet_crs(files["cells"][1])
        links = read_table(paths["links"], _present(files["links"][0], columns.get("links")))
        maneuvers = read_table(
            paths["maneuvers"], _present(files["maneuvers"][0], columns.get("maneuvers"))
        )
        raw = files["links"][1].get(META_KEY)
    except (OSError, ValueError, pa.ArrowException) as exc:
        raise InputError(f"{where}: cannot read the graph ({exc})") from exc
    check_companions(cells, links, maneuvers, paths)
    if raw is not None:
        meta = json.loads(raw)
    else:
        ring1 = links.loc[links["ring"] == 1, "length_m"]
        meta = {
            "spacing": float(ring1.min()) if len(ring1) else float("nan"),
            "connectivity": 12 if (links["ring"] == 2).any() else 6,
            "max_turn_deg": float(maneuvers["turn_deg"].max()),
        }
    if crs is None:
        raise InputError(f"{paths['cells']}: the GeoParquet has no CRS")
    return TerrainGraph(
        cells=cells,
        links=links,
        maneuvers=maneuvers,
        crs=CRS.from_user_input(crs),
        spacing=float(meta["spacing"]),
        connectivity=int(meta["connectivity"]),
        max_turn_deg=float(meta["max_turn_deg"]),
        road_classes=list(meta.get("road_classes", [])),
        road_surface=str(meta.get("road_surface", "G")),
    )


def lattice_spacing(cells: pd.DataFrame) -> float:
    """The centroid spacing of a cells table, from its axial coordinates and centroids."""
    q = cells["q"].to_numpy(np.float64)
    r = cells["r"].to_numpy(np.float64)
    y = cells["y"].to_numpy(np.float64)
    k = r + q / 2.0
    i = int(np.argmax(np.abs(k)))
    if k[i] == 0:
        raise InputError("cells: cannot infer the spacing from a single lattice row")
    return float(y[i] / k[i])


def _present(names: list[str], columns: list[str] | None) -> list[str] | None:
    """The requested columns that the file has (optional ones may be absent)."""
    if columns is None:
        return None
    return [c for c in columns if c in set(names)]


#: The columns of the graph's tables that every graph has (the others, such as
#: ``road_speed_mps``, a graph without roads may lack).
GRAPH_CORE = {
    "cells": ("cell", "q", "r", "x", "y"),
    "links": ("link", "from_cell", "to_cell", "length_m", "ring", "flank_a", "flank_b"),
    "maneuvers": ("maneuver", "in_link", "out_link", "via_cell", "turn_deg"),
}


def check_companions(
    cells: pd.DataFrame,
    links: pd.DataFrame,
    maneuvers: pd.DataFrame,
    paths: Mapping[str, Path],
) -> None:
    """Check that the graph's three tables belong together: ids are row numbers, and the
    cells and links that links and maneuvers refer to exist (of the columns read).

    Raises
    ------
    InputError
        Naming the file, what is wrong, and the fix (the tables come from different
        runs, or one was cut short: delete the grid folder and re-run the workflow).
    """
    fix = f"delete {paths['cells'].parent} and re-run the workflow"
    for key, table, id_col in (
        ("cells", cells, "cell"),
        ("links", links, "link"),
        ("maneuvers", maneuvers, "maneuver"),
    ):
        if id_col in table.columns:
            ids = table[id_col].to_numpy()
            bad = np.flatnonzero(ids != np.arange(ids.size))
            if bad.size:
                i = int(bad[0])
                raise InputError(
                    f"{paths[key]}: row {i:,} has {id_col} {int(ids[i]):,}; the ids must be "
                    f"the row numbers; {fix}"
                )
    refs = (
        (links, ("from_cell", "to_cell"), "links", "cells", len(cells), "cell"),
        (maneuvers, ("in_link", "out_link"), "maneuvers", "links", len(links), "link"),
        (maneuvers, ("via_cell",), "maneuvers", "cells", len(cells), "cell"),
    )
    for table, cols, key, other, n, what in refs:
        for col in cols:
            if col not in table.columns or not len(table):
                continue
            v = table[col].to_numpy()
            lo, hi = int(v.min()), int(v.max())
            if lo < 0 or hi >= n:
                bad_id = hi if hi >= n else lo
                raise InputError(
                    f"{paths[other]}: {n:,} {other}, but {paths[key].name} refers to {what} "
                    f"{bad_id:,} ({col}); {fix}"
                )


def _geoparquet_crs(meta: dict) -> Any:
    """The CRS (PROJJSON) of a GeoParquet's primary geometry from its schema metadata."""
    if b"geo" not in meta:
        return None
    geo = json.loads(meta[b"geo"])
    return geo["columns"][geo["primary_column"]].get("crs")


def locate_cell(graph_or_cells: TerrainGraph | pd.DataFrame, x: float, y: float) -> int:
    """Id of the cell whose hexagon contains the point (x, y) in the DEM CRS.

    The lattice gives the hexagon containing the point (axial rounding); the point is
    inside the region when the tessellation kept that hexagon.

    Parameters
    ----------
    graph_or_cells : TerrainGraph or DataFrame
        The graph or its cells table (columns ``cell, q, r, y``).
    x, y : float
        Map coordinates.

    Raises
    ------
    InputError
        The point is not finite (coordinates that did not transform, such as lon/lat
        that are not), or is outside the tessellated cells.
    """
    if not (np.isfinite(x) and np.isfinite(y)):
        where = "the DEM CRS"
        if isinstance(graph_or_cells, TerrainGraph) and graph_or_cells.crs is not None:
            where += f" {graph_or_cells.crs.to_string()}"
        raise InputError(
            f"point ({x}, {y}) is not a finite point in {where}: its coordinates did not "
            f"transform (given as longitude, latitude when they are not?); give x, y in "
            f"{where}"
        )
    if isinstance(graph_or_cells, TerrainGraph):
        cells, spacing = graph_or_cells.cells, graph_or_cells.spacing
    else:
        cells, spacing = graph_or_cells, lattice_spacing(graph_or_cells)
    q, r = hexgrid.xy_to_axial([float(x)], [float(y)], spacing)
    hit = np.flatnonzero((cells["q"].to_numpy() == q[0]) & (cells["r"].to_numpy() == r[0]))
    if hit.size == 0:
        cx, cy = cells["x"].to_numpy(), cells["y"].to_numpy()
        raise InputError(
            f"point ({x:.1f}, {y:.1f}) is outside the tessellated region (cells cover "
            f"x {cx.min():.1f}..{cx.max():.1f}, y {cy.min():.1f}..{cy.max():.1f}, or it falls "
            "in a left-out cell); pick a point inside"
        )
    return int(cells["cell"].to_numpy()[hit[0]])
