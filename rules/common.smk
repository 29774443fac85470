# Helpers shared by the rules: paths, the regions' settings, member batches, code digests,
# resources. Every setting a rule reads comes from the region's RegionSettings (built once
# by check_config in the Snakefile): `block(name)` passes one of its blocks as a tracked
# parameter, and the job script turns it back into its typed object (job_blocks).
import json
import os
from pathlib import Path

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
    group="[0-9]+",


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


def shipped(path):
    """An input path of the config as the rules declare it. Under
    ``--default-storage-provider`` every input is read from the storage, like the results,
    except the workflow's own tables (its ``config/`` folder: the schema's default vehicle
    and soil table, which check_config resolves there): they come with the workflow, so
    they are ``local()``. Without a storage provider, the path as it is."""
    if isinstance(path, list | tuple):
        return [shipped(p) for p in path]
    if workflow.storage_settings.default_storage_provider is None:
        return path
    own = os.path.join(os.path.abspath(workflow.basedir), "config", "")
    return local(path) if os.path.abspath(path).startswith(own) else path


def input_setting(*path):
    """Input function: a file (or files) of the region's settings (see :func:`setting`),
    through :func:`shipped`."""
    value = setting(*path)
    return lambda wildcards: shipped(value(wildcards))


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
    return shipped(settings(wildcards).dem)


def mission_xy(wildcards):
    """Start, via points and goal(s) of a mission in the DEM CRS (Mission.to_dict); a
    mission of the missions file (planned alone when a file of its folder was lost, see
    batch_repairs) is marked ``batch``."""
    s = settings(wildcards)
    if wildcards.mission in s.missions:
        return s.missions[wildcards.mission].to_dict()
    return {**s.batch[wildcards.mission].to_dict(), "batch": True}


def groups(region):
    """The missions of the region's missions file, grouped per job (missions_per_job)."""
    return SETTINGS[region].batch_groups()


def group_dir(region, group):
    """results/{region}/batch/g{group}: the indexes of one group's jobs."""
    return os.path.join(RESULTS, region, "batch", f"g{group}")


def group_of(region, mission):
    """The group of a mission of the missions file."""
    per_job = SETTINGS[region].missions_per_job
    return list(SETTINGS[region].batch).index(mission) // per_job


def group_missions(wildcards):
    """The missions of the group of a job (plan_batch, evaluate_batch,
    interactive_maps_batch)."""
    g = groups(wildcards.region)
    k = int(wildcards.group)
    if k >= len(g):
        raise ValueError(
            f"regions.{wildcards.region}: group g{k} does not exist; the missions file's "
            f"{len(settings(wildcards).batch)} missions make {len(g)} group(s) of at most "
            f"missions_per_job = {settings(wildcards).missions_per_job} (g0 to g{len(g) - 1})"
        )
    return g[k]


def batch_index(name):
    """Input function: for a mission of the missions file, its group's index
    (``plans.json``, ``evaluation.json`` or ``maps.json``), so that rebuilding one of its
    files waits for that group's plan_batch / evaluate_batch / interactive_maps_batch when
    those run too; its age does not matter (ancient)."""

    def files(wildcards):
        if wildcards.mission in settings(wildcards).batch:
            k = group_of(wildcards.region, wildcards.mission)
            return [ancient(os.path.join(group_dir(wildcards.region, k), name))]
        return []

    return files


def batch_xy(wildcards):
    """Start, via points and goal of every mission of a group of the missions file, in
    the DEM CRS, in file order: a job's params hold its own group's missions only, so
    changing a mission re-runs its group alone."""
    batch = settings(wildcards).batch
    return {k: batch[k].to_dict() for k in group_missions(wildcards)}


def _optional(wildcards, role):
    value = settings(wildcards).inputs.get(role)
    if value is None:
        return []
    return list(value) if isinstance(value, tuple) else [value]


def optional(role):
    """Input function: an optional input file of the region (absent -> no input); the
    roles are the keys of RegionSettings.inputs."""
    return lambda wildcards: shipped(_optional(wildcards, role))


