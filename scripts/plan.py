"""Rule plan: the hyperpath of one mission, its trade-off sweep, route, baselines, map."""

import time
from pathlib import Path

import geopandas as gpd
import pandas as pd

from ugvplan.figures.maps import hyperpath_map, road_segments
from ugvplan.figures.tradeoff import tradeoff_figure
from ugvplan.plan_io import REGION_FILES, plan_region_mission, read_region, write_plan
from ugvplan.planning import PlannerOptions
from ugvplan.raster import read_dem
from ugvplan.vehicle import load_vehicle
from ugvplan.workflow import mission_error, rule_logging

w = snakemake.wildcards
with rule_logging(snakemake.log[0], "ugvplan.planning", threads=snakemake.threads) as log:
    i, p, o = snakemake.input, snakemake.params, snakemake.output
    data = read_region({k: i[k] for k in REGION_FILES})
    vehicle = load_vehicle(i.vehicle)
    t0 = time.perf_counter()
    with mission_error(w.region, w.mission):
        plan = plan_region_mission(
            data,
            tuple(p.points["start"]),
            tuple(p.points["goal"]),
            vehicle.v_max_mps,
            PlannerOptions.from_config(p.planner),
        )
    elapsed = time.perf_counter() - t0
    s = plan.summary
    log.info(
        "expected time %.1f s, exposure %.1f s, %d links with flow, planned with its "
        "trade-off sweep in %.2f s",
        s["strategy"]["expected_time_s"],
        s["strategy"]["expected_exposure_s"],
        s["strategy"]["links_with_flow"],
        elapsed,
    )
    extra = {"region": w.region, "mission": w.mission, "vehicle": vehicle.name}
    s["work"]["planning_time_s"] = elapsed
    layers = write_plan(plan, data, Path(o.summary).parent, extra=extra)
    summary = {**extra, **s}
    tradeoff_figure(summary, o.tradeoff)
    hyperpath_map(
        read_dem(i.dem),
        gpd.read_parquet(i.cells, columns=["cell", "no_go", "geometry"]),
        layers,
        data.risk,
        pd.read_parquet(i.observers),
        summary,
        o.map,
        roads=road_segments(data.graph),
    )
