"""Rule tessellate: DEM region -> cells / links / maneuvers (GeoParquet) + cells.gpkg, with
no-go areas and roads marked."""

from pathlib import Path

from ugvplan.grid import tessellate, write_graph
from ugvplan.raster import read_dem
from ugvplan.soils import load_soil_table
from ugvplan.workflow import rule_logging, tessellation_region

with rule_logging(snakemake.log[0], "ugvplan.grid") as log:
    p, i = snakemake.params, snakemake.input
    soil = p.soil
    # The table's classes are a tracked parameter; its path and coefficients are not
    # (the travel times track those), so read the file named in the config.
    config = snakemake.config["regions"][snakemake.wildcards.region]
    table = load_soil_table(config["soil"]["table"])
    dem = read_dem(i.dem)
    crs = dem.crs
    no_go = roads = None
    if i.no_go:
        from ugvplan.areas import load_no_go

        no_go = load_no_go(list(i.no_go), crs, p.no_go_buffer, dem.bounds)
    if i.roads:
        from ugvplan.roads import load_roads

        roads = load_roads(i.roads[0], p.roads["class_field"], p.roads["classes"], crs, dem.bounds)
    graph = tessellate(
        i.dem,
        region=tessellation_region(config),  # the region check_config checked the points in
        spacing=p.spacing,
        connectivity=p.connectivity,
        max_turn_deg=p.max_turn,
        soil=i.soil[0] if i.soil else soil["class"],
        soil_field=soil.get("field"),
        soil_table=table,
        soil_codes={int(k): v for k, v in soil.get("codes", {}).items()} or None,
        no_go=no_go,
        roads=roads,
        road_tolerance_m=p.roads.get("tolerance_m"),
        road_surface=p.roads.get("surface", "G"),
        log=log,
    )
    log.info(
        "%d cells, %d links, %d maneuvers", len(graph.cells), len(graph.links), len(graph.maneuvers)
    )
    write_graph(graph, Path(snakemake.output.cells).parent)
