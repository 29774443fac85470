"""``ugvplan viewshed``: a full-raster 0/1 viewshed of one observer, for checking in GIS."""

from __future__ import annotations

import argparse
from pathlib import Path

from ugvplan.commands.outputs import add_force, check_out_file
from ugvplan.errors import InputError


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``viewshed`` sub-command to ``subparsers`` and set its ``func``."""
    p = subparsers.add_parser(
        "viewshed",
        help="full-raster viewshed of one observer (0/1 uint8 GeoTIFF)",
        description=(
            "Line of sight from one observer to every cell centre of the DEM (R2 rays by "
            "default, or the exact R3 with --method r3). "
            "Writes a uint8 GeoTIFF: 1 visible, 0 not visible or beyond --max-range, "
            "255 nodata. Earth curvature and refraction follow gdal_viewshed's -cc "
            "convention (0.85714 by default); compare with "
            "`gdal_viewshed -oz 2 -tz 1.83 -cc 0.85714 -vv 1 -iv 0`."
        ),
    )
    p.add_argument("dem", help="DEM GeoTIFF in a projected CRS (metres)")
    p.add_argument(
        "--observer",
        nargs=2,
        type=float,
        metavar=("X", "Y"),
        required=True,
        help="observer position in the DEM's CRS",
    )
    p.add_argument("--observer-height", type=float, default=2.0, help="metres above ground (2)")
    p.add_argument(
        "--target-height",
        type=float,
        default=None,
        help="metres above ground (default: the HMMWV's height, "
        "ugvplan.models.visibility.HMMWV_HEIGHT_M)",
    )
    p.add_argument("--max-range", type=float, default=None, help="maximum range in metres")
    p.add_argument(
        "--no-curvature", action="store_true", help="ignore Earth curvature and refraction"
    )
    p.add_argument(
        "--curvature-coeff",
        type=float,
        default=None,
        help="curvature/refraction coefficient as gdal_viewshed -cc (0.85714 = 1 - 1/7)",
    )
    p.add_argument(
        "--method",
        choices=("r2", "r3"),
        default="r2",
        help="r2: rays to the border cells (fast, >= 99.7 %% agreement with r3); "
        "r3: exact line of sight to every cell (slower)",
    )
    p.add_argument(
        "--out",
        type=Path,
        required=True,
        help="output GeoTIFF (its folder must exist; an existing file needs --force)",
    )
    add_force(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the command; return the exit code."""
    from ugvplan.io.raster import read_dem, write_like
    from ugvplan.models.observers import observer_ground
    from ugvplan.models.visibility import GDAL_CURVATURE_COEFF, HMMWV_HEIGHT_M, viewshed

    check_out_file(args.out, args.force)
    if args.target_height is None:
        args.target_height = HMMWV_HEIGHT_M
    for name in ("observer_height", "target_height"):
        value = getattr(args, name)
        if value < 0:
            raise InputError(f"--{name.replace('_', '-')} = {value}; it must be >= 0 metres")
    dem = read_dem(args.dem)
    cc = GDAL_CURVATURE_COEFF if args.curvature_coeff is None else args.curvature_coeff
    x, y = args.observer
    observer_ground(dem.z, dem.transform, [x], [y], label="viewshed --observer", path=dem.path)
    vis = viewshed(
        dem.z,
        dem.transform,
        x,
        y,
        observer_height_m=args.observer_height,
        target_height_m=args.target_height,
        curvature=not args.no_curvature,
        curvature_coeff=cc,
        max_range_m=args.max_range,
        method=args.method,
    )
    write_like(dem, vis, args.out, dtype="uint8", nodata=255)
    valid = vis != 255
    frac = float((vis[valid] == 1).mean()) if valid.any() else 0.0
    print(f"{args.out}: {int((vis == 1).sum())} visible cells ({100 * frac:.1f} % of valid cells)")
    return 0
