"""Rule observers: the region's fixed observers (file or automatic placement)."""

import geopandas as gpd

from ugvplan.io.files import write_layers, write_table
from ugvplan.io.raster import read_dem
from ugvplan.settings import job_blocks
from ugvplan.workflow.runtime import rule_logging

with rule_logging(snakemake.log[0], "ugvplan.models.observers") as log:
    p = job_blocks(snakemake.params)
    dem = read_dem(snakemake.input.dem)
    # candidates only (fixed is None): an empty table, every member draws its own
    file = snakemake.input.file
    obs = p.observers.load_fixed(dem, tuple(p.box), file=file[0] if file else None)
    log.info("%d fixed observers", len(obs))
    write_table(obs, snakemake.output.table)
    points = gpd.GeoDataFrame(obs, geometry=gpd.points_from_xy(obs.x, obs.y), crs=dem.crs)
    write_layers({"observers": points}, snakemake.output.gpkg)
