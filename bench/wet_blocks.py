"""Benchmark: what the blocks a mission's strategies meet are, and whether any route avoids
them (the measure behind the README's `s_to_n` re-plans).

On one mission of a finished run, over the first ``--realizations`` realizations of the
test stream, prints:

* **the calibration of the map's blocking probability per soil state**: the arcs binned by
  ``p_block`` of that state in the cost tables (the share of the state's planning samples
  in which the arc is impassable), and the share of them that is impassable in the
  realizations of that soil (whole-region soil only: a realization counts as wet when more
  than half of it is wet);
* **the route with the fewest expected blocks per soil state**: the least sum of the
  state's ``p_block`` over the arcs of a route from the start to the goal (arcs that block
  in every sample left out), and the most reliable route's chance of meeting no block were
  the arcs to block independently (the least sum of −log(1 − p_block));
* **per strategy, its wet runs in which the oracle arrives**: re-plans per run, the blocked
  arcs the vehicle sensed per run (every arc sensed blocked at the nodes it stood on, as
  :meth:`ugvplan.evaluation.evaluate.Evaluator.drive` senses them) and the share of those
  that the map gives ``p_block`` = 0 in the wet state (blocks the map does not foresee).

Run after ``make run``::

    .venv/bin/python bench/wet_blocks.py results/bigtujunga s_to_n [--realizations 30]
        [--strategies hyperpath_belief soil_clairvoyant replanning_route]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ugvplan.evaluation.evaluate import Evaluator, Run, mission_evaluators
from ugvplan.models.travel_times import STATES

#: The strategies driven by default: the belief, the soil's bound and the re-planned route.
STRATEGIES = ("hyperpath_belief", "soil_clairvoyant", "replanning_route")
#: Bin edges of the calibration table (0 on its own: the arcs that never block).
BINS = np.array([0.0, 1e-9, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 0.9, 1.0 + 1e-9])


def least_blocks(ev: Evaluator, p_block: np.ndarray) -> tuple[float, float]:
    """The least expected blocks along a route, and the largest chance of no block
    (independent arcs), from the start to the goal of ``ev``'s graph."""
    g = ev.graph
    p = p_block.astype(np.float64)
    passable = p < 1.0
    # a tiny cost per arc so that ties go to the shorter route
    expected, _, _ = ev.paths.search(np.where(passable, p, np.inf) + 1e-9, g.origin, g.destination)
    with np.errstate(divide="ignore"):
        log_fail = np.where(passable, -np.log1p(-np.minimum(p, 1.0 - 1e-12)), np.inf)
    lost, _, _ = ev.paths.search(log_fail + 1e-12, g.origin, g.destination)
    return float(expected), float(np.exp(-lost))


def sensed_blocked(ev: Evaluator, run: Run, t_arc: np.ndarray) -> np.ndarray:
    """The arcs a run sensed blocked: those impassable among the arcs sensed at the start
    and at the head of every arc it drove (an arc it backed out along counted at its head,
    where it had stood: the run's arcs do not say which were driven backwards)."""
    g = ev.graph
    nodes = np.unique(np.concatenate([[g.origin], g.head[np.asarray(run.arcs, dtype=np.int64)]]))
    sensed = np.unique(np.concatenate([ev.sensor.at(int(n)) for n in nodes]))
    out: np.ndarray = sensed[~np.isfinite(t_arc[sensed])]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("region", type=Path, help="a region's results folder")
    ap.add_argument("mission")
    ap.add_argument("--realizations", type=int, default=30)
    ap.add_argument("--strategies", nargs="*", default=list(STRATEGIES))
    args = ap.parse_args()
    _, by_mission = mission_evaluators(
        args.region, {args.mission: args.region / "plans" / args.mission},
        {"realizations": args.realizations},
    )  # fmt: skip
    ev = by_mission[args.mission][0]
    states = ev.graph.states
    if states is None:
        raise SystemExit(f"{args.region}: the cost tables carry no per-state costs")
    n_bins = len(BINS) - 1
    bins = [np.digitize(states.p_block[s], BINS) - 1 for s in range(len(STATES))]
    arcs = np.zeros((len(STATES), n_bins))
    hits = np.zeros((len(STATES), n_bins))
    replans = dict.fromkeys(args.strategies, 0)
    blocks = dict.fromkeys(args.strategies, 0)
    unforeseen = dict.fromkeys(args.strategies, 0)
    wet_runs = 0
    for r in range(args.realizations):
        real = ev.realization(r)
        s = int(real.wet_share > 0.5)
        impassable = ~np.isfinite(real.t_arc)
        arcs[s] += np.bincount(bins[s], minlength=n_bins)[:n_bins]
        hits[s] += np.bincount(bins[s], weights=impassable, minlength=n_bins)[:n_bins]
        oracle = ev._oracle(real)
        if s == 0 or not oracle.arrived:
            continue
        wet_runs += 1
        for name in args.strategies:
            run = ev.drive(name, real, oracle.time_s)
            found = sensed_blocked(ev, run, real.t_arc)
            replans[name] += run.replans
            blocks[name] += found.size
            unforeseen[name] += int((states.p_block[1][found] == 0).sum())
    print(f"{args.region.name}/{args.mission}, {args.realizations} test realizations, "
          f"{ev.graph.n_arcs:,} arcs")  # fmt: skip
    print("\nthe map's p_block against the realizations of its soil (arc-realizations, "
          "share impassable):")  # fmt: skip
    for s, state in enumerate(STATES):
        for k in range(n_bins):
            if arcs[s, k]:
                lo, hi = BINS[k], min(BINS[k + 1], 1.0)
                span = "0" if k == 0 else f"({lo:.2f}, {hi:.2f}]"
                print(f"  {state}: p_block {span:14s} {int(arcs[s, k]):>11,}  "
                      f"{hits[s, k] / arcs[s, k]:.3f}")  # fmt: skip
    print("\nthe route with the fewest expected blocks:")
    for s, state in enumerate(STATES):
        expected, reliable = least_blocks(ev, states.p_block[s])
        print(f"  {state}: {expected:.2f} expected blocks; the most reliable route unblocked "
              f"with probability {reliable:.3f} (independent arcs)")  # fmt: skip
    print(f"\nwet runs in which the oracle arrives: {wet_runs}")
    for name in args.strategies:
        if wet_runs:
            share = unforeseen[name] / blocks[name] if blocks[name] else 0.0
            print(f"  {name:20s} {replans[name] / wet_runs:6.1f} re-plans, "
                  f"{blocks[name] / wet_runs:8.1f} blocked arcs sensed per run, "
                  f"{share:.1%} of them p_block = 0 in the wet state")  # fmt: skip


if __name__ == "__main__":
    main()
