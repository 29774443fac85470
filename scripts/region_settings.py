"""Rule region_settings: region.json (the region's RegionSettings, relative paths) and the
small inputs the evaluation reads, copied into inputs/.

The copies are made of the declared inputs (under a storage provider, their local copies,
not the paths of the config), and the paths are made relative to results/<region> (where
region.json is stored, which under a storage provider is not where the job writes it)."""

from dataclasses import replace

from ugvplan.settings import RegionSettings
from ugvplan.workflow.runtime import rule_logging

with rule_logging(snakemake.log[0], "ugvplan.settings") as log:
    i = snakemake.input
    settings = RegionSettings.from_dict(snakemake.params.settings, "params.settings")
    observers = settings.observers
    if observers.candidates is not None:
        candidates = replace(observers.candidates, file=i.candidates[0])
        observers = replace(observers, candidates=candidates)
    settings = replace(settings, vehicle=i.vehicle, soil_table=i.soil_table, observers=observers)
    settings.write(snakemake.output.settings, folder=snakemake.params.folder)
    log.info("wrote %s", snakemake.output.settings)
