"""Rule visibility: observers seeing (and detecting) each cell, for one member batch."""

import pandas as pd

from ugvplan.dem_error import MemberSettings
from ugvplan.detection import Detection
from ugvplan.files import write_table
from ugvplan.observers import load_candidates
from ugvplan.raster import read_dem
from ugvplan.visibility import visibility_batch
from ugvplan.workflow import rule_logging

with rule_logging(snakemake.log[0], "ugvplan.visibility", threads=snakemake.threads):
    p, i, o = snakemake.params, snakemake.input, snakemake.output
    dem = read_dem(i.dem)
    c = p.candidates
    candidates = (
        load_candidates(
            i.candidates[0],
            dem,
            c["count"],
            c.get("weight_field"),
            c.get("crs"),
            default_height_m=p.height,
            default_max_range_m=p.max_range,
        )
        if c
        else None
    )
    table, draws = visibility_batch(
        dem,
        pd.read_parquet(i.cells, columns=["cell", "x", "y"]),
        pd.read_parquet(i.observers),
        p.members,
        MemberSettings(**p.member),
        target_height_m=p.target_height,
        curvature=p.curvature,
        candidates=candidates,
        detection=Detection.from_config(p.detection),
    )
    write_table(table, o.table)
    write_table(draws, o.draws)
