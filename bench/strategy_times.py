"""Benchmark: where an evaluation's time goes, per strategy, on one mission of a finished run.

Re-plans the mission from its ``summary.json`` as the evaluation does
(:func:`ugvplan.evaluation.evaluate.mission_evaluators`), then drives every
strategy through the first ``--realizations`` test-stream realizations one after the other
(one thread) and prints, per strategy, the seconds spent driving it, its re-plans and the
seconds per re-plan (the drive's time over its re-plans, so a bound: the drive's steps are
in it too) and, for the hyperpath strategies, the arcs a re-plan's Hyperstar search scans
on average (a search afresh or a repair of the last one); the seconds spent drawing the
realizations and planning the oracles; and the peak memory of the process (what one
evaluation worker holds). With
``--per-realization`` it prints first, per realization, its soil (wet share) and per
strategy its re-plans and seconds.

Run after ``make run``::

    .venv/bin/python bench/strategy_times.py results/bigtujunga s_to_n [--realizations 10]
        [--per-realization]
"""

from __future__ import annotations

import argparse
import resource
import time
from collections import Counter
from pathlib import Path

from ugvplan.engine.hyperstar import HyperstarGraph
from ugvplan.evaluation.evaluate import DRIVEN, mission_evaluators

SCANNED: list[int] = []  # links scanned by each Hyperstar query since last emptied


def _counting(method):  # type: ignore[no-untyped-def]
    """``method`` of HyperstarGraph, recording the links its queries scan."""

    def counted(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        res = method(self, *args, **kwargs)
        SCANNED.append(res.links_scanned)
        return res

    return counted


for _name in ("run", "repair"):  # the code before the repair has no repair
    if hasattr(HyperstarGraph, _name):
        setattr(HyperstarGraph, _name, _counting(getattr(HyperstarGraph, _name)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("region", type=Path, help="a region's results folder")
    ap.add_argument("mission")
    ap.add_argument("--realizations", type=int, default=10)
    ap.add_argument("--per-realization", action="store_true",
                    help="print each realization's re-plans and seconds per strategy")  # fmt: skip
    args = ap.parse_args()
    _, by_mission = mission_evaluators(
        args.region, {args.mission: args.region / "plans" / args.mission},
        {"realizations": args.realizations},
    )  # fmt: skip
    legs = by_mission[args.mission]
    seconds: Counter[str] = Counter()
    replans: Counter[str] = Counter()
    scanned: Counter[str] = Counter()
    searches: Counter[str] = Counter()
    for ev in legs:  # a mission with via points: its legs, one after the other
        for r in range(args.realizations):
            t = time.perf_counter()
            real = ev.realization(r)
            oracle = ev._oracle(real)
            ev._oracle_objective(real)
            seconds["(realizations and oracles)"] += time.perf_counter() - t
            if not oracle.arrived:
                if args.per_realization:
                    print(f"realization {r} (wet share {real.wet_share:.2f}): no route")
                continue
            row = []
            for name in DRIVEN:
                SCANNED.clear()
                t = time.perf_counter()
                run = ev.drive(name, real, oracle.time_s)
                dt = time.perf_counter() - t
                seconds[name] += dt
                replans[name] += run.replans
                scanned[name] += sum(SCANNED)
                searches[name] += len(SCANNED)
                row.append(f"{name} {run.replans} in {dt:.2f} s")
            if args.per_realization:
                print(f"realization {r} (wet share {real.wet_share:.2f}): " + "; ".join(row))
    n_arcs = sum(ev.graph.n_arcs for ev in legs)
    total = sum(seconds.values())
    print(f"{args.region.name}/{args.mission}, {args.realizations} realizations, "
          f"{n_arcs:,} arcs: {total:.1f} s")  # fmt: skip
    print(f"{'strategy':28s} {'s':>7s} {'share':>6s} {'re-plans':>9s} {'s per re-plan':>14s}"
          f" {'arcs scanned per search':>24s}")  # fmt: skip
    for name, s in seconds.most_common():
        n = replans[name]
        per = f"{s / n:14.3f}" if n else f"{'':14s}"
        k = searches[name]
        scan = f"{scanned[name] / k:24,.0f}" if k and name.startswith("hyperpath") else ""
        print(f"{name:28s} {s:7.2f} {s / total:6.1%} {n:9d} {per} {scan}")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6
    print(f"peak RSS of this process: {peak:.2f} GB")


if __name__ == "__main__":
    main()
