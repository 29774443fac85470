# Region maps for the report, a GeoPackage of per-cell results for QGIS and the same
# results as Cloud-Optimized GeoTIFFs at the DEM's grid.


rule region_maps:
    input:
        unpack(grid_files),
        dem=dem_file,
        risk=out("risk.parquet"),
        candidates=optional_candidates,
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
