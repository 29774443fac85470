"""Benchmark: the whole-tile west–east mission, every realization timed.

The case of the scale issue: the whole Big Tujunga tile (≈ 690 km², 40 members, 20
observers on the highest ground, ``bench/scale.py``'s tile settings) with the mission
(377500, 3798000) → (411000, 3798000). The workflow computes the region and plans the
mission (``evaluation.realizations: 0``, so that its evaluation job does not run); this
script then drives the strategies through the held-out realizations itself, one after the
other, and prints per realization its soil (wet share), its wall time, the peak memory
so far and per strategy whether it arrived, its time and its re-plans; then per strategy
over the wet realizations in which the oracle arrives: the share that arrives, the
re-plans per run and the share that fell back to the last resort (the strategy's own
re-plan found no way on), and the peak RSS.

Usage::

    .venv/bin/python bench/tile_mission.py [--realizations 20] [--workdir DIR]
        [--skip-workflow] [--strategies ...] [--only R ...]
        [--last-resort soil_state|pooled] [--profile]
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import pstats
import resource
import time
from pathlib import Path
from typing import Any

import pandas as pd
from scale import region, run_snakemake

from ugvplan.evaluation.settings import LAST_RESORTS

REPO = Path(__file__).resolve().parents[1]
START, GOAL = (377500, 3798000), (411000, 3798000)
SHOWN = ("hyperpath_belief", "hyperpath_adaptive", "priced_route", "replanning_route",
         "soil_clairvoyant", "fastest_C", "oracle")  # fmt: skip


def run_workflow(workdir: Path) -> float:
    """Compute the tile and plan the mission (no evaluation job); the elapsed seconds."""
    r = region("tile")
    r["missions"] = {"west_east": {"start": list(START), "goal": list(GOAL)}}
    r["evaluation"] = {"realizations": 0}
    targets = ["results/tile/plans/west_east/summary.json", "results/tile/region.json"]
    return run_snakemake(workdir, {"tile": r}, targets)


def load_mission(results: Path, realizations: int, last_resort: str | None = None) -> Any:
    """The mission's evaluator (an ``ugvplan.evaluation.evaluate.Evaluator``) on the
    workflow's ``results``, with ``evaluation.realizations`` and ``evaluation.last_resort``
    set (None: the default); prints the time it took and the peak memory."""
    from ugvplan.evaluation.evaluate import mission_evaluators

    region_dir = results / "tile"
    t0 = time.perf_counter()
    _, by_mission = mission_evaluators(
        region_dir, {"west_east": region_dir / "plans" / "west_east"},
        {"realizations": realizations, **({"last_resort": last_resort} if last_resort else {})},
    )  # fmt: skip
    (base,) = by_mission["west_east"]
    print(f"re-planned the mission and loaded its world in {time.perf_counter() - t0:.1f} s "
          f"({base.graph.n_arcs:,} arcs), peak RSS so far {_peak_gb():.2f} GB")  # fmt: skip
    return base


def evaluate(
    results: Path,
    realizations: int,
    strategies: tuple,
    only: list[int] | None = None,
    last_resort: str | None = None,
    profile: bool = False,
) -> pd.DataFrame:
    """The ``strategies`` through ``realizations`` test-stream realizations (or the
    realizations ``only``), one after the other on one evaluator (no second planner
    workspace: the least memory), with ``evaluation.last_resort`` set to ``last_resort``
    (None: the default); one row per realization and strategy, with the realization's
    wall time ``seconds``. With ``profile``, each realization runs under cProfile and its
    30 costliest calls (cumulative) are printed after it."""
    base = load_mission(results, realizations, last_resort)
    out = []
    for r in only if only is not None else range(realizations):
        prof = cProfile.Profile() if profile else None
        t = time.perf_counter()
        with prof or contextlib.nullcontext():
            rows = base._one(r, strategies=strategies)
        seconds = time.perf_counter() - t
        for row in rows:
            row["seconds"] = seconds
        out += rows
        wet = rows[0]["wet_share"]
        print(f"realization {r:2d} ({'wet' if wet > 0.5 else 'dry'}): {seconds:6.1f} s, "
              f"peak RSS so far {_peak_gb():.2f} GB", flush=True)  # fmt: skip
        if prof is not None:
            pstats.Stats(prof).sort_stats("cumulative").print_stats(30)
    return pd.DataFrame(out)


def _peak_gb() -> float:
    """The peak resident memory of this process so far, GB."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6


def report(runs: pd.DataFrame) -> None:
    runs = runs[runs["strategy"].isin(SHOWN)].copy()
    runs["wet"] = runs["wet_share"] > 0.5
    wide = runs.pivot_table(index=["realization", "wet", "seconds"], columns="strategy",
                            values=["arrived", "replans", "fell_back"], observed=True)  # fmt: skip
    print(wide.to_string())
    oracle = runs[runs.strategy == "oracle"].set_index("realization")["arrived"]
    wet = runs[runs.wet & runs.realization.map(oracle)]
    n = wet["realization"].nunique()
    print(f"\nwet realizations in which the oracle arrives: {n}")
    if n:
        summary = wet.groupby("strategy", observed=True).agg(
            arrived=("arrived", "mean"), replans=("replans", "mean"),
            fell_back=("fell_back", "mean"),
        )  # fmt: skip
        print(summary.loc[[s for s in SHOWN if s in summary.index]].round(2).to_string())
    secs = runs.drop_duplicates("realization").groupby("wet")["seconds"].agg(["min", "max"])
    print("\nrealization wall time (s) by soil:\n" + secs.round(1).to_string())
    print(f"peak RSS of the evaluation: {_peak_gb():.2f} GB")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--realizations", type=int, default=20)
    ap.add_argument("--workdir", type=Path, default=REPO / "bench" / "out" / "tile_west_east")
    ap.add_argument("--skip-workflow", action="store_true",
                    help="the workdir's results are computed already")  # fmt: skip
    ap.add_argument("--strategies", nargs="+", default=[s for s in SHOWN if s != "oracle"],
                    help="the strategies driven (the oracles always run)")  # fmt: skip
    ap.add_argument("--only", type=int, nargs="+",
                    help="drive these realizations only (0 ≤ r < --realizations)")  # fmt: skip
    ap.add_argument("--last-resort", choices=LAST_RESORTS,
                    help="evaluation.last_resort (default: the project's)")  # fmt: skip
    ap.add_argument("--profile", action="store_true",
                    help="each realization under cProfile, its costliest calls shown")  # fmt: skip
    args = ap.parse_args()
    if not args.skip_workflow:
        print(f"workflow (tile and plan): {run_workflow(args.workdir):.0f} s")
    t0 = time.perf_counter()
    runs = evaluate(args.workdir / "results", args.realizations, tuple(args.strategies),
                    args.only, args.last_resort, args.profile)  # fmt: skip
    n = len(args.only) if args.only else args.realizations
    print(f"evaluation of {n} realizations: {time.perf_counter() - t0:.0f} s")
    if not args.only:
        suffix = f"_{args.last_resort}" if args.last_resort else ""
        runs.to_parquet(args.workdir / f"runs{suffix}.parquet")
    report(runs)


if __name__ == "__main__":
    main()
