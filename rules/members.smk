# Stage 2: Monte Carlo members, in batches of `members_per_job`. Each member's perturbed
# DEM is regenerated bit-identically from (seed, member) by every job that needs it, so
# the visibility and the travel times see the same terrain without a shared file.


rule visibility:
    input:
        dem=lambda w: reg(w)["dem"],
        cells=out("grid", "cells.parquet"),
        observers=out("observers.parquet"),
    output:
        out("members", "b{batch}", "visibility.parquet"),
    log:
        out("logs", "visibility_b{batch}.log"),
    benchmark:
        out("benchmarks", "visibility_b{batch}.tsv")
    conda:
        "../envs/ugvplan.yaml"
    params:
        members=members_of,
        member=member_settings,
        target_height=lambda w: target_height(reg(w)),
        curvature=lambda w: reg(w)["visibility"]["curvature"],
        max_range=lambda w: reg(w)["visibility"]["max_range_m"],
        code=CODE["visibility"],
    script:
        "../scripts/visibility.py"


rule travel_times:
    input:
        dem=lambda w: reg(w)["dem"],
        cells=out("grid", "cells.parquet"),
        links=out("grid", "links.parquet"),
        maneuvers=out("grid", "maneuvers.parquet"),
        vehicle=lambda w: reg(w)["vehicle"],
        soil_table=lambda w: reg(w)["soil"]["table"],
    output:
        times=out("members", "b{batch}", "times.parquet"),
        half_times=out("members", "b{batch}", "half_times.parquet"),
    log:
        out("logs", "travel_times_b{batch}.log"),
    benchmark:
        out("benchmarks", "travel_times_b{batch}.tsv")
    conda:
        "../envs/ugvplan.yaml"
    params:
        members=members_of,
        member=member_settings,
        code=CODE["times"],
    script:
        "../scripts/travel_times.py"
