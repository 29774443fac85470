"""Missions of several legs: via points driven through in order.

A mission with via points (``missions.<name>.via``, or the middle vertices of a line in
``missions_file``) is planned as one hyperpath per leg (start → via 1, via 1 → via 2, …,
last via → goal), each with the planner of a one-leg mission: the vehicle reaches each via
point before it goes on, so the legs do not share arcs and each leg's strategy is optimal
for its stretch. What the user receives is the whole mission: the legs' figures joined
(times, exposures and objectives add; the probability that every leg goes as its most
likely route is the product; the chance that some arc is blocked is 1 − Π (1 − p) over
the legs), their layers in one GeoPackage with a ``leg`` column, the routes joined end to
end, and the evaluation drives the legs one after the other in the same realizations
(:func:`join_leg_runs`).

With one leg (no via points) every function here returns what the one-leg plan holds,
unchanged.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

if TYPE_CHECKING:
    from ugvplan.plan.planner import Plan

#: Route statistics that add up along the legs.
_ADDED = ("length_m", "time_s", "worst_time_s", "exposure_s", "arcs_sometimes_impassable",
          "mean_time_s")  # fmt: skip
#: Strategy statistics that add up along the legs.
_STRATEGY_ADDED = ("expected_time_s", "expected_delay_s", "expected_exposure_s",
                   "arcs_with_flow", "links_with_flow")  # fmt: skip


def _any_of(probabilities: Sequence[float]) -> float:
    """1 − Π (1 − p): the chance that at least one of independent events happens."""
    return float(1.0 - np.prod([1.0 - float(p) for p in probabilities]))


def join_routes(routes: Sequence[dict]) -> dict:
    """One route's statistics (:func:`ugvplan.plan.planner.route_stats`) from its legs':
    the cells end to end (the via cell once), sums, maxima, and the probabilities
    combined; empty when a leg has no such route."""
    if not routes or any(not r for r in routes):
        return {}
    cells: list[int] = []
    for r in routes:
        cells += r["cells"][1:] if cells and r["cells"][0] == cells[-1] else r["cells"]
    out: dict[str, Any] = {"cells": cells}
    for key in _ADDED:
        if all(key in r for r in routes):
            out[key] = type(routes[0][key])(sum(r[key] for r in routes))
    out["risk_max"] = max(r["risk_max"] for r in routes)
    out["max_p_block"] = max(r["max_p_block"] for r in routes)
    out["p_blocked"] = _any_of([r["p_blocked"] for r in routes])
    if all("probability" in r for r in routes):
        out["probability"] = float(np.prod([r["probability"] for r in routes]))
    if all("road_share" in r for r in routes):
        length = sum(r["length_m"] for r in routes)
        on_road = sum(r["road_share"] * r["length_m"] for r in routes)
        out["road_share"] = on_road / length if length > 0 else 0.0
    return out


def join_strategies(stats: Sequence[dict]) -> dict:
    """The strategy of the whole mission (:func:`ugvplan.plan.planner.strategy_stats`):
    expected times, exposures and flows add; ``p_uses_sometimes_impassable`` is the
    chance that some leg's strategy uses such a maneuver."""
    out: dict[str, Any] = {k: type(stats[0][k])(sum(s[k] for s in stats)) for k in _STRATEGY_ADDED}
    out["p_uses_sometimes_impassable"] = _any_of([s["p_uses_sometimes_impassable"] for s in stats])
    return out


def _join_tradeoff(sweeps: Sequence[list[dict]]) -> list[dict]:
    """The trade-off sweep of the mission: per λ planned on every leg, the sums."""
    if any(not s for s in sweeps):
        return []
    by_leg = [{p["exposure_weight"]: p for p in s} for s in sweeps]
    common = sorted(set.intersection(*(set(b) for b in by_leg)))
    keys = ("expected_time_s", "expected_exposure_s", "links_with_flow", "sf_cost")
    return [
        {
            "exposure_weight": lam,
            **{k: type(by_leg[0][lam][k])(sum(b[lam][k] for b in by_leg)) for k in keys},
        }
        for lam in common
    ]


