"""Rule aggregate_costs: C, D (over members and dry/wet) and R per maneuver."""

import pandas as pd

from ugvplan.costs import aggregate_costs, aggregate_half_costs, attach_risk, split_members
from ugvplan.files import write_table
from ugvplan.workflow import rule_logging

with rule_logging(snakemake.log[0], "ugvplan.costs") as log:
    i = snakemake.input
    times = [m for f in i.times for m in split_members(pd.read_parquet(f))]
    halves = [m for f in i.half_times for m in split_members(pd.read_parquet(f))]
    costs = aggregate_costs(times)
    costs = attach_risk(
        costs,
        pd.read_parquet(i.maneuvers),
        pd.read_parquet(i.risk),
        column=snakemake.params.risk_measure,
    )
    log.info(
        "%d members: %d maneuvers, %d never passable, %d with D = inf",
        len(times),
        len(costs),
        int((~costs.passable_any).sum()),
        int((costs.passable_any & ~costs.D_s.lt(float("inf"))).sum()),
    )
    write_table(costs, snakemake.output.costs)
    write_table(aggregate_half_costs(halves), snakemake.output.half_costs)
