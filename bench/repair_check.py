"""Benchmark: the D* Lite repairs' early check for a vehicle cut off, off and on in turn.

On the whole tile's west–east mission (``bench/tile_mission.py``'s case; run it first, or
``bench/scale.py``'s workflow for it), one process loads the mission's evaluator, draws
one realization (default 1, the wet one in which the strategies fall back to the last
resort and feel their way out of closed ground) and drives the strategies through it in
rounds, the repairs' check (``ugvplan.engine.dstar.REACH_CHECK_POPS``) on and off in
turn, so that both are timed on the same loaded world minutes apart. It prints per round
and strategy the drive's seconds, the D* Lite repairs' number and seconds, and the run
(re-plans, time, arcs), which must be the same with the check on and off. The first
round is on, and pays what a drive builds once per evaluation (the landmarks, the trees).

Usage::

    .venv/bin/python bench/repair_check.py [--realization 1] [--realizations 20]
        [--rounds 5] [--workdir bench/out/tile_west_east]
        [--strategies hyperpath_belief soil_clairvoyant]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from tile_mission import REPO, load_mission

import ugvplan.engine.dstar as dstar


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--realization", type=int, default=1)
    ap.add_argument("--realizations", type=int, default=20,
                    help="evaluation.realizations (the soil is stratified over them)")  # fmt: skip
    ap.add_argument("--rounds", type=int, default=5, help="drives of each strategy, on first")
    ap.add_argument("--workdir", type=Path, default=REPO / "bench" / "out" / "tile_west_east")
    ap.add_argument("--strategies", nargs="+", default=["hyperpath_belief", "soil_clairvoyant"])
    args = ap.parse_args()
    ev = load_mission(args.workdir / "results", args.realizations)
    real = ev.realization(args.realization)
    oracle = ev._oracle(real)
    route = dstar.RouteRepair.route
    spent = {"s": 0.0, "n": 0}

    def timed_route(self, *a):  # type: ignore[no-untyped-def]
        t = time.perf_counter()
        out = route(self, *a)
        spent["s"] += time.perf_counter() - t
        spent["n"] += 1
        return out

    dstar.RouteRepair.route = timed_route  # type: ignore[method-assign]
    on = dstar.REACH_CHECK_POPS
    runs: dict[str, set] = {s: set() for s in args.strategies}
    for k in range(args.rounds):
        dstar.REACH_CHECK_POPS = on if k % 2 == 0 else -1
        for name in args.strategies:
            spent.update(s=0.0, n=0)
            t = time.perf_counter()
            run = ev.drive(name, real, oracle.time_s)
            seconds = time.perf_counter() - t
            runs[name].add((run.arrived, run.replans, run.time_s, tuple(run.arcs)))
            print(f"round {k} check {'on ' if k % 2 == 0 else 'off'} {name:18s} drive "
                  f"{seconds:6.1f} s, {spent['n']} repairs {spent['s']:5.1f} s, "
                  f"{run.replans} re-plans, arrived {run.arrived}, {run.time_s:.1f} s, "
                  f"{len(run.arcs)} arcs", flush=True)  # fmt: skip
    same = all(len(v) == 1 for v in runs.values())
    print(f"the same runs with the check on and off: {same}")


if __name__ == "__main__":
    main()
