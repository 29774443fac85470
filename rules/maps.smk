# Region maps for the report and a GeoPackage of per-cell results for QGIS.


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
