# Stage 2: Monte Carlo members, in batches of `members_per_job`. Each member's perturbed
# DEM is regenerated bit-identically from (seed, member) by every job that needs it, so
# the visibility and the travel times see the same terrain without a shared file. A
# batch's travel times are reduced to partial aggregates (min, max, count of impassable
# samples per maneuver): the raw times are kept only with `keep_member_times: true`.


rule visibility:
    input:
        dem=dem_file,
        cells=out("grid", "cells.parquet"),
        observers=out("observers.parquet"),
        candidates=optional_candidates,
        shapefile_parts=sidecars("candidates"),
    output:
        table=out("members", "b{batch}", "visibility.parquet"),
        draws=out("members", "b{batch}", "observers.parquet"),
    log:
        out("logs", "visibility_b{batch}.log"),
    benchmark:
        out("benchmarks", "visibility_b{batch}.tsv")
    group:
        "members"
    conda:
        "../envs/ugvplan.yaml"
    threads: 1
    resources:
        mem_mb=mem_mb("visibility"),
    params:
        members=members_of,
        member=block("member"),
        visibility=block("visibility"),
        observers=block("observers"),
        code=CODE["visibility"],
    script:
        "../scripts/visibility.py"


rule travel_times:
    input:
        unpack(grid_files),
        dem=dem_file,
        vehicle=input_setting("vehicle"),
        soil_table=input_setting("soil_table"),
    output:
        partial=out("members", "b{batch}", "partial.parquet"),
        half_partial=out("members", "b{batch}", "half_partial.parquet"),
    log:
        out("logs", "travel_times_b{batch}.log"),
    benchmark:
        out("benchmarks", "travel_times_b{batch}.tsv")
    group:
        "members"
    conda:
        "../envs/ugvplan.yaml"
    threads: 1
    resources:
        mem_mb=mem_mb("travel_times"),
    params:
        members=members_of,
        member=block("member"),
        speed_model=block("speed_model"),
        code=CODE["times"],
    script:
        "../scripts/travel_times.py"


rule member_times:
    input:
        unpack(grid_files),
        dem=dem_file,
        vehicle=input_setting("vehicle"),
        soil_table=input_setting("soil_table"),
    output:
        out("members", "b{batch}", "times.parquet"),
    log:
        out("logs", "member_times_b{batch}.log"),
    conda:
        "../envs/ugvplan.yaml"
    threads: 1
    resources:
        mem_mb=mem_mb("member_times"),
    params:
        members=members_of,
        member=block("member"),
        speed_model=block("speed_model"),
        code=CODE["times"],
    script:
        "../scripts/member_times.py"
