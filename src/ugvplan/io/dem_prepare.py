"""DEMs as they are downloaded: tiles in longitude/latitude, mosaicked and reprojected.

SRTM, Copernicus GLO-30, ALOS AW3D30 and NASADEM come as 1° × 1° tiles in EPSG:4326. The
rest of the project needs one north-up raster in a projected CRS in metres
(:func:`ugvplan.io.raster.read_dem`). This module turns what was downloaded into that:

* :func:`resolve_sources` expands the configured ``dem`` (one file, a list, glob patterns);
* :func:`needs_preparation` says whether the raster can be used as it is (a single file,
  already projected in metres, in the wanted CRS) — then it is not copied;
* :func:`target_crs` chooses the CRS of the prepared DEM;
* :func:`prepare_dem` mosaics the tiles (:func:`rasterio.merge.merge`), reprojects them
  (:func:`rasterio.warp.reproject`, bilinear) onto a square grid that keeps the source's
  ground spacing and writes a tiled, DEFLATE-compressed float32 GeoTIFF with NaN nodata;
* :func:`bounds_from_lonlat` turns a ``[west, south, east, north]`` box into the DEM CRS.

User documentation: ``docs/inputs.md``.
"""

from __future__ import annotations

import glob
import logging
import math
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import rasterio
import rasterio.merge
import rasterio.warp
from affine import Affine
from pyproj import CRS, Transformer
from rasterio.enums import Resampling
from rasterio.windows import Window

from ugvplan.errors import InputError
from ugvplan.io.files import atomic_path
from ugvplan.io.raster import (
    DemGrid,
    Implausible,
    check_projected,
    implausible_elevations,
    implausible_message,
    utm_epsg_for,
)

_LOG = logging.getLogger(__name__)

#: Relative tolerance when comparing the pixel sizes of two tiles.
RES_RTOL = 1e-6

#: Memory (MB) GDAL may use for one warp chunk, and rasterio.merge for one merge chunk.
WARP_MEM_MB = 256

_GLOB_CHARS = set("*?[")


# --------------------------------------------------------------------------- sources


def resolve_sources(dem: str | Path | list[str | Path], base: Path) -> list[Path]:
    """Expand the configured DEM source(s) into a sorted list of existing files.

    Parameters
    ----------
    dem : str, Path or list of them
        One raster, a list of tiles, or glob patterns (``*``, ``?``, ``[...]``; ``**``
        matches folders recursively), each absolute or relative to ``base``.
    base : Path
        Folder relative entries are resolved against.

    Returns
    -------
    list of Path
        The files, sorted by path and without duplicates (at least one).

    Raises
    ------
    InputError
        An empty list, a file that does not exist, or a pattern that matches no file.
    """
    entries = [dem] if isinstance(dem, str | Path) else list(dem)
    if not entries:
        raise InputError("dem: the list of DEM files is empty; give a file, tiles or a glob")
    base = Path(base)
    found: set[Path] = set()
    for entry in entries:
        text = str(entry)
        path = Path(text) if Path(text).is_absolute() else base / text
        if _GLOB_CHARS & set(text):
            matches = [Path(p) for p in glob.glob(str(path), recursive=True)]
            matches = [p for p in matches if p.is_file()]
            if not matches:
                raise InputError(
                    f"dem: the pattern {text!r} matches no file under {base}; check the "
                    f"pattern and the folder (relative patterns start at {base})"
                )
            found.update(matches)
        else:
            if not path.is_file():
                raise InputError(f"{path}: DEM file not found (dem: {text!r}); fix the path")
            found.add(path)
    return sorted(found)


def _open_header(path: Path) -> dict[str, Any]:
    """CRS, transform, shape, dtype, nodata and bounds of band 1 of a raster."""
    try:
        with rasterio.open(path) as src:
            if src.count < 1:
                raise InputError(f"{path}: the file has no raster band; give a DEM raster")
            return {
                "path": path,
                "crs": None if src.crs is None else CRS.from_wkt(src.crs.to_wkt()),
                "transform": src.transform,
                "width": src.width,
                "height": src.height,
                "dtype": src.dtypes[0],
                "nodata": src.nodata,
                "bounds": tuple(src.bounds),
            }
    except rasterio.errors.RasterioIOError as exc:
        raise InputError(
            f"{path}: not a readable raster ({exc}); give a GeoTIFF (or other GDAL raster) DEM"
        ) from exc


