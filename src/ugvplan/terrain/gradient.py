"""Cell gradients: the least-squares plane through a cell and its ring-1 neighbours.

Used by the tessellation (slope of the base DEM) and by the travel times (slope of each
perturbed member), so both see the same definition. The speed model takes the side slope
of a link from it (``docs/models/speed.md``, Cell gradient and side slope).
"""

from __future__ import annotations

import math

import numba as nb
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


@nb.njit(cache=True, parallel=True, nogil=True)
def _plane_kernel(x, y, z, nb_ids, gx, gy, valid):  # type: ignore[no-untyped-def]
    n, k = nb_ids.shape
    for i in nb.prange(n):
        s1 = 0.0
        sx = 0.0
        sy = 0.0
        sxx = 0.0
        syy = 0.0
        sxy = 0.0
        sz = 0.0
        sxz = 0.0
        syz = 0.0
        for q in range(k + 1):
            j = np.int64(i)
            if q > 0:
                j = nb_ids[i, q - 1]
            if j < 0 or not math.isfinite(z[j]):
                continue
            dx = x[j] - x[i]
            dy = y[j] - y[i]
            zz = z[j]
            s1 += 1.0
            sx += dx
            sy += dy
            sxx += dx * dx
            syy += dy * dy
            sxy += dx * dy
            sz += zz
            sxz += dx * zz
            syz += dy * zz
        # normal equations of z = a + gx dx + gy dy: [[s1 sx sy] [sx sxx sxy] [sy sxy syy]]
        det = s1 * (sxx * syy - sxy * sxy) - sx * (sx * syy - sxy * sy) + sy * (sx * sxy - sxx * sy)
        scale = max(sxx + syy, 1e-300)
        ok = s1 >= 3 and abs(det / max(s1, 1.0) / (scale * scale)) > 1e-9
        valid[i] = ok
        if not ok:
            gx[i] = 0.0
            gy[i] = 0.0
            continue
        # Cramer's rule for the two slope unknowns
        d_gx = (
            s1 * (sxz * syy - sxy * syz) - sz * (sx * syy - sxy * sy) + sy * (sx * syz - sxz * sy)
        )
        d_gy = (
            s1 * (sxx * syz - sxz * sxy) - sx * (sx * syz - sxz * sy) + sz * (sx * sxy - sxx * sy)
        )
        gx[i] = d_gx / det
        gy[i] = d_gy / det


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
    x = np.ascontiguousarray(x, dtype=np.float64)
    y = np.ascontiguousarray(y, dtype=np.float64)
    z = np.ascontiguousarray(z, dtype=np.float64)
    nb_ids = np.ascontiguousarray(neighbours, dtype=np.int64)
    n = x.size
    gx = np.empty(n)
    gy = np.empty(n)
    valid = np.empty(n, dtype=np.bool_)
    _plane_kernel(x, y, z, nb_ids, gx, gy, valid)
    return gx, gy, valid
