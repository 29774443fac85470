"""Benchmark: the last resort's re-plans, A* in the run's workspace against D* Lite repairs.

On the whole tile's west–east mission (``bench/tile_mission.py``'s case; run it first),
one process loads the mission's evaluator, draws one realization (default 1, the wet one
in which the strategies fall back to the last resort and feel their way out of closed
ground) and drives the strategies through it. At every re-plan on the last resort's tree
(``fastest_C``'s own re-plans included: its tree is the pooled last resort), the
route the evaluation takes (an A* search from the vehicle on the last resort's tree, in
the arrays the run keeps, :meth:`ugvplan.plan.planner.RoutesToGoal.route`) is timed, and
beside it a D* Lite repair of the run's costs to the goal told the arcs found blocked
since its last repair (:class:`ugvplan.engine.dstar.RouteRepair`, with its early check for
a vehicle cut off: what the last resort did before), whose route must be the same. It
prints per strategy the drive's seconds, the last resort's re-plans, the seconds of each
way, the nodes an A* settles (median, mean, largest) and whether every route agreed. A
strategy is driven twice so (the first drive pays what is built once per evaluation),
then once as the evaluation drives it, without the D* Lite repairs beside.

Usage::

    .venv/bin/python bench/last_resort_search.py [--realization 1] [--realizations 20]
        [--workdir bench/out/tile_west_east]
        [--strategies hyperpath_adaptive priced_route fastest_C]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np
from tile_mission import REPO, load_mission

from ugvplan.engine.dstar import RouteRepair
from ugvplan.plan.planner import RoutesToGoal


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--realization", type=int, default=1)
    ap.add_argument("--realizations", type=int, default=20,
                    help="evaluation.realizations (the soil is stratified over them)")  # fmt: skip
    ap.add_argument("--workdir", type=Path, default=REPO / "bench" / "out" / "tile_west_east")
    ap.add_argument("--strategies", nargs="+",
                    default=["hyperpath_adaptive", "priced_route", "fastest_C"])  # fmt: skip
    args = ap.parse_args()
    ev = load_mission(args.workdir / "results", args.realizations)
    real = ev.realization(args.realization)
    oracle = ev._oracle(real)
    g = ev.graph
    route = RoutesToGoal.route
    stats: dict[str, Any] = {}
    repairs: dict[int, tuple[RouteRepair, np.ndarray]] = {}  # per run (its workspace)

    def compared(self, node, blocked=None, workspace=None):  # type: ignore[no-untyped-def]
        # the trees of the last resort (pooled: fastest_C's own; a soil's), as built
        last_resorts = [t for n, t in ev._graph_trees.items() if n != "fastest_C_plus_D"]
        if (
            workspace is None
            or self.tree_route(node, blocked) is not None
            or not any(self is t for t in last_resorts)
        ):
            return route(self, node, blocked, workspace)
        t = time.perf_counter()
        out = route(self, node, blocked, workspace)
        stats["astar"].append(time.perf_counter() - t)
        _, _, settled = self.paths.search(self.weight, node, g.destination,
                                          heuristic=self.to_goal_h, blocked=blocked,
                                          workspace=workspace)  # fmt: skip
        stats["settled"].append(settled)
        key = id(workspace)
        if key not in repairs:
            rep = RouteRepair(ev.paths, ev.planner.backward_paths, self.weight, self.to_goal,
                              g.destination, g.link_xy, g.h_scale)  # fmt: skip
            repairs[key] = (rep, np.zeros(g.n_arcs, dtype=bool))
        rep, known = repairs[key]
        newly = np.flatnonzero(blocked & ~known)
        known[newly] = True
        t = time.perf_counter()
        _, arcs = rep.route(node, newly, np.full(newly.size, np.inf))
        stats["dstar"].append(time.perf_counter() - t)
        stats["same"] &= np.array_equal(arcs, out)
        return out

    for name in args.strategies:
        for k in range(2):
            RoutesToGoal.route = compared  # type: ignore[method-assign]
            stats.update(astar=[], dstar=[], settled=[], same=True)
            repairs.clear()
            t = time.perf_counter()
            run = ev.drive(name, real, oracle.time_s)
            seconds = time.perf_counter() - t
            n = len(stats["astar"])
            s = np.asarray(stats["settled"] or [0])
            print(f"{name:18s} drive {k}: {seconds:6.1f} s, {run.replans} re-plans, "
                  f"arrived {run.arrived}; the last resort's {n} searches: A* "
                  f"{sum(stats['astar']):5.1f} s (settled median {np.median(s):,.0f}, mean "
                  f"{s.mean():,.0f}, largest {s.max():,}), D* Lite {sum(stats['dstar']):5.1f}"
                  f" s; the same routes: {stats['same']}", flush=True)  # fmt: skip
        RoutesToGoal.route = route  # type: ignore[method-assign]
        t = time.perf_counter()
        again = ev.drive(name, real, oracle.time_s)
        print(f"{name:18s} the evaluation's drive (no D* Lite beside it): "
              f"{time.perf_counter() - t:6.1f} s, the same run: "
              f"{(again.replans, again.arcs) == (run.replans, run.arcs)}", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
