"""Benchmark: the whole-tile west–east mission, every realization timed.

The case of the scale issue: the whole Big Tujunga tile (≈ 690 km², 40 members, 20
observers on the highest ground, ``bench/scale.py``'s tile settings) with the mission
(377500, 3798000) → (411000, 3798000). The workflow computes the region and plans the
mission (``evaluation.realizations: 0``, so that its evaluation job does not run); this
script then drives every strategy through the held-out realizations itself, two at a time
in threads as the evaluate job does, and prints per realization its soil (wet share), its
wall time and per strategy whether it arrived, its time and its re-plans; then per
strategy over the wet realizations in which the oracle arrives: the share that arrives and
the re-plans per run, and the peak RSS.

Usage::

    .venv/bin/python bench/tile_mission.py [--realizations 20] [--workdir DIR]
        [--skip-workflow] [--strategies ...] [--workers 1]
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

import numba
import pandas as pd
import yaml
from scale import region

REPO = Path(__file__).resolve().parents[1]
START, GOAL = (377500, 3798000), (411000, 3798000)
SHOWN = ("hyperpath_belief", "hyperpath_adaptive", "priced_route", "replanning_route",
         "soil_clairvoyant", "fastest_C", "oracle")  # fmt: skip


def run_workflow(workdir: Path) -> float:
    """Compute the tile and plan the mission (no evaluation job); the elapsed seconds."""
    r = region("tile")
    r["missions"] = {"west_east": {"start": list(START), "goal": list(GOAL)}}
    r["evaluation"] = {"realizations": 0}
    workdir.mkdir(parents=True, exist_ok=True)
    config = {"results": "results", "members_per_job": 20, "regions": {"tile": r}}
    (workdir / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    targets = ["results/tile/plans/west_east/summary.json", "results/tile/region.json"]
    cmd = [
        str(Path(sys.executable).parent / "snakemake"), *targets,
        "--snakefile", str(REPO / "Snakefile"), "--directory", str(workdir),
        "--configfile", str(workdir / "config.yaml"), "--replace-workflow-config",
        "--cores", "2", "--quiet", "rules",
    ]  # fmt: skip
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=workdir, capture_output=True, text=True)
    if proc.returncode != 0:
        print(proc.stdout[-3000:], proc.stderr[-3000:], file=sys.stderr)
        raise SystemExit("snakemake failed")
    return time.perf_counter() - t0


def evaluate(results: Path, realizations: int, strategies: tuple, workers: int = 1) -> pd.DataFrame:
    """The ``strategies`` through ``realizations`` test-stream realizations; one row per
    realization and strategy, with the realization's wall time ``seconds``. With one
    worker the realizations run one after the other on the evaluator itself (no second
    planner workspace: the least memory)."""
    from ugvplan.evaluation.evaluate import (
        EvaluationSettings,
        Evaluator,
        load_world,
        replan_from_summary,
    )
    from ugvplan.models.vehicle import load_vehicle
    from ugvplan.plan.mission import read_region
    from ugvplan.settings import RegionSettings

    region_dir = results / "tile"
    settings = RegionSettings.read(region_dir / "region.json")
    ev_settings = EvaluationSettings.for_region(settings, realizations=realizations)
    data = read_region(region_dir)
    t0 = time.perf_counter()
    (plan,) = replan_from_summary(
        data, region_dir / "plans" / "west_east" / "summary.json",
        load_vehicle(settings.vehicle).v_max_mps,
    )  # fmt: skip
    print(f"re-planned the mission in {time.perf_counter() - t0:.1f} s "
          f"({plan.graph.n_arcs:,} arcs)")  # fmt: skip
    del data
    world = load_world(region_dir, settings)
    base = Evaluator(plan, world, ev_settings)
    local = threading.local()

    def one(r: int) -> tuple[list[dict], float]:
        if workers == 1:
            local.ev = base
        elif not hasattr(local, "ev"):
            numba.set_num_threads(1)
            local.ev = base._clone()
        t = time.perf_counter()
        rows = local.ev._one(r, strategies=strategies)
        return rows, time.perf_counter() - t

    out = []
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(one, r): r for r in range(realizations)}
        for fut in as_completed(futures):
            rows, seconds = fut.result()
            for row in rows:
                row["seconds"] = seconds
            out += rows
            r = futures[fut]
            wet = rows[0]["wet_share"]
            print(f"realization {r:2d} ({'wet' if wet > 0.5 else 'dry'}): {seconds:6.1f} s",
                  flush=True)  # fmt: skip
    return pd.DataFrame(out)


def report(runs: pd.DataFrame) -> None:
    runs = runs[runs["strategy"].isin(SHOWN)].copy()
    runs["wet"] = runs["wet_share"] > 0.5
    wide = runs.pivot_table(index=["realization", "wet", "seconds"], columns="strategy",
                            values=["arrived", "replans"], observed=True)  # fmt: skip
    print(wide.to_string())
    oracle = runs[runs.strategy == "oracle"].set_index("realization")["arrived"]
    wet = runs[runs.wet & runs.realization.map(oracle)]
    n = wet["realization"].nunique()
    print(f"\nwet realizations in which the oracle arrives: {n}")
    if n:
        summary = wet.groupby("strategy", observed=True).agg(
            arrived=("arrived", "mean"), replans=("replans", "mean")
        )
        print(summary.loc[[s for s in SHOWN if s in summary.index]].round(2).to_string())
    secs = runs.drop_duplicates("realization").groupby("wet")["seconds"].agg(["min", "max"])
    print("\nrealization wall time (s) by soil:\n" + secs.round(1).to_string())
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6
    print(f"peak RSS of the evaluation: {rss:.2f} GB")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--realizations", type=int, default=20)
    ap.add_argument("--workdir", type=Path, default=REPO / "bench" / "out" / "tile_west_east")
    ap.add_argument("--skip-workflow", action="store_true",
                    help="the workdir's results are computed already")  # fmt: skip
    ap.add_argument("--strategies", nargs="+", default=[s for s in SHOWN if s != "oracle"],
                    help="the strategies driven (the oracles always run)")  # fmt: skip
    ap.add_argument("--workers", type=int, default=1, help="realizations at once (threads)")
    args = ap.parse_args()
    if not args.skip_workflow:
        print(f"workflow (tile and plan): {run_workflow(args.workdir):.0f} s")
    t0 = time.perf_counter()
    runs = evaluate(
        args.workdir / "results", args.realizations, tuple(args.strategies), args.workers
    )
    print(f"evaluation of {args.realizations} realizations: {time.perf_counter() - t0:.0f} s")
    runs.to_parquet(args.workdir / "runs.parquet")
    report(runs)


if __name__ == "__main__":
    main()
