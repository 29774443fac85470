"""Rule tessellate: DEM region -> cells / links / maneuvers (GeoParquet) + cells.gpkg, with
no-go areas and roads marked."""

from pathlib import Path

from ugvplan.io.raster import read_dem
from ugvplan.settings import job_blocks
from ugvplan.terrain.grid import tessellate, write_graph
from ugvplan.terrain.soilmap import SoilKeys
from ugvplan.terrain.soils import SoilClasses
from ugvplan.workflow.runtime import rule_logging

with rule_logging(snakemake.log[0], "ugvplan.terrain.grid") as log:
    i = snakemake.input
    t = job_blocks(snakemake.params).tessellation
    soil = t.soil
    dem = read_dem(i.dem)
    crs = dem.crs
    no_go = roads = None
    if i.no_go:
        from ugvplan.terrain.areas import load_no_go

        no_go = load_no_go(list(i.no_go), crs, t.no_go_buffer_m, dem.bounds)
    if i.roads:
        from ugvplan.terrain.roads import load_roads

        r = t.roads
        roads = load_roads(i.roads[0], r["class_field"], r["classes"], crs, dem.bounds)
    graph = tessellate(
        i.dem,
        # bounds, or the region_file (a declared input), as check_config checked the points
        region=i.region_file[0] if i.region_file else t.region,
        spacing=t.spacing_m,
        connectivity=t.connectivity,
        max_turn_deg=t.max_turn_deg,
        soil=i.soil[0] if i.soil else soil["class"],
        soil_field=soil.get("field"),
        # the classes of the soil table (tracked), not its coefficients: editing them must
        # not re-tessellate, and so re-run the visibility
        soil_table=SoilClasses.from_list(t.soil_classes, "(the region's soil.table)"),
        soil_codes={int(k): v for k, v in soil.get("codes", {}).items()} or None,
        no_go=no_go,
        roads=roads,
        road_tolerance_m=t.roads.get("tolerance_m") if t.roads else None,
        road_surface=t.roads.get("surface", "G") if t.roads else "G",
        log=log,
        # soil messages name the region's keys, not the command line's flags
        soil_keys=SoilKeys.config(snakemake.wildcards.region),
    )
    log.info(
        "%d cells, %d links, %d maneuvers", len(graph.cells), len(graph.links), len(graph.maneuvers)
    )
    write_graph(graph, Path(snakemake.output.cells).parent)
