"""Rule plan: the hyperpath of one mission, its trade-off sweep, route, baselines, map."""

from pathlib import Path

from ugvplan.models.vehicle import load_vehicle
from ugvplan.plan.mission import REGION_FILES, MapBase, plan_and_write, read_region
from ugvplan.settings import Mission, job_blocks
from ugvplan.workflow.runtime import mission_error, rule_logging

w = snakemake.wildcards
with rule_logging(snakemake.log[0], "ugvplan.plan.planner", threads=snakemake.threads) as log:
    i, p, o = snakemake.input, job_blocks(snakemake.params), snakemake.output
    data = read_region({k: i[k] for k in REGION_FILES})
    vehicle = load_vehicle(i.vehicle)
    with mission_error(w.region, w.mission):
        s = plan_and_write(
            data,
            Mission.from_dict(p.points),
            vehicle,
            p.planner,
            Path(o.summary).parent,
            extra={
                "region": w.region,
                "mission": w.mission,
                "vehicle": vehicle.name,
                # a missions-file mission rebuilt alone: the summary plan_batch writes
                **({"batch": True} if p.points.get("batch") else {}),
            },
            base=MapBase(i.dem, i.cells, i.observers, data),
            release_tables=True,  # one mission: the tables go once its graphs are built
        )
    log.info(
        "expected time %.1f s, exposure %.1f s, %d links with flow, planned with its "
        "trade-off sweep in %.2f s",
        s["strategy"]["expected_time_s"],
        s["strategy"]["expected_exposure_s"],
        s["strategy"]["links_with_flow"],
        s["work"]["planning_time_s"],
    )
