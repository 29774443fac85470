# Stage 3: aggregation over the members: visibility risk per cell, C / D / R per maneuver.


rule aggregate_risk:
    input:
        visibility=batch_files("visibility.parquet"),
        observers=out("observers.parquet"),
    output:
        risk=out("risk.parquet"),
        convergence=out("convergence.parquet"),
        figure=report(
            out("maps", "convergence.png"),
            caption="../report/convergence.rst",
            category="{region}",
            subcategory="Visibility",
        ),
    log:
        out("logs", "aggregate_risk.log"),
    benchmark:
        out("benchmarks", "aggregate_risk.tsv")
    conda:
        "../envs/ugvplan.yaml"
    params:
        code=CODE["risk"],
    script:
        "../scripts/aggregate_risk.py"


rule aggregate_costs:
    input:
        times=batch_files("times.parquet"),
        half_times=batch_files("half_times.parquet"),
        maneuvers=out("grid", "maneuvers.parquet"),
        risk=out("risk.parquet"),
    output:
        costs=out("maneuver_costs.parquet"),
        half_costs=out("half_costs.parquet"),
    log:
        out("logs", "aggregate_costs.log"),
    benchmark:
        out("benchmarks", "aggregate_costs.tsv")
    conda:
        "../envs/ugvplan.yaml"
    params:
        risk_measure=lambda w: reg(w)["visibility"]["risk_measure"],
        code=CODE["costs"],
    script:
        "../scripts/aggregate_costs.py"
