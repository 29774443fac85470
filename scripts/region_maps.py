"""Rule region_maps: risk, speed, delay and impassable maps + layers.gpkg for QGIS + the
per-cell rasters (maps/*.tif, Cloud-Optimized GeoTIFFs)."""

from pathlib import Path

from ugvplan.figures.maps import (
    cell_cost_summary,
    delay_map,
    impassable_map,
    risk_map,
    speed_map,
)
from ugvplan.io.cog import write_cell_rasters
from ugvplan.io.files import read_table, write_layers
from ugvplan.io.qgis_styles import cell_styles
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
    n, m = len(cells), len(graph.maneuvers)
    risk = read_table(i.risk, require=["cell"], expect_rows=n, rows_of=f"the graph has {n:,} cells")
    observers = read_table(i.observers)
    costs = read_table(
        i.costs, ["C_s", "D_s", "p_block"], expect_rows=m, rows_of=f"the graph has {m:,} maneuvers"
    )
    summary = cell_cost_summary(graph, costs)
    candidates = p.observers.load_candidates(dem, *i.candidates)
    risk_map(dem, cells, risk, observers, o.risk, p.planner.risk_measure, candidates)
    speed_map(dem, cells, summary, o.time)
    delay_map(dem, cells, summary, o.delay)
    impassable_map(dem, cells, summary, o.impassable)
    # GeoPackage field names are case-insensitive: the risk R would clash with axial r.
    layer = cells.merge(risk.rename(columns={"R": "risk_R"}), on="cell", how="left").merge(
        summary, on="cell", how="left"
    )
    field = "risk_R" if p.planner.risk_measure == "R" else p.planner.risk_measure
    write_layers({"cells": layer}, o.layers, styles={"cells": cell_styles(field)})
    per_cell = risk.set_index("cell").reindex(cells["cell"])
    rasters = {
        "risk": per_cell[p.planner.risk_measure].to_numpy(float),
        "speed": layer["speed_kmh"].to_numpy(float),
        "delay": layer["delay_s"].to_numpy(float),
        "p_block": layer["p_block"].to_numpy(float),
        "status": layer["status"].to_numpy(),
    }
    folder = Path(o.risk_tif).parent
    assert all(Path(o[f"{name}_tif"]) == folder / f"{name}.tif" for name in rasters)
    write_cell_rasters(dem, cells, rasters, folder, spacing=graph.spacing)
    log.info("maps of %d cells written", len(cells))
