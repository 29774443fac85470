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
* **whether one block foretells others** beyond the map's probabilities (what a belief
  over the DEM error could learn): over the maneuvers with 0 < p_block < 1 in the wet
  state, the lift P(b blocked | a blocked) / p_block(b) in the wet realizations, for b
  another maneuver through the same cell as a or through a cell at a distance from a's
  (in bins), of the same heading as a, of the opposite heading, or of any (1: no more
  than the map says; :class:`BlockLift`);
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
import itertools
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from ugvplan.evaluation.evaluate import Evaluator, Run, mission_evaluators
from ugvplan.models.travel_times import STATES
from ugvplan.plan.planner import KIND_MANEUVER

#: The strategies driven by default: the belief, the soil's bound and the re-planned route.
STRATEGIES = ("hyperpath_belief", "soil_clairvoyant", "replanning_route")
#: Bin edges of the calibration table (0 on its own: the arcs that never block).
BINS = np.array([0.0, 1e-9, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 0.9, 1.0 + 1e-9])
#: Distance bins [m] between the cells of two arcs, for the lift of :class:`BlockLift`.
LIFT_BINS = (0.0, 60.0, 150.0, 300.0, 600.0)
#: Heading bins of a maneuver (the direction from the cell it leaves to the cell it enters).
HEADINGS = 12


class BlockLift:
    """Accumulates, over wet realizations, how much a blocked arc raises the chance that
    other arcs block beyond the map's wet p_block (maneuvers with 0 < p_block < 1 only):
    for arcs of the same heading (within 15°), of the opposite heading, and of any, through
    the same cell or cells a distance apart (a slope error steepens a maneuver and flattens
    the one the other way: the split by heading tells whether a lift is directional)."""

    def __init__(self, ev: Evaluator, p_block_wet: np.ndarray) -> None:
        g = ev.graph
        p = p_block_wet.astype(np.float64)
        arcs = np.flatnonzero((p > 0) & (p < 1) & (g.kind == KIND_MANEUVER))
        cx, cy = (np.asarray(c) for c in ev.world.cell_xy)
        fr, to = g.from_cell[arcs], g.to_cell[arcs]
        angle = np.arctan2(cy[to] - cy[fr], cx[to] - cx[fr])
        heading = np.round(angle / (2 * np.pi / HEADINGS)).astype(np.int64) % HEADINGS
        cells, cell_of = np.unique(g.via_cell[arcs], return_inverse=True)
        self.arcs, self.p = arcs, p[arcs]
        self.group = cell_of * HEADINGS + heading
        self.shape = (cells.size, HEADINGS)
        self.expected = np.bincount(self.group, weights=self.p, minlength=cells.size * HEADINGS)
        self.expected = self.expected.reshape(self.shape)
        self.expected_any = self.expected.sum(axis=1)  # per cell, whatever the heading
        self.flip = (np.arange(HEADINGS) + HEADINGS // 2) % HEADINGS  # the opposite heading
        xy = np.c_[cx[cells], cy[cells]]
        tree = cKDTree(xy)
        self.pairs = []
        for lo, hi in itertools.pairwise(LIFT_BINS):
            ij = tree.query_pairs(hi, output_type="ndarray")
            d = np.hypot(*(xy[ij[:, 0]] - xy[ij[:, 1]]).T)
            self.pairs.append(ij[d > lo])
        #: observed and expected ordered pairs of blocked arcs: [same, opposite, any]
        self.same_cell = np.zeros((3, 2))
        self.apart = np.zeros((len(self.pairs), 3, 2))

    def add(self, t_arc: np.ndarray) -> None:
        """One wet realization's arc times."""
        b = ~np.isfinite(t_arc[self.arcs])
        n = self.shape[0] * HEADINGS
        k = np.bincount(self.group, weights=b, minlength=n).reshape(self.shape)
        own = np.bincount(self.group, weights=b * self.p, minlength=n).reshape(self.shape)
        s, st, flip = self.expected, self.expected_any, self.flip
        kt = k.sum(axis=1)
        self.same_cell += [
            (np.sum(k * (k - 1)), np.sum(k * s - own)),
            (np.sum(k * k[:, flip]), np.sum(k * s[:, flip])),
            (np.sum(kt * (kt - 1)), np.sum(kt * st) - np.sum(own)),
        ]
        for m, ij in enumerate(self.pairs):
            for part in np.array_split(ij, max(1, len(ij) // 500_000)):
                i, j = part[:, 0], part[:, 1]
                self.apart[m] += [
                    (2 * np.sum(k[i] * k[j]), np.sum(k[i] * s[j] + k[j] * s[i])),
                    (2 * np.sum(k[i] * k[j][:, flip]),
                     np.sum(k[i] * s[j][:, flip] + k[j] * s[i][:, flip])),
                    (2 * np.sum(kt[i] * kt[j]), np.sum(kt[i] * st[j] + kt[j] * st[i])),
                ]  # fmt: skip

    def report(self) -> list[str]:
        """The lifts (same heading / opposite heading / any), a line each."""

        def three(t: np.ndarray) -> str:
            return " / ".join(f"{o / e:.2f}" for o, e in t)

        out = [f"  the same cell: {three(self.same_cell)}"]
        for m, (lo, hi) in enumerate(itertools.pairwise(LIFT_BINS)):
            out.append(f"  cells {lo:.0f}-{hi:.0f} m apart ({len(self.pairs[m]):,} pairs): "
                       f"{three(self.apart[m])}")  # fmt: skip
        return out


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
    wet_runs = wet = 0
    lift = BlockLift(ev, states.p_block[1])
    for r in range(args.realizations):
        real = ev.realization(r)
        s = int(real.wet_share > 0.5)
        if s:
            wet += 1
            lift.add(real.t_arc)
        impassable = ~np.isfinite(real.t_arc)
        arcs[s] += np.bincount(bins[s], minlength=n_bins)[:n_bins]
        hits[s] += np.bincount(bins[s], weights=impassable, minlength=n_bins)[:n_bins]
        if s == 0:
            continue
        oracle = ev._oracle(real)
        if not oracle.arrived:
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
    print(f"\none block's lift on others (same heading / opposite / any), over {wet} wet "
          f"realizations ({lift.arcs.size:,} maneuvers with 0 < p_block < 1 in "
          f"{lift.shape[0]:,} cells):")  # fmt: skip
    print("\n".join(lift.report()))
    print(f"\nwet runs in which the oracle arrives: {wet_runs}")
    for name in args.strategies:
        if wet_runs:
            share = unforeseen[name] / blocks[name] if blocks[name] else 0.0
            print(f"  {name:20s} {replans[name] / wet_runs:6.1f} re-plans, "
                  f"{blocks[name] / wet_runs:8.1f} blocked arcs sensed per run, "
                  f"{share:.1%} of them p_block = 0 in the wet state")  # fmt: skip


if __name__ == "__main__":
    main()
