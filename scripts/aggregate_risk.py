"""Rule aggregate_risk: R, p_mean, p_any per cell; convergence data and figure."""

import pandas as pd

from ugvplan.figures.convergence import plot_convergence
from ugvplan.files import write_table
from ugvplan.risk import aggregate_risk, convergence
from ugvplan.workflow import rule_logging

with rule_logging(snakemake.log[0], "ugvplan.risk") as log:
    vis = pd.concat([pd.read_parquet(f) for f in snakemake.input.visibility])
    counts = vis.pivot(index="member", columns="cell", values="observers_seeing").sort_index()
    n_obs = len(pd.read_parquet(snakemake.input.observers))
    risk = aggregate_risk(counts.to_numpy(), n_obs)
    risk["cell"] = counts.columns.to_numpy()
    log.info(
        "%d members, %d cells, mean R %.3f, mean p_mean %.3f",
        counts.shape[0],
        counts.shape[1],
        risk.R.mean(),
        risk.p_mean.mean(),
    )
    conv = convergence(counts.to_numpy(), n_obs)
    write_table(risk, snakemake.output.risk)
    write_table(conv, snakemake.output.convergence)
    plot_convergence(conv, snakemake.output.figure)
