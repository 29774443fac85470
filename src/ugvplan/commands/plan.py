"""``ugvplan plan``: plan an ad-hoc mission on a region the workflow has computed.

The workflow plans the missions of the config; this command plans any other (start, goal)
on the same results without touching the config, e.g. while exploring in QGIS::

    ugvplan plan results/mn_lidar --start 429300 5150530 --goal 429600 5150840 --out plan1
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ugvplan.errors import InputError

_FILES = (
    "grid/cells.parquet",
    "grid/links.parquet",
    "grid/maneuvers.parquet",
    "maneuver_costs.parquet",
    "half_costs.parquet",
    "risk.parquet",
)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``plan`` sub-command to ``subparsers`` and set its ``func``."""
    p = subparsers.add_parser(
        "plan",
        help="plan a mission (hyperpath) on a region computed by the workflow",
        description=(
            "Reads a region's results folder (results/<region>: grid/, maneuver_costs, "
            "half_costs, risk) and writes hyperpath.parquet, hyperpath.gpkg, summary.json "
            "and, with --dem, map.png into --out. Prints the summary as JSON."
        ),
    )
    p.add_argument("region_dir", help="the region's results folder, e.g. results/mn_lidar")
    p.add_argument("--start", nargs=2, type=float, metavar=("X", "Y"), required=True)
    p.add_argument("--goal", nargs=2, type=float, metavar=("X", "Y"), required=True)
    p.add_argument(
        "--lonlat", action="store_true", help="--start and --goal are WGS 84 longitude, latitude"
    )
    p.add_argument(
        "--vehicle",
        default="hmmwv",
        help="vehicle profile (name or YAML file) for the top speed of the "
        "heuristic; use the one the region's costs were computed with (hmmwv)",
    )
    p.add_argument(
        "--risk-measure",
        choices=("R", "p_mean", "p_any"),
        default="R",
        help="which visibility risk feeds the planner (R)",
    )
    p.add_argument("--w-risk", type=float, default=1.0, help="exponent of (1 - R) in F (1)")
    p.add_argument("--w-delay", type=float, default=1.0, help="exponent of D in F (1)")
    p.add_argument("--heuristic", choices=("euclidean", "none"), default="euclidean")
    p.add_argument("--delay-floor", type=float, default=0.0, help="floor on D in seconds (0)")
    p.add_argument(
        "--sometimes-impassable",
        choices=("forbid", "finite_delay"),
        default="forbid",
        help="maneuvers impassable in some samples: forbid (F = 0) or use D over the "
        "samples where they are passable (forbid)",
    )
    p.add_argument("--dem", help="the region's DEM, to draw map.png")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the command; return the exit code."""
    import pandas as pd
    from pyproj import Transformer

    from ugvplan.costs import attach_risk
    from ugvplan.figures.maps import hyperpath_map
    from ugvplan.plan_io import RegionResults, plan_region_mission, write_plan
    from ugvplan.planning import PlannerOptions
    from ugvplan.raster import read_dem
    from ugvplan.vehicle import load_vehicle

    base = Path(args.region_dir)
    missing = [f for f in _FILES if not (base / f).exists()]
    if missing:
        raise InputError(
            f"{base}: not a computed region folder (missing {', '.join(missing)}); run the "
            f"workflow for the region first"
        )
    res = RegionResults.read(*(base / f for f in _FILES))
    res.costs = attach_risk(
        res.costs.drop(columns="R"), res.maneuvers, res.risk, column=args.risk_measure
    )
    start, goal = tuple(args.start), tuple(args.goal)
    if args.lonlat:
        to_crs = Transformer.from_crs("EPSG:4326", res.cells.crs, always_xy=True)
        start, goal = to_crs.transform(*start), to_crs.transform(*goal)
    vehicle = load_vehicle(args.vehicle)
    options = PlannerOptions(
        w_risk=args.w_risk,
        w_delay=args.w_delay,
        heuristic=args.heuristic,
        delay_floor_s=args.delay_floor,
        sometimes_impassable=args.sometimes_impassable,
    )
    plan = plan_region_mission(res, start, goal, vehicle.v_max_mps, options, args.risk_measure)
    out = Path(args.out)
    layers = write_plan(
        plan,
        res.cells,
        res.links,
        out / "hyperpath.parquet",
        out / "hyperpath.gpkg",
        out / "summary.json",
        extra={"region_dir": str(base), "vehicle": vehicle.name},
    )
    if args.dem:
        observers = base / "observers.parquet"
        obs = pd.read_parquet(observers) if observers.exists() else None
        hyperpath_map(
            read_dem(args.dem),
            res.cells,
            layers,
            res.risk,
            obs,
            {"region": base.name, "mission": out.name, **plan.summary},
            out / "map.png",
            args.risk_measure,
        )
    summary = {k: v for k, v in plan.summary.items() if k not in ("preferred_route", "baselines")}
    summary["route_time_s"] = plan.summary["preferred_route"]["time_s"]
    summary["route_length_m"] = plan.summary["preferred_route"]["length_m"]
    print(json.dumps(summary, indent=2))
    return 0
