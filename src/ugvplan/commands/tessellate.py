"""``ugvplan tessellate``: DEM (+ region, soils) → cells / links / maneuvers files."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from ugvplan.commands.outputs import add_force, check_out_folder
from ugvplan.errors import InputError

HELP = "tessellate a DEM into the hexagonal terrain graph (cells, links, maneuvers)"


def _soil_codes(text: str | None) -> dict | None:
    """Parse ``"1=ML,2=SM"`` into ``{1: "ML", 2: "SM"}``."""
    if text is None:
        return None
    out = {}
    for item in text.split(","):
        code, sep, cls = item.partition("=")
        try:
            if not sep or not cls.strip():
                raise ValueError
            out[int(code)] = cls.strip()
        except ValueError:
            raise InputError(
                f"--soil-codes: cannot read {item!r}; write CODE=CLASS pairs, e.g. 1=ML,2=SM"
            ) from None
    return out


def register(
    subparsers: argparse._SubParsersAction[argparse.ArgumentParser],
) -> argparse.ArgumentParser:
    """Add the ``tessellate`` sub-command to ``subparsers`` and set its ``func``."""
    p = subparsers.add_parser(
        "tessellate",
        help=HELP,
        description=HELP + ". Writes cells.parquet (GeoParquet), links.parquet, "
        "maneuvers.parquet and cells.gpkg to --out. See docs/grid.md.",
    )
    p.add_argument("dem", type=Path, help="GeoTIFF DEM in a projected CRS (metres)")
    p.add_argument(
        "--out",
        type=Path,
        required=True,
        help="output directory (its parent must exist; an existing graph needs --force)",
    )
    add_force(p)
    reg = p.add_mutually_exclusive_group()
    reg.add_argument(
        "--bbox",
        nargs=4,
        type=float,
        metavar=("XMIN", "YMIN", "XMAX", "YMAX"),
        help="region as a box in the DEM's CRS (default: the whole DEM)",
    )
    reg.add_argument("--region", type=Path, help="region polygon file (GPKG/GeoJSON), any CRS")
    p.add_argument("--spacing", type=float, default=30.0, help="centroid spacing in m (default 30)")
    p.add_argument(
        "--connectivity", type=int, choices=(6, 12), default=12, help="neighbours (default 12)"
    )
    p.add_argument(
        "--max-turn",
        type=float,
        default=90.0,
        help="largest heading change of a maneuver in degrees (default 90)",
    )
    soil = p.add_mutually_exclusive_group()
    soil.add_argument("--soil", metavar="CLASS", help="one soil class for every cell (default ML)")
    soil.add_argument(
        "--soil-file",
        type=Path,
        help="soil polygons (with --soil-field) or a raster of integer class codes",
    )
    p.add_argument("--soil-field", help="class column of the soil polygon layer")
    p.add_argument(
        "--soil-codes",
        metavar="CODE=CLASS,...",
        help="raster code → class, e.g. 1=ML,2=SM (default: code i = i-th table class)",
    )
    p.add_argument("--soil-table", type=Path, help="soil table CSV (default: the shipped one)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run the sub-command; return the exit code."""
    from ugvplan.terrain.grid import CELL_FILES, tessellate, write_graph
    from ugvplan.terrain.soils import load_soil_table

    check_out_folder(args.out, CELL_FILES, args.force)

    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    if args.soil_field is not None and args.soil_file is None:
        raise InputError("--soil-field needs --soil-file (a polygon layer)")
    table = load_soil_table(args.soil_table) if args.soil_table is not None else None
    region = tuple(args.bbox) if args.bbox is not None else args.region
    soil = args.soil_file if args.soil_file is not None else args.soil
    graph = tessellate(
        args.dem,
        region=region,
        spacing=args.spacing,
        connectivity=args.connectivity,
        max_turn_deg=args.max_turn,
        soil=soil,
        soil_field=args.soil_field,
        soil_table=table,
        soil_codes=_soil_codes(args.soil_codes),
        log=logging.getLogger("ugvplan.tessellate"),
    )
    if args.out.is_file():  # --force given (checked above): a folder replaces the file
        args.out.unlink()
    write_graph(graph, args.out)
    print(
        f"{args.out}: {len(graph.cells)} cells, {len(graph.links)} links, "
        f"{len(graph.maneuvers)} maneuvers"
    )
    return 0
