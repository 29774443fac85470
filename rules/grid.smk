# Stage 1: the region's DEM (prepared when it comes as tiles or in lon/lat), the
# hexagonal terrain graph and the observers.


rule prepare_dem:
    input:
        lambda w: info(w).sources,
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
        dem_crs=lambda w: reg(w).get("dem_crs"),
        code=CODE["prepare"],
    script:
        "../scripts/prepare_dem.py"


rule tessellate:
    input:
        dem=dem_file,
        soil=optional("soil", "file"),
        region_file=optional("region_file"),
        no_go=no_go_files,
        roads=optional("roads", "file"),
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
        bounds=lambda w: reg(w).get("bounds"),
        spacing=lambda w: reg(w)["spacing_m"],
        connectivity=lambda w: reg(w)["connectivity"],
        max_turn=lambda w: reg(w)["max_turn_deg"],
        soil=lambda w: {k: v for k, v in reg(w)["soil"].items() if k != "table"},
        # The classes of the soil table, not the file: editing coefficients must not
        # re-tessellate (and so re-run the visibility).
        soil_classes=lambda w: soil_classes(reg(w)),
        no_go_buffer=lambda w: reg(w).get("no_go", {}).get("buffer_m", 0.0),
        roads=lambda w: {
            k: v for k, v in reg(w).get("roads", {}).items() if k != "file"
        },
        code=CODE["grid"],
    script:
        "../scripts/tessellate.py"


rule observers:
    input:
        dem=dem_file,
        file=optional("observers", "file"),
        region_file=optional("region_file"),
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
        spec=lambda w: observer_spec(reg(w)),
        height=lambda w: reg(w)["observers"]["height_m"],
        crs=lambda w: reg(w)["observers"].get("crs"),
        max_range=lambda w: reg(w)["visibility"]["max_range_m"],
        bounds=lambda w: region_bounds(w),
        code=CODE["observers"],
    script:
        "../scripts/observers.py"


rule region_settings:
    output:
        out("region.json"),
    log:
        out("logs", "region_settings.log"),
    localrule: True
    params:
        settings=lambda w: region_settings(reg(w), member_settings(w), dem_file(w)),
    run:
        write_json(params.settings, output[0])
        shell("echo 'wrote {output}' > {log}")
