"""``ugvplan plan``: plan an ad-hoc mission on a region the workflow has computed.

The workflow plans the missions of the config; this command plans any other (start, goal)
on the same results without touching the config, e.g. while exploring in QGIS::

    ugvplan plan results/mn_lidar --start 429300 5150530 --goal 429600 5150840 --out plan1

``--via X Y`` (repeated, in driving order) plans one leg per stretch; ``--goal`` given
more than once plans to the cheapest of those goals (the config's ``goal_any``).

Every planner option defaults to the value of :class:`ugvplan.plan.planner.PlannerOptions`
(the workflow's defaults); ``ugvplan evaluate results/mn_lidar --plan plan1`` then drives
the plan's strategies through held-out terrain.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ugvplan.commands.outputs import add_force, check_out_folder
from ugvplan.errors import InputError
from ugvplan.models.risk import MEASURES
from ugvplan.plan.planner import POLICIES, RISK_MODELS

#: The files a plan folder holds (what --force replaces).
OUTPUTS = (
    "hyperpath.parquet",
    "hyperpath.gpkg",
    "summary.json",
    "tradeoff.png",
    "map.png",
    "profile.png",
    "routes.gpx",
    "routes.kml",
    "waypoints.csv",
)

#: Command-line flag → PlannerOptions field, with its type.
_OPTIONS = {
    "risk_model": str,
    "risk_measure": str,
    "exposure_weight": float,
    "sometimes_impassable": str,
    "max_block_probability": float,
    "block_price": float,
    "delay_floor_s": float,
    "delay_ref_s": float,
    "w_risk": float,
    "w_delay": float,
    "heuristic": str,
}


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``plan`` sub-command to ``subparsers`` and set its ``func``."""
    p = subparsers.add_parser(
        "plan",
        help="plan a mission (hyperpath) on a region computed by the workflow",
        description=(
            "Reads a region's results folder (results/<region>: grid/, maneuver_costs, "
            "half_costs, risk) and writes hyperpath.parquet, hyperpath.gpkg, summary.json, "
            "routes.gpx, routes.kml, waypoints.csv, tradeoff.png and, with --dem, map.png and "
            "profile.png (and elevations in the route exports) into --out. Prints the summary's "
            "strategy block as JSON. Options left out take the workflow's defaults."
        ),
    )
    p.add_argument("region_dir", help="the region's results folder, e.g. results/mn_lidar")
    p.add_argument("--start", nargs=2, type=float, metavar=("X", "Y"), required=True)
    p.add_argument(
        "--goal",
        nargs=2,
        type=float,
        metavar=("X", "Y"),
        action="append",
        required=True,
        help="the goal; given more than once, the plan goes to the cheapest of them",
    )
    p.add_argument(
        "--via",
        nargs=2,
        type=float,
        metavar=("X", "Y"),
        action="append",
        default=[],
        help="a point to drive through (repeat for several, in driving order): one leg each",
    )
    p.add_argument(
        "--lonlat",
        action="store_true",
        help="--start, --via and --goal are WGS 84 longitude, latitude",
    )
    p.add_argument(
        "--vehicle",
        default=None,
        help="vehicle profile (name or YAML file) for the top speed of the heuristic; default "
        "the region's (from region.json), else hmmwv",
    )
    p.add_argument("--risk-model", choices=RISK_MODELS)
    p.add_argument(
        "--risk-measure", choices=MEASURES, help="the per-cell risk the planner reads (p_any)"
    )
    p.add_argument("--exposure-weight", type=float, help="seconds accepted per second in view")
    p.add_argument(
        "--tradeoff", type=float, nargs="*", metavar="LAMBDA", help="the trade-off sweep"
    )
    p.add_argument("--sometimes-impassable", choices=POLICIES)
    p.add_argument("--max-block-probability", type=float)
    p.add_argument(
        "--block-price", type=float, help="seconds of cost per second of C per unit p_block"
    )
    p.add_argument("--delay-floor", dest="delay_floor_s", type=float)
    p.add_argument("--delay-ref", dest="delay_ref_s", type=float)
    p.add_argument("--w-risk", type=float, help="exponent of (1 - R), thesis model")
    p.add_argument("--w-delay", type=float, help="exponent of the delay")
    p.add_argument("--heuristic", choices=("euclidean", "none"))
    p.add_argument(
        "--dem",
        help="the region's DEM, to draw map.png and profile.png and give the route exports "
        "elevations; default the DEM region.json names (neither without either)",
    )
    p.add_argument("--out", required=True, type=Path, help="output folder")
    add_force(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the command; return the exit code."""
    from ugvplan.io.missions_file import crs_label, lonlat_to_crs
    from ugvplan.models.vehicle import load_vehicle
    from ugvplan.plan.mission import MapBase, plan_and_write, read_region
    from ugvplan.plan.planner import PlannerOptions
    from ugvplan.settings import Mission, RegionSettings

    base = Path(args.region_dir)
    out: Path = args.out
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: is a file; give a folder")
    check_out_folder(out, OUTPUTS, args.force)
    data = read_region(base)
    points = {"start": [args.start], "via": args.via, "goal": args.goal}
    if args.lonlat:
        if data.crs is None:
            raise InputError(
                f"{base}: the region's cells have no CRS; give --start and --goal as x, y"
            )
        fix = f"if they are x, y in the region's CRS {crs_label(data.crs)}, drop --lonlat"
        points = {
            flag: [lonlat_to_crs(x, y, data.crs, f"--{flag}", fix) for x, y in given]
            for flag, given in points.items()
        }
    mission = Mission(
        start=tuple(points["start"][0]),
        goals=tuple(tuple(g) for g in points["goal"]),
        via=tuple(tuple(v) for v in points["via"]),
    )
    settings_path = base / "region.json"
    region = RegionSettings.read(settings_path) if settings_path.exists() else None
    vehicle_name = args.vehicle or (region.vehicle if region else None)
    vehicle = load_vehicle(vehicle_name or "hmmwv")
    block = {k: getattr(args, k) for k in _OPTIONS if getattr(args, k) is not None}
    if args.tradeoff is not None:
        block["tradeoff_weights"] = tuple(args.tradeoff)
    options = PlannerOptions.from_config(block)
    dem = args.dem or (region.dem if region and Path(region.dem).exists() else None)
    map_base = (
        MapBase(dem, base / "grid" / "cells.parquet", base / "observers.parquet", data)
        if dem
        else None
    )
    extra = {
        "region": base.name,
        "region_dir": str(base.resolve()),
        "mission": out.name,
        "vehicle": vehicle.name,
    }
    summary = plan_and_write(
        data, mission, vehicle, options, out, extra, map_base, release_tables=True
    )
    printed = {
        "status": summary["status"],
        "sf_cost": summary["sf_cost"],
        "strategy": summary["strategy"],
        "most_likely_route": {
            k: v for k, v in summary["most_likely_route"].items() if k != "cells"
        },
    }
    print(json.dumps(printed, indent=2))
    return 0
