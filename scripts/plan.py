"""Rule plan: the hyperpath of one mission, with its route and baselines."""

import time

from ugvplan.errors import InputError
from ugvplan.plan_io import RegionResults, plan_region_mission, write_plan
from ugvplan.planning import PlannerOptions
from ugvplan.vehicle import load_vehicle
from ugvplan.workflow import rule_logging

w = snakemake.wildcards
with rule_logging(snakemake.log[0], "ugvplan.planning") as log:
    i, p = snakemake.input, snakemake.params
    res = RegionResults.read(i.cells, i.links, i.maneuvers, i.costs, i.half_costs, i.risk)
    vehicle = load_vehicle(i.vehicle)
    t0 = time.perf_counter()
    try:
        plan = plan_region_mission(
            res,
            tuple(p.points["start"]),
            tuple(p.points["goal"]),
            vehicle.v_max_mps,
            PlannerOptions(**p.planner),
            risk_measure=p.risk_measure,
        )
    except ValueError as exc:
        raise InputError(f"region {w.region}, mission {w.mission}: {exc}") from exc
    elapsed = time.perf_counter() - t0
    s = plan.summary
    log.info(
        "expected cost %.1f s, %d links with flow, %d links scanned, planned in %.3f s",
        s["expected_cost_s"],
        s["links_with_flow"],
        s["links_scanned"],
        elapsed,
    )
    write_plan(
        plan,
        res.cells,
        res.links,
        snakemake.output.hyperpath,
        snakemake.output.gpkg,
        snakemake.output.summary,
        extra={
            "region": w.region,
            "mission": w.mission,
            "vehicle": vehicle.name,
            "planning_time_s": elapsed,
        },
    )
