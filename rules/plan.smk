# Stage 4: one hyperpath per mission, and its map.


rule plan:
    input:
        cells=out("grid", "cells.parquet"),
        links=out("grid", "links.parquet"),
        maneuvers=out("grid", "maneuvers.parquet"),
        costs=out("maneuver_costs.parquet"),
        half_costs=out("half_costs.parquet"),
        risk=out("risk.parquet"),
        vehicle=lambda w: reg(w)["vehicle"],
    output:
        hyperpath=out("plans", "{mission}", "hyperpath.parquet"),
        gpkg=out("plans", "{mission}", "hyperpath.gpkg"),
        summary=out("plans", "{mission}", "summary.json"),
    log:
        out("logs", "plan_{mission}.log"),
    benchmark:
        out("benchmarks", "plan_{mission}.tsv")
    conda:
        "../envs/ugvplan.yaml"
    params:
        points=mission_xy,
        planner=lambda w: reg(w)["planner"],
        risk_measure=lambda w: reg(w)["visibility"]["risk_measure"],
        code=CODE["plan"],
    script:
        "../scripts/plan.py"


rule plan_map:
    input:
        dem=lambda w: reg(w)["dem"],
        cells=out("grid", "cells.parquet"),
        links=out("grid", "links.parquet"),
        hyperpath=out("plans", "{mission}", "hyperpath.gpkg"),
        summary=out("plans", "{mission}", "summary.json"),
        risk=out("risk.parquet"),
        observers=out("observers.parquet"),
    output:
        report(
            out("plans", "{mission}", "map.png"),
            caption="../report/hyperpath.rst",
            category="{region}",
            subcategory="Missions",
            labels={"mission": "{mission}"},
        ),
    log:
        out("logs", "plan_map_{mission}.log"),
    conda:
        "../envs/ugvplan.yaml"
    params:
        risk_measure=lambda w: reg(w)["visibility"]["risk_measure"],
        code=CODE["maps"],
    script:
        "../scripts/plan_map.py"
