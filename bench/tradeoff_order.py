"""Benchmark: the held-out trade-off's two orders on one mission of a finished run.

Where a mission's validation realizations do not fit in memory together (more than one
group of ``TRADEOFF_HELD_BYTES``), :func:`ugvplan.evaluation.evaluate.heldout_tradeoff`
either draws each group once and plans every λ again for it, or plans each λ once and
draws every realization again for it. This script runs it both ways, one after the other
in one process on the same evaluator, through the first ``--realizations`` validation
realizations, and prints the seconds of each, the order the default would take and whether
the two give the same points and baselines.

Usage (after ``bench/tile_mission.py``, whose results it reads by default)::

    .venv/bin/python bench/tradeoff_order.py [REGION_DIR MISSION] [--realizations 2]
"""

from __future__ import annotations

import argparse
import logging
import resource
import time
from pathlib import Path

from ugvplan.evaluation.evaluate import heldout_tradeoff, mission_evaluators

REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("region", type=Path, nargs="?",
                    default=REPO / "bench/out/tile_west_east/results/tile")  # fmt: skip
    ap.add_argument("mission", nargs="?", default="west_east")
    ap.add_argument("--realizations", type=int, default=2)
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    t0 = time.perf_counter()
    _, by_mission = mission_evaluators(
        args.region, {args.mission: args.region / "plans" / args.mission},
        {"realizations": 1, "tradeoff_realizations": args.realizations},
    )  # fmt: skip
    legs = by_mission[args.mission]
    print(f"loaded in {time.perf_counter() - t0:.1f} s", flush=True)
    out = {}
    for redraw in (False, True):
        t = time.perf_counter()
        out[redraw] = heldout_tradeoff(legs, redraw=redraw)
        order = "each λ planned once, drawn again" if redraw else "each group drawn once"
        print(f"{order}: {time.perf_counter() - t:.1f} s", flush=True)
    print("the same points and baselines:", out[False] == out[True])
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6
    print(f"peak RSS of this process: {peak:.2f} GB")


if __name__ == "__main__":
    main()
