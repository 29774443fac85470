"""Rule evaluate: drive each strategy of a mission's plan through held-out realizations."""

from pathlib import Path

from ugvplan.evaluate import evaluate_plan
from ugvplan.workflow import mission_error, rule_logging

w = snakemake.wildcards
with rule_logging(snakemake.log[0], "ugvplan.evaluate", threads=snakemake.threads) as log:
    i = snakemake.input

    def progress(done: int, total: int, seconds: float) -> None:
        log.info("realization %d/%d in %.2f s", done, total, seconds)

    plan_dir = Path(i.summary).parent
    with mission_error(w.region, w.mission):
        metrics = evaluate_plan(Path(i.settings).parent, plan_dir, plan_dir, progress=progress)
    for name, m in metrics.items():
        log.info(
            "%-18s arrived %.2f, time %s s, exposure %s s, replans %s",
            name,
            m["arrived_fraction"],
            None if m["time_mean_s"] is None else round(m["time_mean_s"], 1),
            None if m["exposure_mean_s"] is None else round(m["exposure_mean_s"], 1),
            None if m["replans_mean"] is None else round(m["replans_mean"], 2),
        )