def _is_projected_metres(crs: CRS) -> bool:
    if not crs.is_projected:
        return False
    units = {ax.unit_name for ax in crs.axis_info}
    return units <= {"metre", "meter", "m"}


def _check_dst_crs(dst_crs: Any) -> CRS:
    """The wanted CRS as a pyproj CRS, which must be projected in metres."""
    try:
        crs = CRS.from_user_input(dst_crs)
    except Exception as exc:  # pyproj raises CRSError, a few others for odd input
        raise InputError(
            f"dem_crs: {dst_crs!r} is not a CRS; give e.g. 'EPSG:32611' or leave it out "
            f"for the UTM zone of the DEM"
        ) from exc
    if not _is_projected_metres(crs):
        raise InputError(
            f"dem_crs: {crs.name} is not a projected CRS in metres; give one (e.g. the UTM "
            f"zone of the area, EPSG:326XX) or leave dem_crs out"
        )
    return crs


def _same_crs(a: CRS, b: CRS) -> bool:
    return a == b or a.equals(b, ignore_axis_order=True)


def _crs_label(crs: CRS | None) -> str:
    if crs is None:
        return "no CRS"
    auth = crs.to_authority()
    return f"{auth[0]}:{auth[1]}" if auth else crs.name


def _headers(paths: list[Path]) -> list[dict[str, Any]]:
    """Headers of all tiles, checked to be mosaickable as they are (same CRS and pixel size,
    north-up, with a CRS)."""
    if not paths:
        raise InputError("dem: no DEM file given; give a file, tiles or a glob")
    heads = [_open_header(Path(p)) for p in paths]
    for h in heads:
        if h["crs"] is None:
            # The same message as ugvplan.io.raster.read_dem gives.
            check_projected(None, h["path"])
        t = h["transform"]
        if t.b != 0 or t.d != 0 or t.e >= 0:
            raise InputError(
                f"{h['path']}: the raster is rotated or not north-up; warp it first "
                f"(gdalwarp {h['path']} north_up.tif)"
            )
    first = heads[0]
    for h in heads[1:]:
        if not _same_crs(first["crs"], h["crs"]):
            raise InputError(
                f"{h['path']} ({_crs_label(h['crs'])}) and {first['path']} "
                f"({_crs_label(first['crs'])}): tiles in different CRSs cannot be mosaicked "
                f"as they are; warp one onto the other's CRS first (gdalwarp -t_srs "
                f"{_crs_label(first['crs'])} -r bilinear {h['path']} tile.tif)"
            )
        ra = (abs(first["transform"].a), abs(first["transform"].e))
        rb = (abs(h["transform"].a), abs(h["transform"].e))
        if not np.allclose(ra, rb, rtol=RES_RTOL, atol=0.0):
            raise InputError(
                f"{h['path']} (pixel {rb[0]:.10g} x {rb[1]:.10g}) and {first['path']} "
                f"(pixel {ra[0]:.10g} x {ra[1]:.10g}, {_crs_label(first['crs'])}): tiles "
                f"with different resolutions cannot be mosaicked without resampling one; "
                f"warp it onto the other's grid first (gdalwarp -tr {ra[0]:.10g} {ra[1]:.10g} "
                f"-r bilinear {h['path']} tile.tif)"
            )
    return heads


def _union_bounds(heads: list[dict[str, Any]]) -> tuple[float, float, float, float]:
    b = np.array([h["bounds"] for h in heads], dtype=np.float64)
    return float(b[:, 0].min()), float(b[:, 1].min()), float(b[:, 2].max()), float(b[:, 3].max())


def _centre_lonlat(heads: list[dict[str, Any]]) -> tuple[float, float]:
    """(lon, lat) of the centre of the mosaic's bounding box."""
    left, bottom, right, top = _union_bounds(heads)
    cx, cy = (left + right) / 2.0, (bottom + top) / 2.0
    crs = heads[0]["crs"]
    if crs.is_geographic:
        to_ll = Transformer.from_crs(crs, crs.geodetic_crs or "EPSG:4326", always_xy=True)
    else:
        to_ll = Transformer.from_crs(crs, "EPSG:4326", always_xy=True)
    lon, lat = to_ll.transform(cx, cy)
    return float(lon), float(lat)


