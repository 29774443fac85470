"""Reading DEMs and sampling them: the one place that opens rasters.

Every stage that needs elevations (tessellation, perturbation, line of sight, travel
times) reads the DEM through :func:`read_dem`, which enforces the project's rules: a CRS
must be present and projected (metres), and nodata becomes NaN.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rasterio
from affine import Affine
from pyproj import CRS

from ugvplan.errors import InputError
from ugvplan.io.files import atomic_path


@dataclass(frozen=True)
class Dem:
    """A DEM in memory.

    Attributes
    ----------
    z : ndarray of float64, shape (rows, cols)
        Elevations in metres, NaN where the DEM has nodata.
    transform : affine.Affine
        Pixel → map transform (north-up).
    crs : pyproj.CRS
        The projected CRS of the DEM.
    path : str
        The file it came from (for messages).
    """

    z: np.ndarray
    transform: Affine
    crs: CRS
    path: str

    @property
    def res(self) -> tuple[float, float]:
        """Pixel size (x, y) in metres, both positive."""
        return abs(self.transform.a), abs(self.transform.e)

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols)."""
        return self.z.shape

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of the raster extent."""
        rows, cols = self.z.shape
        x0, y0 = self.transform @ (0, 0)
        x1, y1 = self.transform @ (cols, rows)
        return min(x0, x1), min(y0, y1), max(x0, x1), max(y0, y1)

    def window(self, bounds: tuple[float, float, float, float], pad: int = 2) -> Dem:
        """The part of the DEM covering ``bounds`` (map units) plus ``pad`` pixels.

        The pixels are the same (a view of ``z``, not a resampling); the transform is
        shifted so that every map coordinate keeps its value.
        """
        rows, cols = self.z.shape
        inv = ~self.transform
        ca, ra = inv @ (bounds[0], bounds[3])
        cb, rb = inv @ (bounds[2], bounds[1])
        c0 = max(int(np.floor(min(ca, cb))) - pad, 0)
        r0 = max(int(np.floor(min(ra, rb))) - pad, 0)
        c1 = min(int(np.ceil(max(ca, cb))) + pad + 1, cols)
        r1 = min(int(np.ceil(max(ra, rb))) + pad + 1, rows)
        transform = self.transform @ Affine.translation(c0, r0)
        return Dem(z=self.z[r0:r1, c0:c1], transform=transform, crs=self.crs, path=self.path)


@dataclass(frozen=True)
class DemGrid:
    """The grid of a DEM without its elevations: what the configuration checks read of a
    DEM that a job has yet to prepare (:func:`ugvplan.io.dem_prepare.prepared_grid`)."""

    transform: Affine
    crs: CRS
    path: str
    shape: tuple[int, int]

    @property
    def res(self) -> tuple[float, float]:
        """Pixel size (x, y) in metres, both positive."""
        return abs(self.transform.a), abs(self.transform.e)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of the raster extent."""
        rows, cols = self.shape
        x0, y0 = self.transform @ (0, 0)
        x1, y1 = self.transform @ (cols, rows)
        return min(x0, x1), min(y0, y1), max(x0, x1), max(y0, y1)


