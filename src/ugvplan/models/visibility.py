"""Line of sight: how many observers see each target, and full-raster viewsheds.

The kernel is an exact R3 line of sight (Franklin & Ray 1994) in numba, targets in
parallel (``prange``):

* The sight line runs from the observer's eye (ground + observer height) to the target's
  top (ground + target height, the vehicle: HMMWV 1.83 m by default), in 3-D.
* It is stepped along its major axis one DEM column (or row) at a time; at each column
  crossed the terrain is interpolated linearly between the two cells that straddle the
  line, and the target is hidden as soon as one such terrain point is strictly above the
  line (the walk stops at the first blocker). The observer's and the target's own cells
  are not tested.
* Earth curvature and refraction follow GDAL's convention: every elevation at horizontal
  distance ``d`` from the observer is lowered by ``cc * d**2 / D_earth`` with
  ``cc = 1 - 1/7 = 0.85714`` and ``D_earth = 2 * 6378137 m`` (the WGS 84 diameter);
  ``curvature=False`` turns it off.
* **Range and sector per observer**: a target farther than the observer's
  ``max_range_m`` (capped by the global ``max_range_m``; ``inf`` = unlimited), or whose
  bearing from the observer (clockwise from grid north, +y) lies outside
  ``azimuth_deg ± fov_deg / 2`` (boundaries included; ``fov_deg = 360`` = all round), is
  not seen by it. Both are tested before the line of sight, so a narrow sector is cheap.
* **Detection** (:func:`exposure`): an observer with a line of sight detects the target
  with probability ``d_o`` from :class:`ugvplan.models.detection.Detection` (1 by default, or
  falling with distance), independently of the others; per target the kernel returns
  the number seeing, ``1 - prod (1 - d_o)`` (at least one detects) and ``sum d_o`` (the
  expected number detecting).
* :func:`viewshed` (the full raster, for checking against GIS tools) uses Franklin &
  Ray's R2 by default (rays to the border cells only, same stepping and interpolation;
  a cell on which the rays passing it disagree, or lies within 0.1 m of a ray's horizon,
  is re-decided by the exact R3), which
  agrees with R3 on ≥ 99 % of cells at a fraction of the cost; ``method="r3"`` gives
  the exact answer for every cell.
* **Nodata on the path is ignored**: a NaN terrain value (or an interpolation touching
  one) never blocks; the sight line passes over holes. Targets on nodata are not visible.
* **Ground elevations** of observers and targets are bilinear in ``z`` at their exact
  position (equal to the cell value at a cell centre), falling back to the containing
  cell's value where a neighbour is nodata. ``z`` may be a perturbed member, so the error
  moves observers and targets too.

Reference of the model: ``docs/models/visibility.md``.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence

import numba as nb
import numpy as np
import numpy.typing as npt
import pandas as pd
from affine import Affine

from ugvplan.errors import InputError
from ugvplan.io.raster import Dem, bilinear
from ugvplan.models.dem_error import STREAM_OBSERVERS, MemberSettings
from ugvplan.models.detection import Detection
from ugvplan.models.observers import Candidates, member_observers, observer_ground, with_geometry

log = logging.getLogger(__name__)

GDAL_CURVATURE_COEFF = 1.0 - 1.0 / 7.0
EARTH_DIAMETER_M = 2.0 * 6378137.0
#: Height of the target seen by observers when none is given: the overall height of the
#: default vehicle (``height_m`` of ``config/vehicles/hmmwv.yaml``; a test holds them equal).
HMMWV_HEIGHT_M = 1.83

#: R2 cells whose top is within this many metres of a ray's horizon are re-decided by R3.
_R2_MARGIN_M = 0.1


#: Side, in DEM pixels, of the tiles whose highest elevation lets a line of sight skip a
#: stretch of its ray at once (:func:`tile_max`, :func:`_los`).
TILE = 8
#: A stretch of fewer samples than this is walked sample by sample.
_MIN_STRETCH = 4


@nb.njit(cache=True)
def tile_max(z):  # type: ignore[no-untyped-def]
    """The highest elevation of each :data:`TILE` × :data:`TILE` tile of ``z`` (NaN for a
    tile with a nodata pixel): the bound :func:`_los` tests stretches of a ray against."""
    nrows, ncols = z.shape
    out = np.full(((nrows + TILE - 1) // TILE, (ncols + TILE - 1) // TILE), -np.inf)
    for r in range(nrows):
        for c in range(ncols):
            v = z[r, c]
            i = r // TILE
            j = c // TILE
            if not (v == v):
                out[i, j] = np.nan
            elif v > out[i, j]:  # False once the tile is NaN: it stays NaN
                out[i, j] = v
    return out


@nb.njit(cache=True, inline="always")
def _stretch_clear(zmax, n_minor, ta, tb, na, nb_, tile, zo, s, kd2):  # type: ignore[no-untyped-def]
    """True if no sample of a stretch of a ray can rise above the line of sight.

    In :func:`_walk`'s axes (``zmax[minor tile, major tile]``): the stretch runs in major
    tile ``tile``, from minor coordinate ``na`` at line fraction ``ta`` to ``nb_`` at
    ``tb``; its samples read the pixels between ``floor(min(na, nb_))`` and
    ``floor(max(na, nb_)) + 1``. The ground under them is at most the highest elevation
    of the tiles holding those pixels, the line (``zo + t (s + kd2 t)``, convex in t) at
    least its minimum over [ta, tb]. Clear only with a margin (1 µm plus 1e-9 of the
    height) far above the rounding of either side, so that a stretch declared clear is
    one in which every sample's own test passes; a nodata tile is never clear.
    """
    lo = min(max(int(np.floor(min(na, nb_))), 0), n_minor - 1)
    hi = min(max(int(np.floor(max(na, nb_))) + 1, 0), n_minor - 1)
    top = -np.inf
    for i in range(lo // TILE, hi // TILE + 1):
        v = zmax[i, tile]
        if not (v <= top):  # NaN, or higher
            top = v
    t0 = min(ta, tb)
    t1 = max(ta, tb)
    line = min(zo + t0 * (s + kd2 * t0), zo + t1 * (s + kd2 * t1))
    if kd2 > 0.0:
        tv = -s / (2.0 * kd2)
        if t0 < tv < t1:
            line = zo + tv * (s + kd2 * tv)
    return top < line - (1e-6 + 1e-9 * abs(line))


@nb.njit(cache=True, inline="always")
def _ground_at(zm, minor, major):  # type: ignore[no-untyped-def]
    """The ground a sight line meets at pixel column ``major`` of ``zm[minor, major]``
    (the DEM, or its transpose for a line that runs more along the rows), at minor
    coordinate ``minor``: linear between the two pixels that straddle it, clamped to the
    first or last one at the raster's edge."""
    n_minor = zm.shape[0]
    r0 = int(np.floor(minor))
    if r0 < 0:
        return zm[0, major]
    if r0 >= n_minor - 1:
        return zm[n_minor - 1, major]
    f = minor - r0
    return zm[r0, major] + f * (zm[r0 + 1, major] - zm[r0, major])


