# Stage 1: the region's DEM (prepared when it comes as tiles or in lon/lat), the
# hexagonal terrain graph and the observers.


rule prepare_dem:
    input:
        input_setting("dem_sources"),
    output:
        out("dem.tif"),
    log:
        out("logs", "prepare_dem.log"),
    benchmark:
        out("benchmarks", "prepare_dem.tsv")
    conda:
        "../envs/ugvplan.yaml"
    threads: 1
    resources:
        mem_mb=2000,
    params:
        dem_crs=setting("dem_crs"),
        code=CODE["prepare"],
    script:
        "../scripts/prepare_dem.py"


rule tessellate:
    input:
        dem=dem_file,
        soil=optional("soil_file"),
        region_file=optional("region_file"),
        no_go=optional("no_go"),
        roads=optional("roads_file"),
        shapefile_parts=sidecars("soil_file", "region_file", "no_go", "roads_file"),
    output:
        cells=out("grid", "cells.parquet"),
        links=out("grid", "links.parquet"),
        maneuvers=out("grid", "maneuvers.parquet"),
        gpkg=out("grid", "cells.gpkg"),
    log:
        out("logs", "tessellate.log"),
    benchmark:
        out("benchmarks", "tessellate.tsv")
    conda:
        "../envs/ugvplan.yaml"
    threads: 1
    resources:
        mem_mb=mem_mb("tessellate"),
    params:
        tessellation=block("tessellation"),
        code=CODE["grid"],
    script:
        "../scripts/tessellate.py"


rule observers:
    input:
        dem=dem_file,
        file=observers_file,
        shapefile_parts=sidecars("observers"),
    output:
        table=out("observers.parquet"),
        gpkg=out("observers.gpkg"),
    log:
        out("logs", "observers.log"),
    conda:
        "../envs/ugvplan.yaml"
    threads: 1
    resources:
        mem_mb=500,
    params:
        observers=block("observers"),
        box=setting("box"),
        code=CODE["observers"],
    script:
        "../scripts/observers.py"


rule region_settings:
    input:
        vehicle=input_setting("vehicle"),
        soil_table=input_setting("soil_table"),
        candidates=optional_candidates,
        shapefile_parts=sidecars("candidates"),
    output:
        settings=out("region.json"),
        inputs=directory(out("inputs")),
    log:
        out("logs", "region_settings.log"),
    localrule: True
    conda:
        "../envs/ugvplan.yaml"
    params:
        settings=region_dict,
        # where region.json is stored (under a storage provider not where the job writes)
        folder=lambda w: os.path.join(RESULTS, w.region),
    script:
        "../scripts/region_settings.py"
