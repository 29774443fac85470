"""Mission planning on the terrain graph: the modified Hyperstar plus baselines.

The planner's nodes are the directed hex links ("at the midpoint of link i→j"); its arcs
are the maneuvers i→j→k (cost C, maximum delay D, risk R of the crossed cell j), plus a
virtual origin feeding every link that leaves the start cell (the first half-link) and
every link into the goal cell feeding a virtual destination (the last half-link).

Policies owned here (not by the speed model):

* D = ∞ (some Monte Carlo sample impassable) → F = 0: the maneuver is never part of a
  strategy. C = ∞ (impassable in every sample) → the arc is dropped.
* D = 0 → F = ∞, handled exactly by :mod:`ugvplan.hyperstar`; ``delay_floor_s`` can raise
  every D to a floor instead.
* The terminal half-links carry risk 0: the start and the goal are fixed, so their own
  exposure is not a choice and must not make a mission impossible (a start cell with
  R = 1 would otherwise forbid every first link).
* The vehicle stops at the goal: maneuvers that continue through the goal cell are left
  out.
* The heuristic is the straight-line distance from the start to the link midpoint over
  the vehicle's top speed: every passable half-segment takes at least its horizontal
  length over the top speed, so the bound is admissible and consistent.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from ugvplan.errors import InputError
from ugvplan.hyperstar import HyperpathResult, hyperstar

log = logging.getLogger(__name__)

KIND_MANEUVER, KIND_DEPART, KIND_ARRIVE = 0, 1, 2
KIND_NAMES = ("maneuver", "depart", "arrive")

#: Relative slack on the heuristic so rounding can never make it exceed a true cost.
_H_SLACK = 1.0 - 1e-9


@dataclass(frozen=True)
class PlannerOptions:
    """Planner settings (the ``planner`` block of a region's configuration).

    Attributes
    ----------
    w_risk, w_delay : float
        Exponents of the link preference F = (1 − R)^w_risk / D^w_delay.
    heuristic : {"euclidean", "none"}
        A* guidance: straight-line distance / top speed, or none (plain Spiess–Florian).
    delay_floor_s : float
        Every finite D below this is raised to it (0 = exact D, D = 0 allowed).
    sometimes_impassable : {"forbid", "finite_delay"}
        A maneuver impassable in some but not all samples has D = inf. ``"forbid"`` (the
        design's policy) gives it F = 0: a strategy never relies on it. ``"finite_delay"``
        uses D over the samples in which it is passable (``D_finite_s``), so the strategy
        may use it; the summary then counts such maneuvers on the route.
    """

    w_risk: float = 1.0
    w_delay: float = 1.0
    heuristic: str = "euclidean"
    delay_floor_s: float = 0.0
    sometimes_impassable: str = "forbid"

    def __post_init__(self) -> None:
        if self.heuristic not in ("euclidean", "none"):
            raise InputError(f"planner.heuristic = {self.heuristic!r}; use 'euclidean' or 'none'")
        if self.sometimes_impassable not in ("forbid", "finite_delay"):
            raise InputError(
                f"planner.sometimes_impassable = {self.sometimes_impassable!r}; use 'forbid' "
                "or 'finite_delay'"
            )
        for name in ("w_risk", "w_delay", "delay_floor_s"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InputError(f"planner.{name} = {value!r}; give a finite number >= 0")


@dataclass(frozen=True)
class PlanningGraph:
    """The arcs of the planner for one (start, goal) pair.

    Attributes
    ----------
    tail, head : ndarray of int64
        Planner nodes: hex link ids, ``origin`` = n_links, ``destination`` = n_links + 1.
    C, D, R : ndarray of float64
        Undelayed time [s], maximum delay [s], risk in [0, 1] per arc.
    kind : ndarray of int8
        :data:`KIND_MANEUVER`, :data:`KIND_DEPART` or :data:`KIND_ARRIVE`.
    ref : ndarray of int64
        Maneuver id for maneuver arcs, hex link id for terminal arcs.
    length_m : ndarray of float64
        Horizontal length of the arc (half of each link it spans).
    from_cell, via_cell, to_cell : ndarray of int64
        Cells of the arc (for a departure: start, start, next; for an arrival:
        previous, goal, goal).
    origin, destination, n_nodes : int
    start_cell, goal_cell : int
    heuristic : ndarray of float64
        Per planner node lower bound of the undelayed time from the start.
    heuristic_kind : str
        ``"euclidean"``, or ``"none"`` when it was not asked for or failed the
        consistency check (see :func:`build_planning_graph`).
    sometimes_nogo : ndarray of bool
        Per arc: impassable in some (not all) Monte Carlo samples (its D was infinite).
    """

    tail: np.ndarray
    head: np.ndarray
    C: np.ndarray
    D: np.ndarray
    R: np.ndarray
    kind: np.ndarray
    ref: np.ndarray
    length_m: np.ndarray
    from_cell: np.ndarray
    via_cell: np.ndarray
    to_cell: np.ndarray
    origin: int
    destination: int
    n_nodes: int
    start_cell: int
    goal_cell: int
    heuristic: np.ndarray
    heuristic_kind: str = "none"
    sometimes_nogo: np.ndarray | None = None


@dataclass
class Plan:
    """A planned mission: the hyperpath, its most-preferred route and the baselines."""

    graph: PlanningGraph
    result: HyperpathResult
    route_arcs: np.ndarray
    fastest_arcs: np.ndarray
    worst_case_arcs: np.ndarray
    summary: dict = field(default_factory=dict)


def build_planning_graph(
    cells: pd.DataFrame,
    links: pd.DataFrame,
    maneuvers: pd.DataFrame,
    costs: pd.DataFrame,
    half_costs: pd.DataFrame,
    start_cell: int,
    goal_cell: int,
    v_max_mps: float,
    options: PlannerOptions | None = None,
) -> PlanningGraph:
    """Assemble the planner's arcs for one mission.

    Parameters
    ----------
    cells, links, maneuvers : DataFrame
        The terrain graph (``ugvplan.grid`` contracts; row i has id i).
    costs : DataFrame
        ``maneuver_costs``: maneuver, C_s, D_s, R, passable_any (row i = maneuver i).
    half_costs : DataFrame
        link, C_depart_s, D_depart_s, C_arrive_s, D_arrive_s (row i = link i).
    start_cell, goal_cell : int
    v_max_mps : float
        Vehicle top speed, for the heuristic.
    options : PlannerOptions, optional

    Returns
    -------
    PlanningGraph
    """
    options = options or PlannerOptions()
    if start_cell == goal_cell:
        raise InputError("the start and the goal are in the same cell; move one of them")
    n_links = len(links)
    origin, destination = n_links, n_links + 1
    lf = links["from_cell"].to_numpy(np.int64)
    lt = links["to_cell"].to_numpy(np.int64)
    llen = links["length_m"].to_numpy(np.float64)
    m_in = maneuvers["in_link"].to_numpy(np.int64)
    m_out = maneuvers["out_link"].to_numpy(np.int64)
    m_via = maneuvers["via_cell"].to_numpy(np.int64)
    mc = costs["C_s"].to_numpy(np.float64)
    md = costs["D_s"].to_numpy(np.float64)
    mr = costs["R"].to_numpy(np.float64)
    keep = np.isfinite(mc) & (lt[m_in] != goal_cell)
    if "passable_any" in costs:
        keep &= costs["passable_any"].to_numpy(bool)
    mid = np.flatnonzero(keep)

    c_dep = half_costs["C_depart_s"].to_numpy(np.float64)
    d_dep = half_costs["D_depart_s"].to_numpy(np.float64)
    c_arr = half_costs["C_arrive_s"].to_numpy(np.float64)
    d_arr = half_costs["D_arrive_s"].to_numpy(np.float64)
    dep = np.flatnonzero((lf == start_cell) & np.isfinite(c_dep))
    arr = np.flatnonzero((lt == goal_cell) & np.isfinite(c_arr))
    if dep.size == 0:
        raise InputError(
            "the start cell is impassable: no link can leave it in any Monte Carlo sample "
            "(NO-GO soil, missing data or too steep); move the start"
        )
    if arr.size == 0:
        raise InputError(
            "the goal cell is impassable: no link can enter it in any Monte Carlo sample; "
            "move the goal"
        )

    n_m, n_d, n_a = mid.size, dep.size, arr.size
    tail = np.concatenate([m_in[mid], np.full(n_d, origin), arr])
    head = np.concatenate([m_out[mid], dep, np.full(n_a, destination)])
    C = np.concatenate([mc[mid], c_dep[dep], c_arr[arr]])
    D = np.concatenate([md[mid], d_dep[dep], d_arr[arr]])
    R = np.concatenate([mr[mid], np.zeros(n_d), np.zeros(n_a)])
    sometimes = np.isfinite(C) & ~np.isfinite(D)
    if options.sometimes_impassable == "finite_delay":
        need = [c for c in ("D_finite_s",) if c not in costs] + [
            c for c in ("D_finite_depart_s", "D_finite_arrive_s") if c not in half_costs
        ]
        if need:
            raise InputError(
                f"planner.sometimes_impassable = 'finite_delay' needs the cost columns "
                f"{', '.join(need)}; re-run the cost aggregation"
            )
        d_fin = np.concatenate(
            [
                costs["D_finite_s"].to_numpy(np.float64)[mid],
                half_costs["D_finite_depart_s"].to_numpy(np.float64)[dep],
                half_costs["D_finite_arrive_s"].to_numpy(np.float64)[arr],
            ]
        )
        D = np.where(sometimes, d_fin, D)
    if options.delay_floor_s > 0:
        D = np.where(np.isfinite(D), np.maximum(D, options.delay_floor_s), D)
    kind = np.concatenate(
        [np.full(n_m, KIND_MANEUVER), np.full(n_d, KIND_DEPART), np.full(n_a, KIND_ARRIVE)]
    ).astype(np.int8)
    ref = np.concatenate([mid, dep, arr]).astype(np.int64)
    length = np.concatenate(
        [(llen[m_in[mid]] + llen[m_out[mid]]) / 2, llen[dep] / 2, llen[arr] / 2]
    )
    from_cell = np.concatenate([lf[m_in[mid]], np.full(n_d, start_cell), lf[arr]])
    via_cell = np.concatenate([m_via[mid], np.full(n_d, start_cell), np.full(n_a, goal_cell)])
    to_cell = np.concatenate([lt[m_out[mid]], lt[dep], np.full(n_a, goal_cell)])

    x = cells["x"].to_numpy(np.float64)
    y = cells["y"].to_numpy(np.float64)
    h = np.zeros(n_links + 2)
    if options.heuristic == "euclidean":
        mx = (x[lf] + x[lt]) / 2
        my = (y[lf] + y[lt]) / 2
        sx, sy = x[start_cell], y[start_cell]
        h[:n_links] = np.hypot(mx - sx, my - sy) / v_max_mps * _H_SLACK
        h[destination] = np.hypot(x[goal_cell] - sx, y[goal_cell] - sy) / v_max_mps * _H_SLACK
    kind_h = options.heuristic
    if kind_h == "euclidean":
        # The bound holds when every passable half-segment takes at least its horizontal
        # length over v_max (the cell-crossing convention with the vehicle's top speed).
        # Check it on every arc (O(m)); another time convention or a speed override can
        # break it, and an inconsistent bound would change P, so fall back to none.
        bad = h[tail] + C < h[head] - 1e-9 * np.maximum(C, 1.0)
        if bad.any():
            log.warning(
                "straight-line heuristic inconsistent on %d arcs (time below distance / "
                "top speed %.3f m/s); planning without a heuristic",
                int(bad.sum()),
                v_max_mps,
            )
            h[:] = 0.0
            kind_h = "none"
    return PlanningGraph(
        tail=tail,
        head=head,
        C=C,
        D=D,
        R=R,
        kind=kind,
        ref=ref,
        length_m=length,
        from_cell=from_cell,
        via_cell=via_cell,
        to_cell=to_cell,
        origin=origin,
        destination=destination,
        n_nodes=n_links + 2,
        start_cell=int(start_cell),
        goal_cell=int(goal_cell),
        heuristic=h,
        heuristic_kind=kind_h,
        sometimes_nogo=sometimes,
    )


def shortest_arcs(graph: PlanningGraph, weight: np.ndarray) -> np.ndarray:
    """Arc ids of the shortest origin → destination path for ``weight`` (Dijkstra).

    Arcs with an infinite weight are left out. Returns an empty array when the
    destination cannot be reached.
    """
    ok = np.isfinite(weight)
    ids = np.flatnonzero(ok)
    # Planner arcs are unique per (tail, head), so the sparse matrix sums nothing.
    mat = csr_matrix((weight[ids], (graph.tail[ids], graph.head[ids])), shape=(graph.n_nodes,) * 2)
    dist, pred = dijkstra(mat, directed=True, indices=graph.origin, return_predecessors=True)
    if not np.isfinite(dist[graph.destination]):
        return np.empty(0, dtype=np.int64)
    lookup = pd.Series(ids, index=pd.MultiIndex.from_arrays([graph.tail[ids], graph.head[ids]]))
    nodes = [graph.destination]
    while nodes[-1] != graph.origin:
        nodes.append(int(pred[nodes[-1]]))
    nodes.reverse()
    pairs = pd.MultiIndex.from_arrays([nodes[:-1], nodes[1:]])
    return lookup.reindex(pairs).to_numpy(np.int64)


def route_stats(graph: PlanningGraph, arcs: np.ndarray, cell_risk: np.ndarray) -> dict:
    """Length, times and exposure of a route given as planner arc ids.

    Parameters
    ----------
    graph : PlanningGraph
    arcs : ndarray of int
        Consecutive arcs from the origin to the destination.
    cell_risk : ndarray of float
        Risk per cell (the measure the planner used).

    Returns
    -------
    dict
        ``cells`` (ids start..goal), ``length_m``, ``time_s`` (sum of C), ``worst_time_s``
        (sum of C + D; ``None`` when some D is infinite), ``risk_sum`` and ``risk_max``
        over the cells visited (start and goal included), ``arcs_impassable_in_some_sample``
        (maneuvers the route relies on that fail in some sample; 0 unless
        ``sometimes_impassable = 'finite_delay'``), ``exposed_time_s`` (time spent
        in a cell weighted by its risk).
    """
    arcs = np.asarray(arcs, dtype=np.int64)
    if arcs.size == 0:
        return {}
    cells = [int(graph.start_cell)] + [int(c) for c in graph.to_cell[arcs[:-1]]]
    cells.append(int(graph.goal_cell))
    # The arrival arc's to_cell is the goal already; drop the duplicate.
    cells = [c for i, c in enumerate(cells) if i == 0 or c != cells[i - 1]]
    worst = float(np.sum(graph.C[arcs] + graph.D[arcs]))
    visited = cell_risk[np.asarray(cells)]
    return {
        "cells": cells,
        "length_m": float(np.sum(graph.length_m[arcs])),
        "time_s": float(np.sum(graph.C[arcs])),
        "worst_time_s": worst if np.isfinite(worst) else None,
        "risk_sum": float(visited.sum()),
        "risk_max": float(visited.max()),
        "exposed_time_s": float(np.sum(graph.C[arcs] * cell_risk[graph.via_cell[arcs]])),
        "arcs_impassable_in_some_sample": (
            int(np.count_nonzero(graph.sometimes_nogo[arcs]))
            if graph.sometimes_nogo is not None
            else 0
        ),
    }


def _why_unreachable(graph: PlanningGraph) -> str:
    """Name what cuts the start from the goal: no path at all, R = 1 or D = inf."""
    if shortest_arcs(graph, graph.C).size == 0:
        return "no passable path connects them; move the start or the goal"
    finite_d = np.where(np.isfinite(graph.D), graph.C, np.inf)
    below_one = np.where(graph.R < 1, graph.C, np.inf)
    blocked_by = []
    if shortest_arcs(graph, finite_d).size == 0:
        blocked_by.append("maneuvers impassable in some Monte Carlo sample (D = inf, preference 0)")
    if shortest_arcs(graph, below_one).size == 0:
        blocked_by.append("cells with visibility risk R = 1 (preference 0)")
    what = " and by ".join(blocked_by) or (
        "the combination of cells with R = 1 and maneuvers with D = inf"
    )
    return (
        f"every path is cut by {what}; move the start or the goal, change the observers "
        "or the risk measure (visibility.risk_measure: p_mean), or accept maneuvers that "
        "fail in some samples (planner.sometimes_impassable: finite_delay)"
    )


def plan_mission(
    cells: pd.DataFrame,
    links: pd.DataFrame,
    maneuvers: pd.DataFrame,
    costs: pd.DataFrame,
    half_costs: pd.DataFrame,
    cell_risk: np.ndarray,
    start_cell: int,
    goal_cell: int,
    v_max_mps: float,
    options: PlannerOptions | None = None,
) -> Plan:
    """Plan one mission: hyperpath, most-preferred route, fastest and worst-case baselines.

    Parameters
    ----------
    cells, links, maneuvers, costs, half_costs : DataFrame
        See :func:`build_planning_graph`.
    cell_risk : ndarray of float
        Risk per cell (the measure that fed ``costs['R']``), for route exposure figures.
    start_cell, goal_cell : int
    v_max_mps : float
    options : PlannerOptions, optional

    Returns
    -------
    Plan

    Raises
    ------
    InputError
        Start or goal impassable, or the goal unreachable from the start.
    """
    options = options or PlannerOptions()
    graph = build_planning_graph(
        cells, links, maneuvers, costs, half_costs, start_cell, goal_cell, v_max_mps, options
    )
    result = hyperstar(
        graph.tail,
        graph.head,
        graph.C,
        graph.R,
        graph.D,
        origin=graph.origin,
        destination=graph.destination,
        n_nodes=graph.n_nodes,
        heuristic=graph.heuristic if graph.heuristic_kind != "none" else None,
        w_risk=options.w_risk,
        w_delay=options.w_delay,
    )
    fastest = shortest_arcs(graph, graph.C)
    if result.status != "ok":
        raise InputError(f"the goal is unreachable from the start: {_why_unreachable(graph)}")
    worst = shortest_arcs(graph, graph.C + graph.D)
    route = np.asarray(result.route_links, dtype=np.int64)
    plan = Plan(
        graph=graph, result=result, route_arcs=route, fastest_arcs=fastest, worst_case_arcs=worst
    )
    P = result.P
    plan.summary = {
        "status": result.status,
        "expected_cost_s": float(result.origin_cost),
        "start_cell": int(start_cell),
        "goal_cell": int(goal_cell),
        "links_with_flow": int(np.count_nonzero(P[graph.kind == KIND_MANEUVER] > 0)),
        "arcs_with_flow": int(np.count_nonzero(P > 0)),
        "arcs_accepted": int(np.count_nonzero(result.accepted)),
        "links_scanned": int(result.links_scanned),
        "n_arcs": int(graph.tail.size),
        "heuristic": graph.heuristic_kind,
        "w_risk": options.w_risk,
        "w_delay": options.w_delay,
        "sometimes_impassable": options.sometimes_impassable,
        "preferred_route": route_stats(graph, route, cell_risk),
        "baselines": {
            "fastest_C": route_stats(graph, fastest, cell_risk),
            "worst_case_C_plus_D": route_stats(graph, worst, cell_risk) if worst.size else None,
        },
    }
    return plan


def link_flow(plan: Plan, links: pd.DataFrame) -> pd.DataFrame:
    """Flow through each hex link under the hyperpath strategy (links with flow only).

    Returns
    -------
    DataFrame
        link, from_cell, to_cell, P (probability that the vehicle drives the link), and the
        P-weighted mean C_s, D_s, R of the arcs ending on the link (the expected step into
        it).
    """
    g = plan.graph
    P = plan.result.P
    n_links = len(links)
    into_link = (g.head < n_links) & (P > 0)
    heads = g.head[into_link]
    w = P[into_link]
    flow = np.bincount(heads, weights=w, minlength=n_links)
    has = np.flatnonzero(flow > 0)

    def wmean(v: np.ndarray) -> np.ndarray:
        vv = np.where(np.isfinite(v[into_link]), v[into_link], np.nan)
        s = np.bincount(heads, weights=np.nan_to_num(vv, nan=0.0) * w, minlength=n_links)
        bad = np.bincount(heads, weights=np.isnan(vv).astype(float), minlength=n_links)
        out = s[has] / flow[has]
        return np.where(bad[has] > 0, np.inf, out)

    return pd.DataFrame(
        {
            "link": has,
            "from_cell": links["from_cell"].to_numpy()[has],
            "to_cell": links["to_cell"].to_numpy()[has],
            "P": flow[has],
            "C_s": wmean(g.C),
            "D_s": wmean(g.D),
            "R": wmean(g.R),
            "on_route": np.isin(has, g.head[plan.route_arcs]),
        }
    )


def hyperpath_table(plan: Plan) -> pd.DataFrame:
    """The accepted arcs of the hyperpath (the ``hyperpath.parquet`` contract).

    Returns
    -------
    DataFrame
        One row per accepted arc: ``maneuver`` (nullable; NA for the terminal half-links),
        ``kind``, ``in_link``, ``out_link``, ``from_cell``, ``via_cell``, ``to_cell``,
        ``P``, ``C_s``, ``D_s``, ``R``, ``F``, ``on_route``.
    """
    g = plan.graph
    res = plan.result
    sel = np.flatnonzero(res.accepted | (res.P > 0))
    kind = g.kind[sel]
    is_m = kind == KIND_MANEUVER
    maneuver = pd.array(np.where(is_m, g.ref[sel], 0), dtype="Int64")
    maneuver[~is_m] = pd.NA
    n_links = g.n_nodes - 2
    in_link = pd.array(np.where(g.tail[sel] < n_links, g.tail[sel], 0), dtype="Int64")
    in_link[g.tail[sel] >= n_links] = pd.NA
    out_link = pd.array(np.where(g.head[sel] < n_links, g.head[sel], 0), dtype="Int64")
    out_link[g.head[sel] >= n_links] = pd.NA
    return pd.DataFrame(
        {
            "maneuver": maneuver,
            "kind": pd.Categorical.from_codes(kind, KIND_NAMES),
            "in_link": in_link,
            "out_link": out_link,
            "from_cell": g.from_cell[sel],
            "via_cell": g.via_cell[sel],
            "to_cell": g.to_cell[sel],
            "P": res.P[sel],
            "C_s": g.C[sel],
            "D_s": g.D[sel],
            "R": g.R[sel],
            "F": res.F[sel],
            "accepted": res.accepted[sel],
            "on_route": np.isin(sel, plan.route_arcs),
        }
    )
