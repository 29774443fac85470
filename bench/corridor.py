"""Benchmark: how much of a region a mission's searches need, the measure behind a
corridor graph (a plan on the arcs near the start–goal line only; issue "Scale out and
down", item 3).

A corridor is exact when it holds every node a search settles and every arc into them.
The Hyperstar search settles the nodes whose label plus A* bound is at most the origin's
label ``U``; with the straight-line bound (distance / top speed) every such node lies in
the ellipse ``|o − x| + |x − g| ≤ U · v_max`` (o the start, g the nearest goal), the
corridor the straight-line bound proves. For each planned mission of a finished run this
prints, per search the plan job runs (the plan at its exposure weight λ, the trade-off
sweep's largest λ, each soil state's plan), the share of the planner's nodes

* **settled**: label + bound ≤ ``U`` (the search's own region: no exact corridor can hold
  less);
* **in the ellipse** at ``U`` (what a corridor from the straight-line bound holds);
* **paced**: the nodes whose straight-line bound from the start plus a bound to the goal
  from each cell's least pace (:func:`pace_bound_to_goal`) is at most ``U`` (what a corridor
  from that tighter bound would hold; every settled node is in it).

A plan job plans every λ of the sweep and both soil states on one graph: its corridor is
the union of theirs, at the largest ``U``. Run after the workflow::

    .venv/bin/python bench/corridor.py bench/out/square/results/square
    .venv/bin/python bench/corridor.py bench/out/missions20/results/missions200
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from ugvplan.engine.hyperstar import HyperpathResult
from ugvplan.evaluation.evaluate import PlanSummary
from ugvplan.models.travel_times import STATES
from ugvplan.models.vehicle import load_vehicle
from ugvplan.plan.mission import read_region
from ugvplan.plan.planner import Planner, PlanningGraph
from ugvplan.settings import RegionSettings

#: The node sets of :func:`node_sets`.
KINDS = ("settled", "ellipse", "paced")


def pace_bound_to_goal(graph: PlanningGraph, links: pd.DataFrame, weight: float) -> np.ndarray:
    """Per planner node, a lower bound of the planner cost at exposure weight ``weight``
    to the goal from the cells' least pace: ``pace(v)``, the least cost per metre of any
    arc through cell v (its least C over the pooled costs and the soil states, priced
    ``C · (1 + λ p)``), bounds an arc's cost by ``pace(via) · length``; a Dijkstra over
    the cells with link costs ``(pace(a) + pace(b)) · length / 2`` from the goals gives
    ``L(v)``, and a node (a link a → b) is bounded by ``pace(b) · length / 2 + L(b)``."""
    C = graph.C.astype(np.float64)
    if graph.states is not None:
        with np.errstate(invalid="ignore"):
            C = np.fmin(C, np.fmin(graph.states.C[0], graph.states.C[1]))
    per_m = C * (1.0 + weight * graph.p) / np.maximum(graph.length_m, 1e-9)
    n_cells = int(max(links["from_cell"].max(), links["to_cell"].max())) + 1
    pace = np.full(n_cells, np.inf)
    np.minimum.at(pace, graph.via_cell, per_m)
    a = links["from_cell"].to_numpy()
    b = links["to_cell"].to_numpy()
    length = links["length_m"].to_numpy(np.float64)
    w = (pace[a] + pace[b]) * length / 2
    ok = np.isfinite(w)
    # reversed links: the cost to the goal is a search from the goals against the links
    rev = csr_matrix((w[ok] + 1e-12, (b[ok], a[ok])), shape=(n_cells, n_cells))
    L = dijkstra(rev, indices=graph.goal_cells, min_only=True)
    node = np.full(graph.n_nodes, 0.0)
    node[: len(links)] = pace[b] * length / 2 + L[b]
    return node


def node_sets(
    graph: PlanningGraph, result: HyperpathResult, to_goal: np.ndarray
) -> dict[str, np.ndarray]:
    """The nodes the search settled, the nodes in the ellipse of the straight-line bound at
    its origin label, and the nodes that the cells' pace bound to the goal
    (:func:`pace_bound_to_goal`) and the straight line from the start keep (bool masks)."""
    U = float(result.origin_cost) * (1 + 1e-9)
    h = graph.heuristic
    xy = graph.link_xy
    to_nearest_goal = np.min(
        [np.hypot(xy[:, 0] - gx, xy[:, 1] - gy) for gx, gy in graph.goal_xy], axis=0
    )
    from_start = np.hypot(*(xy - xy[graph.origin]).T)
    return {
        "settled": np.isfinite(result.u) & (result.u + h <= U),
        "ellipse": (from_start + to_nearest_goal) * graph.h_scale <= U,
        "paced": to_goal + h <= U,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("region_dir", type=Path, help="results/<region> of a finished run")
    ap.add_argument("--missions", nargs="*", default=None, help="default every planned one")
    args = ap.parse_args()
    region = RegionSettings.read(args.region_dir / "region.json")
    v_max = load_vehicle(region.vehicle).v_max_mps
    data = read_region(args.region_dir)
    rows, unions = [], []
    for folder in sorted((args.region_dir / "plans").iterdir()):
        if args.missions and folder.name not in args.missions:
            continue
        if "error" in json.loads((folder / "summary.json").read_text()):
            continue  # a mission that did not plan (its summary says why)
        summary = PlanSummary.read(folder / "summary.json")
        graph = summary.graphs(data, v_max)[0]
        if graph.heuristic_kind == "none":
            print(f"{folder.name}: no straight-line bound; skipped")
            continue
        planner = Planner(graph, summary.options)
        opts = summary.options
        d = float(np.hypot(*(graph.goal_xy[0] - graph.link_xy[graph.origin])))
        top = max(opts.tradeoff_weights)
        searches = {
            f"plan (λ={opts.exposure_weight:g})": (planner.hyperpath(), opts.exposure_weight),
            f"sweep (λ={top:g})": (planner.hyperpath(top), top),
        }
        for s, name in enumerate(STATES):
            searches[name] = (planner.in_state(s).hyperpath(), opts.exposure_weight)
        to_goal = {lam: pace_bound_to_goal(graph, data.links, lam) for _, lam in searches.values()}
        union = {k: np.zeros(graph.n_nodes, bool) for k in KINDS}
        for what, (res, lam) in searches.items():
            row = {"mission": folder.name, "km": d / 1e3, "search": what}
            if res.status == "ok":
                sets = node_sets(graph, res, to_goal[lam])
                row["U_s"] = float(res.origin_cost)
                for k in KINDS:
                    row[k] = float(sets[k].mean())
                    union[k] |= sets[k]
            rows.append(row)
        unions.append({"mission": folder.name, **{k: float(union[k].mean()) for k in KINDS}})
        print(f"{folder.name} done", flush=True)
    table = pd.DataFrame(rows)
    with pd.option_context("display.width", 160, "display.max_rows", 500):
        print(table.round(3).to_string(index=False))
        kinds = table["search"].str.split(" ").str[0]
        print("\nmedian share of nodes per search:")
        print(table.groupby(kinds)[list(KINDS)].median().round(3).to_string())
        print(
            "\nper mission, the union of its searches' nodes (what one plan job's corridor holds):"
        )
        print(pd.DataFrame(unions).set_index("mission").round(3).to_string())


if __name__ == "__main__":
    main()
