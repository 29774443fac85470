"""Rule evaluate_batch: the planned missions of one group of a missions file, on shared
realizations."""

import json
from pathlib import Path

from ugvplan.evaluation.evaluate import evaluate_plans
from ugvplan.io.files import write_json
from ugvplan.workflow.runtime import rule_logging

with rule_logging(
    snakemake.log[0], "ugvplan.evaluation.evaluate", threads=snakemake.threads
) as log:
    i, o = snakemake.input, snakemake.output
    index = json.loads(Path(i.index).read_text())["missions"]
    plans = Path(i.index).parents[2] / "plans"
    planned = {name: plans / name for name, v in index.items() if v["status"] == "ok"}

    def progress(done: int, total: int, seconds: float) -> None:
        log.info("realization %d/%d in %.2f s (%d missions)", done, total, seconds, len(planned))

    metrics = {}
    if planned:
        metrics = evaluate_plans(
            Path(i.settings).parent, planned, progress=progress, dem=i.dem,
            memory_mb=snakemake.resources.mem_mb,
        )  # fmt: skip
    write_json({"missions": {name: {"evaluated": name in metrics} for name in index}}, o.index)
