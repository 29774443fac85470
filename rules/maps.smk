# Region maps for the report, a GeoPackage of per-cell results for QGIS and the same
# results as Cloud-Optimized GeoTIFFs at the DEM's grid.


rule region_maps:
    input:
        unpack(grid_files),
        dem=dem_file,
        risk=out("risk.parquet"),
        candidates=optional_candidates,
        shapefile_parts=sidecars("candidates"),
        costs=out("maneuver_costs.parquet"),
        observers=out("observers.parquet"),
    output:
        risk=report(
            out("maps", "risk.png"),
            caption="../report/risk.rst",
            category="{region}",
            subcategory="Visibility",
        ),
        time=report(
            out("maps", "time.png"),
            caption="../report/time.rst",
            category="{region}",
            subcategory="Mobility",
        ),
        delay=report(
            out("maps", "delay.png"),
            caption="../report/delay.rst",
            category="{region}",
            subcategory="Mobility",
        ),
        impassable=report(
            out("maps", "impassable.png"),
            caption="../report/impassable.rst",
            category="{region}",
            subcategory="Mobility",
        ),
        layers=out("layers.gpkg"),
        risk_tif=out("maps", "risk.tif"),
        speed_tif=out("maps", "speed.tif"),
        delay_tif=out("maps", "delay.tif"),
        p_block_tif=out("maps", "p_block.tif"),
        status_tif=out("maps", "status.tif"),
    log:
        out("logs", "region_maps.log"),
    benchmark:
        out("benchmarks", "region_maps.tsv")
    conda:
        "../envs/ugvplan.yaml"
    threads: 1
    resources:
        mem_mb=mem_mb("region_maps"),
    params:
        planner=block("planner"),
        observers=block("observers"),
        code=CODE["maps"],
    script:
        "../scripts/region_maps.py"


# Offline interactive maps (one self-contained HTML file each, ugvplan.figures.interactive):
# of a region, of a mission, and of every planned mission of a group of the missions file
# (written into the mission folders its plan_batch wrote; batch/g{group}/maps.json is the
# index, and a lost map.html of one of them is rebuilt alone by interactive_map, see
# batch_repairs).
rule region_interactive_map:
    input:
        **map_inputs(),
        speed=out("maps", "speed.tif"),
        status=out("maps", "status.tif"),
        candidates=optional_candidates,
        shapefile_parts=sidecars("candidates"),
    output:
        html=report(
            out("maps", "region.html"),
            caption="../report/region_map.rst",
            category="{region}",
            subcategory="Interactive maps",
        ),
    log:
        out("logs", "region_interactive_map.log"),
    benchmark:
        out("benchmarks", "region_interactive_map.tsv")
    conda:
        "../envs/ugvplan.yaml"
    threads: 1
    resources:
        mem_mb=mem_mb("region_maps"),
    params:
        planner=block("planner"),
        observers=block("observers"),
        code=CODE["interactive"],
    script:
        "../scripts/interactive_map.py"


rule interactive_map:
    input:
        **map_inputs(),
        summary=out("plans", "{mission}", "summary.json"),
        gpkg=out("plans", "{mission}", "hyperpath.gpkg"),
        hyperpath=out("plans", "{mission}", "hyperpath.parquet"),
        gpx=out("plans", "{mission}", "routes.gpx"),
        # a mission of the missions file is mapped here only to rebuild a lost map.html
        index=batch_index("maps.json"),
    output:
        html=report(
            out("plans", "{mission}", "map.html"),
            caption="../report/interactive_map.rst",
            category="{region}",
            subcategory="Missions",
            labels={"mission": "{mission}", "figure": "interactive map"},
        ),
    log:
        out("logs", "interactive_map_{mission}.log"),
    benchmark:
        out("benchmarks", "interactive_map_{mission}.tsv")
    group:
        "mission"
    conda:
        "../envs/ugvplan.yaml"
    threads: 1
    resources:
        mem_mb=mem_mb("region_maps"),
    params:
        code=CODE["interactive"],
    script:
        "../scripts/interactive_map.py"


rule interactive_maps_batch:
    input:
        **map_inputs(),
        index=out("batch", "g{group}", "plans.json"),
    output:
        index=out("batch", "g{group}", "maps.json"),
    log:
        out("logs", "interactive_maps_batch_g{group}.log"),
    benchmark:
        out("benchmarks", "interactive_maps_batch_g{group}.tsv")
    conda:
        "../envs/ugvplan.yaml"
    threads: 1
    resources:
        mem_mb=mem_mb("region_maps"),
    params:
        code=CODE["interactive"],
    script:
        "../scripts/interactive_map.py"
