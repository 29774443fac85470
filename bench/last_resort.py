"""Choosing ``evaluation.last_resort`` on the validation stream.

For every planned mission of a finished run (``make run``), drives the strategies that
know the soil (``hyperpath_belief`` once its belief is certain, ``soil_clairvoyant``)
through the same **validation** realizations (never the reported test stream) with each
choice of :data:`ugvplan.evaluation.settings.LAST_RESORTS` (what a strategy falls back
to when its own re-plan finds no way on), and prints per mission and strategy the paired
differences ``soil_state − pooled``: arrivals, failure-counted time and exposure (mean ±
SE, ``*`` where mean ± 1.96 SE excludes 0), and re-plans per run; then the same over
the missions, every mission weighing the same.

Usage::

    .venv/bin/python bench/last_resort.py [results] [--realizations 100]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import pandas as pd

from ugvplan.evaluation.evaluate import Evaluator, evaluate_together, mission_evaluators
from ugvplan.evaluation.settings import LAST_RESORTS
from ugvplan.evaluation.statistics import FAILURE_COUNTED, paired, with_derived_columns
from ugvplan.plan.legs import join_leg_runs

KNOW_THE_SOIL = ("hyperpath_belief", "soil_clairvoyant")
COLUMNS = ((FAILURE_COUNTED, "time"), ("exposure_s", "exposure"), ("replans", "re-plans"))


def runs_of(region_dir: Path, realizations: int) -> dict[str, pd.DataFrame]:
    """Per mission, the runs of :data:`KNOW_THE_SOIL` with every last resort on the same
    validation realizations, the strategy named ``<strategy>@<last resort>``."""
    plan_dirs = {p.parent.name: p.parent for p in sorted(region_dir.glob("plans/*/summary.json"))}
    settings, by_mission = mission_evaluators(
        region_dir, plan_dirs, {"stream": "validation", "realizations": realizations}
    )
    out: dict[str, list[pd.DataFrame]] = {name: [] for name in by_mission}
    for choice in LAST_RESORTS:
        chosen = replace(settings, last_resort=choice)
        evaluators = [
            Evaluator(ev.plan, ev.world, chosen) for legs in by_mission.values() for ev in legs
        ]
        parts = iter(t for t, _ in evaluate_together(evaluators, strategies=KNOW_THE_SOIL))
        for name, legs in by_mission.items():
            t = join_leg_runs([next(parts) for _ in legs]).astype({"strategy": str})
            t = with_derived_columns(t[t["strategy"].isin(KNOW_THE_SOIL)], settings.max_time_factor)
            t["strategy"] = t["strategy"] + "@" + choice
            out[name].append(t)
    return {name: pd.concat(tables, ignore_index=True) for name, tables in out.items()}


def differences(runs: pd.DataFrame, strategy: str) -> dict:
    """``soil_state − pooled`` of ``strategy``, paired, per column of :data:`COLUMNS`."""
    a, b = f"{strategy}@soil_state", f"{strategy}@pooled"
    row: dict = {}
    for col, short in COLUMNS:
        p = paired(runs.astype({col: float}), a, b, col)
        row[short] = (p["mean_difference"], p["se"])
    arrived = runs.groupby("strategy")["arrived"].sum()
    row["arrived"] = (int(arrived.get(a, 0)), int(arrived.get(b, 0)))
    return row


def shown(d: tuple) -> str:
    mean, se = d
    if mean is None or se is None:
        return "—"
    star = "*" if se > 0 and abs(mean) > 1.96 * se else ""
    return f"{mean:+.1f} ± {se:.1f}{star}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("results", nargs="?", default="results", type=Path)
    ap.add_argument("--realizations", type=int, default=100)
    args = ap.parse_args()
    rows = []
    for region_dir in sorted(p for p in args.results.iterdir() if (p / "region.json").exists()):
        t0 = time.perf_counter()
        for mission, runs in runs_of(region_dir, args.realizations).items():
            for strategy in KNOW_THE_SOIL:
                rows.append({"mission": f"{region_dir.name}/{mission}", "strategy": strategy,
                             **differences(runs, strategy)})  # fmt: skip
        print(f"{region_dir.name}: {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    table = pd.DataFrame(rows)
    print(f"validation stream, {args.realizations} realizations: soil_state − pooled")
    view = table.copy()
    for _, short in COLUMNS:
        view[short] = view[short].map(shown)
    view["arrived"] = view["arrived"].map(lambda a: f"{a[0]} vs {a[1]}")
    print(view.to_string(index=False))
    print("over the missions (each weighing the same):")
    for strategy, part in table.groupby("strategy"):
        cells = []
        for _, short in COLUMNS:
            known = [d for d in part[short] if d[0] is not None and d[1] is not None]
            mean = sum(m for m, _ in known) / len(known)
            se = math.sqrt(sum(s * s for _, s in known)) / len(known)
            cells.append(f"{short} {shown((mean, se))}")
        print(f"  {strategy}: " + ", ".join(cells))


if __name__ == "__main__":
    main()
