"""Profiles of a plan's routes along distance: elevation, slope, planned speed, risk, time.

A route (planner arcs from the virtual origin to the virtual destination) passes, in
order, the start cell's centre, the midpoint of every hex link it drives and the centre
of every cell it crosses, and the goal cell's centre: these are the profile's points. The
elevation is the DEM at each point (bilinear, :func:`ugvplan.io.raster.bilinear`); the
other values belong to the segment (half a hex link) that leaves a point, which lies in
one planner arc.

**Planned speed** is the arc's horizontal length over its ``C``, the undelayed time: the
fastest passable time over the Monte Carlo samples of every member, dry and wet
(``C_s`` of ``maneuver_costs.parquet``; ``docs/models/planner.md``, "C, D and
p_block"). The plan keeps no separate dry
and wet times, so the profile has one speed: the one the plan's times assume.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from ugvplan.plan.planner import KIND_MANEUVER

if TYPE_CHECKING:
    from ugvplan.io.raster import Dem
    from ugvplan.plan.planner import Plan, RegionData

#: The routes profiled, in drawing order: the most-likely route and the baselines.
PROFILE_ROUTES = ("most_likely_route", "fastest_C", "fastest_C_allowed", "fastest_C_plus_D")

#: Columns of :func:`route_profile`.
PROFILE_COLUMNS = (
    "distance_m",
    "x",
    "y",
    "cell",
    "elevation_m",
    "slope_pct",
    "speed_mps",
    "p_block",
    "p",
    "arc",
    "time_s",
)


def route_profile(plan: Plan, data: RegionData, dem: Dem, arcs: np.ndarray) -> pd.DataFrame:
    """The profile of one route of a plan.

    Parameters
    ----------
    plan : Plan
    data : RegionData
        The region the plan was made on (cell centres).
    dem : Dem
        The region's DEM (same CRS as the cells).
    arcs : ndarray of int
        The route as planner arc ids, origin to destination (``plan.route_arcs`` or one
        of ``plan.baselines``).

    Returns
    -------
    DataFrame
        One row per point (:data:`PROFILE_COLUMNS`):

        * ``distance_m`` — horizontal distance from the start along the route;
        * ``x``, ``y`` — the point in the DEM's CRS;
        * ``cell`` — the cell whose centre the point is, -1 at a link midpoint;
        * ``elevation_m`` — the DEM at the point (bilinear; NaN on nodata);
        * ``slope_pct``, ``speed_mps``, ``p_block``, ``p``, ``arc`` — of the segment
          leaving the point (NaN, and arc -1, at the last point): the grade
          100 · Δz / Δdistance, the planned speed (module docstring) and the blocking
          probability, exposure probability and id of the planner arc it lies in;
        * ``time_s`` — the cumulative planned (undelayed) time at the point: each arc's C
          split in proportion to the length before and after its cell centre, as
          :func:`ugvplan.plan.mission.export_routes` does; Σ C at the goal.

        Empty (with these columns) when ``arcs`` is empty.
    """
    from ugvplan.io.raster import bilinear

    arcs = np.asarray(arcs, dtype=np.int64)
    if arcs.size == 0:
        return pd.DataFrame({c: pd.Series(dtype=np.float64) for c in PROFILE_COLUMNS})
    g = plan.graph
    cx = data.cells["x"].to_numpy(np.float64)
    cy = data.cells["y"].to_numpy(np.float64)
    node = g.link_xy
    via = g.via_cell[arcs].astype(np.int64)
    manoeuvre = g.kind[arcs] == KIND_MANEUVER
    c = g.C[arcs].astype(np.float64)
    # per arc: its tail, its cell centre (maneuvers only), its head
    xy_tail = node[g.tail[arcs]]
    xy_via = np.column_stack([cx[via], cy[via]])
    xy_head = node[g.head[arcs]]
    arrive = g.head[arcs] == g.destination  # ends at the centre of the goal it enters
    xy_head[arrive] = xy_via[arrive]
    l_in = np.where(manoeuvre, np.hypot(*(xy_via - xy_tail).T), 0.0)
    l_out = np.where(manoeuvre, np.hypot(*(xy_head - xy_via).T), np.hypot(*(xy_head - xy_tail).T))
    length = l_in + l_out
    # points: the first tail, then per arc its centre (maneuvers only) and its head
    with np.errstate(divide="ignore", invalid="ignore"):
        share = np.where(length > 0, c / length, 0.0)
    keep = np.column_stack([manoeuvre, np.ones_like(manoeuvre)]).ravel()
    head_cell = np.where(arrive, via, -1)
    pts = np.stack([xy_via, xy_head], axis=1).reshape(-1, 2)[keep]
    cells = np.column_stack([via, head_cell]).ravel()[keep]
    seg_l = np.column_stack([l_in, l_out]).ravel()[keep]
    seg_t = np.column_stack([share * l_in, np.where(length > 0, share * l_out, c)]).ravel()[keep]
    k = np.repeat(np.arange(arcs.size), 2)[keep]  # the arc (position in arcs) of each segment
    x = np.concatenate([[xy_tail[0, 0]], pts[:, 0]])
    y = np.concatenate([[xy_tail[0, 1]], pts[:, 1]])
    first = int(g.start_cell) if g.tail[arcs[0]] == g.origin else -1
    cells = np.concatenate([[first], cells]).astype(np.int64)
    t = np.concatenate([[0.0], np.cumsum(seg_t)])
    t[-1] = float(c.sum())
    z = bilinear(dem.z, dem.transform, x, y)
    arc_of = arcs[k]
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = np.where(seg_l > 0, 100.0 * np.diff(z) / seg_l, np.nan)
        speed = np.where(c[k] > 0, length[k] / c[k], np.nan)
    nan = np.array([np.nan])
    return pd.DataFrame(
        {
            "distance_m": np.concatenate([[0.0], np.cumsum(seg_l)]),
            "x": x,
            "y": y,
            "cell": cells,
            "elevation_m": z,
            "slope_pct": np.concatenate([slope, nan]),
            "speed_mps": np.concatenate([speed, nan]),
            "p_block": np.concatenate([g.p_block[arc_of].astype(np.float64), nan]),
            "p": np.concatenate([g.p[arc_of].astype(np.float64), nan]),
            "arc": np.append(arc_of, -1),
            "time_s": t,
        }
    )


def route_profiles(plan: Plan, data: RegionData, dem: Dem) -> dict[str, pd.DataFrame]:
    """:func:`route_profile` of the most-likely route and of every baseline that exists,
    keyed by the names of :data:`PROFILE_ROUTES`."""
    routes = {"most_likely_route": plan.route_arcs, **plan.baselines}
    return {
        name: route_profile(plan, data, dem, routes[name])
        for name in PROFILE_ROUTES
        if name in routes and np.asarray(routes[name]).size
    }