def needs_preparation(paths: list[Path], dst_crs: str | CRS | None = None) -> bool:
    """Whether the DEM source must go through :func:`prepare_dem` before use.

    Parameters
    ----------
    paths : list of Path
        The files from :func:`resolve_sources`.
    dst_crs : CRS-like, optional
        The wanted CRS (config ``dem_crs``).

    Returns
    -------
    bool
        False for a single north-up raster already in a projected CRS in metres, when
        ``dst_crs`` is absent or the same CRS: it is then used as it is, without a copy.
        True for several tiles, a geographic (or non-metre) CRS, a rotated raster, or a
        ``dst_crs`` that differs from the raster's CRS.

    Raises
    ------
    InputError
        A file that is not a raster, a raster with no CRS (the same message as
        :func:`ugvplan.io.raster.read_dem`), or a ``dst_crs`` that is not projected in metres.
    """
    paths = [Path(p) for p in paths]
    want = None if dst_crs is None else _check_dst_crs(dst_crs)
    if not paths:
        raise InputError("dem: no DEM file given; give a file, tiles or a glob")
    if len(paths) > 1:
        _headers(paths)  # the same checks (and errors) as prepare_dem
        return True
    head = _open_header(paths[0])
    if head["crs"] is None:
        check_projected(None, paths[0])
    t = head["transform"]
    if t.b != 0 or t.d != 0 or t.e >= 0:
        return True
    if not _is_projected_metres(head["crs"]):
        return True
    return want is not None and not _same_crs(want, head["crs"])


def target_crs(paths: list[Path], dst_crs: str | CRS | None = None) -> CRS:
    """The CRS of the prepared DEM.

    Parameters
    ----------
    paths : list of Path
        The files from :func:`resolve_sources`.
    dst_crs : CRS-like, optional
        The wanted CRS (config ``dem_crs``); it must be projected in metres.

    Returns
    -------
    pyproj.CRS
        ``dst_crs`` when given; else the tiles' own CRS when it is projected in metres (a
        single projected DEM, or projected tiles, keep their CRS); else the WGS 84 UTM zone
        of the mosaic's centre (:func:`ugvplan.io.raster.utm_epsg_for`).

    Raises
    ------
    InputError
        As :func:`needs_preparation`, and for tiles that cannot be mosaicked.
    """
    if dst_crs is not None:
        want = _check_dst_crs(dst_crs)
        _headers([Path(p) for p in paths])
        return want
    heads = _headers([Path(p) for p in paths])
    crs: CRS = heads[0]["crs"]
    if _is_projected_metres(crs):
        return crs
    return CRS.from_epsg(utm_epsg_for(*_centre_lonlat(heads)))


# --------------------------------------------------------------------------- grid


def metres_per_degree(lat: float) -> tuple[float, float]:
    """Length of one degree of longitude and of latitude (metres) on WGS 84 at ``lat``.

    The usual series for the ellipsoid (accurate to centimetres per degree).

    Returns
    -------
    (m_per_deg_lon, m_per_deg_lat) : tuple of float
    """
    phi = math.radians(lat)
    m_lat = (
        111132.92
        - 559.82 * math.cos(2 * phi)
        + 1.175 * math.cos(4 * phi)
        - 0.0023 * math.cos(6 * phi)
    )
    m_lon = 111412.84 * math.cos(phi) - 93.5 * math.cos(3 * phi) + 0.118 * math.cos(5 * phi)
    return m_lon, m_lat


def round_resolution(res_m: float) -> float:
    """Round a ground spacing to two significant figures (28.2 → 28, 92.6 → 93, 1.04 → 1.0)."""
    if not (res_m > 0 and math.isfinite(res_m)):
        raise InputError(f"dem: cannot derive a resolution from a pixel size of {res_m} m")
    return float(f"{res_m:.2g}")


def ground_spacing(paths: list[Path], lat: float | None = None) -> float:
    """Mean of the x and y ground spacings of the tiles' pixels in metres (unrounded).

    Geographic tiles: pixel size in degrees times :func:`metres_per_degree` at ``lat``
    (default: the mosaic's centre latitude). Projected tiles: pixel size times the length
    of the CRS unit in metres. :func:`prepare_dem` rounds it with :func:`round_resolution`.

    Raises
    ------
    InputError
        As :func:`prepare_dem` for tiles that cannot be mosaicked.
    """
    return _ground_spacing(_headers([Path(p) for p in paths]), lat)


