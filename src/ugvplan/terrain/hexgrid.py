"""The hexagonal lattice: axial coordinates, centroids, hexagons and neighbour directions.

Orientation (see ``docs/grid.md``): "flat-top" hexagons, as ArcGIS Pro's *Generate
Tessellation* ``HEXAGON`` shape. The centroid spacing ``s`` (distance between ring-1
neighbours) is twice the apothem, so the hexagon's flat sides face its six ring-1
neighbours, which lie at bearings 0°, 60°, …, 300° (clockwise from grid north). The six
ring-2 ("diagonal") neighbours lie at √3·s, bearings 30°, 90°, …, 330°. Area
= (√3/2)·s² (779.4 m² at s = 30 m, apothem 15 m).

The lattice is global: the cell with axial coordinates ``(q, r)`` has its centroid at

    x = (√3/2)·s·q,      y = s·(r + q/2)

in the DEM's CRS, whatever the region, so two runs with the same CRS and spacing share
their cells.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import shapely

SQRT3 = float(np.sqrt(3.0))

#: Axial offsets (dq, dr) of the 12 neighbour directions, indexed by k, bearing 30°·k.
#: Even k: ring 1 (distance s); odd k: ring 2 (distance √3·s).
DIRECTIONS = np.array(
    [
        (0, 1),  # 0°   ring 1
        (1, 1),  # 30°  ring 2
        (1, 0),  # 60°  ring 1
        (2, -1),  # 90°  ring 2
        (1, -1),  # 120° ring 1
        (1, -2),  # 150° ring 2
        (0, -1),  # 180° ring 1
        (-1, -1),  # 210° ring 2
        (-1, 0),  # 240° ring 1
        (-2, 1),  # 270° ring 2
        (-1, 1),  # 300° ring 1
        (-1, 2),  # 330° ring 2
    ],
    dtype=np.int64,
)

#: Bearing (degrees clockwise from grid north) of direction k.
BEARINGS = 30.0 * np.arange(12)

#: Ring (1 or 2) of direction k.
RINGS = np.where(np.arange(12) % 2 == 0, 1, 2).astype(np.int8)


def circumradius(spacing: float) -> float:
    """Distance from a centroid to a hexagon vertex (= side length) for a spacing."""
    return spacing / SQRT3


def hex_area(spacing: float) -> float:
    """Area of one hexagon, (√3/2)·spacing²."""
    return SQRT3 / 2.0 * spacing**2


def axial_to_xy(
    q: npt.ArrayLike, r: npt.ArrayLike, spacing: float
) -> tuple[np.ndarray, np.ndarray]:
    """Centroid coordinates of axial cells.

    Parameters
    ----------
    q, r : array_like of int
        Axial coordinates.
    spacing : float
        Centroid spacing in metres.

    Returns
    -------
    x, y : ndarray of float64
    """
    q = np.asarray(q, dtype=np.float64)
    r = np.asarray(r, dtype=np.float64)
    return SQRT3 / 2.0 * spacing * q, spacing * (r + q / 2.0)


def xy_to_axial(
    x: npt.ArrayLike, y: npt.ArrayLike, spacing: float
) -> tuple[np.ndarray, np.ndarray]:
    """Axial coordinates of the hexagon containing each point (cube rounding).

    Parameters
    ----------
    x, y : array_like of float
        Map coordinates.
    spacing : float
        Centroid spacing in metres.

    Returns
    -------
    q, r : ndarray of int64
    """
    qf = np.asarray(x, dtype=np.float64) / (SQRT3 / 2.0 * spacing)
    rf = np.asarray(y, dtype=np.float64) / spacing - qf / 2.0
    sf = -qf - rf
    q = np.rint(qf)
    r = np.rint(rf)
    s = np.rint(sf)
    dq = np.abs(q - qf)
    dr = np.abs(r - rf)
    ds = np.abs(s - sf)
    fix_q = (dq > dr) & (dq > ds)
    fix_r = ~fix_q & (dr > ds)
    q = np.where(fix_q, -r - s, q)
    r = np.where(fix_r, -q - s, r)
    return q.astype(np.int64), r.astype(np.int64)


def hexagons(x: np.ndarray, y: np.ndarray, spacing: float) -> np.ndarray:
    """Hexagon polygons around centroids (vectorised).

    Parameters
    ----------
    x, y : ndarray of float
        Centroids.
    spacing : float
        Centroid spacing.

    Returns
    -------
    ndarray of shapely.Polygon
        Counter-clockwise rings, vertices at angles 0°, 60°, …, 300° from the +x axis.
    """
    rad = circumradius(spacing)
    ang = np.deg2rad(np.arange(0, 420, 60))  # 7 points: closed ring
    coords = np.empty((len(x), 7, 2))
    coords[:, :, 0] = np.asarray(x)[:, None] + rad * np.cos(ang)[None, :]
    coords[:, :, 1] = np.asarray(y)[:, None] + rad * np.sin(ang)[None, :]
    coords[:, 6] = coords[:, 0]
    return np.asarray(shapely.polygons(coords))


def candidates_in_bbox(
    xmin: float, ymin: float, xmax: float, ymax: float, spacing: float
) -> tuple[np.ndarray, np.ndarray]:
    """Axial coordinates of every cell whose hexagon lies inside a rectangle.

    The hexagon of a centroid (x, y) spans x ± circumradius and y ± spacing/2, so the
    test on that bounding box is exact.

    Returns
    -------
    q, r : ndarray of int64
        Sorted by q, then r.
    """
    w = SQRT3 / 2.0 * spacing
    rad = circumradius(spacing)
    half = spacing / 2.0
    q_lo = int(np.ceil((xmin + rad) / w)) - 1
    q_hi = int(np.floor((xmax - rad) / w)) + 1
    if q_hi < q_lo:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    q = np.arange(q_lo, q_hi + 1, dtype=np.int64)
    r_lo = np.ceil((ymin + half) / spacing - q / 2.0).astype(np.int64) - 1
    n_r = int(np.ceil((ymax - ymin) / spacing)) + 3
    qq = np.repeat(q, n_r)
    rr = (r_lo[:, None] + np.arange(n_r)[None, :]).ravel()
    x, y = axial_to_xy(qq, rr, spacing)
    inside = hexagons_in_box(x, y, spacing, (xmin, ymin, xmax, ymax))
    return qq[inside], rr[inside]


def hexagons_in_box(
    x: npt.ArrayLike, y: npt.ArrayLike, spacing: float, box: tuple[float, float, float, float]
) -> np.ndarray:
    """Whether the whole hexagon of each centroid lies inside ``box`` (xmin, ymin, xmax,
    ymax), to a relative 1e-9: the rule of :func:`candidates_in_bbox`."""
    xmin, ymin, xmax, ymax = box
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    rad = circumradius(spacing)
    half = spacing / 2.0
    eps = 1e-9 * max(1.0, abs(xmax), abs(ymax))
    inside: np.ndarray = (
        (x - rad >= xmin - eps)
        & (x + rad <= xmax + eps)
        & (y - half >= ymin - eps)
        & (y + half <= ymax + eps)
    )
    return inside


def neighbour_links(q: npt.ArrayLike, r: npt.ArrayLike) -> tuple[np.ndarray, ...]:
    """Every directed link from a cell to each of its 12 neighbours that is also a cell.

    All pairs, unlike the tessellation (:mod:`ugvplan.terrain.grid`), which also drops the ring-2
    links whose two flanking cells are not both kept; for synthetic lattices (tests,
    benchmarks).

    Parameters
    ----------
    q, r : array_like of int
        Axial coordinates of the cells (unique).

    Returns
    -------
    frm, to, k : ndarray of int64
        Tail cell, head cell (row numbers of ``q``) and direction (row of
        :data:`DIRECTIONS`) of each link, by tail cell then direction.
    """
    q = np.asarray(q, dtype=np.int64)
    r = np.asarray(r, dtype=np.int64)
    qmin, rmin = q.min() - 2, r.min() - 2
    lut = np.full((q.max() - qmin + 3, r.max() - rmin + 3), -1, dtype=np.int64)
    lut[q - qmin, r - rmin] = np.arange(q.size)
    dq, dr = DIRECTIONS[:, 0], DIRECTIONS[:, 1]
    to = lut[(q - qmin)[:, None] + dq[None, :], (r - rmin)[:, None] + dr[None, :]]
    has = to >= 0
    frm = np.broadcast_to(np.arange(q.size)[:, None], to.shape)[has]
    k = np.broadcast_to(np.arange(DIRECTIONS.shape[0])[None, :], to.shape)[has]
    return frm, to[has], k
