"""Reading a region's results for planning and writing a plan's outputs.

A plan's folder holds:

* ``hyperpath.parquet`` — the accepted planner arcs with P, C, D, p_block, p, cost, F and
  the label of their head (see :func:`ugvplan.planning.hyperpath_table`);
* ``hyperpath.gpkg`` — layers ``hyperpath_links`` (hex links with flow P > 0, as lines,
  with P and the P-weighted C, D, p_block, p of the step into them), ``most_likely_route``,
  ``alternatives`` (links with flow off that route), the baselines ``fastest_C``,
  ``fastest_C_plus_D`` and ``fastest_C_unrestricted``, ``start`` and ``goal``;
* ``summary.json`` — the strategy's expected time, delay and exposure, the Spiess–Florian
  objective, the most-likely route and its probability, the baselines and the time–
  exposure trade-off.
"""

from __future__ import annotations

from pathlib import Path

import geopandas as gpd
import numpy as np
import shapely

from ugvplan.errors import InputError
from ugvplan.files import read_table, write_json, write_layers, write_table
from ugvplan.grid import geoparquet_crs, locate_cell
from ugvplan.planning import (
    Plan,
    PlannerOptions,
    RegionData,
    hyperpath_table,
    link_flow,
    plan_mission,
)

#: The files of a region's results folder that planning reads, and their columns.
REGION_FILES = {
    "cells": ("grid/cells.parquet", ["cell", "q", "r", "x", "y"]),
    "links": (
        "grid/links.parquet",
        ["link", "from_cell", "to_cell", "length_m", "flank_a", "flank_b"],
    ),
    "maneuvers": ("grid/maneuvers.parquet", ["in_link", "out_link", "via_cell"]),
    "costs": ("maneuver_costs.parquet", ["C_s", "D_s", "p_block"]),
    "half_costs": (
        "half_costs.parquet",
        [
            "C_depart_s",
            "D_depart_s",
            "p_block_depart",
            "C_arrive_s",
            "D_arrive_s",
            "p_block_arrive",
        ],
    ),
    "risk": ("risk.parquet", None),
}


def read_region(paths: dict[str, str | Path] | str | Path) -> RegionData:
    """Read what planning needs, only the columns it needs.

    Parameters
    ----------
    paths : dict or path
        Either a results folder (``results/<region>``) or a mapping of the keys of
        :data:`REGION_FILES` to files.

    Raises
    ------
    InputError
        A file is missing (naming it and the fix) or lacks a column.
    """
    if not isinstance(paths, dict):
        base = Path(paths)
        paths = {k: base / rel for k, (rel, _) in REGION_FILES.items()}
    missing = [str(p) for p in paths.values() if not Path(p).exists()]
    if missing:
        raise InputError(
            f"not a computed region (missing {', '.join(missing)}); run the workflow for the "
            "region first"
        )
    frames = {}
    for key, (_rel, cols) in REGION_FILES.items():
        path = paths[key]
        try:
            frames[key] = read_table(path, cols)
        except (KeyError, ValueError, OSError) as exc:
            raise InputError(f"{path}: cannot read the columns {cols} ({exc})") from exc
    return RegionData(crs=geoparquet_crs(paths["cells"]), **frames)


def plan_region_mission(
    data: RegionData,
    start_xy: tuple[float, float],
    goal_xy: tuple[float, float],
    v_max_mps: float,
    options: PlannerOptions | None = None,
    sweep: bool = True,
) -> Plan:
    """Locate the start and goal cells and plan the mission.

    Raises
    ------
    InputError
        A point outside the tessellated region (naming ``start`` or ``goal``), an
        impassable start/goal cell, or an unreachable goal.
    """
    cells = {}
    for label, (x, y) in (("start", start_xy), ("goal", goal_xy)):
        try:
            cells[label] = locate_cell(data.cells, x, y)
        except InputError as exc:
            raise InputError(f"{label}: {exc}") from exc
    plan = plan_mission(data, cells["start"], cells["goal"], v_max_mps, options, sweep=sweep)
    plan.summary["start_xy"] = [float(v) for v in start_xy]
    plan.summary["goal_xy"] = [float(v) for v in goal_xy]
    return plan


def _cell_line(cells_xy: np.ndarray, ids) -> shapely.LineString:
    return shapely.linestrings(cells_xy[np.asarray(ids, dtype=np.int64)])


ROUTE_LAYERS = ("most_likely_route", "fastest_C", "fastest_C_plus_D", "fastest_C_unrestricted")
_ROUTE_FIELDS = ("length_m", "time_s", "worst_time_s", "exposure_s", "risk_max", "p_blocked")


def plan_layers(plan: Plan, data: RegionData) -> dict:
    """The GeoPackage layers of a plan (see the module docstring)."""
    crs = data.crs
    xy = np.column_stack([data.cells["x"].to_numpy(), data.cells["y"].to_numpy()])
    flow = link_flow(plan, data.links)
    lines = shapely.linestrings(
        np.stack([xy[flow["from_cell"].to_numpy()], xy[flow["to_cell"].to_numpy()]], axis=1)
    )
    flow_gdf = gpd.GeoDataFrame(flow, geometry=lines, crs=crs)
    layers = {
        "hyperpath_links": flow_gdf,
        "alternatives": flow_gdf[~flow_gdf["on_route"]].reset_index(drop=True),
    }
    s = plan.summary
    routes = {"most_likely_route": s["most_likely_route"], **s["baselines"]}
    for name in ROUTE_LAYERS:
        stats = routes.get(name)
        if not stats:
            continue
        attrs = {k: [stats[k]] for k in _ROUTE_FIELDS}
        layers[name] = gpd.GeoDataFrame(attrs, geometry=[_cell_line(xy, stats["cells"])], crs=crs)
    for name, cell in (("start", plan.graph.start_cell), ("goal", plan.graph.goal_cell)):
        pt = s.get(f"{name}_xy", xy[cell])
        layers[name] = gpd.GeoDataFrame({"cell": [cell]}, geometry=[shapely.points(pt)], crs=crs)
    return layers


def write_plan(plan: Plan, data: RegionData, out_dir: str | Path, extra: dict | None = None):
    """Write ``hyperpath.parquet``, ``hyperpath.gpkg`` and ``summary.json`` into ``out_dir``.

    Returns
    -------
    dict
        The GeoPackage layers (:func:`plan_layers`), e.g. for drawing the map.
    """
    out = Path(out_dir)
    layers = plan_layers(plan, data)
    write_table(hyperpath_table(plan), out / "hyperpath.parquet")
    write_layers(layers, out / "hyperpath.gpkg")
    write_json({**(extra or {}), **plan.summary}, out / "summary.json")
    return layers
