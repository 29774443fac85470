"""Benchmark: the held-out trade-off's orders and threads on one mission of a finished run.

Where a mission's validation realizations do not fit in memory together (more than one
group of ``TRADEOFF_HELD_BYTES``), :func:`ugvplan.evaluation.evaluate.heldout_tradeoff`
either draws each group once and plans every λ again for it (``groups``), or plans each
λ once and draws every realization again for it (``redraw``), or takes the cheaper by
the times of its first plan and draws (``auto``); after its first plan it runs in
``workers`` threads (as many as fit in ``--memory-mb``, default the machine's memory).
This script runs it each way given, one after the other in one process on the same
evaluator, through the first ``--realizations`` validation realizations, and prints the
seconds of each, the resident memory it peaked at (sampled every 0.1 s) and whether every
run gives the same points and baselines as the first.

Usage (after ``bench/tile_mission.py``, whose results it reads by default)::

    .venv/bin/python bench/tradeoff_order.py [REGION_DIR MISSION] [--realizations 2] \\
        [--runs auto:1 auto:2]

``--runs groups:1 redraw:1`` compares the two orders in one thread.
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

from ugvplan.evaluation.evaluate import heldout_tradeoff, mission_evaluators
from ugvplan.io.memory import ResidentPeak, resident_bytes

REPO = Path(__file__).resolve().parents[1]
ORDERS = {"groups": False, "redraw": True, "auto": None}


def gb(n: int | None) -> str:
    return "?" if n is None else f"{n / 1e9:.2f}"


def run_spec(text: str) -> tuple[str, int]:
    """``ORDER:WORKERS`` (``redraw:2``) → (order, workers)."""
    order, _, workers = text.partition(":")
    if order not in ORDERS or not workers.isdigit() or int(workers) < 1:
        raise argparse.ArgumentTypeError(
            f"{text!r}: give ORDER:WORKERS, ORDER one of {', '.join(ORDERS)}, WORKERS >= 1"
        )
    return order, int(workers)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("region", type=Path, nargs="?",
                    default=REPO / "bench/out/tile_west_east/results/tile")  # fmt: skip
    ap.add_argument("mission", nargs="?", default="west_east")
    ap.add_argument("--realizations", type=int, default=2)
    ap.add_argument("--runs", type=run_spec, nargs="+", default=[("auto", 1), ("auto", 2)])
    ap.add_argument("--memory-mb", type=float, help="the job's memory (default the machine's)")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    t0 = time.perf_counter()
    _, by_mission = mission_evaluators(
        args.region, {args.mission: args.region / "plans" / args.mission},
        {"realizations": 1, "tradeoff_realizations": args.realizations},
    )  # fmt: skip
    legs = by_mission[args.mission]
    print(
        f"loaded in {time.perf_counter() - t0:.1f} s, {gb(resident_bytes())} GB resident",
        flush=True,
    )
    first = None
    for order, workers in args.runs:
        t = time.perf_counter()
        with ResidentPeak() as peak:
            out = heldout_tradeoff(
                legs, redraw=ORDERS[order], workers=workers, memory_mb=args.memory_mb
            )
        same = "" if first is None else f", the same points and baselines: {out == first}"
        first = out if first is None else first
        print(f"{order}:{workers}: {time.perf_counter() - t:.1f} s, peak {gb(peak.peak)} GB "
              f"resident{same}", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