def _candidates(wildcards):
    c = settings(wildcards).observers.candidates
    return [c.file] if c else []


def optional_candidates(wildcards):
    """The candidate observers file of a region, if any."""
    return shipped(_candidates(wildcards))


def _observers(wildcards):
    fixed = settings(wildcards).observers.fixed
    return [fixed] if isinstance(fixed, str) else []


def observers_file(wildcards):
    """The fixed observers file of a region, if any."""
    return shipped(_observers(wildcards))


def sidecars(*roles):
    """Input function: the other files of the region's shapefile inputs (``.shx``,
    ``.dbf``, ``.prj``, …), which the readers open next to the ``.shp``. They are declared
    so that a job reads only its inputs, and a storage provider brings them with the
    ``.shp``. The roles are those of :func:`optional`, ``candidates`` and ``observers``.
    """

    def files(wildcards):
        paths = []
        for role in roles:
            if role == "candidates":
                paths += _candidates(wildcards)
            elif role == "observers":
                paths += _observers(wildcards)
            else:
                paths += _optional(wildcards, role)
        found = []
        for p in paths:
            shp = Path(p)
            if shp.suffix.lower() == ".shp":
                found += sorted(
                    str(f) for f in shp.parent.glob(f"{shp.stem}.*") if f != shp
                )
        return shipped(found)

    return files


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


def map_inputs():
    """What the interactive maps read of a region (as named inputs)."""
    return {
        "dem": dem_file,
        "cells": out("grid", "cells.parquet"),
        "links": out("grid", "links.parquet"),
        "observers": out("observers.parquet"),
        "risk": out("maps", "risk.tif"),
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


def _legs(wildcards, batch):
    """The planning graphs a plan or evaluate job holds at once: one per leg of each of
    its missions (a mission with via points has several legs)."""
    s = settings(wildcards)
    if batch:
        return sum(len(s.batch[m].legs) for m in group_missions(wildcards))
    if "mission" not in wildcards.keys():
        return 1
    m = s.missions.get(wildcards.mission) or s.batch[wildcards.mission]
    return len(m.legs)


def mem_mb(rule, batch=False):
    """Resource function: the estimated peak memory of a job of ``rule`` (MB); with
    ``batch``, a job holding every mission of its group of the missions file at once
    (at most missions_per_job, whatever the file's size). Each leg of a mission with via
    points counts as a mission (one planning graph each)."""

    def estimate(wildcards, input):
        cells, maneuvers = _size(wildcards, input)
        return job_memory_mb(rule, maneuvers, cells, _legs(wildcards, batch))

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
        "ugvplan.plan",
        "ugvplan.figures.tradeoff",
        "ugvplan.figures.maps",
        "ugvplan.figures.profile",
    ),
    "evaluate": code_digest(
        "ugvplan.evaluation", "ugvplan.plan", "ugvplan.figures.evaluation"
    ),
    "maps": code_digest("ugvplan.figures.maps", "ugvplan.io.cog"),
    "interactive": code_digest("ugvplan.figures.interactive"),
}


# Snakemake rebuilds a deleted file only when a job that runs needs it: a file of an
# up-to-date job's input (an evaluation.png under missions.csv) is not. So every output
# of every job is a target of `all` itself.
REGION_RULES = (
    "tessellate",
    "observers",
    "region_settings",
    "aggregate_risk",
    "aggregate_costs",
    "region_maps",
    "region_interactive_map",
    "missions_table",
)
BATCH_RULES = ("visibility", "travel_times")


def unmapped(f):
    """A rule's output pattern as the rule names it (``results/...``). Under
    ``--default-storage-provider`` ``rules.NAME.output`` holds the files' local copies
    (``.snakemake/storage/...``), which `all` would map into the storage a second time.
    """
    obj = getattr(f, "flags", {}).get("storage_object")
    if obj is None:
        return str(f)
    prefix = workflow.storage_settings.default_storage_prefix or ""
    if prefix and not prefix.endswith("/"):
        prefix += "/"
    return obj.query.removeprefix(prefix)