def _join_contingency(items: Sequence[dict]) -> dict:
    """Each soil state's plan over the whole mission: per state the legs' figures joined,
    and one sentence of advice naming the legs."""
    out: dict[str, Any] = {"wet_probability": items[0]["wet_probability"]}
    for state in ("dry", "wet"):
        legs = [c[state] for c in items]
        advice = "; ".join(
            f"leg {k + 1}: {c[f'if_{state}'].split(': ', 1)[-1]}" for k, c in enumerate(items)
        )
        out[f"if_{state}"] = f"if the soil turns out {state}: {advice}"
        if any(leg["status"] != "ok" for leg in legs):
            out[state] = {"status": "unreachable"}
            continue
        shared = 0.0
        for leg in legs:
            shared += leg["shared_from_start_m"]
            if not leg["same_as_plan"]:
                break
        out[state] = {
            "status": "ok",
            "sf_cost": float(sum(leg["sf_cost"] for leg in legs)),
            "strategy": join_strategies([leg["strategy"] for leg in legs]),
            "most_likely_route": join_routes([leg["most_likely_route"] for leg in legs]),
            "same_as_plan": all(leg["same_as_plan"] for leg in legs),
            "shared_from_start_m": shared,
        }
    return out


def mission_summary(legs: Sequence[Plan]) -> dict:
    """The summary of a mission from its legs' (the one leg's own without via points):
    the keys of a one-leg summary with the legs' figures joined, ``via_xy``, and
    ``legs`` (each leg's own summary)."""
    if len(legs) == 1:
        return legs[0].summary
    ss = [p.summary for p in legs]
    first, last = ss[0], ss[-1]
    names = first["baselines"].keys()
    out: dict[str, Any] = {
        "status": "ok",
        "start_cell": first["start_cell"],
        "goal_cell": last["goal_cell"],
        "planner": first["planner"],
        "sf_cost": float(sum(s["sf_cost"] for s in ss)),
        "strategy": join_strategies([s["strategy"] for s in ss]),
        "most_likely_route": join_routes([s["most_likely_route"] for s in ss]),
        "baselines": {n: join_routes([s["baselines"][n] for s in ss]) for n in names},
        "tradeoff": _join_tradeoff([s["tradeoff"] for s in ss]),
        "work": {
            **{k: sum(s["work"][k] for s in ss) for k in first["work"] if k != "heuristic"},
            "heuristic": first["work"]["heuristic"],
        },
    }
    if all("contingency" in s for s in ss):
        out["contingency"] = _join_contingency([s["contingency"] for s in ss])
    out["start_xy"] = first["start_xy"]
    out["via_xy"] = [s["start_xy"] for s in ss[1:]]
    for key in ("goal_xy", "goal_any_xy", "goal_any"):
        if key in last:
            out[key] = last[key]
    out["legs"] = ss
    return out


def join_tables(tables: Sequence[pd.DataFrame]) -> pd.DataFrame:
    """The legs' rows in one table with a 1-based ``leg`` column first (the one table,
    unchanged, for one leg)."""
    if len(tables) == 1:
        return tables[0]
    parts = [t.assign(leg=k + 1) for k, t in enumerate(tables)]
    table = pd.concat(parts, ignore_index=True)
    return table[["leg", *[c for c in table.columns if c != "leg"]]]


#: Columns of an evaluation's runs that add up along the legs of a run.
_RUN_ADDED = ("time_s", "oracle_time_s", "regret_s", "objective_s", "regret_objective_s",
              "exposure_s", "observer_seconds", "replans", "backtracks", "steps")  # fmt: skip


def join_leg_runs(tables: Sequence[pd.DataFrame]) -> pd.DataFrame:
    """One run per realization and strategy over the whole mission, from the legs' runs
    (:meth:`ugvplan.evaluation.evaluate.Evaluator.evaluate`'s table) on the same
    realizations: the legs driven one after the other. A run arrives when every leg
    arrives; times, exposures, re-plans and steps add (NaN when a leg failed); it fell
    back when some leg did; ``in_view_share`` is the joined exposure over the joined time.
    """
    if len(tables) == 1:
        return tables[0]
    keys = ["realization", "strategy"]
    first = tables[0].set_index(keys)
    others = [t.set_index(keys).reindex(first.index) for t in tables[1:]]
    out = first.copy()
    out["arrived"] = first["arrived"].astype(bool)
    for t in others:
        out["arrived"] &= t["arrived"].fillna(False).astype(bool)
        out["fell_back"] = out["fell_back"].astype(bool) | t["fell_back"].fillna(False).astype(bool)
    for col in _RUN_ADDED:
        if col in out:
            out[col] = first[col] + sum(t[col] for t in others)
    failed = ~out["arrived"]
    for col in ("time_s", "regret_s", "objective_s", "regret_objective_s", "exposure_s",
                "observer_seconds"):  # fmt: skip
        if col in out:
            out.loc[failed, col] = np.nan
    with np.errstate(divide="ignore", invalid="ignore"):
        out["in_view_share"] = np.where(
            out["time_s"] > 0, out["exposure_s"] / out["time_s"], np.nan
        )
    return out.reset_index()
