"""Rule plan_map: the hyperpath map of one mission."""

import json

import geopandas as gpd
import pandas as pd
import pyogrio

from ugvplan.figures.maps import hyperpath_map
from ugvplan.raster import read_dem
from ugvplan.workflow import rule_logging

with rule_logging(snakemake.log[0], "ugvplan.figures"):
    i = snakemake.input
    layers = {
        name: gpd.read_file(i.hyperpath, layer=name) for name, _ in pyogrio.list_layers(i.hyperpath)
    }
    summary = json.loads(open(i.summary).read())
    hyperpath_map(
        read_dem(i.dem),
        gpd.read_parquet(i.cells),
        layers,
        pd.read_parquet(i.risk),
        pd.read_parquet(i.observers),
        summary,
        snakemake.output[0],
    )
