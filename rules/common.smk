# Helpers shared by the rules: paths, per-region settings, member batches, code digests,
# resources.
import functools
import os

from ugvplan.workflow import (
    code_digest,
    corr_length,
    job_memory_mb,
    member_batches,
    observer_spec,
    region_seed,
    region_settings,
    region_size,
    soil_classes,
    target_height,
)
from ugvplan.files import write_json
from ugvplan.planning import PlannerOptions

RESULTS = config["results"]
REGIONS = config["regions"]
# The evaluation drives its realizations in threads. A local run caps a rule's threads at
# --cores; on a cluster this is the number of CPUs the evaluation job asks for.
EVALUATE_THREADS = 2


wildcard_constraints:
    region="[A-Za-z0-9_-]+",
    mission="[A-Za-z0-9_-]+",
    batch="[0-9]+",


def reg(wildcards):
    """The settings of the region of a job."""
    return REGIONS[wildcards.region]


def out(*parts):
    """A path under results/{region}/."""
    return os.path.join(RESULTS, "{region}", *parts)


def batches(region):
    return member_batches(REGIONS[region]["members"], config["members_per_job"])


def batch_files(name):
    """Input function: one file per member batch of the region."""

    def files(wildcards):
        n = len(batches(wildcards.region))
        return expand(
            out("members", "b{batch}", name), region=wildcards.region, batch=range(n)
        )

    return files


def members_of(wildcards):
    return batches(wildcards.region)[int(wildcards.batch)]


def planner_options(region):
    """The planner options of a region's config block (defaults filled)."""
    return PlannerOptions.from_config(region["planner"])


def info(wildcards):
    """What the config check learnt of the region (ugvplan.workflow.RegionInfo)."""
    return REGION_INFO[wildcards.region]


def dem_file(wildcards):
    """The DEM that all jobs read (the prepared one for tiles or lon/lat, else the source)."""
    i = info(wildcards)
    return (
        out("dem.tif").format(region=wildcards.region) if i.prepared else i.sources[0]
    )


def member_settings(wildcards):
    """What a Monte Carlo member depends on: the DEM error model and the seed."""
    r = reg(wildcards)
    return dict(
        rmse_m=r["dem_error"]["rmse_m"],
        corr_length_m=corr_length(r, info(wildcards).res),
        model=r["dem_error"]["model"],
        seed=region_seed(config["root_seed"], wildcards.region),
    )


def region_bounds(wildcards):
    """The region's box in the DEM CRS (from bounds or region_file, clipped to the DEM)."""
    return list(info(wildcards).box)


def mission_xy(wildcards):
    """Start and goal of a mission in the DEM CRS."""
    start, goal = info(wildcards).missions[wildcards.mission]
    return {"start": list(start), "goal": list(goal)}


def batch_xy(wildcards):
    """Start and goal of every mission of the region's missions file, in the DEM CRS."""
    return {
        k: {"start": list(s), "goal": list(g)}
        for k, (s, g) in info(wildcards).batch.items()
    }


def optional(key, sub=None):
    """Input function for an optional file setting (absent -> no input)."""

    def files(wildcards):
        r = reg(wildcards)
        value = r.get(key, {}).get(sub) if sub else r.get(key)
        return [value] if value else []

    return files


def no_go_files(wildcards):
    """The no-go layers of a region, if any."""
    return list(reg(wildcards).get("no_go", {}).get("files", []))


def optional_candidates(wildcards):
    """The candidate observers file of a region, if any."""
    c = reg(wildcards)["observers"].get("candidates")
    return [c["file"]] if c else []


def grid_files(wildcards=None):
    """The terrain graph's tables (as named inputs cells / links / maneuvers)."""
    return {
        "cells": out("grid", "cells.parquet"),
        "links": out("grid", "links.parquet"),
        "maneuvers": out("grid", "maneuvers.parquet"),
    }


def region_files():
    """What planning reads of a region (the keys of ugvplan.plan_io.REGION_FILES)."""
    return {
        **grid_files(),
        "costs": out("maneuver_costs.parquet"),
        "half_costs": out("half_costs.parquet"),
        "risk": out("risk.parquet"),
    }


def _size(wildcards, input):
    """(cells, maneuvers) of a region: from the graph once tessellated, else estimated."""
    import pyarrow.parquet as pq

    if hasattr(input, "maneuvers") and os.path.exists(input.maneuvers):
        return (
            pq.read_metadata(input.cells).num_rows,
            pq.read_metadata(input.maneuvers).num_rows,
        )
    return region_size(reg(wildcards), info(wildcards).box)


def mem_mb(rule):
    """Resource function: the estimated peak memory of a job of ``rule`` (MB)."""

    def estimate(wildcards, input):
        cells, maneuvers = _size(wildcards, input)
        return job_memory_mb(rule, maneuvers, cells)

    return estimate


CODE = {
    "grid": code_digest("ugvplan.grid", "ugvplan.areas", "ugvplan.roads"),
    "observers": code_digest("ugvplan.observers", "ugvplan.files"),
    "visibility": code_digest(
        "ugvplan.visibility", "ugvplan.files", "ugvplan.detection"
    ),
    "times": code_digest("ugvplan.travel_times"),
    "risk": code_digest("ugvplan.risk", "ugvplan.figures.convergence", "ugvplan.files"),
    "costs": code_digest("ugvplan.costs"),
    "prepare": code_digest("ugvplan.dem_prepare"),
    "plan": code_digest(
        "ugvplan.plan_io", "ugvplan.figures.tradeoff", "ugvplan.figures.maps"
    ),
    "evaluate": code_digest("ugvplan.evaluate", "ugvplan.plan_io"),
    "maps": code_digest("ugvplan.figures.maps"),
}


def all_targets():
    targets = []
    for region, r in REGIONS.items():
        base = f"{RESULTS}/{region}"
        targets += [
            f"{base}/maps/risk.png",
            f"{base}/maps/time.png",
            f"{base}/maps/delay.png",
            f"{base}/maps/impassable.png",
            f"{base}/maps/convergence.png",
            f"{base}/layers.gpkg",
            f"{base}/missions.csv",
        ]
        if config["keep_member_times"]:
            n = len(batches(region))
            targets += [f"{base}/members/b{b}/times.parquet" for b in range(n)]
    return targets


def evaluated(region):
    """Whether the region's missions are evaluated (``evaluation.realizations`` > 0)."""
    return REGIONS[region]["evaluation"].get("realizations", 1) != 0


def mission_outputs(wildcards):
    """Every output of every mission of a region (for missions.csv)."""
    region = wildcards.region
    base = f"{RESULTS}/{region}"
    files = []
    for mission in REGION_INFO[region].missions:
        files += [
            f"{base}/plans/{mission}/summary.json",
            f"{base}/plans/{mission}/map.png",
        ]
        if evaluated(region):
            files.append(f"{base}/plans/{mission}/evaluation.json")
    if REGION_INFO[region].batch:
        files.append(f"{base}/batch/plans.json")
        if evaluated(region):
            files.append(f"{base}/batch/evaluation.json")
    return files
