"""The held-out evaluation under truths unlike the plan (the README's misspecified truths).

For every region of a finished run, evaluates its planned missions (the plans of
``plans/<mission>/``, re-planned exactly from their summaries) on the test stream under
each truth of :data:`TRUTHS`, and writes each truth's evaluation files to
``results/<region>/truths/<truth>/<mission>/``; then prints the paired tables of
``bench/evaluation_table.py`` for each truth. The realizations are the same under every
truth (the window is fixed by the region), so the truths are paired too.

Run after ``make run``::

    .venv/bin/python bench/evaluation_truths.py [results] [--realizations 100] [--truths ...]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ugvplan.evaluation.evaluate import evaluate_plans
from ugvplan.settings import RegionSettings

sys.path.insert(0, str(Path(__file__).parent))
import evaluation_table


def truths(region: RegionSettings) -> dict[str, dict]:
    """The truths, some relative to the region's own models."""
    rmse = float(region.member.rmse_m)
    return {
        "plan": {},
        # each axis σ = 100 m / √2: the true post is on average ~89 m, RMS 100 m, away
        "observers_100m": {"observers": {"position_jitter_m": 100.0 / 2**0.5}},
        "dem_error_x3": {"dem_error": {"rmse_m": 3.0 * rmse}},
        "patchy_soil": {"soil": {"wetness": "patchy"}},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("results", nargs="?", default="results", type=Path)
    ap.add_argument("--realizations", type=int, default=None, help="default the region's")
    ap.add_argument("--truths", nargs="*", default=None, help="default all")
    args = ap.parse_args()
    regions = sorted(p for p in args.results.iterdir() if (p / "region.json").exists())
    names: list[str] = []
    for region_dir in regions:
        region = RegionSettings.read(region_dir / "region.json")
        plans = {
            p.parent.name: p.parent
            for p in sorted((region_dir / "plans").glob("*/hyperpath.parquet"))
        }
        for name, truth in truths(region).items():
            if args.truths and name not in args.truths:
                continue
            names.append(name) if name not in names else None
            out = {m: region_dir / "truths" / name / m for m in plans}
            overrides: dict = {"truth": truth}
            if args.realizations:
                overrides["realizations"] = args.realizations
            t0 = time.perf_counter()
            evaluate_plans(region_dir, plans, out, overrides)
            print(
                f"{region_dir.name}: {name}: {len(plans)} missions in "
                f"{time.perf_counter() - t0:.1f} s",
                file=sys.stderr,
                flush=True,
            )
    for name in names:
        evals = evaluation_table.evaluations(args.results, f"truths/{name}")
        factor_of = {(r, m): ev["settings"]["max_time_factor"] for r, m, ev, _ in evals}
        text, ratios, signs = evaluation_table.paired_table(evals, factor_of)
        print(f"### truth: {name}\n")
        print(text)
        print()
        print(evaluation_table.verdict_table(signs))
        print()
        print(evaluation_table.across_table(ratios))
        print()


if __name__ == "__main__":
    main()
