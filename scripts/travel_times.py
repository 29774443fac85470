"""Rule travel_times: dry/wet time of every maneuver, for one batch of members."""

import pandas as pd

from ugvplan.costs import times_batch
from ugvplan.dem_error import MemberSettings
from ugvplan.files import write_table
from ugvplan.raster import read_dem
from ugvplan.soils import load_soil_table
from ugvplan.vehicle import load_vehicle
from ugvplan.workflow import rule_logging

with rule_logging(snakemake.log[0], "ugvplan.members"):
    p, i = snakemake.params, snakemake.input
    times, half_times = times_batch(
        read_dem(i.dem),
        pd.read_parquet(i.cells, columns=["cell", "x", "y", "soil"]),
        pd.read_parquet(i.links),
        pd.read_parquet(i.maneuvers),
        p.members,
        MemberSettings(**p.member),
        load_vehicle(i.vehicle),
        load_soil_table(i.soil_table),
    )
    write_table(times, snakemake.output.times)
    write_table(half_times, snakemake.output.half_times)
