# Helpers shared by the rules: paths, the regions' settings, member batches, code digests,
# resources. Every setting a rule reads comes from the region's RegionSettings (built once
# by check_config in the Snakefile): `block(name)` passes one of its blocks as a tracked
# parameter, and the job script turns it back into its typed object (job_blocks).
import os

from ugvplan.workflow.config import member_batches
from ugvplan.workflow.digests import code_digest
from ugvplan.workflow.resources import job_memory_mb, region_size

RESULTS = config["results"]
REGIONS = config["regions"]
# The evaluation drives its realizations in threads. A local run caps a rule's threads at
# --cores; on a cluster this is the number of CPUs the evaluation job asks for.
EVALUATE_THREADS = 2


wildcard_constraints:
    region="[A-Za-z0-9_-]+",
    mission="[A-Za-z0-9_-]+",
    batch="[0-9]+",


def settings(wildcards):
    """The RegionSettings of the region of a job (ugvplan.settings.RegionSettings)."""
    return SETTINGS[wildcards.region]


def block(name):
    """Params function: one block of the region's settings, in its plain (tracked) form."""
    return lambda wildcards: settings(wildcards).block(name)


def setting(*path):
    """Params function: one value of the region's settings (attributes, then keys)."""

    def value(wildcards):
        v = settings(wildcards)
        for key in path:
            v = v[key] if isinstance(v, dict) else getattr(v, key)
        return v

    return value


def region_dict(wildcards):
    """Params function: the RegionSettings in its plain form without the missions (what
    region.json holds: changing a mission must not re-run every evaluation)."""
    return settings(wildcards).to_dict(missions=False)


def mission_sources(wildcards):
    """Params function: where each mission of the region comes from."""
    s = settings(wildcards)
    return {
        **{m: "config" for m in s.missions},
        **{m: "missions_file" for m in s.batch},
    }


def out(*parts):
    """A path under results/{region}/."""
    return os.path.join(RESULTS, "{region}", *parts)


def batches(region):
    return member_batches(SETTINGS[region].members, config["members_per_job"])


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


def dem_file(wildcards):
    """The DEM that all jobs read (the prepared one for tiles or lon/lat, else the source)."""
    return settings(wildcards).dem


def mission_xy(wildcards):
    """Start and goal of a mission in the DEM CRS."""
    start, goal = settings(wildcards).missions[wildcards.mission]
    return {"start": list(start), "goal": list(goal)}


def batch_xy(wildcards):
    """Start and goal of every mission of the region's missions file, in the DEM CRS."""
    return {
        k: {"start": list(s), "goal": list(g)}
        for k, (s, g) in settings(wildcards).batch.items()
    }


def optional(role):
    """Input function: an optional input file of the region (absent -> no input); the
    roles are the keys of RegionSettings.inputs."""

    def files(wildcards):
        value = settings(wildcards).inputs.get(role)
        if value is None:
            return []
        return list(value) if isinstance(value, tuple) else [value]

    return files


def optional_candidates(wildcards):
    """The candidate observers file of a region, if any."""
    c = settings(wildcards).observers.candidates
    return [c.file] if c else []


def observers_file(wildcards):
    """The fixed observers file of a region, if any."""
    fixed = settings(wildcards).observers.fixed
    return [fixed] if isinstance(fixed, str) else []


def grid_files(wildcards=None):
    """The terrain graph's tables (as named inputs cells / links / maneuvers)."""
    return {
        "cells": out("grid", "cells.parquet"),
        "links": out("grid", "links.parquet"),
        "maneuvers": out("grid", "maneuvers.parquet"),
    }


def region_files():
    """What planning reads of a region (the keys of ugvplan.plan.mission.REGION_FILES)."""
    return {
        **grid_files(),
        "costs": out("maneuver_costs.parquet"),
        "half_costs": out("half_costs.parquet"),
        "risk": out("risk.parquet"),
    }


def _size(wildcards, input):
    """(cells, maneuvers) of a region: from the graph once tessellated, else estimated."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    if hasattr(input, "maneuvers") and os.path.exists(input.maneuvers):
        try:
            return (
                pq.read_metadata(input.cells).num_rows,
                pq.read_metadata(input.maneuvers).num_rows,
            )
        except (pa.ArrowException, OSError):
            pass  # a broken graph file: estimate, and let the job name it
    t = settings(wildcards).tessellation
    return region_size(
        {"spacing_m": t.spacing_m, "connectivity": t.connectivity},
        settings(wildcards).box,
    )


def mem_mb(rule):
    """Resource function: the estimated peak memory of a job of ``rule`` (MB)."""

    def estimate(wildcards, input):
        cells, maneuvers = _size(wildcards, input)
        return job_memory_mb(rule, maneuvers, cells)

    return estimate


# What each rule's code is: a subpackage where the rule stands on all of it, modules where
# a subpackage serves stages that must not re-run each other (the models). Imports are
# followed (ugvplan.workflow.digests.code_digest).
CODE = {
    "prepare": code_digest("ugvplan.io.dem_prepare"),
    "grid": code_digest("ugvplan.terrain"),
    "observers": code_digest("ugvplan.models.observers"),
    "visibility": code_digest("ugvplan.models.visibility", "ugvplan.models.detection"),
    "times": code_digest("ugvplan.models.travel_times"),
    "risk": code_digest("ugvplan.models.risk", "ugvplan.figures.convergence"),
    "costs": code_digest("ugvplan.models.costs"),
    "plan": code_digest(
        "ugvplan.plan", "ugvplan.figures.tradeoff", "ugvplan.figures.maps"
    ),
    "evaluate": code_digest(
        "ugvplan.evaluation", "ugvplan.plan", "ugvplan.figures.evaluation"
    ),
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
    return SETTINGS[region].evaluation.get("realizations", 1) != 0


def mission_outputs(wildcards):
    """Every output of every mission of a region (for missions.csv)."""
    region = wildcards.region
    base = f"{RESULTS}/{region}"
    files = []
    for mission in SETTINGS[region].missions:
        files += [
            f"{base}/plans/{mission}/summary.json",
            f"{base}/plans/{mission}/map.png",
        ]
        if evaluated(region):
            files.append(f"{base}/plans/{mission}/evaluation.json")
    if SETTINGS[region].batch:
        files.append(f"{base}/batch/plans.json")
        if evaluated(region):
            files.append(f"{base}/batch/evaluation.json")
    return files
