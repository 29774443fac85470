# Helpers shared by the rules: paths, per-region settings, member batches, code digests.
import functools
import os

from ugvplan.workflow import (
    code_digest,
    member_batches,
    mission_points,
    observer_spec,
    region_box,
    region_seed,
    soil_classes,
    target_height,
)
from ugvplan.raster import read_dem

RESULTS = config["results"]
REGIONS = config["regions"]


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


def member_settings(wildcards):
    """What a Monte Carlo member depends on: the DEM error model and the seed."""
    r = reg(wildcards)
    return dict(
        rmse_m=r["dem_error"]["rmse_m"],
        corr_length_m=r["dem_error"]["corr_length_m"],
        model=r["dem_error"]["model"],
        seed=region_seed(config["root_seed"], wildcards.region),
    )


@functools.cache
def region_frame(region):
    """(box, missions) of a region in the DEM CRS, from one read of its DEM."""
    r = REGIONS[region]
    dem = read_dem(r["dem"])
    return list(region_box(r, dem)), mission_points(r, dem.crs)


def region_bounds(wildcards):
    """The region's box in the DEM CRS (from bounds or region_file, clipped to the DEM)."""
    return region_frame(wildcards.region)[0]


def mission_xy(wildcards):
    """Start and goal of a mission in the DEM CRS."""
    start, goal = region_frame(wildcards.region)[1][wildcards.mission]
    return {"start": list(start), "goal": list(goal)}


def optional(key, sub=None):
    """Input function for an optional file setting (absent -> no input)."""

    def files(wildcards):
        r = reg(wildcards)
        value = r.get(key, {}).get(sub) if sub else r.get(key)
        return [value] if value else []

    return files


CODE = {
    "grid": code_digest("ugvplan.grid"),
    "observers": code_digest("ugvplan.observers", "ugvplan.files"),
    "visibility": code_digest("ugvplan.visibility", "ugvplan.files"),
    "times": code_digest("ugvplan.costs", "ugvplan.files"),
    "risk": code_digest("ugvplan.risk", "ugvplan.figures.convergence", "ugvplan.files"),
    "costs": code_digest("ugvplan.costs", "ugvplan.files"),
    "plan": code_digest("ugvplan.planning", "ugvplan.plan_io"),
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
        ]
        for mission in r["missions"]:
            p = f"{base}/plans/{mission}"
            targets += [f"{p}/hyperpath.gpkg", f"{p}/summary.json", f"{p}/map.png"]
    return targets