def rule_outputs(name, **wildcards):
    """Every output of the jobs of rule ``name`` with these wildcards (values or lists)."""
    return expand([unmapped(f) for f in getattr(rules, name).output], **wildcards)


def all_targets():
    targets = []
    for region in REGIONS:
        s = SETTINGS[region]
        targets += [f for r in REGION_RULES for f in rule_outputs(r, region=region)]
        if s.prepared:
            targets += rule_outputs("prepare_dem", region=region)
        member_rules = BATCH_RULES + (
            ("member_times",) if config["keep_member_times"] else ()
        )
        n = range(len(batches(region)))
        targets += [
            f for r in member_rules for f in rule_outputs(r, region=region, batch=n)
        ]
        targets += region_mission_files(region) + batch_repairs(region)
    return targets


def evaluated(region):
    """Whether the region's missions are evaluated (``evaluation.realizations`` > 0)."""
    return SETTINGS[region].evaluation.get("realizations", 1) != 0


def mission_files(region, mission):
    """Every file of a mission's folder: the plan's outputs, its interactive map and, when
    evaluated, the evaluation's."""
    files = rule_outputs("plan", region=region, mission=mission)
    files += rule_outputs("interactive_map", region=region, mission=mission)
    if evaluated(region):
        files += rule_outputs("evaluate", region=region, mission=mission)
    return files


def mission_outputs(wildcards):
    """Input function: every output of every mission of a region (for missions.csv)."""
    return region_mission_files(wildcards.region)


def region_mission_files(region):
    """Every file of the region's configured missions, and the indexes of every group of
    the missions file."""
    files = [f for m in SETTINGS[region].missions for f in mission_files(region, m)]
    n = range(len(groups(region)))
    files += rule_outputs("plan_batch", region=region, group=n)
    files += rule_outputs("interactive_maps_batch", region=region, group=n)
    if evaluated(region):
        files += rule_outputs("evaluate_batch", region=region, group=n)
    return files


def _read_index(path):
    """The ``missions`` of a batch index (empty when absent or unreadable)."""
    try:
        with open(path) as fh:
            return json.load(fh)["missions"]
    except (OSError, ValueError, KeyError, TypeError):
        return {}


def batch_repairs(region):
    """The lost files of the missions-file missions, to rebuild.

    plan_batch writes the folders of all the missions of its group in one job, and only
    its index (batch/g{group}/plans.json) is its declared output (so do evaluate_batch and
    interactive_maps_batch, batch/g{group}/evaluation.json and maps.json); the files of a
    mission it planned (status ok in the index) that are missing now are asked of the
    per-mission rules, plan, evaluate and interactive_map, which rebuild that mission
    alone (the same files: same planner, same held-out realizations). Nothing is asked
    for a group whose index is missing or lists other missions than the group (its
    plan_batch then re-plans them all), and nothing for a mission that failed (its error
    is in the index)."""
    lost = []
    for k, members in enumerate(groups(region)):
        lost += _group_repairs(region, group_dir(region, k), members)
    return lost


def _group_repairs(region, base, members):
    """The lost files of the missions of one group (see batch_repairs)."""
    index = _read_index(os.path.join(base, "plans.json"))
    if set(index) != set(members):
        return []
    assessed = (
        _read_index(os.path.join(base, "evaluation.json")) if evaluated(region) else {}
    )
    mapped = _read_index(os.path.join(base, "maps.json"))
    lost = []
    for mission, entry in index.items():
        if not isinstance(entry, dict) or entry.get("status") != "ok":
            continue
        files = rule_outputs("plan", region=region, mission=mission)
        if isinstance(assessed.get(mission), dict) and assessed[mission].get(
            "evaluated"
        ):
            files += rule_outputs("evaluate", region=region, mission=mission)
        if (
            isinstance(mapped.get(mission), dict)
            and mapped[mission].get("status") == "ok"
        ):
            files += rule_outputs("interactive_map", region=region, mission=mission)
        lost += [f for f in files if not os.path.exists(f)]
    return lost