def _ground_spacing(heads: list[dict[str, Any]], lat: float | None = None) -> float:
    t: Affine = heads[0]["transform"]
    rx, ry = abs(t.a), abs(t.e)
    crs: CRS = heads[0]["crs"]
    if crs.is_geographic:
        if lat is None:
            lat = _centre_lonlat(heads)[1]
        m_lon, m_lat = metres_per_degree(lat)
        return 0.5 * (rx * m_lon + ry * m_lat)
    factor = crs.axis_info[0].unit_conversion_factor or 1.0
    return 0.5 * (rx + ry) * factor


def _dst_grid(
    heads: list[dict[str, Any]], src_transform: Affine, src_shape: tuple[int, int], dst: CRS
) -> tuple[Affine, int, int, float]:
    """Transform, width, height and square resolution (m) of the output grid."""
    src_crs = heads[0]["crs"]
    rx, ry = abs(src_transform.a), abs(src_transform.e)
    if _same_crs(src_crs, dst) and math.isclose(rx, ry, rel_tol=RES_RTOL):
        # Already in the target CRS on a square grid: keep the grid (an exact copy).
        return src_transform, src_shape[1], src_shape[0], rx
    res = round_resolution(_ground_spacing(heads))
    rows, cols = src_shape
    left, top = src_transform @ (0, 0)
    right, bottom = src_transform @ (cols, rows)
    l2, b2, r2, t2 = rasterio.warp.transform_bounds(
        src_crs.to_wkt(), dst.to_wkt(), left, bottom, right, top, densify_pts=101
    )
    x0 = math.floor(l2 / res) * res
    y1 = math.ceil(t2 / res) * res
    width = max(math.ceil((r2 - x0) / res - 1e-9), 1)
    height = max(math.ceil((y1 - b2) / res - 1e-9), 1)
    return Affine(res, 0.0, x0, 0.0, -res, y1), width, height, res


def prepared_grid(
    paths: list[Path], dst_crs: str | CRS | None = None, path: str | Path = "dem.tif"
) -> DemGrid:
    """The grid :func:`prepare_dem` will write, from the sources' headers alone.

    The mosaic's grid is the one :func:`rasterio.merge.merge` makes (the union of the
    tiles' bounds at the finest tile resolution), then :func:`_dst_grid` as in
    :func:`prepare_dem`; no pixel is read.
    """
    paths = [Path(p) for p in paths]
    heads = _headers(paths)
    dst = target_crs(paths, dst_crs)
    if len(paths) == 1:
        h = heads[0]
        src_transform, shape = h["transform"], (h["height"], h["width"])
    else:
        w, s, e, n = _union_bounds(heads)
        rx = min(abs(h["transform"].a) for h in heads)
        ry = min(abs(h["transform"].e) for h in heads)
        shape = (round((n - s) / ry), round((e - w) / rx))
        src_transform = Affine.translation(w, n) @ Affine.scale(rx, -ry)
    transform, width, height, _ = _dst_grid(heads, src_transform, shape, dst)
    return DemGrid(transform=transform, crs=dst, path=str(path), shape=(height, width))


# --------------------------------------------------------------------------- prepare


def _nodata_fraction(
    path: Path, rows_per_strip: int = 1024
) -> tuple[float, float, float, Implausible | None]:
    """(nodata fraction, min, max, the implausible elevations) of band 1, read in strips
    of rows (nodata, declared or NaN, left out)."""
    n_bad = 0
    zmin, zmax = math.inf, -math.inf
    found: Implausible | None = None
    with rasterio.open(path) as src:
        for r0 in range(0, src.height, rows_per_strip):
            h = min(rows_per_strip, src.height - r0)
            a = src.read(1, window=Window(0, r0, src.width, h), masked=True)
            a = a.astype(np.float64).filled(np.nan)
            ok = np.isfinite(a)
            n_bad += int(a.size - ok.sum())
            if ok.any():
                zmin = min(zmin, float(a[ok].min()))
                zmax = max(zmax, float(a[ok].max()))
            strip = implausible_elevations(a, r0)
            if strip is not None:
                count = strip.count + (found.count if found else 0)
                first = found or strip
                found = Implausible(count, first.value, first.row, first.col)
        total = src.width * src.height
    return n_bad / total, zmin, zmax, found


