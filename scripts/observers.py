"""Rule observers: the region's fixed observers (file or automatic placement)."""

import geopandas as gpd
import pandas as pd

from ugvplan.files import write_layers, write_table
from ugvplan.observers import COLUMNS, load_observers
from ugvplan.raster import read_dem
from ugvplan.workflow import rule_logging

with rule_logging(snakemake.log[0], "ugvplan.observers") as log:
    p = snakemake.params
    dem = read_dem(snakemake.input.dem)
    if p.spec is None:  # candidates only: every member draws its own
        obs = pd.DataFrame({c: pd.Series(dtype="float64") for c in COLUMNS})
    else:
        obs = load_observers(
            p.spec,
            dem,
            region_bounds=tuple(p.bounds) if p.bounds else None,
            default_height_m=p.height,
            crs=p.crs,
            default_max_range_m=p.max_range,
        )
    log.info("%d fixed observers", len(obs))
    write_table(obs, snakemake.output.table)
    points = gpd.GeoDataFrame(obs, geometry=gpd.points_from_xy(obs.x, obs.y), crs=dem.crs)
    write_layers({"observers": points}, snakemake.output.gpkg)
