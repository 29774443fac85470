"""Rule member_times (opt-in ``keep_member_times``): raw dry/wet times of a member batch."""

from pathlib import Path

from ugvplan.io.files import write_table
from ugvplan.io.raster import read_dem
from ugvplan.models.travel_times import GRAPH_COLUMNS, times_table
from ugvplan.models.vehicle import load_vehicle
from ugvplan.settings import job_blocks
from ugvplan.terrain.grid import read_graph
from ugvplan.terrain.soils import load_soil_table
from ugvplan.workflow.runtime import rule_logging

with rule_logging(snakemake.log[0], "ugvplan.models.travel_times", threads=snakemake.threads):
    p, i = job_blocks(snakemake.params), snakemake.input
    table = times_table(
        read_dem(i.dem),
        read_graph(Path(i.cells).parent, geometry=False, columns=GRAPH_COLUMNS),
        p.members,
        p.member,
        load_vehicle(i.vehicle),
        load_soil_table(i.soil_table),
        p.speed_model,
    )
    write_table(table, snakemake.output[0])