def _implausible_error(paths: list[Path], out: Path, found: Implausible, transform: Affine) -> str:
    """The message of implausible elevations in a prepared DEM: at the first source tile
    that holds them (the value the tile stores, which its nodata value may have to be),
    else at the prepared DEM's pixel."""
    for path in paths:
        _, _, _, in_tile = _nodata_fraction(path)
        if in_tile is not None:
            with rasterio.open(path) as src:
                return implausible_message(str(path), in_tile, src.transform)
    return implausible_message(f"{out} (prepared from {paths[0]})", found, transform)


def prepare_dem(
    paths: list[Path],
    out_path: str | Path,
    dst_crs: str | CRS | None = None,
    log: logging.Logger | None = None,
) -> dict[str, Any]:
    """Mosaic DEM tiles and reproject them onto a square metric grid, written atomically.

    Band 1 of every tile is used. Tiles are mosaicked with :func:`rasterio.merge.merge`
    (where tiles overlap, as 1° tiles do on their shared edge, the first in path order
    wins), in chunks through a temporary float32 GeoTIFF beside ``out_path``. The mosaic is
    warped with :func:`rasterio.warp.reproject` (bilinear; GDAL warps in chunks of at most
    :data:`WARP_MEM_MB` MB, so a 1° × 1° 1-arc-second tile, 3601² pixels, is fine).

    The output grid is square, north-up and aligned on multiples of its resolution in the
    target CRS; its resolution keeps the source's ground spacing: the mean of the x and y
    pixel sizes in metres (degrees × :func:`metres_per_degree` at the mosaic's centre
    latitude for geographic tiles; 1″ at 34° N: 25.6 m × 30.8 m → 28 m), rounded to two
    significant figures (:func:`round_resolution`). Tiles already in the target CRS on a
    square grid keep their grid (the mosaic is copied, not resampled). The extent covers
    the whole reprojected mosaic; the corners outside it are nodata.

    Nodata (the source's nodata value, or NaN) becomes NaN in the float32 output, whose
    nodata value is NaN. The file is a tiled (256 × 256), DEFLATE-compressed GeoTIFF
    (floating-point predictor), written under a temporary name and renamed at the end
    (:func:`ugvplan.io.files.atomic_path`): it is complete or absent.

    Parameters
    ----------
    paths : list of Path
        The tiles (:func:`resolve_sources`).
    out_path : str or Path
        The GeoTIFF to write.
    dst_crs : CRS-like, optional
        Target CRS (projected, metres); default :func:`target_crs`.
    log : logging.Logger, optional
        Where the one-line summary goes (default this module's logger), at INFO.

    Returns
    -------
    dict
        ``tiles`` (list of str), ``source_crs`` and ``target_crs`` (``"EPSG:…"`` or the CRS
        name), ``reprojected`` (bool: False when the grid was kept), ``resolution_m``
        (float), ``shape`` ([rows, cols]), ``bounds`` ([xmin, ymin, xmax, ymax] in the target
        CRS), ``nodata_fraction`` (share of output pixels that are NaN), ``z_min``, ``z_max``
        and ``path`` (str).

    Raises
    ------
    InputError
        A tile that is not a raster or has no CRS; tiles in different CRSs or with
        different pixel sizes (naming both); a ``dst_crs`` that is not projected in metres;
        an output that holds no valid elevation, or elevations outside
        :data:`ugvplan.io.raster.Z_RANGE` (naming the tile, the value and its pixel; no
        output is written).
    """
    log = log or _LOG
    paths = [Path(p) for p in paths]
    heads = _headers(paths)
    dst = target_crs(paths, dst_crs)
    src_crs = heads[0]["crs"]
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)

    with tempfile.TemporaryDirectory(dir=out_path.parent, prefix=".dem_prepare_") as tmpdir:
        if len(paths) > 1:
            mosaic = Path(tmpdir) / "mosaic.tif"
            rasterio.merge.merge(
                [str(p) for p in paths],
                indexes=[1],
                dtype="float32",
                nodata=np.nan,
                mem_limit=WARP_MEM_MB,
                dst_path=str(mosaic),
                dst_kwds={"tiled": True, "blockxsize": 256, "blockysize": 256},
            )
        else:
            mosaic = paths[0]
        with rasterio.open(mosaic) as src:
            src_nodata = src.nodata
            if src_nodata is None and np.issubdtype(np.dtype(src.dtypes[0]), np.floating):
                src_nodata = np.nan
            transform, width, height, res = _dst_grid(
                heads, src.transform, (src.height, src.width), dst
            )
            reprojected = not (transform == src.transform and _same_crs(src_crs, dst))
            profile = {
                "driver": "GTiff",
                "width": width,
                "height": height,
                "count": 1,
                "dtype": "float32",
                "nodata": np.nan,
                "crs": dst.to_wkt(),
                "transform": transform,
                "tiled": True,
                "blockxsize": 256,
                "blockysize": 256,
                "compress": "deflate",
                "predictor": 3,
                "BIGTIFF": "IF_SAFER",
            }
            with atomic_path(out_path) as tmp:
                with rasterio.open(tmp, "w", **profile) as out:
                    rasterio.warp.reproject(
                        source=rasterio.band(src, 1),
                        destination=rasterio.band(out, 1),
                        src_nodata=src_nodata,
                        dst_nodata=np.nan,
                        resampling=Resampling.bilinear,
                        warp_mem_limit=WARP_MEM_MB,
                        num_threads=1,
                    )
                frac, zmin, zmax, implausible = _nodata_fraction(tmp)
                if frac >= 1.0:
                    raise InputError(
                        f"{paths[0]}: the prepared DEM holds no valid elevation (all nodata); "
                        f"check the tiles' nodata value and CRS"
                    )
                if implausible is not None:  # the check of the config, on the elevations
                    raise InputError(_implausible_error(paths, out_path, implausible, transform))
    x1, y0 = transform @ (width, height)
    info = {
        "tiles": [str(p) for p in paths],
        "source_crs": _crs_label(src_crs),
        "target_crs": _crs_label(dst),
        "reprojected": bool(reprojected),
        "resolution_m": float(res),
        "shape": [int(height), int(width)],
        "bounds": [float(transform.c), float(y0), float(x1), float(transform.f)],
        "nodata_fraction": float(frac),
        "z_min": zmin,
        "z_max": zmax,
        "path": str(out_path),
    }
    log.info(
        "prepare_dem %s: %d tile(s) in %s → %s, %s at %g m, %d × %d pixels, %.1f%% nodata",
        out_path,
        len(paths),
        info["source_crs"],
        info["target_crs"],
        "reprojected" if reprojected else "grid kept",
        res,
        height,
        width,
        100.0 * frac,
    )
    return info


