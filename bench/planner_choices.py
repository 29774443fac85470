"""The held-out evaluation of planner choices on computed regions (how the defaults were
chosen).

For each region and mission, plans with each variant of :data:`VARIANTS` and drives the
strategies through the same held-out realizations; prints, per variant, the arrival rate,
mean (and CVaR90) time and mean exposure of ``hyperpath_adaptive`` next to the blind
``fastest_C`` and the ``oracle``, pooled over the missions (a mission that a variant
cannot plan is reported as such).

Run after ``make run``::

    .venv/bin/python bench/planner_choices.py [results] [--realizations 100]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pandas as pd

from ugvplan.errors import InputError
from ugvplan.evaluate import EvaluationSettings, Evaluator, evaluate_together, load_world
from ugvplan.plan_io import plan_region_mission, read_region
from ugvplan.planning import PlannerOptions
from ugvplan.vehicle import load_vehicle

#: name → planner options (everything else at its default).
VARIANTS = {
    "thesis (R, forbid)": dict(risk_model="thesis", risk_measure="R",
                               sometimes_impassable="forbid", delay_floor_s=0.0),
    "exposure λ=2, forbid": dict(sometimes_impassable="forbid"),
    "exposure λ=2, p_block ≤ 0.5": dict(),
    "exposure λ=2, p_block ≤ 0.25": dict(max_block_probability=0.25),
    "exposure λ=2, β=1": dict(block_price=1.0),
    "exposure λ=2, β=4": dict(block_price=4.0),
    "exposure λ=0.5, β=1": dict(exposure_weight=0.5, block_price=1.0),
    "exposure λ=8, β=1": dict(exposure_weight=8.0, block_price=1.0),
    "exposure λ=0.25, β=1": dict(exposure_weight=0.25, block_price=1.0),
    "exposure λ=0.5, β=0": dict(exposure_weight=0.5),
    "exposure λ=0.5, β=4": dict(exposure_weight=0.5, block_price=4.0),
    "exposure λ=1, β=1": dict(exposure_weight=1.0, block_price=1.0),
    "exposure λ=1, β=4": dict(exposure_weight=1.0, block_price=4.0),
}  # fmt: skip


def missions(region_dir: Path) -> dict[str, tuple]:
    """(start, goal) of every planned mission of a region, from its summaries."""
    out = {}
    for s in sorted((region_dir / "plans").glob("*/summary.json")):
        d = json.loads(s.read_text())
        if d.get("status") == "ok":
            out[s.parent.name] = (tuple(d["start_xy"]), tuple(d["goal_xy"]))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("results", nargs="?", default="results", type=Path)
    ap.add_argument("--realizations", type=int, default=100)
    ap.add_argument("--variants", nargs="*", default=list(VARIANTS))
    args = ap.parse_args()
    rows = []
    for region_dir in sorted(p for p in args.results.iterdir() if (p / "region.json").exists()):
        region = json.loads((region_dir / "region.json").read_text())
        data = read_region(region_dir)
        v_max = load_vehicle(region["vehicle"]).v_max_mps
        world = load_world(region_dir, region)
        settings = EvaluationSettings(
            **{**region["evaluation"], "realizations": args.realizations},
            seed=region["member"]["seed"],
        )
        for variant in args.variants:
            options = PlannerOptions.from_config(VARIANTS[variant])
            plans, failed = {}, []
            for name, (start, goal) in missions(region_dir).items():
                try:
                    plans[name] = plan_region_mission(
                        data, start, goal, v_max, options, sweep=False
                    )
                except InputError:
                    failed.append(name)
            evs = [Evaluator(p, world, settings) for p in plans.values()]
            for name, (runs, _) in zip(plans, evaluate_together(evs), strict=True):
                runs = runs.assign(region=region_dir.name, mission=name, variant=variant)
                rows.append(runs)
            for name in failed:
                row = {"region": region_dir.name, "mission": name, "variant": variant}
                rows.append(pd.DataFrame([{**row, "strategy": "unplannable"}]))
            print(f"{region_dir.name}: {variant} done", flush=True)
    runs = pd.concat(rows, ignore_index=True)
    keep = runs[runs["strategy"].isin(["hyperpath_adaptive", "fastest_C", "oracle"])]
    table = keep.groupby(["variant", "strategy"], observed=True).agg(
        missions=("mission", "nunique"),
        arrived=("arrived", "mean"),
        time_mean_s=("time_s", "mean"),
        exposure_mean_s=("exposure_s", "mean"),
        replans=("replans", "mean"),
    )
    pd.set_option("display.width", 160)
    print(table.round(3).to_string())
    per_mission = keep[keep.strategy == "hyperpath_adaptive"].pivot_table(
        index=["region", "mission"], columns="variant", values="time_s", aggfunc="mean"
    )
    print("\nhyperpath_adaptive mean time per mission (s):")
    print(per_mission.round(1).to_string())
    out = args.results / "planner_choices.parquet"
    runs.to_parquet(out)
    print(f"\nruns: {out}")


if __name__ == "__main__":
    main()
