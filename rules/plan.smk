# Stage 4: one hyperpath per mission with its time-exposure trade-off, its map, and the
# held-out evaluation of its strategies. The missions of a missions file are planned and
# evaluated in groups of missions_per_job, one plan_batch and one evaluate_batch job per
# group (batch/g{group}/; the groups run in parallel); plan and evaluate rebuild a lost
# file of one of them (batch_repairs in common.smk).


rule plan:
    input:
        **region_files(),
        vehicle=input_setting("vehicle"),
        dem=dem_file,
        observers=out("observers.parquet"),
        # a mission of the missions file is planned here only to rebuild a lost file
        index=batch_index("plans.json"),
    output:
        hyperpath=out("plans", "{mission}", "hyperpath.parquet"),
        gpkg=out("plans", "{mission}", "hyperpath.gpkg"),
        summary=out("plans", "{mission}", "summary.json"),
        map=report(
            out("plans", "{mission}", "map.png"),
            caption="../report/hyperpath.rst",
            category="{region}",
            subcategory="Missions",
            labels={"mission": "{mission}", "figure": "map"},
        ),
        tradeoff=report(
            out("plans", "{mission}", "tradeoff.png"),
            caption="../report/tradeoff.rst",
            category="{region}",
            subcategory="Missions",
            labels={"mission": "{mission}", "figure": "trade-off"},
        ),
        profile=report(
            out("plans", "{mission}", "profile.png"),
            caption="../report/profile.rst",
            category="{region}",
            subcategory="Missions",
            labels={"mission": "{mission}", "figure": "profile"},
        ),
        gpx=out("plans", "{mission}", "routes.gpx"),
        kml=out("plans", "{mission}", "routes.kml"),
        waypoints=out("plans", "{mission}", "waypoints.csv"),
    log:
        out("logs", "plan_{mission}.log"),
    benchmark:
        out("benchmarks", "plan_{mission}.tsv")
    group:
        "mission"
    conda:
        "../envs/ugvplan.yaml"
    threads: 1
    resources:
        mem_mb=mem_mb("plan"),
    params:
        points=mission_xy,
        planner=block("planner"),
        code=CODE["plan"],
    script:
        "../scripts/plan.py"


rule evaluate:
    input:
        **region_files(),
        # region.json names the copies of the vehicle, soil table and candidates in inputs/
        settings=out("region.json"),
        inputs=out("inputs"),
        dem=dem_file,
        observers=out("observers.parquet"),
        summary=out("plans", "{mission}", "summary.json"),
        hyperpath=out("plans", "{mission}", "hyperpath.parquet"),
        index=batch_index("evaluation.json"),
    output:
        json=out("plans", "{mission}", "evaluation.json"),
        table=out("plans", "{mission}", "evaluation.parquet"),
        figure=report(
            out("plans", "{mission}", "evaluation.png"),
            caption="../report/evaluation.rst",
            category="{region}",
            subcategory="Missions",
            labels={"mission": "{mission}", "figure": "evaluation"},
        ),
    log:
        out("logs", "evaluate_{mission}.log"),
    benchmark:
        out("benchmarks", "evaluate_{mission}.tsv")
    group:
        "mission"
    conda:
        "../envs/ugvplan.yaml"
    threads: EVALUATE_THREADS
    resources:
        mem_mb=mem_mb("evaluate"),
    params:
        code=CODE["evaluate"],
    script:
        "../scripts/evaluate.py"


# The missions file is no input: its missions, read at parse time, are the params (the
# group's own), so that editing one mission re-runs its group only.
rule plan_batch:
    input:
        **region_files(),
        vehicle=input_setting("vehicle"),
        dem=dem_file,
        observers=out("observers.parquet"),
    output:
        index=out("batch", "g{group}", "plans.json"),
    log:
        out("logs", "plan_batch_g{group}.log"),
    benchmark:
        out("benchmarks", "plan_batch_g{group}.tsv")
    conda:
        "../envs/ugvplan.yaml"
    threads: 1
    resources:
        mem_mb=mem_mb("plan", batch=True),
    params:
        points=batch_xy,
        planner=block("planner"),
        code=CODE["plan"],
    script:
        "../scripts/plan_batch.py"


rule evaluate_batch:
    input:
        **region_files(),
        # region.json names the copies of the vehicle, soil table and candidates in inputs/
        settings=out("region.json"),
        inputs=out("inputs"),
        dem=dem_file,
        observers=out("observers.parquet"),
        index=out("batch", "g{group}", "plans.json"),
    output:
        index=out("batch", "g{group}", "evaluation.json"),
    log:
        out("logs", "evaluate_batch_g{group}.log"),
    benchmark:
        out("benchmarks", "evaluate_batch_g{group}.tsv")
    conda:
        "../envs/ugvplan.yaml"
    threads: EVALUATE_THREADS
    resources:
        mem_mb=mem_mb("evaluate", batch=True),
    params:
        code=CODE["evaluate"],
    script:
        "../scripts/evaluate_batch.py"


rule missions_table:
    input:
        mission_outputs,
    output:
        out("missions.csv"),
    log:
        out("logs", "missions_table.log"),
    conda:
        "../envs/ugvplan.yaml"
    threads: 1
    resources:
        mem_mb=500,
    params:
        missions=mission_sources,
        code=CODE["plan"],
    script:
        "../scripts/missions_table.py"
