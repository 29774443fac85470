"""The held-out evaluation of planner choices on computed regions (how the defaults are
chosen).

For each region and mission, plans with each variant of :data:`VARIANTS` and drives the
strategies through the same held-out realizations of the **validation** stream (never
the test stream the README reports: the defaults cannot be tuned to the reported
realizations); prints, per variant, the arrival rate,
time (over the oracle's) and exposure (over the blind ``fastest_C``'s) of the strategy
(``--strategy``, default ``hyperpath_belief``), every mission weighing the same
(:func:`choice_table`; a mission that a variant cannot plan is counted as such).

Run after ``make run``::

    .venv/bin/python bench/planner_choices.py [results] [--realizations 100]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pandas as pd

from ugvplan.errors import InputError
from ugvplan.evaluation.evaluate import Evaluator, evaluate_together, load_world
from ugvplan.evaluation.settings import EvaluationSettings
from ugvplan.models.vehicle import load_vehicle
from ugvplan.plan.mission import plan_region_mission, read_region
from ugvplan.plan.planner import PlannerOptions
from ugvplan.settings import RegionSettings

#: name → planner options (the others at their defaults: risk_model exposure, p_any,
#: block_probability with max_block_probability 0.5, delay floor 0.05 s).
VARIANTS = {
    "thesis (R, forbid)": dict(risk_model="thesis", risk_measure="R",
                               sometimes_impassable="forbid", delay_floor_s=0.0,
                               block_price=0.0),
    "thesis (R), p_block ≤ 0.5": dict(risk_model="thesis", risk_measure="R", block_price=0.0),
    "λ=1, forbid": dict(exposure_weight=1.0, sometimes_impassable="forbid", block_price=0.0),
    "λ=0, β=4": dict(exposure_weight=0.0, block_price=4.0),
    "λ=0.5, β=4": dict(exposure_weight=0.5, block_price=4.0),
    "λ=1, β=0": dict(exposure_weight=1.0, block_price=0.0),
    "λ=1, β=1": dict(exposure_weight=1.0, block_price=1.0),
    "λ=1, β=4": dict(exposure_weight=1.0, block_price=4.0),
    "λ=1, β=4, p_block ≤ 0.25": dict(exposure_weight=1.0, block_price=4.0,
                                     max_block_probability=0.25),
    "λ=1, β=16 (default)": dict(exposure_weight=1.0, block_price=16.0),
    # the hazard-consistent price: rates that add over observers (the expected number of
    # observers in view, n_mean) instead of the saturating p_any
    "λ=1, β=16, n_mean": dict(exposure_weight=1.0, block_price=16.0, risk_measure="n_mean"),
    "λ=0.5, β=16, n_mean": dict(exposure_weight=0.5, block_price=16.0, risk_measure="n_mean"),
    "λ=1, β=64": dict(exposure_weight=1.0, block_price=64.0),
    "λ=1, β=256": dict(exposure_weight=1.0, block_price=256.0),
    "λ=1, β=16, p_block ≤ 0.25": dict(exposure_weight=1.0, block_price=16.0,
                                      max_block_probability=0.25),
    "λ=1, β=16, p_block ≤ 0.1": dict(exposure_weight=1.0, block_price=16.0,
                                     max_block_probability=0.1),
    "λ=2, β=4": dict(exposure_weight=2.0, block_price=4.0),
    "λ=4, β=4": dict(exposure_weight=4.0, block_price=4.0),
}  # fmt: skip


def missions(region_dir: Path) -> dict[str, tuple]:
    """(start, goal) of every planned mission of a region, from its summaries."""
    out = {}
    for s in sorted((region_dir / "plans").glob("*/summary.json")):
        d = json.loads(s.read_text())
        if d.get("status") == "ok":
            out[s.parent.name] = (tuple(d["start_xy"]), tuple(d["goal_xy"]))
    return out


def choice_table(runs: pd.DataFrame, strategy: str = "hyperpath_adaptive") -> pd.DataFrame:
    """Per variant, ``strategy`` against the blind ``fastest_C`` and the oracle.

    Every mission weighs the same: per mission and variant, the arrival rates, then the
    mean time and exposure of ``strategy`` over those of ``fastest_C`` (which
    the variant does not change) on the realizations in which both arrived (paired), the
    mean time over the oracle's on the realizations in which it arrived, and the re-plans
    per run; then the mean over the missions. ``unplannable`` counts the missions the
    variant cannot plan (left out of the means).
    """
    key = ["variant", "region", "mission"]
    t = runs.pivot_table(index=[*key, "realization"], columns="strategy",
                         values=["time_s", "exposure_s", "arrived", "replans"],
                         observed=True)  # fmt: skip
    rows = []
    for variant, g in t.groupby(level=0, sort=False):
        for _, m in g.groupby(level=[1, 2]):
            hp = m["arrived"][strategy].astype(bool)
            both = hp & m["arrived"]["fastest_C"].astype(bool)
            time, exposure = m["time_s"], m["exposure_s"]
            rows.append({
                "variant": variant,
                "arrived": hp.mean(),
                "arrived_fastest_C": m["arrived"]["fastest_C"].astype(bool).mean(),
                "arrived_oracle": m["arrived"]["oracle"].astype(bool).mean(),
                "time_vs_fastest_C": (time[strategy][both].mean()
                                      / time["fastest_C"][both].mean()),
                "exposure_vs_fastest_C": (exposure[strategy][both].mean()
                                          / exposure["fastest_C"][both].mean()),
                "time_vs_oracle": (time[strategy][hp].mean()
                                   / time["oracle"][hp].mean()),
                "replans": m["replans"][strategy].mean(),
            })  # fmt: skip
    per_mission = pd.DataFrame(rows)
    table = per_mission.groupby("variant", sort=False).mean()
    table.insert(0, "missions", per_mission.groupby("variant", sort=False).size())
    unplannable = runs[runs.strategy == "unplannable"].groupby("variant").size()
    table["unplannable"] = unplannable.reindex(table.index).fillna(0).astype(int)
    return table


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("results", nargs="?", default="results", type=Path)
    ap.add_argument("--realizations", type=int, default=100)
    ap.add_argument("--variants", nargs="*", default=list(VARIANTS))
    ap.add_argument(
        "--strategy", default="hyperpath_belief", help="the strategy the variants are judged by"
    )
    args = ap.parse_args()
    rows = []
    for region_dir in sorted(p for p in args.results.iterdir() if (p / "region.json").exists()):
        region = RegionSettings.read(region_dir / "region.json")
        data = read_region(region_dir)
        v_max = load_vehicle(region.vehicle).v_max_mps
        world = load_world(region_dir, region)
        settings = EvaluationSettings.for_region(
            region, realizations=args.realizations, stream="validation"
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
            done = evaluate_together(evs, strategies=(args.strategy, "fastest_C"))
            for name, (runs, _) in zip(plans, done, strict=True):
                runs = runs.assign(region=region_dir.name, mission=name, variant=variant)
                rows.append(runs)
            for name in failed:
                row = {"region": region_dir.name, "mission": name, "variant": variant}
                rows.append(pd.DataFrame([{**row, "strategy": "unplannable"}]))
            print(f"{region_dir.name}: {variant} done", flush=True)
    runs = pd.concat(rows, ignore_index=True)
    pd.set_option("display.width", 160)
    table = choice_table(runs, args.strategy)
    table = table.reindex([v for v in VARIANTS if v in table.index])
    print(table.round(3).to_string())
    out = args.results / "planner_choices.parquet"
    runs.to_parquet(out)
    print(f"\nruns: {out}")


if __name__ == "__main__":
    main()
