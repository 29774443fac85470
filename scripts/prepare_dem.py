"""Rule prepare_dem: mosaic the DEM tiles and reproject them to a metric CRS."""

from pathlib import Path

from ugvplan.io.dem_prepare import prepare_dem
from ugvplan.workflow.runtime import rule_logging

with rule_logging(snakemake.log[0], "ugvplan.io.dem_prepare") as log:
    prepare_dem(
        [Path(p) for p in snakemake.input], snakemake.output[0], snakemake.params.dem_crs, log=log
    )
