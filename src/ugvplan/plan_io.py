"""Reading a region's results for planning and writing a plan's outputs.

A plan's folder holds:

* ``hyperpath.parquet`` — the accepted arcs with P, C, D, R, F (see
  :func:`ugvplan.planning.hyperpath_table`);
* ``hyperpath.gpkg`` — layers ``hyperpath_links`` (hex links with flow P > 0, as lines,
  with P and the P-weighted C, D, R of the step into them), ``route`` (the most-preferred
  route), ``alternatives`` (links with flow off that route), ``fastest`` and
  ``worst_case`` (the baselines), ``start`` and ``goal``;
* ``summary.json`` — expected cost, route length/time/exposure, counts and baselines.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import geopandas as gpd
import numpy as np
import pandas as pd
import shapely

from ugvplan.errors import InputError
from ugvplan.files import write_json, write_layers, write_table
from ugvplan.grid import locate_cell
from ugvplan.planning import Plan, PlannerOptions, hyperpath_table, link_flow, plan_mission


@dataclass
class RegionResults:
    """What planning needs from a region's results folder."""

    cells: gpd.GeoDataFrame
    links: pd.DataFrame
    maneuvers: pd.DataFrame
    costs: pd.DataFrame
    half_costs: pd.DataFrame
    risk: pd.DataFrame

    @classmethod
    def read(cls, cells, links, maneuvers, costs, half_costs, risk) -> RegionResults:
        """Read the Parquet files of a region (paths as produced by the workflow)."""
        return cls(
            cells=gpd.read_parquet(cells),
            links=pd.read_parquet(links),
            maneuvers=pd.read_parquet(maneuvers),
            costs=pd.read_parquet(costs),
            half_costs=pd.read_parquet(half_costs),
            risk=pd.read_parquet(risk),
        )

    def cell_risk(self, measure: str = "R") -> np.ndarray:
        """Risk per cell id (the measure the planner used)."""
        out = np.zeros(len(self.cells))
        out[self.risk["cell"].to_numpy()] = self.risk[measure].to_numpy()
        return out


def plan_region_mission(
    res: RegionResults,
    start_xy: tuple[float, float],
    goal_xy: tuple[float, float],
    v_max_mps: float,
    options: PlannerOptions | None = None,
    risk_measure: str = "R",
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
            cells[label] = locate_cell(res.cells, x, y)
        except InputError as exc:
            raise InputError(f"{label}: {exc}") from exc
    plan = plan_mission(
        res.cells,
        res.links,
        res.maneuvers,
        res.costs,
        res.half_costs,
        res.cell_risk(risk_measure),
        cells["start"],
        cells["goal"],
        v_max_mps,
        options,
    )
    plan.summary["start_xy"] = list(start_xy)
    plan.summary["goal_xy"] = list(goal_xy)
    plan.summary["risk_measure"] = risk_measure
    return plan


def _cell_line(cells_xy: np.ndarray, ids) -> shapely.LineString:
    return shapely.linestrings(cells_xy[np.asarray(ids, dtype=np.int64)])


def plan_layers(plan: Plan, cells: gpd.GeoDataFrame, links: pd.DataFrame) -> dict:
    """The GeoPackage layers of a plan (see the module docstring)."""
    crs = cells.crs
    xy = np.column_stack([cells["x"].to_numpy(), cells["y"].to_numpy()])
    flow = link_flow(plan, links)
    lines = shapely.linestrings(
        np.stack([xy[flow["from_cell"].to_numpy()], xy[flow["to_cell"].to_numpy()]], axis=1)
    )
    flow_gdf = gpd.GeoDataFrame(flow, geometry=lines, crs=crs)
    layers = {
        "hyperpath_links": flow_gdf,
        "alternatives": flow_gdf[~flow_gdf["on_route"]].reset_index(drop=True),
    }
    s = plan.summary
    for name, stats in (
        ("route", s["preferred_route"]),
        ("fastest", s["baselines"]["fastest_C"]),
        ("worst_case", s["baselines"]["worst_case_C_plus_D"]),
    ):
        if not stats:
            continue
        attrs = {
            k: [stats[k]]
            for k in (
                "length_m",
                "time_s",
                "worst_time_s",
                "risk_sum",
                "risk_max",
                "exposed_time_s",
            )
        }
        layers[name] = gpd.GeoDataFrame(attrs, geometry=[_cell_line(xy, stats["cells"])], crs=crs)
    for name, cell in (("start", plan.graph.start_cell), ("goal", plan.graph.goal_cell)):
        pt = s[f"{name}_xy"] if f"{name}_xy" in s else xy[cell]
        layers[name] = gpd.GeoDataFrame({"cell": [cell]}, geometry=[shapely.points(pt)], crs=crs)
    return layers


def write_plan(
    plan: Plan,
    cells: gpd.GeoDataFrame,
    links: pd.DataFrame,
    hyperpath_path: str | Path,
    gpkg_path: str | Path,
    summary_path: str | Path,
    extra: dict | None = None,
) -> dict:
    """Write ``hyperpath.parquet``, ``hyperpath.gpkg`` and ``summary.json`` of a plan.

    Returns
    -------
    dict
        The GeoPackage layers (:func:`plan_layers`), e.g. for drawing the map.
    """
    layers = plan_layers(plan, cells, links)
    write_table(hyperpath_table(plan), hyperpath_path)
    write_layers(layers, gpkg_path)
    write_json({**(extra or {}), **plan.summary}, summary_path)
    return layers
