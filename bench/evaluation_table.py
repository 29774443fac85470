"""The README's evaluation tables, from the evaluation files of a finished run.

Every strategy drives the same realizations, so the comparisons are **paired**: per
mission, the strategy (``--strategy``, default ``hyperpath_belief``) minus each competitor
(``fastest_C``, ``priced_route``, ``replanning_route``, ``hyperpath_adaptive``) in
failure-counted time (a failed run counts ``max_time_factor`` × the oracle's time;
realizations without any route are left out), in exposure and in the planner's objective
Σ t·(1 + λ·p) (both over the realizations where both arrived), with paired standard
errors, and McNemar's test on arrival; the count of missions on which it is
significantly better or worse than each; then, across missions, the mean of the
per-mission ratios with its 95 % interval over missions
(:mod:`ugvplan.evaluation.statistics`). Also a per-strategy table and the split by soil.

Run after ``make run`` (the test stream)::

    .venv/bin/python bench/evaluation_table.py [results]

or on the folders ``bench/evaluation_truths.py`` writes::

    .venv/bin/python bench/evaluation_table.py results --under truths/observers_100m
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

from ugvplan.evaluation.statistics import (
    across_missions,
    mcnemar,
    paired,
    with_derived_columns,
)

#: The strategy compared with the others (``--strategy``).
STRATEGY = "hyperpath_belief"
COMPETITORS = ("fastest_C", "priced_route", "replanning_route", "hyperpath_adaptive")
SUMMARY = (
    "hyperpath_belief",
    "hyperpath_adaptive",
    "most_likely_route",
    "priced_route",
    "replanning_route",
    "soil_clairvoyant",
    "fastest_C",
    "oracle",
)


def evaluations(results: Path, under: str = "plans") -> list[tuple[str, str, dict, pd.DataFrame]]:
    """(region, mission, evaluation.json, evaluation.parquet) of every evaluated mission
    under ``results/<region>/<under>/<mission>/``, sorted."""
    out = []
    for path in sorted(results.glob(f"*/{under}/*/evaluation.json")):
        region = path.relative_to(results).parts[0]
        ev = json.loads(path.read_text())
        runs = pd.read_parquet(path.with_suffix(".parquet"))
        runs["strategy"] = runs["strategy"].astype(str)
        out.append((region, path.parent.name, ev, runs))
    return out


def _pm(value: float | None, se: float | None, digits: int = 1) -> str:
    if value is None or not np.isfinite(value):
        return "–"
    if se is None or not np.isfinite(se):
        return f"{value:+.{digits}f}"
    return f"{value:+.{digits}f} ± {se:.{digits}f}"


def _mean(v: pd.Series, digits: int = 0) -> str:
    v = v.dropna()
    return f"{v.mean():.{digits}f}" if len(v) else "–"


def _sign(d: dict) -> int:
    """-1 when the paired 95 % interval lies below 0 (the strategy is significantly
    lower), +1 when above, 0 otherwise."""
    lo, hi = d.get("ci95_low"), d.get("ci95_high")
    if lo is None or hi is None:
        return 0
    return -1 if hi < 0 else 1 if lo > 0 else 0


def _stars(d: dict) -> str:
    """A significance mark: the 95 % interval excludes 0."""
    return " *" if _sign(d) else ""


def paired_table(evals: list, factor_of: dict) -> tuple[str, dict]:
    """Per mission, the strategy minus each competitor (paired); and the per-mission
    ratios for :func:`across_table`."""
    head = (
        f"| mission | realizations (with a route) | `{STRATEGY}` vs | arrived: it / other "
        "(McNemar p) | failure-counted time, s: it − other | exposure, s: it − other "
        "(both arrived) | objective Σ t·(1 + λ·p), s: it − other (both arrived) "
        "|\n|---|---|---|---|---|---|---|\n"
    )
    rows, ratios = [], {(c, k): [] for c in COMPETITORS for k in ("time", "exposure")}
    signs: dict[str, list[tuple[str, int, int]]] = {c: [] for c in COMPETITORS}
    for region, mission, _, runs in evals:
        table = with_derived_columns(runs, factor_of[(region, mission)])
        routes = int(runs.loc[runs.strategy == "oracle", "arrived"].sum())
        n = runs["realization"].nunique()
        for other in COMPETITORS:
            if other == STRATEGY or other not in set(runs.strategy):
                continue
            t = paired(table, STRATEGY, other, "failure_counted_time_s")
            e = paired(table, STRATEGY, other, "exposure_s")
            o = paired(table, STRATEGY, other, "objective_s")
            mc = mcnemar(table, STRATEGY, other)
            a = runs.loc[runs.strategy == STRATEGY, "arrived"].mean()
            b = runs.loc[runs.strategy == other, "arrived"].mean()
            rows.append(
                f"| `{region}/{mission}` | {n} ({routes}) | `{other}` "
                f"| {a:.2f} / {b:.2f} (p = {mc['p_value']:.2g}) "
                f"| {_pm(t['mean_difference'], t['se'])}{_stars(t)} "
                f"| {_pm(e['mean_difference'], e['se'])}{_stars(e)} "
                f"| {_pm(o['mean_difference'], o['se'])}{_stars(o)} |"
            )
            ratios[(other, "time")].append(t["ratio"])
            ratios[(other, "exposure")].append(e["ratio"])
            signs[other].append((f"{region}/{mission}", _sign(t), _sign(e)))
    note = "\n\n`*`: the paired 95 % interval excludes 0."
    return head + "\n".join(rows) + note, ratios, signs


def verdict_table(signs: dict) -> str:
    """Per competitor, on how many missions the strategy is significantly better (paired
    95 % interval below 0) in failure-counted time or in exposure, and on which it is
    significantly worse in time or in exposure: the per-mission checks of the issues'
    targets ("not significantly worse than ...", "significantly better than ... on at
    least five of the seven missions")."""
    head = (
        f"| `{STRATEGY}` against | missions | better in time or exposure | better in time "
        "| worse in time | worse in exposure |\n|---|---|---|---|---|---|\n"
    )
    rows = []
    for other, found in signs.items():
        if not found:
            continue

        def named(keep: list[str]) -> str:
            return f"{len(keep)}" + (f" ({', '.join(f'`{m}`' for m in keep)})" if keep else "")

        better = sum(1 for _, t, e in found if t < 0 or e < 0)
        quicker = sum(1 for _, t, _ in found if t < 0)
        slower = [m for m, t, _ in found if t > 0]
        exposed = [m for m, _, e in found if e > 0]
        rows.append(
            f"| `{other}` | {len(found)} | {better} | {quicker} | {named(slower)} "
            f"| {named(exposed)} |"
        )
    return head + "\n".join(rows)


def across_table(ratios: dict) -> str:
    head = (
        f"| `{STRATEGY}` against | missions | failure-counted time ratio (95 % CI) "
        "| exposure ratio (95 % CI) |\n|---|---|---|---|\n"
    )
    rows = []
    for other in COMPETITORS:
        if other == STRATEGY:
            continue
        t = across_missions(ratios[(other, "time")])
        e = across_missions(ratios[(other, "exposure")])
        if not t["n"]:
            continue

        def ci(a: dict) -> str:
            if a["mean"] is None:
                return "–"
            if a["ci95_low"] is None:
                return f"{a['mean']:.3f}"
            return f"{a['mean']:.3f} ({a['ci95_low']:.3f}–{a['ci95_high']:.3f})"

        rows.append(f"| `{other}` | {t['n']} | {ci(t)} | {ci(e)} |")
    return head + "\n".join(rows)


def strategy_table(evals: list) -> str:
    head = (
        "| mission | strategy | arrived | failure-counted time, s | time (arrived), s "
        "| exposure, s | in view | P(detected), r = 1/600 s⁻¹ | fell back | re-plans |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n"
    )
    rows = []
    for region, mission, ev, _ in evals:
        s = ev["strategies"]
        for name in SUMMARY:
            m = s.get(name)
            if m is None:
                continue
            pdet = m.get("p_detected", {}).get(f"{1 / 600:.6g}", {}).get("mean")

            def f(key: str, digits: int = 1, m: dict = m) -> str:
                v = m.get(key)
                return "–" if v is None else f"{v:.{digits}f}"

            rows.append(
                f"| `{region}/{mission}` | `{name}` | {f('arrived_fraction', 2)} "
                f"| {f('time_failure_counted_mean_s')} | {f('time_mean_s')} "
                f"| {f('exposure_mean_s')} | {f('in_view_share_mean', 2)} "
                f"| {'–' if pdet is None else f'{pdet:.2f}'} | {f('fell_back_fraction', 2)} "
                f"| {f('replans_mean', 2)} |"
            )
    return head + "\n".join(rows)


def soil_table(evals: list, factor_of: dict) -> str:
    """Failure-counted time, exposure and re-plans of the headline strategies, dry and wet
    (a realization is wet when more than half of the cells driven through were wet)."""
    names = tuple(dict.fromkeys((STRATEGY, "hyperpath_adaptive", "priced_route",
                                 "replanning_route", "fastest_C", "oracle")))  # fmt: skip
    head = (
        "| mission | soil | realizations | failure-counted time, s: "
        + " / ".join(names)
        + " | re-plans per run: "
        + " / ".join(names[:-1])
        + " |\n|---|---|---|---|---|\n"
    )
    rows = []
    for region, mission, _, runs in evals:
        table = with_derived_columns(runs, factor_of[(region, mission)])
        table["soil"] = np.where(table.wet_share > 0.5, "wet", "dry")
        for soil, g in table.groupby("soil"):
            by = {n: r for n, r in g.groupby("strategy")}
            time = " / ".join(_mean(by[n]["failure_counted_time_s"]) for n in names if n in by)
            replans = " / ".join(_mean(by[n]["replans"], 1) for n in names[:-1] if n in by)
            rows.append(
                f"| `{region}/{mission}` | {soil} | {g.realization.nunique()} | {time} "
                f"| {replans} |"
            )
    return head + "\n".join(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("results", nargs="?", default="results", type=Path)
    ap.add_argument(
        "--under", default="plans", help="the folder of the missions' evaluations in a region"
    )
    ap.add_argument(
        "--strategy",
        default="hyperpath_belief",
        help="the strategy compared (paired) with the others",
    )
    args = ap.parse_args()
    global STRATEGY
    STRATEGY = args.strategy
    evals = evaluations(args.results, args.under)
    if not evals:
        raise SystemExit(
            f"no evaluation.json under {args.results}/*/{args.under}/*: run `make run`"
        )
    factor_of = {(r, m): ev["settings"]["max_time_factor"] for r, m, ev, _ in evals}
    streams = sorted({ev.get("stream", "test") for _, _, ev, _ in evals})
    print(f"stream(s): {', '.join(streams)}\n")
    text, ratios, signs = paired_table(evals, factor_of)
    print(text)
    print()
    print(verdict_table(signs))
    print()
    print(across_table(ratios))
    print()
    print(strategy_table(evals))
    print()
    print(soil_table(evals, factor_of))


if __name__ == "__main__":
    main()
