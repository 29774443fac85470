"""Rule evaluate: drive each strategy of a mission's plan through held-out realizations."""

from pathlib import Path

import pandas as pd

from ugvplan.dem_error import MemberSettings
from ugvplan.detection import Detection
from ugvplan.evaluate import (
    EvaluationSettings,
    Evaluator,
    World,
    replan_from_summary,
    write_evaluation,
)
from ugvplan.grid import read_graph
from ugvplan.mobility import ModelParams
from ugvplan.observers import load_candidates
from ugvplan.plan_io import REGION_FILES, read_region
from ugvplan.raster import read_dem
from ugvplan.soils import load_soil_table
from ugvplan.travel_times import GraphArrays
from ugvplan.vehicle import load_vehicle
from ugvplan.workflow import mission_error, rule_logging

w = snakemake.wildcards
with rule_logging(snakemake.log[0], "ugvplan.evaluate", threads=snakemake.threads) as log:
    i, p, o = snakemake.input, snakemake.params, snakemake.output
    vehicle = load_vehicle(i.vehicle)
    soils = load_soil_table(i.soil_table)
    data = read_region({k: i[k] for k in REGION_FILES})
    with mission_error(w.region, w.mission):
        plan = replan_from_summary(data, i.summary, vehicle.v_max_mps)
    del data
    dem = read_dem(i.dem)
    c = p.candidates
    candidates = None
    if c:
        candidates = load_candidates(
            i.candidates[0],
            dem,
            c["count"],
            c.get("weight_field"),
            c.get("crs"),
            default_height_m=p.height,
            default_max_range_m=p.max_range,
        )
    world = World(
        dem=dem,
        arrays=GraphArrays.from_graph(read_graph(Path(i.cells).parent, geometry=False), soils),
        member=MemberSettings(**p.member),
        vehicle=vehicle,
        soils=soils,
        observers=pd.read_parquet(i.observers),
        params=ModelParams.from_config(p.speed_model),
        target_height_m=p.target_height,
        curvature=p.curvature,
        candidates=candidates,
        detection=Detection.from_config(p.detection),
    )
    settings = EvaluationSettings(**p.evaluation, seed=p.member["seed"])

    def progress(done: int, total: int, seconds: float) -> None:
        log.info("realization %d/%d in %.2f s", done, total, seconds)

    runs, metrics = Evaluator(plan, world, settings).evaluate(progress)
    for name, m in metrics.items():
        log.info(
            "%-18s arrived %.2f, time %s s, exposure %s s, replans %.2f",
            name,
            m["arrived_fraction"],
            None if m["time_mean_s"] is None else round(m["time_mean_s"], 1),
            None if m["exposure_mean_s"] is None else round(m["exposure_mean_s"], 1),
            m["replans_mean"] or 0.0,
        )
    write_evaluation(runs, metrics, settings, Path(o.json).parent, f"{w.region} / {w.mission}")
