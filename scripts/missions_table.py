"""Rule missions_table: one row per mission of the region (config and missions file)."""

from pathlib import Path

from ugvplan.io.files import atomic_path
from ugvplan.plan.mission import missions_table
from ugvplan.workflow.runtime import rule_logging

with rule_logging(snakemake.log[0], "ugvplan.plan.mission") as log:
    plans = Path(snakemake.output[0]).parent / "plans"
    table = missions_table(plans, snakemake.params.missions)
    with atomic_path(snakemake.output[0]) as tmp:
        table.to_csv(tmp, index=False)
    log.info("%d missions", len(table))
