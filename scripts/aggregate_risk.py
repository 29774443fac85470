"""Rule aggregate_risk: R, p_mean, p_any, n_mean per cell; convergence data and figure."""

import pandas as pd

from ugvplan.errors import InputError
from ugvplan.figures.convergence import plot_convergence
from ugvplan.files import write_table
from ugvplan.risk import aggregate_risk, convergence
from ugvplan.workflow import rule_logging

with rule_logging(snakemake.log[0], "ugvplan.risk") as log:
    i = snakemake.input
    vis = pd.concat([pd.read_parquet(f) for f in i.visibility], ignore_index=True)
    draws = pd.concat([pd.read_parquet(f) for f in i.draws], ignore_index=True)
    per_member = draws.groupby("member").size()
    if per_member.nunique() != 1:
        raise InputError(
            f"{', '.join(map(str, i.draws))}: the members drew different numbers of observers "
            f"({per_member.to_dict()}), so the batches come from different observer "
            "settings; delete the region's members folder and run the workflow again"
        )
    n_obs = int(per_member.iloc[0])
    n_detect = vis.pivot(index="member", columns="cell", values="n_detect").sort_index()
    p_detect = vis.pivot(index="member", columns="cell", values="p_detect").sort_index()
    risk = aggregate_risk(n_detect.to_numpy(), n_obs, p_detect=p_detect.to_numpy())
    risk["cell"] = n_detect.columns.to_numpy()
    log.info(
        "%d members, %d cells, %d observers per member; mean R %.3f, p_mean %.3f, p_any %.3f",
        n_detect.shape[0],
        n_detect.shape[1],
        n_obs,
        risk.R.mean(),
        risk.p_mean.mean(),
        risk.p_any.mean(),
    )
    conv = convergence(n_detect.to_numpy(), n_obs, p_detect=p_detect.to_numpy())
    write_table(risk, snakemake.output.risk)
    write_table(conv, snakemake.output.convergence)
    plot_convergence(conv, snakemake.output.figure)
