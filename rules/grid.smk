# Stage 1: the hexagonal terrain graph and the observers of a region.


rule tessellate:
    input:
        dem=lambda w: reg(w)["dem"],
        soil=optional("soil", "file"),
        region_file=optional("region_file"),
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
        code=CODE["grid"],
    script:
        "../scripts/tessellate.py"


rule observers:
    input:
        dem=lambda w: reg(w)["dem"],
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
        settings=lambda w: region_settings(reg(w), member_settings(w)),
    run:
        write_json(params.settings, output[0])
        shell("echo 'wrote {output}' > {log}")
