"""Rule visibility: observers seeing (and detecting) each cell, for one member batch."""

from ugvplan.io.files import read_table, write_table
from ugvplan.io.raster import read_dem
from ugvplan.models.visibility import visibility_batch
from ugvplan.settings import job_blocks
from ugvplan.workflow.runtime import rule_logging

with rule_logging(snakemake.log[0], "ugvplan.models.visibility", threads=snakemake.threads):
    p, i, o = job_blocks(snakemake.params), snakemake.input, snakemake.output
    dem = read_dem(i.dem)
    table, draws = visibility_batch(
        dem,
        read_table(i.cells, ["cell", "x", "y"]),
        read_table(i.observers),
        p.members,
        p.member,
        target_height_m=p.visibility.target_height_m,
        curvature=p.visibility.curvature,
        candidates=p.observers.load_candidates(dem, *i.candidates),
        detection=p.observers.detection_model(),
    )
    write_table(table, o.table)
    write_table(draws, o.draws)
