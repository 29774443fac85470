"""Rule region_settings: region.json (the region's RegionSettings, relative paths) and the
small inputs the evaluation reads, copied into inputs/."""

from ugvplan.settings import RegionSettings
from ugvplan.workflow.runtime import rule_logging

with rule_logging(snakemake.log[0], "ugvplan.settings") as log:
    settings = RegionSettings.from_dict(snakemake.params.settings, "params.settings")
    settings.write(snakemake.output.settings)
    log.info("wrote %s", snakemake.output.settings)
