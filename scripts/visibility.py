"""Rule visibility: observers seeing each cell, for one batch of Monte Carlo members."""

import pandas as pd

from ugvplan.dem_error import MemberSettings
from ugvplan.files import write_table
from ugvplan.raster import read_dem
from ugvplan.visibility import visibility_batch
from ugvplan.workflow import rule_logging

with rule_logging(snakemake.log[0], "ugvplan.members"):
    p, i = snakemake.params, snakemake.input
    table = visibility_batch(
        read_dem(i.dem),
        pd.read_parquet(i.cells, columns=["cell", "x", "y"]),
        pd.read_parquet(i.observers),
        p.members,
        MemberSettings(**p.member),
        target_height_m=p.target_height,
        curvature=p.curvature,
        max_range_m=p.max_range,
    )
    write_table(table, snakemake.output[0])