# --------------------------------------------------------------------------- bounds


def bounds_from_lonlat(
    bounds_lonlat: list[float] | tuple[float, ...], crs: str | CRS
) -> tuple[float, float, float, float]:
    """A ``[west, south, east, north]`` box in WGS 84 degrees as a box in ``crs``.

    The box's edges are densified (21 points per edge) before transforming, so the result
    is the bounding box of the curved image of the whole lon/lat rectangle.

    Parameters
    ----------
    bounds_lonlat : sequence of 4 float
        West, south, east, north (degrees, WGS 84).
    crs : CRS-like
        The DEM's CRS.

    Returns
    -------
    (xmin, ymin, xmax, ymax) : tuple of float

    Raises
    ------
    InputError
        Not four numbers, west ≥ east, south ≥ north, or outside ±180° / ±90°.
    """
    try:
        values = [float(v) for v in bounds_lonlat]
    except (TypeError, ValueError) as exc:
        raise InputError(
            f"bounds_lonlat: need [west, south, east, north] in degrees, got {bounds_lonlat!r}"
        ) from exc
    if len(values) != 4 or not all(math.isfinite(v) for v in values):
        raise InputError(
            f"bounds_lonlat: need four numbers [west, south, east, north], got {bounds_lonlat!r}"
        )
    west, south, east, north = values
    if not (-180.0 <= west <= 180.0 and -180.0 <= east <= 180.0):
        raise InputError(f"bounds_lonlat: longitudes {west}, {east} must lie in [-180, 180]")
    if not (-90.0 <= south <= 90.0 and -90.0 <= north <= 90.0):
        raise InputError(f"bounds_lonlat: latitudes {south}, {north} must lie in [-90, 90]")
    if not west < east:
        raise InputError(
            f"bounds_lonlat: west {west} must be < east {east} (order [west, south, east, "
            f"north]; boxes across the antimeridian are not supported)"
        )
    if not south < north:
        raise InputError(
            f"bounds_lonlat: south {south} must be < north {north} (order [west, south, "
            f"east, north])"
        )
    xmin, ymin, xmax, ymax = rasterio.warp.transform_bounds(
        "EPSG:4326", CRS.from_user_input(crs).to_wkt(), west, south, east, north, densify_pts=21
    )
    return float(xmin), float(ymin), float(xmax), float(ymax)
