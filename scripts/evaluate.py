"""Rule evaluate: drive each strategy of a mission's plan through held-out realizations."""

from pathlib import Path

from ugvplan.evaluation.evaluate import evaluate_plan, log_metrics
from ugvplan.workflow.runtime import mission_error, rule_logging

w = snakemake.wildcards
with rule_logging(
    snakemake.log[0], "ugvplan.evaluation.evaluate", threads=snakemake.threads
) as log:
    i = snakemake.input

    def progress(done: int, total: int, seconds: float) -> None:
        log.info("realization %d/%d in %.2f s", done, total, seconds)

    plan_dir = Path(i.summary).parent
    with mission_error(w.region, w.mission):
        metrics = evaluate_plan(
            Path(i.settings).parent, plan_dir, plan_dir, progress=progress, dem=i.dem,
            memory_mb=snakemake.resources.mem_mb,
        )  # fmt: skip
    log_metrics(metrics, log)
