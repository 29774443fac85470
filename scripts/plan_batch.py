"""Rule plan_batch: the missions of one group of a region's missions file (at most
missions_per_job), planned in one job."""

import time
from pathlib import Path

from ugvplan.errors import InputError, OutputError
from ugvplan.io.files import atomic_dir, write_json
from ugvplan.models.vehicle import load_vehicle
from ugvplan.plan.mission import REGION_FILES, MapBase, plan_and_write, read_region
from ugvplan.settings import Mission, job_blocks
from ugvplan.workflow.runtime import rule_logging

w = snakemake.wildcards
with rule_logging(snakemake.log[0], "ugvplan.plan.planner", threads=snakemake.threads) as log:
    i, p, o = snakemake.input, job_blocks(snakemake.params), snakemake.output
    data = read_region({k: i[k] for k in REGION_FILES})
    vehicle = load_vehicle(i.vehicle)
    base = MapBase(i.dem, i.cells, i.observers, data)
    base.load()  # once for every mission (a bad DEM fails the job, not each mission)
    plans_dir = Path(o.index).parents[2] / "plans"  # results/<region>/batch/g<group>/
    index = {}
    for name, pts in p.points.items():
        t0 = time.perf_counter()
        extra = {"region": w.region, "mission": name, "vehicle": vehicle.name, "batch": True}
        with atomic_dir(plans_dir / name) as tmp:
            try:
                plan_and_write(
                    data,
                    Mission.from_dict(pts),
                    vehicle,
                    p.planner,
                    tmp,
                    extra,
                    base,
                )
            except OutputError:  # a full disk is no fault of the mission: stop the batch
                raise
            except InputError as exc:  # one unplannable mission does not stop the batch
                write_json({**extra, "status": "failed", "error": str(exc)}, tmp / "summary.json")
                index[name] = {"status": "failed", "error": str(exc)}
                log.warning("mission %s: %s", name, exc)
                continue
        index[name] = {"status": "ok", "planned_in_s": round(time.perf_counter() - t0, 3)}
        log.info("mission %s planned in %.2f s", name, time.perf_counter() - t0)
    write_json({"missions": index}, o.index)
    log.info(
        "%d missions, %d planned", len(index), sum(v["status"] == "ok" for v in index.values())
    )
