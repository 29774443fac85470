# ugvplan workflow: DEM region -> hex graph -> Monte Carlo members (visibility, travel
# times) -> risk and maneuver costs -> hyperpath per mission -> maps and report.
# Run: `snakemake --cores 2` (every region of config/config.yaml) or a single target,
# e.g. `snakemake --cores 2 results/mn_lidar/plans/sw_to_ne/map.png`.
import sys
from pathlib import Path

from snakemake.utils import min_version, validate

from ugvplan.workflow.config import check_config, check_storage
from ugvplan.workflow.folders import stale_warnings

min_version("9.0")


configfile: "config/config.yaml"


# Friendly messages first (unknown keys with suggestions, missing files, points outside
# the region), then Snakemake's own schema validation.
SETTINGS = check_config(
    config,
    Path(workflow.basedir) / "config" / "schema.yaml",
    fallback=workflow.basedir,
    memory_mb=getattr(workflow.global_resources.get("mem_mb"), "value", None),
)
validate(config, "config/schema.yaml")
# Without a shared file system (docs/cluster.md), what its jobs cannot exchange.
if workflow.storage_settings.default_storage_provider is not None:
    check_storage(SETTINGS)

# Plan folders of missions no longer configured: one warning line per region.
for warning in stale_warnings(config["results"], SETTINGS):
    print(f"warning: {warning}", file=sys.stderr)


report: "report/workflow.rst"


include: "rules/common.smk"
include: "rules/grid.smk"
include: "rules/members.smk"
include: "rules/aggregate.smk"
include: "rules/plan.smk"
include: "rules/maps.smk"


rule all:
    default_target: True
    input:
        all_targets(),