@nb.njit(cache=True, inline="always")
def _stretch_seen(zm, zmaxm, c, step, m, om, on, zo, inv, slope, s, kd2):  # type: ignore[no-untyped-def]
    """False if one of the ``m`` samples at major pixel columns ``c, c + step, …`` (one
    tile's worth) rises above the line; passed over at once when its tiles lie below it
    (:func:`_stretch_clear`)."""
    if m >= _MIN_STRETCH:
        c_end = c + step * (m - 1)
        if _stretch_clear(
            zmaxm, zm.shape[0], (c - om) * inv, (c_end - om) * inv, on + (c - om) * slope,
            on + (c_end - om) * slope, c // TILE, zo, s, kd2,
        ):  # fmt: skip
            return True
    for _ in range(m):
        t = (c - om) * inv
        if _ground_at(zm, on + (c - om) * slope, c) > zo + t * (s + kd2 * t):
            return False
        c += step
    return True


@nb.njit(cache=True, inline="always")
def _walk(zm, zmaxm, om, on, zo, d, tm, slope, s, kd2):  # type: ignore[no-untyped-def]
    """:func:`_los`'s walk along the ray's major axis, in the axes ``zm[minor, major]``
    (the DEM itself for a ray that runs more along the columns than the rows, its
    transpose otherwise; ``zmaxm`` the same of :func:`tile_max`): ``om, on`` the eye's
    major and minor pixel coordinates, ``tm`` the target's major one, ``d`` = ``tm - om``
    (non-zero), ``slope`` the minor change per major step. False at the first sample
    above the line ``zo + t (s + kd2 t)`` found.

    The samples are taken a tile at a time from both ends in turn, the target's end
    first: a target is most often hidden by the ground near it or near the eye, and the
    walk stops at the first blocker it meets."""
    inv = 1.0 / d
    if d > 0:
        front = int(np.floor(om)) + 1
        back = int(np.ceil(tm)) - 1
        step = 1
    else:
        front = int(np.ceil(om)) - 1
        back = int(np.floor(tm)) + 1
        step = -1
    n = (back - front) * step + 1
    from_back = True
    while n > 0:
        if from_back:  # towards the eye, to the edge of the back sample's tile
            edge = (back // TILE) * TILE if step > 0 else (back // TILE) * TILE + TILE - 1
            m = min(n, (back - edge) * step + 1)
            if not _stretch_seen(zm, zmaxm, back, -step, m, om, on, zo, inv, slope, s, kd2):
                return False
            back -= step * m
        else:  # towards the target, to the edge of the front sample's tile
            edge = (front // TILE) * TILE + TILE - 1 if step > 0 else (front // TILE) * TILE
            m = min(n, (edge - front) * step + 1)
            if not _stretch_seen(zm, zmaxm, front, step, m, om, on, zo, inv, slope, s, kd2):
                return False
            front += step * m
        n -= m
        from_back = not from_back
    return True


@nb.njit(cache=True, inline="always")
def _los(z, zmax, oc, orow, zo, tc, tr, ztop, rx, ry, k):  # type: ignore[no-untyped-def]
    """True if the target at pixel (tc, tr) with top elevation ztop is seen from the eye.

    Pixel coordinates have cell centres at integers. ``k`` = cc / D_earth (0: flat). The
    sight line is stepped along its major axis (:func:`_walk`) from the target back
    towards the eye: the answer is the same (no sample may rise above the line), but a
    hidden target is most often hidden by the ground near it, so the walk stops sooner.
    The samples are taken a tile at a time: a stretch whose tiles (``zmax``,
    :func:`tile_max`) all lie below the line is passed over at once
    (:func:`_stretch_clear`), the others are tested sample by sample; ``zmax`` of
    ``+inf`` tests every sample.
    """
    dx = tc - oc
    dy = tr - orow
    d2 = (dx * rx) ** 2 + (dy * ry) ** 2
    # line height at fraction t: zo + t*(ztop - k*d2 - zo); terrain lowered by k*(t^2)*d2.
    # blocked if z(t) > zo + t*s + k*d2*t^2, s = ztop - k*d2 - zo
    s = ztop - k * d2 - zo
    kd2 = k * d2
    if abs(dx) >= abs(dy):
        if dx == 0.0:
            return True
        return _walk(z, zmax, oc, orow, zo, dx, tc, dy / dx, s, kd2)
    return _walk(z.T, zmax.T, orow, oc, zo, dy, tr, dx / dy, s, kd2)


@nb.njit(cache=True, parallel=True, nogil=True)
def _expose_targets(  # type: ignore[no-untyped-def]
    z, zmax, oc, orow, zo, tcol, trow, ztop, rx, ry, k, max_d2, ux, uy, cos_half, det, d50, slope,
    counts, log_miss, n_det,
):  # fmt: skip
    """Add one observer's line of sight and detection to every target.

    For each target ``i`` within ``max_d2`` (squared metres; ``inf`` = unlimited) and
    inside the sector (unit vector ``(ux, uy)`` = (east, north) of the azimuth, half
    width with cosine ``cos_half``; ``-1`` = all round) and seen: ``counts[i] += 1``,
    ``log_miss[i] += log(1 - p)`` and ``n_det[i] += p``, with ``p`` the detection
    probability at the target's distance (``det`` 0: 1; 1: logistic ``d50``, ``slope``).
    Range and sector are tested before the (costly) line of sight.
    """
    n = tcol.size
    sector = cos_half > -1.0
    for i in nb.prange(n):
        if not np.isfinite(ztop[i]):
            continue
        dx = (tcol[i] - oc) * rx
        dy = (trow[i] - orow) * ry
        d2 = dx * dx + dy * dy
        if d2 > max_d2:
            continue
        if sector:
            dist = np.sqrt(d2)
            # rows grow southward: north = -dy; boundaries included (1e-9 relative slack)
            if dx * ux - dy * uy < (cos_half - 1e-9) * dist:
                continue
        if _los(z, zmax, oc, orow, zo, tcol[i], trow[i], ztop[i], rx, ry, k):
            counts[i] += 1
            if det == 0:
                log_miss[i] = -np.inf
                n_det[i] += 1.0
            else:
                p = 1.0 / (1.0 + (np.sqrt(d2) / d50) ** slope)
                log_miss[i] += np.log1p(-p)
                n_det[i] += p


@nb.njit(cache=True, parallel=True)
def _viewshed_raster(z, oc, orow, zo, th, rx, ry, k, max_d2, out):  # type: ignore[no-untyped-def]
    nrows, ncols = z.shape
    zmax = tile_max(z)
    for r in nb.prange(nrows):
        for c in range(ncols):
            zc = z[r, c]
            if not np.isfinite(zc):
                out[r, c] = 255
                continue
            dx = (c - oc) * rx
            dy = (r - orow) * ry
            if dx * dx + dy * dy > max_d2:
                out[r, c] = 0
                continue
            if _los(z, zmax, oc, orow, zo, float(c), float(r), zc + th, rx, ry, k):
                out[r, c] = 1
            else:
                out[r, c] = 0


@nb.njit(cache=True, inline="always")
def _r2_ray(z, oc, orow, zo, th, rx, ry, k, max_d2, ec, er, out, hid):  # type: ignore[no-untyped-def]
    """Walk one ray from the observer to the border cell (er, ec), marking cells.

    Along the ray (stepped like :func:`_los`) the running maximum of the terrain's
    elevation tangent is kept; the cell nearest to each ray point is marked in ``out``
    if its own top (cell value + th, at its own centre distance) rises above that
    maximum, else in ``hid``. Rays only ever store the constant 1 (no read-modify-write),
    so cells shared by rays running in parallel get the same bytes in any order.
    """
    nrows, ncols = z.shape
    dx = ec - oc
    dy = er - orow
    xmajor = abs(dx) >= abs(dy)
    span = abs(dx) if xmajor else abs(dy)
    if span == 0.0:
        return
    sx = dx / span
    sy = dy / span
    # start at the first column (row) crossed after the observer
    if xmajor:
        first = (np.floor(oc) + 1.0 - oc) if dx > 0 else (oc - np.ceil(oc) + 1.0)
    else:
        first = (np.floor(orow) + 1.0 - orow) if dy > 0 else (orow - np.ceil(orow) + 1.0)
    hmax = -np.inf
    u = first
    while u <= span + 1e-9:
        px = oc + u * sx
        py = orow + u * sy
        c = int(np.rint(px))
        r = int(np.rint(py))
        zt = _ground_at(z, py, c) if xmajor else _ground_at(z.T, px, r)
        if r < 0:
            r = 0
        elif r > nrows - 1:
            r = nrows - 1
        if c < 0:
            c = 0
        elif c > ncols - 1:
            c = ncols - 1
        d2 = (u * sx * rx) ** 2 + (u * sy * ry) ** 2
        if d2 > max_d2:
            return
        ddx = (c - oc) * rx
        ddy = (r - orow) * ry
        dc2 = ddx * ddx + ddy * ddy
        if dc2 > 0 and dc2 <= max_d2:
            dc = np.sqrt(dc2)
            margin = z[r, c] + th - k * dc2 - zo - hmax * dc  # metres above the horizon
            if margin >= 0:
                out[r, c] = 1
            else:
                hid[r, c] = 1
            if abs(margin) < _R2_MARGIN_M:  # too close to call on an offset ray
                out[r, c] = 1
                hid[r, c] = 1
        tan_t = (zt - k * d2 - zo) / np.sqrt(d2)
        if tan_t > hmax:
            hmax = tan_t
        u += 1.0
    return


@nb.njit(cache=True, parallel=True)
def _viewshed_r2(z, oc, orow, zo, th, rx, ry, k, max_d2, out):  # type: ignore[no-untyped-def]
    nrows, ncols = z.shape
    n_ray = 2 * (nrows + ncols)
    hid = np.zeros((nrows, ncols), dtype=np.uint8)
    zmax = tile_max(z)
    for i in nb.prange(n_ray):
        if i < ncols:
            ec, er = float(i), 0.0
        elif i < 2 * ncols:
            ec, er = float(i - ncols), float(nrows - 1)
        elif i < 2 * ncols + nrows:
            ec, er = 0.0, float(i - 2 * ncols)
        else:
            ec, er = float(ncols - 1), float(i - 2 * ncols - nrows)
        _r2_ray(z, oc, orow, zo, th, rx, ry, k, max_d2, ec, er, out, hid)
    # Cells on which the rays passing them disagree (one sees the top, another not), or
    # whose top is within _R2_MARGIN_M of a ray's horizon, are decided by the exact R3
    # line of sight: they hold most of R2's errors (on 1 m lidar with a ground-level
    # target R2 alone agreed with R3 on only 98 % of cells; with the re-check 99.9 %).
    for r in nb.prange(nrows):
        for c in range(ncols):
            if out[r, c] == 1 and hid[r, c] == 1:
                if _los(z, zmax, oc, orow, zo, float(c), float(r), z[r, c] + th, rx, ry, k):
                    out[r, c] = 1
                else:
                    out[r, c] = 0
    oi = int(np.rint(orow))
    oj = int(np.rint(oc))
    if 0 <= oi < nrows and 0 <= oj < ncols:
        out[oi, oj] = 1
    for r in range(nrows):
        for c in range(ncols):
            if not np.isfinite(z[r, c]):
                out[r, c] = 255


def _pixel(transform: Affine, x: npt.ArrayLike, y: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Continuous pixel coordinates with cell centres at integers (north-up transform)."""
    col = (np.asarray(x, dtype=np.float64) - transform.c) / transform.a - 0.5
    row = (np.asarray(y, dtype=np.float64) - transform.f) / transform.e - 0.5
    return col, row


def _check_transform(transform: Affine) -> tuple[float, float]:
    if transform.b != 0 or transform.d != 0 or transform.e >= 0 or transform.a <= 0:
        raise InputError("visibility: the DEM transform must be north-up without rotation")
    return abs(transform.a), abs(transform.e)


def _k(curvature: bool, curvature_coeff: float) -> float:
    if not curvature:
        return 0.0
    if not np.isfinite(curvature_coeff):
        raise InputError(f"visibility: curvature_coeff = {curvature_coeff!r}; give a number")
    return float(curvature_coeff) / EARTH_DIAMETER_M


def _max_d2(max_range_m: float | None) -> float:
    """Squared range in m², ``inf`` for unlimited (``None`` or ``inf``)."""
    if max_range_m is None:
        return np.inf
    if isinstance(max_range_m, bool) or np.isnan(max_range_m) or max_range_m <= 0:
        raise InputError(
            f"visibility: max_range_m = {max_range_m!r}; it must be > 0 metres (None = unlimited)"
        )
    return float(max_range_m) ** 2


def target_ground(z: np.ndarray, transform: Affine, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Ground under targets: bilinear, the containing cell near nodata, NaN off the DEM."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    zb = bilinear(z, transform, x, y)
    rows, cols = z.shape
    col, row = _pixel(transform, x, y)
    ci = np.floor(col + 0.5).astype(np.int64)
    ri = np.floor(row + 0.5).astype(np.int64)
    inside = (ci >= 0) & (ci < cols) & (ri >= 0) & (ri < rows)
    own = np.full(x.shape, np.nan)
    own[inside] = z[ri[inside], ci[inside]]
    out = np.where(np.isfinite(zb), zb, own)
    out[~inside | ~np.isfinite(own)] = np.nan
    return out


def _observer_arrays(observers: pd.DataFrame, max_range_m: float | None) -> dict:
    """Per-observer kernel inputs: position, eye height, squared range, sector."""
    if len(observers) == 0:
        raise InputError("visibility: zero observers; give at least one")
    obs = with_geometry(observers)
    cap = _max_d2(max_range_m)
    r = obs["max_range_m"].to_numpy(np.float64)
    fov = obs["fov_deg"].to_numpy(np.float64)
    az = np.radians(obs["azimuth_deg"].to_numpy(np.float64))
    half = np.radians(0.5 * fov)
    return {
        "x": obs["x"].to_numpy(np.float64),
        "y": obs["y"].to_numpy(np.float64),
        "h": obs["height_m"].to_numpy(np.float64),
        "max_d2": np.minimum(r * r, cap),
        "ux": np.sin(az),
        "uy": np.cos(az),
        "cos_half": np.where(fov >= 360.0, -1.0, np.cos(half)),
    }


def exposure(
    z: np.ndarray,
    transform: Affine,
    observers: pd.DataFrame,
    targets_x: np.ndarray,
    targets_y: np.ndarray,
    target_height_m: float = HMMWV_HEIGHT_M,
    curvature: bool = True,
    curvature_coeff: float = GDAL_CURVATURE_COEFF,
    max_range_m: float | None = None,
    detection: Detection | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Observers seeing each target, and the chance and expected number detecting it.

    An observer ``o`` sees a target if the target lies within its range (the smaller of
    its ``max_range_m`` and the global ``max_range_m``; the range itself included) and
    inside its sector (bearing, clockwise from grid north, within ``azimuth_deg ±
    fov_deg / 2``, boundaries included; ``fov_deg = 360`` = all round), tested first, and
    the exact R3 line of sight is clear. It then detects the target with probability
    ``d_o = detection.probability(distance)``, independently of the other observers.

    Parameters
    ----------
    z : ndarray of float64, shape (rows, cols)
        Elevations (possibly a perturbed member), NaN = nodata.
    transform : affine.Affine
        North-up transform of ``z``.
    observers : pandas.DataFrame
        Columns ``x``, ``y`` (CRS of ``z``) and optionally ``height_m`` (above ground,
        default 2 m), ``max_range_m`` (default ``inf``), ``azimuth_deg`` (default 0),
        ``fov_deg`` (default 360), as :func:`ugvplan.models.observers.load_observers` gives. The
        ground under each observer is read from this ``z`` (``z_ground`` is not used), so
        a perturbation moves the observers too.
    targets_x, targets_y : ndarray
        Target positions (e.g. cell centroids).
    target_height_m : float, default 1.83
        Height of the target (the vehicle) above the ground.
    curvature : bool, default True
        Apply Earth curvature and refraction (GDAL's convention).
    curvature_coeff : float, default 0.85714
        GDAL's ``-cc``: elevations drop by ``cc * d**2 / D_earth``.
    max_range_m : float, optional
        A range cap for every observer (``None`` = none beyond their own).
    detection : Detection, optional
        Detection probability by distance (default: ``Detection()``, always 1).
    progress : callable, optional
        Called as ``progress(done, total)`` after each observer.

    Returns
    -------
    n_seeing : ndarray of int32, shape (n_targets,)
        Observers with a line of sight (within range and sector).
    p_detect : ndarray of float64
        ``1 - prod_o (1 - d_o)`` over those observers: the probability that at least one
        detects the target. With no detection model, ``n_seeing > 0`` as 0.0 / 1.0.
    n_detect : ndarray of float64
        ``sum_o d_o``: the expected number of observers detecting it. With no detection
        model, exactly ``n_seeing``.

    Raises
    ------
    InputError
        No observers, an observer outside ``z`` or on nodata, a bad geometry value
        (named by row), bad parameters.
    """
    rx, ry = _check_transform(transform)
    z = np.ascontiguousarray(z, dtype=np.float64)
    det = Detection() if detection is None else detection
    code, d50, slope = det.kernel_args()
    o = _observer_arrays(observers, max_range_m)
    n_obs = o["x"].size
    og = observer_ground(z, transform, o["x"], o["y"], label="visibility")
    ocol, orow = _pixel(transform, o["x"], o["y"])
    tx = np.atleast_1d(np.asarray(targets_x, dtype=np.float64))
    ty = np.atleast_1d(np.asarray(targets_y, dtype=np.float64))
    if tx.shape != ty.shape:
        raise InputError("visibility: targets_x and targets_y differ in length")
    tcol, trow = _pixel(transform, tx, ty)
    ztop = target_ground(z, transform, tx, ty) + float(target_height_m)
    k = _k(curvature, curvature_coeff)
    counts = np.zeros(tx.size, dtype=np.int32)
    log_miss = np.zeros(tx.size, dtype=np.float64)
    n_det = np.zeros(tx.size, dtype=np.float64)
    zmax = tile_max(z)
    for j in range(n_obs):
        _expose_targets(
            z, zmax, ocol[j], orow[j], og[j] + o["h"][j], tcol, trow, ztop, rx, ry, k,
            o["max_d2"][j], o["ux"][j], o["uy"][j], o["cos_half"][j], code, d50, slope,
            counts, log_miss, n_det,
        )  # fmt: skip
        if progress is not None:
            progress(j + 1, n_obs)
    p_detect = 0.0 - np.expm1(log_miss)  # 0.0 - 0.0 keeps +0.0 where unseen
    return counts, p_detect, n_det


def observers_seeing(
    z: np.ndarray,
    transform: Affine,
    observers: pd.DataFrame,
    targets_x: np.ndarray,
    targets_y: np.ndarray,
    target_height_m: float = HMMWV_HEIGHT_M,
    curvature: bool = True,
    curvature_coeff: float = GDAL_CURVATURE_COEFF,
    max_range_m: float | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> np.ndarray:
    """Count, for each target, the observers that see it (``n_seeing`` of :func:`exposure`).

    Parameters are those of :func:`exposure` (without detection): each observer's range
    and sector apply, ``max_range_m`` caps every range.

    Returns
    -------
    ndarray of int32, shape (n_targets,)

    Raises
    ------
    InputError
        No observers, an observer outside ``z`` or on nodata, bad parameters.
    """
    counts, _, _ = exposure(
        z,
        transform,
        observers,
        targets_x,
        targets_y,
        target_height_m,
        curvature,
        curvature_coeff,
        max_range_m=max_range_m,
        progress=progress,
    )
    return counts


def viewshed(
    z: np.ndarray,
    transform: Affine,
    x: float,
    y: float,
    observer_height_m: float = 2.0,
    target_height_m: float = HMMWV_HEIGHT_M,
    curvature: bool = True,
    curvature_coeff: float = GDAL_CURVATURE_COEFF,
    max_range_m: float | None = None,
    method: str = "r2",
) -> np.ndarray:
    """Full-raster viewshed of one observer, targets at every cell centre.

    Parameters are those of :func:`observers_seeing` for one observer at ``(x, y)``, and

    method : {"r2", "r3"}, default "r2"
        ``"r3"``: the exact line of sight to every cell (as :func:`observers_seeing`).
        ``"r2"``: rays to every border cell only (Franklin & Ray's R2), each cell judged
        against the running horizon of every ray passing it; where those rays disagree
        or the top is within 0.1 m of a horizon, the exact R3 decides. ``O(n^1.5)`` →
        ``O(n)`` per observer;
        agrees with R3 on ≥ 99 % of cells (99.88–99.99 % measured on the three shipped
        DEMs with 0 m and 1.83 m targets; R2 alone fell to 98 % on the 1 m lidar with a
        ground-level target) at a small fraction of R3's time, so
        it is the default here (see ``docs/visibility.md``). :func:`observers_seeing`
        always uses the exact R3.

    Returns
    -------
    ndarray of uint8, shape of ``z``
        1 = visible, 0 = not visible (or beyond ``max_range_m``), 255 = nodata.
    """
    rx, ry = _check_transform(transform)
    z = np.ascontiguousarray(z, dtype=np.float64)
    og = observer_ground(z, transform, np.array([x]), np.array([y]), label="viewshed")[0]
    oc, orow = _pixel(transform, np.array([x]), np.array([y]))
    if method not in ("r3", "r2"):
        raise InputError(f"viewshed: unknown method {method!r}; use 'r3' or 'r2'")
    kernel = _viewshed_raster if method == "r3" else _viewshed_r2
    out = np.zeros(z.shape, dtype=np.uint8)
    kernel(
        z,
        float(oc[0]),
        float(orow[0]),
        og + float(observer_height_m),
        float(target_height_m),
        rx,
        ry,
        _k(curvature, curvature_coeff),
        _max_d2(max_range_m),
        out,
    )
    return out


#: Columns of the per-member observers table returned by :func:`visibility_batch`.
DRAW_COLUMNS = [
    "member", "observer", "x", "y", "height_m", "max_range_m", "azimuth_deg", "fov_deg",
    "source",
]  # fmt: skip


def visibility_batch(
    dem: Dem,
    cells: pd.DataFrame,
    observers: pd.DataFrame | None,
    members: Sequence[int],
    settings: MemberSettings,
    target_height_m: float = HMMWV_HEIGHT_M,
    curvature: bool = True,
    max_range_m: float | None = None,
    candidates: Candidates | None = None,
    detection: Detection | None = None,
    root_seed: int | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Line of sight and detection of each cell centroid, for each member of a batch.

    Member ``k`` uses the DEM ``settings.perturbed(dem, k)`` and the observers
    ``member_observers(observers, candidates, seed, (k, STREAM_OBSERVERS))`` (the fixed
    observers followed by ``candidates.count`` drawn ones; ``seed`` = ``root_seed``, by
    default ``settings.seed``), so a member's observers, like its DEM, depend only on the
    seed and ``k``.

    Parameters
    ----------
    dem : Dem
        The unperturbed DEM.
    cells : pandas.DataFrame
        Columns ``cell``, ``x``, ``y`` (the targets).
    observers : pandas.DataFrame, optional
        Fixed observers (:func:`ugvplan.models.observers.load_observers`); ``None`` with
        candidates only.
    members : sequence of int
        Member indices.
    settings : MemberSettings
        DEM error model and seed.
    target_height_m, curvature, max_range_m, detection
        As in :func:`exposure`.
    candidates : Candidates, optional
        Candidate posts or areas drawn per member.
    root_seed : int, optional
        Seed of the observer draws (default ``settings.seed``).

    Returns
    -------
    table : pandas.DataFrame
        ``member`` (int32), ``cell`` (int64), ``observers_seeing`` (int32), ``p_detect``
        and ``n_detect`` (float32), ``len(members) × len(cells)`` rows.
    draws : pandas.DataFrame
        :data:`DRAW_COLUMNS`: the observers each member used (``source`` ``"fixed"`` or
        ``"candidate"``), fixed observers repeated for every member.
    """
    x = cells["x"].to_numpy(np.float64)
    y = cells["y"].to_numpy(np.float64)
    seed = settings.seed if root_seed is None else root_seed
    fixed_only = member_observers(observers, None, seed, ()) if candidates is None else None
    frames, draws = [], []
    for i, k in enumerate(members):
        t0 = time.perf_counter()
        z = settings.perturbed(dem, k)
        obs = fixed_only
        if obs is None:
            obs = member_observers(observers, candidates, seed, (int(k), STREAM_OBSERVERS))

        def progress(done: int, total: int, k: int = k) -> None:
            log.info("member %d: observer %d/%d done", k, done, total)

        counts, p_det, n_det = exposure(
            z,
            dem.transform,
            obs,
            x,
            y,
            target_height_m,
            curvature,
            max_range_m=max_range_m,
            detection=detection,
            progress=progress,
        )
        frames.append(
            pd.DataFrame(
                {
                    "member": np.int32(k),
                    "cell": cells["cell"].to_numpy(np.int64),
                    "observers_seeing": counts.astype(np.int32),
                    "p_detect": p_det.astype(np.float32),
                    "n_detect": n_det.astype(np.float32),
                }
            )
        )
        d = obs.assign(member=np.int32(k))
        draws.append(d[DRAW_COLUMNS])
        log.info(
            "member %d (%d/%d): visibility of %d cells from %d observers in %.2f s, "
            "mean observers seeing %.2f, mean p_detect %.3f",
            k,
            i + 1,
            len(members),
            x.size,
            len(obs),
            time.perf_counter() - t0,
            counts.mean(),
            p_det.mean(),
        )
    if not frames:
        empty = pd.DataFrame({"member": np.zeros(0, np.int32), "cell": np.zeros(0, np.int64)})
        empty = empty.assign(
            observers_seeing=np.zeros(0, np.int32),
            p_detect=np.zeros(0, np.float32),
            n_detect=np.zeros(0, np.float32),
        )
        return empty, pd.DataFrame(columns=DRAW_COLUMNS)
    return pd.concat(frames, ignore_index=True), pd.concat(draws, ignore_index=True)
