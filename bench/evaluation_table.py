"""The README's evaluation tables, from the ``evaluation.json`` files of a finished run.

Prints three Markdown tables: a headline per mission (``hyperpath_adaptive`` against the
blind ``fastest_C`` and the ``oracle``), the same split by the realization's soil (dry or
wet, from ``evaluation.parquet``), and the full table (every strategy and metric, each
mean with its standard error).

Run after ``make run``::

    .venv/bin/python bench/evaluation_table.py [results]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pandas as pd

HEADLINE = ("hyperpath_adaptive", "fastest_C", "oracle")


def _v(m: dict, key: str, digits: int = 1) -> str:
    value = m.get(key)
    if value is None:
        return "–"
    se = m.get(f"{key}_se")
    text = f"{value:.{digits}f}"
    return f"{text} ± {se:.{digits}f}" if se is not None else text


def evaluations(results: Path) -> list[tuple[str, str, dict]]:
    """(region, mission, evaluation.json) of every evaluated mission, sorted."""
    out = []
    for path in sorted(results.glob("*/plans/*/evaluation.json")):
        out.append((path.parts[-4], path.parts[-2], json.loads(path.read_text())))
    return out


def headline(evals: list[tuple[str, str, dict]]) -> str:
    head = (
        "| mission | realizations | arrived: hyperpath / fastest / oracle "
        "| mean time, s: hyperpath / fastest / oracle "
        "| mean exposure, s: hyperpath / fastest |\n|---|---|---|---|---|\n"
    )
    rows = []
    for region, mission, ev in evals:
        s = ev["strategies"]
        arrived = " / ".join(f"{s[n]['arrived_fraction']:.2f}" for n in HEADLINE)
        time = " / ".join(_v(s[n], "time_mean_s", 0) for n in HEADLINE)
        exposure = " / ".join(_v(s[n], "exposure_mean_s", 0) for n in HEADLINE[:2])
        rows.append(
            f"| `{region}/{mission}` | {ev['realizations']} | {arrived} | {time} | {exposure} |"
        )
    return head + "\n".join(rows)


def by_soil(results: Path, evals: list[tuple[str, str, dict]]) -> str:
    """Arrival, mean time and exposure, and re-plans per run of the headline strategies,
    dry and wet (time and exposure over the runs that arrived).

    A realization counts as wet when more than half of the cells the runs crossed were
    wet (``wet_share`` > 0.5; with uniform wetness it is 0 or 1).
    """
    head = (
        "| mission | soil | realizations | arrived: hyperpath / fastest / oracle "
        "| mean time, s: hyperpath / fastest / oracle | mean exposure, s: hyperpath / fastest "
        "| re-plans per run: hyperpath / fastest |\n|---|---|---|---|---|---|---|\n"
    )
    rows = []
    for region, mission, _ in evals:
        runs = pd.read_parquet(results / region / "plans" / mission / "evaluation.parquet")
        runs = runs[runs.strategy.isin(HEADLINE)]
        runs = runs.assign(soil=(runs.wet_share > 0.5).map({False: "dry", True: "wet"}))
        for soil, g in runs.groupby("soil"):
            s = {name: r for name, r in g.groupby("strategy")}
            arrived = " / ".join(f"{s[n].arrived.mean():.2f}" for n in HEADLINE)
            time = " / ".join(f"{s[n].time_s[s[n].arrived].mean():.0f}" for n in HEADLINE)
            exposure = " / ".join(
                f"{s[n].exposure_s[s[n].arrived].mean():.0f}" for n in HEADLINE[:2]
            )
            replans = " / ".join(f"{s[n].replans.mean():.1f}" for n in HEADLINE[:2])
            rows.append(
                f"| `{region}/{mission}` | {soil} | {g.realization.nunique()} | {arrived} "
                f"| {time} | {exposure} | {replans} |"
            )
    return head + "\n".join(rows)


def full(evals: list[tuple[str, str, dict]]) -> str:
    head = (
        "| mission | strategy | arrived | time mean, s | time p95, s | time CVaR90, s "
        "| exposure mean, s | observer-s mean | p_seen | replans mean | regret mean, s |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    rows = []
    for region, mission, ev in evals:
        for name, m in ev["strategies"].items():
            rows.append(
                f"| `{region}/{mission}` | `{name}` | {_v(m, 'arrived_fraction', 2)} "
                f"| {_v(m, 'time_mean_s')} | {_v(m, 'time_p95_s')} | {_v(m, 'time_cvar90_s')} "
                f"| {_v(m, 'exposure_mean_s')} | {_v(m, 'observer_seconds_mean')} "
                f"| {_v(m, 'p_seen', 2)} | {_v(m, 'replans_mean', 2)} "
                f"| {_v(m, 'regret_mean_s')} |"
            )
    return head + "\n".join(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("results", nargs="?", default="results", type=Path)
    args = ap.parse_args()
    evals = evaluations(args.results)
    if not evals:
        raise SystemExit(f"no evaluation.json under {args.results}/*/plans/*: run `make run`")
    print(headline(evals))
    print()
    print(by_soil(args.results, evals))
    print()
    print(full(evals))


if __name__ == "__main__":
    main()
