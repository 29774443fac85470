"""Cell gradients: the least-squares plane through a cell and its ring-1 neighbours.

Used by the tessellation (slope of the base DEM) and by the travel times (slope of each
perturbed member), so both see the same definition.
"""

from __future__ import annotations

import numpy as np


def neighbour_table(
    from_cell: np.ndarray, to_cell: np.ndarray, n_cells: int, width: int = 6
) -> np.ndarray:
    """Table of neighbours per cell from a directed link list.

    Parameters
    ----------
    from_cell, to_cell : ndarray of int
        Directed links (each neighbour pair usually appears in both directions; only the
        ``from_cell → to_cell`` direction is used).
    n_cells : int
        Number of cells.
    width : int
        Columns of the table (6 for ring-1 neighbours on a hexagonal grid).

    Returns
    -------
    ndarray of int64, shape (n_cells, width)
        Neighbour cell ids, -1 where a cell has fewer neighbours.
    """
    from_cell = np.asarray(from_cell, dtype=np.int64)
    to_cell = np.asarray(to_cell, dtype=np.int64)
    order = np.argsort(from_cell, kind="stable")
    f = from_cell[order]
    t = to_cell[order]
    starts = np.searchsorted(f, np.arange(n_cells))
    slot = np.arange(f.size) - starts[f]
    if f.size and slot.max() >= width:
        raise ValueError(f"a cell has more than {width} neighbours")
    table = np.full((n_cells, width), -1, dtype=np.int64)
    table[f, slot] = t
    return table


def plane_gradient(
    x: np.ndarray, y: np.ndarray, z: np.ndarray, neighbours: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gradient (dz/dx, dz/dy) of the least-squares plane through each cell and its neighbours.

    Parameters
    ----------
    x, y, z : ndarray of float, shape (n,)
        Cell centroids and elevations (NaN elevations are left out of the fit).
    neighbours : ndarray of int, shape (n, k)
        Neighbour ids per cell, -1 for none (see :func:`neighbour_table`).

    Returns
    -------
    gx, gy : ndarray of float64
        The plane's gradient; 0 where the fit is not possible.
    valid : ndarray of bool
        True where at least 3 non-collinear points with finite z were available.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    z = np.asarray(z, dtype=np.float64)
    nb = np.asarray(neighbours, dtype=np.int64)
    idx = np.concatenate([np.arange(x.size)[:, None], nb], axis=1)
    present = idx >= 0
    safe = np.where(present, idx, 0)
    dx = x[safe] - x[:, None]
    dy = y[safe] - y[:, None]
    zz = z[safe]
    w = (present & np.isfinite(zz)).astype(np.float64)
    zz = np.where(w > 0, zz, 0.0)
    # Normal equations of z = a + gx*dx + gy*dy, weighted by presence.
    s1 = w.sum(1)
    sx = (w * dx).sum(1)
    sy = (w * dy).sum(1)
    sxx = (w * dx * dx).sum(1)
    syy = (w * dy * dy).sum(1)
    sxy = (w * dx * dy).sum(1)
    sz = (w * zz).sum(1)
    sxz = (w * dx * zz).sum(1)
    syz = (w * dy * zz).sum(1)
    a = np.stack(
        [np.stack([s1, sx, sy], -1), np.stack([sx, sxx, sxy], -1), np.stack([sy, sxy, syy], -1)],
        axis=1,
    )
    b = np.stack([sz, sxz, syz], -1)
    scale = np.maximum(sxx + syy, 1e-300)
    det = np.linalg.det(a) / np.maximum(s1, 1.0) / scale**2
    valid = (s1 >= 3) & (np.abs(det) > 1e-9)
    a_safe = np.where(valid[:, None, None], a, np.eye(3))
    b_safe = np.where(valid[:, None], b, 0.0)
    sol = np.linalg.solve(a_safe, b_safe[..., None])[..., 0]
    gx = np.where(valid, sol[:, 1], 0.0)
    gy = np.where(valid, sol[:, 2], 0.0)
    return gx, gy, valid
