"""Rule travel_times: partial aggregates of the dry/wet maneuver times of a member batch."""

from pathlib import Path

from ugvplan.io.raster import read_dem
from ugvplan.models.travel_times import GRAPH_COLUMNS, batch_partials, write_batch
from ugvplan.models.vehicle import load_vehicle
from ugvplan.settings import job_blocks
from ugvplan.terrain.grid import read_graph
from ugvplan.terrain.soils import load_soil_table
from ugvplan.workflow.runtime import rule_logging

with rule_logging(snakemake.log[0], "ugvplan.models.travel_times", threads=snakemake.threads):
    p, i, o = job_blocks(snakemake.params), snakemake.input, snakemake.output
    partials = batch_partials(
        read_dem(i.dem),
        read_graph(Path(i.cells).parent, geometry=False, columns=GRAPH_COLUMNS),
        p.members,
        p.member,
        load_vehicle(i.vehicle),
        load_soil_table(i.soil_table),
        p.speed_model,
    )
    write_batch(partials, o.partial, o.half_partial)
