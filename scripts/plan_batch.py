"""Rule plan_batch: every mission of a region's missions file, planned in one job."""

import time
from pathlib import Path

import geopandas as gpd
import pandas as pd

from ugvplan.errors import InputError
from ugvplan.figures.maps import hyperpath_map, road_segments
from ugvplan.figures.tradeoff import tradeoff_figure
from ugvplan.files import atomic_dir, write_json
from ugvplan.plan_io import REGION_FILES, plan_region_mission, read_region, write_plan
from ugvplan.planning import PlannerOptions
from ugvplan.raster import read_dem
from ugvplan.vehicle import load_vehicle
from ugvplan.workflow import rule_logging

w = snakemake.wildcards
with rule_logging(snakemake.log[0], "ugvplan.planning", threads=snakemake.threads) as log:
    i, p, o = snakemake.input, snakemake.params, snakemake.output
    data = read_region({k: i[k] for k in REGION_FILES})
    vehicle = load_vehicle(i.vehicle)
    options = PlannerOptions.from_config(p.planner)
    dem = read_dem(i.dem)
    cells = gpd.read_parquet(i.cells, columns=["cell", "no_go", "geometry"])
    roads = road_segments(data.graph)
    observers = pd.read_parquet(i.observers)
    plans_dir = Path(o.index).parent.parent / "plans"
    index = {}
    for name, pts in p.points.items():
        t0 = time.perf_counter()
        extra = {"region": w.region, "mission": name, "vehicle": vehicle.name, "batch": True}
        with atomic_dir(plans_dir / name) as tmp:
            try:
                plan = plan_region_mission(
                    data, tuple(pts["start"]), tuple(pts["goal"]), vehicle.v_max_mps, options
                )
            except InputError as exc:  # one unplannable mission does not stop the batch
                write_json({**extra, "status": "failed", "error": str(exc)}, tmp / "summary.json")
                index[name] = {"status": "failed", "error": str(exc)}
                log.warning("mission %s: %s", name, exc)
                continue
            s = plan.summary
            s["work"]["planning_time_s"] = time.perf_counter() - t0
            layers = write_plan(plan, data, tmp, extra=extra)
            summary = {**extra, **s}
            tradeoff_figure(summary, tmp / "tradeoff.png")
            hyperpath_map(
                dem, cells, layers, data.risk, observers, summary, tmp / "map.png", roads=roads
            )
        index[name] = {"status": "ok", "planned_in_s": round(time.perf_counter() - t0, 3)}
        log.info("mission %s planned in %.2f s", name, time.perf_counter() - t0)
    write_json({"missions": index}, o.index)
    log.info(
        "%d missions, %d planned", len(index), sum(v["status"] == "ok" for v in index.values())
    )
