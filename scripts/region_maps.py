"""Rule region_maps: risk, speed, delay and impassable maps + layers.gpkg for QGIS."""

import pandas as pd

from ugvplan.figures.maps import (
    cell_cost_summary,
    delay_map,
    impassable_map,
    risk_map,
    speed_map,
)
from ugvplan.io.files import write_layers
from ugvplan.io.raster import read_dem
from ugvplan.settings import job_blocks
from ugvplan.terrain.grid import read_graph_files
from ugvplan.workflow.runtime import rule_logging

with rule_logging(snakemake.log[0], "ugvplan.figures") as log:
    i, o, p = snakemake.input, snakemake.output, job_blocks(snakemake.params)
    dem = read_dem(i.dem)
    graph = read_graph_files(
        i.cells,
        i.links,
        i.maneuvers,
        columns={"links": ["length_m"], "maneuvers": ["in_link", "out_link", "via_cell"]},
    )
    cells = graph.cells
    risk = pd.read_parquet(i.risk)
    observers = pd.read_parquet(i.observers)
    summary = cell_cost_summary(graph, pd.read_parquet(i.costs, columns=["C_s", "D_s", "p_block"]))
    candidates = p.observers.load_candidates(dem, *i.candidates)
    risk_map(dem, cells, risk, observers, o.risk, p.planner.risk_measure, candidates)
    speed_map(dem, cells, summary, o.time)
    delay_map(dem, cells, summary, o.delay)
    impassable_map(dem, cells, summary, o.impassable)
    # GeoPackage field names are case-insensitive: the risk R would clash with axial r.
    layer = cells.merge(risk.rename(columns={"R": "risk_R"}), on="cell", how="left").merge(
        summary, on="cell", how="left"
    )
    write_layers({"cells": layer}, o.layers)
    log.info("maps of %d cells written", len(cells))
