"""Choosing ``hyperpath_spatial``'s re-plan threshold on the validation stream.

For every planned mission of a finished run (``make run``), drives ``hyperpath_spatial``
with each threshold of ``--shifts`` (:data:`ugvplan.evaluation.evaluate.
SPATIAL_REPLAN_SHIFT`: how far P(wet) on the hyperpath must move before it is planned
again), and ``hyperpath_belief``, ``hyperpath_adaptive`` and ``priced_route`` once,
through the same **validation** realizations (never the reported test stream) under the
soil truth ``--wetness`` (default patchy), and prints per mission and threshold the
paired differences against those three: failure-counted time and exposure (mean ± SE,
``*`` where the 95 % interval excludes 0), and the re-plans per run.

Usage::

    .venv/bin/python bench/spatial_belief.py [results] [--realizations 40]
        [--shifts 0.1 0.25 0.5] [--wetness patchy|uniform]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import pandas as pd

import ugvplan.evaluation.evaluate as evaluate
from ugvplan.evaluation.settings import EvaluationSettings
from ugvplan.evaluation.statistics import FAILURE_COUNTED, paired, with_derived_columns
from ugvplan.evaluation.truth import Truth
from ugvplan.models.vehicle import load_vehicle
from ugvplan.plan.legs import join_leg_runs
from ugvplan.plan.mission import read_region
from ugvplan.settings import RegionSettings

BASELINES = ("hyperpath_belief", "hyperpath_adaptive", "priced_route")


def runs_of(region_dir: Path, realizations: int, truth: dict, shifts: list[float]) -> dict:
    """Per mission, one runs table of the baselines and of each threshold's strategy
    (named ``spatial@<shift>``), on the same validation realizations."""
    region = RegionSettings.read(region_dir / "region.json")
    settings = EvaluationSettings.for_region(
        region, stream="validation", realizations=realizations, truth=Truth.from_config(truth)
    )
    data = read_region(region_dir)
    v_max = load_vehicle(region.vehicle).v_max_mps
    plans = {
        p.parent.name: evaluate.replan_from_summary(data, p, v_max)
        for p in sorted((region_dir / "plans").glob("*/summary.json"))
    }
    del data
    world = evaluate.load_world(region_dir, region, truth=settings.truth)
    evaluators = [
        evaluate.Evaluator(leg, world, settings) for legs in plans.values() for leg in legs
    ]

    def tables(strategies: tuple) -> dict[str, pd.DataFrame]:
        parts = iter(t for t, _ in evaluate.evaluate_together(evaluators, strategies=strategies))
        return {name: join_leg_runs([next(parts) for _ in legs]) for name, legs in plans.items()}

    out = tables(BASELINES)
    for shift in shifts:
        evaluate.SPATIAL_REPLAN_SHIFT = shift
        spatial = tables(("hyperpath_spatial",))
        for name, t in spatial.items():
            t = t[t["strategy"] == "hyperpath_spatial"].copy()
            t["strategy"] = f"spatial@{shift:g}"
            base = out[name].astype({"strategy": str})
            out[name] = pd.concat([base, t.astype({"strategy": str})], ignore_index=True)
    return {name: (t, settings.max_time_factor) for name, t in out.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("results", nargs="?", default="results", type=Path)
    ap.add_argument("--realizations", type=int, default=40)
    ap.add_argument("--shifts", type=float, nargs="+", default=[0.1, 0.25, 0.5])
    ap.add_argument("--wetness", choices=("patchy", "uniform"), default="patchy")
    args = ap.parse_args()
    truth = {"soil": {"wetness": args.wetness}}
    rows = []
    for region_dir in sorted(p for p in args.results.iterdir() if (p / "region.json").exists()):
        t0 = time.perf_counter()
        for mission, (runs, factor) in runs_of(
            region_dir, args.realizations, truth, args.shifts
        ).items():
            runs = with_derived_columns(runs, factor)
            for shift in args.shifts:
                name = f"spatial@{shift:g}"
                row = {"mission": f"{region_dir.name}/{mission}", "shift": shift,
                       "replans": runs.loc[runs.strategy == name, "replans"].mean()}  # fmt: skip
                for base in BASELINES:
                    for col, short in ((FAILURE_COUNTED, "time"), ("exposure_s", "exp")):
                        p = paired(runs, name, base, col)
                        star = "*" if p["ci95_low"] is not None and (
                            p["ci95_low"] > 0 or p["ci95_high"] < 0) else ""  # fmt: skip
                        row[f"{short} vs {base}"] = (
                            f"{p['mean_difference']:+.1f} ± {p['se']:.1f}{star}"
                            if p["mean_difference"] is not None and p["se"] is not None
                            else "—"
                        )
                rows.append(row)
        print(f"{region_dir.name}: {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    table = pd.DataFrame(rows)
    print(f"validation stream, {args.realizations} realizations, soil {args.wetness}")
    print(table.to_string(index=False))


if __name__ == "__main__":
    main()
