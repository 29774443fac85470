"""Reading a region's results for planning and writing a plan's outputs.

A plan's folder holds:

* ``hyperpath.parquet`` — the accepted planner arcs with P, C, D, p_block, p, cost, F and
  the label of their head (see :func:`ugvplan.plan.planner.hyperpath_table`; with via
  points, every leg's, with its ``leg``);
* ``hyperpath.gpkg`` — layers ``hyperpath_links`` (hex links with flow P > 0, as lines,
  with P and the P-weighted C, D, p_block, p of the step into them), ``most_likely_route``,
  ``alternatives`` (links with flow off that route), the baselines ``fastest_C``
  (on C over every arc), ``fastest_C_allowed`` (on C over the arcs the planner allows) and
  ``fastest_C_plus_D`` (on C + D, allowed arcs), the contingency ``route_if_dry`` and
  ``route_if_wet`` (each soil state's most likely route, with its ``advice``), ``start``
  and ``goal`` (with ``goal_any``: every candidate goal and the ``probability`` that the
  strategy arrives there), and for a mission with via points a ``via`` layer and a
  ``leg`` column in the others (:mod:`ugvplan.plan.legs`);
* ``summary.json`` — the strategy's expected time, delay and exposure, the Spiess–Florian
  objective, the most-likely route and its probability, the baselines, the time–
  exposure trade-off and the ``contingency`` (what to do when the soil turns out dry or
  wet: :class:`ugvplan.plan.planner.StateContingency`);
* ``routes.gpx``, ``routes.kml`` — the most-likely route and the two next likeliest, then
  ``route_if_dry`` and ``route_if_wet``, for GPS units and mission planners (with the
  DEM's elevation and the planned times);
  ``waypoints.csv`` — the most-likely route as waypoints (x, y in the DEM CRS, z, heading,
  planned speed, cumulative time) for a navigation stack;
* ``profile.png`` (with the DEM) — elevation, slope, planned speed, p_block, p and time
  along the most-likely route and the baselines (:mod:`ugvplan.plan.profile`).
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, cast

import geopandas as gpd
import numpy as np
import numpy.typing as npt
import pandas as pd
import shapely

from ugvplan.errors import InputError
from ugvplan.io.files import RERUN, check_table, read_table, write_json, write_layers, write_table
from ugvplan.plan.planner import (
    Plan,
    PlannerOptions,
    PlanningGraph,
    RegionData,
    goal_probabilities,
    hyperpath_table,
    link_flow,
    mission_graph,
    plan_mission,
    plan_on_graph,
    state_costs_read,
)
from ugvplan.terrain.grid import locate_cell, read_graph_files

if TYPE_CHECKING:
    from collections.abc import Iterator, Sequence

    from ugvplan.io.raster import Dem
    from ugvplan.models.vehicle import Vehicle
    from ugvplan.settings import Mission, Point

#: The files of a region's results folder that planning reads, and their columns.
REGION_FILES = {
    "cells": ("grid/cells.parquet", ["cell", "q", "r", "x", "y"]),
    "links": (
        "grid/links.parquet",
        ["link", "from_cell", "to_cell", "length_m", "flank_a", "flank_b", "road_speed_mps"],
    ),
    "maneuvers": ("grid/maneuvers.parquet", ["in_link", "out_link", "via_cell"]),
    # the per-state costs alone: the planner pools them at its own prior
    # (:func:`ugvplan.plan.planner.pooled_costs`), so the tables' pooled columns are not read
    "costs": ("maneuver_costs.parquet", state_costs_read()),
    "half_costs": (
        "half_costs.parquet",
        [*state_costs_read("depart"), *state_costs_read("arrive")],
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
        A file is missing (naming it and the fix), is not a Parquet file, lacks a
        column, holds another number of rows than the graph has maneuvers, links or
        cells, or the two cost tables come from different members (naming the file;
        the fix is to delete it and re-run the workflow).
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
    grid = ("cells", "links", "maneuvers")
    graph = read_graph_files(
        paths["cells"],
        paths["links"],
        paths["maneuvers"],
        geometry=False,
        columns={k: REGION_FILES[k][1] for k in grid},
    )
    # each table holds one row per maneuver, link or cell of the graph
    rows = {
        "costs": (len(graph.maneuvers), "maneuvers"),
        "half_costs": (len(graph.links), "links"),
        "risk": (len(graph.cells), "cells"),
    }
    frames = {}
    for key, (n, what) in rows.items():
        frames[key] = read_table(
            paths[key],
            REGION_FILES[key][1],
            require=["cell"] if key == "risk" else (),
            expect_rows=n,
            rows_of=f"the graph has {n:,} {what}",
        )
    _same_samples(paths["costs"], paths["half_costs"])
    return RegionData(
        graph=graph, costs=frames["costs"], half_costs=frames["half_costs"], risk=frames["risk"]
    )


def _same_samples(costs: str | Path, half_costs: str | Path) -> None:
    """The two cost tables come from the same members (the aggregation writes both)."""
    from ugvplan.models.costs import COSTS_META_KEY, cost_samples

    have = []
    for path in (costs, half_costs):
        with check_table(path) as pf:
            have.append(COSTS_META_KEY in (pf.schema_arrow.metadata or {}))
    if not all(have):  # tables written by hand (tests, notebooks) carry no metadata
        return
    a, b = cost_samples(costs), cost_samples(half_costs)
    if a != b:
        raise InputError(
            f"{half_costs}: aggregated from {b[0]} samples of {len(b[1])} members, "
            f"{Path(costs).name} from {a[0]} of {len(a[1])}; {RERUN}"
        )


def _leg_cells(
    data: RegionData,
    start_xy: Point,
    goal_xy: Point | Sequence[Point],
    labels: tuple[str, str],
) -> tuple[list[int], list[Point], bool]:
    """The cells of a leg's start and goal(s) (``goal_xy`` one point, or several for
    ``goal_any``), the goal points, and whether there are several; ``labels`` name the
    two ends in messages.

    Raises
    ------
    InputError
        A point outside the tessellated region, naming it.
    """
    several = np.ndim(goal_xy) == 2
    given = np.asarray(goal_xy, dtype=np.float64).reshape(-1, 2)
    goals: list[Point] = [(float(x), float(y)) for x, y in given]
    ends: list[tuple[str, Point]] = [(labels[0], start_xy)] + [
        (f"{labels[1]}[{k}]" if several else labels[1], g) for k, g in enumerate(goals)
    ]
    cells = []
    for label, (x, y) in ends:
        try:
            cells.append(locate_cell(data.graph, x, y))
        except InputError as exc:
            raise InputError(f"{label}: {exc}") from exc
    return cells, goals, several


def plan_region_mission(
    data: RegionData,
    start_xy: Point,
    goal_xy: Point | Sequence[Point],
    v_max_mps: float,
    options: PlannerOptions | None = None,
    sweep: bool = True,
    labels: tuple[str, str] = ("start", "goal"),
) -> Plan:
    """Locate the start and goal cells and plan the mission (one leg).

    ``goal_xy`` is one point, or several (``goal_any``: the plan goes to the cheapest).
    ``labels`` name the two ends in messages (``via[0]``, ``goal_any``).

    Raises
    ------
    InputError
        A point outside the tessellated region (naming ``start`` or ``goal``), an
        impassable start/goal cell, or an unreachable goal.
    """
    cells, goals, several = _leg_cells(data, start_xy, goal_xy, labels)
    plan = plan_mission(data, cells[0], cells[1:], v_max_mps, options, sweep=sweep)
    _summarise_points(plan, start_xy, cells, goals, several)
    return plan


def _summarise_points(
    plan: Plan, start_xy: Point, cells: list[int], goals: list[Point], several: bool
) -> None:
    """Put a leg's points in its summary: ``start_xy``, the ``goal_xy`` reached and, with
    several goals (``goal_any``), each one's probability of being where the strategy
    arrives."""
    s = plan.summary
    s["start_xy"] = [float(v) for v in start_xy]
    reached = cells[1:].index(s["goal_cell"])
    s["goal_xy"] = [float(v) for v in goals[reached]]
    if several:
        # where the strategy arrives (goals in one cell share its probability)
        arrive = goal_probabilities(plan.graph, plan.result)
        s["goal_any_xy"] = [[float(v) for v in g] for g in goals]
        s["goal_any"] = [
            {"xy": [float(v) for v in g], "cell": c, "probability": arrive[c]}
            for g, c in zip(goals, cells[1:], strict=True)
        ]


def _legs(mission: Mission) -> list[tuple[str, Point, Point | list[Point], tuple[str, str]]]:
    """Per leg of ``mission``: its name in messages (``leg 2 (via[0] → goal)``, empty for
    a mission of one leg), its start, its goal (several for ``goal_any``) and the names
    of its two ends."""
    names = ["start", *(f"via[{k}]" for k in range(len(mission.via)))]
    last = "goal" if len(mission.goals) == 1 else "goal_any"
    ends = [*names[1:], last]
    one = len(mission.legs) == 1
    return [
        ("" if one else f"leg {k + 1} ({a} → {b})", origin,
         goals[0] if len(goals) == 1 and b != "goal_any" else list(goals), (a, b))
        for k, ((origin, goals), a, b) in enumerate(zip(mission.legs, names, ends, strict=True))
    ]  # fmt: skip


@contextmanager
def _naming_leg(name: str) -> Iterator[None]:
    """Input errors within name the leg ``name`` (as they are for a mission of one leg,
    whose name is empty)."""
    try:
        yield
    except InputError as exc:
        if not name:
            raise
        raise InputError(f"{name}: {exc}") from exc


@dataclass
class _Leg:
    """A leg of a mission as planning goes through it: its name in messages (empty for a
    mission of one leg), its start, its end cells and goals, and its planning graph."""

    name: str
    origin: Point
    cells: list[int]
    goals: list[Point]
    several: bool
    graph: PlanningGraph
    seconds: float


def _leg_graphs(
    data: RegionData,
    mission: Mission,
    v_max_mps: float,
    options: PlannerOptions,
    release_tables: bool = False,
) -> list[_Leg]:
    """Every leg of ``mission`` with its planning graph (errors name the point and, with
    via points, the leg); with ``release_tables`` the region's maneuver tables are dropped
    from ``data`` while the last leg's graph is built (``build_planning_graph``'s
    ``release_tables``, which drops nothing before its own checks pass)."""
    legs = _legs(mission)
    out = []
    for k, (name, origin, target, labels) in enumerate(legs):
        t0 = time.perf_counter()
        last = k == len(legs) - 1
        with _naming_leg(name):
            cells, goals, several = _leg_cells(data, origin, target, labels)
            graph = mission_graph(
                data, cells[0], cells[1:], v_max_mps, options, release_tables and last
            )
        out.append(_Leg(name, origin, cells, goals, several, graph, time.perf_counter() - t0))
    return out


def plan_legs(
    data: RegionData,
    mission: Mission,
    v_max_mps: float,
    options: PlannerOptions | None = None,
    sweep: bool = True,
    release_tables: bool = False,
    keep_states: bool = True,
) -> list[Plan]:
    """Plan a mission leg by leg (:mod:`ugvplan.plan.legs`): one plan per stretch between
    its start, via points and goal (one plan without via points), each summary's
    ``work`` with its ``planning_time_s`` (its graph built and planned).

    Every leg's graph is built first; with ``release_tables`` the region's maneuver
    tables are dropped from ``data`` (:meth:`RegionData.release_arc_tables`) as the last
    leg's graph is built, before any leg is planned: for a caller that plans this one
    mission from ``data`` (on a big region they are the largest part of the memory).
    ``keep_states`` as in :func:`ugvplan.plan.planner.plan_graph`.

    Raises
    ------
    InputError
        As :func:`plan_region_mission`, naming the point (``via[1]``, ``goal_any[0]``)
        and, with via points, the leg.
    """
    options = options or PlannerOptions()
    legs = _leg_graphs(data, mission, v_max_mps, options, release_tables)
    plans = []
    for leg in legs:
        t0 = time.perf_counter()
        with _naming_leg(leg.name):
            plan = plan_on_graph(leg.graph, data.links, options, sweep, keep_states)
        _summarise_points(plan, leg.origin, leg.cells, leg.goals, leg.several)
        plan.summary["work"]["planning_time_s"] = leg.seconds + time.perf_counter() - t0
        plans.append(plan)
    return plans


def leg_graphs(
    data: RegionData, mission: Mission, v_max_mps: float, options: PlannerOptions
) -> list[PlanningGraph]:
    """The planning graph of each leg of ``mission``, the graphs that :func:`plan_legs`
    plans (:func:`ugvplan.plan.planner.plan_graph` plans each as it does, bar the
    summary's road shares and points). Once they are built, the region's tables are no
    longer needed: the evaluation drops them before planning, its largest saving on a
    big region.

    Raises
    ------
    InputError
        As :func:`plan_legs`, for what is known before planning (a point outside the
        region, an impassable start or goal).
    """
    return [leg.graph for leg in _leg_graphs(data, mission, v_max_mps, options)]


def _cell_line(cells_xy: np.ndarray, ids: npt.ArrayLike) -> shapely.LineString:
    return cast(shapely.LineString, shapely.linestrings(cells_xy[np.asarray(ids, dtype=np.int64)]))


#: Routes exported for the vehicle: the most-likely route and the next likeliest.
EXPORT_ROUTES = 3


def export_routes(
    plan: Plan, data: RegionData, k: int = EXPORT_ROUTES, dem: Dem | None = None
) -> list:
    """The ``k`` likeliest routes of a plan, then the most likely route of each soil state
    (``route_if_dry``, ``route_if_wet``: the contingency), as
    :class:`ugvplan.io.route_export.ExportRoute`.

    A route's vertices are the start, the centres of the cells it crosses and the goal;
    the cumulative planned (undelayed) time at a cell centre splits each maneuver's C in
    proportion to the length before and after the centre. With ``dem``, each vertex's
    ``z`` is the DEM there (bilinear, as in :func:`ugvplan.plan.profile.route_profile`).
    """
    from ugvplan.io.raster import bilinear
    from ugvplan.io.route_export import ExportRoute
    from ugvplan.plan.planner import likely_routes, route_goal

    x, y = data.cells["x"].to_numpy(), data.cells["y"].to_numpy()
    llen = data.links["length_m"].to_numpy(np.float64)
    n_links = len(data.links)

    def export(g: PlanningGraph, arcs: np.ndarray, name: str, description: str) -> ExportRoute:
        t_in = np.where(
            g.tail[arcs] < n_links, 0.5 * llen[np.minimum(g.tail[arcs], n_links - 1)], 0
        )
        t_out = np.where(
            g.head[arcs] < n_links, 0.5 * llen[np.minimum(g.head[arcs], n_links - 1)], 0
        )
        c = g.C[arcs].astype(np.float64)
        before = np.where(t_in + t_out > 0, c * t_in / np.maximum(t_in + t_out, 1e-12), 0.0)
        # the vertex of arc i (its main cell) is reached after `before` of it
        cells = [int(g.start_cell), *(int(v) for v in g.via_cell[arcs[1:-1]]), route_goal(g, arcs)]
        times = [0.0]
        elapsed = 0.0
        for i in range(1, arcs.size):
            elapsed += (c[i - 1] - before[i - 1]) + before[i]
            times.append(elapsed)
        times[-1] = float(c.sum())
        xy = np.column_stack([x[cells], y[cells]])
        return ExportRoute(
            name=name,
            xy=xy,
            time_s=np.asarray(times),
            description=description,
            z=None if dem is None else bilinear(dem.z, dem.transform, xy[:, 0], xy[:, 1]),
        )

    routes = []
    for rank, (prob, arcs) in enumerate(likely_routes(plan.graph, plan.result, k)):
        name = "most_likely_route" if rank == 0 else f"alternative_{rank}"
        routes.append(
            export(plan.graph, arcs, name, f"driven with probability {prob:.3g} under the strategy")
        )
    # the contingency: each soil state's most likely route, timed on that state's costs
    advice = plan.summary.get("contingency", {})
    for state, sp in plan.states.items():
        if sp.route_arcs.size:
            routes.append(
                export(sp.graph, sp.route_arcs, f"route_if_{state}", advice.get(f"if_{state}", ""))
            )
    return routes


ROUTE_LAYERS = ("most_likely_route", "fastest_C", "fastest_C_allowed", "fastest_C_plus_D")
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
    contingency = s.get("contingency", {})
    for state in ("dry", "wet"):
        stats = contingency.get(state, {}).get("most_likely_route")
        if stats:
            attrs = {k: [stats[k]] for k in _ROUTE_FIELDS}
            attrs["advice"] = [contingency[f"if_{state}"]]
            line = _cell_line(xy, stats["cells"])
            layers[f"route_if_{state}"] = gpd.GeoDataFrame(attrs, geometry=[line], crs=crs)
    for name, cell in (("start", plan.graph.start_cell), ("goal", plan.graph.goal_cell)):
        pt = s.get(f"{name}_xy", xy[cell])
        layers[name] = gpd.GeoDataFrame({"cell": [cell]}, geometry=[shapely.points(pt)], crs=crs)
    if "goal_any" in s:  # every candidate goal, with the chance the strategy arrives there
        goals = s["goal_any"]
        layers["goal"] = gpd.GeoDataFrame(
            {"cell": [g["cell"] for g in goals], "probability": [g["probability"] for g in goals]},
            geometry=shapely.points([g["xy"] for g in goals]),
            crs=crs,
        )
    return layers


def mission_layers(legs: Sequence[Plan], data: RegionData) -> dict:
    """The GeoPackage layers of a mission: :func:`plan_layers` of its one leg, or of each
    leg joined with a 1-based ``leg`` column (:func:`ugvplan.plan.legs.join_tables`), the
    mission's ``start`` and ``goal`` and a ``via`` layer of its via points."""
    per_leg = [plan_layers(p, data) for p in legs]
    if len(per_leg) == 1:
        return per_leg[0]
    layers = {}
    for name in dict.fromkeys(n for leg in per_leg for n in leg):
        if name in ("start", "goal"):
            continue
        parts = [leg[name].assign(leg=k + 1) for k, leg in enumerate(per_leg) if name in leg]
        frame = pd.concat(parts, ignore_index=True)
        layers[name] = gpd.GeoDataFrame(
            frame[["leg", *[c for c in frame.columns if c != "leg"]]], crs=data.crs
        )
    via = pd.concat([leg["start"] for leg in per_leg[1:]], ignore_index=True)
    layers["start"] = per_leg[0]["start"]
    layers["via"] = gpd.GeoDataFrame(via.assign(order=np.arange(1, len(via) + 1)), crs=data.crs)
    layers["goal"] = per_leg[-1]["goal"]
    return layers


def mission_routes(legs: Sequence[Plan], data: RegionData, dem: Dem | None = None) -> list:
    """:func:`export_routes` of a mission: of its one leg, or each route joined end to end
    over the legs (the via point once; times carried on), for the routes every leg has."""
    from ugvplan.io.route_export import ExportRoute

    per_leg = [{r.name: r for r in export_routes(p, data, dem=dem)} for p in legs]
    if len(per_leg) == 1:
        return list(per_leg[0].values())
    out = []
    for name in [n for n in per_leg[0] if all(n in leg for leg in per_leg)]:
        parts = [leg[name] for leg in per_leg]
        xy, times, z = [parts[0].xy], [parts[0].time_s], [parts[0].z]
        for part in parts[1:]:
            xy.append(part.xy[1:])
            times.append(part.time_s[1:] + times[-1][-1])
            z.append(None if part.z is None else part.z[1:])
        out.append(
            ExportRoute(
                name=name,
                xy=np.concatenate(xy),
                time_s=np.concatenate(times),
                description="; ".join(f"leg {k + 1}: {p.description}" for k, p in enumerate(parts)),
                z=None if any(v is None for v in z) else np.concatenate(z),
            )
        )
    return out


def mission_profiles(legs: Sequence[Plan], data: RegionData, dem: Dem) -> dict[str, pd.DataFrame]:
    """:func:`ugvplan.plan.profile.route_profiles` of a mission: per route, the legs'
    profiles end to end (distance and time carried on, a ``leg`` column)."""
    from ugvplan.plan.profile import route_profiles

    per_leg = [route_profiles(p, data, dem) for p in legs]
    if len(per_leg) == 1:
        return per_leg[0]
    out = {}
    for name in [n for n in per_leg[0] if all(n in leg for leg in per_leg)]:
        parts, dist, time = [], 0.0, 0.0
        for k, leg in enumerate(per_leg):
            part = leg[name].assign(leg=k + 1)
            part["distance_m"] += dist
            part["time_s"] += time
            dist, time = float(part["distance_m"].iloc[-1]), float(part["time_s"].iloc[-1])
            parts.append(part if k == len(per_leg) - 1 else part.iloc[:-1])
        out[name] = pd.concat(parts, ignore_index=True)
    return out


def write_plan(
    plan: Plan | Sequence[Plan],
    data: RegionData,
    out_dir: str | Path,
    extra: dict | None = None,
    dem: Dem | None = None,
) -> dict[str, gpd.GeoDataFrame]:
    """Write ``hyperpath.parquet``, ``hyperpath.gpkg``, the route exports and
    ``summary.json`` of a plan, or of a mission's legs (:mod:`ugvplan.plan.legs`), into
    ``out_dir``; with ``dem``, the exports carry its elevations and ``profile.png`` is
    drawn.

    Returns
    -------
    dict
        The GeoPackage layers (:func:`mission_layers`), e.g. for drawing the map.
    """
    from ugvplan.io.qgis_styles import hyperpath_styles
    from ugvplan.io.route_export import write_gpx, write_kml, write_waypoints_csv
    from ugvplan.plan.legs import join_tables, mission_summary

    legs = [plan] if isinstance(plan, Plan) else list(plan)
    out = Path(out_dir)
    layers = mission_layers(legs, data)
    write_table(join_tables([hyperpath_table(p) for p in legs]), out / "hyperpath.parquet")
    write_layers(layers, out / "hyperpath.gpkg", styles=hyperpath_styles())
    routes = mission_routes(legs, data, dem=dem)
    write_gpx(routes, data.crs, out / "routes.gpx")
    write_kml(routes, data.crs, out / "routes.kml")
    write_waypoints_csv(routes[0], out / "waypoints.csv")
    if dem is not None:
        from ugvplan.figures.profile import profile_figure

        profile_figure(mission_profiles(legs, data, dem), out / "profile.png")
    write_json({**(extra or {}), **mission_summary(legs)}, out / "summary.json")
    return layers


class MapBase:
    """What a plan's map draws besides the plan: the DEM, the cells (with their no-go
    flag), the observers and the roads, from the region's files (``observers`` may be
    absent).

    The files are read on first use (:meth:`load`, which :func:`plan_and_write` calls
    once the mission is planned) and kept: a job that plans one mission reads them after
    the region's tables and the plan's searches are gone (on the whole tile 0.8 GB that
    the graph's build does not then hold); a batch loads them once before its missions.

    Raises
    ------
    InputError
        The DEM or the cells file is not there (when made, before any planning).
    """

    def __init__(
        self, dem: str | Path, cells: str | Path, observers: str | Path | None, data: RegionData
    ) -> None:
        self.dem_path = Path(dem)
        self.cells_path = Path(cells)
        for what, path in (("DEM", self.dem_path), ("cells file", self.cells_path)):
            if not path.is_file():
                raise InputError(f"{path}: the map's {what} is not there; give its path")
        self.observers_path = None if observers is None else Path(observers)
        self._data = data  # its links give the roads (its graph, not a reference to it:
        # releasing the tables replaces the graph)

    def load(self) -> None:
        """Read every file now: an unreadable one fails here, before a plan folder is
        written."""
        for name in ("dem", "cells", "observers", "roads"):
            getattr(self, name)

    @cached_property
    def dem(self) -> Dem:
        from ugvplan.io.raster import read_dem

        return read_dem(self.dem_path)

    @cached_property
    def cells(self) -> gpd.GeoDataFrame:
        return gpd.read_parquet(self.cells_path, columns=["cell", "no_go", "geometry"])

    @cached_property
    def observers(self) -> pd.DataFrame | None:
        if self.observers_path is None or not self.observers_path.exists():
            return None
        return pd.read_parquet(self.observers_path)

    @cached_property
    def roads(self) -> np.ndarray | None:
        from ugvplan.figures.maps import road_segments

        return road_segments(self._data.graph)


def plan_and_write(
    data: RegionData,
    mission: Mission,
    vehicle: Vehicle,
    options: PlannerOptions,
    out_dir: str | Path,
    extra: dict,
    base: MapBase | None = None,
    release_tables: bool = False,
) -> dict:
    """Plan one mission and write everything a plan folder holds: the hyperpath (one per
    leg with via points), its layers, the route exports, ``summary.json`` (with
    ``planning_time_s``), the trade-off figure and, with ``base``, the map, the route
    profiles (``profile.png``) and the DEM's elevations in the route exports. The one
    home of "plan a mission and write it", used by the ``plan`` and ``plan_batch`` rules
    and by ``ugvplan plan``.

    Parameters
    ----------
    data : RegionData
    mission : Mission
        Start, via points and goal (or goals) in the DEM CRS.
    vehicle : Vehicle
        Its top speed bounds the A* heuristic.
    options : PlannerOptions
    out_dir : path
        The plan folder (created if missing).
    extra : dict
        Keys put first in the summary (``region``, ``mission``, ``vehicle``, …).
    base : MapBase, optional
        What the map draws besides the plan, and the DEM; without it no ``map.png`` and
        no ``profile.png`` are drawn and the exports carry no elevation.
    release_tables : bool
        Drop the region's maneuver tables from ``data`` once the mission's graphs are
        built (:func:`plan_legs`): for a caller that plans this one mission (the ``plan``
        rule, ``ugvplan plan``), whose memory on a big region they are the largest part of.

    Returns
    -------
    dict
        The summary as written.

    Raises
    ------
    InputError
        A point outside the region, an impassable start or goal, an unreachable goal
        (naming the point and the leg).
    """
    from ugvplan.figures.maps import hyperpath_map
    from ugvplan.figures.tradeoff import tradeoff_figure
    from ugvplan.plan.legs import mission_summary

    out = Path(out_dir)
    # planned to be written: of each soil state its route alone, and before the writing
    # nothing of the searches
    legs = plan_legs(
        data, mission, vehicle.v_max_mps, options, release_tables=release_tables, keep_states=False
    )
    for leg in legs:
        leg.release_search()
    if base is not None:
        base.load()
    layers = write_plan(legs, data, out, extra=extra, dem=None if base is None else base.dem)
    summary = {**extra, **mission_summary(legs)}
    tradeoff_figure(summary, out / "tradeoff.png")
    if base is not None:
        hyperpath_map(
            base.dem,
            base.cells,
            layers,
            data.risk,
            base.observers,
            summary,
            out / "map.png",
            roads=base.roads,
        )
    return summary


def missions_table(plans_dir: str | Path, missions: dict[str, str]) -> pd.DataFrame:
    """One row per mission: source, status, the strategy's figures and the evaluation's.

    Parameters
    ----------
    plans_dir : path
        ``results/<region>/plans``.
    missions : dict
        Mission name → its source (``"config"`` or ``"missions_file"``).

    Returns
    -------
    DataFrame
        ``mission, source, status, expected_time_s, expected_exposure_s,
        p_uses_sometimes_impassable, most_likely_probability, road_share, sf_cost``, and
        when evaluated ``arrived_fraction``, ``time_mean_s``, ``exposure_mean_s`` of
        ``hyperpath_belief`` (the default strategy), ``hyperpath_adaptive`` and
        ``fastest_C`` (each present in the evaluation); ``error`` for failed ones.
    """
    import json

    rows = []
    for name, source in missions.items():
        folder = Path(plans_dir) / name
        row = {"mission": name, "source": source}
        summary = folder / "summary.json"
        if not summary.exists():
            rows.append({**row, "status": "missing"})
            continue
        s = json.loads(summary.read_text())
        row["status"] = s.get("status")
        if s.get("status") != "ok":
            row["error"] = s.get("error")
            rows.append(row)
            continue
        st, ml = s["strategy"], s["most_likely_route"]
        row.update(
            expected_time_s=st["expected_time_s"],
            expected_exposure_s=st["expected_exposure_s"],
            p_uses_sometimes_impassable=st["p_uses_sometimes_impassable"],
            most_likely_probability=ml.get("probability"),
            road_share=ml.get("road_share", 0.0),
            sf_cost=s["sf_cost"],
        )
        ev = folder / "evaluation.json"
        if ev.exists():
            m = json.loads(ev.read_text())["strategies"]
            for strategy in ("hyperpath_belief", "hyperpath_adaptive", "fastest_C"):
                for key in ("arrived_fraction", "time_mean_s", "exposure_mean_s"):
                    if strategy in m:
                        row[f"{strategy}_{key}"] = m[strategy][key]
        rows.append(row)
    return pd.DataFrame(rows)