def utm_epsg_for(lon: float, lat: float) -> int:
    """EPSG code of the WGS 84 UTM zone containing (lon, lat)."""
    zone = int((lon + 180.0) // 6.0) % 60 + 1
    return (32600 if lat >= 0 else 32700) + zone


def check_projected(
    crs: CRS | None, path: str | Path, center_lonlat: tuple[float, float] | None = None
) -> CRS:
    """Return ``crs`` as a :class:`pyproj.CRS` if it is projected in metres, else raise.

    Parameters
    ----------
    crs : CRS-like or None
        The CRS read from the file.
    path : str or Path
        The file, for the message.
    center_lonlat : tuple of float, optional
        A (lon, lat) inside the data, used to suggest a UTM zone in the message.

    Raises
    ------
    InputError
        Missing CRS, geographic CRS, or a projected CRS whose unit is not the metre.
    """
    if crs is None:
        raise InputError(
            f"{path}: the raster has no CRS; assign its projected CRS, e.g. "
            f"`gdal_edit.py -a_srs EPSG:326XX {path}`"
        )
    crs = CRS.from_user_input(crs)
    if crs.is_geographic:
        hint = "EPSG:326XX (the UTM zone of the area)"
        if center_lonlat is not None:
            hint = f"EPSG:{utm_epsg_for(*center_lonlat)}"
        raise InputError(
            f"{path}: the CRS is geographic ({crs.name}, degrees); distances and slopes need "
            f"a projected CRS in metres: reproject first, e.g. "
            f"`gdalwarp -t_srs {hint} -r bilinear {path} dem_utm.tif`"
        )
    units = {ax.unit_name for ax in crs.axis_info}
    if not units <= {"metre", "meter", "m"}:
        raise InputError(
            f"{path}: the projected CRS {crs.name} has axis unit(s) {', '.join(sorted(units))}; "
            f"reproject to a CRS in metres (e.g. the UTM zone of the area)"
        )
    return crs


def read_dem(path: str | Path) -> Dem:
    """Read band 1 of a DEM GeoTIFF as float64 with NaN for nodata.

    Raises
    ------
    InputError
        The file is missing or unreadable, has no CRS, a geographic CRS, is rotated, or
        holds no valid elevation.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: DEM file not found")
    try:
        with rasterio.open(path) as src:
            masked = src.read(1, masked=True).astype(np.float64)
            transform = src.transform
            center = None
            if src.crs is not None and src.crs.is_geographic:
                cx, cy = src.xy(src.height // 2, src.width // 2)
                center = (cx, cy)
            crs = check_projected(src.crs, path, center)
    except rasterio.errors.RasterioIOError as exc:
        raise InputError(f"{path}: cannot read the DEM ({exc})") from exc
    if transform.b != 0 or transform.d != 0 or transform.e >= 0:
        raise InputError(f"{path}: the DEM must be north-up (no rotation); warp it first")
    z = masked.filled(np.nan)
    z[~np.isfinite(z)] = np.nan
    if not np.isfinite(z).any():
        raise InputError(f"{path}: the DEM holds no valid elevation (all nodata)")
    return Dem(z=z, transform=transform, crs=crs, path=str(path))


#: Plausible elevations on Earth's land, metres (the Dead Sea shore lies at −430 m, Mount
#: Everest at 8,849 m): a value outside is a nodata value the file does not declare, or a
#: corrupted pixel, which would give slopes of 90° and block the cells around it.
Z_RANGE = (-500.0, 9000.0)


@dataclass(frozen=True)
class Implausible:
    """The finite elevations of a grid outside :data:`Z_RANGE`: how many, and the first
    (row-major) with its pixel."""

    count: int
    value: float
    row: int
    col: int


def implausible_elevations(z: np.ndarray, row0: int = 0) -> Implausible | None:
    """The elevations of ``z`` (NaN = nodata) outside :data:`Z_RANGE`, or None.

    ``row0`` is the row of ``z[0]`` in the whole raster (for a strip of rows).
    """
    lo, hi = Z_RANGE
    with np.errstate(invalid="ignore"):
        if not z.size or (np.nanmin(z) >= lo and np.nanmax(z) <= hi):
            return None  # all NaN (nanmin warns and gives NaN) or all plausible
        bad = np.isfinite(z) & ((z < lo) | (z > hi))
    if not bad.any():
        return None
    flat = int(np.flatnonzero(bad.ravel())[0])
    r, c = divmod(flat, z.shape[1])
    return Implausible(int(bad.sum()), float(z[r, c]), r + row0, c)


def implausible_message(label: str, found: Implausible, transform: Affine) -> str:
    """The one-line message of :func:`check_elevations` (also that of the ``prepare_dem``
    job, whose ``label`` names the tiles)."""
    x, y = transform @ (found.col + 0.5, found.row + 0.5)
    lo, hi = Z_RANGE
    more = f" (and {found.count - 1:,} more pixels)" if found.count > 1 else ""
    return (
        f"{label}: elevation {found.value:.6g} m at pixel row {found.row}, col {found.col} "
        f"(x {x:.7g}, y {y:.7g}){more} is outside the plausible [{lo:g}, {hi:g}] m; if it "
        f"marks missing data, set the DEM's nodata value (gdal_edit.py -a_nodata "
        f"{found.value:.6g} <file>), else fix the file"
    )


def check_elevations(dem: Dem, label: str | None = None) -> None:
    """Check that every elevation of ``dem`` is plausible (:data:`Z_RANGE`).

    Raises
    ------
    InputError
        Naming the DEM (or ``label``), the value, its pixel and map position, and the fix
        (declare the nodata value, or fix the file).
    """
    found = implausible_elevations(dem.z)
    if found is not None:
        raise InputError(implausible_message(label or dem.path, found, dem.transform))


def write_like(
    dem: Dem,
    array: np.ndarray,
    path: str | Path,
    dtype: str = "float32",
    nodata: float | None = None,
) -> None:
    """Write ``array`` as a GeoTIFF on the grid of ``dem`` (atomically: temp file + rename)."""
    profile = dict(
        driver="GTiff",
        height=array.shape[0],
        width=array.shape[1],
        count=1,
        dtype=dtype,
        crs=dem.crs.to_wkt(),
        transform=dem.transform,
        compress="deflate",
        tiled=True,
        blockxsize=256,
        blockysize=256,
    )
    if nodata is not None:
        profile["nodata"] = nodata
    with atomic_path(path) as tmp, rasterio.open(tmp, "w", **profile) as dst:
        dst.write(array.astype(dtype), 1)


def bilinear(z: np.ndarray, transform: Affine, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Bilinear interpolation of a grid at map coordinates, pixel values at pixel centres.

    Points outside the area covered by pixel centres (the outer half pixel) are clamped to
    the edge pixels; a NaN among the four neighbours gives NaN.

    Parameters
    ----------
    z : ndarray, shape (rows, cols)
    transform : affine.Affine
        North-up pixel → map transform of ``z``.
    x, y : array_like
        Map coordinates.

    Returns
    -------
    ndarray of float64, same shape as ``x``.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    inv = ~transform
    col, row = inv @ (x, y)
    col = np.asarray(col) - 0.5
    row = np.asarray(row) - 0.5
    rows, cols = z.shape
    col = np.clip(col, 0.0, cols - 1.0)
    row = np.clip(row, 0.0, rows - 1.0)
    c0 = np.minimum(np.floor(col).astype(np.int64), max(cols - 2, 0))
    r0 = np.minimum(np.floor(row).astype(np.int64), max(rows - 2, 0))
    c1 = np.minimum(c0 + 1, cols - 1)
    r1 = np.minimum(r0 + 1, rows - 1)
    fc = col - c0
    fr = row - r0
    top = z[r0, c0] * (1 - fc) + z[r0, c1] * fc
    bot = z[r1, c0] * (1 - fc) + z[r1, c1] * fc
    z_xy: np.ndarray = top * (1 - fr) + bot * fr
    return z_xy
